"""``wbc balance``: a legged robot stands on the contact QP, takes a push, and reports (:mod:`wbc.apps.balance`)."""

from __future__ import annotations

import argparse
import json
import sys
from typing import Any

from wbc.apps.cli._common import finite, json_safe, nonnegative, positive
from wbc.exceptions import WbcError


def add_parser(sub: Any) -> None:
    """Register ``wbc balance``."""
    p = sub.add_parser(
        "balance",
        help="a Go2 or G1 stands on the contact QP in MuJoCo and takes a push; report the figures",
        description="Stand a floating-base robot on its feet with the contact QP (friction pyramids, minimum "
        "normal force, torque limits), push its base, and report drift, slip, recovery, forces and timing.",
    )
    p.add_argument("--robot", default="go2", choices=["go2", "g1"], help="the robot (default: go2)")
    p.add_argument("--duration", type=positive, default=5.0, metavar="S", help="simulated time [s] (default: 5)")
    p.add_argument("--push-force", type=nonnegative, default=0.0, metavar="N",
                   help="magnitude of the push [N] (default: 0, no push)")
    p.add_argument("--push-direction", type=finite, nargs=3, default=[0.0, 1.0, 0.0], metavar=("X", "Y", "Z"),
                   help="direction of the push in the world (default: 0 1 0, lateral)")
    p.add_argument("--push-start", type=nonnegative, default=1.0, metavar="S", help="start of the push [s] (default: 1)")
    p.add_argument("--push-duration", type=nonnegative, default=0.1, metavar="S",
                   help="length of the push [s] (default: 0.1)")
    p.add_argument("--push-body", default=None, metavar="NAME", help="the body pushed (default: the base or pelvis)")
    p.add_argument("--task", default=None, choices=["reach", "momentum"],
                   help="reach: the G1's left hand goes 0.2 m ahead while it balances; momentum: level 1 also damps "
                   "the centroidal angular momentum and holds the posture of the base too")
    p.add_argument("--sweep", metavar="DIR", default=None,
                   help="run one push per --sweep-forces and --sweep-durations along --push-direction; write "
                   "DIR/sweep.csv and DIR/sweep.png (survived and fell, next to the LIP no-step bound)")
    p.add_argument("--sweep-forces", type=positive, nargs="+", default=[50.0, 100.0, 150.0, 200.0, 300.0],
                   metavar="N", help="push forces of the sweep [N] (default: 50 100 150 200 300)")
    p.add_argument("--sweep-durations", type=positive, nargs="+", default=[0.1, 0.2], metavar="S",
                   help="push durations of the sweep [s] (default: 0.1 0.2)")
    p.add_argument("--step-recovery", action="store_true",
                   help="the G1 only: stand on the biped walker and take a step when the capture point leaves the "
                   "soles (JSON key steps_taken); with --sweep, the largest push survived per direction with and "
                   "without stepping")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    p.add_argument("--log", metavar="FILE.csv",
                   help="write the QP's and MuJoCo's contact forces per foot on every step (CSV)")
    p.add_argument("--figure", metavar="FILE.png",
                   help="plot the QP's and MuJoCo's foot forces against time, per foot (normal, tangential; a "
                   "sole's centre of pressure), the push shaded (.png, .svg or .pdf)")
    p.add_argument("--video", metavar="FILE.mp4|FILE.gif",
                   help="render the run offscreen to a video (the camera follows the base; the push as a red arrow)")
    p.add_argument("--video-fps", type=positive, default=25.0, help="video frames per second (default: 25)")
    from wbc.apps.cli.faults import add_fault_options

    add_fault_options(p)
    p.set_defaults(func=cmd_balance)


def _fail(option: str, message: str) -> int:
    print(f"wbc balance: error: {option} {message}", file=sys.stderr)
    return 2


def cmd_balance(args: argparse.Namespace) -> int:
    """Run ``wbc balance``."""
    import numpy as np

    from wbc.apps.balance import Scenario, load, run
    from wbc.apps.checks import check_output

    direction = np.array(args.push_direction, dtype=float)
    if args.push_force > 0.0 and not np.linalg.norm(direction) > 0.0:
        return _fail("--push-direction", "must be a non-zero vector when --push-force is given")
    if args.task == "reach" and args.robot != "g1":
        return _fail("--task", f"reach is the G1's task, not the {args.robot}'s (use --robot g1)")
    if args.log is not None and not str(args.log).endswith(".csv"):
        return _fail("--log", f"must name a .csv file, got {args.log!r}")
    if args.figure is not None and not str(args.figure).endswith((".png", ".svg", ".pdf")):
        return _fail("--figure", f"must name a .png, .svg or .pdf file, got {args.figure!r}")
    if args.figure is not None and args.sweep is not None:
        return _fail("--figure", "plots one run: --sweep writes its own figure")
    if args.push_force > 0.0 and args.push_start >= args.duration:
        return _fail("--push-start", f"must be before the end of the run ({args.duration:g} s), got {args.push_start:g}")
    try:
        check_output("--log", args.log)
        check_output("--figure", args.figure)
        check_output("--video", args.video)
        if args.video is not None:
            from wbc.apps.video import check_video

            check_video(args.video, args.video_fps, 640, 480, model=load(args.robot).mj_model)  # before the run
    except WbcError as error:
        print(f"wbc balance: error: {error}", file=sys.stderr)
        return 2
    if args.push_body is not None:
        robot = load(args.robot)
        bodies = [robot.mj_model.body(i).name for i in range(1, robot.mj_model.nbody)]
        if args.push_body not in bodies:
            return _fail("--push-body", f"{args.push_body!r} is not a body of the {args.robot}; bodies: {', '.join(bodies)}")
    from wbc.apps.cli.faults import faults_from_args

    faults = faults_from_args(args)
    if faults is not None and (args.step_recovery or args.sweep is not None):
        return _fail("--step-recovery" if args.step_recovery else "--sweep",
                     "runs without plant faults: drop the fault options (benchmarks/fault_sweep.py sweeps them)")
    if args.step_recovery:
        from wbc.apps.cli.step_recovery import cmd_step_recovery

        return cmd_step_recovery(args, direction)
    if args.sweep is not None:
        from wbc.apps.balance import lip_impulse_bound, sweep, write_sweep
        from wbc.apps.checks import check_output_folder

        if not np.linalg.norm(direction) > 0.0:
            return _fail("--push-direction", "must be a non-zero vector for --sweep")
        try:
            check_output_folder("--sweep", args.sweep)
        except WbcError as error:
            print(f"wbc balance: error: {error}", file=sys.stderr)
            return 2
        rows = sweep(args.robot, tuple(float(x) for x in direction), list(args.sweep_forces),
                     list(args.sweep_durations), run_s=args.duration, push_start=args.push_start)
        bound = lip_impulse_bound(load(args.robot), direction)
        paths = write_sweep(rows, bound, args.sweep)
        if args.json:
            print(json.dumps(json_safe({"lip_impulse_bound_ns": bound[0], "rows": rows}), allow_nan=False))
        else:
            print(f"LIP no-step bound: M omega h = {bound[0]:.2f} N·s (omega {bound[1]:.2f} 1/s, h {bound[2]:.3f} m)")
            for row in rows:
                print(f"  {row['push_force_n']:6.0f} N x {row['push_duration_s']:.2f} s = {row['impulse_ns']:5.1f} N·s: "
                      + ("fell" if row["fell"] else f"stood, slip {row['max_foot_slip_m'] * 1e3:.1f} mm"))
        print(f"wrote {paths[0]} and {paths[1]}", file=sys.stderr)
        return 0
    scenario = Scenario(
        robot=args.robot, duration=args.duration, push_force=args.push_force,
        push_direction=tuple(float(x) for x in direction), push_start=args.push_start,
        push_duration=args.push_duration, push_body=args.push_body, task=args.task, faults=faults,
    )
    figures, log = run(scenario, args.log, args.video, args.video_fps, figure=args.figure)
    if args.json:
        print(json.dumps(json_safe(figures), allow_nan=False))
        return 0
    push = f"{args.push_force:g} N for {args.push_duration:g} s at {args.push_start:g} s" if args.push_force else "no push"
    print(f"{figures['robot']}: {args.duration:g} s, {push}")
    print(f"  fell                     {figures['fell']}")
    print(f"  max base displacement    {figures['max_base_disp_m'] * 1e3:.2f} mm")
    recovery = figures["com_recovery_s"]
    print(f"  CoM error rms            {figures['com_err_rms_m'] * 1e3:.2f} mm, back within 5 mm after "
          + ("never" if recovery is None else f"{recovery:.3f} s"))
    print(f"  max foot slip            {figures['max_foot_slip_m'] * 1e3:.2f} mm")
    print(f"  min normal force         {figures['min_normal_force_n']:.2f} N")
    print(f"  max friction ratio       {figures['max_friction_ratio']:.3f} (1 is the cone's edge)")
    print(f"  max |tau|                {figures['max_abs_tau_nm']:.2f} N·m of {figures['tau_limit_nm']:.1f}")
    print(f"  joint limit violation    {figures['joint_limit_violation_rad']:.4f} rad")
    print(f"  QP failures              {figures['qp_failures']}")
    print(f"  step                     p50 {figures['step_us_p50']:.0f} us, p99 {figures['step_us_p99']:.0f} us")
    quiet, cop = figures["qp_mujoco_normal_gap_quiet_max_n"], figures["qp_mujoco_cop_gap_quiet_max_m"]
    print(f"  QP vs MuJoCo normal force rms {figures['qp_mujoco_normal_gap_rms_n']:.2f} N, quiet steps max "
          + ("-" if quiet is None else f"{quiet:.2f} N")
          + ("" if cop is None else f"; centre of pressure quiet max {cop * 1e3:.2f} mm"))
    sizes = log.controller.sizes
    print(f"  QP size                  {sizes['variables']} variables, {sizes['equalities']} equalities "
          f"(eliminated), {sizes['inequalities']} inequalities")
    if log.hand_err:
        print(f"  hand error at the end    {log.hand_err[-1] * 1e3:.2f} mm (target {0.2:g} m ahead)")
    if args.log:
        print(f"  log written to {args.log}")
    if args.video:
        print(f"  video written to {args.video}")
    if args.figure:
        print(f"  figure written to {args.figure}")
    return 0

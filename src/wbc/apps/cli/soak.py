"""``wbc soak``: the lab's circle for minutes under random pushes and target jumps."""

from __future__ import annotations

import json
import sys
from typing import TYPE_CHECKING, Any

from wbc.stacks import names
from wbc.apps.cli._common import add_robot_options, integer, json_safe, nonnegative, positive, robot_from_args
from wbc.exceptions import WbcError

if TYPE_CHECKING:
    import argparse

#: The registry's soak stacks.
CONTROLLERS = names("soak")


def add_parser(sub: Any) -> None:
    """Add ``wbc soak`` to the subcommands."""
    p = sub.add_parser(
        "soak",
        help="trace the lab's circle for minutes under random pushes (10-120 N) and random target jumps; "
        "with --robot go2|g1, stand or walk under random pushes and velocity commands",
        description="Trace the lab's circle (r = 0.10 m, 0.25 Hz) with a QP stack while a seeded random "
        "schedule pushes the hand (random direction, 10 to 120 N, random start and length) and moves the "
        "circle's centre by up to 5 cm; print NaN steps, torque over its limit, torque rate, joint range "
        "excursions, fallback levels and the fraction of pushes under 60 N recovered within 2 s. "
        "With --robot go2 or g1 (the legged soak, wbc.apps.legged_soak): the robot stands (--gait stand) or "
        "walks (go2: trot or walk; g1: walk) for --duration under seeded random pushes on its base (horizontal, "
        "random direction, force, length, start and body, many in swing) and, walking, random velocity "
        "commands within the walk's envelope; every step is checked (NaN, torque over its limit, joint past "
        "its range, friction ratio over 1, normal force under its minimum, QP failure and its fallback rung, "
        "fall). After a fall the robot is reset to its stance with a fresh controller and the soak goes on to "
        "the end; the falls are counted, those of pushes within the stated envelope apart. The arm's options "
        "(--controller, --stiffness, --posture-stiffness, --solver, --start, --ee-frame) do not apply there.",
    )
    p.add_argument("--controller", default="impedance", choices=CONTROLLERS, help="stack (default: impedance)")
    add_robot_options(p)
    p.add_argument("--duration", type=positive, default=120.0, help="simulated time [s] (default: 120)")
    p.add_argument("--seed", type=integer(0), default=0, help="seed of the random schedule, >= 0 (default: 0)")
    p.add_argument("--stiffness", "--kp", dest="kp", type=positive, default=1500.0,
                   help="the Cartesian task's stiffness [N/m] (--kp, its older name, still works) (default: 1500)")
    p.add_argument(
        "--posture-stiffness", type=nonnegative, default=None, metavar="K",
        help="null-space posture stiffness toward the home [N·m/rad]; 0 makes the impedance stack "
        "the lab's law exactly (default: 10)",
    )
    p.add_argument(
        "--solver", default="proxsuite",
        help="QP solver: proxsuite (native, warm-started) or a qpsolvers name (default: proxsuite)",
    )
    p.add_argument(
        "--start", choices=("ik", "home"), default="ik",
        help="start on the circle by inverse kinematics, or at the lab's home 0.21 m away (default: ik)",
    )
    p.add_argument("--gait", default=None, metavar="stand|trot|walk",
                   help="the legged soak's gait: go2 stand, trot or walk (default: trot); g1 stand or walk "
                   "(default: walk)")
    p.add_argument("--force-range", type=nonnegative, nargs=2, default=None, metavar=("LOW", "HIGH"),
                   help="the legged soak's push forces [N], drawn uniformly (default: go2 10 120, g1 10 150)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    p.add_argument(
        "--log", metavar="FILE.npz",
        help="write every step, the schedule and the per-push records to an .npz file",
    )
    p.add_argument("--figure", metavar="FILE.png",
                   help="the legged soak: the pushes over time (survived, fell), the envelope, the falls and "
                   "resets, the base's height (.png, .svg or .pdf)")
    from wbc.apps.cli.faults import add_fault_options

    add_fault_options(p)
    p.set_defaults(func=cmd_soak)


def cmd_soak(args: argparse.Namespace) -> int:
    """Run ``wbc soak``."""
    from wbc.apps.legged_soak import GAITS

    if args.robot in GAITS:
        return cmd_legged_soak(args)
    for option, value in (("--gait", args.gait), ("--figure", args.figure), ("--force-range", args.force_range)):
        if value is not None:
            msg = f"{option} is the legged soak's (--robot {' or '.join(GAITS)}), not the arm's"
            raise WbcError(msg)
    from wbc.apps.cli.faults import faults_from_args

    if faults_from_args(args) is not None:
        msg = f"the plant fault options are the legged soak's (--robot {' or '.join(GAITS)}), not the arm's"
        raise WbcError(msg)
    if args.log is not None and not str(args.log).endswith(".npz"):
        msg = f"--log must name a .npz file, got {args.log!r}"
        raise WbcError(msg)
    from wbc.apps.checks import check_output

    check_output("--log", args.log)
    from wbc.apps.checks import check_log_memory, soak_bytes_per_step
    from wbc.apps.soak import soak

    robot = robot_from_args(args)
    check_log_memory(max(1, round(args.duration / robot.dt)), soak_bytes_per_step(robot.nv))
    from wbc.solvers.registry import check_solver

    check_solver(args.solver)
    from wbc.apps.cli._common import INTERRUPTED, interruptible, nothing_ran
    from wbc.apps.cli.push import PROGRESS_FROM_S
    from wbc.apps.runner import Progress, StopRequest

    stop = StopRequest()
    hooks: list[Any] = [stop]
    progress = None
    if args.duration >= PROGRESS_FROM_S or sys.stderr.isatty():
        progress = Progress(sys.stderr, max(1, round(args.duration / robot.dt)), "wbc soak")
        hooks.append(progress)
    from wbc.apps.scenario import RunAborted

    aborted = None
    try:
        with interruptible(stop.request):
            log = soak(
                robot, args.controller, args.duration, args.seed, args.kp, args.solver, args.start,
                args.posture_stiffness, hooks=hooks,
            )
    except RunAborted as error:  # the controller raised mid-run: report what ran, keep its log
        aborted, log = error, error.log
    finally:
        if progress is not None:
            progress.close()
    stopped_at = log.meta.get("stopped_at_s")
    empty = nothing_ran("soak", aborted, log)
    if empty is not None:
        return empty
    code = 1 if aborted is not None else INTERRUPTED if stopped_at is not None else 0
    if aborted is not None:
        print(f"wbc soak: error: {aborted}", file=sys.stderr)
    elif stopped_at is not None:
        print(f"wbc soak: interrupted at t = {stopped_at:g} s of {args.duration:g} s; the figures are "
              "those of the steps run", file=sys.stderr)
    m = log.metrics()
    if args.log:
        log.save(args.log)
    if args.json:
        ended = {"error": str(aborted)} if aborted is not None else (
            {"interrupted_at_s": stopped_at} if stopped_at is not None else {})
        print(json.dumps(json_safe({**m, **ended}), allow_nan=False))
        return code
    fraction = m["recovered_within_2s"]
    recovered = "n/a (no push under 60 N)" if fraction is None else (
        f"{fraction * 100:.1f} % ({m['recovered_pushes']}/{m['recovery_pushes']})"
    )
    rate_limit = m["tau_rate_limit_nm_s"]
    cut = "" if stopped_at is None else (
        f", {'stopped by an error' if aborted is not None else 'interrupted'} at t = {stopped_at:g} s")
    print(
        f"{m['controller']} soak, seed {m['seed']}, {m['duration_s']:g} s{cut} at Kp = {m['kp']:g} N/m, "
        f"null-space posture {m['posture_stiffness']:g} N·m/rad "
        f"({m['pushes']} pushes, {m['target_jumps']} target jumps):\n"
        f"  NaN steps                          {m['nan_steps']:8d}\n"
        f"  torque over its limit, max         {m['max_tau_over_limit_nm']:8.3g} N·m\n"
        f"  torque rate, max                   {m['max_tau_rate_nm_s']:8.1f} N·m/s"
        + (f" (limit {rate_limit:g})" if rate_limit is not None else " (no rate limit in the stack)") + "\n"
        f"  joint past its range, max          {m['max_joint_over_range_rad'] * 1000:8.3f} mrad\n"
        f"    outside pushes beyond the motors {m['max_joint_over_range_within_capacity_rad'] * 1000:8.3f} mrad"
        f" ({m['overloading_pushes']} pushes asked a joint for more than its torque limit)\n"
        f"  fallback steps                     "
        + ", ".join(f"{k} {v}" for k, v in m["fallbacks"].items()) + "\n"
        f"  pushes < 60 N recovered in 2 s     {recovered}"
        + (f", {m['excluded_pushes']} excluded" if m["excluded_pushes"] else "") + "\n"
        f"  largest tracking error             {m['max_tracking_error_m'] * 1000:8.1f} mm\n"
        f"  controller step p50 / p99          {m['step_us_p50']:8.1f} / {m['step_us_p99']:.1f} µs"
    )
    print("  pushes (start s, length s, |F| N, load = max |J^T f| / tau_max, baseline / peak error mm, recovery s):")
    for r in log.push_records():
        back = "excluded" if r.excluded else ("not in 2 s" if r.recovery is None else f"{r.recovery:.3f}")
        print(
            f"    {r.index:3d} {r.start:8.3f} {r.duration:6.3f} {r.magnitude:6.1f} {r.load:5.2f} "
            f"{r.baseline_err * 1000:7.2f} / {r.peak_err * 1000:6.1f}  {back}"
            + ("" if r.magnitude < 60.0 else "  (>= 60 N, not counted)")
        )
    if args.log:
        print(f"  log written to {args.log}")
    return code


def cmd_legged_soak(args: argparse.Namespace) -> int:
    """Run ``wbc soak --robot go2|g1`` (:func:`wbc.apps.legged_soak.legged_soak`)."""
    from pathlib import Path

    from wbc.apps.checks import check_output, make_folder
    from wbc.apps.cli._common import INTERRUPTED, interruptible
    from wbc.apps.legged_soak import GAITS, legged_soak
    from wbc.apps.runner import StopRequest

    gaits = GAITS[args.robot]
    gait = args.gait if args.gait is not None else ("trot" if args.robot == "go2" else "walk")
    if gait not in gaits:
        msg = f"--gait for the {args.robot} must be one of {', '.join(gaits)}, got {gait!r}"
        raise WbcError(msg)
    if args.ee_frame is not None:
        msg = f"--ee-frame is for a --robot PATH.urdf arm, not the {args.robot}"
        raise WbcError(msg)
    for option, value, ends in (("--log", args.log, (".npz",)), ("--figure", args.figure, (".png", ".svg", ".pdf"))):
        if value is not None and not str(value).endswith(ends):
            msg = f"{option} must name a {' or '.join(ends)} file, got {value!r}"
            raise WbcError(msg)
        check_output(option, value)
    force_range = None
    if args.force_range is not None:
        force_range = (float(args.force_range[0]), float(args.force_range[1]))
        if force_range[0] > force_range[1]:
            msg = f"--force-range LOW HIGH must have LOW <= HIGH, got {force_range[0]:g} {force_range[1]:g}"
            raise WbcError(msg)
    from wbc.apps.cli.faults import faults_from_args

    faults = faults_from_args(args, seed=args.seed)
    stop = StopRequest()
    with interruptible(stop.request):
        log = legged_soak(args.robot, gait, args.duration, args.seed, hooks=[stop], force_range=force_range,
                          faults=faults)
    m = log.metrics()
    stopped_at = m.get("stopped_at_s")
    if stopped_at is not None:
        print(f"wbc soak: interrupted at t = {stopped_at:g} s of {args.duration:g} s; the figures are those of the "
              "steps run", file=sys.stderr)
    for path in (args.log, args.figure):
        if path is not None:
            make_folder(Path(path).parent)
    if args.log:
        log.save(args.log)
    if args.figure:
        from wbc.apps.legged_soak_figure import write_soak_figure

        write_soak_figure(log, args.figure)
    code = INTERRUPTED if stopped_at is not None else 0
    if args.json:
        print(json.dumps(json_safe(m), allow_nan=False))
        return code
    first = m["first_failure"]
    survived = m["largest_push_survived_ns"]
    print(
        f"{m['robot']} {m['gait']} soak, seed {m['seed']}, {m['simulated_s']:g} s of {m['duration_s']:g} s "
        f"({m['pushes']} pushes, {m['pushes_during_swing']} in swing, {m['pushes_within_envelope']} within the "
        f"envelope of {m['schedule']['envelope_ns']:g} N·s):\n"
        f"  NaN steps                      {m['nan_steps']:8d}\n"
        f"  torque over its limit, max     {m['max_tau_over_limit_nm']:8.3g} N·m\n"
        f"  joint past its range, max      {m['max_joint_over_range_rad'] * 1000:8.3f} mrad\n"
        f"  friction ratio, max            " + ("       -" if m["max_friction_ratio"] is None
                                                 else f"{m['max_friction_ratio']:8.6f}") + " (1 is the cone)\n"
        f"  normal force in stance, min    " + ("       -" if m["min_normal_force_n"] is None
                                                 else f"{m['min_normal_force_n']:8.3f}") + " N\n"
        f"  QP failures                    {m['qp_failures']:8d} ("
        + ", ".join(f"{k} {v}" for k, v in m["fallbacks"].items()) + ")\n"
        f"  falls                          {m['falls']:8d} ({m['falls_within_envelope']} within the envelope)\n"
        f"  largest push survived          " + ("       -" if survived is None else f"{survived:8.2f}") + " N·s\n"
        f"  first failure                  " + ("none" if first is None else f"{first['check']} at {first['t']:.3f} s"
                                                 + ("" if first["push"] is None else
                                                    f" (push of {first['push']['impulse_ns']:.1f} N·s at "
                                                    f"{first['push']['start_s']:.2f} s)"))
    )
    for path, what in ((args.log, "log"), (args.figure, "figure")):
        if path:
            print(f"  {what} written to {path}")
    return code

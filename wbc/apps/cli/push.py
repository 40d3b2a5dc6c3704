"""``wbc push``: the lab's push scenario with any controller."""

from __future__ import annotations

import json
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc import stacks
from wbc.apps.cli._common import finite, json_safe, nonnegative, positive
from wbc.exceptions import WbcError

if TYPE_CHECKING:
    import argparse

    from wbc.controller import Controller
    from wbc.robot import Robot
    from wbc.trajectory import Reference

def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "push",
        help="run the lab's push scenario: trace a circle, get pushed, report the figures",
        description="Trace the lab's circle with a controller while a force pushes the hand; "
        "print peak displacement, peak commanded force, tracking error, torques and timing.",
    )
    p.add_argument(
        "--controller", default="jt", choices=stacks.names("push"), help="control law (default: jt)"
    )
    p.add_argument(
        "--solver", default="proxsuite",
        help="QP solver for impedance/osc: proxsuite (native, warm-started) or a qpsolvers name "
        "(proxqp, osqp, daqp, quadprog, ...) (default: proxsuite)",
    )
    p.add_argument("--kp", type=positive, default=1500.0, help="task stiffness [N/m] (default: 1500)")
    p.add_argument(
        "--posture-stiffness", type=nonnegative, default=None, metavar="K",
        help="null-space posture stiffness of the impedance and osc stacks [N·m/rad]; 0 makes the "
        "impedance stack the lab's law exactly (default: 10)",
    )
    p.add_argument("--push-force", type=finite, default=30.0, help="push along +x [N] (default: 30)")
    p.add_argument(
        "--push-direction", type=finite, nargs=3, default=[1.0, 0.0, 0.0], metavar=("X", "Y", "Z"),
        help="push direction in the world, normalised (default: 1 0 0)",
    )
    p.add_argument("--push-start", type=nonnegative, default=3.0, help="push start [s] (default: 3)")
    p.add_argument("--push-duration", type=nonnegative, default=1.0, help="push length [s] (default: 1)")
    p.add_argument(
        "--duration", type=positive, default=None,
        help="simulated time [s] (default: 8; with --viewer, until the window closes)",
    )
    p.add_argument(
        "--center", type=finite, nargs=3, default=[0.4, 0.0, 0.5], metavar=("X", "Y", "Z"),
        help="circle centre [m] (default: 0.4 0 0.5)",
    )
    p.add_argument("--radius", type=nonnegative, default=0.10, help="circle radius [m] (default: 0.10)")
    p.add_argument("--frequency", type=finite, default=0.25, help="laps per second [Hz] (default: 0.25)")
    p.add_argument(
        "--start", choices=("home", "ik"), default="home",
        help="start configuration: the lab's home (0.21 m from the circle's start) or on the path "
        "by inverse kinematics (mink) (default: home)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    p.add_argument(
        "--log", metavar="FILE.npz|FILE.csv",
        help="write every step to an .npz file (arrays by name) or a .csv file (one row per step)",
    )
    shown = p.add_mutually_exclusive_group()
    shown.add_argument(
        "--video", metavar="FILE.mp4|FILE.gif",
        help="render the run offscreen to a video: the arm, target circle, path, push arrow, controller and Kp",
    )
    shown.add_argument(
        "--viewer", action="store_true",
        help="run live in MuJoCo's viewer, in real time: grab the hand with the mouse (double-click it, then "
        "Ctrl + right-drag); Up/Down change Kp, PgUp/PgDn the controller, Enter pushes",
    )
    p.add_argument(
        "--video-size", type=int, nargs=2, default=[640, 480], metavar=("W", "H"),
        help="video frame size [px] (default: 640 480)",
    )
    p.add_argument("--video-fps", type=positive, default=25.0, help="video frames per second (default: 25)")
    p.set_defaults(func=cmd_push)


def build_controller(
    name: str, robot: Robot, reference: Reference, kp: float, solver: str, posture_stiffness: float | None
) -> Controller:
    """Build ``--controller`` from the registry; the solver and posture go to the QP stacks only.

    Raises:
        WbcError: ``--posture-stiffness`` for a closed-form law.
    """
    entry = stacks.entry(name)
    if not entry.qp:
        if posture_stiffness is not None:
            qp_names = ", ".join(n for n in stacks.names("push") if stacks.entry(n).qp)
            msg = f"--posture-stiffness sets the QP stacks' posture ({qp_names}), not {name}'s"
            raise WbcError(msg)
        return stacks.controller(name, robot, reference, stiffness=kp)
    return stacks.controller(name, robot, reference, stiffness=kp, solver=solver, posture_stiffness=posture_stiffness)


def cmd_push(args: argparse.Namespace) -> int:
    """Run ``wbc push``."""
    from wbc.robots import panda
    from wbc.apps.scenario import Push, Scenario, run
    from wbc.trajectory import Circle

    direction = np.asarray(args.push_direction, dtype=float)
    if np.linalg.norm(direction) == 0.0:
        msg = "--push-direction must not be the zero vector"
        raise WbcError(msg)
    if args.log is not None and not str(args.log).endswith((".npz", ".csv")):
        msg = f"--log must name a .npz or .csv file, got {args.log!r}"
        raise WbcError(msg)
    if args.viewer and (args.json or args.log):
        msg = "--viewer runs live, without a log: --json and --log are for runs without it"
        raise WbcError(msg)

    from wbc.solve import check_solver

    check_solver(args.solver)
    robot = panda()
    reference = Circle(args.center, args.radius, args.frequency)
    push = Push(args.push_force * direction / np.linalg.norm(direction), args.push_start, args.push_duration)
    if args.video is not None:
        from wbc.apps.video import check_video

        check_video(args.video, args.video_fps, *args.video_size, model=robot.mj_model)  # before the run
    controller = build_controller(args.controller, robot, reference, args.kp, args.solver, args.posture_stiffness)
    q0 = None
    if args.start == "ik":
        from wbc.ik import solve_position_ik

        q0 = solve_position_ik(robot, reference(0.0)[0])
    if args.viewer:
        from wbc.apps.viewer import LiveSession, check_display, run_viewer

        check_display()
        session = LiveSession(
            robot, args.controller, args.kp, reference, push, args.solver, q0, args.posture_stiffness
        )
        run_viewer(session, args.duration)
        return 0
    duration = 8.0 if args.duration is None else args.duration
    result = run(robot, controller, Scenario(reference=reference, push=push, duration=duration, q0=q0))
    metrics = result.metrics()
    if args.log:
        result.save(args.log)
    if args.video:
        from wbc.apps.video import render_video

        n_frames = render_video(robot, result, args.video, args.video_fps, *args.video_size)
    if args.json:
        print(json.dumps(json_safe(metrics), allow_nan=False))
    else:
        print(
            f"{controller.name} at Kp = {args.kp:g} N/m, {np.linalg.norm(push.force):g} N push "
            f"from {push.start:g} s for {push.duration:g} s:\n"
            f"  peak displacement in the push  {metrics['peak_disp_m'] * 1000:8.1f} mm "
            f"(static spring F/Kp: {np.linalg.norm(push.force) / args.kp * 1000:.1f} mm)\n"
            f"  peak commanded |F| in the push {metrics['peak_force_n']:8.1f} N\n"
            f"  mean tracking error before it  {metrics['mean_err_m'] * 1000:8.1f} mm\n"
            f"  peak |tau| / limit             "
            + " ".join(f"{a:.0f}/{b:.0f}" for a, b in zip(metrics["max_abs_tau_nm"], metrics["tau_limit_nm"]))
            + " N·m\n"
            f"  joint range exceeded by        {metrics['joint_limit_violation_rad']:8.4f} rad\n"
            f"  controller step p50 / p99      {metrics['step_us_p50']:8.1f} / {metrics['step_us_p99']:.1f} µs\n"
            f"  QP failures                    {metrics['qp_failures']:8d}"
            f"  (relaxed {metrics['fallbacks']['relaxed']}, jt {metrics['fallbacks']['jt']}, "
            f"brake {metrics['fallbacks']['brake']})"
            + (f" (solver {args.solver})" if stacks.entry(args.controller).qp else "")
            + f"\n  peak torque rate               {metrics['max_tau_rate_nm_s']:8.1f} N·m/s"
        )
        if args.log:
            print(f"  log written to {args.log}")
        if args.video:
            print(f"  video written to {args.video} ({n_frames} frames)")
    return 0



"""``wbc push``: the lab's push scenario with any controller."""

from __future__ import annotations

import contextlib
import json
import math
import sys
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc import stacks
from wbc.apps.checks import check_output, check_push_window
from wbc.apps.cli._common import (
    INTERRUPTED,
    add_robot_options,
    describe_force,
    finite,
    interruptible,
    json_safe,
    nonnegative,
    nothing_ran,
    positive,
    robot_from_args,
)
from wbc.exceptions import WbcError

if TYPE_CHECKING:
    import argparse

    from wbc.controller import Controller
    from wbc.robot import Robot
    from wbc.trajectory import Reference

#: Simulated time from which a run reports its progress on stderr even when stderr is not a terminal [s].
PROGRESS_FROM_S = 60.0

#: Start of the push when ``--push-start`` is not given [s] (the lab's).
DEFAULT_PUSH_START = 3.0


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
    add_robot_options(p)
    p.add_argument(
        "--solver", default="proxsuite",
        help="QP solver for impedance/osc: proxsuite (native, warm-started) or a qpsolvers name "
        "(proxqp, osqp, daqp, quadprog, ...) (default: proxsuite)",
    )
    p.add_argument("--stiffness", "--kp", dest="kp", type=positive, default=1500.0,
                   help="the Cartesian task's stiffness [N/m] (--kp, its older name, still works) (default: 1500)")
    p.add_argument(
        "--posture-stiffness", type=nonnegative, default=None, metavar="K",
        help="null-space posture stiffness of the impedance and osc stacks [N·m/rad]; 0 makes the "
        "impedance stack the lab's law exactly (default: 10)",
    )
    p.add_argument("--push-force", type=finite, default=30.0,
                   help="push along --push-direction [N]; negative pushes the other way (default: 30)")
    p.add_argument(
        "--push-direction", type=finite, nargs=3, default=[1.0, 0.0, 0.0], metavar=("X", "Y", "Z"),
        help="push direction in the world, normalised (default: 1 0 0)",
    )
    p.add_argument(
        "--push-start", type=nonnegative, default=None,
        help="push start [s], before the run's end (default: 3; a shorter run than that has no push)",
    )
    p.add_argument("--push-duration", type=nonnegative, default=1.0, help="push length [s] (default: 1)")
    p.add_argument(
        "--duration", type=positive, default=None,
        help="simulated time [s] (default: 8; with --viewer, until the window closes)",
    )
    p.add_argument(
        "--center", type=finite, nargs=3, default=None, metavar=("X", "Y", "Z"),
        help="circle centre [m] (default: the robot's circle; the Panda's 0.4 0 0.5)",
    )
    p.add_argument("--radius", type=nonnegative, default=None,
                   help="circle radius [m] (default: the robot's circle's; the Panda's 0.10)")
    p.add_argument("--frequency", type=finite, default=None,
                   help="laps per second [Hz] (default: the robot's circle's; the Panda's 0.25)")
    p.add_argument(
        "--start", choices=("home", "ik"), default="home",
        help="start configuration: the robot's home (the lab's, 0.21 m from the circle's start, on the "
        "Panda) or on the path "
        "by inverse kinematics (mink) (default: home)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    p.add_argument(
        "--log", metavar="FILE.npz|FILE.csv",
        help="write every step to an .npz file (arrays by name) or a .csv file (one row per step); with "
        "--viewer, the live run's: t, controller, kp, flange and target, push and mouse force",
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
    p.add_argument(
        "--force", action="store_true",
        help="run past the checks of the plan's physics: a circle beyond the robot's reach, a stiffness the "
        "sampled loop cannot hold at the control period (the summary lists what was forced); with --viewer, "
        "let the Up key raise Kp past that bound too",
    )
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


def _mm(value: float, what: str = "") -> str:
    return f"{value * 1000:8.1f} mm" if math.isfinite(value) else f"{'n/a':>8}{what}"


def _notes(metrics: dict[str, Any], push: Any, duration: float, stopped_at: float | None) -> dict[str, str]:
    """A ``*_note`` key saying why for each figure of the push report that has no sample (NaN)."""
    ended = duration if stopped_at is None else stopped_at
    cut = "the run was interrupted" if stopped_at is not None else "the run ends"
    window = f"no step in the push window ({push.start:g} s to {push.end:g} s): {cut} at {ended:g} s"
    if push.duration == 0.0:
        window = "the push lasts 0 s: no step in its window"
    notes = {}
    for key in ("peak_disp_m", "peak_force_n", "peak_sensor_force_n"):
        if not math.isfinite(metrics[key]):
            notes[f"{key}_note"] = window
    if not math.isfinite(metrics["mean_err_m"]):
        notes["mean_err_m_note"] = f"no step between {min(1.0, push.start):g} s and the push at {push.start:g} s"
    return notes


def _preflight(args: argparse.Namespace, robot: Robot, reference: Reference, duration: float | None) -> list[str]:
    """Checks of the run's plan before anything simulates; returns what ``--force`` let through.

    Raises:
        WbcError: An output that cannot be written, a push after the end, a
            target out of reach, a log too large for the memory or, streamed,
            for the disk, a video of a run too long (one line each).
    """
    from wbc.apps import checks
    from wbc.apps.stream import CHUNK_STEPS

    forced = []
    if duration is not None:
        steps = max(1, round(duration / robot.dt))
        if steps <= CHUNK_STEPS:  # held in memory
            checks.check_log_memory(steps, checks.log_bytes_per_step(robot.nv))
        else:  # streamed to disk, a chunk at a time
            checks.check_log_disk(steps, checks.stream_bytes_per_step(robot.nv), args.log)
        if args.video is not None:
            checks.check_video_length(steps, robot.dt, args.video_fps, *args.video_size, CHUNK_STEPS)
    try:
        checks.check_reach(robot, reference, 8.0 if duration is None else duration,
                           option="--center" if args.center is not None else "--radius/--center")
    except WbcError as error:
        if not args.force:
            raise
        forced.append(f"reach: {error}")
    return forced


def cmd_push(args: argparse.Namespace) -> int:
    """Run ``wbc push``."""
    from wbc.apps.checks import check_stiffness
    from wbc.apps.runner import Progress, StopRequest
    from wbc.apps.scenario import Push, RunAborted, Scenario, run
    from wbc.trajectory import Circle

    direction = np.asarray(args.push_direction, dtype=float)
    if np.linalg.norm(direction) == 0.0:
        msg = "--push-direction must not be the zero vector"
        raise WbcError(msg)
    if args.log is not None and not str(args.log).endswith((".npz", ".csv")):
        msg = f"--log must name a .npz or .csv file, got {args.log!r}"
        raise WbcError(msg)
    if args.viewer and args.json:
        msg = "--viewer runs live, without figures of merit: --json is for runs without it"
        raise WbcError(msg)

    duration = None if args.viewer and args.duration is None else (8.0 if args.duration is None else args.duration)
    check_output("--log", args.log)
    check_output("--video", args.video)
    if args.push_start is not None and duration is not None and not args.viewer:
        # In the live viewer Enter pushes whenever asked: a scheduled push after the end only
        # means that none is scheduled, which the display test relies on.
        check_push_window(args.push_start, duration)
    push_start = DEFAULT_PUSH_START if args.push_start is None else args.push_start

    from wbc.solvers.registry import check_solver

    check_solver(args.solver)
    robot = robot_from_args(args)
    circle = robot.circle
    reference = Circle(
        circle.center if args.center is None else args.center,
        circle.radius if args.radius is None else args.radius,
        circle.frequency_hz if args.frequency is None else args.frequency,
    )
    push = Push(args.push_force * direction / np.linalg.norm(direction), push_start, args.push_duration)
    forced = _preflight(args, robot, reference, duration)
    if args.video is not None:
        from wbc.apps.video import check_video

        check_video(args.video, args.video_fps, *args.video_size, model=robot.mj_model)  # before the run
    controller = build_controller(args.controller, robot, reference, args.kp, args.solver, args.posture_stiffness)
    q0 = None
    if args.start == "ik":
        from wbc.ik import solve_position_ik

        q0 = solve_position_ik(robot, reference(0.0)[0])
    try:
        check_stiffness(robot, q0, args.kp, args.controller)
    except WbcError as error:
        if not args.force:
            raise
        forced.append(f"stiffness: {error}")
    if args.viewer:
        from wbc.apps.viewer import LiveLog, LiveSession, check_display, run_viewer

        check_display()
        log = LiveLog(robot.nq, args.log) if args.log else None
        session = LiveSession(robot, args.controller, args.kp, reference, push, args.solver, q0,
                              args.posture_stiffness, log=log, force=args.force)
        try:
            run_viewer(session, args.duration)
        except RunAborted as error:  # the controller raised or gave NaN: the window closed, the log kept
            print(f"wbc push --viewer: error: {error}", file=sys.stderr)
            return 1
        finally:
            if log is not None:
                log.close({"dt": session.sim.timestep, "live": True,
                           **({"error": session.error} if session.error is not None else {})})
        return 0
    assert duration is not None
    stop = StopRequest()
    hooks: list[Any] = [stop]
    progress = None
    if duration >= PROGRESS_FROM_S or sys.stderr.isatty():
        progress = Progress(sys.stderr, max(1, round(duration / robot.dt)), "wbc push")
        hooks.append(progress)
    aborted = None
    try:
        with interruptible(stop.request):
            result = run(robot, controller, Scenario(reference=reference, push=push, duration=duration, q0=q0),
                         hooks=hooks)
    except RunAborted as error:  # the controller raised mid-run: report and keep what ran
        aborted, result = error, error.log
    finally:
        if progress is not None:
            progress.close()
    stopped_at = result.meta.get("stopped_at_s")
    empty = nothing_ran("push", aborted, result)
    if empty is not None:
        return empty
    if forced:
        result.meta["forced"] = forced

    def finishing() -> None:  # a first Ctrl-C while a long log is written: finish it, a second one quits
        print("wbc push: writing the figures and the log of what ran; Ctrl-C again quits without them",
              file=sys.stderr)

    # After a Ctrl-C that stopped the run, the next one is the second: it quits at once.
    with interruptible(finishing) if stopped_at is None else contextlib.nullcontext():
        metrics = result.metrics()
        if args.log:
            if progress is not None:
                print(f"wbc push: writing {args.log} ({len(result.t):,} steps)", file=sys.stderr)
            result.save(args.log)
    if args.video:
        from wbc.apps.video import render_video

        n_frames = render_video(robot, result, args.video, args.video_fps, *args.video_size)
    if args.json:
        report = {**metrics, **_notes(metrics, push, duration, stopped_at), "warnings": forced}
        if aborted is not None:
            report["error"] = str(aborted)
        elif stopped_at is not None:
            report["interrupted_at_s"] = stopped_at
        print(json.dumps(json_safe(report), allow_nan=False))
    else:
        ended = duration if stopped_at is None else stopped_at
        why = "" if ended > push.start else (
            " (interrupted before the push)" if stopped_at is not None else " (the run ends before the push)")
        print(
            f"{controller.name} at Kp = {args.kp:g} N/m, {describe_force(push.force)} push "
            f"from {push.start:g} s for {push.duration:g} s"
            + (f", {'stopped by an error' if aborted else 'interrupted'} at t = {stopped_at:g} s of {duration:g} s"
               if stopped_at is not None else "")
            + ":\n"
            f"  peak displacement in the push  {_mm(metrics['peak_disp_m'], why)} "
            f"(static spring F/Kp: {np.linalg.norm(push.force) / args.kp * 1000:.1f} mm)\n"
            f"  peak commanded |F| in the push "
            + (f"{metrics['peak_force_n']:8.1f} N" if math.isfinite(metrics["peak_force_n"]) else f"{'n/a':>8}{why}")
            + "\n"
            f"  mean tracking error before it  {_mm(metrics['mean_err_m'], ' (no step from 1 s to the push)')}\n"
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
        for line in forced:
            print(f"  forced past a check (--force): {line}")
        if args.log:
            print(f"  log written to {args.log}")
        if args.video:
            print(f"  video written to {args.video} ({n_frames} frames)")
    if aborted is not None:
        print(f"wbc push: error: {aborted}", file=sys.stderr)
        return 1
    if stopped_at is not None:
        print(f"wbc push: interrupted at t = {stopped_at:g} s of {duration:g} s", file=sys.stderr)
        return INTERRUPTED
    return 0

"""``wbc run``: a controller on a Franka Research 3 (or on wbc's own MuJoCo FR3), tracing the lab's circle."""

from __future__ import annotations

import json
import sys
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc import stacks
from wbc.apps.cli._common import finite, json_safe, nonnegative, positive
from wbc.exceptions import WbcError

if TYPE_CHECKING:
    import argparse

    from wbc.robot import Robot

#: The controllers ``wbc run`` offers: the push scenario's (the circle is its reference).
CONTROLLERS = stacks.names("push")


def add_parser(sub: Any) -> None:
    """Add ``wbc run`` to the subcommands."""
    from wbc.robots.fr3 import FR3_CIRCLE

    (center, radius, frequency) = FR3_CIRCLE
    p = sub.add_parser(
        "run",
        help="run a controller on a Franka Research 3 (libfranka), tracing the lab's circle",
        description="Connect to an FR3 through libfranka (pylibfranka, the 'franka' extra), bring the flange "
        "from where it stands onto the lab's circle (minimum-jerk lead-in), trace it with a controller at "
        "1 kHz and report the push scenario's figures plus the loop's (rate, missed cycles, the robot's "
        "errors). A real arm moves: without --yes the command only says what it would do. --mujoco runs the "
        "same plan in wbc's own MuJoCo model of the FR3 instead.",
    )
    where = p.add_mutually_exclusive_group(required=True)
    where.add_argument("--host", metavar="ADDRESS", help="the robot's address (its FCI, port 1337)")
    where.add_argument("--mujoco", action="store_true", help="run in wbc's MuJoCo FR3 instead of a robot")
    p.add_argument("--controller", choices=CONTROLLERS, default=None, help="control law (required to move)")
    p.add_argument(
        "--solver", default="proxsuite",
        help="QP solver for impedance/osc: proxsuite (native, warm-started) or a qpsolvers name (default: proxsuite)",
    )
    p.add_argument("--stiffness", "--kp", dest="kp", type=positive, default=1500.0,
                   help="the Cartesian task's stiffness [N/m] (--kp, its older name, still works) (default: 1500)")
    p.add_argument("--duration", type=positive, default=10.0, help="run time [s] (default: 10)")
    p.add_argument(
        "--center", type=finite, nargs=3, default=list(center), metavar=("X", "Y", "Z"),
        help=f"circle centre in the robot's base frame [m] (default: {' '.join(f'{c:g}' for c in center)})",
    )
    p.add_argument("--radius", type=nonnegative, default=radius, help=f"circle radius [m] (default: {radius:g})")
    p.add_argument("--frequency", type=finite, default=frequency, help=f"laps per second [Hz] (default: {frequency:g})")
    p.add_argument(
        "--q0", type=finite, nargs=7, default=None, metavar="Q",
        help="with --mujoco: the start configuration [rad] (default: the FR3's home)",
    )
    p.add_argument("--check", action="store_true", help="connect, read the state, report mode and errors; move nothing")
    p.add_argument("--yes", action="store_true", help="move the robot (a real arm moves)")
    p.add_argument("--recover", action="store_true", help="run the robot's automatic error recovery after an error")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    p.add_argument("--log", metavar="FILE.npz|FILE.csv", help="write every cycle to an .npz or .csv file")
    p.set_defaults(func=cmd_run)


def _check_args(args: argparse.Namespace) -> None:
    from wbc.apps.checks import check_output

    if args.log is not None and not str(args.log).endswith((".npz", ".csv")):
        msg = f"--log must name a .npz or .csv file, got {args.log!r}"
        raise WbcError(msg)
    check_output("--log", args.log)
    if args.mujoco and (args.check or args.recover or args.yes):
        msg = "--check, --recover and --yes are for a robot (--host), not --mujoco"
        raise WbcError(msg)
    if args.q0 is not None and not args.mujoco:
        msg = "--q0 sets the start of a --mujoco run; a robot starts where it stands"
        raise WbcError(msg)
    if not args.check and args.controller is None:
        msg = f"--controller is required to run (one of {', '.join(CONTROLLERS)})"
        raise WbcError(msg)


def _flange(robot: Robot, q: np.ndarray) -> np.ndarray:
    fid = robot.frame(robot.ee_frame)
    return robot.compute_state(q, np.zeros(robot.nv), (fid,)).frame(fid).position


def cmd_run(args: argparse.Namespace) -> int:
    """Run ``wbc run``."""
    from wbc.apps.cli.push import build_controller
    from wbc.apps.hardware.motion import LeadInCircle, circle_metrics
    from wbc.robots import fr3
    from wbc.solvers.registry import check_solver, not_realtime_reason
    from wbc.trajectory import Circle

    _check_args(args)
    check_solver(args.solver)
    why = not_realtime_reason(args.solver)
    if why:  # warned once, before anything moves: the robot's 1 kHz loop may miss its deadline
        print(f"wbc run: warning: the solver {args.solver!r} is not real-time ({why}); "
              "proxsuite or daqp-native hold the 1 ms period", file=sys.stderr)
    robot = fr3()
    circle = Circle(args.center, args.radius, args.frequency)
    if args.mujoco:
        return _run_mujoco(args, robot, circle)

    from wbc.apps.hardware import franka

    connection = franka.connect(args.host)
    status = franka.check(args.host, robot, connection)
    if args.check:
        _print_status(status, args.json)
        return 0
    if status["current_errors"] and not args.recover:
        msg = (f"the robot at {args.host} reports errors {status['current_errors']} (mode {status['robot_mode']}); "
               "clear them (--recover runs its error recovery) and try again")
        raise WbcError(msg)
    reference = LeadInCircle.from_start(circle, status["flange_m"])
    plan = (
        f"{args.controller} at Kp = {args.kp:g} N/m on the FR3 at {args.host}: flange from "
        f"{_xyz(status['flange_m'])} to {_xyz(circle(0.0)[0])} m in {reference.lead_in:.1f} s, then the circle "
        f"(r = {args.radius:g} m, {args.frequency:g} Hz) to t = {args.duration:g} s"
    )
    if not args.yes:
        print(f"wbc run: would move {plan}; add --yes to move the arm", file=sys.stderr)
        return 2
    print(f"wbc run: moving {plan}", file=sys.stderr)
    if status["current_errors"]:
        connection.automatic_error_recovery()
    controller = build_controller(args.controller, robot, reference, args.kp, args.solver, None)
    result = franka.run(robot, controller, reference, args.duration, connection, recover=args.recover)
    metrics = {"host": args.host, **circle_metrics(result.log, reference), **result.metrics()}
    if args.log:
        result.save(args.log)
    _report(args, metrics)
    if result.error is not None:
        print(f"wbc run: robot error ({result.error_kind}): {result.error}", file=sys.stderr)
        return 1
    return 0


def _run_mujoco(args: argparse.Namespace, robot: Robot, circle: Any) -> int:
    from wbc.apps.cli.push import build_controller
    from wbc.apps.hardware.motion import LeadInCircle, circle_metrics
    from wbc.apps.scenario import Push, Scenario, run

    q0 = robot.home.copy() if args.q0 is None else np.asarray(args.q0, dtype=float)
    if robot.joint_limit_violation(q0) > 0.0:
        msg = f"--q0 {q0.tolist()} is outside the FR3's joint ranges"
        raise WbcError(msg)
    reference = LeadInCircle.from_start(circle, _flange(robot, q0))
    controller = build_controller(args.controller, robot, reference, args.kp, args.solver, None)
    log = run(robot, controller, Scenario(
        reference=reference, push=Push(np.zeros(3), args.duration, 0.0), duration=args.duration, q0=q0,
    ))
    metrics = {"host": None, **circle_metrics(log, reference)}
    if args.log:
        log.save(args.log)
    _report(args, metrics)
    return 0


def _xyz(p: Any) -> str:
    return "(" + ", ".join(f"{float(a):.3f}" for a in p) + ")"


def _print_status(status: dict[str, Any], as_json: bool) -> None:
    if as_json:
        print(json.dumps(json_safe(status), allow_nan=False))
        return
    errors = ", ".join(status["current_errors"]) or "none"
    last = ", ".join(status["last_motion_errors"]) or "none"
    gravity = "reported" if status["gravity_reported"] else "not reported (zero: a simulator)"
    print(
        f"robot at {status['host']}: mode {status['robot_mode']}\n"
        f"  current errors                 {errors}\n"
        f"  last motion's errors           {last}\n"
        f"  joints [rad]                   {' '.join(f'{a:.3f}' for a in status['q'])}\n"
        f"  flange [m]                     {_xyz(status['flange_m'])}\n"
        f"  outside the joint ranges by    {status['joint_limit_violation_rad']:.4f} rad\n"
        f"  gravity vector                 {gravity}"
    )


def _report(args: argparse.Namespace, metrics: dict[str, Any]) -> None:
    if args.json:
        print(json.dumps(json_safe(metrics), allow_nan=False))
        return
    where = f"the robot at {args.host}" if args.host else "wbc's MuJoCo FR3"
    lines = [
        f"{metrics['controller']} at Kp = {args.kp:g} N/m on {where}, {metrics['steps']} cycles:",
        (f"  mean tracking error on the circle {metrics['mean_err_m'] * 1000:8.2f} mm "
         f"(from t = {metrics['error_window_s'][0]:.1f} s)"),
        f"  controller step p50 / p99        {metrics['step_us_p50']:8.1f} / {metrics['step_us_p99']:.1f} µs",
        f"  peak torque rate                 {metrics['max_tau_rate_nm_s']:8.1f} N·m/s",
        f"  QP failures                      {metrics['qp_failures']:8d}",
    ]
    if args.host:
        lines += [
            (f"  loop rate (wall clock)           {metrics['loop_rate_hz']:8.1f} Hz "
             f"(robot clock {metrics['robot_rate_hz']:.1f} Hz)"),
            (f"  missed cycles                    {metrics['missed_cycles']:8d} "
             f"(longest run {metrics['max_consecutive_missed']})"),
            f"  communication aborts / reflexes  {metrics['communication_aborts']:8d} / {metrics['reflexes']}",
            f"  loop's real-time priority        {metrics['realtime_priority'] or 'none (SCHED_OTHER)':>8}",
            f"  robot error                      {metrics['robot_error'] or 'none'}",
        ]
    if args.log:
        lines.append(f"  log written to {args.log}")
    print("\n".join(lines))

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
        help="trace the lab's circle for minutes under random pushes (10-120 N) and random target jumps",
        description="Trace the lab's circle (r = 0.10 m, 0.25 Hz) with a QP stack while a seeded random "
        "schedule pushes the hand (random direction, 10 to 120 N, random start and length) and moves the "
        "circle's centre by up to 5 cm; print NaN steps, torque over its limit, torque rate, joint range "
        "excursions, fallback levels and the fraction of pushes under 60 N recovered within 2 s.",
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
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    p.add_argument(
        "--log", metavar="FILE.npz",
        help="write every step, the schedule and the per-push records to an .npz file",
    )
    p.set_defaults(func=cmd_soak)


def cmd_soak(args: argparse.Namespace) -> int:
    """Run ``wbc soak``."""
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

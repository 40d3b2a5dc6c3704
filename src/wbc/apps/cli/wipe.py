"""``wbc wipe``: press a tool on the table and wipe the lab's circle with a set normal force."""

from __future__ import annotations

import json
import sys
from typing import TYPE_CHECKING, Any

from wbc.apps.cli._common import finite, integer, json_safe, positive
from wbc.apps.wipe import CONTROLLERS, MAX_FORCE
from wbc.exceptions import WbcError

if TYPE_CHECKING:
    import argparse

    from wbc.apps import wipe
    from wbc.apps.scenario import RunAborted


def add_parser(sub: Any) -> None:
    p = sub.add_parser(
        "wipe",
        help="wipe the lab's circle on a table with a set normal force (hybrid force/motion control)",
        description="Approach the table from above, make contact, ramp the normal force to its target, "
        "trace the lab's circle on the table while pressing, lift off; print the normal-force error, "
        "the peak force, the in-plane path error, the time out of contact, torques and QP failures.",
    )
    p.add_argument(
        "--force", type=positive, default=10.0,
        help=f"normal force to press with [N], in (1, {MAX_FORCE:g}] (default: 10)",
    )
    p.add_argument(
        "--controller", default="hybrid", choices=CONTROLLERS,
        help="hybrid: HybridForceTask (force along the normal, motion in the plane); impedance: a 6-D "
        "OSC impedance whose target lies force/stiffness below the surface (default: hybrid)",
    )
    p.add_argument("--laps", type=integer(1), default=2, help="laps at constant speed, >= 1 (default: 2)")
    p.add_argument("--radius", type=positive, default=0.10, help="circle radius [m] (default: 0.10)")
    p.add_argument("--frequency", type=positive, default=0.25, help="laps per second [Hz] (default: 0.25)")
    p.add_argument(
        "--stiffness", "--kp", dest="stiffness", type=positive, default=1500.0,
        help="motion stiffness in the plane, and the impedance's normal stiffness [N/m] (default: 1500)",
    )
    p.add_argument(
        "--surface-error", type=finite, default=0.0, metavar="M",
        help="height the controller believes the table top is at minus its true height [m], "
        "within ±0.02 (default: 0)",
    )
    p.add_argument(
        "--solver", default="proxsuite",
        help="QP solver: proxsuite (native) or a qpsolvers name (default: proxsuite)",
    )
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    p.add_argument("--log", metavar="FILE.npz", help="write every step to an .npz file")
    p.set_defaults(func=cmd_wipe)


def cmd_wipe(args: argparse.Namespace) -> int:
    """Run ``wbc wipe``."""
    from wbc.apps import wipe

    if args.log is not None and not str(args.log).endswith(".npz"):
        msg = f"--log must name a .npz file, got {args.log!r}"
        raise WbcError(msg)
    from wbc.apps.checks import check_output

    check_output("--log", args.log)
    scenario = wipe.WipeScenario(
        force=args.force, controller=args.controller, laps=args.laps, radius=args.radius,
        frequency_hz=args.frequency, stiffness=args.stiffness, surface_error=args.surface_error,
        solver=args.solver,
    )
    from wbc.apps.cli._common import INTERRUPTED, interruptible
    from wbc.apps.runner import StopRequest
    from wbc.apps.scenario import RunAborted

    from wbc.apps.cli.push import PROGRESS_FROM_S
    from wbc.apps.runner import Progress

    stop = StopRequest()
    hooks: list[Any] = [stop]
    progress = None
    if scenario.nominal_duration >= PROGRESS_FROM_S or sys.stderr.isatty():
        from wbc.robots.panda import DEFAULT_TIMESTEP

        progress = Progress(sys.stderr, max(1, round(scenario.nominal_duration / DEFAULT_TIMESTEP)), "wbc wipe")
        hooks.append(progress)
    try:
        with interruptible(stop.request):  # Ctrl-C: the run stops at the next step, what ran is reported
            log = wipe.run_wipe(scenario, hooks=hooks)
    except RunAborted as error:  # the controller or a callback raised mid-run: what ran, kept
        return _cut_short(args, error.log, error)
    finally:
        if progress is not None:
            progress.close()
    if log.stopped_at is not None:
        _cut_short(args, log)
        return INTERRUPTED
    m = log.metrics()
    if args.log:
        log.save(args.log)
    if args.json:
        print(json.dumps(json_safe(m), allow_nan=False))
        return 0
    torques = " ".join(f"{a:.1f}/{b:.0f}" for a, b in zip(m["max_abs_tau_nm"], m["tau_limit_nm"]))
    print(
        f"{args.controller} wipe at {m['force_target_n']:g} N, {m['laps']} laps of r = {m['radius_m']:g} m "
        f"at {m['frequency_hz']:g} Hz (surface error {m['surface_error_m'] * 1000:g} mm):\n"
        f"  contact at {m['t_contact_s']:.3f} s, force at target from {m['t_force_reached_s']:.3f} s\n"
        f"  normal force RMSE                 {m['force_rmse_n']:8.3f} N "
        f"({m['force_rmse_n'] / m['force_target_n'] * 100:.1f} % of the target; "
        f"mean {m['force_mean_n']:.3f} N)\n"
        f"  largest normal force              {m['force_max_n']:8.3f} N at {m['force_max_t_s']:.3f} s\n"
        f"  in-plane path error rms / max     {m['path_err_rms_m'] * 1000:8.3f} / "
        f"{m['path_err_max_m'] * 1000:.3f} mm\n"
        f"  out of contact during the laps    {m['contact_lost_s']:8.3f} s\n"
        f"  sensor vs contact force, max      {m['sensor_err_n']:8.4f} N "
        f"({m['sensor_rel_err'] * 100:.3f} %)\n"
        f"  peak |tau| / limit                {torques} N·m ({m['tau_over_limit_steps']} steps over)\n"
        f"  QP failures / degraded steps      {m['qp_failures']:8d} / {m['degraded_steps']}\n"
        f"  controller step p50 / p99         {m['step_us_p50']:8.1f} / {m['step_us_p99']:.1f} µs"
    )
    if args.log:
        print(f"  log written to {args.log}")
    return 0


def _cut_short(args: argparse.Namespace, log: wipe.WipeLog, error: RunAborted | None = None) -> int:
    """Report a wipe stopped by an error or by Ctrl-C: the figures of the steps run, the log, one line on stderr."""
    m = log.metrics()
    if args.log and len(log.t):
        log.save(args.log)
    at = error.t if error is not None else log.stopped_at
    why = "stopped by an error" if error is not None else "interrupted"
    if args.json:
        print(json.dumps(json_safe(m), allow_nan=False))
    elif len(log.t):
        contact = "no contact" if m["t_contact_s"] is None else f"contact at {m['t_contact_s']:.3f} s"
        torques = " ".join(f"{a:.1f}/{b:.0f}" for a, b in zip(m["max_abs_tau_nm"], m["tau_limit_nm"]))
        print(
            f"{args.controller} wipe at {m['force_target_n']:g} N, {why} at t = {at:g} s "
            f"in the {m['phase_reached']} phase ({m['steps']} steps):\n"
            f"  {contact}; largest normal force {m['force_max_n']:.3f} N at {m['force_max_t_s']:.3f} s\n"
            f"  peak |tau| / limit                {torques} N·m ({m['tau_over_limit_steps']} steps over)\n"
            f"  QP failures / degraded steps      {m['qp_failures']:8d} / {m['degraded_steps']}\n"
            f"  controller step p50 / p99         {m['step_us_p50']:8.1f} / {m['step_us_p99']:.1f} µs"
        )
        if args.log:
            print(f"  log written to {args.log}")
    if error is not None:
        print(f"wbc wipe: error: {error}", file=sys.stderr)
        return 1
    print(f"wbc wipe: interrupted at t = {at:g} s in the {m['phase_reached']} phase" if len(log.t)
          else "wbc wipe: interrupted before the first step; nothing to report", file=sys.stderr)
    return 130

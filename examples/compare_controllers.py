"""The controllers compared side by side on the lab's push scenario, stiff and compliant.

Five controllers run the push scenario (the lab's circle r = 0.10 m at 0.25 Hz centred at
(0.4, 0, 0.5) m, start at the lab's home, 30 N along +x on the hand from 3 s for 1 s, 8 s)
at Kp = 1500 and 200 N/m:

- ``jt``: the lab's J^T impedance law, :class:`wbc.baselines.JTImpedance`;
- ``impedance`` (QP): the same law as a QP with torque and joint limits,
  :func:`wbc.stacks.impedance_controller`;
- ``osc-closed-form``: Khatib's OSC with a null-space posture, :class:`wbc.baselines.ClosedFormOSC`;
- ``osc`` (QP): the same law as a prioritised QP with limits, :func:`wbc.stacks.osc_controller`;
- ``mink-ik``: the kinematic pipeline users often pick instead, mink differential IK for a
  joint reference tracked by a joint PD with gravity compensation,
  :class:`wbc.baselines.MinkIKPD`. Its joint stiffness is uniform, chosen so that the flange's
  stiffness along the push (+x), at the circle's start configuration, is the same Kp
  (:func:`wbc.baselines.mink_ik.matching_joint_stiffness`); its damping is critical per joint.

The figures of merit, per run:

- ``mean err``: mean |x - x_d| from 1 s (after the start-up from the home) to the push start;
- ``peak disp``: largest |x - x_d| in the push window [3 s, 4 s);
- ``peak |F|``: largest commanded Cartesian force in the push window (the IK pipeline commands
  none: n/a);
- ``recovery``: time after the push ends until the flange is back within 5 mm *of the path* and
  stays there. Precisely: with d(t) the distance from the flange to the circle as a curve
  (sqrt((rho - r)^2 + (z - z_c)^2), rho the horizontal distance to the circle's axis), the
  recovery time is t_r - t_end, where t_end is the push's end and t_r the earliest logged
  t >= t_end such that d(s) <= 5 mm at every logged s >= t (to the end of the run); 0 if d
  stays within 5 mm from t_end on, "never" if d > 5 mm at the run's last step. ``to x_d``
  is the same with |x - x_d(t)|, the distance to the moving reference point;
- ``peak |tau|``: largest commanded |tau_i| over the joints in the push window [N·m], and
  ``max |tau|/lim``, the largest |tau_i| / tau_max_i over the whole run (start-up included);
- ``p50``: median controller compute time per step [µs] (machine-dependent; run on a shared
  machine).

It prints the table (Markdown) and writes ``compare_controllers.png``.

Run from the repository root::

    python examples/compare_controllers.py [--out-dir figures] [--duration 8] [--solver proxsuite]
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure  # no pyplot: no GUI backend, never a window

from wbc.baselines import ClosedFormOSC, JTImpedance, MinkIKPD
from wbc.baselines.mink_ik import matching_joint_stiffness
from wbc.ik import solve_position_ik
from wbc.robots import panda
from wbc.apps.scenario import Push, RunLog, Scenario, run
from wbc.solve import available_solvers
from wbc.stacks import impedance_controller, osc_controller
from wbc.trajectory import Circle

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.robot import Robot

KPS = (1500.0, 200.0)  # the lab's stiff and compliant stiffness [N/m]
CONTROLLERS = ("jt", "impedance", "osc-closed-form", "osc", "mink-ik")
LABELS = {
    "jt": "J^T law (lab), closed form",
    "impedance": "impedance, QP",
    "osc-closed-form": "OSC, closed form",
    "osc": "OSC, QP",
    "mink-ik": "mink IK + joint PD",
}
STYLES: dict[str, dict[str, Any]] = {
    "jt": {"color": "C0", "lw": 2.6},
    "impedance": {"color": "navy", "lw": 1.1, "ls": (0, (4, 3))},  # on top of jt: the QP is the same law
    "osc-closed-form": {"color": "C1", "lw": 2.6},
    "osc": {"color": "k", "lw": 1.1, "ls": (0, (4, 3))},  # on top of osc-closed-form
    "mink-ik": {"color": "C2", "lw": 1.6},
}
RECOVERY_BAND_M = 0.005  # "back within 5 mm"
SETTLE_S = 1.0  # the start-up transient from the home (RunLog.metrics() skips it too)
FIGURE = "compare_controllers.png"


def distance_to_circle(x: np.ndarray, circle: Circle) -> np.ndarray:
    """Distance from each point to the circle as a curve, shape ``(T,)`` [m].

    Args:
        x: Points, shape ``(T, 3)`` [m].
        circle: The horizontal circle.
    """
    rel = x - circle.center
    rho = np.hypot(rel[:, 0], rel[:, 1])
    return np.hypot(rho - circle.radius, rel[:, 2])


def recovery_time(t: np.ndarray, distance: np.ndarray, t_end: float, band: float = RECOVERY_BAND_M) -> float:
    """Time after ``t_end`` until ``distance`` enters the band for good [s]; inf if it never does.

    ``t_r`` is the earliest logged ``t >= t_end`` with ``distance <= band`` at
    every logged time from ``t_r`` to the end; the result is ``t_r - t_end``
    (0 when the distance stays in the band from ``t_end`` on).
    """
    after = t >= t_end
    if not after.any():
        return math.nan
    d = distance[after]
    outside = np.nonzero(d > band)[0]
    if outside.size == 0:
        return 0.0
    last = outside[-1]
    if last == d.size - 1:
        return math.inf
    return float(t[after][last + 1] - t_end)


def make(name: str, robot: Robot, circle: Circle, kp: float, solver: str, q_path: np.ndarray) -> Any:
    """The controller ``name`` at Cartesian stiffness ``kp`` [N/m]."""
    if name == "jt":
        return JTImpedance(robot, circle, stiffness=kp)
    if name == "impedance":
        return impedance_controller(robot, circle, kp, solver)
    if name == "osc-closed-form":
        return ClosedFormOSC(robot, circle, stiffness=kp)
    if name == "osc":
        return osc_controller(robot, circle, kp, solver)
    if name == "mink-ik":
        return MinkIKPD(robot, circle, joint_stiffness=matching_joint_stiffness(robot, kp, q_path))
    msg = f"unknown controller {name!r}"
    raise ValueError(msg)


def run_all(duration: float, solver: str, kps: Sequence[float], push: Push) -> dict[tuple[float, str], RunLog]:
    """Every controller at every stiffness, on the push scenario."""
    robot = panda()
    circle = Circle()
    q_path = solve_position_ik(robot, circle(0.0)[0])  # the circle's start, for the IK gains
    scenario = Scenario(reference=circle, push=push, duration=duration)
    logs = {}
    for kp in kps:
        for name in CONTROLLERS:
            print(f"Running {name} at Kp = {kp:g} N/m ...", file=sys.stderr, flush=True)
            controller = make(name, robot, circle, kp, solver, q_path)
            log = run(robot, controller, scenario)
            if name == "mink-ik":
                log.meta["joint_stiffness"] = float(controller.joint_stiffness[0])
            logs[kp, name] = log
    return logs


def figures_of_merit(log: RunLog, circle: Circle) -> dict[str, float]:
    """The table's numbers for one run (SI units; see the module docstring)."""
    m = log.metrics()
    push = log.window(log.push.start, log.push.end)
    tau_push = np.abs(log.tau[push])
    return {
        "mean_err_m": m["mean_err_m"],
        "peak_disp_m": m["peak_disp_m"],
        "peak_force_n": m["peak_force_n"],
        "recovery_path_s": recovery_time(log.t, distance_to_circle(log.x, circle), log.push.end),
        "recovery_ref_s": recovery_time(log.t, log.error, log.push.end),
        "peak_tau_push_nm": float(tau_push.max()) if tau_push.size else math.nan,
        "max_tau_ratio": float(np.max(np.abs(log.tau) / log.tau_limit)),
        "p50_us": m["step_us_p50"],
        "qp_failures": m["qp_failures"],
    }


def _ms(seconds: float) -> str:
    if math.isnan(seconds):
        return "n/a"
    return "never" if math.isinf(seconds) else f"{seconds * 1000:.0f}"


def table(logs: dict[tuple[float, str], RunLog], circle: Circle) -> str:
    """The Markdown table, one row per (Kp, controller)."""
    lines = [
        "| Kp [N/m] | controller | mean err 1 s → push [mm] | peak disp in push [mm] | peak \\|F\\| in push [N] "
        "| recovery to path [ms] | recovery to x_d [ms] | peak \\|tau\\| in push [N·m] | max \\|tau\\|/limit, run "
        "| p50 [µs] |",
        "| ---: | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |",
    ]
    for (kp, name), log in logs.items():
        f = figures_of_merit(log, circle)
        force = "n/a" if math.isnan(f["peak_force_n"]) else f"{f['peak_force_n']:.1f}"
        label = f"`{name}`"
        if name == "mink-ik":
            label += f" (K_j = {log.meta['joint_stiffness']:.1f} N·m/rad)"
        lines.append(
            f"| {kp:g} | {label} | {f['mean_err_m'] * 1000:.3f} | {f['peak_disp_m'] * 1000:.1f} | {force} "
            f"| {_ms(f['recovery_path_s'])} | {_ms(f['recovery_ref_s'])} | {f['peak_tau_push_nm']:.1f} "
            f"| {f['max_tau_ratio']:.2f} | {f['p50_us']:.0f} |"
        )
    return "\n".join(lines) + "\n"


def plot(logs: dict[tuple[float, str], RunLog], circle: Circle, path: Path) -> None:
    """Top: tracking error against time; bottom: distance to the path around the push. One column per Kp."""
    kps = list(dict.fromkeys(kp for kp, _ in logs))
    fig = Figure(figsize=(7.5 * len(kps), 10), layout="constrained")
    axes = np.atleast_2d(fig.subplots(2, len(kps), squeeze=False))
    push = next(iter(logs.values())).push
    push_n = float(np.linalg.norm(push.force))
    for col, kp in enumerate(kps):
        ax_e, ax_d = axes[0, col], axes[1, col]
        for ax in (ax_e, ax_d):
            ax.axvspan(push.start, push.end, color="red", alpha=0.10,
                       label=f"push, {push_n:g} N along +x" if ax is ax_e else None)
            ax.grid(alpha=0.3, which="both")
            ax.set_yscale("log")
            ax.set_xlabel("time t [s]")
        t_end = 0.0
        for name in CONTROLLERS:
            if (kp, name) not in logs:
                continue
            log = logs[kp, name]
            t_end = float(log.t[-1])
            ax_e.plot(log.t, np.maximum(log.error * 1000, 1e-4), **STYLES[name], label=LABELS[name])
            d_mm = distance_to_circle(log.x, circle) * 1000
            window = log.t >= max(0.0, push.start - 0.5)
            ax_d.plot(log.t[window], np.maximum(d_mm[window], 1e-4), **STYLES[name], label=LABELS[name])
            rec = recovery_time(log.t, d_mm / 1000, push.end)
            if math.isfinite(rec) and rec > 0:
                ax_d.plot(push.end + rec, RECOVERY_BAND_M * 1000, marker="o", ms=7, mfc="none",
                          mec=STYLES[name]["color"], mew=1.6, ls="none")
        ax_e.axhline(push_n / kp * 1000, color="red", ls=":", lw=1.2, label="static deflection F/Kp")
        ax_e.set_xlim(0, t_end)
        ax_e.set_ylim(1e-3, 1e3)
        ax_e.set_ylabel("tracking error |x - x_d| [mm], log scale")
        ax_e.set_title(f"Kp = {kp:g} N/m (F/Kp = {push_n / kp * 1000:.0f} mm): distance to the reference point")
        ax_d.axhline(RECOVERY_BAND_M * 1000, color="0.3", ls="--", lw=1.2, label="5 mm band")
        ax_d.plot([], [], marker="o", mfc="none", mec="0.3", ls="none", label="recovery: back in the band for good")
        ax_d.set_xlim(max(0.0, push.start - 0.5), t_end)
        ax_d.set_ylim(1e-3, 1e3)
        ax_d.set_ylabel("distance to the path d(t) [mm], log scale")
        ax_d.set_title(f"Kp = {kp:g} N/m: distance to the circle (the path), from the push on")
    handles, labels = [], []
    for ax in (axes[0, 0], axes[1, 0]):
        for handle, label in zip(*ax.get_legend_handles_labels()):
            if label not in labels:
                handles.append(handle)
                labels.append(label)
    fig.legend(handles, labels, loc="outside lower center", ncols=5, fontsize=9)
    fig.suptitle(
        "Controllers on the lab's push scenario: J^T law, QP impedance, OSC (closed form and QP), "
        "mink IK + joint PD"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=100)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse the command line."""
    parser = argparse.ArgumentParser(
        prog="compare_controllers.py",
        description="The J^T law, QP impedance, closed-form and QP OSC, and mink IK + joint PD "
        "on the lab's push scenario at Kp = 1500 and 200 N/m.",
    )
    parser.add_argument("--out-dir", type=Path, default=Path("figures"), help="where the figure goes")
    parser.add_argument("--duration", type=float, default=8.0, help="simulated time per run [s] (default: 8)")
    parser.add_argument("--push-start", type=float, default=3.0, help="push start [s] (default: 3)")
    parser.add_argument("--push-duration", type=float, default=1.0, help="push length [s] (default: 1)")
    parser.add_argument("--kps", type=float, nargs="+", default=list(KPS),
                        help="Cartesian stiffnesses [N/m] (default: 1500 200)")
    parser.add_argument("--solver", default="proxsuite", choices=available_solvers(), help="QP solver")
    parser.add_argument("--table", type=Path, help="also write the Markdown table to this file")
    parser.add_argument("--headless", action="store_true", help="accepted; the script never opens a window")
    args = parser.parse_args(argv)
    end = args.push_start + args.push_duration
    if not all(math.isfinite(v) for v in (args.duration, args.push_start, args.push_duration)):
        parser.error("--duration, --push-start and --push-duration must be finite")
    if args.push_start < 0 or args.push_duration <= 0 or args.duration <= end:
        parser.error(f"need push start >= 0, push duration > 0 and --duration > the push's end ({end:g} s)")
    if not all(math.isfinite(k) and k > 0 for k in args.kps):
        parser.error("--kps must be positive numbers [N/m]")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run every controller at every stiffness, print the table, write the figure."""
    args = parse_args(argv)
    push = Push(start=args.push_start, duration=args.push_duration)
    logs = run_all(args.duration, args.solver, args.kps, push)
    circle = Circle()
    text = table(logs, circle)
    print(text, end="")
    if args.table is not None:
        args.table.parent.mkdir(parents=True, exist_ok=True)
        args.table.write_text(text)
    path = args.out_dir / FIGURE
    plot(logs, circle, path)
    print(f"\nWrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Day 6 side quest on wbc: full operational-space control against the lab's J^T law.

The lab's side quest: build the task-space inertia Lambda = (J M^-1 J^T)^-1, command
tau = J^T Lambda (xdd_des - Jdot qd) + null-space term, and compare its tracking with the
lab's tau = J^T F - K_q qd + h. Three controllers run the lab's push scenario (circle
r = 0.10 m at 0.25 Hz, 30 N along +x on the hand from 3 s for 1 s) at Kp = 1500 and 200 N/m:

- ``jt``: the lab's law, :class:`wbc.baselines.JTImpedance`;
- ``osc-closed-form``: Khatib's law with a null-space posture, :class:`wbc.baselines.ClosedFormOSC`;
- ``osc``: the same law as a prioritised QP with torque and joint limits,
  :func:`wbc.stacks.osc_controller` (OSC at level 0, posture at level 1).

It prints one table (tracking error before the push, peak displacement and commanded force in
the push, torques, compute time), how closely the QP reproduces the closed form, and writes
``day6_side_quest_osc.png`` (tracking error against time, and the xy paths).

Run from the repository root::

    python examples/day6_side_quest_osc.py [--out-dir figures] [--duration 8] [--solver proxsuite]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
from matplotlib.figure import Figure  # no pyplot: no GUI backend, never a window

from wbc.baselines import ClosedFormOSC, JTImpedance
from wbc.robots import panda
from wbc.apps.scenario import Push, RunLog, Scenario, run
from wbc.solve import available_solvers
from wbc.stacks import osc_controller
from wbc.trajectory import Circle

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.robot import Robot

KPS = (1500.0, 200.0)  # the lab's stiff and compliant stiffness [N/m]
CONTROLLERS = ("jt", "osc-closed-form", "osc")
LABELS = {
    "jt": "J^T law (lab)",
    "osc-closed-form": "OSC, closed form (Khatib)",
    "osc": "OSC, QP (level 0 OSC, level 1 posture, limits)",
}
STYLES = {
    "jt": {"color": "C0", "lw": 1.6},
    "osc-closed-form": {"color": "C1", "lw": 2.8},
    "osc": {"color": "k", "lw": 1.2, "ls": (0, (4, 3))},  # dashed on top: the closed form shows through
}
FIGURE = "day6_side_quest_osc.png"
SETTLE_S = 1.0  # start-up transient from the home pose (RunLog.metrics() also skips it)
BIND_TOL = 1e-6  # |tau| within this of its limit counts as the limit binding [N·m]


def make(name: str, robot: Robot, circle: Circle, kp: float, solver: str) -> Any:
    """The controller ``name`` at stiffness ``kp`` [N/m]."""
    if name == "jt":
        return JTImpedance(robot, circle, stiffness=kp)
    if name == "osc-closed-form":
        return ClosedFormOSC(robot, circle, stiffness=kp)
    # The closed-form laws have no torque-rate band (the motors clip only the torque): the
    # QP runs without one too, so what is compared is the law, under the same actuation.
    return osc_controller(robot, circle, kp, solver, torque_rate=None)


def run_all(duration: float, solver: str) -> dict[tuple[float, str], RunLog]:
    """Every controller at every stiffness, on the lab's push scenario."""
    robot = panda()
    circle = Circle()
    scenario = Scenario(reference=circle, push=Push(), duration=duration)
    logs = {}
    for kp in KPS:
        for name in CONTROLLERS:
            print(f"Running {name} at Kp = {kp:g} N/m ...", flush=True)
            logs[kp, name] = run(robot, make(name, robot, circle, kp, solver), scenario)
    return logs


def print_table(logs: dict[tuple[float, str], RunLog]) -> None:
    """One row per (Kp, controller)."""
    head = (
        f"{'Kp [N/m]':>8}  {'controller':<16}{'mean err [mm]':>15}{'peak disp [mm]':>16}{'peak |F| [N]':>14}"
        f"{'max |tau| [N·m]':>17}{'max |tau|/lim':>15}{'steps > lim':>13}{'p50 [µs]':>10}"
    )
    print("\nLab push scenario, tracking error from 1 s to the push start, peaks in the push:")
    print(head)
    for (kp, name), log in logs.items():
        m = log.metrics()
        ratio = np.abs(log.tau) / log.tau_limit
        print(
            f"{kp:>8g}  {name:<16}{m['mean_err_m'] * 1000:>15.3f}{m['peak_disp_m'] * 1000:>16.1f}"
            f"{m['peak_force_n']:>14.1f}{np.max(np.abs(log.tau)):>17.1f}{ratio.max():>15.2f}"
            f"{m['tau_over_limit_steps']:>13d}{m['step_us_p50']:>10.0f}"
        )


def compare_qp_closed_form(logs: dict[tuple[float, str], RunLog]) -> None:
    """How far the QP OSC run is from the closed-form OSC run, step by step."""
    print("\nQP OSC vs closed-form OSC (the same law; they can differ by solver tolerance and where")
    print("the torque limits bind: the QP keeps |tau| within them, the motors clip the closed form):")
    for kp in KPS:
        qp, cf = logs[kp, "osc"], logs[kp, "osc-closed-form"]
        dtau = np.max(np.abs(qp.tau - cf.tau), axis=1)
        dx = np.linalg.norm(qp.x - cf.x, axis=1)
        dq = np.max(np.abs(qp.q - cf.q), axis=1)
        late = qp.t >= SETTLE_S
        binds = np.any(np.abs(qp.tau) >= qp.tau_limit - BIND_TOL, axis=1)
        binds |= np.any(np.abs(cf.tau) > cf.tau_limit, axis=1)
        until = "no torque limit binds"
        if binds.any():
            until = f"torque limits bind until t = {qp.t[binds].max():.3f} s"
        print(
            f"  Kp = {kp:g} N/m: max |tau_qp - tau_cf| = {dtau.max():.2e} N·m (whole run), "
            f"{dtau[late].max():.2e} N·m (t >= {SETTLE_S:g} s); "
            f"max |x_qp - x_cf| = {dx.max():.2e} m (whole run), "
            f"{dx[late].max():.2e} m (t >= {SETTLE_S:g} s); "
            f"{until}; max |q_qp - q_cf| at t = {SETTLE_S:g} s: {dq[late][0]:.2e} rad"
        )


def print_claim(logs: dict[tuple[float, str], RunLog]) -> None:
    """The side quest's claim: OSC tracks at under half the J^T law's error, at the same Kp."""
    print("\nClaim: OSC's mean error from 1 s to the push is under half the J^T law's at the same Kp.")
    for kp in KPS:
        jt = logs[kp, "jt"].metrics()["mean_err_m"]
        for name in ("osc-closed-form", "osc"):
            ratio = logs[kp, name].metrics()["mean_err_m"] / jt
            verdict = "holds" if ratio < 0.5 else "DOES NOT HOLD"
            print(f"  Kp = {kp:g} N/m, {name:<16} mean err / J^T's = {ratio:.4f}: {verdict}")


def plot(logs: dict[tuple[float, str], RunLog], path: Path) -> None:
    """Tracking error against time (top) and xy paths (bottom), one column per stiffness."""
    fig = Figure(figsize=(14, 11), layout="constrained")
    axes = fig.subplots(2, len(KPS))
    push = next(iter(logs.values())).push
    for col, kp in enumerate(KPS):
        ax_e, ax_xy = axes[0, col], axes[1, col]
        push_n = np.linalg.norm(push.force)
        ax_e.axvspan(push.start, push.end, color="red", alpha=0.12, label=f"push, {push_n:g} N along +x")
        static_mm = push_n / kp * 1000
        ax_e.axhline(static_mm, color="red", ls=":", label=f"static deflection F/Kp = {static_mm:.0f} mm")
        for name in CONTROLLERS:
            log = logs[kp, name]
            err_mm = log.error * 1000
            mean_mm = log.metrics()["mean_err_m"] * 1000
            label = f"{LABELS[name]}: mean {mean_mm:.3g} mm, 1 s to push"
            ax_e.plot(log.t, err_mm, **STYLES[name], label=label)
        ax_e.set_yscale("log")
        ax_e.set_ylim(1e-4, 1e3)  # the decades below 1e-2 mm stay empty: room for the legend
        ax_e.set_xlim(0, log.t[-1])
        ax_e.set_xlabel("time t [s]")
        ax_e.set_ylabel("tracking error |x - x_des| [mm] (log scale)")
        ax_e.set_title(f"Kp = {kp:g} N/m: tracking error, J^T law vs OSC (closed form and QP)")
        ax_e.grid(alpha=0.3, which="both")
        ax_e.legend(fontsize=8.5, loc="lower right")

        first = logs[kp, CONTROLLERS[0]]
        ax_xy.plot(first.x_des[:, 0], first.x_des[:, 1], color="0.5", ls="--", lw=1, label="target circle")
        for name in CONTROLLERS:
            log = logs[kp, name]
            after = log.t >= SETTLE_S
            ax_xy.plot(log.x[after, 0], log.x[after, 1], **STYLES[name], label=LABELS[name])
            pushed = log.window(push.start, push.end)
            ax_xy.plot(log.x[pushed, 0], log.x[pushed, 1], color="red", lw=8, alpha=0.25, zorder=1,
                       solid_capstyle="butt", label="during the push" if name == CONTROLLERS[-1] else None)
        ax_xy.set_aspect("equal", adjustable="datalim")
        ax_xy.set_xlabel("x [m]")
        ax_xy.set_ylabel("y [m]")
        ax_xy.set_title(
            f"Kp = {kp:g} N/m: flange path (top view) from t = {SETTLE_S:g} s (after the start-up)"
        )
        ax_xy.grid(alpha=0.3)
    handles, labels = axes[1, 0].get_legend_handles_labels()  # the same curves in both xy panels
    fig.legend(handles, labels, loc="outside lower center", ncols=3, fontsize=9)
    fig.suptitle(
        "Day 6 side quest: the lab's J^T law vs operational-space control (closed form and QP), "
        "lab's circle under a 1 s push"
    )
    fig.savefig(path, dpi=110)


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse the command line."""
    parser = argparse.ArgumentParser(
        prog="day6_side_quest_osc.py",
        description="Day 6 side quest: J^T law vs closed-form OSC vs QP OSC at Kp = 1500 and 200 N/m.",
    )
    parser.add_argument("--out-dir", type=Path, default=Path("figures"), help="where the figure goes")
    parser.add_argument("--duration", type=float, default=8.0, help="simulated time per run [s] (default: 8)")
    parser.add_argument("--solver", default="proxsuite", choices=available_solvers(), help="QP solver")
    parser.add_argument("--headless", action="store_true", help="accepted; the script never opens a window")
    args = parser.parse_args(argv)
    if not np.isfinite(args.duration) or args.duration <= Push().end:
        parser.error(f"--duration must be more than the push's end ({Push().end:g} s), got {args.duration:g}")
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run the six runs, print the table and the comparisons, write the figure."""
    args = parse_args(argv)
    logs = run_all(args.duration, args.solver)
    print_table(logs)
    compare_qp_closed_form(logs)
    print_claim(logs)
    args.out_dir.mkdir(parents=True, exist_ok=True)
    path = args.out_dir / FIGURE
    plot(logs, path)
    print(f"\nWrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

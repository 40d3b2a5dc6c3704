"""Day 6 lab on wbc: task-space J^T impedance on the Panda, stiff vs compliant, under a push.

The Panda traces the lab's circle (r = 0.10 m, 0.25 Hz, centre (0.4, 0, 0.5) m)
with :class:`wbc.baselines.JTImpedance`, once stiff (Kp = 1500 N/m) and once
compliant (Kp = 200 N/m), while 30 N push the hand along +x from 3 s to 4 s.
Everything physical happens in :func:`wbc.apps.scenario.run`; this script prints
the lab's lines, draws the lab's two figures, compares the numbers with the
ones the lab expects, and checks them against a spring-damper model built
from the robot's operational-space inertia at the instant the push starts.

Run from the repository root::

    python examples/day6_impedance.py [--out-dir figures] [--metrics-csv PATH] [--duration 8]
"""

from __future__ import annotations

import argparse
import datetime
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure  # no pyplot: no GUI backend, never a window

from wbc.baselines import JTImpedance
from wbc.robots import PANDA_JOINT_DAMPING
from wbc.robots import panda
from wbc.apps.scenario import Push, RunLog, Scenario, run
from wbc.trajectory import Circle

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.robot import Robot

#: (key, name in the lab's console line, Kp [N/m]), in the lab's order.
REGIMES = (("stiff", "STIFF", 1500.0), ("compliant", "COMPLIANT", 200.0))

#: The lab's expected console numbers: (peak disp [m], peak |F| [N]). Shown for comparison only.
LAB_EXPECTED = {"stiff": (0.018, 24.3), "compliant": (0.071, 14.2)}

#: Names the lab uses in its metrics.csv rows.
CSV_NAMES = {
    "stiff": ("day6_imped_stiff", "impedance_stiff", "kp1500"),
    "compliant": ("day6_imped_comp", "impedance_compliant", "kp200"),
}

FIGURES = ("day6_circle_tracking.png", "day6_force_vs_disp.png")
TRANSIENT_S = 1.0  # start-up transient, drawn apart (RunLog.metrics() also skips it)


@dataclass
class Analysis:
    """The measured push response next to spring-damper models of it (SI units).

    ``u`` is the push direction. Displacements are along ``u`` unless named
    ``metric`` (the lab's ``|x - x_des|``).
    """

    metric: float  # peak |x - x_des| over the push window (the lab's number)
    peak_along: float  # peak (x - x_des).u over the push window
    push_induced: float  # peak (x_push - x_no_push).u over the push window
    err_at_start: float  # (x - x_des).u at the push start (tracking lag)
    mean_err: float  # RunLog.metrics()['mean_err_m']: mean |x - x_des| from 1 s to the push
    static: float  # |F| / Kp
    mass: float  # 1 / (u^T J M^-1 J^T u): effective mass along u [kg]
    lambda_uu: float  # u^T Lambda u [kg]
    kd: float  # the lab's Kd = 2 sqrt(Kp) [N s/m]
    zeta: float  # Kd / (2 sqrt(Kp m))
    dq: float  # u^T D_q u, D_q = Lambda J M^-1 K_q M^-1 J^T Lambda: joint damping seen at the flange
    zeta_total: float  # (Kd + dq) / (2 sqrt(Kp m))
    pred_1dof: float  # peak of m x'' + Kd x' + Kp x = |F| over the push
    pred_1dof_q: float  # same with Kd + dq
    pred_3dof_q: float  # Lambda e'' + (Kd I + D_q) e' + Kp e = F, peak along u


@dataclass
class Regime:
    """One tuning: its run with the push, its run without, and the analysis."""

    key: str
    label: str
    kp: float
    log: RunLog
    free: RunLog
    metrics: dict
    analysis: Analysis


def peak_response(
    inv_mass: np.ndarray,
    damping: np.ndarray,
    stiffness: np.ndarray,
    force: np.ndarray,
    direction: np.ndarray,
    duration: float,
    dt: float = 1e-4,
) -> float:
    """Peak along ``direction`` of ``M e'' + D e' + K e = f`` from rest over ``duration``.

    ``inv_mass`` is ``M^-1``; all matrices are ``(n, n)``. Classical RK4 with
    step ``dt`` (the slowest period here is ~1 s, so 1e-4 s is exact to print
    precision).
    """

    def accel(e: np.ndarray, v: np.ndarray) -> np.ndarray:
        return inv_mass @ (force - damping @ v - stiffness @ e)

    e = np.zeros(len(force))
    v = np.zeros(len(force))
    best = 0.0
    for _ in range(round(duration / dt)):
        a1 = accel(e, v)
        a2 = accel(e + 0.5 * dt * v, v + 0.5 * dt * a1)
        a3 = accel(e + 0.5 * dt * (v + 0.5 * dt * a1), v + 0.5 * dt * a2)
        a4 = accel(e + dt * (v + 0.5 * dt * a2), v + dt * a3)
        e = e + dt * v + dt * dt / 6.0 * (a1 + a2 + a3)
        v = v + dt / 6.0 * (a1 + 2.0 * a2 + 2.0 * a3 + a4)
        best = max(best, float(direction @ e))
    return best


def analyse(robot: Robot, controller: JTImpedance, log: RunLog, free: RunLog) -> Analysis:
    """Compare the measured push response with spring-damper models of the flange.

    The effective mass is taken from Pinocchio (``Robot.compute_state``) at the
    state MuJoCo logged at the first step of the push.
    """
    push = log.push
    magnitude = float(np.linalg.norm(push.force))
    u = push.force / magnitude
    window = log.window(push.start, push.end)
    k0 = int(np.flatnonzero(window)[0])
    fid = robot.frame(robot.ee_frame)
    state = robot.compute_state(log.q[k0], log.qd[k0], (fid,))
    J = state.frame(fid).jacobian[:3]
    M_inv = np.linalg.inv(state.M)
    # Operational-space inertia of the flange's translation (orientation left free, as the law
    # leaves it): Lambda = (J M^-1 J^T)^-1. A force f along u accelerates the flange by
    # u^T (J M^-1 J^T) u f along u, so the mass a push along u meets is 1 / (u^T Lambda^-1 u);
    # u^T Lambda u is the larger mass met when the other two directions are held still.
    Lambda_inv = J @ M_inv @ J.T
    Lambda = np.linalg.inv(Lambda_inv)
    # The law's joint damping -K_q v also damps the flange: for the dynamically consistent joint
    # motion v = M^-1 J^T Lambda xdot it is the Cartesian damping D_q below.
    D_q = Lambda @ J @ M_inv @ np.diag(controller.joint_damping) @ M_inv @ J.T @ Lambda
    kp = float(controller.gains.stiffness @ u**2)
    kd = float(controller.gains.damping @ u**2)
    mass = 1.0 / float(u @ Lambda_inv @ u)
    dq = float(u @ D_q @ u)
    one = np.ones((1, 1))
    err = log.x - log.x_des
    horizon = min(push.end, log.t[-1] + (log.t[1] - log.t[0])) - push.start  # measured part of the push

    def pred_1dof(d: float) -> float:
        return peak_response(one / mass, d * one, kp * one, np.array([magnitude]), np.ones(1), horizon)

    return Analysis(
        metric=log.metrics()["peak_disp_m"],
        peak_along=float(np.max(err[window] @ u)),
        push_induced=float(np.max((log.x - free.x)[window] @ u)),
        err_at_start=float(err[k0] @ u),
        mean_err=log.metrics()["mean_err_m"],
        static=magnitude / kp,
        mass=mass,
        lambda_uu=float(u @ Lambda @ u),
        kd=kd,
        zeta=kd / (2.0 * np.sqrt(kp * mass)),
        dq=dq,
        zeta_total=(kd + dq) / (2.0 * np.sqrt(kp * mass)),
        pred_1dof=pred_1dof(kd),
        pred_1dof_q=pred_1dof(kd + dq),
        pred_3dof_q=peak_response(
            Lambda_inv,
            np.diag(controller.gains.damping) + D_q,
            np.diag(controller.gains.stiffness),
            push.force,
            u,
            horizon,
        ),
    )


def run_regime(robot: Robot, key: str, label: str, kp: float, duration: float) -> Regime:
    """Run one tuning on the lab's scenario, and again without the push."""
    scenario = Scenario(reference=Circle(), duration=duration)
    controller = JTImpedance(robot, scenario.reference, stiffness=kp, joint_damping=PANDA_JOINT_DAMPING)
    log = run(robot, controller, scenario)
    free = run(robot, controller, Scenario(duration=duration, push=Push(force=(0.0, 0.0, 0.0))))
    return Regime(key, label, kp, log, free, log.metrics(), analyse(robot, controller, log, free))


def git_short_sha() -> str:
    """Short commit of this repository, or ``'nogit'``."""
    try:
        out = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=Path(__file__).resolve().parent,
            capture_output=True,
            text=True,
            check=False,
            timeout=10,
        )
    except (OSError, subprocess.SubprocessError):
        return "nogit"
    sha = out.stdout.strip()
    return sha if out.returncode == 0 and sha else "nogit"


def metrics_rows(regimes: dict[str, Regime]) -> list[str]:
    """The lab's two metrics.csv rows (13 fields each)."""
    date, sha = datetime.date.today().isoformat(), git_short_sha()
    rows = []
    for key in ("stiff", "compliant"):
        r = regimes[key]
        name, variant, tag = CSV_NAMES[key]
        rows.append(
            f"{name},{date},6,{variant},{sha},0,Panda,impedance,{r.metrics['steps']},1,"
            f"peak_disp_m,{r.metrics['peak_disp_m']:.3f},{tag}"
        )
    return rows


def plot_circles(regimes: dict[str, Regime], path: Path) -> None:
    """Two xy plots: target, path, push window, on the same axes limits."""
    fig = Figure(figsize=(12, 5.9), layout="constrained")
    axes = fig.subplots(1, 2, sharex=True, sharey=True)
    for ax, key in zip(axes, ("stiff", "compliant"), strict=True):
        r = regimes[key]
        log, push = r.log, r.log.push
        start = log.t < TRANSIENT_S
        pushed = log.window(push.start, push.end)
        ax.plot(log.x_des[:, 0], log.x_des[:, 1], "k--", lw=1.2, alpha=0.7, label="target circle")
        ax.plot(
            log.x[start, 0],
            log.x[start, 1],
            "-",
            color="0.65",
            lw=1.2,
            label=f"start-up from home (t < {TRANSIENT_S:g} s)",
        )
        ax.plot(log.x[~start, 0], log.x[~start, 1], "-", color="C0", lw=1.4, label="actual flange path")
        ax.plot(
            log.x[pushed, 0],
            log.x[pushed, 1],
            "-",
            color="red",
            lw=2.6,
            label=f"during the push ({push.start:g}-{push.end:g} s)",
        )
        ax.plot(*log.x[0, :2], "o", color="0.4", ms=5, label="home (t = 0)")
        k = int(np.flatnonzero(pushed)[np.argmax(log.error[pushed])])
        ax.plot(
            *np.stack([log.x[k, :2], log.x_des[k, :2]]).T,
            "k-",
            lw=1.0,
            marker="o",
            ms=3,
            label="peak |x - x_des| (actual to target)",
        )
        k0 = int(np.flatnonzero(pushed)[0])
        u = push.force / np.linalg.norm(push.force)
        tail = log.x[k0, :2] + np.array([-0.01, -0.012])
        ax.annotate(
            "",
            xy=tail + 0.05 * u[:2],
            xytext=tail,
            arrowprops={"arrowstyle": "-|>", "color": "red", "lw": 1.5},
        )
        ax.text(
            *(tail + 0.055 * u[:2]),
            f"{np.linalg.norm(push.force):g} N push",
            color="red",
            va="center",
            fontsize=9,
        )
        ax.update_datalim([tail - 0.01, tail + 0.1 * u[:2]])  # annotations do not autoscale
        ax.set_title(
            f"{key.capitalize()}, Kp = {r.kp:g} N/m: peak disp {r.metrics['peak_disp_m'] * 1000:.1f} mm"
        )
        ax.set_xlabel("x [m]")
        ax.set_ylabel("y [m]")
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="outside lower center", ncols=3, fontsize=9)
    fig.suptitle(
        "J^T impedance tracing the lab's circle (r = 0.10 m, 0.25 Hz, z = 0.5 m), "
        f"{np.linalg.norm(regimes['stiff'].log.push.force):g} N push along +x on the hand; "
        "top view of the flange"
    )
    fig.savefig(path, dpi=120)


def plot_force_vs_disp(regimes: dict[str, Regime], path: Path) -> None:
    """Peak displacement [mm] and peak commanded force [N], each on its own axis."""
    fig = Figure(figsize=(11, 5.0), layout="constrained")
    ax_d, ax_f = fig.subplots(1, 2)
    keys = ("stiff", "compliant")
    x = np.arange(len(keys))
    names = [f"{k}\nKp = {regimes[k].kp:g} N/m" for k in keys]
    series = {
        ax_d: (
            (
                "measured (this run)",
                [regimes[k].metrics["peak_disp_m"] * 1000 for k in keys],
                {"color": "C0"},
            ),
            (
                "lab's expected",
                [LAB_EXPECTED[k][0] * 1000 for k in keys],
                {"color": "white", "edgecolor": "0.3", "hatch": "//"},
            ),
            ("static spring F/Kp", [regimes[k].analysis.static * 1000 for k in keys], {"color": "0.8"}),
        ),
        ax_f: (
            ("measured (this run)", [regimes[k].metrics["peak_force_n"] for k in keys], {"color": "C0"}),
            (
                "lab's expected",
                [LAB_EXPECTED[k][1] for k in keys],
                {"color": "white", "edgecolor": "0.3", "hatch": "//"},
            ),
        ),
    }
    for ax, bars in series.items():
        width = 0.8 / len(bars)
        for i, (label, values, style) in enumerate(bars):
            offset = (i - (len(bars) - 1) / 2) * width
            drawn = ax.bar(x + offset, values, width, label=label, **style)
            ax.bar_label(drawn, [f"{v:.1f}" for v in values], padding=2, fontsize=9)
        ax.set_xticks(x, names)
        ax.grid(alpha=0.3, axis="y")
        ax.set_ylim(0, 1.15 * max(v for _, values, _ in bars for v in values))
    push = float(np.linalg.norm(regimes["stiff"].log.push.force))
    push_line = ax_f.axhline(push, color="red", ls="--", lw=1, label=f"push force ({push:g} N)")
    ax_f.set_ylim(0, 1.2 * max(push, *series[ax_f][0][1]))
    ax_d.set_ylabel("peak displacement |x - x_des| in the push [mm]")
    ax_d.set_title("Peak displacement [mm]")
    ax_f.set_ylabel("peak commanded |F| in the push [N]")
    ax_f.set_title("Peak commanded task force [N]")
    handles, labels = ax_d.get_legend_handles_labels()
    fig.legend(
        [*handles, push_line],
        [*labels, push_line.get_label()],
        loc="outside lower center",
        ncols=4,
        fontsize=9,
    )
    fig.suptitle(f"Stiffness trade-off under a 1 s, {push:g} N push: stiff moves less and pushes back harder")
    fig.savefig(path, dpi=120)


def print_comparison(regimes: dict[str, Regime]) -> None:
    """Measured numbers beside the lab's expected ones."""
    print("\nMeasured vs the lab's expected numbers (the lab's claims, shown for comparison only):")
    print(f"  {'':<22}{'measured':>10}{'lab':>10}{'measured/lab':>14}")
    for key in ("stiff", "compliant"):
        m = regimes[key].metrics
        for what, value, lab, unit in (
            ("peak disp", m["peak_disp_m"], LAB_EXPECTED[key][0], "m"),
            ("peak |F|", m["peak_force_n"], LAB_EXPECTED[key][1], "N"),
        ):
            digits = 4 if unit == "m" else 1
            print(
                f"  {key + ' ' + what + ' [' + unit + ']':<22}{value:>10.{digits}f}{lab:>10.{digits}f}"
                f"{value / lab:>14.2f}"
            )


def print_analysis(regimes: dict[str, Regime]) -> None:
    """The spring-damper analysis of the push response, one column per regime."""
    s, c = regimes["stiff"].analysis, regimes["compliant"].analysis
    rows = (
        ("measured peak |x - x_des| in the push (lab metric)", "m", "metric", 4),
        ("measured peak (x - x_des) along the push", "m", "peak_along", 4),
        ("(x - x_des) along the push when it starts", "m", "err_at_start", 4),
        ("mean tracking error 1 s to push (mean_err_m)", "m", "mean_err", 4),
        ("measured push-induced peak (push - no-push run)", "m", "push_induced", 4),
        ("static F/Kp", "m", "static", 4),
        ("effective mass 1/(u^T J M^-1 J^T u)", "kg", "mass", 2),
        ("  (u^T Lambda u, for comparison)", "kg", "lambda_uu", 2),
        ("lab's Kd = 2 sqrt(Kp)", "N s/m", "kd", 1),
        ("damping ratio Kd / (2 sqrt(Kp m))", "", "zeta", 2),
        ("1-DOF m x'' + Kd x' + Kp x = F: peak in the push", "m", "pred_1dof", 4),
        ("joint damping K_q seen at the flange, u^T D_q u", "N s/m", "dq", 1),
        ("damping ratio (Kd + D_q) / (2 sqrt(Kp m))", "", "zeta_total", 2),
        ("1-DOF with Kd + D_q: peak in the push", "m", "pred_1dof_q", 4),
        ("3-DOF Lambda e'' + (Kd + D_q) e' + Kp e = F: peak", "m", "pred_3dof_q", 4),
    )
    print(
        "\nPush response vs the spring-damper the J^T law renders "
        "(u = push direction, +x; state at the push start):"
    )
    print(f"  {'':<52}{'stiff':>9}{'compliant':>11}  unit")
    for text, unit, attr, digits in rows:
        print(f"  {text:<52}{getattr(s, attr):>9.{digits}f}{getattr(c, attr):>11.{digits}f}  {unit}".rstrip())
    for key, a in (("stiff", s), ("compliant", c)):
        print(
            f"  {key}: measured push-induced peak / 1-DOF prediction = {a.push_induced / a.pred_1dof:.2f} "
            f"with Kd only, {a.push_induced / a.pred_1dof_q:.2f} with Kd + D_q"
        )


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    """Parse the command line."""
    parser = argparse.ArgumentParser(
        prog="day6_impedance.py",
        description="Day 6 lab: J^T impedance, stiff (Kp = 1500 N/m) vs compliant (Kp = 200 N/m), "
        "tracing a circle under a 30 N push.",
    )
    parser.add_argument(
        "--out-dir", type=Path, default=Path("figures"), help="where the figures go (default: figures)"
    )
    parser.add_argument(
        "--metrics-csv", type=Path, metavar="PATH", help="append the lab's two metrics rows to PATH"
    )
    parser.add_argument("--duration", type=float, default=8.0, help="simulated time per run [s] (default: 8)")
    parser.add_argument(
        "--headless", action="store_true", help="accepted for the lab's usage; never opens a window"
    )
    args = parser.parse_args(argv)
    push_start = Push().start
    if not np.isfinite(args.duration) or args.duration <= push_start:
        parser.error(f"--duration must be more than the push start ({push_start:g} s), got {args.duration:g}")
    from wbc.apps.checks import check_output, check_output_folder
    from wbc.exceptions import WbcError

    try:  # before the runs, not after them
        check_output_folder("--out-dir", args.out_dir)
        check_output("--metrics-csv", args.metrics_csv)
    except WbcError as error:
        parser.error(str(error))
    return args


def main(argv: Sequence[str] | None = None) -> int:
    """Run both regimes, print the lab's lines and the analysis, write the figures."""
    args = parse_args(argv)
    writes = [str(args.out_dir / name) for name in FIGURES]
    if args.metrics_csv is not None:
        writes.append(f"{args.metrics_csv} (2 rows appended)")
    print(f"Writes {', '.join(writes)} (figures there are replaced)", file=sys.stderr, flush=True)
    robot = panda()
    regimes: dict[str, Regime] = {}
    for i, (key, label, kp) in enumerate(REGIMES, start=1):
        print(f"Run {i}: {label} (Kp = {kp:g} N/m)", flush=True)
        regimes[key] = run_regime(robot, key, label, kp, args.duration)
    s, c = regimes["stiff"].metrics, regimes["compliant"].metrics
    print(f"\nStiff:     peak disp {s['peak_disp_m']:.3f} m, peak |F| {s['peak_force_n']:.1f} N")
    print(f"Compliant: peak disp {c['peak_disp_m']:.3f} m, peak |F| {c['peak_force_n']:.1f} N")
    args.out_dir.mkdir(parents=True, exist_ok=True)
    for name, plot in zip(FIGURES, (plot_circles, plot_force_vs_disp), strict=True):
        path = args.out_dir / name
        plot(regimes, path)
        print(f"Wrote {path}")
    print_comparison(regimes)
    print_analysis(regimes)
    if args.metrics_csv is not None:
        args.metrics_csv.parent.mkdir(parents=True, exist_ok=True)
        with args.metrics_csv.open("a") as f:
            f.writelines(row + "\n" for row in metrics_rows(regimes))
        print(f"Appended 2 rows to {args.metrics_csv}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Wiping the lab's circle on a table at a set normal force: hybrid force/motion vs impedance pressing.

Four runs of the wipe scenario (:mod:`wbc.apps.wipe`: approach, touch down, ramp the force, two laps
of the lab's circle, r = 0.10 m at 0.25 Hz, on the table, lift off), at the same normal force:

- ``hybrid``: :class:`wbc.tasks.HybridForceTask`, force control along the table's normal
  (feed-forward, PI on the flange sensor, normal damping), OSC motion in the plane and orientation;
- ``impedance``: impedance pressing, a 6-D :class:`wbc.tasks.OSCTask` whose target lies
  force / stiffness below the surface;

each on a table that is where the controller believes it, and on one that is
``--surface-error`` lower (the controller believes it that much higher).

It prints one table of the figures of merit and writes ``hybrid_wipe.png``: the normal force
against time for both controllers (target dashed), on both tables, and the in-plane path.

Run from the repository root::

    python examples/hybrid_wipe.py [--out-dir figures] [--force 10] [--surface-error 0.002] [--laps 2]
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure  # no pyplot: no GUI backend, never a window

from wbc.apps import wipe

if TYPE_CHECKING:
    from collections.abc import Sequence

CONTROLLERS = ("hybrid", "impedance")
LABELS = {
    "hybrid": "hybrid force/motion (HybridForceTask)",
    "impedance": "impedance pressing (6-D OSC, target below)",
}
COLORS = {"hybrid": "C0", "impedance": "C1"}
FIGURE = "hybrid_wipe.png"
COLUMNS = (
    ("force_rmse_n", "force RMSE [N]", 1.0, "{:.3f}"),
    ("force_max_n", "peak force [N]", 1.0, "{:.2f}"),
    ("path_err_rms_m", "path err rms [mm]", 1e3, "{:.3f}"),
    ("contact_lost_s", "out of contact [s]", 1.0, "{:.3f}"),
    ("sensor_rel_err", "sensor vs contact [%]", 1e2, "{:.3f}"),
    ("qp_failures", "QP failures", 1.0, "{:.0f}"),
)


def run_all(force: float, surface_error: float, laps: int) -> dict[tuple[str, float], wipe.WipeLog]:
    """Both controllers on the exact table and on the mis-located one."""
    logs = {}
    for error in (0.0, surface_error):
        for name in CONTROLLERS:
            print(f"Running {name} at {force:g} N, surface error {error * 1000:g} mm ...", flush=True)
            logs[name, error] = wipe.run_wipe(
                wipe.WipeScenario(force=force, controller=name, laps=laps, surface_error=error)
            )
    return logs


def print_table(logs: dict[tuple[str, float], wipe.WipeLog]) -> None:
    header = f"{'controller':<10} {'surface err [mm]':>16} " + " ".join(f"{c[1]:>22}" for c in COLUMNS)
    print(header)
    for (name, error), log in logs.items():
        m = log.metrics()
        cells = " ".join(f"{fmt.format(m[key] * scale):>22}" for key, _, scale, fmt in COLUMNS)
        print(f"{name:<10} {error * 1000:>16g} {cells}")
    for error in sorted({e for _, e in logs}):
        rmse = {name: logs[name, error].metrics()["force_rmse_n"] for name in CONTROLLERS}
        print(
            f"surface error {error * 1000:g} mm: impedance pressing's force RMSE is "
            f"{rmse['impedance'] / rmse['hybrid']:.1f} x the hybrid's "
            f"({rmse['impedance']:.3f} N against {rmse['hybrid']:.3f} N)"
        )


def _force_panel(ax, logs, error: float, force: float) -> None:
    for name in CONTROLLERS:
        log = logs[name, error]
        t0 = log.events["ramp"]
        ax.plot(log.t - t0, log.normal_force, color=COLORS[name], lw=1.3, label=LABELS[name])
    log = logs["hybrid", error]
    t0 = log.events["ramp"]
    ax.plot(log.t - t0, log.force_target, "k--", lw=1.2, zorder=5, label="target")
    start, end = log.laps_window
    ax.axvspan(start - t0, end - t0, color="0.92", zorder=0, label="constant-speed laps")
    ax.set_xlim(-0.5, log.t[-1] - t0)
    ax.set_ylim(0.0, 1.3 * force)
    ax.set_xlabel("time since contact [s]")
    ax.set_ylabel("normal force on the table [N]")
    where = "table where the controller believes it" if error == 0.0 else (
        f"table {error * 1000:g} mm {'lower' if error > 0 else 'higher'} than the controller believes"
    )
    ax.set_title(f"Normal force, {where}")
    ax.legend(loc="lower center", fontsize=8, ncol=2)


def plot(logs: dict[tuple[str, float], wipe.WipeLog], force: float, surface_error: float, path: Path) -> None:
    fig = Figure(figsize=(13, 9), layout="constrained")
    axes = fig.subplots(2, 2)
    _force_panel(axes[0, 0], logs, 0.0, force)
    _force_panel(axes[1, 0], logs, surface_error, force)

    ax = axes[0, 1]
    ref = logs["hybrid", 0.0]
    lw = ref.window(*ref.laps_window)
    ax.plot(ref.tip_des[lw, 0], ref.tip_des[lw, 1], "k--", lw=1.0, label="reference circle")
    for name in CONTROLLERS:
        log = logs[name, 0.0]
        mask = log.window(log.events["ramp"], log.events["lift"])
        ax.plot(log.tip[mask, 0], log.tip[mask, 1], color=COLORS[name], lw=1.2, label=LABELS[name])
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("In-plane path of the tool tip, contact to lift-off (exact table; they overlap)")
    ax.legend(loc="center", fontsize=8)

    ax = axes[1, 1]
    for name in CONTROLLERS:
        log = logs[name, 0.0]
        mask = log.window(log.events["run_in"], log.events["unload"])
        err = np.linalg.norm(log.tip[mask, :2] - log.tip_des[mask, :2], axis=1)
        ax.plot(log.t[mask] - log.events["ramp"], err * 1000, color=COLORS[name], lw=1.2, label=LABELS[name])
    start, end = ref.laps_window
    ax.axvspan(start - ref.events["ramp"], end - ref.events["ramp"], color="0.92", zorder=0)
    ax.set_xlabel("time since contact [s]")
    ax.set_ylabel("in-plane error |xy - xy_ref| [mm]")
    ax.set_title("In-plane tracking error while wiping (exact table; grey: the laps)")
    ax.set_ylim(bottom=0.0)
    ax.legend(loc="lower center", fontsize=8)
    fig.suptitle(
        f"Wiping the lab's circle (r = 0.10 m, 0.25 Hz) at {force:g} N: "
        "hybrid force/motion vs impedance pressing"
    )
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)


def main(argv: Sequence[str] | None = None) -> int:
    """Run the four wipes, print the table, write the figure."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out-dir", default="figures", help="where to write the figure (default: figures)")
    parser.add_argument("--force", type=float, default=10.0, help="normal force [N] (default: 10)")
    parser.add_argument(
        "--surface-error", type=float, default=0.002,
        help="believed minus true table height of the second pair of runs [m] (default: 0.002)",
    )
    parser.add_argument("--laps", type=int, default=2, help="laps at constant speed (default: 2)")
    parser.add_argument("--headless", action="store_true", help="accepted; the script never opens a window")
    args = parser.parse_args(argv)
    logs = run_all(args.force, args.surface_error, args.laps)
    print_table(logs)
    out = Path(args.out_dir) / FIGURE
    plot(logs, args.force, args.surface_error, out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

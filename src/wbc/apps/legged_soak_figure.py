"""The legged soak's figure: the pushes over time (survived, fell, beyond the envelope), the falls and resets, the base."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from wbc.apps.legged_soak import LeggedSoakLog


def write_soak_figure(log: LeggedSoakLog, path: str) -> str:
    """Two panels against soak time: each push's impulse (marked by its outcome) with the envelope; the base's height.

    Falls are red vertical lines, the resets after them dashed; the pushes in
    swing are filled markers, those in full stance open ones.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    c, n = log.checks, log.checks.n
    t = c.t[:n]
    m = log.metrics()
    fig, (ax, bx) = plt.subplots(2, 1, figsize=(11, 6.5), sharex=True, gridspec_kw={"height_ratios": [1.6, 1]})
    styles = {"survived": ("tab:green", "o", "survived"), "fell": ("tab:red", "X", "fell"),
              "unfinished": ("tab:gray", "s", "run ended first")}
    pushes = [p for p in c.pushes if n and p.start <= t[-1]]
    for outcome, (color, marker, label) in styles.items():
        for swing in (True, False):
            chosen = [p for p in pushes if p.outcome == outcome and bool(p.during_swing) == swing]
            if not chosen:
                continue
            ax.scatter([p.start for p in chosen], [p.impulse for p in chosen], s=40, marker=marker,
                       facecolors=color if swing else "none", edgecolors=color,
                       label=f"{label}{' (in swing)' if swing else ' (full stance)'}")
    envelope = log.ranges["envelope_ns"]
    ax.axhline(envelope, color="k", ls="--", lw=1.0, label=f"envelope {envelope:g} N·s")
    ax.set_ylabel("push impulse |F| T [N·s]")
    top = max([envelope, *(p.impulse for p in pushes)])
    ax.set_ylim(0.0, 1.45 * top)  # room above the markers for the legend
    ax.grid(True, alpha=0.3)
    ax.set_title(f"{log.robot} {log.gait} soak, seed {log.seed}, {m['simulated_s']:g} s: {m['pushes']} pushes, "
                 f"{m['falls']} falls ({m['falls_within_envelope']} within the envelope), "
                 "largest survived " + ("none" if m["largest_push_survived_ns"] is None
                                        else f"{m['largest_push_survived_ns']:.1f} N·s"))
    height = c.base_z[:n].copy()
    starts = np.searchsorted(t, c.resets)
    height[np.clip(starts - 1, 0, None)] = np.nan  # no line across a reset
    bx.plot(t, height, color="tab:blue", lw=0.8, label="base height")
    push_on = np.where(c.push_n[:n] > 0.0, height, np.nan)
    bx.plot(t, push_on, color="tab:orange", lw=2.0, label="pushed")
    for k, fall in enumerate(c.falls):
        for axis in (ax, bx):
            axis.axvline(fall["t_s"], color="tab:red", lw=1.2, label="fall" if k == 0 and axis is ax else None)
    for k, reset in enumerate(c.resets):
        for axis in (ax, bx):
            axis.axvline(reset, color="tab:red", ls=":", lw=1.0,
                         label="reset to the stance" if k == 0 and axis is ax else None)
    bx.set_ylabel("base height [m]")
    bx.set_xlabel("soak time [s]")
    bx.grid(True, alpha=0.3)
    bx.legend(loc="lower right", fontsize=8)
    ax.legend(loc="upper left", fontsize=8, ncol=3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

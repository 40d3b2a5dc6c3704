"""The Go2's top forward trotting speed: ``wbc walk``'s trot at increasing speeds, each held for 10 s.

    python benchmarks/walk_speed_sweep.py                       # 0.6, 0.7, ... m/s until one is not held
    python benchmarks/walk_speed_sweep.py --speeds 0.8 1.0 1.2 --out sweep.json

Each speed runs the scenario of ``wbc walk --robot go2 --gait trot --speed V 0`` for 10 s after the first
strides (:data:`wbc.apps.walk.GAIT_START_S` + :data:`wbc.apps.walk.SETTLE_S`, 2 s); a speed is **held** when
``fell`` is false and the mean forward speed over those 10 s is within 10 % of the command, **clean** when it is
held with no QP failure, the stance slip under 1 cm and the lateral drift under 0.1 m/s too. The sweep stops at the
first speed not held (``--all`` runs every speed). It prints one line per speed and the top speeds, and writes
the JSON of every run with them (``--out``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "src"))  # this tree's wbc, before any installed one

from wbc.apps.cli._common import json_safe  # noqa: E402
from wbc.apps.walk import GAIT_START_S, SETTLE_S, Scenario, run  # noqa: E402

#: Seconds each speed is held after the first strides [s].
HOLD_S = 10.0


def judge(speed: float, figures: dict) -> tuple[bool, bool]:
    """``(held, clean)`` of one run at ``speed`` [m/s]."""
    vx, vy = figures["mean_speed_mps"]
    held = not figures["fell"] and abs(vx - speed) <= 0.1 * abs(speed)
    clean = (held and figures["qp_failures"] == 0 and figures["max_stance_slip_m"] < 0.01 and abs(vy) < 0.1
             and figures["max_abs_tau_nm"] <= figures["tau_limit_nm"] + 1e-9)
    return held, clean


def main(argv: list[str] | None = None) -> int:
    """Run the sweep; return 0."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[round(0.6 + 0.1 * k, 2) for k in range(15)])
    parser.add_argument("--all", action="store_true", help="run every speed (not only up to the first not held)")
    parser.add_argument("--out", type=Path, default=None, help="write the runs' JSON here")
    args = parser.parse_args(argv)
    rows = []
    for speed in sorted(args.speeds):
        figures, _ = run(Scenario(gait="trot", speed=(speed, 0.0), duration=GAIT_START_S + SETTLE_S + HOLD_S))
        held, clean = judge(speed, figures)
        rows.append({"speed_mps": speed, "held": held, "clean": clean, "figures": json_safe(figures)})
        print(f"{speed:5.2f} m/s: held {held!s:5} clean {clean!s:5} fell {figures['fell']!s:5} "
              f"vx {figures['mean_speed_mps'][0]:.3f} vy {figures['mean_speed_mps'][1]:+.3f} "
              f"qp_failures {figures['qp_failures']:5d} slip {1000 * figures['max_stance_slip_m']:.1f} mm "
              f"|tau| {figures['max_abs_tau_nm']:.1f}/{figures['tau_limit_nm']:.1f} N*m "
              f"tau step {figures['max_tau_step_ratio']:.2f}", flush=True)
        if not held and not args.all:
            break
    top_held = max((r["speed_mps"] for r in rows if r["held"]), default=None)
    top_clean = max((r["speed_mps"] for r in rows if r["clean"]), default=None)
    print(f"top speed held for {HOLD_S:g} s: {top_held} m/s; held clean: {top_clean} m/s")
    if args.out is not None:
        args.out.write_text(json.dumps({"hold_s": HOLD_S, "top_held_mps": top_held, "top_clean_mps": top_clean,
                                        "runs": rows}, allow_nan=False, indent=1) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The G1 pushed sideways in mid-walk (issue 30): 40 N x 0.2 s on the pelvis, both ways, at four phases of a step.

    python benchmarks/walk_midwalk.py OUT_DIR [--directions 1 -1] [--starts 4.0 4.15 4.3 4.45]

Each run is ``wbc walk --robot g1 --speed 0.3 0 --duration 10 --push-force 40 --push-start S --push-duration 0.2
--push-direction 0 D 0 --json`` (the same :func:`wbc.apps.biped_walk.run`); its JSON is written to
``OUT_DIR/push-D-S.json`` with one key more, ``speed_after_mps``: the measured DCM's mean forward speed over the
last 2 s (8-10 s, the walk resumed), the command being 0.3 m/s. At 0.3 m/s with 0.6 s steps the right foot swings
4.0-4.4 s (4.0, 4.15, 4.3: pushes during its swing) and 4.45 s is in the double support before the left foot's.
Prints one line per run.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "src"))  # this tree's wbc, before any installed one

from wbc.apps.biped_walk import biped_scenario, run  # noqa: E402
from wbc.apps.cli._common import json_safe  # noqa: E402

#: The window of ``speed_after_mps`` [s].
AFTER_S = (8.0, 10.0)


def push(direction: float, start: float) -> dict:
    figures, _, biped = run(biped_scenario(speed=(0.3, 0.0), duration=10.0, push_force=40.0, push_start=start,
                                           push_duration=0.2, push_direction=(0.0, direction, 0.0)))
    t, dcm = np.array(biped.t), np.array(biped.dcm)
    late = (t >= AFTER_S[0]) & (t <= AFTER_S[1])
    figures["speed_after_mps"] = float((dcm[late][-1, 0] - dcm[late][0, 0]) / (t[late][-1] - t[late][0]))
    return figures


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("out", type=Path)
    parser.add_argument("--directions", type=float, nargs="+", default=[1.0, -1.0])
    parser.add_argument("--starts", type=float, nargs="+", default=[4.0, 4.15, 4.3, 4.45])
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    for d in args.directions:
        for s in args.starts:
            f = push(d, s)
            (args.out / f"push-{d:+g}-{s:g}.json").write_text(json.dumps(json_safe(f), allow_nan=False) + "\n")
            print(f"push 0 {d:+g} 0 at {s:g} s: fell {f['fell']}, steps {f['steps_taken']}, speed after "
                  f"{f['speed_after_mps']:.3f} m/s, CoP outside {1000 * f['max_cop_outside_m']:.1f} mm, slip "
                  f"{1000 * f['max_stance_slip_m']:.1f} mm, QP failures {f['qp_failures']}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

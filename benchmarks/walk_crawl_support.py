"""Whether the Go2's crawl keeps its CoM over its support triangle: read a ``wbc walk --log`` file.

    wbc walk --robot go2 --gait walk --speed 0.2 0 --duration 10 --log crawl.npz
    python benchmarks/walk_crawl_support.py crawl.npz [--json out.json]

On every logged step after the first second with exactly three feet in the QP
(``stance`` or ``lifting``), the horizontal CoM against the triangle of those
feet's contact points (:class:`wbc.locomotion.SupportPolygon`): its signed
distance to the edge (positive inside). A statically stable crawl keeps it
positive on every such step.
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from wbc.locomotion import SupportPolygon

HELD = ("stance", "lifting")


def margins(path: str, after_s: float = 1.0) -> np.ndarray:
    """The CoM's signed distance to its support triangle [m] on each three-foot step of the log at ``path``."""
    log = np.load(path, allow_pickle=True)
    return margins_of(log["t"], log["com"], log["points"], log["states"], after_s)


def margins_of(t: np.ndarray, com: np.ndarray, points: np.ndarray, states: np.ndarray,
               after_s: float = 1.0) -> np.ndarray:
    """:func:`margins` of a log's columns: times ``(T,)`` [s], CoM ``(T, 3)`` [m], contact points ``(T, 4, 3)`` [m], states ``(T, 4)``."""
    out = []
    for k in range(len(t)):
        down = [i for i, s in enumerate(states[k]) if s in HELD]
        if t[k] < after_s or len(down) != 3:
            continue
        triangle = SupportPolygon.from_points(points[k, down, :2])
        out.append(-triangle.signed_distance(com[k, :2]))
    return np.array(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", help="a wbc walk --log .npz of a walk (crawl) gait")
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    m = margins(args.log)
    out = {"three_foot_steps": int(m.size), "outside_steps": int((m < 0).sum()),
           "outside_share": float((m < 0).mean()) if m.size else 0.0,
           "worst_outside_m": float(max(0.0, -m.min())) if m.size else 0.0,
           "outside_by_more_than_1cm_steps": int((m < -0.01).sum()),
           "min_margin_m": float(m.min()) if m.size else None}
    print(json.dumps(out))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as stream:
            json.dump(out, stream, indent=1)


if __name__ == "__main__":
    main()

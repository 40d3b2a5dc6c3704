"""The Go2's bound against its planned pitch: read a ``wbc walk --log`` file.

    wbc walk --robot go2 --gait bound --speed 0.2 0 --duration 10 --log bound.npz
    python benchmarks/walk_bound_pitch.py bound.npz [--speed 0.2] [--json out.json]

After the first second: the base's largest tilt (its z from vertical, roll included) [deg] against the
planned orbit's largest pitch (:func:`wbc.locomotion.plan_bound_pitch` on the walker's standing body, the
gait of ``wbc walk --gait bound``, the walker's pitch share), the base's and the CoM's height range [m],
the CoM's distance from its reference (rms and largest) [m], and the share of steps with one pair in
stance and the other not (swinging, or lifting on its ramp).
"""

from __future__ import annotations

import argparse
import json
import math

import numpy as np

from wbc.locomotion import ContactState, plan_bound_pitch


def planned_excursion_deg(speed: float) -> float:
    """The largest pitch of the orbit ``wbc walk --gait bound`` plans at ``speed`` [m/s] [deg]."""
    from wbc.apps.balance import load
    from wbc.apps.walk import GAIT_START_S, GAITS
    from wbc.walker import BOUND_PITCH_SHARE, Walker

    walker = Walker(load("go2"), GAITS["bound"](), start=GAIT_START_S)
    plan = plan_bound_pitch(GAITS["bound"](), GAIT_START_S, *walker.bound_body, speed=speed,
                            pitch_share=BOUND_PITCH_SHARE)
    return math.degrees(plan.pitch_excursion)


def figures(path: str, speed: float, after_s: float = 1.0) -> dict[str, float]:
    """The figures of the module docstring from the log at ``path``."""
    log = np.load(path, allow_pickle=True)
    t = log["t"]
    keep = t >= after_s
    tilt, base, com, target = log["tilt"][keep], log["base"][keep], log["com"][keep], log["com_target"][keep]
    stance = log["states"][keep] == ContactState.STANCE.value
    front, rear = stance[:, 0] & stance[:, 1], stance[:, 2] & stance[:, 3]
    error = np.linalg.norm(com - target, axis=1)
    return {
        "max_tilt_deg": float(tilt.max()),
        "planned_pitch_excursion_deg": planned_excursion_deg(speed),
        "base_height_m": [float(base[:, 2].min()), float(base[:, 2].max())],
        "com_height_m": [float(com[:, 2].min()), float(com[:, 2].max())],
        "com_err_rms_m": float(np.sqrt(np.mean(error**2))),
        "com_err_max_m": float(error.max()),
        "one_pair_share": float(np.mean(front ^ rear)),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", help="a wbc walk --log file (.npz) of the bound")
    parser.add_argument("--speed", type=float, default=0.2, help="the run's forward command [m/s]")
    parser.add_argument("--json", help="write the figures here too")
    args = parser.parse_args()
    out = figures(args.log, args.speed)
    print(json.dumps(out, indent=1))
    if args.json:
        with open(args.json, "w", encoding="utf-8") as stream:
            json.dump(out, stream, indent=1)


if __name__ == "__main__":
    main()

"""One G1 step-recovery run with the recovery step's reach, swing and closing step changed: what the step met.

    python benchmarks/walk_recovery_probe.py --force 200 --direction 0 1 0 [--widening 0.3] [--swing 0.15] [--close]
        [--no-lateral | --gap G --hold-width W --cmp-width W]

``wbc balance --robot g1 --step-recovery`` with the constants of
:mod:`wbc.apps.step_recovery` (its ``RECOVERY_WIDENING_M``, ``SWING_S``) and
the policy's ``close`` and its sideways sequence (``lateral``,
:mod:`wbc.locomotion.lateral_recovery`: off with ``--no-lateral``, or its gap
and CMP widths changed) set from the command line, to see why a lateral push
is or is not caught: per recovery step, where the sole landed against the
capture point measured at its touchdown (from ``StepLog``), each leg's ankle
roll there, and the largest ankle roll of each leg against its limit before
the trunk first tilts past 15° (after that the fall's own figures), and each
joint past its limit by more than 1 mm (or 1 mrad) over the run.
Prints one JSON object.
"""

from __future__ import annotations

import argparse
import dataclasses
import json

import numpy as np

import wbc.apps.step_recovery as recovery
from wbc.apps.balance_scenario import Scenario
from wbc.locomotion import ContactState

#: The G1's ankle roll joints among its actuated joints (left leg 0-5, right leg 6-11).
ANKLE_ROLL = {"left": 5, "right": 11}


def probe(force: float, direction: tuple[float, float, float], duration: float, widening: float | None,
          swing: float | None, close: bool, lateral: dict | None = None) -> dict:
    if widening is not None:
        recovery.RECOVERY_WIDENING_M = widening
    if swing is not None:
        recovery.SWING_S = swing
    make = recovery.recovery_walker

    def walker(robot):  # the app's walker, its policy's closing step as asked
        w = make(robot)
        sequence = w.recovery.lateral
        if lateral is not None and sequence is not None:
            sequence = None if lateral.get("off") else dataclasses.replace(
                sequence, **{k: v for k, v in lateral.items() if k != "off" and v is not None})
        w.recovery = dataclasses.replace(w.recovery, close=close, lateral=sequence)
        return w

    recovery.recovery_walker = walker
    try:
        scenario = Scenario(robot="g1", duration=duration, push_force=force, push_direction=direction,
                            push_start=1.0, push_duration=0.1)
        summary, log = recovery.run_stepping(scenario)
    finally:
        recovery.recovery_walker = make
    t, dcm, points = np.array(log.t), np.array(log.dcm), np.array(log.points)
    states = np.array(log.states)
    joints = np.array(log.joints)
    touchdowns = []
    for i, side in enumerate(("left", "right")):
        stance = states[:, i] == ContactState.STANCE.value
        for k in np.flatnonzero(stance[1:] & ~stance[:-1]) + 1:
            touchdowns.append({"side": side, "t_s": float(t[k]), "sole_xy_m": points[k, i, :2].tolist(),
                               "capture_point_xy_m": dcm[k].tolist(),
                               "ankle_roll_rad": {s: float(joints[k, j]) for s, j in ANKLE_ROLL.items()}})
    from wbc.apps.balance import load

    robot = load("g1")
    tilted = np.flatnonzero(np.array(log.tilt) > 15.0)
    upright = slice(0, int(tilted[0]) if tilted.size else len(t))
    ankles = {side: {"max_abs_rad_upright": float(np.max(np.abs(joints[upright, j]))),
                     "limit_rad": float(max(abs(robot.q_lower[j]), abs(robot.q_upper[j])))}
              for side, j in ANKLE_ROLL.items()}
    violation = np.maximum(joints - robot.q_upper, robot.q_lower - joints).max(axis=0)
    names = [robot.pin_model.names[i] for i in range(2, robot.pin_model.njoints)]
    return {"force_n": force, "direction": list(direction), "widening_m": recovery.RECOVERY_WIDENING_M,
            "swing_s": recovery.SWING_S, "close": close, "lateral": lateral, "fell": summary["fell"],
            "recovery_steps": summary["recovery_steps"], "max_foot_slip_m": summary["max_foot_slip_m"],
            "joints_past_limit_rad": {n: float(x) for n, x in zip(names, violation, strict=True) if x > 1e-3},
            "qp_failures": summary["qp_failures"], "steps_taken": summary["steps_taken"],
            "tilted_past_15deg_s": float(t[tilted[0]]) if tilted.size else None,
            "touchdowns": sorted(touchdowns, key=lambda d: d["t_s"]), "ankle_roll": ankles}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--force", type=float, default=200.0, help="push force [N] for 0.1 s at 1 s")
    parser.add_argument("--direction", type=float, nargs=3, default=(0.0, 1.0, 0.0))
    parser.add_argument("--duration", type=float, default=2.0, help="simulated seconds [s]")
    parser.add_argument("--widening", type=float, help="RECOVERY_WIDENING_M [m] (default the app's)")
    parser.add_argument("--swing", type=float, help="SWING_S [s] (default the app's)")
    parser.add_argument("--close", action="store_true", help="the other foot closes beside the landed sole")
    parser.add_argument("--no-lateral", action="store_true", help="no sideways sequence: the near foot steps out at once")
    parser.add_argument("--gap", type=float, help="the sequence's step-in gap [m] (default the app's)")
    parser.add_argument("--hold-width", type=float, help="the hold's CMP beyond the soles' sides [m]")
    parser.add_argument("--cmp-width", type=float, help="the CMP beyond the stance sole's sides over the steps [m]")
    args = parser.parse_args()
    lateral = {"off": args.no_lateral, "gap": args.gap, "hold_width": args.hold_width, "cmp_width": args.cmp_width}
    print(json.dumps(probe(args.force, tuple(args.direction), args.duration, args.widening, args.swing, args.close,
                           lateral)))


if __name__ == "__main__":
    main()

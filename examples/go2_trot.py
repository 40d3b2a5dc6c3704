"""The Go2 trots in MuJoCo: a gait, the walker (swings planned, contacts switched and ramped from the
feet's measured forces and heights, its QP's compiled step) and the runner. From the repository root::

    python examples/go2_trot.py [--speed 0.5] [--steps 4000] [--headless]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from wbc.apps.balance import LeggedSim, load
from wbc.apps.runner import Runner
from wbc.apps.walk import Measurements, WalkerDriver, WalkLog
from wbc.locomotion import Gait
from wbc.walker import Walker


def main(argv: list[str] | None = None) -> int:
    """Trot for ``--steps`` 1 ms steps; print the distance, the mean speed and the step's time."""
    parser = argparse.ArgumentParser(description="The Go2 trots on the contact QP in MuJoCo.")
    parser.add_argument("--speed", type=float, default=0.5, help="forward speed command [m/s] (default: 0.5)")
    parser.add_argument("--steps", type=int, default=4000, help="1 ms control steps (default: 4000)")
    parser.add_argument("--headless", action="store_true", help="accepted; this script never opens a window")
    args = parser.parse_args(argv)

    robot = load("go2")  # the Go2 with its MuJoCo model
    # Stand for 0.5 s (the weight settles on the floor), then trot: 0.4 s period, each foot 55 % in stance.
    walker = Walker(robot, Gait.trot(0.4, 0.55), start=0.5)
    walker.set_command(args.speed, 0.0, 0.0)  # forward, left [m/s], yaw rate [rad/s]
    measurements = Measurements(robot, [c.offset for c in walker.contacts])  # feet's forces, heights
    driver = WalkerDriver(walker, measurements)  # the runner's controller: walker.step with the measurements
    sim, log = LeggedSim(robot), WalkLog(driver)  # the log: each step's state, forces and time [us]
    runner = Runner(robot, driver, [measurements, log], sim=sim)  # type: ignore[arg-type]
    start = sim.data.qpos[:2].copy()
    runner.run(args.steps)

    moved = sim.data.qpos[:2] - start
    trotting = max(args.steps * 0.001 - 0.5, 1e-3)
    controller = walker.controller
    print(f"go2 trot at {args.speed:g} m/s for {args.steps} steps: moved {moved[0]:.3f} m forward, "
          f"{moved[1]:+.3f} m sideways ({moved[0] / trotting:.3f} m/s while trotting)")
    print(f"  step time p50 {np.percentile(log.step_us, 50):.0f} us, p99 {np.percentile(log.step_us, 99):.0f} us; compiled "
          f"steps {controller.compiled.steps + controller.compiled.declined}; QP failures {controller.qp_failures}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

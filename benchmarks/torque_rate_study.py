"""What the Panda's torque-rate band (1000 N·m/s) does to the push scenario, and where the joints drift.

Reproduces the figures the README and the issue notes quote for the torque-rate limit:

- **stiffness**: the lab's push scenario (8 s, start at the home, push along +x from 3 s for
  1 s) for the closed-form J^T law with and without its torques clipped to the rate band
  (outside any QP: the band is the actuation, not a constraint), and for the QP stacks
  ``impedance`` and ``osc`` (their default limits include the band), at Kp 1500, 3000 and
  6000 N/m. Printed: final and mean tracking error, the largest joint excursion past its
  range, the fallback steps of the QP stacks.
- **drift** (``--soak-log FILE.npz``, written by ``wbc soak --log FILE.npz``): each joint's
  distance to the nearer end of its range over the soak, and the share of time the wrist
  joints spend within 0.2 rad of an end.

Usage::

    python benchmarks/torque_rate_study.py                       # the stiffness table (~1 min)
    wbc soak --controller impedance --seed 2 --log /tmp/s.npz    # then
    python benchmarks/torque_rate_study.py --soak-log /tmp/s.npz
"""

from __future__ import annotations

import argparse
import json

import numpy as np

from wbc.baselines import JTImpedance
from wbc.controller import Controller
from wbc.robots import PANDA_TORQUE_RATE
from wbc.robots import panda
from wbc.apps.scenario import Push, Scenario, run
from wbc.stacks import impedance_controller, osc_controller
from wbc.trajectory import Circle


class RateClipped(Controller):
    """A closed-form law whose torque is clipped to the torque limits and to ``previous +- rate dt``."""

    def __init__(self, inner: Controller, rate: float | None, dt: float) -> None:
        super().__init__(inner.robot)
        self.inner, self.rate, self.dt = inner, rate, dt
        self.name = f"{inner.name}{'' if rate is None else '+band'}"
        self.previous: np.ndarray | None = None

    def reset(self) -> None:
        super().reset()
        self.inner.reset()
        self.previous = None

    def start(self, q: np.ndarray, v: np.ndarray) -> None:
        self.previous = self.robot.clip_torque(self.robot.compute_state(q, v, mass_matrix=False).h)

    def compute(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        tau = self.robot.clip_torque(self.inner.compute(q, v, t))
        if self.rate is not None and self.previous is not None:
            tau = np.clip(tau, self.previous - self.rate * self.dt, self.previous + self.rate * self.dt)
        self.previous = tau
        self.task_force = self.inner.task_force
        return tau


def stiffness_table(kps: list[float], force: float) -> None:
    robot = panda()
    dt = robot.dt
    circle = Circle()
    scenario = Scenario(reference=circle, push=Push((force, 0.0, 0.0), 3.0, 1.0))
    print("| controller | Kp [N/m] | final error [mm] | mean error [mm] | past range [mrad] | fallback steps |")
    print("|---|---:|---:|---:|---:|---|")
    for kp in kps:
        controllers = [
            RateClipped(JTImpedance(robot, circle, stiffness=kp), None, dt),
            RateClipped(JTImpedance(robot, circle, stiffness=kp), PANDA_TORQUE_RATE, dt),
            impedance_controller(robot, circle, kp),
            osc_controller(robot, circle, kp),
        ]
        for controller in controllers:
            m = run(robot, controller, scenario).metrics()
            fallbacks = getattr(controller, "fallbacks", None)
            print(f"| {controller.name} | {kp:g} | {m['final_err_m'] * 1e3:.1f} | {m['mean_err_m'] * 1e3:.1f} | "
                  f"{m['joint_limit_violation_rad'] * 1e3:.2f} | {json.dumps(fallbacks) if fallbacks else '-'} |")


def drift(path: str) -> None:
    log = np.load(path, allow_pickle=True)
    q, t = log["q"], log["t"]
    gap = np.minimum(log["q_upper"] - q, q - log["q_lower"])
    print("distance of each joint to the nearer end of its range [rad]")
    for when in (1.0, 30.0, 60.0, 90.0, t[-1]):
        k = min(int(round(when / (t[1] - t[0]))), len(t) - 1)  # noqa: RUF046 - t[-1] is a numpy float
        print(f"  t = {t[k]:6.1f} s: " + " ".join(f"{g:6.2f}" for g in gap[k]))
    print("  smallest over the run: " + " ".join(f"{g:6.3f}" for g in gap.min(axis=0)))
    for j in (4, 5, 6):
        print(f"  joint {j + 1} within 0.2 rad of an end: {np.mean(gap[:, j] < 0.2) * 100:.1f} % of the time")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--kp", type=float, nargs="+", default=[1500.0, 3000.0, 6000.0], help="stiffnesses [N/m]")
    parser.add_argument("--push-force", type=float, default=30.0, help="push along +x [N] (default 30)")
    parser.add_argument("--soak-log", help="a wbc soak --log .npz: print the joints' drift instead")
    args = parser.parse_args(argv)
    if args.soak_log:
        drift(args.soak_log)
    else:
        stiffness_table(args.kp, args.push_force)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Compose a QP task stack by hand and run the lab's push scenario with it.

Level 0: operational-space control (OSC) of the flange on the lab's circle.
Level 1: a posture toward the home, plus a little joint damping.
Limits: torque, joint position (viable) and joint velocity, in every level.

Run from the repository root::

    python examples/compose_stack.py [--solver proxsuite] [--kp 1500] [--duration 8]
"""

from __future__ import annotations

import argparse
import sys

import wbc
from wbc.apps.scenario import Push, Scenario, run


def main(argv: list[str] | None = None) -> int:
    """Build the stack, run the push scenario, print the metrics."""
    parser = argparse.ArgumentParser(description="Hand-made QP stack (OSC, posture, damping) under a push.")
    parser.add_argument("--solver", default="proxsuite", choices=wbc.available_solvers())
    parser.add_argument("--kp", type=float, default=1500.0, help="OSC stiffness [N/m] (default: 1500)")
    parser.add_argument("--duration", type=float, default=8.0, help="simulated time [s] (default: 8)")
    parser.add_argument("--headless", action="store_true", help="accepted; this script never opens a window")
    args = parser.parse_args(argv)

    robot = wbc.panda()
    circle = wbc.Circle()  # the lab's: r = 0.10 m, 0.25 Hz, centre (0.4, 0, 0.5) m

    # Hard limits, shared by every level: |tau| <= 87/12 N·m with the 1000 N·m/s torque-rate band,
    # joint ranges [rad] with viable braking, joint velocities [rad/s] (wbc.default_limits).
    stack = wbc.Stack(robot)
    # Level 0: the flange follows the circle. Stiffness Kp [N/m]; damping critical in task
    # space; feed-forward of the circle's acceleration [m/s^2].
    stack.add(wbc.OSCTask(robot, stiffness=args.kp, reference=circle), priority=0)
    # Level 1: in the null space of level 0, pull the arm toward the home posture:
    # tau_0 = 10 N·m/rad * (q_home - q) - D_q * qd, D_q = the robot's joint damping [N·m·s/rad].
    stack.add(wbc.PostureTask(robot, stiffness=10.0), priority=1)
    # Also level 1, with a small weight. Not level 2: the posture task has one row per joint,
    # so levels 0 and 1 together use up all 7 joints' freedom and a level-2 task would never act
    # (the QP stops descending when no freedom is left). Within a level the weights blend:
    # level 1 serves (1 * tau_0 + 0.1 * (-5 N·m·s/rad * qd)) / 1.1, in level 0's null space.
    stack.add(wbc.JointDampingTask(robot, damping=5.0), priority=1, weight=0.1)
    controller = wbc.QPController(stack, solver=args.solver, name="my-osc")

    # The lab's push: 30 N along +x on the hand, from t = 3 s for 1 s.
    push = Push(force=(30.0, 0.0, 0.0), start=3.0, duration=1.0)
    if args.duration <= push.start:
        parser.error(f"--duration must be more than the push start ({push.start:g} s)")
    scenario = Scenario(reference=circle, push=push, duration=args.duration)
    log = run(robot, controller, scenario)

    m = log.metrics()
    print(f"{controller.name} (solver {args.solver}) at Kp = {args.kp:g} N/m, 30 N push from 3 s for 1 s:")
    print(f"  mean tracking error, 1 s to push   {m['mean_err_m'] * 1000:8.3f} mm")
    print(f"  peak displacement in the push      {m['peak_disp_m'] * 1000:8.1f} mm"
          f" (static spring F/Kp: {m['static_disp_pred_m'] * 1000:.1f} mm)")
    print(f"  peak commanded |F| in the push     {m['peak_force_n']:8.1f} N")
    worst = " ".join(f"{a:.0f}/{b:.0f}" for a, b in zip(m["max_abs_tau_nm"], m["tau_limit_nm"]))
    print(f"  peak |tau| / limit                 {worst} N·m")
    print(f"  joint range exceeded by            {m['joint_limit_violation_rad']:8.4f} rad")
    print(f"  controller step p50 / p99          {m['step_us_p50']:8.1f} / {m['step_us_p99']:.1f} µs")
    print(f"  QP failures / degraded steps       {m['qp_failures']:8d} / {controller.degraded_steps}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

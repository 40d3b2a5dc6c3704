"""Any arm from its URDF: Unitree's Z1, which wbc does not ship, under the lab's push.

``wbc.robots.from_urdf`` reads the URDF once for Pinocchio and MuJoCo, fixes the
gripper joint (off the path to the end effector), leaves out of the plant what
MuJoCo cannot read (listed in ``robot.dropped``) and computes what the URDF does
not state: armature, joint damping, acceleration and torque-rate limits, a home
and a reachable circle. On it, a stack composed by hand:

Level 0: operational-space control (OSC) of the end effector on the robot's circle.
Level 1: a posture toward the computed home.
Limits: torque (with the torque-rate band), joint position (viable), joint velocity.

Run from the repository root::

    python examples/any_robot.py [--steps 8000] [--urdf PATH --ee-frame LINK]
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

import wbc.apps.scenario
import wbc.limits
import wbc.qp_controller
import wbc.robots
import wbc.tasks
from wbc.robots.meshes import example_robot_data_urdf

#: Unitree Z1 (6 joints, 30-60 N·m) as example-robot-data installs it, controlled at its gripper's base.
Z1_URDF = "z1_description/urdf/z1.urdf"
Z1_EE_FRAME = "gripperStator"


def main(argv: list[str] | None = None) -> int:
    """Load the URDF, compose the stack, run the push scenario, print the metrics."""
    parser = argparse.ArgumentParser(description="A URDF wbc does not ship, a hand-made stack, the lab's push.")
    parser.add_argument("--urdf", default=None, help="URDF file (default: example-robot-data's Unitree Z1)")
    parser.add_argument("--ee-frame", default=None, help=f"end-effector link (default: the Z1's {Z1_EE_FRAME})")
    parser.add_argument("--steps", type=int, default=8000, help="control steps of 1 ms (default: 8000, 8 s)")
    parser.add_argument("--kp", type=float, default=1500.0, help="OSC stiffness [N/m] (default: 1500)")
    parser.add_argument("--headless", action="store_true", help="accepted; this script never opens a window")
    args = parser.parse_args(argv)
    if args.steps < 1:
        parser.error(f"--steps must be >= 1, got {args.steps}")
    if (args.urdf is None) != (args.ee_frame is None):
        parser.error("give --urdf and --ee-frame together")

    path = example_robot_data_urdf(Z1_URDF) if args.urdf is None else args.urdf
    robot = wbc.robots.from_urdf(path, args.ee_frame or Z1_EE_FRAME)
    print(f"{robot.name}: {robot.nv} joints {', '.join(robot.joint_names)}")
    print(f"  torque limits {robot.limits.tau_max.tolist()} N·m, computed home {np.round(robot.home, 3).tolist()} rad")
    print(f"  joint damping {np.round(robot.joint_damping, 2).tolist()} N·m·s/rad, "
          f"deceleration {np.round(robot.acceleration_limits, 1).tolist()} rad/s², "
          f"torque rate {robot.torque_rate_limit[0]:.0f} N·m/s")
    circle = robot.circle  # computed: through the home's end effector, at the lab's 0.25 Hz
    print(f"  circle: centre {np.round(circle.center, 3).tolist()} m, radius {circle.radius:g} m")
    print(f"  left out of the plant: {len(robot.dropped)} item(s)" + "".join(f"\n    {d}" for d in robot.dropped))

    stack = wbc.Stack(robot, wbc.default_limits(robot))  # torque-rate band: the robot's computed limit
    # Level 0: the end effector follows the circle, stiffness Kp [N/m], critically damped in task space.
    stack.add(wbc.OSCTask(robot, stiffness=args.kp, reference=circle), priority=0)
    # Level 1: in level 0's null space, toward the home: 10 N·m/rad, the robot's joint damping.
    stack.add(wbc.PostureTask(robot, stiffness=10.0), priority=1)
    controller = wbc.QPController(stack, name="z1-osc")

    # The lab's push: 30 N along +x on the end-effector link, from t = 3 s for 1 s.
    push = wbc.apps.scenario.Push(force=(30.0, 0.0, 0.0), start=3.0, duration=1.0)
    scenario = wbc.apps.scenario.Scenario(reference=circle, push=push, duration=args.steps * robot.dt)
    m = wbc.apps.scenario.run(robot, controller, scenario).metrics()

    print(f"{controller.name} at Kp = {args.kp:g} N/m, {m['steps']} steps, 30 N push from 3 s for 1 s:")
    print(f"  mean tracking error, 1 s to push   {m['mean_err_m'] * 1000:8.3f} mm")
    print(f"  peak displacement in the push      {m['peak_disp_m'] * 1000:8.1f} mm"
          f" (static spring F/Kp: {m['static_disp_pred_m'] * 1000:.1f} mm)")
    worst = " ".join(f"{a:.1f}/{b:.0f}" for a, b in zip(m["max_abs_tau_nm"], m["tau_limit_nm"], strict=True))
    print(f"  peak |tau| / limit                 {worst} N·m")
    print(f"  joint range exceeded by            {m['joint_limit_violation_rad']:8.4f} rad")
    print(f"  QP failures                        {m['qp_failures']:8d}")
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""The Universal Robots UR5, from example-robot-data's URDF (``ur_description/urdf/ur5_robot.urdf``).

Six joints, 150 N·m at the shoulder and elbow, 28 N·m at the wrist (the
URDF's effort limits), built by :func:`wbc.robots.from_urdf` with the
end effector at ``tool0``, the tool flange. What the URDF does not state
(armature, joint damping, acceleration and torque-rate limits) takes the
loader's computed defaults.
"""

from __future__ import annotations

import math

import numpy as np

from wbc.robot import Robot
from wbc.robots.meshes import example_robot_data_urdf
from wbc.robots.urdf import DEFAULT_TIMESTEP, from_urdf
from wbc.trajectory import Circle

#: The URDF, relative to example-robot-data's ``robots`` folder.
UR5_URDF = "ur_description/urdf/ur5_robot.urdf"

#: End-effector frame: the tool flange.
UR5_EE_FRAME = "tool0"

#: UR's usual start pose: upper arm up, forearm level, tool pointing down [rad].
#: The flange is then at (0.487, 0.109, 0.432) m.
UR5_HOME = np.array([0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, -math.pi / 2, 0.0])

#: The push scenario's circle on the UR5: the lab's radius and rate, centred
#: in front of the home (its start point 4 cm from the home flange) [m, Hz].
UR5_CIRCLE = Circle(center=(0.40, 0.11, 0.40), radius=0.10, frequency_hz=0.25)


def ur5(dt: float = DEFAULT_TIMESTEP) -> Robot:
    """Return the UR5 with its Pinocchio and MuJoCo models.

    Args:
        dt: Control period and simulation step [s].
    """
    return from_urdf(
        example_robot_data_urdf(UR5_URDF), UR5_EE_FRAME, home=UR5_HOME, circle=UR5_CIRCLE, dt=dt, name="ur5"
    )

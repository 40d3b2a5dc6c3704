"""The UFactory xArm7, from example-robot-data's URDF (``xarm_description/urdf/xarm7.urdf``).

Seven joints, 50 N·m (joints 1-2), 30 N·m (3-5) and 20 N·m (6-7), the URDF's
effort limits, built by :func:`wbc.robots.from_urdf` with the end effector at
``link_eef`` (the flange). The URDF's joint damping and friction are left out
of the plant (``robot.dropped``): the controllers model none. What the URDF
does not state takes the loader's computed defaults.
"""

from __future__ import annotations

import numpy as np

from wbc.robot import Robot
from wbc.robots.meshes import example_robot_data_urdf
from wbc.robots.urdf import DEFAULT_TIMESTEP, from_urdf
from wbc.trajectory import Circle

#: The URDF, relative to example-robot-data's ``robots`` folder.
XARM7_URDF = "xarm_description/urdf/xarm7.urdf"

#: End-effector frame: the flange.
XARM7_EE_FRAME = "link_eef"

#: Elbow and wrist bent, tool pointing down, the flange at (0.476, 0, 0.411) m [rad].
XARM7_HOME = np.array([0.0, 0.0, 0.0, 1.2, 0.0, 1.2, 0.0])

#: The push scenario's circle on the xArm7: the lab's radius and rate, its
#: start point 3 cm from the home flange [m, Hz].
XARM7_CIRCLE = Circle(center=(0.40, 0.0, 0.40), radius=0.10, frequency_hz=0.25)


def xarm7(dt: float = DEFAULT_TIMESTEP) -> Robot:
    """Return the xArm7 with its Pinocchio and MuJoCo models.

    Args:
        dt: Control period and simulation step [s].
    """
    return from_urdf(
        example_robot_data_urdf(XARM7_URDF), XARM7_EE_FRAME, home=XARM7_HOME, circle=XARM7_CIRCLE, dt=dt,
        name="xarm7",
    )

"""Robot descriptions shipped with :mod:`wbc`."""

from wbc.robots.fr3 import fr3
from wbc.robots.panda import (
    EE_FRAME,
    PANDA_ACCELERATION_LIMITS,
    PANDA_HOME,
    PANDA_JOINT_DAMPING,
    PANDA_JOINTS,
    PANDA_TORQUE_RATE,
    panda,
    panda_spec,
)

__all__ = [
    "EE_FRAME",
    "PANDA_ACCELERATION_LIMITS",
    "PANDA_HOME",
    "PANDA_JOINTS",
    "PANDA_JOINT_DAMPING",
    "PANDA_TORQUE_RATE",
    "fr3",
    "panda",
    "panda_spec",
]

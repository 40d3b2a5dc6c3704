"""Limits: hard inequality constraints shared by every priority level."""

from wbc.limits.joint_position_limit import PANDA_ACCELERATION_LIMITS, JointPositionLimit
from wbc.limits.joint_velocity_limit import JointVelocityLimit
from wbc.limits.limit import Limit
from wbc.limits.torque_limit import PANDA_TORQUE_RATE, TorqueLimit

__all__ = [
    "PANDA_ACCELERATION_LIMITS",
    "PANDA_TORQUE_RATE",
    "JointPositionLimit",
    "JointVelocityLimit",
    "Limit",
    "TorqueLimit",
    "default_limits",
]


def default_limits(robot, torque_rate=PANDA_TORQUE_RATE):  # type: ignore[no-untyped-def]
    """Return torque (with the torque-rate band), joint position and joint velocity limits for ``robot``.

    Args:
        robot: The robot.
        torque_rate: Torque-rate limit [N·m/s], scalar or ``(n_v,)``; ``None`` for none.
    """
    return [
        TorqueLimit(robot, rate=torque_rate),
        JointPositionLimit(robot, torque_rate=torque_rate),
        JointVelocityLimit(robot, torque_rate=torque_rate),
    ]

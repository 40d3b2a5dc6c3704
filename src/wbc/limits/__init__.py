"""Limits: hard inequality constraints shared by every priority level."""

from __future__ import annotations

import enum

from typing import TYPE_CHECKING, Any

from wbc.limits.joint_position_limit import JointPositionLimit
from wbc.limits.joint_velocity_limit import JointVelocityLimit
from wbc.limits.limit import Limit
from wbc.limits.torque_limit import TorqueLimit

if TYPE_CHECKING:
    from wbc.robot import Robot

__all__ = [
    "JointPositionLimit",
    "JointVelocityLimit",
    "ROBOT_DEFAULT",
    "Limit",
    "TorqueLimit",
    "default_limits",
]


class _RobotDefault(enum.Enum):
    ROBOT_DEFAULT = "the robot's own value"


#: Stands for "the robot's own value" where ``None`` already means "none".
ROBOT_DEFAULT: Any = _RobotDefault.ROBOT_DEFAULT


def default_limits(robot: Robot, torque_rate: Any = ROBOT_DEFAULT) -> list[Limit]:
    """Return torque (with the torque-rate band), joint position and joint velocity limits for ``robot``.

    A floating-base robot gets none: its contact QP (:class:`wbc.QPController`
    on a stack with contacts) holds the torque limits and the joint-position
    rows of its actuated joints itself.

    Args:
        robot: The robot.
        torque_rate: Torque-rate limit [N·m/s], scalar or ``(n_v,)``; ``None``
            for none; default the robot's ``torque_rate_limit``.
    """
    if robot.floating:
        return []
    if torque_rate is ROBOT_DEFAULT:
        torque_rate = robot.torque_rate_limit
    return [
        TorqueLimit(robot, rate=torque_rate),
        JointPositionLimit(robot, torque_rate=torque_rate),
        JointVelocityLimit(robot, torque_rate=torque_rate),
    ]

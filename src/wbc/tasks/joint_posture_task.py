"""The floating base's posture by its older name: :class:`wbc.PostureTask` with the contact QP's argument order."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from wbc.exceptions import TaskDefinitionError
from wbc.tasks.acceleration_gains import renamed_keyword
from wbc.tasks.posture_task import PostureTask

if TYPE_CHECKING:
    from wbc.robot import Robot

__all__ = ["JointPostureTask"]


class JointPostureTask(PostureTask):
    r"""A posture: :math:`\ddot q = k_p (q_d \ominus q) - k_d \nu` on the actuated joints (or the whole tangent space).

    The same task as :class:`wbc.PostureTask` on a floating base, with the
    arguments in this older order and a stiffer default.

    Args:
        robot: The floating-base robot.
        kp: :math:`k_p` [1/s²], scalar or one per row (``(na,)``, or ``(nv,)`` with ``base``); default 100.
        kd: :math:`k_d` [1/s]; default :math:`2\sqrt{k_p}` (critical).
        target: The configuration :math:`q_d` (Pinocchio's, ``(nq,)``); default the robot's standing pose.
        base: Whether the rows cover the base too (the whole configuration), not the joints alone.
        stiffness: Deprecated name of ``kp``; damping: of ``kd`` (a :class:`DeprecationWarning`).

    Raises:
        TaskDefinitionError: A fixed-base robot (its posture is ``PostureTask(robot, stiffness=...)``), a gain
            negative or of the wrong shape, or given under both of its names.
    """

    def __init__(self, robot: Robot, kp: Any = None, kd: Any = None, target: Any = None, base: bool = False, *,
                 stiffness: Any = None, damping: Any = None) -> None:
        if not robot.floating:
            msg = (f"{type(self).__name__} is a floating base's posture [1/s²]; the {robot.name}'s fixed base "
                   "takes PostureTask(robot, stiffness=...) [N·m/rad]")
            raise TaskDefinitionError(msg)
        kp = renamed_keyword(type(self).__name__, "kp", kp, "stiffness", stiffness, "1/s²")
        kd = renamed_keyword(type(self).__name__, "kd", kd, "damping", damping, "1/s")
        super().__init__(robot, target=target, base=base, kp=100.0 if kp is None else kp, kd=kd)

"""The floating base's posture by its older name: :class:`wbc.PostureTask` with the contact QP's argument order."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

from wbc.tasks.posture_task import PostureTask

if TYPE_CHECKING:
    from wbc.robot import Robot

__all__ = ["JointPostureTask"]


class JointPostureTask(PostureTask):
    r"""A posture: :math:`\ddot q = K (q_d \ominus q) - D \nu` on the actuated joints (or the whole tangent space).

    The same task as :class:`wbc.PostureTask` (on a floating base), with the
    arguments in this older order and a stiffer default.

    Args:
        robot: The floating-base robot.
        stiffness: :math:`K` [1/s²], scalar or one per row (``(na,)``, or ``(nv,)`` with ``base``).
        damping: :math:`D` [1/s]; default :math:`2\sqrt K`.
        target: The configuration :math:`q_d` (Pinocchio's, ``(nq,)``); default the robot's standing pose.
        base: Whether the rows cover the base too (the whole configuration), not the joints alone.
    """

    def __init__(self, robot: Robot, stiffness: Any = 100.0, damping: Any = None, target: Any = None,
                 base: bool = False) -> None:
        super().__init__(robot, target=target, stiffness=stiffness, damping=damping, base=base)

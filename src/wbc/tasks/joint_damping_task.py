"""Joint damping: brakes every joint; regularises the levels it sits in."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import nonnegative_vector
from wbc.kernels.task_terms import joint_torque_terms
from wbc.objective import Residual
from wbc.spec import JOINT, JOINT_GAINS, JOINT_SPRING, WEIGHT, TaskSpec
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.state import RobotState

#: No joint spring: :func:`~wbc.kernels.task_terms.joint_torque_terms` gets an empty stiffness.
_NO_SPRING = np.zeros(0)


class JointDampingTask(Task):
    r"""Viscous joint damping as a task, in the M⁻¹ torque metric.

    .. math::

        r = \ddot q + M^{-1} D_q \dot q, \qquad W = M

    i.e. the cost :math:`\tfrac{w}{2}\|\tau - h + D_q\dot q\|^2_{M^{-1}}`: the
    torque closest to pure damping in the kinetic-energy metric. It is full
    rank, so it makes any level it is in strictly convex; one level below an
    :class:`~wbc.tasks.ImpedanceTask` with the same :math:`D_q` it completes
    the lab's J^T law.

    Args:
        robot: The robot.
        damping: :math:`D_q`, scalar or ``(n_v,)`` [N·m·s/rad]; default the
            robot's ``joint_damping``.
    """

    def __init__(
        self, robot: Robot, damping: Any = None
    ) -> None:
        super().__init__()
        self.damping = nonnegative_vector("damping", robot.joint_damping if damping is None else damping, robot.nv)
        self._identity = np.eye(robot.nv)

    def compute_residual(self, state: RobotState, t: float) -> Residual:
        r"""Return :math:`(I, -M^{-1} D_q \dot q, M)`."""
        # One compiled call (reference: the numpy products in the docstring).
        neg_tau0, b = joint_torque_terms(_NO_SPRING, state.q, state.q, self.damping, state.v, state.M_inv)
        return Residual(self._identity, b, state.M, full_rank=True, unweighted=(state.M, neg_tau0))

    def compiled_spec(self) -> TaskSpec:
        """A joint task without a spring (:mod:`wbc.spec`)."""
        return TaskSpec(JOINT, -1, 0, self.damping.shape[0])

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write weight and damping into ``out`` (:mod:`wbc.spec`)."""
        n = self.damping.shape[0]
        out[WEIGHT] = self.weight
        out[JOINT_SPRING] = 0.0
        out[JOINT_GAINS + 2 * n :] = self.damping

    def __repr__(self) -> str:
        return f"JointDampingTask(damping={self.damping.tolist()}, weight={self.weight:g}, priority={self.priority})"

"""Joint-space posture, meant for the null space of the Cartesian tasks."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import nonnegative_vector, readonly, vector
from wbc.kernels.task_terms import joint_torque_terms
from wbc.objective import Residual
from wbc.spec import JOINT, JOINT_GAINS, JOINT_SPRING, WEIGHT, TaskSpec
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.state import RobotState


class PostureTask(Task):
    r"""Joint-space spring-damper toward a posture, as a torque in the M⁻¹ metric.

    .. math::

        \tau_0 &= K_q (q_d - q) - D_q \dot q \quad [N·m] \\
        r &= \ddot q - M^{-1}\tau_0, \qquad W = M

    so the cost is :math:`\tfrac{w}{2} (\tau - h - \tau_0)^T M^{-1} (\tau - h - \tau_0)`.
    One level below a Cartesian task it contributes the dynamically consistent
    null-space torque :math:`N^T \tau_0` of Khatib's law.

    Args:
        robot: The robot.
        target: Posture :math:`q_d`, shape ``(n_q,)`` [rad]; default ``robot.home``.
        stiffness: :math:`K_q`, scalar or ``(n_v,)`` [N·m/rad].
        damping: :math:`D_q`, scalar or ``(n_v,)`` [N·m·s/rad]; default the
            robot's ``joint_damping``.
    """

    def __init__(
        self,
        robot: Robot,
        target: Any = None,
        stiffness: Any = 10.0,
        damping: Any = None,
    ) -> None:
        super().__init__()
        self.nv = robot.nv
        self.nq = robot.nq
        self.target = vector("target", robot.home if target is None else target, robot.nq)
        self._stiffness = readonly(nonnegative_vector("stiffness", stiffness, robot.nv))
        self._damping = readonly(
            nonnegative_vector("damping", robot.joint_damping if damping is None else damping, robot.nv)
        )
        self._identity = np.eye(robot.nv)

    @property
    def stiffness(self) -> np.ndarray:
        """:math:`K_q`, shape ``(n_v,)`` [N·m/rad]; set it as :meth:`set_stiffness` does."""
        return self._stiffness

    @stiffness.setter
    def stiffness(self, value: Any) -> None:
        self.set_stiffness(value)

    @property
    def damping(self) -> np.ndarray:
        """:math:`D_q`, shape ``(n_v,)`` [N·m·s/rad]; set it as :meth:`set_damping` does."""
        return self._damping

    @damping.setter
    def damping(self, value: Any) -> None:
        self.set_damping(value)

    def set_stiffness(self, stiffness: Any) -> None:
        """Set :math:`K_q`, scalar or ``(n_v,)`` [N·m/rad].

        Raises:
            TaskDefinitionError: Negative, not finite, or of another shape.
        """
        self._stiffness = readonly(nonnegative_vector("stiffness", stiffness, self.nv))

    def set_damping(self, damping: Any) -> None:
        """Set :math:`D_q`, scalar or ``(n_v,)`` [N·m·s/rad].

        Raises:
            TaskDefinitionError: Negative, not finite, or of another shape.
        """
        self._damping = readonly(nonnegative_vector("damping", damping, self.nv))

    def set_target(self, target: Any) -> None:
        """Set the posture :math:`q_d`, shape ``(n_q,)`` [rad].

        Raises:
            TaskDefinitionError: Wrong shape, NaN or inf.
        """
        self.target = vector("target", target, self.nq)

    def set_target_from_state(self, state: RobotState) -> None:
        """Hold the current posture."""
        self.set_target(state.q)

    def torque(self, state: RobotState) -> np.ndarray:
        r"""Return :math:`\tau_0 = K_q (q_d - q) - D_q \dot q` [N·m]."""
        return self.stiffness * (self.target - state.q) - self.damping * state.v

    def compute_residual(self, state: RobotState, t: float) -> Residual:
        r"""Return :math:`(I, M^{-1}\tau_0, M)`."""
        # One compiled call for tau0 (reference: torque()), M^-1 tau0 and -tau0.
        neg_tau0, b = joint_torque_terms(self.stiffness, self.target, state.q, self.damping, state.v, state.M_inv)
        return Residual(self._identity, b, state.M, full_rank=True, unweighted=(state.M, neg_tau0))

    def compiled_spec(self) -> TaskSpec:
        """A joint task with a spring (:mod:`wbc.spec`)."""
        return TaskSpec(JOINT, -1, 0, self.nv)

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write weight, stiffness, target and damping into ``out`` (:mod:`wbc.spec`)."""
        n = self.nv
        out[WEIGHT] = self.weight
        out[JOINT_SPRING] = 1.0
        out[JOINT_GAINS : JOINT_GAINS + n] = self.stiffness
        out[JOINT_GAINS + n : JOINT_GAINS + 2 * n] = self.target
        out[JOINT_GAINS + 2 * n :] = self.damping

    def __repr__(self) -> str:
        return (
            f"PostureTask(stiffness={self.stiffness.tolist()}, damping={self.damping.tolist()}, "
            f"weight={self.weight:g}, priority={self.priority})"
        )

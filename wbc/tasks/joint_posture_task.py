"""A posture of a floating-base robot's joints, or of its whole configuration (:mod:`wbc.contact_qp`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc._validation import nonnegative_vector, vector
from wbc.objective import Residual
from wbc.spec import POSTURE, POSTURE_GAINS, WEIGHT, WHOLE_POSTURE, TaskSpec, posture_params
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from wbc.floating_state import FloatingState
    from wbc.robot import Robot

__all__ = ["JointPostureTask"]


class JointPostureTask(Task):
    r"""A posture: :math:`\ddot q = K (q_d \ominus q) - D \nu` on the actuated joints (or the whole tangent space).

    Args:
        robot: The floating-base robot.
        stiffness: :math:`K` [1/s²], scalar or one per row (``(na,)``, or ``(nv,)`` with ``base``).
        damping: :math:`D` [1/s]; default :math:`2\sqrt K`.
        target: The configuration :math:`q_d` (Pinocchio's, ``(nq,)``); default the robot's standing pose.
        base: Whether the rows cover the base too (the whole configuration), not the joints alone.
    """

    def __init__(self, robot: Robot, stiffness: Any = 100.0, damping: Any = None, target: Any = None,
                 base: bool = False) -> None:
        super().__init__()
        self.model = robot.pin_model
        self.nq = robot.nq
        self.base = bool(base)
        self.first = 0 if self.base else 6
        rows = robot.nv - self.first
        self.stiffness = nonnegative_vector("stiffness", stiffness, rows)
        self.damping = 2.0 * np.sqrt(self.stiffness) if damping is None else nonnegative_vector("damping", damping, rows)
        self.target = robot.standing.copy() if target is None else vector("target", target, robot.nq)
        self._A: np.ndarray | None = None

    def compiled_spec(self) -> TaskSpec:
        """One row per joint (and the base's six with ``base``) (:mod:`wbc.spec`, ``POSTURE_*``)."""
        rows = self.stiffness.shape[0]
        return TaskSpec(WHOLE_POSTURE if self.base else POSTURE, -1, 0, rows, posture_params(rows, self.nq))

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write weight, stiffness, damping and the target configuration into ``out`` (``POSTURE_*``)."""
        rows = self.stiffness.shape[0]
        out[WEIGHT] = self.weight
        out[POSTURE_GAINS : POSTURE_GAINS + rows] = self.stiffness
        out[POSTURE_GAINS + rows : POSTURE_GAINS + 2 * rows] = self.damping
        out[POSTURE_GAINS + 2 * rows : POSTURE_GAINS + 2 * rows + self.nq] = self.target

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state``."""
        error = pin.difference(self.model, state.q, self.target)[self.first :]
        b = self.stiffness * error - self.damping * state.v[self.first :]
        if self._A is None or self._A.shape[1] != state.nx:
            A = np.zeros((state.nv - self.first, state.nx))
            A[:, self.first : state.nv] = np.eye(state.nv - self.first)
            self._A = A
        return Residual(self._A, b)

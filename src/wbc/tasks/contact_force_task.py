"""The contact forces of a floating-base robot towards a reference (:mod:`wbc.contact_qp`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import vector
from wbc.objective import Residual
from wbc.spec import CONTACT_FORCE, FORCE_PARAMS, FORCE_ROWS, WEIGHT, TaskSpec
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from wbc.floating_state import FloatingState
    from wbc.robot import Robot

__all__ = ["ContactForceTask"]


class ContactForceTask(Task):
    """The active contacts' forces towards a reference: zero (least norm) by default.

    Args:
        robot: The floating-base robot (unused but for symmetry with the other tasks).
        reference: A callable ``reference(state) -> (nf,)`` of the wanted forces, or ``None`` for zero.
    """

    def __init__(self, robot: Robot, reference: Any = None) -> None:
        super().__init__()
        self.reference = reference

    def compiled_spec(self) -> TaskSpec | None:
        """One row per contact-force coordinate toward zero (:mod:`wbc.spec`); ``None`` with a reference (a Python
        callable: the general path)."""
        if self.reference is not None:
            return None
        return TaskSpec(CONTACT_FORCE, -1, 0, FORCE_ROWS, FORCE_PARAMS)

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write the weight into ``out``."""
        out[WEIGHT] = self.weight

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state``."""
        A = np.zeros((state.nf, state.nx))
        A[:, state.nv :] = np.eye(state.nf)
        b = np.zeros(state.nf) if self.reference is None else vector("reference", self.reference(state), state.nf)
        return Residual(A, b)

"""The floating base's orientation held on SO(3) (:mod:`wbc.contact_qp`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc._validation import rotation_matrix, scalar
from wbc.objective import Residual
from wbc.spec import (
    ORIENTATION,
    ORIENTATION_DAMPING,
    ORIENTATION_ON,
    ORIENTATION_PARAMS,
    ORIENTATION_STIFFNESS,
    ORIENTATION_TARGET,
    WEIGHT,
    TaskSpec,
)
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from wbc.floating_state import FloatingState
    from wbc.robot import Robot

__all__ = ["BaseOrientationTask"]


class BaseOrientationTask(Task):
    r"""The base's orientation held on SO(3): :math:`\dot\omega = K \log(R_d R^\top) - D\omega`.

    Args:
        robot: The floating-base robot.
        stiffness: :math:`K` [1/s²]; damping: :math:`D` [1/s], default :math:`2\sqrt K`.
        target: The target rotation (base to world); default the base's at the first step.
    """

    def __init__(self, robot: Robot, stiffness: float = 400.0, damping: float | None = None,
                 target: Any = None) -> None:
        super().__init__()
        self.frame_id = robot.pin_model.getFrameId(robot.base_frame)
        self.stiffness = scalar("stiffness", stiffness, minimum=0.0)
        self.damping = 2.0 * math.sqrt(self.stiffness) if damping is None else scalar("damping", damping, minimum=0.0)
        self.target: np.ndarray | None = None if target is None else rotation_matrix("target", target)

    def compiled_spec(self) -> TaskSpec:
        """Three angular rows on the base's frame (:mod:`wbc.spec`, ``ORIENTATION_*``)."""
        return TaskSpec(ORIENTATION, self.frame_id, 3, 3, ORIENTATION_PARAMS)

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write weight, stiffness, damping and the target rotation into ``out`` (``ORIENTATION_*``)."""
        out[WEIGHT] = self.weight
        out[ORIENTATION_STIFFNESS] = self.stiffness
        out[ORIENTATION_DAMPING] = self.damping
        out[ORIENTATION_TARGET : ORIENTATION_TARGET + 9] = np.asarray(self.target).ravel()
        out[ORIENTATION_ON] = 1.0

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state``."""
        R = state.placement(self.frame_id).rotation
        if self.target is None:
            self.target = R.copy()
        J = state.frame_jacobian(self.frame_id)[3:]
        omega = J @ state.v
        b = self.stiffness * pin.log3(self.target @ R.T) - self.damping * omega - state.frame_drift(self.frame_id)[3:]
        return Residual(state.pad(J), b)

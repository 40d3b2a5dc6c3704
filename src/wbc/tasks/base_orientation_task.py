"""The floating base's orientation held on SO(3) (:mod:`wbc.contact_qp`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc._validation import rotation_matrix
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
from wbc.tasks.acceleration_gains import AccelerationGains
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from wbc.floating_state import FloatingState
    from wbc.robot import Robot

__all__ = ["BaseOrientationTask"]


class BaseOrientationTask(AccelerationGains, Task):
    r"""The base's orientation held on SO(3): :math:`\dot\omega = k_p \log(R_d R^\top) - k_d\omega`.

    Args:
        robot: The floating-base robot.
        kp: :math:`k_p` [1/s²]; default 400.
        kd: :math:`k_d` [1/s]; default :math:`2\sqrt{k_p}` (critical).
        target: The target rotation (base to world); default the base's at the first step.
        stiffness: Deprecated name of ``kp``; damping: of ``kd`` (a :class:`DeprecationWarning`).

    Raises:
        TaskDefinitionError: A gain negative or not finite, or given under both of its names.
    """

    def __init__(self, robot: Robot, kp: float | None = None, kd: float | None = None, target: Any = None, *,
                 stiffness: float | None = None, damping: float | None = None) -> None:
        super().__init__()
        self.frame_id = robot.pin_model.getFrameId(robot.base_frame)
        self.init_gains(kp, kd, 400.0, stiffness=stiffness, damping=damping)
        self.target: np.ndarray | None = None if target is None else rotation_matrix("target", target)

    def compiled_spec(self) -> TaskSpec:
        """Three angular rows on the base's frame (:mod:`wbc.spec`, ``ORIENTATION_*``)."""
        return TaskSpec(ORIENTATION, self.frame_id, 3, 3, ORIENTATION_PARAMS)

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write weight, ``kp``, ``kd`` and the target rotation into ``out`` (``ORIENTATION_*``)."""
        out[WEIGHT] = self.weight
        out[ORIENTATION_STIFFNESS] = self.kp
        out[ORIENTATION_DAMPING] = self.kd
        out[ORIENTATION_TARGET : ORIENTATION_TARGET + 9] = np.asarray(self.target).ravel()
        out[ORIENTATION_ON] = 1.0

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state``."""
        R = state.placement(self.frame_id).rotation
        if self.target is None:
            self.target = R.copy()
        J = state.frame_jacobian(self.frame_id)[3:]
        omega = J @ state.v
        b = self.kp * pin.log3(self.target @ R.T) - self.kd * omega - state.frame_drift(self.frame_id)[3:]
        return Residual(state.pad(J), b)

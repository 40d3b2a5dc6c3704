"""A frame's position (a hand) of a floating-base robot following a target (:mod:`wbc.contact_qp`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import vector
from wbc.objective import Residual
from wbc.spec import FRAME_DAMPING, FRAME_ON, FRAME_PARAMS, FRAME_POSITION, FRAME_STIFFNESS, FRAME_TARGET, WEIGHT, TaskSpec
from wbc.tasks.acceleration_gains import AccelerationGains
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from wbc.floating_state import FloatingState
    from wbc.robot import Robot

__all__ = ["FramePositionTask"]


class FramePositionTask(AccelerationGains, Task):
    r"""A frame's position follows a target: :math:`\ddot p = k_p (p_d - p) - k_d \dot p`.

    Args:
        robot: The floating-base robot.
        frame: The frame (a hand).
        kp: :math:`k_p` [1/s²], scalar or ``(3,)``; default 100.
        kd: :math:`k_d` [1/s], scalar or ``(3,)``; default :math:`2\sqrt{k_p}` (critical).
        target: The target position [m]; default where the frame is at the first step.
        stiffness: Deprecated name of ``kp``; damping: of ``kd`` (a :class:`DeprecationWarning`).

    Raises:
        FrameNotFound: The model has no such frame.
        TaskDefinitionError: A gain negative, not finite or of the wrong shape, or given under both of its names.
    """

    def __init__(self, robot: Robot, frame: str, kp: Any = None, kd: Any = None, target: Any = None, *,
                 stiffness: Any = None, damping: Any = None) -> None:
        super().__init__()
        self.frame_id = robot.frame(frame)  # FrameNotFound, listing the frames
        self.frame_name = frame
        self.init_gains(kp, kd, 100.0, size=3, stiffness=stiffness, damping=damping)
        self.target: np.ndarray | None = None if target is None else vector("target", target, 3)

    def set_target(self, position: Any) -> None:
        """Move the target to ``position`` [m]."""
        self.target = vector("position", position, 3)

    def position(self, state: FloatingState) -> np.ndarray:
        """The frame's position in ``state`` [m]."""
        return state.placement(self.frame_id).translation.copy()

    def compiled_spec(self) -> TaskSpec:
        """Three linear rows on the frame's origin (:mod:`wbc.spec`, ``FRAME_*``)."""
        return TaskSpec(FRAME_POSITION, self.frame_id, 0, 3, FRAME_PARAMS)

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write weight, gains and target into ``out`` (``FRAME_*``: no feed-forward, offset zero, on)."""
        out[WEIGHT] = self.weight
        out[FRAME_STIFFNESS : FRAME_STIFFNESS + 3] = self.kp
        out[FRAME_DAMPING : FRAME_DAMPING + 3] = self.kd
        out[FRAME_TARGET : FRAME_TARGET + 3] = self.target
        out[FRAME_ON] = 1.0  # no feed-forward, offset zero (the layout's zeros)

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state``."""
        p = self.position(state)
        if self.target is None:
            self.target = p.copy()
        J = state.frame_jacobian(self.frame_id)[:3]
        b = self.kp * (self.target - p) - self.kd * (J @ state.v) - state.frame_drift(self.frame_id)[:3]
        return Residual(state.pad(J), b)

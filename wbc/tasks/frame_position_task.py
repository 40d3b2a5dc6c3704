"""A frame's position (a hand) of a floating-base robot following a target (:mod:`wbc.contact_qp`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import nonnegative_vector, vector
from wbc.objective import Residual
from wbc.spec import FRAME_DAMPING, FRAME_ON, FRAME_PARAMS, FRAME_POSITION, FRAME_STIFFNESS, FRAME_TARGET, WEIGHT, TaskSpec
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from wbc.floating_state import FloatingState
    from wbc.robot import Robot

__all__ = ["FramePositionTask"]


class FramePositionTask(Task):
    r"""A frame's position follows a target: :math:`\ddot p = K (p_d - p) - D \dot p + \ddot p_d`.

    Args:
        robot: The floating-base robot.
        frame: The frame (a hand).
        stiffness: :math:`K` [1/s²], scalar or ``(3,)``; damping: :math:`D` [1/s], default :math:`2\sqrt K`.
        target: The target position [m]; default where the frame is at the first step.

    Raises:
        FrameNotFound: The model has no such frame.
    """

    def __init__(self, robot: Robot, frame: str, stiffness: Any = 100.0, damping: Any = None,
                 target: Any = None) -> None:
        super().__init__()
        self.frame_id = robot.frame(frame)  # FrameNotFound, listing the frames
        self.frame_name = frame
        self.stiffness = nonnegative_vector("stiffness", stiffness, 3)
        self.damping = 2.0 * np.sqrt(self.stiffness) if damping is None else nonnegative_vector("damping", damping, 3)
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
        out[FRAME_STIFFNESS : FRAME_STIFFNESS + 3] = self.stiffness
        out[FRAME_DAMPING : FRAME_DAMPING + 3] = self.damping
        out[FRAME_TARGET : FRAME_TARGET + 3] = self.target
        out[FRAME_ON] = 1.0  # no feed-forward, offset zero (the layout's zeros)

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state``."""
        p = self.position(state)
        if self.target is None:
            self.target = p.copy()
        J = state.frame_jacobian(self.frame_id)[:3]
        b = self.stiffness * (self.target - p) - self.damping * (J @ state.v) - state.frame_drift(self.frame_id)[:3]
        return Residual(state.pad(J), b)

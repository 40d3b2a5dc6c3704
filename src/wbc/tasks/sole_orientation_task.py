r"""A swinging sole's orientation held on SO(3) (:mod:`wbc.contact_qp`), idle while the foot stands.

:math:`\dot\omega_{ref} = k_p \log(R_d R^\top) - k_d\omega` on the foot link's
angular rows (world axes), as :class:`~wbc.tasks.BaseOrientationTask` on the
base: with :class:`~wbc.tasks.SwingFootTask` on the sole's centre it makes
the 6-D swing of a sole (flat, at its step's yaw). With no target (a foot in
stance, its sole contact holding it) the rows are zero.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc._validation import rotation_matrix
from wbc.objective import Residual
from wbc import spec
from wbc.tasks.acceleration_gains import AccelerationGains
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from wbc.floating_state import FloatingState
    from wbc.robot import Robot

__all__ = ["SoleOrientationTask"]


class SoleOrientationTask(AccelerationGains, Task):
    """A foot link's orientation toward ``target`` (a rotation, link to world), or idle when ``target`` is ``None``.

    Args:
        robot: The floating-base robot.
        frame: The foot link.
        kp: :math:`k_p` [1/s²]; default 400.
        kd: :math:`k_d` [1/s]; default :math:`2\\sqrt{k_p}` (critical).
        target: The target rotation; default ``None`` (idle).
        stiffness: Deprecated name of ``kp``; damping: of ``kd`` (a :class:`DeprecationWarning`).

    Raises:
        FrameNotFound: The model has no such frame.
        TaskDefinitionError: A gain negative or not finite, or given under both of its names.
    """

    def __init__(self, robot: Robot, frame: str, kp: float | None = None, kd: float | None = None,
                 target: Any = None, *, stiffness: float | None = None, damping: float | None = None) -> None:
        super().__init__()
        self.frame_id = robot.frame(frame)  # FrameNotFound, listing the frames
        self.frame_name = frame
        self.init_gains(kp, kd, 400.0, stiffness=stiffness, damping=damping)
        self.target: np.ndarray | None = None if target is None else rotation_matrix("target", target)

    def idle(self) -> None:
        """No target: the rows are zero."""
        self.target = None

    @property
    def active(self) -> bool:
        """Whether the task has a target."""
        return self.target is not None

    @property
    def compiled_ready(self) -> bool:
        """Always: an idle sole (no target) has zero rows."""
        return True

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write weight, gains, whether it is on and a set target into ``out`` (``ORIENTATION_*``)."""
        out[spec.WEIGHT] = self.weight
        out[spec.ORIENTATION_STIFFNESS] = self.kp
        out[spec.ORIENTATION_DAMPING] = self.kd
        out[spec.ORIENTATION_ON] = 0.0 if self.target is None else 1.0
        if self.target is not None:
            out[spec.ORIENTATION_TARGET : spec.ORIENTATION_TARGET + 9] = np.asarray(self.target).ravel()

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state`` (zero when idle)."""
        if self.target is None:
            return Residual(np.zeros((3, state.nx)), np.zeros(3))
        R = state.placement(self.frame_id).rotation
        J = state.frame_jacobian(self.frame_id)[3:]
        omega = J @ state.v
        b = self.kp * pin.log3(self.target @ R.T) - self.kd * omega - state.frame_drift(self.frame_id)[3:]
        return Residual(state.pad(J), b)

    def compiled_spec(self) -> spec.TaskSpec:
        """Three angular rows on the foot link's frame, off while idle (:mod:`wbc.spec`, ``ORIENTATION_*``)."""
        return spec.TaskSpec(spec.ORIENTATION, self.frame_id, 3, 3, spec.ORIENTATION_PARAMS)

    def __repr__(self) -> str:
        return f"SoleOrientationTask({self.frame_name!r}, weight={self.weight:g}, priority={self.priority})"

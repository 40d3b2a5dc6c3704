"""Per-step robot kinematics and dynamics, computed once and shared by every task."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from collections.abc import Mapping


@dataclass(frozen=True)
class FrameState:
    r"""Kinematics of one frame at one instant.

    All vectors and Jacobians are expressed in the world-aligned frame at the
    frame's origin (Pinocchio's ``LOCAL_WORLD_ALIGNED``): the linear rows give
    the velocity of the frame origin in world coordinates and the angular rows
    the angular velocity in world coordinates.

    Attributes:
        frame_id: Pinocchio frame index.
        position: Origin of the frame in the world, shape ``(3,)`` [m].
        rotation: Rotation from the frame to the world, shape ``(3, 3)``.
        jacobian: :math:`J`, shape ``(6, n_v)``, linear rows first
            [m/rad, 1].
        jacobian_dot_v: :math:`\dot J \dot q`, shape ``(6,)``: the frame's
            classical acceleration when :math:`\ddot q = 0` [m/s², rad/s²].
        velocity: :math:`J \dot q`, shape ``(6,)`` [m/s, rad/s].
    """

    frame_id: int
    position: np.ndarray
    rotation: np.ndarray
    jacobian: np.ndarray
    jacobian_dot_v: np.ndarray
    velocity: np.ndarray


@dataclass(frozen=True)
class RobotState:
    r"""Kinematics and dynamics of the robot at one control step.

    Computed by :meth:`wbc.Robot.compute_state`; every array is read-only.
    The equations of motion it describes are

    .. math::

        M(q)\,\ddot q + h(q, \dot q) = \tau + J^T f_{ext},

    where :math:`h` gathers Coriolis, centrifugal and gravity torques.

    Attributes:
        q: Joint positions, shape ``(n_q,)`` [rad].
        v: Joint velocities, shape ``(n_v,)`` [rad/s].
        M: Joint-space mass matrix including rotor armature, shape
            ``(n_v, n_v)`` [kg·m²].
            ``None`` when the state was computed without it.
        M_inv: :math:`M^{-1}`, shape ``(n_v, n_v)`` [1/(kg·m²)]; ``None`` when
            not computed.
        h: Bias torques :math:`C(q,\dot q)\dot q + g(q)`, shape ``(n_v,)`` [N·m].
        frames: Kinematics of the frames that were asked for, by frame id.
    """

    q: np.ndarray
    v: np.ndarray
    M: np.ndarray | None
    h: np.ndarray
    frames: Mapping[int, FrameState]
    M_inv: np.ndarray | None = None

    def frame(self, frame_id: int) -> FrameState:
        """Return the kinematics of a frame computed for this state.

        Args:
            frame_id: Pinocchio frame index, from :meth:`wbc.Robot.frame`.

        Raises:
            KeyError: The frame was not requested when the state was computed.
        """
        try:
            return self.frames[frame_id]
        except KeyError:
            msg = (
                f"frame id {frame_id} was not computed for this state; pass it in "
                "`frames=` to Robot.compute_state"
            )
            raise KeyError(msg) from None

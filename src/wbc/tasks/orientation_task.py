"""Orientation only: the operational-space law on a frame's three rotational rows."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc.exceptions import TaskDefinitionError
from wbc.spec import (
    CARTESIAN_DAMPING,
    CARTESIAN_FIXED_DAMPING,
    CARTESIAN_RATIO,
    CARTESIAN_ROTATION,
    CARTESIAN_STIFFNESS,
    OSC,
    WEIGHT,
    TaskSpec,
)
from wbc.tasks.osc_task import OSCTask

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.state import FrameState, RobotState


class OrientationTask(OSCTask):
    r"""Operational-space orientation task: a rotational spring-damper at a frame, its position free.

    With :math:`R_d` the target orientation and :math:`\omega` the frame's
    angular velocity (world frame),

    .. math::

        e_R &= \log(R_d R^T) \quad [rad], \qquad \tau_R = K e_R - D \omega \quad [N·m] \\
        a^* &= \Lambda_R^{-1} \tau_R, \qquad
        r = J_\omega \ddot q - (a^* - \dot J_\omega \dot q), \qquad W = \Lambda_R = (J_\omega M^{-1} J_\omega^T)^{-1}

    :math:`J_\omega` is the frame's angular Jacobian (world-aligned). It
    constrains only the three rotational rows, so a position task at the same
    or another level is not pulled against (a 6-D task with zero positional
    stiffness would hold the position still). :math:`D` is critical in task
    space by default, as for :class:`OSCTask`.

    Args:
        robot: The robot.
        stiffness: :math:`K`, scalar or ``(3,)`` [N·m/rad].
        damping_ratio: :math:`\zeta` of the closed loop, in [0, 10].
        damping: Fixed diagonal :math:`D`, scalar or ``(3,)`` [N·m·s/rad];
            overrides ``damping_ratio``.
        frame: Frame name; default ``robot.ee_frame``.
        target: Target orientation :math:`R_d`, a rotation matrix ``(3, 3)``
            (frame to world); default the frame's orientation at the first step.

    Raises:
        TaskDefinitionError: A bad gain or rotation.
        FrameNotFound: Unknown frame.
    """

    def __init__(
        self,
        robot: Robot,
        stiffness: Any = 150.0,
        damping_ratio: float = 1.0,
        damping: Any = None,
        frame: str | None = None,
        target: Any = None,
    ) -> None:
        super().__init__(robot, stiffness, damping_ratio=damping_ratio, damping=damping, frame=frame)
        if target is not None:
            self.set_orientation_target(target)

    def set_target(self, rotation: Any, velocity: Any = None, acceleration: Any = None) -> None:  # type: ignore[override]
        """Hold the orientation ``rotation``, a ``(3, 3)`` rotation matrix (frame to world), at rest.

        Raises:
            TaskDefinitionError: Not a rotation matrix; a velocity or acceleration given.
        """
        if velocity is not None or acceleration is not None:
            msg = "OrientationTask holds an orientation at rest: velocity and acceleration must be None"
            raise TaskDefinitionError(msg)
        self.set_orientation_target(rotation)

    def set_target_from_state(self, state: RobotState) -> None:
        """Hold the frame as oriented as it is in ``state``."""
        self.set_orientation_target(state.frame(self.frame_id).rotation)

    def errors(self, ee: FrameState, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return :math:`(e_R, -\\omega, 0)`, each ``(3,)`` [rad, rad/s, rad/s²], world frame."""
        if self.orientation_target is None:
            self.orientation_target = ee.rotation.copy()
        return pin.log3(self.orientation_target @ ee.rotation.T), -ee.velocity[3:], np.zeros(3)

    def jacobian(self, ee: FrameState) -> np.ndarray:
        """The frame's angular Jacobian rows, ``(3, n_v)``, world-aligned."""
        return ee.jacobian[3:]

    def jacobian_dot_v(self, ee: FrameState) -> np.ndarray:
        r"""The angular part of :math:`\dot J \dot q`, shape ``(3,)`` [rad/s²]."""
        return ee.jacobian_dot_v[3:]

    def compiled_spec(self) -> TaskSpec:
        """An OSC task on the frame's angular rows (:mod:`wbc.spec`)."""
        return TaskSpec(OSC, self.frame_id, 3, 3)

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write weight, orientation target and gains into ``out`` (:mod:`wbc.spec`)."""
        if self.orientation_target is None:
            self.orientation_target = np.array(rotation)
        out[WEIGHT] = self.weight
        out[CARTESIAN_ROTATION : CARTESIAN_ROTATION + 9] = self.orientation_target.ravel()
        out[CARTESIAN_STIFFNESS : CARTESIAN_STIFFNESS + 3] = self.stiffness
        out[CARTESIAN_RATIO] = self.damping_ratio
        if self.damping is None:
            out[CARTESIAN_FIXED_DAMPING] = 0.0
        else:
            out[CARTESIAN_DAMPING : CARTESIAN_DAMPING + 3] = self.damping
            out[CARTESIAN_FIXED_DAMPING] = 1.0

    def compiled_targets(self, t: float, out: np.ndarray) -> None:
        """Nothing changes with time alone: the orientation target is held."""

    def __repr__(self) -> str:
        return (
            f"OrientationTask(frame={self.frame_name!r}, stiffness={self.stiffness.tolist()}, "
            f"damping_ratio={self.damping_ratio:g}, weight={self.weight:g}, priority={self.priority})"
        )

"""An operational-space task on the orientation of a frame alone."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc._kernels import osc_terms
from wbc._validation import nonnegative_vector, scalar
from wbc.objective import Residual
from wbc.spec import OSC, TaskSpec
from wbc.tasks.cartesian_task import CartesianTask

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.state import FrameState, RobotState


class OrientationTask(CartesianTask):
    r"""Operational-space control of a frame's orientation (Khatib), the three angular rows.

    With :math:`e_R = \log(R_d R^T)` [rad] (world frame) and the angular
    velocity :math:`\omega` [rad/s]:

    .. math::

        F &= K e_R - D \omega \quad [N·m] \\
        a^* &= \Lambda^{-1} F \quad [rad/s^2] \\
        r &= J_\omega \ddot q - (a^* - \dot J_\omega \dot q), \qquad W = \Lambda = (J_\omega M^{-1} J_\omega^T)^{-1}

    the rotational half of a 6-D :class:`~wbc.tasks.OSCTask`, so that position
    and orientation can sit at different priority levels. :math:`D` is
    critical in task space at ``damping_ratio`` unless ``damping`` fixes it.
    The target is at rest; by default the frame's orientation at the first
    evaluation.

    Args:
        robot: The robot.
        stiffness: :math:`K`, scalar or ``(3,)`` [N·m/rad].
        damping_ratio: :math:`\zeta`, in [0, 10].
        damping: Fixed diagonal :math:`D`, scalar or ``(3,)`` [N·m·s/rad].
        frame: Frame name; default ``robot.ee_frame``.
        weight: Weight within the level.
        priority: Priority level (0 highest).
    """

    def __init__(
        self,
        robot: Robot,
        stiffness: Any = 150.0,
        damping_ratio: float = 1.0,
        damping: Any = None,
        frame: str | None = None,
        weight: float = 1.0,
        priority: int = 0,
    ) -> None:
        super().__init__(robot, frame, None, weight, priority)
        self.stiffness = nonnegative_vector("stiffness", stiffness, 3)
        self.damping_ratio = scalar("damping_ratio", damping_ratio, minimum=0.0, maximum=10.0)
        self.damping = None if damping is None else nonnegative_vector("damping", damping, 3)
        self._damping_fixed = np.zeros(0) if self.damping is None else self.damping

    def set_target(self, rotation: Any) -> None:  # type: ignore[override]
        """Hold the frame at orientation ``rotation`` (frame to world, ``(3, 3)``).

        Raises:
            TaskDefinitionError: Not a finite rotation matrix.
        """
        self.set_orientation_target(rotation)

    def set_target_from_state(self, state: RobotState) -> None:
        """Hold the frame as oriented as it is in ``state``."""
        self.set_orientation_target(state.frame(self.frame_id).rotation)

    def errors(self, ee: FrameState, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""Return :math:`(e_R, -\omega, 0)` [rad, rad/s, rad/s²]."""
        if self.orientation_target is None:
            self.orientation_target = ee.rotation.copy()
        e_R = pin.log3(self.orientation_target @ ee.rotation.T)
        return e_R, -ee.velocity[3:], np.zeros(3)

    def jacobian(self, ee: FrameState) -> np.ndarray:
        """The frame's angular rows, ``(3, n_v)``."""
        return ee.jacobian[3:]

    def jacobian_dot_v(self, ee: FrameState) -> np.ndarray:
        r"""The angular part of :math:`\dot J\dot q`, ``(3,)`` [rad/s²]."""
        return ee.jacobian_dot_v[3:]

    def compute_residual(self, state: RobotState, t: float) -> Residual:
        r"""Return :math:`(J_\omega, a^* - \dot J_\omega\dot q, \Lambda)`."""
        ee = state.frame(self.frame_id)
        e, ed, xdd = self.errors(ee, t)
        J = self.jacobian(ee)
        b, F, Lambda = osc_terms(
            J, self.jacobian_dot_v(ee), state.M_inv, e, ed, xdd, self.stiffness, self.damping_ratio,
            self._damping_fixed,
        )
        self.wrench = F
        return Residual(J, b, Lambda)

    def compiled_spec(self) -> TaskSpec:
        """An OSC task on the frame's angular rows (:mod:`wbc.spec`)."""
        return TaskSpec(OSC, self.frame_id, 3, 3)

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write weight, orientation target and gains into ``out`` (:mod:`wbc.spec`)."""
        if self.orientation_target is None:
            self.orientation_target = np.array(rotation)
        out[0] = self.weight
        out[10:19] = self.orientation_target.ravel()
        out[19:22] = self.stiffness
        out[31] = self.damping_ratio
        if self.damping is None:
            out[32] = 0.0
        else:
            out[25:28] = self.damping
            out[32] = 1.0

    def __repr__(self) -> str:
        return (
            f"OrientationTask(frame={self.frame_name!r}, stiffness={self.stiffness.tolist()}, "
            f"damping_ratio={self.damping_ratio:g}, weight={self.weight:g}, priority={self.priority})"
        )

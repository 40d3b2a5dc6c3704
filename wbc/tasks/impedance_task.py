"""Cartesian impedance: the lab's spring-damper, as a QP task."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._kernels import impedance_terms
from wbc._validation import nonnegative_vector
from wbc.exceptions import TaskDefinitionError
from wbc.gains import Gains
from wbc.objective import Residual
from wbc.tasks.cartesian_task import CartesianTask

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.state import RobotState
    from wbc.trajectory import Reference


def _three_axes(name: str, gains: Gains) -> Gains:
    """Return ``gains`` if they have three axes, or raise :class:`~wbc.TaskDefinitionError`."""
    if gains.stiffness.shape != (3,):
        msg = f"{name} must have 3 axes (x, y, z), got {gains.stiffness.shape[0]}: {gains!r}"
        raise TaskDefinitionError(msg)
    return gains


class ImpedanceTask(CartesianTask):
    r"""Translational Cartesian impedance at a frame, rendered with the robot's own inertia.

    The task asks for the frame acceleration that the lab's torque law
    :math:`\tau - h = J^T F - K_q \dot q` produces:

    .. math::

        F &= K (x_d - x) + D (\dot x_d - \dot x) \quad [N] \\
        a^* &= \dot J \dot q + J M^{-1} (J^T F - K_q \dot q) \quad [m/s^2] \\
        r &= J \ddot q - (a^* - \dot J \dot q), \qquad W = \Lambda = (J M^{-1} J^T)^{-1}

    The metric :math:`\Lambda` makes the cost the kinetic-energy distance to
    the target acceleration (dynamically consistent). With a
    :class:`~wbc.tasks.JointDampingTask` of the same :math:`K_q` one level
    below and no active constraint, the QP's torque is exactly the lab's
    :math:`\tau = J^T F - K_q\dot q + h` (``tests/test_closed_form.py``).
    :math:`K_q` enters the target because the lab's joint damping also damps
    the task directions; set ``joint_damping=0`` for a pure spring-damper whose
    damping is the task's alone.

    Args:
        robot: The robot.
        gains: :class:`~wbc.gains.Gains`, or a stiffness [N/m] with the lab's
            damping rule :math:`D = 2\sqrt{K}` [N·s/m].
        orientation_gains: Rotational :class:`~wbc.gains.Gains` [N·m/rad,
            N·m·s/rad] (or a stiffness with :math:`D = 2\sqrt{K}`) to make the
            task 6-D (see :class:`~wbc.tasks.CartesianTask`); ``None`` for
            translation only, the lab's law.
        joint_damping: :math:`K_q`, scalar or ``(n_v,)`` [N·m·s/rad]; default
            the robot's ``joint_damping``.
        frame: Frame name; default ``robot.ee_frame``.
        reference: Time-varying target, or ``None`` (then call ``set_target``).
        weight: Weight within the level.
        priority: Priority level (0 highest).
    """

    def __init__(
        self,
        robot: Robot,
        gains: Gains | float = 1500.0,
        joint_damping: Any = None,
        frame: str | None = None,
        reference: Reference | None = None,
        weight: float = 1.0,
        priority: int = 0,
        orientation_gains: Gains | float | None = None,
    ) -> None:
        super().__init__(robot, frame, reference, weight, priority, orientation=orientation_gains is not None)
        gains = _three_axes("gains", gains if isinstance(gains, Gains) else Gains.critically_damped(gains))
        if orientation_gains is not None:
            if not isinstance(orientation_gains, Gains):
                orientation_gains = Gains.critically_damped(orientation_gains)
            _three_axes("orientation_gains", orientation_gains)
            gains = Gains(
                np.concatenate([gains.stiffness, orientation_gains.stiffness]),
                np.concatenate([gains.damping, orientation_gains.damping]),
                size=6,
            )
        self.gains = gains
        self.joint_damping = nonnegative_vector(
            "joint_damping", robot.joint_damping if joint_damping is None else joint_damping, robot.nv
        )

    def compute_residual(self, state: RobotState, t: float) -> Residual:
        """Return :math:`(J, J M^{-1}(J^T F - K_q\\dot q), \\Lambda)`."""
        ee = state.frame(self.frame_id)
        e, ed, _ = self.errors(ee, t)
        F = self.gains.stiffness * e + self.gains.damping * ed
        self.wrench = F
        J = self.jacobian(ee)
        b, Lambda = impedance_terms(J, state.M_inv, F, self.joint_damping, state.v)
        return Residual(J, b, Lambda)

    def __repr__(self) -> str:
        return (
            f"ImpedanceTask(frame={self.frame_name!r}, stiffness={self.gains.stiffness.tolist()}, "
            f"damping={self.gains.damping.tolist()}, weight={self.weight:g}, priority={self.priority})"
        )

"""Khatib's closed-form operational-space law, with a null-space posture."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import nonnegative_vector, scalar, vector
from wbc._validation import reference as validated_reference
from wbc.controller import Controller, parameters
from wbc.gains import Gains
from wbc.tasks.osc_task import critical_damping

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.trajectory import Reference


class ClosedFormOSC(Controller):
    r"""Operational-space control in closed form (Khatib, 1987), translational.

    .. math::

        \Lambda &= (J M^{-1} J^T)^{-1} \quad [kg] \\
        F &= K (x_d - x) + D (\dot x_d - \dot x), \quad D \text{ critical in task space} \quad [N] \\
        a^* &= \ddot x_d + \Lambda^{-1} F \quad [m/s^2] \\
        \tau_0 &= K_q (q_d - q) - D_q \dot q \quad [N·m] \\
        \tau &= J^T \Lambda (a^* - \dot J \dot q) + N^T \tau_0 + h,
        \qquad N^T = I - J^T \Lambda J M^{-1} \quad [N·m]

    :math:`N^T` is the dynamically consistent null-space projector: the
    posture torque cannot accelerate the end effector. No limit is enforced
    (the motors clip). This is the law :class:`~wbc.tasks.OSCTask` with a
    :class:`~wbc.tasks.PostureTask` one level below reproduces.

    Args:
        robot: The robot.
        reference: End-effector reference (position, velocity, acceleration).
        stiffness: Task stiffness :math:`K`, scalar or ``(3,)`` [N/m].
        damping_ratio: Task-space damping ratio :math:`\zeta`.
        posture: Posture :math:`q_d` [rad]; default ``robot.home``.
        posture_stiffness: :math:`K_q`, scalar or ``(n_v,)`` [N·m/rad].
        posture_damping: :math:`D_q`, scalar or ``(n_v,)`` [N·m·s/rad];
            default the robot's ``joint_damping``.
        frame: End-effector frame; default ``robot.ee_frame``.
    """

    name = "osc-closed-form"

    def __init__(
        self,
        robot: Robot,
        reference: Reference,
        stiffness: Any = 1500.0,
        damping_ratio: float = 1.0,
        posture: Any = None,
        posture_stiffness: Any = 10.0,
        posture_damping: Any = None,
        frame: str | None = None,
    ) -> None:
        super().__init__(robot)
        self.reference = validated_reference("reference", reference, optional=False)
        self.stiffness = nonnegative_vector("stiffness", stiffness, 3)
        self.damping_ratio = scalar("damping_ratio", damping_ratio, minimum=0.0, maximum=10.0)
        self.posture = vector("posture", robot.home if posture is None else posture, robot.nq)
        self.posture_stiffness = nonnegative_vector("posture_stiffness", posture_stiffness, robot.nv)
        self.posture_damping = nonnegative_vector(
            "posture_damping", robot.joint_damping if posture_damping is None else posture_damping, robot.nv
        )
        self.frame_id = robot.frame(frame or robot.ee_frame)
        self._data = robot.create_data()
        self._eye = np.eye(robot.nv)

    @property
    def gains(self) -> Gains:
        """Stiffness of the task (damping is state-dependent, reported as 0)."""
        return Gains(self.stiffness, np.zeros(3))

    def describe(self) -> dict[str, Any]:
        """The parameters a log records: the stiffness, the damping ratio (no fixed ``kd``), the posture's stiffness."""
        return parameters(self.name, self.gains, self.damping_ratio, posture_stiffness=self.posture_stiffness)

    def set_stiffness(self, stiffness: Any) -> None:
        """Set the Cartesian stiffness [N/m] (scalar or ``(3,)``); the damping follows by its ratio.

        Raises:
            TaskDefinitionError: Not finite, or negative.
        """
        self.stiffness = nonnegative_vector("stiffness", stiffness, 3)

    def compute(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Return Khatib's torque for a validated state [N·m]."""
        state = self.robot.compute_state(
            q, v, (self.frame_id,), self._data, mass_matrix_inverse=True, validate=False
        )
        ee = state.frame(self.frame_id)
        J = ee.jacobian[:3]
        x_d, xd_d, xdd_d = self.reference(t)
        JMinv = J @ state.M_inv
        Lambda = np.linalg.inv(JMinv @ J.T)
        D = critical_damping(Lambda, self.stiffness, self.damping_ratio)
        F = self.stiffness * (x_d - ee.position) + D @ (xd_d - ee.velocity[:3])
        self.task_force = F
        a_star = xdd_d + np.linalg.solve(Lambda, F)
        tau0 = self.posture_stiffness * (self.posture - q) - self.posture_damping * v
        N_T = self._eye - J.T @ Lambda @ JMinv
        return J.T @ (Lambda @ (a_star - ee.jacobian_dot_v[:3])) + N_T @ tau0 + state.h

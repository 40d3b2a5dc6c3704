r"""Hybrid motion/force control in closed form (Modern Robotics eq. 11.61), with a null-space posture."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc._validation import ndim_of, nonnegative_vector, rotation_matrix, scalar, vector
from wbc._validation import reference as validated_reference
from wbc.controller import Controller, parameters
from wbc.exceptions import TaskDefinitionError
from wbc.tasks.osc_task import critical_damping

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.trajectory import Reference


class ClosedFormHybrid(Controller):
    r"""Hybrid motion/force control of a frame in closed form: the law of :class:`~wbc.tasks.HybridForceTask`.

    Task frame :math:`R_t` (task to world), force axes picked by the boolean
    mask ``axes``: :math:`A = S\,\mathrm{diag}(R_t, R_t)^T`, shape ``(k, 6)``.
    Everything in the world frame at the controlled frame's origin, Jacobian
    :math:`J` ``(6, n_v)`` (``LOCAL_WORLD_ALIGNED``, linear rows first):

    .. math::

        \Lambda &= (J M^{-1} J^T)^{-1} \quad [kg, kg·m, kg·m^2] \\
        P &= I - A^T (A \Lambda^{-1} A^T)^{-1} A \Lambda^{-1} \\
        e &= (x_d - x,\ \log(R_d R^T)), \quad \dot e = \dot x_d - J\dot q,
            \quad \text{force-axis components zeroed in the task frame} \\
        a^*_m &= \ddot x_{d,m} + \Lambda^{-1} (K e + D \dot e) \quad [m/s^2, rad/s^2] \\
        f &= f_d + k_p (f_d - f_m) + k_i {\textstyle\int} (f_d - f_m)\,dt - D_f A J \dot q \quad [N, N·m] \\
        \tau &= J^T \big[ P \Lambda (a^*_m - \dot J\dot q) + (I - P)(A^T f - \Lambda \dot J\dot q) \big]
                + N^T \tau_0 + h \quad [N·m] \\
        \tau_0 &= K_q (q_d - q) - D_q \dot q, \qquad N^T = I - J^T \Lambda J M^{-1}

    with :math:`K` and :math:`D` diagonal / critical in task-frame
    coordinates, :math:`f_d` the force to exert along the force axes (task
    frame), :math:`f_m` the measured one, :math:`h` Coriolis, centrifugal and
    gravity torques. No limit is enforced (the motors clip).

    Args:
        robot: The robot.
        reference: Position reference of the frame.
        axes: Force-controlled task axes, 6 booleans.
        stiffness: Linear motion stiffness, scalar or ``(3,)`` [N/m].
        orientation_stiffness: Rotational motion stiffness, scalar or ``(3,)`` [N·m/rad].
        damping_ratio: Motion damping ratio :math:`\zeta`.
        force_kp: :math:`k_p` [1].
        force_ki: :math:`k_i` [1/s].
        force_damping: :math:`D_f`, scalar or ``(6,)`` by task axis [N·s/m, N·m·s/rad].
        integral_limit: Bound on :math:`|k_i\int|` [N, N·m].
        task_rotation: :math:`R_t`, ``(3, 3)``; default the identity.
        orientation_target: :math:`R_d`, ``(3, 3)``; default the frame's
            orientation at the first step.
        posture: :math:`q_d` [rad]; default ``robot.home``.
        posture_stiffness: :math:`K_q`, scalar or ``(n_v,)`` [N·m/rad].
        posture_damping: :math:`D_q`, scalar or ``(n_v,)`` [N·m·s/rad];
            default the robot's ``joint_damping``.
        frame: Controlled frame; default ``robot.ee_frame``.
    """

    name = "hybrid-closed-form"

    def __init__(
        self,
        robot: Robot,
        reference: Reference,
        axes: Any = (False, False, True, False, False, False),
        stiffness: Any = 1500.0,
        orientation_stiffness: Any = 150.0,
        damping_ratio: float = 1.0,
        force_kp: float = 0.5,
        force_ki: float = 50.0,
        force_damping: Any = 200.0,
        integral_limit: float = 50.0,
        task_rotation: Any = None,
        orientation_target: Any = None,
        posture: Any = None,
        posture_stiffness: Any = 10.0,
        posture_damping: Any = None,
        frame: str | None = None,
    ) -> None:
        super().__init__(robot)
        self.reference = validated_reference("reference", reference, optional=False)
        mask = np.asarray(axes)
        if mask.shape != (6,) or mask.dtype != np.bool_:
            msg = f"axes must be 6 booleans, got {axes!r}"
            raise TaskDefinitionError(msg)
        self.axes = mask.copy()
        self.K = np.concatenate([
            nonnegative_vector("stiffness", stiffness, 3),
            nonnegative_vector("orientation_stiffness", orientation_stiffness, 3),
        ])
        self.damping_ratio = scalar("damping_ratio", damping_ratio, minimum=0.0, maximum=10.0)
        self.kp = scalar("force_kp", force_kp, minimum=0.0)
        self.ki = scalar("force_ki", force_ki, minimum=0.0)
        self.Df = nonnegative_vector("force_damping", force_damping, 6)
        self.integral_limit = scalar("integral_limit", integral_limit, minimum=0.0)
        R = np.eye(3) if task_rotation is None else rotation_matrix("task_rotation", task_rotation)
        self.Rt = np.kron(np.eye(2), R)
        S = np.eye(6)[self.axes]
        self.A = S @ self.Rt.T
        self.R_d = (
            None if orientation_target is None else rotation_matrix("orientation_target", orientation_target)
        )
        self.posture = vector("posture", robot.home if posture is None else posture, robot.nq)
        self.Kq = nonnegative_vector("posture_stiffness", posture_stiffness, robot.nv)
        self.Dq = nonnegative_vector(
            "posture_damping", robot.joint_damping if posture_damping is None else posture_damping, robot.nv
        )
        self.frame_id = robot.frame(frame or robot.ee_frame)
        self._data = robot.create_data()
        k = int(self.axes.sum())
        self.f_d = np.zeros(k)
        self.f_m = np.zeros(k)
        self.integral = np.zeros(k)
        self._t_last: float | None = None

    def set_force_target(self, force: Any) -> None:
        """Set :math:`f_d` along the force axes, task frame, shape ``(k,)`` [N, N·m].

        Raises:
            TaskDefinitionError: Wrong shape (a scalar is accepted for one force axis), NaN or inf.
        """
        k = int(self.axes.sum())
        self.f_d = vector("force target", [force] if ndim_of(force) == 0 and k == 1 else force, k)

    def set_measured_wrench(self, wrench: Any) -> None:
        """Set the measured wrench the frame exerts, world frame, ``(6,)`` [N, N·m].

        Raises:
            TaskDefinitionError: Wrong shape, NaN or inf.
        """
        self.f_m = self.A @ vector("measured wrench", wrench, 6)

    def describe(self) -> dict[str, Any]:
        """The parameters a log records: the damping ratio of the motion axes (no fixed ``kd``)."""
        return parameters(self.name, damping_ratio=self.damping_ratio)

    def reset(self) -> None:
        """Reset counters and the force integral."""
        super().reset()
        self.integral = np.zeros_like(self.integral)
        self._t_last = None

    def compute(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Return the hybrid torque for a validated state [N·m]."""
        state = self.robot.compute_state(
            q, v, (self.frame_id,), self._data, mass_matrix_inverse=True, validate=False
        )
        ee = state.frame(self.frame_id)
        J, Minv = ee.jacobian, state.M_inv
        Lambda = np.linalg.inv(J @ Minv @ J.T)
        Lambda_inv = np.linalg.inv(Lambda)
        A = self.A
        P = np.eye(6)
        if A.shape[0]:
            P = P - A.T @ np.linalg.inv(A @ Lambda_inv @ A.T) @ A @ Lambda_inv

        x_d, xd_d, xdd_d = self.reference(t)
        if self.R_d is None:
            self.R_d = ee.rotation.copy()
        e = np.concatenate([x_d - ee.position, pin.log3(self.R_d @ ee.rotation.T)])
        ed = np.concatenate([xd_d, np.zeros(3)]) - ee.velocity
        a_d = np.concatenate([xdd_d, np.zeros(3)])
        Rt, keep = self.Rt, np.diag((~self.axes).astype(float))
        e_m, ed_m, a_dm = (Rt @ keep @ Rt.T @ x for x in (e, ed, a_d))
        D = Rt @ critical_damping(Rt.T @ Lambda @ Rt, self.K, self.damping_ratio) @ Rt.T
        K = Rt @ np.diag(self.K) @ Rt.T
        a_star = a_dm + Lambda_inv @ (K @ e_m + D @ ed_m)

        error = self.f_d - self.f_m
        if self._t_last is not None and t > self._t_last and self.ki > 0.0:
            bound = self.integral_limit / self.ki
            self.integral = np.clip(self.integral + error * (t - self._t_last), -bound, bound)
        self._t_last = t
        f = self.f_d + self.kp * error + self.ki * self.integral - self.Df[self.axes] * (A @ ee.velocity)
        Jdv = ee.jacobian_dot_v
        F = P @ (Lambda @ (a_star - Jdv)) + (np.eye(6) - P) @ (A.T @ f - Lambda @ Jdv)
        self.task_force = F[:3]

        tau0 = self.Kq * (self.posture - q) - self.Dq * v
        N_T = np.eye(self.robot.nv) - J.T @ Lambda @ J @ Minv
        return J.T @ F + N_T @ tau0 + state.h

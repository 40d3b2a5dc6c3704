"""The lab's task-space impedance law, :math:`\\tau = J^T F - K_q \\dot q + h`."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc._validation import nonnegative_vector, vector
from wbc._validation import reference as validated_reference
from wbc.controller import Controller, parameters
from wbc.gains import Gains

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.trajectory import Reference



class JTImpedance(Controller):
    r"""Translational Cartesian impedance through the Jacobian transpose.

    This is the Day-6 lab's law, kept exactly:

    .. math::

        F &= K_p (x_d - x) + K_d (\dot x_d - \dot x) \quad [N] \\
        \tau &= J_p^T F - K_q \dot q + h(q, \dot q) \quad [N·m]

    with :math:`J_p` the ``(3, n_v)`` translational Jacobian of the end
    effector in the world frame, :math:`h` the Coriolis, centrifugal and
    gravity torques from Pinocchio, :math:`K_d = 2\sqrt{K_p}` (the lab's rule)
    and :math:`K_q` = [5, 5, 5, 5, 2, 2, 2] N·m·s/rad. No feed-forward
    acceleration, no inertia shaping, no torque clipping (the motors clip).

    With ``posture_stiffness`` :math:`K_n > 0` it adds the null-space term
    the lab names for redundant arms, a posture spring that cannot push the
    end effector:

    .. math::

        \tau = J_p^T F - K_q \dot q + h + N^T K_n (q_n - q), \qquad
        N^T = I - J_p^T \Lambda J_p M^{-1}, \quad \Lambda = (J_p M^{-1} J_p^T)^{-1}

    (:math:`N^T` is the dynamically consistent projector). This is the closed
    form of :func:`wbc.stacks.impedance_controller`'s default stack; the
    default ``posture_stiffness=0`` is the lab's law exactly.

    Args:
        robot: The robot.
        reference: Cartesian reference of the end effector (position and
            velocity are used).
        stiffness: :math:`K_p`, scalar or ``(3,)`` [N/m].
        damping: :math:`K_d`, scalar or ``(3,)`` [N·s/m]; default :math:`2\sqrt{K_p}`.
        joint_damping: :math:`K_q`, scalar or ``(n_v,)`` [N·m·s/rad]; default the
            robot's ``joint_damping``.
        frame: End-effector frame name; default ``robot.ee_frame``.
        posture: Null-space posture :math:`q_n`, shape ``(n_q,)`` [rad];
            default ``robot.home``.
        posture_stiffness: :math:`K_n`, scalar or ``(n_v,)`` [N·m/rad];
            default 0 (the lab's law, no null-space term).
    """

    name = "jt"

    def __init__(
        self,
        robot: Robot,
        reference: Reference,
        stiffness: Any = 1500.0,
        damping: Any = None,
        joint_damping: Any = None,
        frame: str | None = None,
        posture: Any = None,
        posture_stiffness: Any = 0.0,
    ) -> None:
        super().__init__(robot)
        self.reference = validated_reference("reference", reference, optional=False)
        stiffness = nonnegative_vector("stiffness", stiffness, 3)
        damping = 2.0 * np.sqrt(stiffness) if damping is None else nonnegative_vector("damping", damping, 3)
        self.gains = Gains(stiffness, damping)
        self.joint_damping = nonnegative_vector(
            "joint_damping", robot.joint_damping if joint_damping is None else joint_damping, robot.nv
        )
        self.frame_id = robot.frame(frame or robot.ee_frame)
        self.posture = vector("posture", robot.home if posture is None else posture, robot.nq)
        self.posture_stiffness = nonnegative_vector("posture_stiffness", posture_stiffness, robot.nv)
        self._null_space = bool(np.any(self.posture_stiffness > 0.0))
        self._data = robot.create_data()

    def __repr__(self) -> str:
        return (
            f"JTImpedance(stiffness={self.gains.stiffness.tolist()}, damping={self.gains.damping.tolist()}, "
            f"joint_damping={self.joint_damping.tolist()}"
            + (f", posture_stiffness={self.posture_stiffness.tolist()})" if self._null_space else ")")
        )

    def describe(self) -> dict[str, Any]:
        """The parameters a log records: the gains and the posture's stiffness."""
        return parameters(self.name, self.gains, posture_stiffness=self.posture_stiffness)

    def set_stiffness(self, stiffness: Any) -> None:
        """Set the Cartesian stiffness [N/m] (scalar or ``(3,)``), the damping critical ``2 sqrt(K)`` (the lab's rule).

        Raises:
            TaskDefinitionError: Not finite, or negative.
        """
        K = nonnegative_vector("stiffness", stiffness, 3)
        self.gains = Gains(K, 2.0 * np.sqrt(K))

    def compute(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Return the lab's torque for a validated state [N·m]."""
        if not self._null_space:
            return self._lab_law(q, v, t)
        state = self.robot.compute_state(
            q, v, (self.frame_id,), self._data, mass_matrix=False, mass_matrix_inverse=self._null_space,
            validate=False,
        )
        ee = state.frame(self.frame_id)
        x_des, xd_des, _ = self.reference(t)
        F = self.gains.stiffness * (x_des - ee.position) + self.gains.damping * (xd_des - ee.velocity[:3])
        self.task_force = F
        J = ee.jacobian[:3]
        tau = J.T @ F - self.joint_damping * v + state.h
        if self._null_space:
            JMinv = J @ state.M_inv
            Lambda = np.linalg.inv(JMinv @ J.T)
            tau0 = self.posture_stiffness * (self.posture - q)
            tau = tau + tau0 - J.T @ (Lambda @ (JMinv @ tau0))
        return tau

    def _lab_law(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        r"""The lab's law straight from Pinocchio's calls: what the benchmark's ``jt`` row times.

        The same kinematics as :meth:`wbc.Robot.compute_state` (its Jacobian
        at the frame, world-aligned; :math:`h` by RNEA), without building a
        :class:`~wbc.RobotState` or the :math:`\dot J\dot q` this law does not use.
        """
        model, data, fid = self.robot.pin_model, self._data, self.frame_id
        pin.forwardKinematics(model, data, q, v)
        pin.computeJointJacobians(model, data)
        position = pin.updateFramePlacement(model, data, fid).translation
        J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)[:3]
        h = pin.nonLinearEffects(model, data, q, v)
        x_des, xd_des, _ = self.reference(t)
        F = self.gains.stiffness * (x_des - position) + self.gains.damping * (xd_des - J @ v)
        self.task_force = F
        return J.T @ F - self.joint_damping * v + h

r"""The kinematic baseline: mink differential IK feeding a joint-space PD with gravity compensation."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin
import qpsolvers

from wbc._validation import nonnegative_vector, scalar
from wbc._validation import reference as validated_reference
from wbc.controller import Controller, parameters
from wbc.exceptions import SolverNotAvailable

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.trajectory import Reference


class MinkIKPD(Controller):
    r"""Differential IK (mink) for a joint reference, tracked by a joint PD with gravity compensation.

    The pipeline users often pick instead of a torque-level controller. Each
    control step:

    1. mink solves one differential-IK QP (``mink.solve_ik``) on the robot's
       MuJoCo model for the flange position target :math:`x_d(t)` of the
       reference: a position task on ``frame`` (orientation free, like the
       translational J^T and OSC laws), a low-cost posture task toward the
       home for the redundancy, and mink's joint range and joint velocity
       limits (the Panda's datasheet velocities). Its velocity
       :math:`\dot q_{ref}` is integrated over one period,
       :math:`q_{ref} \leftarrow q_{ref} \oplus \dot q_{ref}\,\Delta t`. The
       IK runs open loop on its own :math:`q_{ref}` (reset to the measured
       :math:`q` on the first step), as such pipelines do.
    2. The torque is

       .. math::

           \tau = K_j (q_{ref} - q) + D_j (\dot q_{ref} - \dot q) + g(q) \quad [N·m]

       with :math:`g` Pinocchio's generalized gravity
       (``computeGeneralizedGravity``): no Coriolis, no inertia shaping, no
       feed-forward acceleration.
    3. The torque is clipped to the robot's torque limits (``clip=True``, the
       default): the controller never commands more than the motors take, so
       the commanded torque is the applied one.

    Args:
        robot: The robot.
        reference: Flange reference (its position is used).
        joint_stiffness: :math:`K_j`, scalar or ``(n_v,)`` [N·m/rad]; see
            :func:`matching_joint_stiffness` for the value that gives a
            Cartesian stiffness in N/m.
        joint_damping: :math:`D_j`, scalar or ``(n_v,)`` [N·m·s/rad]; default
            :math:`2\zeta\sqrt{K_j M_{jj}}` per joint, :math:`M_{jj}` the mass
            matrix diagonal at the home (armature included).
        damping_ratio: :math:`\zeta` of the default damping.
        frame: Controlled frame (a MuJoCo site of the same name); default ``robot.ee_frame``.
        dt: IK integration period [s]; default the model's step.
        solver: QP solver mink uses (a qpsolvers name).
        posture_cost: Cost of the posture task relative to the position task's 1.
        lm_damping: Levenberg-Marquardt damping of the position task (robustness near singularities).
        clip: Clip the torque to the limits.

    Raises:
        TaskDefinitionError: Bad gains, ``dt``, costs or reference.
        SolverNotAvailable: ``solver`` is not a qpsolvers back-end installed here.
        FrameNotFound: Unknown frame.
    """

    name = "mink-ik"

    def __init__(
        self,
        robot: Robot,
        reference: Reference,
        joint_stiffness: Any = 400.0,
        joint_damping: Any = None,
        damping_ratio: float = 1.0,
        frame: str | None = None,
        dt: float | None = None,
        solver: str = "daqp",
        posture_cost: float = 1e-3,
        lm_damping: float = 1e-3,
        clip: bool = True,
    ) -> None:
        import mink

        super().__init__(robot)
        self.reference = validated_reference("reference", reference, optional=False)
        self.frame_name = frame or robot.ee_frame
        robot.frame(self.frame_name)  # FrameNotFound with the list if unknown
        self.joint_stiffness = nonnegative_vector("joint_stiffness", joint_stiffness, robot.nv)
        self.damping_ratio = scalar("damping_ratio", damping_ratio, minimum=0.0, maximum=10.0)
        if joint_damping is None:
            data = robot.create_data()
            M = pin.crba(robot.pin_model, data, robot.home)
            joint_damping = 2.0 * self.damping_ratio * np.sqrt(self.joint_stiffness * np.diag(M))
        self.joint_damping = nonnegative_vector("joint_damping", joint_damping, robot.nv)
        self.dt = scalar("dt", robot.dt if dt is None else dt, minimum=0.0, strict_minimum=True)
        if solver not in qpsolvers.available_solvers:
            raise SolverNotAvailable(str(solver), sorted(qpsolvers.available_solvers))
        self.solver = solver
        self.clip = bool(clip)
        self._mink = mink
        model = robot.mj_model
        self.configuration = mink.Configuration(model, np.array(robot.home))
        self.frame_task = mink.FrameTask(
            self.frame_name, "site", position_cost=1.0, orientation_cost=0.0, lm_damping=lm_damping
        )
        self.posture_task = mink.PostureTask(model, cost=scalar("posture_cost", posture_cost, minimum=0.0))
        self.posture_task.set_target(np.array(robot.home))
        self.limits = [
            mink.ConfigurationLimit(model),
            mink.VelocityLimit(model, dict(zip(robot.joint_names, robot.limits.v_max.tolist()))),
        ]
        self._data = robot.create_data()
        self._rotation = np.eye(3)
        self._started = False
        #: Joint reference of the last step, shape ``(n_q,)`` [rad].
        self.q_ref = np.array(robot.home, dtype=float)
        #: Joint velocity reference of the last step, shape ``(n_v,)`` [rad/s].
        self.qd_ref = np.zeros(robot.nv)

    def __repr__(self) -> str:
        return (
            f"MinkIKPD(joint_stiffness={self.joint_stiffness.tolist()}, "
            f"joint_damping={self.joint_damping.tolist()}, solver={self.solver!r})"
        )

    def describe(self) -> dict[str, Any]:
        """The parameters a log records: the joint damping's ratio (no Cartesian ``kd``) and the IK's solver."""
        return parameters(self.name, damping_ratio=self.damping_ratio, solver=self.solver)

    def reset(self) -> None:
        """Forget the joint reference: the next step restarts the IK from the measured state."""
        super().reset()
        self._started = False

    def compute(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Return the PD torque toward the IK's joint reference for a validated state [N·m]."""
        mink = self._mink
        configuration = self.configuration
        if not self._started:
            configuration.update(np.array(q, dtype=float))
            self._rotation = configuration.get_transform_frame_to_world(self.frame_name, "site").rotation()
            self._started = True
        x_d = self.reference(t)[0]
        self.frame_task.set_target(mink.SE3.from_rotation_and_translation(self._rotation, x_d))
        velocity = mink.solve_ik(
            configuration, [self.frame_task, self.posture_task], self.dt, self.solver, damping=1e-6,
            limits=self.limits,
        )
        configuration.integrate_inplace(velocity, self.dt)
        nq, nv = self.robot.nq, self.robot.nv
        self.q_ref = np.array(configuration.q[:nq])
        self.qd_ref = np.array(velocity[:nv])
        g = pin.computeGeneralizedGravity(self.robot.pin_model, self._data, q)
        tau = self.joint_stiffness * (self.q_ref - q) + self.joint_damping * (self.qd_ref - v) + g
        return self.robot.clip_torque(tau) if self.clip else tau


def matching_joint_stiffness(
    robot: Robot, kp: float, q: Any = None, direction: Any = (1.0, 0.0, 0.0), frame: str | None = None
) -> float:
    r"""Uniform joint stiffness that gives the flange the Cartesian stiffness ``kp`` along ``direction``.

    A joint spring :math:`K_j = k I` seen at the flange (reference held) has
    compliance :math:`J K_j^{-1} J^T = J J^T / k`, so a force along the unit
    vector :math:`u` moves the flange along :math:`u` by
    :math:`u^T J J^T u / k` per newton: the stiffness along :math:`u` is
    :math:`k / (u^T J J^T u)`, and

    .. math:: k = K_p \, u^T J_p J_p^T u \quad [N·m/rad]

    with :math:`J_p` the translational Jacobian of the frame at ``q``.

    Args:
        robot: The robot.
        kp: Cartesian stiffness to match [N/m], > 0.
        q: Configuration [rad]; default ``robot.home``.
        direction: Direction of the match (the push's), shape ``(3,)``, normalised here.
        frame: Frame; default ``robot.ee_frame``.

    Returns:
        :math:`k` [N·m/rad].

    Raises:
        TaskDefinitionError: ``kp`` not positive or ``direction`` zero.
    """
    from wbc._validation import vector
    from wbc.exceptions import TaskDefinitionError

    kp = scalar("kp", kp, minimum=0.0, strict_minimum=True)
    u = vector("direction", direction, 3)
    norm = float(np.linalg.norm(u))
    if norm == 0.0:
        msg = "direction must not be the zero vector"
        raise TaskDefinitionError(msg)
    u = u / norm
    q = robot.home if q is None else vector("q", q, robot.nq)
    fid = robot.frame(frame or robot.ee_frame)
    state = robot.compute_state(q, np.zeros(robot.nv), (fid,), mass_matrix=False)
    Jp = state.frame(fid).jacobian[:3]
    return float(kp * (u @ Jp @ Jp.T @ u))

"""The robot: one Pinocchio model for control, one MuJoCo model for simulation."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
import pinocchio as pin

from wbc._validation import nonnegative_vector, positive_vector, readonly, scalar, vector
from wbc.exceptions import FrameNotFound, TaskDefinitionError
from wbc.kernels.dynamics import mass_matrix_terms
from wbc.state import FrameState, RobotState
from wbc.trajectory import Circle

if TYPE_CHECKING:
    from collections.abc import Iterable, Sequence

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


@dataclass(frozen=True)
class JointLimits:
    """Joint limits of the actuated joints, each of shape ``(n_a,)`` (``n_a = n_v`` on a fixed base).

    Attributes:
        q_lower: Lower position bounds [rad].
        q_upper: Upper position bounds [rad].
        v_max: Velocity bounds, symmetric [rad/s].
        tau_max: Torque bounds, symmetric [N·m].
    """

    q_lower: np.ndarray
    q_upper: np.ndarray
    v_max: np.ndarray
    tau_max: np.ndarray


@dataclass(frozen=True, eq=False)
class Robot:
    r"""A torque-controlled robot, fixed or floating base, described once for control and simulation.

    The Pinocchio model (``pin_model``) gives the controller its dynamics; the
    MuJoCo model (``mj_model``) is the simulated plant. Both are built from the
    same description, so their mass matrices, bias forces and Jacobians agree
    to machine precision (``tests/test_models_agree.py``, and for a floating
    base ``tests/test_legged_models.py`` with the coordinates mapped).

    A *floating* robot (:attr:`floating`: Pinocchio's root joint is a free
    flyer) has :math:`n_q = 7 + n_a` and :math:`n_v = 6 + n_a`; its joint
    arrays (limits, damping) are over the :math:`n_a` actuated joints, and
    :meth:`to_mujoco` / :meth:`from_mujoco` map the two simulators' base
    coordinates. On a fixed base :math:`n_a = n_v` and the maps are the identity.

    Do not mutate ``pin_model`` or ``mj_model``; build a new robot instead.

    Attributes:
        name: Robot name.
        pin_model: Pinocchio model: ``n_v`` joints on a fixed base, a free-flyer
            root then the ``n_a`` actuated joints on a floating one.
        mj_model: MuJoCo model in its scene, torque-driven: one motor per
            actuated joint, named as the joint (a free joint on the root of a
            floating robot, and a floor).
        joint_names: Names of the actuated joints, in Pinocchio order.
        limits: Joint position, velocity and torque limits, each ``(n_a,)``.
        home: Home configuration, shape ``(n_q,)`` [rad] (a floating robot's
            standing pose, in Pinocchio's coordinates: ``[p, quat_xyzw, q_j]``).
        ee_frame: Name of the end-effector frame (a Pinocchio frame and a
            MuJoCo site of the same name); a floating robot's base link.
        push_body: Name of the MuJoCo body the default perturbation acts on.
        joint_damping: Joint damping the tasks, baselines and the brake use by
            default, shape ``(n_a,)`` [N·m·s/rad].
        acceleration_limits: Deceleration each joint can count on for
            stopping, used by the viability bounds of the joint limits,
            shape ``(n_a,)`` [rad/s²]; ``None`` where the robot's default
            limits hold no such bound (a floating base: the contact QP's
            joint rows use a horizon instead).
        torque_rate_limit: Torque-rate limit of the actuators, shape
            ``(n_a,)`` [N·m/s], or ``None`` where the robot has none.
        dt: Control period [s] (the controller's, also the simulation step).
        circle: A horizontal circle the end effector reaches, the default
            reference of the push scenario (:class:`wbc.trajectory.Circle`);
            default (``None``) the lab's, centred at (0.4, 0, 0.5) m.
        dropped: What the plant leaves out of the robot's description (a
            mesh MuJoCo cannot read, a joint friction the controllers do not
            model), one line each; empty for the Panda.
        feet: A floating robot's contact links (point feet or soles); empty
            on a fixed base.
        base_frame: A floating robot's root link (the body the free joint
            moves); empty on a fixed base.
    """

    name: str
    pin_model: pin.Model
    mj_model: mujoco.MjModel
    joint_names: tuple[str, ...]
    limits: JointLimits
    home: np.ndarray
    ee_frame: str
    push_body: str
    joint_damping: np.ndarray = field(kw_only=True)
    acceleration_limits: np.ndarray | None = field(kw_only=True)
    torque_rate_limit: np.ndarray | None = field(kw_only=True)
    dt: float = field(kw_only=True)
    circle: Circle = field(default=None, kw_only=True)  # type: ignore[assignment]
    dropped: tuple[str, ...] = field(default=(), kw_only=True)
    feet: tuple[str, ...] = field(default=(), kw_only=True)
    base_frame: str = field(default="", kw_only=True)
    _frame_ids: dict[str, int] = field(default_factory=dict, repr=False)
    _zero_v: np.ndarray = field(default=None, repr=False)  # type: ignore[assignment]
    _upper_only: bool = field(default=True, repr=False)

    def __post_init__(self) -> None:
        ids = {frame.name: i for i, frame in enumerate(self.pin_model.frames)}
        object.__setattr__(self, "_frame_ids", ids)
        object.__setattr__(self, "_zero_v", readonly(np.zeros(self.pin_model.nv)))
        # Pinocchio 3 fills only the upper triangle of M and M^-1; 4 fills both.
        data = self.pin_model.createData()
        M = pin.crba(self.pin_model, data, pin.neutral(self.pin_model))
        object.__setattr__(self, "_upper_only", not np.allclose(M, M.T))
        na = self.na
        object.__setattr__(self, "joint_damping", nonnegative_vector("joint_damping", self.joint_damping, na))
        if self.acceleration_limits is not None:
            # A zero deceleration could never stop a joint: every viability bound would pin it.
            object.__setattr__(
                self, "acceleration_limits", positive_vector("acceleration_limits", self.acceleration_limits, na)
            )
        if self.torque_rate_limit is not None:
            rate = positive_vector("torque_rate_limit", self.torque_rate_limit, na)
            object.__setattr__(self, "torque_rate_limit", rate)
        object.__setattr__(self, "feet", tuple(self.feet))
        if self.circle is None:
            object.__setattr__(self, "circle", Circle())
        elif not isinstance(self.circle, Circle):
            msg = f"circle must be a wbc.trajectory.Circle or None, got {self.circle!r}"
            raise TaskDefinitionError(msg)
        object.__setattr__(self, "dropped", tuple(self.dropped))
        object.__setattr__(self, "dt", scalar("dt", self.dt, minimum=0.0, strict_minimum=True, maximum=0.1))
        arrays = (self.home, self.joint_damping, *vars(self.limits).values())
        for array in (*arrays, *(a for a in (self.acceleration_limits, self.torque_rate_limit) if a is not None)):
            readonly(array)

    @property
    def nq(self) -> int:
        """Number of configuration variables."""
        return int(self.pin_model.nq)

    @property
    def nv(self) -> int:
        """Number of velocity variables (of actuated joints on a fixed base; 6 more on a floating one)."""
        return int(self.pin_model.nv)

    @property
    def floating(self) -> bool:
        """Whether the base is free: Pinocchio's root joint is a free flyer (``n_q = 7 + n_a``, ``n_v = 6 + n_a``)."""
        model = self.pin_model
        return model.njoints > 1 and model.joints[1].shortname() == "JointModelFreeFlyer"

    @property
    def na(self) -> int:
        """Number of actuated joints (the torque's size)."""
        return len(self.joint_names)

    @property
    def mass(self) -> float:
        """Total mass [kg]."""
        return float(sum(inertia.mass for inertia in self.pin_model.inertias))

    @property
    def standing(self) -> np.ndarray:
        """The home configuration (a floating robot's standing pose), shape ``(n_q,)``."""
        return self.home

    @property
    def tau_max(self) -> np.ndarray:
        """The actuated joints' effort limits, ``(n_a,)`` [N·m] (``limits.tau_max``)."""
        return self.limits.tau_max

    @property
    def q_lower(self) -> np.ndarray:
        """The actuated joints' lower position bounds, ``(n_a,)`` [rad] (``limits.q_lower``)."""
        return self.limits.q_lower

    @property
    def q_upper(self) -> np.ndarray:
        """The actuated joints' upper position bounds, ``(n_a,)`` [rad] (``limits.q_upper``)."""
        return self.limits.q_upper

    @property
    def v_max(self) -> np.ndarray:
        """The actuated joints' velocity bounds, ``(n_a,)`` [rad/s] (``limits.v_max``)."""
        return self.limits.v_max

    def base_rotation(self, q: np.ndarray) -> np.ndarray:
        """The base's rotation matrix (base to world) of Pinocchio's configuration ``q``; the identity on a fixed base.

        Raises:
            TaskDefinitionError: ``q`` of the wrong shape, or a floating base's quaternion not of unit norm.
        """
        q = vector("q", q, self.nq)
        if not self.floating:
            return np.eye(3)
        quat = q[3:7]
        norm = float(np.linalg.norm(quat))
        if not abs(norm - 1.0) < 1e-6:
            msg = f"q's base quaternion (x, y, z, w) must have unit norm, got norm {norm:.6g}"
            raise TaskDefinitionError(msg)
        return pin.Quaternion(quat / norm).toRotationMatrix()

    def velocity_map(self, q: np.ndarray) -> np.ndarray:
        r""":math:`T(q)`, with MuJoCo's velocity :math:`\dot q_{mj} = T \nu` of Pinocchio's :math:`\nu` (:mod:`wbc.robots.legged`)."""
        T = np.eye(self.nv)
        T[:3, :3] = self.base_rotation(q) if self.floating else np.eye(3)
        return T

    def to_mujoco(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """MuJoCo's ``(qpos, qvel)`` of Pinocchio's ``(q, v)``: quaternion ``xyzw -> wxyz``, base velocity to the world."""
        if not self.floating:
            return vector("q", q, self.nq).copy(), vector("v", v, self.nv).copy()
        R = self.base_rotation(q)
        v = vector("v", v, self.nv)
        qpos = np.concatenate([q[:3], [q[6], q[3], q[4], q[5]], q[7:]])
        qvel = np.concatenate([R @ v[:3], v[3:6], v[6:]])
        return qpos, qvel

    def from_mujoco(self, qpos: np.ndarray, qvel: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio's ``(q, v)`` of MuJoCo's ``(qpos, qvel)`` (the inverse of :meth:`to_mujoco`)."""
        qpos = vector("qpos", qpos, self.nq)
        qvel = vector("qvel", qvel, self.nv)
        if not self.floating:
            return qpos.copy(), qvel.copy()
        w, x, y, z = qpos[3:7]
        q = np.concatenate([qpos[:3], [x, y, z, w], qpos[7:]])
        R = self.base_rotation(q)
        v = np.concatenate([R.T @ qvel[:3], qvel[3:6], qvel[6:]])
        return q, v

    def bias_from_mujoco(self, q: np.ndarray, v: np.ndarray, M_mj: np.ndarray, bias_mj: np.ndarray) -> np.ndarray:
        r"""Pinocchio's :math:`h(q, \nu)` from MuJoCo's mass matrix and ``qfrc_bias`` at the same state."""
        if not self.floating:
            return np.array(bias_mj, dtype=float)
        T = self.velocity_map(q)
        Tdot_v = np.zeros(self.nv)
        Tdot_v[:3] = T[:3, :3] @ np.cross(v[3:6], v[:3])
        return T.T @ (bias_mj + M_mj @ Tdot_v)

    @property
    def frame_names(self) -> list[str]:
        """Names of every frame in the Pinocchio model."""
        return list(self._frame_ids)

    def frame(self, name: str) -> int:
        """Resolve a frame name to its Pinocchio frame index.

        Raises:
            FrameNotFound: No frame has this name; the message lists those that do.
        """
        try:
            return self._frame_ids[name]
        except (KeyError, TypeError):
            raise FrameNotFound(str(name), self.frame_names) from None

    def create_data(self) -> pin.Data:
        """Return a new Pinocchio data buffer for this robot's model."""
        return self.pin_model.createData()

    def check_state(self, q: Any, v: Any) -> tuple[np.ndarray, np.ndarray]:
        """Validate a joint state and return it as float arrays.

        Raises:
            TaskDefinitionError: Wrong shape, NaN or inf.
        """
        return vector("q", q, self.nq), vector("v", v, self.nv)

    def compute_state(
        self,
        q: np.ndarray,
        v: np.ndarray,
        frames: Iterable[int] = (),
        data: pin.Data | None = None,
        mass_matrix: bool = True,
        mass_matrix_inverse: bool = False,
        validate: bool = True,
    ) -> RobotState:
        """Run Pinocchio once and return the robot's kinematics and dynamics.

        Args:
            q: Joint positions, shape ``(n_q,)`` [rad].
            v: Joint velocities, shape ``(n_v,)`` [rad/s].
            frames: Frame ids whose pose, Jacobian and :math:`\\dot J \\dot q`
                are needed.
            data: Pinocchio data buffer to compute into (one per controller),
                or ``None`` to allocate one.
            mass_matrix: Whether to compute :math:`M(q)` (the J^T law does
                not need it).
            mass_matrix_inverse: Whether to compute :math:`M^{-1}` as well
                (with M, by one compiled Cholesky, :func:`wbc.kernels.dynamics.mass_matrix_terms`;
                :meth:`reference_mass_matrix_terms` is Pinocchio's ``computeMinverse``).
            validate: Check shapes and finiteness of ``q`` and ``v``; a
                controller that already checked them passes ``False``.

        Returns:
            A read-only :class:`RobotState`.

        Raises:
            TaskDefinitionError: ``q`` or ``v`` has the wrong shape or is not finite.
        """
        if validate:
            q, v = self.check_state(q, v)
        model = self.pin_model
        if data is None:
            data = model.createData()
        with_mass = mass_matrix or mass_matrix_inverse
        if with_mass:
            # The passes the compiled step makes (wbc.compiled_stack): the kinematics, the joint Jacobians
            # and their time variation, M and h. The frames below are then Pinocchio's from them, to the bit,
            # and M and h are the compiled step's: computeAllTerms's differ by rounding (5e-15, 1e-14), which
            # the hierarchy's level-by-level solves are thin enough to carry to a tenth of a N·m on some
            # steps. Then the joints' bias accelerations (forwardKinematics with a = 0), which the frames'
            # classical accelerations read; it makes the same poses again.
            pin.computeJointJacobiansTimeVariation(model, data, q, v)
            pin.crba(model, data, q)
            pin.nonLinearEffects(model, data, q, v)
            pin.forwardKinematics(model, data, q, v, self._zero_v)
        else:
            pin.forwardKinematics(model, data, q, v, self._zero_v)
            pin.computeJointJacobians(model, data)
        kinematics = [
            (
                fid,
                pin.updateFramePlacement(model, data, fid),
                pin.getFrameJacobian(model, data, fid, _WORLD),
                pin.getFrameClassicalAcceleration(model, data, fid, _WORLD).vector,
            )
            for fid in frames
        ]
        if with_mass:
            M_raw, h = data.M.copy(), data.nle.copy()
        else:
            M_raw, h = None, pin.nonLinearEffects(model, data, q, v)
        return self.state_from_pinocchio(q, v, kinematics, M_raw, h, mass_matrix_inverse)

    def state_from_pinocchio(
        self,
        q: np.ndarray,
        v: np.ndarray,
        kinematics: Iterable[tuple[int, pin.SE3, np.ndarray, np.ndarray]],
        M_raw: np.ndarray | None,
        h: np.ndarray,
        mass_matrix_inverse: bool = False,
    ) -> RobotState:
        """Build the :class:`RobotState` of Pinocchio's outputs at ``(q, v)`` (the second half of :meth:`compute_state`).

        For a caller that already ran the calls of :meth:`compute_state`
        (:mod:`wbc.compiled_stack`), so that a step does not run them twice.

        Args:
            q: Joint positions [rad]; copied.
            v: Joint velocities [rad/s]; copied.
            kinematics: Per frame ``(frame id, updateFramePlacement,
                getFrameJacobian (world-aligned), classical acceleration)``.
            M_raw: ``crba``'s output, or ``None`` for no mass matrix.
            h: ``nonLinearEffects``'s output [N·m]; copied.
            mass_matrix_inverse: Whether to compute :math:`M^{-1}` too.
        """
        frame_states = {
            fid: FrameState(
                frame_id=fid,
                position=readonly(placement.translation),
                rotation=readonly(placement.rotation),
                jacobian=readonly(J),
                jacobian_dot_v=readonly(acc),
                velocity=readonly(J @ v),
            )
            for fid, placement, J, acc in kinematics
        }
        M = M_inv = None
        if M_raw is not None and mass_matrix_inverse:
            # M and M^-1 in one compiled call (Cholesky), a third of crba plus
            # computeMinverse; reference_mass_matrix_terms is the Pinocchio way.
            M, M_inv = mass_matrix_terms(M_raw, self._upper_only)
            M, M_inv = readonly(M), readonly(M_inv)
        elif M_raw is not None:
            M = readonly(self._symmetric(M_raw))
        h = readonly(h.copy())
        q = q.copy()
        v = v.copy()
        q.setflags(write=False)
        v.setflags(write=False)
        return RobotState(q=q, v=v, M=M, h=h, frames=frame_states, M_inv=M_inv)

    def reference_mass_matrix_terms(self, q: np.ndarray, data: pin.Data | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(M, M^-1)`` from Pinocchio's ``crba`` and ``computeMinverse`` (the reference of :meth:`compute_state`'s)."""
        model = self.pin_model
        data = model.createData() if data is None else data
        return self._symmetric(pin.crba(model, data, q)), self._symmetric(pin.computeMinverse(model, data, q))

    def _symmetric(self, matrix: np.ndarray) -> np.ndarray:
        """Copy a Pinocchio matrix, completing it from its upper triangle if needed."""
        if self._upper_only:
            return np.triu(matrix) + np.triu(matrix, 1).T
        return matrix.copy()

    def joint_limit_violation(self, q: np.ndarray) -> float:
        """Largest excursion of any joint past its range, 0 if none [rad].

        Args:
            q: Configurations, shape ``(n_q,)`` or ``(T, n_q)`` [rad] (a floating base's is not checked).
        """
        q = np.asarray(q, dtype=float)
        if self.floating:
            q = q[..., 7:]
        over = np.maximum(q - self.limits.q_upper, self.limits.q_lower - q)
        return float(max(0.0, np.max(over)))

    def clip_torque(self, tau: np.ndarray) -> np.ndarray:
        """Clip a torque vector to the torque limits [N·m]."""
        # Two ufuncs: np.clip costs three times as much on a 7-vector.
        tau_max = self.limits.tau_max
        return np.minimum(np.maximum(tau, -tau_max), tau_max)


def joint_limits_from_pinocchio(model: pin.Model, joint_names: Sequence[str]) -> JointLimits:
    """Read position, velocity and torque limits from a Pinocchio model."""
    idx = [model.joints[model.getJointId(n)].idx_v for n in joint_names]
    if len(idx) != model.nv:
        msg = f"expected {model.nv} joint names, got {len(idx)}"
        raise TaskDefinitionError(msg)
    return JointLimits(
        q_lower=np.array(model.lowerPositionLimit[idx], dtype=float),
        q_upper=np.array(model.upperPositionLimit[idx], dtype=float),
        v_max=np.array(model.velocityLimit[idx], dtype=float),
        tau_max=np.array(model.effortLimit[idx], dtype=float),
    )

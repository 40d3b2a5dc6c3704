r"""Tasks of the contact QP on a floating-base robot (:mod:`wbc.contact_qp`).

Each task is a residual :math:`r = A x - b` over the contact QP's variables
:math:`x = (\ddot q, f)` (:mod:`wbc.floating_state`), an acceleration target
made of a spring-damper on an error:

* :class:`CoMTask`: the centre of mass, :math:`m \ddot c_{ref} = K (c_d - c)
  + D (\dot c_d - \dot c) + m \ddot c_d` with :math:`K` in N/m for the whole
  mass :math:`m` and :math:`D = 2\sqrt{K m}` (critical) by default, as the
  arm's Cartesian tasks.
* :class:`BaseOrientationTask`: the base's orientation on SO(3),
  :math:`\dot\omega_{ref} = K \log(R_d R^\top) - D \omega` (world axes).
* :class:`JointPostureTask`: the actuated joints (or, with ``base=True``,
  the whole configuration in the tangent space),
  :math:`\ddot q_{ref} = K (q_d \ominus q) - D \nu`.
* :class:`FramePositionTask`: a frame's position (a hand),
  :math:`\ddot p_{ref} = K (p_d - p) - D \dot p + \ddot p_d`.
* :class:`AngularMomentumTask`: the centroidal angular momentum,
  :math:`\dot L_{ref} = D (L_d - L)` (world axes about the centre of mass;
  :math:`L_d = 0` by default: the whole body's spin damped).
* :class:`ContactForceTask`: the contact forces towards a reference
  (zero by default: the least-norm forces), the regularisation that picks
  one force distribution among the many that hold the robot.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc._validation import nonnegative_vector, rotation_matrix, scalar, vector
from wbc.exceptions import FrameNotFound
from wbc.objective import Residual
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from wbc.floating_state import FloatingState
    from wbc.robots.legged import FloatingBaseRobot

__all__ = [
    "AngularMomentumTask", "BaseOrientationTask", "CoMTask", "ContactForceTask", "FramePositionTask", "JointPostureTask",
]


class CoMTask(Task):
    r"""The centre of mass follows a target with a spring-damper in newtons.

    An integral term :math:`K_i \int (c_d - c)\,dt` (``integral``, N/(m·s),
    clamped to ``integral_limit`` newtons per axis) removes the steady error a
    constant unmodelled force leaves (MuJoCo's feet touch the floor on small
    patches, which carry moments the point contacts do not model).

    Args:
        robot: The floating-base robot.
        stiffness: :math:`K`, scalar or ``(3,)`` [N/m].
        damping: :math:`D` [N·s/m]; default :math:`2\sqrt{K m}` (critical for the robot's mass).
        target: The target position [m]; default where the centre of mass is at the first step.
        integral: :math:`K_i` [N/(m·s)], >= 0; 0 for none.
        integral_limit: The integral force's bound per axis [N]; default 5 % of the weight.
    """

    volatile_attributes = frozenset({"wrench", "revision", "_integrator"})

    def __init__(self, robot: FloatingBaseRobot, stiffness: Any = 2000.0, damping: Any = None, target: Any = None,
                 integral: float = 0.0, integral_limit: float | None = None) -> None:
        super().__init__()
        self.integral = scalar("integral", integral, minimum=0.0)
        self.integral_limit = (
            0.05 * robot.mass * 9.81 if integral_limit is None else scalar("integral_limit", integral_limit, minimum=0.0)
        )
        #: The integral force (3) and the time of the last step (NaN: none yet), in one array the
        #: compiled step updates in place (:meth:`keep_integrator_in`).
        self._integrator = np.array([0.0, 0.0, 0.0, math.nan])
        self.mass = robot.mass
        self.stiffness = nonnegative_vector("stiffness", stiffness, 3)
        self.damping = (
            2.0 * np.sqrt(self.stiffness * self.mass) if damping is None else nonnegative_vector("damping", damping, 3)
        )
        self.target: np.ndarray | None = None if target is None else vector("target", target, 3)
        self.target_velocity = np.zeros(3)
        self.target_acceleration = np.zeros(3)

    def set_target(self, position: Any, velocity: Any = None, acceleration: Any = None) -> None:
        """Hold the centre of mass at ``position`` [m] (with a velocity and acceleration, default zero)."""
        self.target = vector("position", position, 3)
        self.target_velocity = np.zeros(3) if velocity is None else vector("velocity", velocity, 3)
        self.target_acceleration = np.zeros(3) if acceleration is None else vector("acceleration", acceleration, 3)

    @property
    def integral_force(self) -> np.ndarray:
        """The integral term's force now [N] (a copy)."""
        return self._integrator[:3].copy()

    def keep_integrator_in(self, out: np.ndarray) -> None:
        """Keep the integrator (integral force xyz, last step's time or NaN) in ``out`` (4 floats) from now on.

        The compiled step (:mod:`wbc.compiled_contact`) updates it there; the numpy path reads the same numbers.
        """
        out[:] = self._integrator
        self._integrator = out

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state``."""
        if self.target is None:
            self.target = state.com.copy()
        error = self.target - state.com
        state_ = self._integrator
        if self.integral > 0.0:
            last = float(state_[3])
            if not math.isnan(last) and t > last:
                step = self.integral * error * (t - last)
                state_[:3] = np.clip(state_[:3] + step, -self.integral_limit, self.integral_limit)
            elif math.isnan(last) or t < last:  # a new run
                state_[:3] = 0.0
            state_[3] = t
        force = self.stiffness * error + self.damping * (self.target_velocity - state.com_velocity) + state_[:3]
        b = self.target_acceleration + force / self.mass - state.com_drift
        return Residual(state.pad(state.com_jacobian), b)


class BaseOrientationTask(Task):
    r"""The base's orientation held on SO(3): :math:`\dot\omega = K \log(R_d R^\top) - D\omega`.

    Args:
        robot: The floating-base robot.
        stiffness: :math:`K` [1/s²]; damping: :math:`D` [1/s], default :math:`2\sqrt K`.
        target: The target rotation (base to world); default the base's at the first step.
    """

    def __init__(self, robot: FloatingBaseRobot, stiffness: float = 400.0, damping: float | None = None,
                 target: Any = None) -> None:
        super().__init__()
        self.frame_id = robot.pin_model.getFrameId(robot.base_frame)
        self.stiffness = scalar("stiffness", stiffness, minimum=0.0)
        self.damping = 2.0 * math.sqrt(self.stiffness) if damping is None else scalar("damping", damping, minimum=0.0)
        self.target: np.ndarray | None = None if target is None else rotation_matrix("target", target)

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state``."""
        R = state.placement(self.frame_id).rotation
        if self.target is None:
            self.target = R.copy()
        J = state.frame_jacobian(self.frame_id)[3:]
        omega = J @ state.v
        b = self.stiffness * pin.log3(self.target @ R.T) - self.damping * omega - state.frame_drift(self.frame_id)[3:]
        return Residual(state.pad(J), b)


class JointPostureTask(Task):
    r"""A posture: :math:`\ddot q = K (q_d \ominus q) - D \nu` on the actuated joints (or the whole tangent space).

    Args:
        robot: The floating-base robot.
        stiffness: :math:`K` [1/s²], scalar or one per row (``(na,)``, or ``(nv,)`` with ``base``).
        damping: :math:`D` [1/s]; default :math:`2\sqrt K`.
        target: The configuration :math:`q_d` (Pinocchio's, ``(nq,)``); default the robot's standing pose.
        base: Whether the rows cover the base too (the whole configuration), not the joints alone.
    """

    def __init__(self, robot: FloatingBaseRobot, stiffness: Any = 100.0, damping: Any = None, target: Any = None,
                 base: bool = False) -> None:
        super().__init__()
        self.model = robot.pin_model
        self.base = bool(base)
        self.first = 0 if self.base else 6
        rows = robot.nv - self.first
        self.stiffness = nonnegative_vector("stiffness", stiffness, rows)
        self.damping = 2.0 * np.sqrt(self.stiffness) if damping is None else nonnegative_vector("damping", damping, rows)
        self.target = robot.standing.copy() if target is None else vector("target", target, robot.nq)
        self._A: np.ndarray | None = None

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state``."""
        error = pin.difference(self.model, state.q, self.target)[self.first :]
        b = self.stiffness * error - self.damping * state.v[self.first :]
        if self._A is None or self._A.shape[1] != state.nx:
            A = np.zeros((state.nv - self.first, state.nx))
            A[:, self.first : state.nv] = np.eye(state.nv - self.first)
            self._A = A
        return Residual(self._A, b)


class FramePositionTask(Task):
    r"""A frame's position follows a target: :math:`\ddot p = K (p_d - p) - D \dot p + \ddot p_d`.

    Args:
        robot: The floating-base robot.
        frame: The frame (a hand).
        stiffness: :math:`K` [1/s²], scalar or ``(3,)``; damping: :math:`D` [1/s], default :math:`2\sqrt K`.
        target: The target position [m]; default where the frame is at the first step.

    Raises:
        FrameNotFound: The model has no such frame.
    """

    def __init__(self, robot: FloatingBaseRobot, frame: str, stiffness: Any = 100.0, damping: Any = None,
                 target: Any = None) -> None:
        super().__init__()
        model = robot.pin_model
        if not isinstance(frame, str) or not model.existFrame(frame):
            raise FrameNotFound(str(frame), [f.name for f in model.frames])
        self.frame_name = frame
        self.frame_id = model.getFrameId(frame)
        self.stiffness = nonnegative_vector("stiffness", stiffness, 3)
        self.damping = 2.0 * np.sqrt(self.stiffness) if damping is None else nonnegative_vector("damping", damping, 3)
        self.target: np.ndarray | None = None if target is None else vector("target", target, 3)

    def set_target(self, position: Any) -> None:
        """Move the target to ``position`` [m]."""
        self.target = vector("position", position, 3)

    def position(self, state: FloatingState) -> np.ndarray:
        """The frame's position in ``state`` [m]."""
        return state.placement(self.frame_id).translation.copy()

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state``."""
        p = self.position(state)
        if self.target is None:
            self.target = p.copy()
        J = state.frame_jacobian(self.frame_id)[:3]
        b = self.stiffness * (self.target - p) - self.damping * (J @ state.v) - state.frame_drift(self.frame_id)[:3]
        return Residual(state.pad(J), b)


class AngularMomentumTask(Task):
    r"""The centroidal angular momentum damped towards a target: :math:`\dot L_{ref} = D (L_d - L)`.

    :math:`L` is the angular part of the centroidal momentum
    :math:`h_g = A_g(q)\,\nu` (world axes, about the centre of mass;
    Pinocchio's centroidal momentum matrix). The rows are its rate,
    :math:`A_{g,\omega}\ddot q = \dot L_{ref} - \dot A_{g,\omega}\nu`, from
    ``computeCentroidalMapTimeVariation`` on a Pinocchio data of the task's
    own (the contact QP's data keeps its zero-acceleration kinematics).

    Args:
        robot: The floating-base robot.
        damping: :math:`D`, scalar or ``(3,)`` [1/s].
        target: :math:`L_d` [kg·m²/s]; default zero.
    """

    def __init__(self, robot: FloatingBaseRobot, damping: Any = 10.0, target: Any = None) -> None:
        super().__init__()
        self.damping = nonnegative_vector("damping", damping, 3)
        self.target = np.zeros(3) if target is None else vector("target", target, 3)
        self._data = robot.pin_model.createData()

    def set_target(self, momentum: Any) -> None:
        """Damp the angular momentum towards ``momentum`` [kg·m²/s]."""
        self.target = vector("momentum", momentum, 3)

    def momentum(self, state: FloatingState) -> np.ndarray:
        """:math:`L` at ``state`` [kg·m²/s], world axes about the centre of mass."""
        data = self._data
        pin.computeCentroidalMomentum(state.model, data, state.q, state.v)
        return data.hg.angular.copy()

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state``."""
        data = self._data
        dAg = pin.computeCentroidalMapTimeVariation(state.model, data, state.q, state.v)
        Ag = data.Ag[3:].copy()
        L = Ag @ state.v
        b = self.damping * (self.target - L) - dAg[3:] @ state.v
        return Residual(state.pad(Ag), b)


class ContactForceTask(Task):
    """The active contacts' forces towards a reference: zero (least norm) by default.

    Args:
        robot: The floating-base robot (unused but for symmetry with the other tasks).
        reference: A callable ``reference(state) -> (nf,)`` of the wanted forces, or ``None`` for zero.
    """

    def __init__(self, robot: FloatingBaseRobot, reference: Any = None) -> None:
        super().__init__()
        self.reference = reference

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state``."""
        A = np.zeros((state.nf, state.nx))
        A[:, state.nv :] = np.eye(state.nf)
        b = np.zeros(state.nf) if self.reference is None else vector("reference", self.reference(state), state.nf)
        return Residual(A, b)

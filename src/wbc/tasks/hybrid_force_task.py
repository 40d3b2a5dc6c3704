r"""Hybrid motion/force control of one frame (Modern Robotics, section 11.6), as a QP task."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import ndim_of, nonnegative_vector, readonly, rotation_matrix, scalar, vector
from wbc.exceptions import TargetNotSet, TaskDefinitionError
from wbc.gains import updated_gain
from wbc.objective import Residual
from wbc.tasks.cartesian_task import CartesianTask

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.state import FrameState, RobotState
    from wbc.trajectory import Reference

#: Names of the six task-frame axes, linear first, in the order of ``axes``.
AXIS_NAMES = ("x", "y", "z", "rx", "ry", "rz")


def axes_mask(axes: Any) -> np.ndarray:
    """Return ``axes`` as a boolean mask of shape ``(6,)`` (True: force-controlled).

    Raises:
        TaskDefinitionError: Not six booleans.
    """
    array = np.asarray(axes)
    if array.shape != (6,) or array.dtype != np.bool_:
        msg = f"axes must be 6 booleans (x, y, z, rx, ry, rz; True = force-controlled), got {axes!r}"
        raise TaskDefinitionError(msg)
    return array.copy()


def projector(Lambda: np.ndarray, A: np.ndarray) -> np.ndarray:
    r"""Return :math:`P = I - A^T (A \Lambda^{-1} A^T)^{-1} A \Lambda^{-1}` (Modern Robotics eq. 11.60).

    :math:`P` maps a wrench to the part of it that does not accelerate the
    frame along the rows of :math:`A`: :math:`A \Lambda^{-1} P = 0`, and it
    is the identity on the wrenches that do not (``P @ F = F`` when
    :math:`A\Lambda^{-1}F = 0`); :math:`(I - P) A^T = A^T`.

    Args:
        Lambda: Task-space inertia, shape ``(6, 6)`` [kg, kg·m, kg·m²].
        A: Constrained directions, shape ``(k, 6)``; ``k = 0`` gives :math:`I`.
    """
    n = Lambda.shape[0]
    if A.shape[0] == 0:
        return np.eye(n)
    Lambda_inv_At = np.linalg.solve(Lambda, A.T)
    return np.eye(n) - A.T @ np.linalg.solve(A @ Lambda_inv_At, Lambda_inv_At.T)


class HybridForceTask(CartesianTask):
    r"""Hybrid motion/force control of a frame: force along some task axes, motion along the others.

    **Task frame.** Six axes at the controlled frame's origin, with the
    orientation ``task_rotation`` :math:`R_t` (task frame to world; default
    world-aligned), linear first: ``(x, y, z, rx, ry, rz)``. The boolean mask
    ``axes`` names the force-controlled axes (True) and the motion-controlled
    ones (False). With :math:`S` the ``(k, 6)`` rows of the identity picked by
    the mask and :math:`\bar R_t = \mathrm{diag}(R_t, R_t)`, the constrained
    directions in world coordinates are :math:`A = S \bar R_t^T`. For a
    surface, :meth:`on_surface` puts the task z axis into the surface and
    force-controls it.

    **Force axes.** The force the frame should exert on its environment along
    each force axis, :math:`f_d` (task frame; >= 0 on a linear axis, since a
    contact can push and not pull: point the force axes into the surface),
    is commanded with feed-forward, a PI loop on the measured force
    :math:`f_m` (:meth:`set_measured_wrench`) and damping of the frame's
    velocity :math:`\dot x_f = A\,\dot x` along the axes:

    .. math::

        f &= f_d + k_p (f_d - f_m) + k_i \int (f_d - f_m)\,dt - D_f \dot x_f
        \quad [N],\qquad F_f = A^T f

    with :math:`k_p` [1], :math:`k_i` [1/s] and :math:`D_f` [N·s/m] (N·m·s/rad
    on a rotational axis). The integral is clamped to
    :math:`|k_i \int| \le` ``integral_limit`` [N] (anti-windup) and
    restarted by :meth:`reset_integral` and :meth:`set_axes`. The damping
    dissipates the energy of the contact's spring so the loop does not
    chatter, and in free space it bounds the frame's speed along the axis to
    :math:`|f|/D_f`.

    **Motion axes.** As :class:`~wbc.tasks.OSCTask` (6-D, orientation on
    SO(3), see :class:`~wbc.tasks.CartesianTask`): with :math:`e, \dot e,
    \ddot x_d` the pose error, velocity error and feed-forward, each with its
    force-axis components zeroed in the task frame (:math:`(I - S^TS)`),

    .. math::

        a^*_m = \ddot x_{d,m} + \Lambda^{-1} (K e_m + D \dot e_m)
        \quad [m/s^2, rad/s^2]

    :math:`K` diagonal in the task frame [N/m, N·m/rad], :math:`D` critical in
    task space for :math:`K` and :math:`\Lambda` (:func:`~wbc.tasks.critical_damping`,
    in task-frame coordinates) or fixed.

    **The law.** With :math:`\Lambda = (J M^{-1} J^T)^{-1}` ``(6, 6)`` and
    the dynamically consistent projector :math:`P` built from it
    (:func:`projector`), the wrench commanded at the frame is

    .. math::

        F = P\,\Lambda (a^*_m - \dot J \dot q) + (I - P)(F_f - \Lambda \dot J \dot q)
          = P\,\Lambda a^*_m + F_f - \Lambda \dot J \dot q \quad [N, N·m]

    and the torque, with a posture :math:`\tau_0` one level below,
    :math:`\tau = J^T F + N^T \tau_0 + h` [N·m]
    (:class:`wbc.baselines.ClosedFormHybrid`). This is Modern Robotics'
    eq. (11.61) for a redundant arm: the bias :math:`\Lambda \dot J\dot q`
    is cancelled along every axis, the force axes included. Why: in contact
    the frame cannot accelerate along :math:`A` (:math:`A\ddot x = 0`), and
    with :math:`\Lambda(\ddot x - \dot J\dot q) = F + F_{ext}` and
    :math:`A\Lambda^{-1}P = 0` the contact wrench is then exactly
    :math:`F_{ext} = -F_f`: the force the frame exerts is :math:`f`,
    whatever the motion along the other axes (projecting the bias with
    :math:`P` as well would leave :math:`(A\Lambda^{-1}A^T)^{-1}A\dot J\dot q`
    in the force). In free motion :math:`A \ddot x` is driven by
    :math:`F_f` alone and the motion axes by :math:`a^*_m` alone.

    As a QP residual: :math:`J\ddot q = \Lambda^{-1}F`, i.e.
    :math:`r = J\ddot q - \Lambda^{-1}F` with metric :math:`\Lambda`. With
    no force axis, :math:`P = I` and :math:`F_f = 0`, and the task is
    :class:`~wbc.tasks.OSCTask` with ``orientation_stiffness``.

    Args:
        robot: The robot.
        axes: Force-controlled task axes, 6 booleans ``(x, y, z, rx, ry, rz)``.
        stiffness: Motion stiffness on the linear axes, scalar or ``(3,)``,
            task frame [N/m].
        orientation_stiffness: Motion stiffness on the rotational axes,
            scalar or ``(3,)``, task frame [N·m/rad].
        damping_ratio: :math:`\zeta` of the motion part, in [0, 10].
        damping: Fixed diagonal motion damping ``(6,)``, task frame [N·s/m,
            N·m·s/rad]; overrides ``damping_ratio``.
        force_kp: Proportional gain of the force loop :math:`k_p` [1], >= 0.
        force_ki: Integral gain :math:`k_i` [1/s], >= 0.
        force_damping: :math:`D_f` along the force axes, scalar or ``(6,)``
            by task axis (entries on motion axes unused) [N·s/m, N·m·s/rad].
        integral_limit: Bound on :math:`|k_i \int (f_d - f_m) dt|` [N, N·m].
        task_rotation: :math:`R_t`, task frame to world, ``(3, 3)``; default
            the identity.
        frame: Frame name; default ``robot.ee_frame``.
        reference: Position reference (the motion axes use it), or ``None``
            (then call ``set_target``).

    Raises:
        TaskDefinitionError: A malformed mask, gain or rotation.
        FrameNotFound: Unknown frame.
    """

    #: Set at every evaluation (the measured wrench, the integral, the command): state, not parameters.
    volatile_attributes = CartesianTask.volatile_attributes | frozenset(
        {"_measured", "integral", "_t_last", "force_command"}
    )

    def __init__(
        self,
        robot: Robot,
        axes: Any = (False, False, True, False, False, False),
        stiffness: Any = 1500.0,
        orientation_stiffness: Any = 150.0,
        damping_ratio: float = 1.0,
        damping: Any = None,
        force_kp: float = 0.5,
        force_ki: float = 50.0,
        force_damping: Any = 200.0,
        integral_limit: float = 50.0,
        task_rotation: Any = None,
        frame: str | None = None,
        reference: Reference | None = None,
    ) -> None:
        super().__init__(robot, frame, reference, orientation=True)
        self._stiffness = readonly(np.concatenate([
            nonnegative_vector("stiffness", stiffness, 3),
            nonnegative_vector("orientation_stiffness", orientation_stiffness, 3),
        ]))
        self.damping_ratio = scalar("damping_ratio", damping_ratio, minimum=0.0, maximum=10.0)
        self.damping = None if damping is None else nonnegative_vector("damping", damping, 6)
        self.force_kp = scalar("force_kp", force_kp, minimum=0.0)
        self.force_ki = scalar("force_ki", force_ki, minimum=0.0)
        self.force_damping = nonnegative_vector("force_damping", force_damping, 6)
        self.integral_limit = scalar("integral_limit", integral_limit, minimum=0.0)
        R = np.eye(3) if task_rotation is None else rotation_matrix("task_rotation", task_rotation)
        self.task_rotation = R
        self._R6 = np.zeros((6, 6))
        self._R6[:3, :3] = R
        self._R6[3:, 3:] = R
        self._measured: np.ndarray | None = None
        self._t_last: float | None = None
        self.set_axes(axes)
        #: Force-axis command :math:`f` of the last evaluation, task frame,
        #: shape ``(k,)`` [N, N·m].
        self.force_command = np.zeros(self.n_force)

    @property
    def stiffness(self) -> np.ndarray:
        """Motion stiffness of the six task axes, shape ``(6,)`` [N/m, N·m/rad] (force axes unused)."""
        return self._stiffness

    @stiffness.setter
    def stiffness(self, value: Any) -> None:
        self.set_stiffness(value)

    def set_stiffness(self, stiffness: Any) -> None:
        """Set the motion stiffness: a scalar or ``(3,)`` for the linear axes, or ``(6,)`` [N/m, N·m/rad].

        Raises:
            TaskDefinitionError: Negative, not finite, or of another shape.
        """
        self._stiffness = updated_gain("stiffness", self._stiffness, stiffness)

    @classmethod
    def on_surface(
        cls, robot: Robot, normal: Any = (0.0, 0.0, 1.0), **kwargs: Any
    ) -> HybridForceTask:
        """A task that presses along a surface normal and moves in the surface.

        The task frame's z axis points into the surface (against
        ``normal``), and only that axis is force-controlled: a positive force
        target presses the frame onto the surface. The motion axes are the
        in-plane position and the whole orientation.

        Args:
            robot: The robot.
            normal: Outward surface normal in the world, ``(3,)`` (normalised);
                default world +z (a table).
            **kwargs: The other arguments of :class:`HybridForceTask`.

        Raises:
            TaskDefinitionError: A zero or malformed normal.
        """
        n = vector("normal", normal, 3)
        norm = float(np.linalg.norm(n))
        if norm < 1e-9:
            msg = f"normal must be a non-zero vector, got {n.tolist()}"
            raise TaskDefinitionError(msg)
        z = -n / norm
        helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
        x = helper - (helper @ z) * z
        x /= np.linalg.norm(x)
        R = np.column_stack([x, np.cross(z, x), z])
        return cls(robot, axes=(False, False, True, False, False, False), task_rotation=R, **kwargs)

    # --- configuration ---------------------------------------------------------------

    def set_axes(self, axes: Any) -> None:
        """Choose the force-controlled axes (True) of the task frame; restarts the integral.

        Switching an axis from motion to force makes it follow the force
        target from the next evaluation; switching it back makes it follow
        the position reference, which should then start where the frame is.

        Raises:
            TaskDefinitionError: Not six booleans.
        """
        self.axes = axes_mask(axes)
        self.n_force = int(self.axes.sum())
        #: Constrained directions in world coordinates, ``(k, 6)``.
        self.A = self._R6.T[self.axes]
        self._motion = np.diag((~self.axes).astype(float))
        self._linear_force_axes = np.flatnonzero(self.axes) < 3
        self.force_target = np.zeros(self.n_force)
        self.force_command = np.zeros(self.n_force)
        self.reset_integral()

    def set_force_target(self, force: Any) -> None:
        """Set :math:`f_d`, the force to exert along each force axis, task frame.

        Args:
            force: Shape ``(k,)`` for the ``k`` force axes, in the mask's order
                (a scalar when ``k = 1``) [N on linear axes, N·m on rotational].

        Raises:
            TaskDefinitionError: Wrong shape, NaN or inf, or negative on a
                linear axis (a contact can only push).
        """
        if ndim_of(force) == 0 and self.n_force == 1:
            force = [force]
        f = vector("force target", force, self.n_force)
        pushing = f[self._linear_force_axes]
        if np.any(pushing < 0.0):
            names = [AXIS_NAMES[i] for i in np.flatnonzero(self.axes)]
            msg = (
                f"force target must be >= 0 on linear force axes (a contact can only push; point the "
                f"task axes into the surface), got {f.tolist()} on axes {names}"
            )
            raise TaskDefinitionError(msg)
        self.force_target = f

    def set_measured_wrench(self, wrench: Any) -> None:
        """Give the task the measured contact wrench for the next evaluation.

        Args:
            wrench: ``(force, torque)`` the frame exerts on its environment,
                world frame, torque about the task frame's origin, shape
                ``(6,)`` [N, N·m] (e.g.
                :meth:`wbc.apps.wipe_scene.WipeScene.contact_wrench` of the
                flange sensor).

        Raises:
            TaskDefinitionError: Wrong shape, NaN or inf.
        """
        self._measured = vector("measured wrench", wrench, 6)

    def reset_integral(self) -> None:
        """Restart the force loop's integral at zero."""
        self.integral = np.zeros(self.n_force)
        self._t_last = None

    # --- evaluation ------------------------------------------------------------------

    def measured_force(self) -> np.ndarray:
        """The measured force along the force axes, task frame, shape ``(k,)`` [N, N·m].

        Raises:
            TargetNotSet: The task has force axes and no measurement was given.
        """
        if self.n_force == 0:
            return np.zeros(0)
        if self._measured is None:
            msg = (
                "HybridForceTask has force axes but no measured wrench: "
                "call set_measured_wrench() every step"
            )
            raise TargetNotSet(msg)
        return self.A @ self._measured

    def force_law(self, ee: FrameState, t: float) -> np.ndarray:
        r"""Return :math:`f`, the force-axis command [N, N·m], and advance the integral to ``t``."""
        if self.n_force == 0:
            return np.zeros(0)
        error = self.force_target - self.measured_force()
        if self._t_last is not None and t > self._t_last and self.force_ki > 0.0:
            self.integral = self.integral + error * (t - self._t_last)
            bound = self.integral_limit / self.force_ki
            self.integral = np.clip(self.integral, -bound, bound)
        self._t_last = t
        velocity = self.A @ ee.velocity
        return (
            self.force_target + self.force_kp * error + self.force_ki * self.integral
            - self.force_damping[self.axes] * velocity
        )

    def acceleration_command(self, state: RobotState, t: float) -> tuple[np.ndarray, np.ndarray]:
        r"""Return :math:`(\Lambda^{-1} F, \Lambda)`: the target of ``J q̈`` [m/s², rad/s²], the inertia.

        Computed without forming :math:`P`: with :math:`G = A\Lambda^{-1}A^T`,
        :math:`\Lambda^{-1}F = a^*_m + \Lambda^{-1}A^T (f - G^{-1} A a^*_m) - \dot J\dot q`.
        Sets :attr:`wrench` to :math:`F` and :attr:`force_command` to :math:`f`.
        """
        ee = state.frame(self.frame_id)
        e, ed, xdd_d = self.errors(ee, t)
        R6, mask = self._R6, self._motion
        # Motion part, in task-frame coordinates with the force axes zeroed.
        e_t, ed_t, xdd_t = mask @ (R6.T @ e), mask @ (R6.T @ ed), mask @ (R6.T @ xdd_d)
        J = ee.jacobian
        Lambda_inv = J @ state.M_inv @ J.T
        C = np.linalg.cholesky(Lambda_inv)
        C_inv = np.linalg.inv(C)
        Lambda = C_inv.T @ C_inv
        if self.damping is not None:
            D_t = np.diag(self.damping)
        else:
            # critical_damping(R6^T Lambda R6, K) from the factor Lambda_t = W0 W0^T,
            # W0 = R6^T C^-T: D_t = W0 V diag(2 zeta sqrt(s)) V^T W0^T, (s, V) = eig(W0^-1 K W0^-T).
            C_t = R6.T @ C
            s, V = np.linalg.eigh((C_t.T * self.stiffness) @ C_t)
            W = R6.T @ C_inv.T @ V
            D_t = (W * (2.0 * self.damping_ratio * np.sqrt(np.maximum(s, 0.0)))) @ W.T
        spring = R6 @ (self.stiffness * e_t + D_t @ ed_t)
        a_motion = R6 @ xdd_t + Lambda_inv @ spring
        f = self.force_law(ee, t)
        self.force_command = f
        Jdv = ee.jacobian_dot_v
        if self.n_force:
            A = self.A
            LiAt = Lambda_inv @ A.T
            G = A @ LiAt
            b = a_motion + LiAt @ (f - np.linalg.solve(G, A @ a_motion)) - Jdv
        else:
            b = a_motion - Jdv
        self.wrench = Lambda @ (b + Jdv)
        return b, Lambda

    def wrench_command(self, state: RobotState, t: float) -> tuple[np.ndarray, np.ndarray]:
        r"""Return :math:`(F, \Lambda)`: the commanded wrench [N, N·m] and the task-space inertia."""
        _, Lambda = self.acceleration_command(state, t)
        return self.wrench.copy(), Lambda

    def compute_residual(self, state: RobotState, t: float) -> Residual:
        r"""Return :math:`(J, \Lambda^{-1} F, \Lambda)`."""
        b, Lambda = self.acceleration_command(state, t)
        return Residual(state.frame(self.frame_id).jacobian, b, Lambda)

    def __repr__(self) -> str:
        force = [AXIS_NAMES[i] for i in np.flatnonzero(self.axes)]
        return (
            f"HybridForceTask(frame={self.frame_name!r}, force_axes={force}, "
            f"stiffness={self.stiffness.tolist()}, force_kp={self.force_kp:g}, force_ki={self.force_ki:g}, "
            f"weight={self.weight:g}, priority={self.priority})"
        )

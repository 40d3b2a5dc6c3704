"""Khatib's operational-space task, with stiffness stated in N/m."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import nonnegative_vector, readonly, scalar
from wbc.exceptions import TaskDefinitionError
from wbc.gains import updated_gain
from wbc.kernels.task_terms import osc_terms
from wbc.objective import Residual
from wbc.spec import CARTESIAN_DAMPING, CARTESIAN_FIXED_DAMPING, CARTESIAN_RATIO, CARTESIAN_STIFFNESS, OSC, TaskSpec
from wbc.tasks.cartesian_task import CartesianTask

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.state import RobotState
    from wbc.trajectory import Reference


_NO_FIXED_DAMPING = readonly(np.zeros(0))


def critical_damping(Lambda: np.ndarray, stiffness: np.ndarray, ratio: float = 1.0) -> np.ndarray:
    r"""Damping matrix that makes :math:`\Lambda\ddot e + D\dot e + K e = 0` damped at ``ratio``.

    With :math:`\Lambda = Q Q^T` and :math:`K = Q K_0 Q^T`, :math:`K_0`
    diagonal (a simultaneous diagonalisation), :math:`D = Q\,2\zeta\sqrt{K_0}\,Q^T`:
    every mode of the closed loop has damping ratio :math:`\zeta`. For
    :math:`K = k I` this is :math:`D = 2\zeta\sqrt{k}\,\Lambda^{1/2}`.

    Args:
        Lambda: Task-space inertia, shape ``(k, k)``, SPD [kg].
        stiffness: Diagonal of :math:`K`, shape ``(k,)`` [N/m].
        ratio: Damping ratio :math:`\zeta`.

    Returns:
        :math:`D`, shape ``(k, k)``, symmetric [N·s/m].

    Raises:
        TaskDefinitionError: ``ratio`` outside [0, 10] or not finite, a
            negative or misshapen ``stiffness``, or ``Lambda`` not SPD.
    """
    if not 0.0 <= ratio <= 10.0:  # NaN fails too
        scalar("ratio", ratio, minimum=0.0, maximum=10.0)
    stiffness = np.asarray(stiffness)
    if stiffness.shape != Lambda.shape[:1] or not stiffness.min() >= 0.0:
        nonnegative_vector("stiffness", stiffness, Lambda.shape[0])
    try:
        L = np.linalg.cholesky(Lambda)
    except np.linalg.LinAlgError:
        lowest = float(np.min(np.linalg.eigvalsh(Lambda))) if np.all(np.isfinite(Lambda)) else float("nan")
        msg = (
            f"Lambda must be symmetric positive definite, got a {Lambda.shape} matrix "
            f"with lowest eigenvalue {lowest:.3g}"
        )
        raise TaskDefinitionError(msg) from None
    Linv = np.linalg.inv(L)
    S, V = np.linalg.eigh((Linv * stiffness) @ Linv.T)
    Q = L @ V
    return (Q * (2.0 * ratio * np.sqrt(np.maximum(S, 0.0)))) @ Q.T


class OSCTask(CartesianTask):
    r"""Operational-space motion task (Khatib), translational.

    The desired frame acceleration has feed-forward and a spring-damper whose
    stiffness is in N/m, as the impedance task's, so both resist a push alike:

    .. math::

        F &= K (x_d - x) + D (\dot x_d - \dot x) \quad [N] \\
        a^* &= \ddot x_d + \Lambda^{-1} F \quad [m/s^2] \\
        r &= J \ddot q - (a^* - \dot J \dot q), \qquad W = \Lambda = (J M^{-1} J^T)^{-1}

    The closed loop is :math:`\Lambda \ddot e + D \dot e + K e = f_{ext}`:
    inertia stays the robot's, Coriolis and gravity are cancelled, and a
    constant push :math:`f` settles at :math:`e = K^{-1} f`. By default
    :math:`D` is critical in task space (:func:`critical_damping`). With no
    active constraint and a posture task one level below, the QP's torque is
    Khatib's :math:`\tau = J^T\Lambda(a^* - \dot J\dot q) + N^T\tau_0 + h`.

    Args:
        robot: The robot.
        stiffness: :math:`K`, scalar or ``(3,)`` [N/m].
        damping_ratio: :math:`\zeta` of the task-space closed loop, in [0, 10].
        damping: Fixed diagonal :math:`D`, scalar or ``(dim,)`` [N·s/m,
            N·m·s/rad]; overrides ``damping_ratio``.
        frame: Frame name; default ``robot.ee_frame``.
        reference: Time-varying target, or ``None`` (then call ``set_target``).
        orientation_stiffness: Rotational stiffness, scalar or ``(3,)``
            [N·m/rad], to make the task 6-D (see
            :class:`~wbc.tasks.CartesianTask`); ``None`` for translation only.
    """

    def __init__(
        self,
        robot: Robot,
        stiffness: Any = 1500.0,
        damping_ratio: float = 1.0,
        damping: Any = None,
        frame: str | None = None,
        reference: Reference | None = None,
        orientation_stiffness: Any = None,
    ) -> None:
        orientation = orientation_stiffness is not None
        super().__init__(robot, frame, reference, orientation=orientation)
        stiffness = nonnegative_vector("stiffness", stiffness, 3)
        if orientation:
            rotational = nonnegative_vector("orientation_stiffness", orientation_stiffness, 3)
            stiffness = np.concatenate([stiffness, rotational])
        self._stiffness = readonly(stiffness)
        self._damping_ratio = scalar("damping_ratio", damping_ratio, minimum=0.0, maximum=10.0)
        self._damping = None if damping is None else readonly(nonnegative_vector("damping", damping, self.dim))

    @property
    def stiffness(self) -> np.ndarray:
        """:math:`K`, shape ``(dim,)`` [N/m, N·m/rad]; set it as :meth:`set_stiffness` does."""
        return self._stiffness

    @stiffness.setter
    def stiffness(self, value: Any) -> None:
        self.set_stiffness(value)

    @property
    def damping(self) -> np.ndarray | None:
        """Fixed diagonal :math:`D`, shape ``(dim,)``, or ``None`` when :attr:`damping_ratio` sets it."""
        return self._damping

    @damping.setter
    def damping(self, value: Any) -> None:
        self.set_damping(value)

    @property
    def damping_ratio(self) -> float:
        r""":math:`\zeta` of the task-space closed loop (used when :attr:`damping` is ``None``)."""
        return self._damping_ratio

    @damping_ratio.setter
    def damping_ratio(self, value: float) -> None:
        self.set_damping_ratio(value)

    def set_stiffness(self, stiffness: Any) -> None:
        """Set :math:`K`: a scalar or ``(3,)`` for the translational axes, or ``(dim,)`` [N/m, N·m/rad].

        Raises:
            TaskDefinitionError: Negative, not finite, or of another shape.
        """
        self._stiffness = updated_gain("stiffness", self._stiffness, stiffness)

    def set_damping(self, damping: Any) -> None:
        """Fix :math:`D`, scalar or ``(dim,)`` [N·s/m, N·m·s/rad]; ``None`` for critical damping by the ratio.

        Raises:
            TaskDefinitionError: Negative, not finite, or of another shape.
        """
        self._damping = None if damping is None else readonly(nonnegative_vector("damping", damping, self.dim))

    def set_damping_ratio(self, damping_ratio: float) -> None:
        r"""Set :math:`\zeta` in [0, 10] (it sets :math:`D` while no fixed damping is given).

        Raises:
            TaskDefinitionError: Outside [0, 10] or not a number.
        """
        self._damping_ratio = scalar("damping_ratio", damping_ratio, minimum=0.0, maximum=10.0)

    def fixed_damping(self) -> np.ndarray:
        """The fixed damping for the compiled kernels: shape ``(dim,)``, or ``(0,)`` when the ratio sets it."""
        return _NO_FIXED_DAMPING if self._damping is None else self._damping

    def damping_matrix(self, Lambda: np.ndarray) -> np.ndarray:
        """Return :math:`D` for the task-space inertia ``Lambda`` [N·s/m]."""
        if self.damping is not None:
            return np.diag(self.damping)
        return critical_damping(Lambda, self.stiffness, self.damping_ratio)

    def desired_acceleration(self, state: RobotState, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        r"""Return :math:`(a^*, F, \Lambda)` for ``state`` at time ``t``.

        Computed by the compiled kernel :func:`wbc.kernels.task_terms.osc_terms`; the
        closed-form baseline :class:`wbc.baselines.ClosedFormOSC` computes the
        same law with numpy and :func:`critical_damping`, and the two are
        checked against each other.
        """
        ee = state.frame(self.frame_id)
        e, ed, xdd_d = self.errors(ee, t)
        Jdv = self.jacobian_dot_v(ee)
        b, F, Lambda = osc_terms(
            self.jacobian(ee), Jdv, state.M_inv, e, ed, xdd_d, self.stiffness, self.damping_ratio,
            self.fixed_damping(),
        )
        self.wrench = F
        return b + Jdv, F, Lambda

    def compute_residual(self, state: RobotState, t: float) -> Residual:
        r"""Return :math:`(J, a^* - \dot J\dot q, \Lambda)`."""
        ee = state.frame(self.frame_id)
        e, ed, xdd_d = self.errors(ee, t)
        J = self.jacobian(ee)
        b, F, Lambda = osc_terms(
            J, self.jacobian_dot_v(ee), state.M_inv, e, ed, xdd_d, self.stiffness, self.damping_ratio,
            self.fixed_damping(),
        )
        self.wrench = F
        return Residual(J, b, Lambda)

    def compiled_spec(self) -> TaskSpec:
        """An OSC task on the frame's first ``dim`` rows (:mod:`wbc.spec`)."""
        return TaskSpec(OSC, self.frame_id, 0, self.dim)

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write target, stiffness, damping ratio and fixed damping into ``out`` (:mod:`wbc.spec`)."""
        self.pose_inputs(t, rotation, out)  # type: ignore[arg-type]
        k = self.dim
        out[CARTESIAN_STIFFNESS : CARTESIAN_STIFFNESS + k] = self.stiffness
        out[CARTESIAN_RATIO] = self.damping_ratio
        if self.damping is None:
            out[CARTESIAN_FIXED_DAMPING] = 0.0
        else:
            out[CARTESIAN_DAMPING : CARTESIAN_DAMPING + k] = self.damping
            out[CARTESIAN_FIXED_DAMPING] = 1.0

    def __repr__(self) -> str:
        return (
            f"OSCTask(frame={self.frame_name!r}, stiffness={self.stiffness.tolist()}, "
            f"damping_ratio={self.damping_ratio:g}, weight={self.weight:g}, priority={self.priority})"
        )

"""Cartesian impedance: the lab's spring-damper, as a QP task."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import nonnegative_vector
from wbc.exceptions import TaskDefinitionError
from wbc.gains import Gains, updated_gain
from wbc.kernels.task_terms import impedance_terms
from wbc.objective import Residual
from wbc.spec import CARTESIAN_DAMPING, CARTESIAN_FIXED, CARTESIAN_STIFFNESS, IMPEDANCE, TaskSpec
from wbc.tasks.cartesian_task import CartesianTask

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.state import RobotState
    from wbc.trajectory import Reference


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
        stiffness: :math:`K`, scalar or ``(3,)`` [N/m].
        damping: :math:`D`, scalar or ``(3,)`` [N·s/m]; default the lab's
            rule :math:`D = 2\sqrt{K}`, which :meth:`set_stiffness` keeps.
        joint_damping: :math:`K_q`, scalar or ``(n_v,)`` [N·m·s/rad]; default
            the robot's ``joint_damping``.
        frame: Frame name; default ``robot.ee_frame``.
        reference: Time-varying target, or ``None`` (then call ``set_target``).
        orientation_stiffness: Rotational stiffness, scalar or ``(3,)``
            [N·m/rad], to make the task 6-D (see
            :class:`~wbc.tasks.CartesianTask`); ``None`` for translation only,
            the lab's law.
        orientation_damping: Rotational damping, scalar or ``(3,)``
            [N·m·s/rad]; default :math:`2\sqrt{K}`.

    Raises:
        TaskDefinitionError: A gain negative, not finite or of the wrong shape.
    """

    def __init__(
        self,
        robot: Robot,
        stiffness: Any = 1500.0,
        damping: Any = None,
        joint_damping: Any = None,
        frame: str | None = None,
        reference: Reference | None = None,
        orientation_stiffness: Any = None,
        orientation_damping: Any = None,
    ) -> None:
        super().__init__(robot, frame, reference, orientation=orientation_stiffness is not None)
        K = nonnegative_vector("stiffness", stiffness, 3)
        D = 2.0 * np.sqrt(K) if damping is None else nonnegative_vector("damping", damping, 3)
        if self.orientation:
            K_r = nonnegative_vector("orientation_stiffness", orientation_stiffness, 3)
            D_r = (
                2.0 * np.sqrt(K_r)
                if orientation_damping is None
                else nonnegative_vector("orientation_damping", orientation_damping, 3)
            )
            K, D = np.concatenate([K, K_r]), np.concatenate([D, D_r])
        elif orientation_damping is not None:
            msg = "orientation_damping needs orientation_stiffness (the task is translational without it)"
            raise TaskDefinitionError(msg)
        #: Whether the damping follows :math:`D = 2\sqrt{K}` when the stiffness changes.
        self.damping_follows_stiffness = damping is None
        self._gains = Gains(K, D, size=self.dim)
        self.joint_damping = nonnegative_vector(
            "joint_damping", robot.joint_damping if joint_damping is None else joint_damping, robot.nv
        )

    @property
    def gains(self) -> Gains:
        """Stiffness and damping of every axis, shape ``(dim,)`` each."""
        return self._gains

    @property
    def stiffness(self) -> np.ndarray:
        """:math:`K`, shape ``(dim,)`` [N/m, N·m/rad]; set it as :meth:`set_stiffness` does."""
        return self._gains.stiffness

    @stiffness.setter
    def stiffness(self, value: Any) -> None:
        self.set_stiffness(value)

    @property
    def damping(self) -> np.ndarray:
        """:math:`D`, shape ``(dim,)`` [N·s/m, N·m·s/rad]; set it as :meth:`set_damping` does."""
        return self._gains.damping

    @damping.setter
    def damping(self, value: Any) -> None:
        self.set_damping(value)

    def set_stiffness(self, stiffness: Any) -> None:
        r"""Set :math:`K`: a scalar or ``(3,)`` for the translational axes, or ``(dim,)`` [N/m, N·m/rad].

        The damping keeps the lab's rule :math:`D = 2\sqrt{K}` on the axes
        changed unless it was given explicitly (:meth:`set_damping`).

        Raises:
            TaskDefinitionError: Negative, not finite, or of another shape.
        """
        K = updated_gain("stiffness", self._gains.stiffness, stiffness)
        D = 2.0 * np.sqrt(K) if self.damping_follows_stiffness else self._gains.damping
        self._gains = Gains(K, D, size=self.dim)

    def set_damping(self, damping: Any) -> None:
        """Set :math:`D` (scalar or ``(3,)`` translational, or ``(dim,)``) [N·s/m, N·m·s/rad]; it stays fixed.

        Raises:
            TaskDefinitionError: Negative, not finite, or of another shape.
        """
        D = updated_gain("damping", self._gains.damping, damping)
        self.damping_follows_stiffness = False
        self._gains = Gains(self._gains.stiffness, D, size=self.dim)

    def compute_residual(self, state: RobotState, t: float) -> Residual:
        r"""Return :math:`(J, J M^{-1}(J^T F - K_q\\dot q), \\Lambda)`."""
        ee = state.frame(self.frame_id)
        e, ed, _ = self.errors(ee, t)
        F = self.gains.stiffness * e + self.gains.damping * ed
        self.wrench = F
        J = self.jacobian(ee)
        b, Lambda = impedance_terms(J, state.M_inv, F, self.joint_damping, state.v)
        return Residual(J, b, Lambda)

    def compiled_spec(self) -> TaskSpec:
        """An impedance task on the frame's first ``dim`` rows (:mod:`wbc.spec`)."""
        return TaskSpec(IMPEDANCE, self.frame_id, 0, self.dim)

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write target, gains and joint damping into ``out`` (:mod:`wbc.spec`)."""
        self.pose_inputs(t, rotation, out)  # type: ignore[arg-type]
        k = self.dim
        out[CARTESIAN_STIFFNESS : CARTESIAN_STIFFNESS + k] = self.gains.stiffness
        out[CARTESIAN_DAMPING : CARTESIAN_DAMPING + k] = self.gains.damping
        out[CARTESIAN_FIXED:] = self.joint_damping

    def __repr__(self) -> str:
        return (
            f"ImpedanceTask(frame={self.frame_name!r}, stiffness={self.gains.stiffness.tolist()}, "
            f"damping={self.gains.damping.tolist()}, weight={self.weight:g}, priority={self.priority})"
        )

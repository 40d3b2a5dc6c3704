"""A posture, fixed or floating base: the joints (and on a floating base optionally the base) toward a configuration."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc._validation import vector
from wbc.exceptions import TaskDefinitionError
from wbc.kernels.task_terms import joint_torque_terms
from wbc.objective import Residual
from wbc.spec import (
    JOINT,
    JOINT_GAINS,
    JOINT_SPRING,
    POSTURE,
    POSTURE_GAINS,
    WEIGHT,
    WHOLE_POSTURE,
    TaskSpec,
    posture_params,
)
from wbc.tasks.acceleration_gains import AccelerationGains
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from wbc.floating_state import FloatingState
    from wbc.robot import Robot
    from wbc.state import RobotState


class PostureTask(AccelerationGains, Task):
    r"""A posture, on a fixed or a floating base.

    On a **fixed base**, a joint-space spring-damper toward a posture, as a torque in the M⁻¹ metric:

    .. math::

        \tau_0 &= K_q (q_d - q) - D_q \dot q \quad [N·m] \\
        r &= \ddot q - M^{-1}\tau_0, \qquad W = M

    so the cost is :math:`\tfrac{w}{2} (\tau - h - \tau_0)^T M^{-1} (\tau - h - \tau_0)`.
    One level below a Cartesian task it contributes the dynamically consistent
    null-space torque :math:`N^T \tau_0` of Khatib's law.

    On a **floating base** (the contact QP, :mod:`wbc.floating_state`), an
    acceleration on the actuated joints, or with ``base`` on the whole tangent
    space (the base's pose too, Pinocchio's difference on SE(3)):

    .. math:: r = \ddot q_{rows} - \big(k_p (q_d \ominus q) - k_d \nu\big)_{rows}, \qquad W = I

    with :math:`k_p` in 1/s² and :math:`k_d` in 1/s, the gains of every
    acceleration task (:mod:`wbc.tasks.acceleration_gains`, docs/gains.md).

    The two kinds of robot take their gains under two names, for their two units: a fixed base's
    ``stiffness``/``damping`` [N·m/rad, N·m·s/rad], a floating base's ``kp``/``kd`` [1/s², 1/s].
    ``kp`` on a fixed base is an error; ``stiffness`` on a floating base is its deprecated older name
    (a :class:`DeprecationWarning`, the same number taken as ``kp``).

    Args:
        robot: The robot.
        target: Posture :math:`q_d`, shape ``(n_q,)`` [rad]; default ``robot.home`` (a floating robot's
            standing pose).
        stiffness: A fixed base's :math:`K_q`, scalar or ``(n_v,)`` [N·m/rad]; default 10.
        damping: A fixed base's :math:`D_q`, scalar or ``(n_v,)`` [N·m·s/rad]; default the robot's
            ``joint_damping``.
        base: On a floating base, whether the rows cover the base too; ``False`` on a fixed base.
        kp: A floating base's :math:`k_p`, scalar or one per row (``(n_a,)``, or ``(n_v,)`` with ``base``)
            [1/s²]; default 10.
        kd: A floating base's :math:`k_d`, likewise [1/s]; default :math:`2\sqrt{k_p}` (critical).

    Raises:
        TaskDefinitionError: A gain negative, of the wrong shape or under the other kind of robot's name
            (``kp``/``kd`` on a fixed base), a gain under both of its names, a target of the wrong shape,
            or ``base`` on a fixed base.
    """

    def __init__(
        self,
        robot: Robot,
        target: Any = None,
        stiffness: Any = None,
        damping: Any = None,
        base: bool = False,
        *,
        kp: Any = None,
        kd: Any = None,
    ) -> None:
        super().__init__()
        if base and not robot.floating:
            msg = "base=True needs a floating-base robot (a fixed base has no base rows)"
            raise TaskDefinitionError(msg)
        self.floating = robot.floating
        self.model = robot.pin_model
        self.nv = robot.nv
        self.nq = robot.nq
        self.base = bool(base)
        #: The first velocity row the task covers (6 on a floating base without ``base``).
        self.first = 6 if robot.floating and not self.base else 0
        self.rows = robot.nv - self.first
        self.target = vector("target", robot.home if target is None else target, robot.nq)
        if self.floating:
            self.init_gains(kp, kd, 10.0, size=self.rows, stiffness=stiffness, damping=damping)
        else:
            if kp is not None or kd is not None:
                raise TaskDefinitionError(self.spring_message("kp/kd"))
            self.init_spring_gains(10.0 if stiffness is None else stiffness,
                                   robot.joint_damping if damping is None else damping, self.rows)
        self._identity = np.eye(robot.nv)
        self._A: np.ndarray | None = None

    def gain_owner(self) -> str:
        """``PostureTask on a fixed base`` or ``... on a floating base``: the gains' two kinds in messages."""
        return f"{type(self).__name__} on a {'floating' if self.floating else 'fixed'} base"

    def set_target(self, target: Any) -> None:
        """Set the posture :math:`q_d`, shape ``(n_q,)`` [rad].

        Raises:
            TaskDefinitionError: Wrong shape, NaN or inf.
        """
        self.target = vector("target", target, self.nq)

    def set_target_from_state(self, state: RobotState) -> None:
        """Hold the current posture."""
        self.set_target(state.q)

    def torque(self, state: RobotState) -> np.ndarray:
        r"""Return :math:`\tau_0 = K_q (q_d - q) - D_q \dot q` [N·m] (a fixed base)."""
        return self._kp * (self.target - state.q) - self._kd * state.v

    def compute_residual(self, state: RobotState, t: float) -> Residual:
        r"""Return :math:`(I, M^{-1}\tau_0, M)` on a fixed base; the rows on the contact QP's variables on a floating one."""
        if self.floating:
            return self._floating_residual(state)  # type: ignore[arg-type]
        # One compiled call for tau0 (reference: torque()), M^-1 tau0 and -tau0.
        neg_tau0, b = joint_torque_terms(self._kp, self.target, state.q, self._kd, state.v, state.M_inv)
        return Residual(self._identity, b, state.M, full_rank=True, unweighted=(state.M, neg_tau0))

    def _floating_residual(self, state: FloatingState) -> Residual:
        """The rows on the contact QP's variables ``x = (q̈, f)``: ``q̈[first:] = K (q_d ⊖ q) - D ν``."""
        error = pin.difference(self.model, state.q, self.target)[self.first :]
        b = self._kp * error - self._kd * state.v[self.first :]
        if self._A is None or self._A.shape[1] != state.nx:
            A = np.zeros((state.nv - self.first, state.nx))
            A[:, self.first : state.nv] = np.eye(state.nv - self.first)
            self._A = A
        return Residual(self._A, b)

    def compiled_spec(self) -> TaskSpec:
        """A joint task with a spring (fixed base), or a posture of the joints or the whole configuration (:mod:`wbc.spec`)."""
        if not self.floating:
            return TaskSpec(JOINT, -1, 0, self.nv)
        return TaskSpec(WHOLE_POSTURE if self.base else POSTURE, -1, 0, self.rows, posture_params(self.rows, self.nq))

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write weight, the gains and the target into ``out`` (:mod:`wbc.spec`: ``JOINT`` or ``POSTURE_*``)."""
        out[WEIGHT] = self.weight
        if self.floating:
            rows = self.rows
            out[POSTURE_GAINS : POSTURE_GAINS + rows] = self._kp
            out[POSTURE_GAINS + rows : POSTURE_GAINS + 2 * rows] = self._kd
            out[POSTURE_GAINS + 2 * rows : POSTURE_GAINS + 2 * rows + self.nq] = self.target
            return
        n = self.nv
        out[JOINT_SPRING] = 1.0
        out[JOINT_GAINS : JOINT_GAINS + n] = self._kp
        out[JOINT_GAINS + n : JOINT_GAINS + 2 * n] = self.target
        out[JOINT_GAINS + 2 * n :] = self._kd

    def __repr__(self) -> str:
        p, d = ("kp", "kd") if self.floating else ("stiffness", "damping")
        return (
            f"{type(self).__name__}({p}={self._kp.tolist()}, {d}={self._kd.tolist()}, "
            f"weight={self.weight:g}, priority={self.priority})"
        )

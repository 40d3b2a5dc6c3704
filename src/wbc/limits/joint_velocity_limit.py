"""Joint velocity limits, as acceleration bounds over one control period."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import nonnegative_vector, positive_vector
from wbc.kernels.limits import rate_aware_velocity_bounds
from wbc.limits.limit import JERK_SHARE, RateAwareLimit, reachable_accelerations, require_fixed_base
from wbc.objective import Inequality
from wbc.spec import VELOCITY, LimitSpec, limit_params

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.state import RobotState


class JointVelocityLimit(RateAwareLimit):
    r"""Keep :math:`|\dot q + \Delta t\,\ddot q| \le \dot q_{max}` at the next step.

    .. math:: \frac{-\dot q_{max} - \dot q}{\Delta t} \le \ddot q \le \frac{\dot q_{max} - \dot q}{\Delta t}

    A joint already faster than its limit (a push, a start outside the limits)
    would need the whole excess removed in one period, an acceleration no
    motor has: the QP would go infeasible. There the bound asks for the
    deceleration :math:`\ddot q_{dec}` instead, so the joint comes back
    within its limit over a few periods,

    .. math:: \ddot q \le \max\!\left(\frac{\dot q_{max} - \dot q}{\Delta t},\; -\ddot q_{dec}\right)
        \quad (\dot q > \dot q_{max}),

    and the mirror image below :math:`-\dot q_{max}`.

    With a torque-rate limit :math:`r` the acceleration cannot drop to zero
    at once either: it falls at most at the jerk
    :math:`j_i = \kappa\, r_i\, (M^{-1})_{ii}` [rad/s³] (the joint's own
    torque acting through its inverse inertia, :math:`\kappa` =
    :data:`JERK_SHARE` of it, the rest left to the coupling). The bound then
    also keeps the velocity the joint reaches while its acceleration ramps
    down within the limit,

    .. math:: \dot q + \Delta t\,\ddot q + \frac{\ddot q^2}{2 j} \le \dot q_{max}
        \iff \ddot q \le j\left(\sqrt{\Delta t^2 + 2(\dot q_{max} - \dot q)/j} - \Delta t\right),

    which meets the one-period bound at :math:`\dot q = \dot q_{max}`;
    without it the QP reaches the limit at full acceleration and finds no
    torque within the rate band that stops there. Once the controller has
    reported a command (:meth:`commanded`), no bound asks for more than the
    band reaches (:func:`~wbc.limits.limit.reachable_accelerations`): a joint
    past its limit decelerates as fast as the torque rate allows.

    Args:
        robot: The robot.
        v_max: Limits, scalar or ``(n_v,)`` [rad/s]; default the robot's.
        deceleration: :math:`\ddot q_{dec}`, scalar or ``(n_v,)`` [rad/s²];
            default the robot's ``acceleration_limits``.
        torque_rate: The torque-rate limit :math:`r` the controller runs
            with, scalar or ``(n_v,)`` [N·m/s]; ``None`` for none.
    """

    def __init__(
        self, robot: Robot, v_max: Any = None, deceleration: Any = None, torque_rate: Any = None
    ) -> None:
        require_fixed_base(robot, "JointVelocityLimit")
        self.v_max = nonnegative_vector("v_max", robot.limits.v_max if v_max is None else v_max, robot.nv)
        self.deceleration = positive_vector(
            "deceleration", robot.acceleration_limits if deceleration is None else deceleration, robot.nv
        )
        self.torque_rate = None if torque_rate is None else positive_vector("torque_rate", torque_rate, robot.nv)
        self.previous = None

    def bounds(
        self, v: np.ndarray, dt: float, M_inv: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        r"""Return ``(lb, ub)`` on :math:`\ddot q` [rad/s²]; ``M_inv`` enables the jerk-aware form."""
        if self.torque_rate is not None and M_inv is not None:
            jerk = JERK_SHARE * self.torque_rate * np.diag(M_inv)
            # Within the limit: the largest a whose ramp-down still stays below v_max.
            room_up = np.maximum(self.v_max - v, 0.0)
            room_down = np.maximum(self.v_max + v, 0.0)
            ub = jerk * (np.sqrt(dt * dt + 2.0 * room_up / jerk) - dt)
            lb = -jerk * (np.sqrt(dt * dt + 2.0 * room_down / jerk) - dt)
            ub = np.where(v > self.v_max, (self.v_max - v) / dt, ub)
            lb = np.where(v < -self.v_max, (-self.v_max - v) / dt, lb)
        else:
            lb = (-self.v_max - v) / dt
            ub = (self.v_max - v) / dt
        if (np.abs(v) > self.v_max).any():
            ub = np.maximum(ub, np.where(v > self.v_max, -self.deceleration, ub))
            lb = np.minimum(lb, np.where(v < -self.v_max, self.deceleration, lb))
        return lb, ub

    def compute_qp_inequalities(self, state: RobotState, dt: float) -> Inequality:
        r"""Return the bounds on :math:`\ddot q` [rad/s²] (compiled; :meth:`reference_inequalities` in numpy)."""
        if self.torque_rate is None:
            lb, ub = self.bounds(state.v, dt)
            return Inequality(lb=lb, ub=ub)
        M_inv = state.M_inv if state.M_inv is not None else np.linalg.inv(state.M)
        has_previous = self.previous is not None
        lb, ub = rate_aware_velocity_bounds(
            state.v, M_inv, state.h, self.previous if has_previous else state.h, self.v_max,
            self.deceleration, self.torque_rate, dt, JERK_SHARE, has_previous,
        )
        return Inequality(lb=lb, ub=ub)

    def compiled_spec(self) -> LimitSpec:
        """Bounds only (:mod:`wbc.spec`)."""
        return LimitSpec(VELOCITY, 0, limit_params(VELOCITY, self.v_max.shape[0]))

    def compiled_inputs(self, out: np.ndarray) -> None:
        """Write ``v_max``, the deceleration and the torque rate into ``out`` (:mod:`wbc.spec`)."""
        n = self.v_max.shape[0]
        out[:n] = self.v_max
        out[n : 2 * n] = self.deceleration
        out[3 * n] = 0.0 if self.torque_rate is None else 1.0
        if self.torque_rate is not None:
            out[2 * n : 3 * n] = self.torque_rate

    def reference_inequalities(self, state: RobotState, dt: float) -> Inequality:
        r""":meth:`compute_qp_inequalities` in numpy: the reference of the compiled kernel."""
        M_inv = state.M_inv
        if M_inv is None and self.torque_rate is not None:
            M_inv = np.linalg.inv(state.M)
        lb, ub = self.bounds(state.v, dt, M_inv)
        if self.previous is not None and M_inv is not None and self.torque_rate is not None:
            low, high = reachable_accelerations(M_inv, state.h, self.previous, self.torque_rate, dt)
            ub, lb = np.maximum(ub, low), np.minimum(lb, high)
        return Inequality(lb=lb, ub=ub)

    def __repr__(self) -> str:
        return f"JointVelocityLimit(v_max={self.v_max.tolist()})"

r"""Joint position limits as viable acceleration bounds (Del Prete, 2018).

A naive bound, :math:`q + \Delta t\,\dot q + \tfrac12\Delta t^2\ddot q \le q_{max}`,
looks one step ahead only: a joint approaching its limit fast gets a bound it
cannot meet with bounded acceleration, and the QP goes infeasible. Following
A. Del Prete, "Joint Position and Velocity Bounds in Discrete-Time
Acceleration/Torque Control of Robot Manipulators", IEEE Robotics and
Automation Letters 3(1), 2018, the bound also requires the next state to be
*viable*: from it the joint can still stop before the limit with the
deceleration :math:`\ddot q_{max}`,

.. math::

    \dot q_{k+1} \le \sqrt{2\,\ddot q_{max}\,(q_{max} - q_{k+1})},

which with :math:`\dot q_{k+1} = \dot q + \Delta t\,\ddot q` and
:math:`q_{k+1} = q + \Delta t\,\dot q + \tfrac12\Delta t^2\ddot q` is a
quadratic inequality in :math:`\ddot q`. Its root is the upper bound; the
lower bound is its mirror image.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import positive_vector, scalar
from wbc.exceptions import TaskDefinitionError
from wbc.kernels.limits import rate_aware_position_bounds, viable_bounds
from wbc.limits.limit import JERK_SHARE, RateAwareLimit, reachable_accelerations, require_fixed_base
from wbc.objective import Inequality
from wbc.spec import POSITION, LimitSpec, limit_params

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.state import RobotState

def viable_upper_bound(
    q: np.ndarray, v: np.ndarray, q_max: np.ndarray, a_max: np.ndarray, dt: float
) -> np.ndarray:
    r"""Largest :math:`\ddot q` keeping position and viability at the upper limit [rad/s²].

    Returns the minimum of the one-step position bound and the viability bound.
    The viability bound is the larger root of the quadratic when the joint is
    still moving toward the limit after the step, and never less than the
    acceleration :math:`-\dot q/\Delta t` that stops it in one step. Where the
    result is below :math:`-\ddot q_{max}` the state can no longer stop in time
    with the assumed deceleration (see :meth:`JointPositionLimit.bounds`).
    """
    gap = q_max - q
    dt2 = dt * dt
    position = (2.0 / dt2) * (gap - dt * v)
    disc = a_max * (a_max * dt2 * dt2 - (4.0 * dt2 * dt) * v + (8.0 * dt2) * gap)
    stop = -v / dt  # the acceleration that stops the joint in one step
    root = (np.sqrt(np.maximum(disc, 0.0)) * (0.5 / dt2) - 0.5 * a_max) + stop
    # The viability inequality binds only if the joint still moves toward the
    # limit after the step (v_next > 0, i.e. a > stop); any a <= stop is viable.
    viability = np.maximum(np.where(disc >= 0.0, root, -np.inf), stop)
    return np.minimum(position, viability)


def recovery_bounds(
    q: np.ndarray, v: np.ndarray, q_lower: np.ndarray, q_upper: np.ndarray, a_max: np.ndarray,
    lb: np.ndarray, ub: np.ndarray, dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    r"""Bounds for joints that cannot stop in time (a bound beyond :math:`\pm\ddot q_{max}`) or are past their range [rad/s²].

    The side the joint is past is the one in trouble; within the range, the
    side asking for the larger acceleration (the upper side if
    :math:`lb + ub \le 0`). For the upper side, with the return
    speed :math:`v_r = \sqrt{\ddot q_{max}\,\max(q - q_{max}, 0)}` [rad/s]
    (zero within the range, so it vanishes as the joint comes back),

    .. math:: ub' = \mathrm{clip}\!\left(\frac{-v_r - \dot q}{\Delta t},\; -\ddot q_{max},\; \ddot q_{max}\right),
        \qquad lb' = \min(lb, ub'):

    full braking while the joint moves outward or returns slower than
    :math:`v_r`; once it returns faster, it may brake its return (down to
    :math:`v_r`, at most :math:`\ddot q_{max}`), which keeps it compatible
    with the velocity limit's recovery. The lower side is the mirror image.
    """
    # Past an end (even by round-off) that end is the one to recover from.
    upper_side = (q > q_upper) | ((q >= q_lower) & (lb + ub <= 0.0))
    over = np.sqrt(a_max * np.maximum(q - q_upper, 0.0))
    under = np.sqrt(a_max * np.maximum(q_lower - q, 0.0))
    ub_up = np.clip((-over - v) / dt, -a_max, a_max)
    lb_lo = np.clip((under - v) / dt, -a_max, a_max)
    new_ub = np.where(upper_side, ub_up, np.maximum(ub, lb_lo))
    new_lb = np.where(upper_side, np.minimum(lb, ub_up), lb_lo)
    return new_lb, new_ub


class JointPositionLimit(RateAwareLimit):
    r"""Keep every joint in its range with viable acceleration bounds.

    Bounds (Del Prete, 2018; see the module docstring): the one-step position
    bound and the viability bound, whichever is tighter. :math:`\ddot q_{max}`
    is the deceleration the joint is assumed to have for stopping; it is not
    imposed as an acceleration cap far from the limits.
    Where the state is no longer viable (a bound asks for more than
    :math:`\ddot q_{max}`, or the bounds cross: it cannot stop in time) or the
    joint is past its range (it started there, or a push carried it), the side that asks
    for more is replaced by :func:`recovery_bounds`: brake at
    :math:`\ddot q_{max}` and come back into the range, an interval rather
    than a point, so it stays compatible with the velocity limits and the
    QP feasible as long as the torques allow.

    Args:
        robot: The robot.
        a_max: Deceleration capacity per joint, scalar or ``(n_v,)`` [rad/s²];
            default the robot's ``acceleration_limits``.
        margin: Distance kept from each end of the range [rad].
        torque_rate: The torque-rate limit the controller runs with, scalar or
            ``(n_v,)`` [N·m/s], or ``None``. With it, once a command was
            reported (:meth:`commanded`), no bound asks for more than the
            rate band reaches (:func:`~wbc.limits.limit.reachable_accelerations`),
            so a joint in trouble brakes as hard as the torque rate allows
            instead of making the QP infeasible; and the bounds are taken at
            :math:`q + \dot q\,T` with :math:`T = 2\ddot q_{max}/j` the time
            the torque ramp needs to swing the acceleration from
            :math:`+\ddot q_{max}` to :math:`-\ddot q_{max}` (:math:`j` as in
            :class:`~wbc.limits.JointVelocityLimit`), the way the joint
            travels before the braking the viability bound assumes is there.
    """

    def __init__(
        self, robot: Robot, a_max: Any = None, margin: float = 0.0, torque_rate: Any = None
    ) -> None:
        require_fixed_base(robot, "JointPositionLimit")
        # A zero deceleration could never stop a joint: every bound would pin it.
        self.a_max = positive_vector("a_max", robot.acceleration_limits if a_max is None else a_max, robot.nv)
        half = 0.5 * float(np.min(robot.limits.q_upper - robot.limits.q_lower))
        margin = scalar("margin", margin, minimum=0.0)
        if margin >= half:
            msg = f"margin must be below half the narrowest joint range ({half:.4g} rad), got {margin:g} rad"
            raise TaskDefinitionError(msg)
        self.q_lower = robot.limits.q_lower + margin
        self.q_upper = robot.limits.q_upper - margin
        self.torque_rate = None if torque_rate is None else positive_vector("torque_rate", torque_rate, robot.nv)
        self.previous = None

    def bounds(self, q: np.ndarray, v: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Return ``(lb, ub)`` on :math:`\\ddot q` [rad/s²] (compiled kernel)."""
        return viable_bounds(q, v, self.q_lower, self.q_upper, self.a_max, dt)

    def reference_bounds(self, q: np.ndarray, v: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Return :meth:`bounds` computed with numpy from :func:`viable_upper_bound` (the reference)."""
        ub = viable_upper_bound(q, v, self.q_upper, self.a_max, dt)
        lb = -viable_upper_bound(-q, -v, -self.q_lower, self.a_max, dt)
        a = self.a_max
        crossed = (lb > ub) | (ub < -a) | (lb > a) | (q > self.q_upper) | (q < self.q_lower)
        if crossed.any():
            recovery = recovery_bounds(q, v, self.q_lower, self.q_upper, self.a_max, lb, ub, dt)
            lb, ub = np.where(crossed, recovery, (lb, ub))
        return lb, ub

    def compute_qp_inequalities(self, state: RobotState, dt: float) -> Inequality:
        """Return the bounds on :math:`\\ddot q` (compiled kernels; :meth:`reference_inequalities` in numpy)."""
        if self.torque_rate is None:
            lb, ub = self.bounds(state.q, state.v, dt)
            return Inequality(lb=lb, ub=ub)
        M_inv = state.M_inv if state.M_inv is not None else np.linalg.inv(state.M)
        has_previous = self.previous is not None
        lb, ub = rate_aware_position_bounds(
            state.q, state.v, M_inv, state.h, self.previous if has_previous else state.h,
            self.q_lower, self.q_upper, self.a_max, self.torque_rate, dt, JERK_SHARE, has_previous,
        )
        return Inequality(lb=lb, ub=ub)

    def compiled_spec(self) -> LimitSpec:
        """Bounds only (:mod:`wbc.spec`)."""
        return LimitSpec(POSITION, 0, limit_params(POSITION, self.a_max.shape[0]))

    def compiled_inputs(self, out: np.ndarray) -> None:
        """Write the range, ``a_max`` and the torque rate into ``out`` (:mod:`wbc.spec`)."""
        n = self.a_max.shape[0]
        out[:n] = self.q_lower
        out[n : 2 * n] = self.q_upper
        out[2 * n : 3 * n] = self.a_max
        out[4 * n] = 0.0 if self.torque_rate is None else 1.0
        if self.torque_rate is not None:
            out[3 * n : 4 * n] = self.torque_rate

    def reference_inequalities(self, state: RobotState, dt: float) -> Inequality:
        """:meth:`compute_qp_inequalities` in numpy: the reference of the compiled kernels."""
        if self.torque_rate is None:
            lb, ub = self.reference_bounds(state.q, state.v, dt)
            return Inequality(lb=lb, ub=ub)
        M_inv = state.M_inv if state.M_inv is not None else np.linalg.inv(state.M)
        # The deceleration is not there at once: the torque ramps to it at the rate
        # limit. Count the way travelled meanwhile (at most the time to swing the
        # acceleration from +a_max to -a_max) as already gone.
        jerk = JERK_SHARE * self.torque_rate * np.diag(M_inv)
        ramp = 2.0 * self.a_max / jerk
        lb, ub = self.reference_bounds(state.q + state.v * ramp, state.v, dt)
        if self.previous is not None:
            low, high = reachable_accelerations(M_inv, state.h, self.previous, self.torque_rate, dt)
            ub, lb = np.maximum(ub, low), np.minimum(lb, high)
        return Inequality(lb=lb, ub=ub)

"""The limits' acceleration bounds and torque rows as compiled kernels (numba).

Joint position (viability), joint velocity and torque (box and rate band) limits;
each kernel names its numpy reference in :mod:`wbc.limits`, compared in
``tests/test_kernels.py``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def viable_bounds(
    q: np.ndarray, v: np.ndarray, q_lower: np.ndarray, q_upper: np.ndarray, a_max: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Acceleration bounds of :class:`wbc.limits.JointPositionLimit`.

    Reference: :func:`wbc.limits.joint_position_limit.viable_upper_bound`
    applied to both sides, and :func:`~wbc.limits.joint_position_limit.recovery_bounds`
    where they cross.
    """
    n = q.shape[0]
    lb = np.empty(n)
    ub = np.empty(n)
    viable_bounds_into(q, v, q_lower, q_upper, a_max, dt, lb, ub)
    return lb, ub


@njit(cache=True)
def viable_bounds_into(
    q: np.ndarray, v: np.ndarray, q_lower: np.ndarray, q_upper: np.ndarray, a_max: np.ndarray, dt: float,
    lb: np.ndarray, ub: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`viable_bounds` into given buffers."""
    n = q.shape[0]
    dt2 = dt * dt
    for i in range(n):
        a = a_max[i]
        upper = 0.0
        for side in range(2):
            if side == 0:
                gap, vel = q_upper[i] - q[i], v[i]
            else:
                gap, vel = q[i] - q_lower[i], -v[i]
            position = (2.0 / dt2) * (gap - dt * vel)
            disc = a * (a * dt2 * dt2 - 4.0 * dt2 * dt * vel + 8.0 * dt2 * gap)
            stop = -vel / dt
            viability = stop
            if disc >= 0.0:
                root = math.sqrt(disc) * (0.5 / dt2) - 0.5 * a + stop
                viability = max(root, stop)
            if side == 0:
                upper = min(position, viability)
            else:
                lb[i] = -min(position, viability)
        ub[i] = upper
        if lb[i] > ub[i] or ub[i] < -a or lb[i] > a or q[i] > q_upper[i] or q[i] < q_lower[i]:
            # recovery_bounds: brake and come back, on the side the joint is past,
            # else on the side that asks for more.
            if q[i] > q_upper[i] or (not q[i] < q_lower[i] and lb[i] + ub[i] <= 0.0):
                over = math.sqrt(a * max(q[i] - q_upper[i], 0.0))
                bound = min(max((-over - v[i]) / dt, -a), a)
                ub[i] = bound
                lb[i] = min(lb[i], bound)
            else:
                under = math.sqrt(a * max(q_lower[i] - q[i], 0.0))
                bound = min(max((under - v[i]) / dt, -a), a)
                lb[i] = bound
                ub[i] = max(ub[i], bound)


@njit(cache=True)
def _within_reach(
    lb: np.ndarray, ub: np.ndarray, M_inv: np.ndarray, h: np.ndarray, previous: np.ndarray,
    rate: np.ndarray, dt: float, share: float,
) -> None:  # pragma: no cover - compiled
    """Loosen ``(lb, ub)`` in place so that neither asks for more than the rate band reaches.

    Reference: :func:`wbc.limits.limit.reachable_accelerations`.
    """
    n = h.shape[0]
    for i in range(n):
        a0 = 0.0
        for j in range(n):
            a0 += M_inv[i, j] * (previous[j] - h[j])
        reach = share * rate[i] * dt * M_inv[i, i]
        ub[i] = max(ub[i], a0 - reach)
        lb[i] = min(lb[i], a0 + reach)


@njit(cache=True)
def rate_aware_position_bounds(
    q: np.ndarray, v: np.ndarray, M_inv: np.ndarray, h: np.ndarray, previous: np.ndarray,
    q_lower: np.ndarray, q_upper: np.ndarray, a_max: np.ndarray, rate: np.ndarray, dt: float,
    share: float, has_previous: bool,
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Bounds of :class:`wbc.limits.JointPositionLimit` with a torque rate.

    Reference: :meth:`wbc.limits.JointPositionLimit.reference_inequalities`.
    """
    n = q.shape[0]
    lb = np.empty(n)
    ub = np.empty(n)
    rate_aware_position_bounds_into(
        q, v, M_inv, h, previous, q_lower, q_upper, a_max, rate, dt, share, has_previous, np.empty(n), lb, ub
    )
    return lb, ub


@njit(cache=True)
def rate_aware_position_bounds_into(
    q: np.ndarray, v: np.ndarray, M_inv: np.ndarray, h: np.ndarray, previous: np.ndarray,
    q_lower: np.ndarray, q_upper: np.ndarray, a_max: np.ndarray, rate: np.ndarray, dt: float,
    share: float, has_previous: bool, q_ramp: np.ndarray, lb: np.ndarray, ub: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`rate_aware_position_bounds` into given buffers (``q_ramp``: work)."""
    for i in range(q.shape[0]):
        jerk = share * rate[i] * M_inv[i, i]
        q_ramp[i] = q[i] + v[i] * (2.0 * a_max[i] / jerk)
    viable_bounds_into(q_ramp, v, q_lower, q_upper, a_max, dt, lb, ub)
    if has_previous:
        _within_reach(lb, ub, M_inv, h, previous, rate, dt, share)


@njit(cache=True)
def rate_aware_velocity_bounds(
    v: np.ndarray, M_inv: np.ndarray, h: np.ndarray, previous: np.ndarray, v_max: np.ndarray,
    deceleration: np.ndarray, rate: np.ndarray, dt: float, share: float, has_previous: bool,
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Bounds of :class:`wbc.limits.JointVelocityLimit` with a torque rate.

    Reference: :meth:`wbc.limits.JointVelocityLimit.reference_inequalities`.
    """
    n = v.shape[0]
    lb = np.empty(n)
    ub = np.empty(n)
    rate_aware_velocity_bounds_into(v, M_inv, h, previous, v_max, deceleration, rate, dt, share, has_previous, lb, ub)
    return lb, ub


@njit(cache=True)
def rate_aware_velocity_bounds_into(
    v: np.ndarray, M_inv: np.ndarray, h: np.ndarray, previous: np.ndarray, v_max: np.ndarray,
    deceleration: np.ndarray, rate: np.ndarray, dt: float, share: float, has_previous: bool,
    lb: np.ndarray, ub: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`rate_aware_velocity_bounds` into given buffers."""
    for i in range(v.shape[0]):
        jerk = share * rate[i] * M_inv[i, i]
        if v[i] > v_max[i]:
            ub[i] = max((v_max[i] - v[i]) / dt, -deceleration[i])
        else:
            ub[i] = jerk * (math.sqrt(dt * dt + 2.0 * (v_max[i] - v[i]) / jerk) - dt)
        if v[i] < -v_max[i]:
            lb[i] = min((-v_max[i] - v[i]) / dt, deceleration[i])
        else:
            lb[i] = -jerk * (math.sqrt(dt * dt + 2.0 * (v_max[i] + v[i]) / jerk) - dt)
    if has_previous:
        _within_reach(lb, ub, M_inv, h, previous, rate, dt, share)


@njit(cache=True)
def _band_at(
    i: int, tau_max: np.ndarray, previous: np.ndarray, rate: np.ndarray, dt: float, banded: bool
) -> tuple[float, float]:  # pragma: no cover - compiled
    """Joint ``i``'s admissible torques: the box, and if ``banded`` also ``previous +- rate dt``.

    Reference: :meth:`wbc.limits.TorqueLimit.band`.
    """
    low = -tau_max[i]
    high = tau_max[i]
    if banded:
        low = max(low, previous[i] - rate[i] * dt)
        high = min(high, previous[i] + rate[i] * dt)
    return low, high


@njit(cache=True)
def torque_rows(
    tau_max: np.ndarray, h: np.ndarray, previous: np.ndarray, rate: np.ndarray, dt: float, banded: bool
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """``(lower, upper)`` of :class:`wbc.limits.TorqueLimit`'s rows on ``M qdd``: the band minus ``h``.

    Reference: :meth:`wbc.limits.TorqueLimit.reference_inequalities`. Computed by :func:`torque_rows_into`.
    """
    n = tau_max.shape[0]
    lower = np.empty(n)
    upper = np.empty(n)
    torque_rows_into(tau_max, h, previous, rate, dt, banded, lower, upper)
    return lower, upper


@njit(cache=True)
def torque_rows_into(
    tau_max: np.ndarray, h: np.ndarray, previous: np.ndarray, rate: np.ndarray, dt: float, banded: bool,
    lower: np.ndarray, upper: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`torque_rows` into ``lower`` and ``upper``: no allocation."""
    for i in range(tau_max.shape[0]):
        low, high = _band_at(i, tau_max, previous, rate, dt, banded)
        lower[i] = low - h[i]
        upper[i] = high - h[i]


@njit(cache=True)
def clip_to_band(
    tau: np.ndarray, tau_max: np.ndarray, previous: np.ndarray, rate: np.ndarray, dt: float, banded: bool
) -> np.ndarray:  # pragma: no cover - compiled
    """``tau`` clipped to the box and, if ``banded``, to ``previous +- rate dt``.

    Reference: :meth:`wbc.limits.TorqueLimit.band` with ``np.minimum(np.maximum(tau, low), high)``.
    Computed by :func:`clip_to_band_in_place` on a copy.
    """
    out = tau.copy()
    clip_to_band_in_place(out, tau_max, previous, rate, dt, banded)
    return out


@njit(cache=True)
def clip_to_band_in_place(
    tau: np.ndarray, tau_max: np.ndarray, previous: np.ndarray, rate: np.ndarray, dt: float, banded: bool
) -> None:  # pragma: no cover - compiled
    """:func:`clip_to_band` in place (``previous`` may be ``tau``: each joint's band is taken before it is clipped).

    NaN stays NaN, as through ``np.maximum`` and ``np.minimum``.
    """
    for i in range(tau.shape[0]):
        low, high = _band_at(i, tau_max, previous, rate, dt, banded)
        t = tau[i]
        if t < low:  # noqa: PLR1730 - compiled: the branch as written
            t = low
        if t > high:  # noqa: PLR1730 - compiled: the branch as written
            t = high
        tau[i] = t

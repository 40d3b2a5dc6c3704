"""The limits: viable joint-position bounds, velocity and torque rows, and a run that pushes them.

Viability (Del Prete 2018) is checked on the discrete double integrator the
bound is derived for, with exact constant-acceleration steps of dt:

    q+ = q + dt v + dt²/2 a,    v+ = v + dt a.

From a state that can still stop (v <= sqrt(2 a_max (q_max - q))), applying
a = ub(q, v) for one step and then braking at -a_max never passes q_max, and
a slightly larger a does (the bound is exact, not conservative).

What holds against the naive one-step bound 2 (q_max - q - dt v) / dt²: it
only looks one step ahead, so a joint that takes the largest acceleration it
allows (capped at the +-a_max the joint has) arrives at the limit too fast;
a few steps later the naive bound asks for less than -a_max (the QP would be
infeasible) and the joint crosses q_max anyway. Under the viable bound the
same greedy joint never sees a bound below -a_max and never crosses.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import strategies as S
from hypothesis import given, note, settings
from hypothesis import strategies as st

from wbc.limits import JointPositionLimit, JointVelocityLimit, TorqueLimit
from wbc.apps.scenario import Push, Scenario, run
from wbc.stacks import osc_controller
from wbc.trajectory import Fixed

DT = 1e-3  # the Panda's control period [s]

#: Position tolerance of the viability checks [rad]: round-off of sums of O(1) terms.
POSITION_TOL = 1e-9


def brake_peak(q, v, a_first, a_max, dt):
    """Apply ``a_first`` for one step, then -a_max until the joint turns back.

    Returns the largest position reached: the sampled positions and, within
    the step where the velocity changes sign, the parabola's apex (exact
    integration: the continuous motion between samples is that parabola).
    """
    q = q + dt * v + 0.5 * dt * dt * a_first
    v = v + dt * a_first
    peak = q
    for _ in range(100000):
        if v <= 0.0:
            return peak
        apex = q + v * v / (2.0 * a_max)  # reached within the next step if v - dt a_max <= 0
        q, v = q + dt * v - 0.5 * dt * dt * a_max, v - dt * a_max
        peak = max(peak, q, apex if v <= 0.0 else q)
    raise AssertionError("the joint never stopped")


def viable_velocity_range(q, q_lower, q_upper, a_max, v_max):
    """Velocities from which the joint can still stop inside its range with a_max."""
    up = np.minimum(v_max, np.sqrt(2.0 * a_max * np.maximum(q_upper - q, 0.0)))
    down = np.minimum(v_max, np.sqrt(2.0 * a_max * np.maximum(q - q_lower, 0.0)))
    return -down, up


def docstring_viable(q, v, a, q_max, a_max, dt):
    """The module docstring's conditions: q+ <= q_max and v+ <= sqrt(2 a_max (q_max - q+))."""
    q1 = q + dt * v + 0.5 * dt * dt * a
    v1 = v + dt * a
    return q1 <= q_max and v1 <= np.sqrt(2.0 * a_max * max(q_max - q1, 0.0))


def largest_docstring_viable(q, v, q_max, a_max, dt):
    """Largest a meeting :func:`docstring_viable`, by bisection (the set is an interval (-inf, a*])."""
    lo, hi = -a_max, 2.0 * (q_max - q - dt * v) / (dt * dt)  # lo is viable from a state that can stop
    assert docstring_viable(q, v, lo, q_max, a_max, dt), "bisection needs a viable lower end"
    if docstring_viable(q, v, hi, q_max, a_max, dt):
        return hi
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if docstring_viable(q, v, mid, q_max, a_max, dt) else (lo, mid)
    return lo


@settings(max_examples=50, deadline=None)
@given(q=S.joint_positions(), u=S.unit_arrays(S.NV, -1.0, 1.0), a_max=st.sampled_from([None, 2.0, 40.0]))
def test_viable_bound_stops_in_time_and_is_tight(robot, q, u, a_max):
    """u in [-1, 1] picks v as a fraction of the fastest velocity from which the joint can still stop.

    Tightness is checked where the joint keeps its direction over the step at
    a = ub; where it would reverse within the step see
    test_viable_bound_allows_reversing_within_the_step.
    """
    lim = robot.limits
    limit = JointPositionLimit(robot, a_max=a_max)
    a_max = limit.a_max
    low, high = viable_velocity_range(q, lim.q_lower, lim.q_upper, a_max, lim.v_max)
    v = np.where(u >= 0.0, u * high, -u * low)
    lb, ub = limit.bounds(q, v, DT)
    note(f"q={q!r}\nv={v!r}\nlb={lb}\nub={ub}")
    assert np.all(np.isfinite(lb)) and np.all(np.isfinite(ub))
    assert np.all(ub >= -a_max - 1e-9), f"a state that can stop got ub < -a_max: {ub} (a_max {a_max})"
    assert np.all(lb <= a_max + 1e-9), f"a state that can stop got lb > a_max: {lb}"
    for i in range(robot.nv):
        for side, qi, vi, bound, q_end in (
            ("upper", q[i], v[i], ub[i], lim.q_upper[i]),
            ("lower", -q[i], -v[i], -lb[i], -lim.q_lower[i]),  # mirrored: the lower end as an upper one
        ):
            where = f"joint {i}, {side} end: q={q[i]!r}, v={v[i]!r}, bound {bound:.6g} (mirrored for lower)"
            # Applying the bound, then braking, stays inside ...
            peak = brake_peak(qi, vi, bound, a_max[i], DT)
            assert peak <= q_end + POSITION_TOL, f"{where}: reaches {peak - q_end:.3e} rad past the end"
            # ... and a slightly larger acceleration would not (tight), unless
            # the joint reverses within the step (then only q+ <= q_end binds).
            more = bound + 1e-4 * max(1.0, abs(bound))
            reverses = vi + DT * more < 0.0 and qi + DT * vi + 0.5 * DT * DT * more <= q_end
            if not reverses:
                assert brake_peak(qi, vi, more, a_max[i], DT) > q_end, (
                    f"{where}: conservative, {more:.6g} still stops before the end"
                )


def test_viable_bound_allows_reversing_within_the_step(robot):
    """Docstring: the next state must satisfy q+ <= q_max and v+ <= sqrt(2 a_max (q_max - q+)).

    A joint a hair from its limit and slow enough (|v| < dt a_max) can turn
    back within one step; every a that does so with q+ <= q_max meets both
    conditions (v+ < 0), so the bound must allow it. Squaring the second
    condition (v+² <= 2 a_max (q_max - q+)) is only equivalent for v+ >= 0.
    """
    lim = robot.limits
    limit = JointPositionLimit(robot)
    a_max = limit.a_max
    gaps = []
    for d in (1e-7, 7e-7, 3e-6):
        for fraction in (0.9, 0.99, 1.0):
            q = lim.q_upper - d
            v = fraction * np.sqrt(2.0 * a_max * d)  # can still stop: viable
            ub = limit.bounds(q, v, DT)[1]
            for i in range(robot.nv):
                exact = largest_docstring_viable(q[i], v[i], lim.q_upper[i], a_max[i], DT)
                assert ub[i] <= exact + 1e-6 * max(1.0, abs(exact)), f"joint {i}: ub {ub[i]} is not viable"
                if ub[i] < exact - 1e-6 * max(1.0, abs(exact)):
                    gaps.append(f"d={d:g} rad, v={v[i]:.4g} rad/s, joint {i}: ub = {ub[i]:.4f}, "
                                f"largest viable a = {exact:.4f} rad/s²")
    assert not gaps, "the bound excludes viable accelerations that reverse the joint:\n" + "\n".join(gaps)


def naive_upper_bound(q, v, q_max, dt):
    """The one-step bound q + dt v + dt²/2 a <= q_max."""
    return 2.0 * (q_max - q - dt * v) / (dt * dt)


def greedy_run(bound, q0, a_max, steps=3000):
    """Take the largest acceleration the bound allows (capped at +-a_max); return (min bound, max q)."""
    q, v = q0.copy(), np.zeros_like(q0)
    lowest, highest = np.full_like(q0, np.inf), q0.copy()
    for _ in range(steps):
        ub = bound(q, v)
        lowest = np.minimum(lowest, ub)
        a = np.clip(ub, -a_max, a_max)
        q, v = q + DT * v + 0.5 * DT * DT * a, v + DT * a
        highest = np.maximum(highest, q)
    return lowest, highest


def test_naive_bound_goes_infeasible_where_the_viable_one_does_not(robot):
    lim = robot.limits
    limit = JointPositionLimit(robot)
    a_max = limit.a_max
    q0 = 0.5 * (lim.q_lower + lim.q_upper)  # from mid-range, at rest, heading for q_upper

    lowest, highest = greedy_run(lambda q, v: naive_upper_bound(q, v, lim.q_upper, DT), q0, a_max)
    assert np.all(lowest < -a_max), (
        f"naive bound: expected it to demand less than -a_max near the limit, "
        f"lowest {lowest} vs -a_max {-a_max}"
    )
    assert np.all(highest > lim.q_upper + 1e-3), (
        f"naive bound: expected a crossing, max q - q_upper = {highest - lim.q_upper}"
    )

    lowest, highest = greedy_run(lambda q, v: limit.bounds(q, v, DT)[1], q0, a_max)
    # Riding the boundary for hundreds of steps accumulates ~1e-12 rad of
    # round-off in q, which the position term 2 (q_max - q - dt v) / dt²
    # amplifies by 2 / dt² = 2e6: 1e-4 rad/s² of slack (measured: 3e-6).
    assert np.all(lowest >= -a_max - 1e-4), f"viable bound asked for less than -a_max: {lowest} vs {-a_max}"
    assert np.all(highest <= lim.q_upper + POSITION_TOL), f"viable bound crossed: {highest - lim.q_upper}"
    assert np.all(highest > lim.q_upper - 1e-3), (
        f"the greedy joint should end up at its limit under the viable bound too: {highest - lim.q_upper}"
    )


def test_naive_bound_admits_doomed_accelerations(robot):
    """Near the limit at speed, able to stop: the naive bound lets it speed up, viability does not."""
    lim = robot.limits
    limit = JointPositionLimit(robot)
    a_max = limit.a_max
    d = 0.05  # [rad] from q_upper
    q = lim.q_upper - d
    v = 0.9 * np.sqrt(2.0 * a_max * d)  # stops 0.81 d after the limit's start of braking: viable
    naive = naive_upper_bound(q, v, lim.q_upper, DT)
    ub = limit.bounds(q, v, DT)[1]
    assert np.all(naive > a_max), f"setup: the naive bound should allow full acceleration here: {naive}"
    doomed = [brake_peak(q[i], v[i], a_max[i], a_max[i], DT) for i in range(robot.nv)]
    # +a_max for one step is allowed by the naive bound but is it viable? Only if ub >= a_max.
    for i in range(robot.nv):
        if ub[i] < a_max[i]:
            assert doomed[i] > lim.q_upper[i], f"joint {i}: ub {ub[i]:.4g} < a_max yet +a_max stops in time"
    assert np.all(ub >= -a_max), f"viable bound below -a_max in a viable state: {ub}"
    assert np.all(ub < naive), "the viable bound must be the tighter one here"


# --- velocity and torque rows -------------------------------------------------------


@settings(max_examples=30, deadline=None)
@given(q=S.joint_positions(), v=S.joint_velocities(1.5), scale=st.floats(0.1, 1.0))
def test_joint_velocity_rows(robot, q, v, scale):
    """Docstring: keep |v + dt a| <= v_max at the next step; past the limit, decelerate back.

    Within the limit the bounds land exactly on +-v_max. A joint already past
    its limit (v is drawn up to 1.5 v_max, and v_max may be scaled down) gets
    the one-period bound or the deceleration, whichever is milder: the
    interval is never empty and every admissible a brings |v| back down.
    """
    state = robot.compute_state(q, v)
    for limit, v_max in ((JointVelocityLimit(robot), robot.limits.v_max),
                         (JointVelocityLimit(robot, v_max=scale), np.full(robot.nv, scale))):
        ineq = limit.compute_qp_inequalities(state, DT)
        assert ineq.C is None, "velocity limits are bounds, not rows"
        dec = limit.deceleration
        inside = np.abs(v) <= v_max
        np.testing.assert_allclose((v + DT * ineq.ub)[inside], v_max[inside], rtol=0, atol=1e-9,
                                   err_msg="a = ub must land exactly on +v_max")
        np.testing.assert_allclose((v + DT * ineq.lb)[inside], -v_max[inside], rtol=0, atol=1e-9,
                                   err_msg="a = lb must land exactly on -v_max")
        fast, slow = v > v_max, v < -v_max
        np.testing.assert_allclose(ineq.ub[fast], np.maximum((v_max - v)[fast] / DT, -dec[fast]), rtol=1e-12)
        np.testing.assert_allclose(ineq.lb[slow], np.minimum((-v_max - v)[slow] / DT, dec[slow]), rtol=1e-12)
        assert np.all(ineq.lb <= ineq.ub), f"empty velocity interval: {ineq.lb} > {ineq.ub}"
        a = ineq.lb + (ineq.ub - ineq.lb) * 0.37
        assert np.all(np.abs(v + DT * a)[inside] <= v_max[inside] + 1e-9)
        assert np.all(np.abs(v + DT * a)[~inside] < np.abs(v)[~inside]), "a joint past its limit must slow down"


@settings(max_examples=30, deadline=None)
@given(
    q=S.joint_positions(), v=S.joint_velocities(), a=S.unit_arrays(S.NV, -50.0, 50.0), tau_max=st.floats(1.0, 100.0)
)
def test_torque_rows(robot, q, v, a, tau_max):
    """Docstring: |tau| <= tau_max with tau = M a + h, as rows -tau_max - h <= M a <= tau_max - h."""
    model = robot.pin_model
    tau = pin.rnea(model, model.createData(), q, v, a)  # inverse dynamics, independently
    state = robot.compute_state(q, v)
    cases = ((TorqueLimit(robot), robot.limits.tau_max), (TorqueLimit(robot, tau_max), np.full(7, tau_max)))
    for limit, limits in cases:
        ineq = limit.compute_qp_inequalities(state, DT)
        Ca = ineq.C @ a
        np.testing.assert_allclose(Ca - ineq.lower, tau + limits, rtol=1e-9, atol=1e-8,
                                   err_msg="C a - lower must be the distance of tau to -tau_max")
        np.testing.assert_allclose(ineq.upper - Ca, limits - tau, rtol=1e-9, atol=1e-8,
                                   err_msg="upper - C a must be the distance of tau to +tau_max")


# --- a run that drives the arm into its limits --------------------------------------

#: Targets beyond the Panda's reach [m]: in front of it (the issue's ``--center 0.9 0 0.5``),
#: and behind it, where the arm winds joint 1 and the wrist into their ends.
OUT_OF_REACH = {"front": (0.9, 0.0, 0.5), "behind": (-0.6, 0.4, 0.3)}
#: With the torque-rate band the stretch toward the front target stops short
#: of the joint ends (0.09 rad from the closest); the target behind reaches them.
RUN_SECONDS = 2.0


@pytest.fixture(scope="module", params=sorted(OUT_OF_REACH))
def out_of_reach_log(robot, request):
    reference = Fixed(OUT_OF_REACH[request.param])
    controller = osc_controller(robot, reference)
    log = run(robot, controller, Scenario(reference=reference, push=Push((0.0, 0.0, 0.0), 0.0, 0.0),
                                          duration=RUN_SECONDS))
    return log, request.param


@pytest.mark.slow
def test_out_of_reach_target_keeps_every_joint_in_range(out_of_reach_log):
    log, where = out_of_reach_log
    metrics = log.metrics()
    assert metrics["joint_limit_violation_rad"] < 1e-3, (
        f"{where}: a joint left its range by {metrics['joint_limit_violation_rad']:.4g} rad"
    )
    closest = float(np.min(np.minimum(log.q_upper - log.q, log.q - log.q_lower)))
    bound = 0.05 if where == "behind" else 0.2  # [rad]
    assert closest < bound, (
        f"not a test of the limits: the closest joint stayed {closest:.3f} rad from its end"
    )


@pytest.mark.slow
def test_out_of_reach_target_keeps_every_torque_within_limits(out_of_reach_log):
    log, _ = out_of_reach_log
    over = np.abs(log.tau) - log.tau_limit
    assert np.all(np.isfinite(log.tau))
    assert np.max(over) <= 1e-9, f"commanded torque over its limit by {np.max(over):.3e} N·m"
    assert log.metrics()["tau_over_limit_steps"] == 0
    saturated = np.max(np.abs(log.tau) / log.tau_limit)
    assert saturated > 0.95, f"not a test of the torque limits: peak |tau|/limit = {saturated:.2f}"

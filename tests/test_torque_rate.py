"""The torque-rate limit: a hard QP constraint, |tau - tau_prev| <= rate * dt, 1000 N·m/s by default.

Checked on the commanded torque of simulated runs, step to step, including
the first step (bumpless start from the holding torque), the push onset and
the push's end; and on the QP directly: the band is what the QP sees, and the
fallback rungs are held to it as well. Contact (the wipe's touch-down) is
checked in tests/test_wipe.py.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import NoAdmissibleTorque, qp_controller, random_state

import wbc
from wbc.limits import JointVelocityLimit, TorqueLimit, default_limits
from wbc.robots import PANDA_TORQUE_RATE
from wbc.apps.scenario import Push, Scenario, run
from wbc.stacks import impedance_controller, osc_controller
from wbc.trajectory import Circle

STACKS = {"impedance": impedance_controller, "osc": osc_controller}

#: Relative slack on the rate for floating-point rounding of the band.
RATE_RTOL = 1e-9


def torque_rates(log):
    """|tau_k - tau_(k-1)| / dt per step and joint [N·m/s]."""
    return np.abs(np.diff(log.tau, axis=0)) / np.diff(log.t)[:, None]


@pytest.fixture(scope="module", params=sorted(STACKS))
def push_log(request, robot):
    """A hard 120 N push at Kp 1500, 0.3 s after the start; the run covers its onset and end."""
    reference = Circle()
    controller = STACKS[request.param](robot, reference)
    scenario = Scenario(reference=reference, push=Push((120.0, 0.0, 0.0), 0.3, 0.3), duration=0.9)
    return run(robot, controller, scenario), controller


@pytest.mark.slow
def test_commanded_torque_never_jumps_more_than_the_rate(push_log, robot):
    log, controller = push_log
    rates = torque_rates(log)
    dt = log.t[1] - log.t[0]
    assert rates.max() <= PANDA_TORQUE_RATE * (1 + RATE_RTOL), (
        f"rate {rates.max():.1f} N·m/s at t = {log.t[1 + np.argmax(rates.max(axis=1))]:.3f} s"
    )
    # Not a vacuous test: the band binds (the start's transient), and the push's
    # onset and end drive the rate up to most of it.
    assert rates.max() >= 0.99 * PANDA_TORQUE_RATE, "the rate limit never bound"
    for edge in (0.3, 0.6):
        around = (log.t[1:] >= edge) & (log.t[1:] < edge + 0.05)
        assert rates[around].max() >= 0.5 * PANDA_TORQUE_RATE, f"the push edge at {edge} s hardly moved the torque"
    # The first command starts from the holding torque h(q0, 0), within one step of it.
    h0 = robot.compute_state(log.q[0], log.qd[0], mass_matrix=False).h
    assert np.max(np.abs(log.tau[0] - h0)) <= PANDA_TORQUE_RATE * dt * (1 + RATE_RTOL)
    assert np.all(np.abs(log.tau) <= log.tau_limit + 1e-9)
    assert log.metrics()["max_tau_rate_nm_s"] <= PANDA_TORQUE_RATE * (1 + RATE_RTOL)
    assert controller.fallbacks["brake"] == 0


@pytest.mark.slow
def test_without_the_rate_limit_the_same_push_jumps(robot):
    """Control experiment: the same run with ``torque_rate=None`` exceeds 1000 N·m/s, so the band is what holds it."""
    reference = Circle()
    controller = impedance_controller(robot, reference, limits=default_limits(robot, torque_rate=None))
    log = run(robot, controller, Scenario(reference=reference, push=Push((120.0, 0.0, 0.0), 0.3, 0.3),
                                          duration=0.5))
    assert torque_rates(log).max() > 2 * PANDA_TORQUE_RATE


def test_band_is_a_hard_qp_constraint(robot, rng):
    """The QP's torque rows are the box intersected with prev +- rate dt, and the solution lies in them."""
    reference = Circle()
    controller = impedance_controller(robot, reference)
    limit = next(lim for lim in controller.limits if isinstance(lim, TorqueLimit))
    q, v = random_state(robot, rng, speed=0.2)
    previous = np.clip(rng.uniform(-20, 20, robot.nv), -robot.limits.tau_max, robot.limits.tau_max)
    limit.commanded(previous)
    dt = controller.dt
    state = robot.compute_state(q, v)
    ineq = limit.compute_qp_inequalities(state, dt)
    np.testing.assert_allclose(ineq.lower + state.h, np.maximum(-robot.limits.tau_max, previous - PANDA_TORQUE_RATE * dt),
                               atol=1e-12)
    np.testing.assert_allclose(ineq.upper + state.h, np.minimum(robot.limits.tau_max, previous + PANDA_TORQUE_RATE * dt),
                               atol=1e-12)
    tau = controller(q, v, 0.0)
    assert np.all(np.abs(tau - previous) <= PANDA_TORQUE_RATE * dt * (1 + RATE_RTOL) + 1e-12)
    np.testing.assert_array_equal(limit.previous, tau, err_msg="the controller reports what it commanded")


@pytest.mark.parametrize("chain", [("jt",), ("brake",)])
def test_fallback_torques_respect_the_band(robot, rng, chain):
    """A fallback rung (jt, brake) far from the last command ramps toward it at the rate, it does not jump."""
    reference = Circle()
    controller = impedance_controller(
        robot, reference, limits=[*default_limits(robot), NoAdmissibleTorque()], fallback_chain=chain
    )
    q, v = random_state(robot, rng, speed=0.3)
    controller.start(q, v)
    previous = controller.limits[0].previous.copy()
    tau = controller(q, v, 0.0)
    assert controller.status.level == chain[0]
    assert np.all(np.abs(tau - previous) <= PANDA_TORQUE_RATE * controller.dt * (1 + RATE_RTOL) + 1e-12)


def test_rate_is_configurable_and_validated(robot):
    limit = TorqueLimit(robot, rate=250.0)
    limit.commanded(np.zeros(robot.nv))
    low, high = limit.band(0.001)
    np.testing.assert_allclose(high, 0.25)
    np.testing.assert_allclose(low, -0.25)
    limit.reset()
    low, high = limit.band(0.001)
    np.testing.assert_array_equal(high, robot.limits.tau_max)
    with pytest.raises(wbc.TaskDefinitionError, match="rate"):
        TorqueLimit(robot, rate=-1.0)
    with pytest.raises(wbc.TaskDefinitionError, match="tau"):
        limit.commanded(np.full(robot.nv, np.nan))
    with pytest.raises(wbc.TaskDefinitionError, match="torque_rate"):
        JointVelocityLimit(robot, torque_rate=[1.0, 2.0])


def test_jerk_aware_velocity_bound_meets_the_plain_one_at_the_limit(robot, rng):
    """Docstring: v + dt a + a²/(2j) <= v_max, whose root equals (v_max - v)/dt at v = v_max, and is tighter below."""
    limit = JointVelocityLimit(robot, torque_rate=PANDA_TORQUE_RATE)
    plain = JointVelocityLimit(robot)
    q, _ = random_state(robot, rng)
    state = robot.compute_state(q, np.zeros(robot.nv), mass_matrix_inverse=True)
    dt = 0.001
    v_max = robot.limits.v_max
    for fraction in (0.0, 0.5, 0.9, 1.0):
        v = fraction * v_max
        lb, ub = limit.bounds(v, dt, state.M_inv)
        lb0, ub0 = plain.bounds(v, dt)
        jerk = 0.5 * PANDA_TORQUE_RATE * np.diag(state.M_inv)
        np.testing.assert_allclose(v + dt * ub + ub**2 / (2 * jerk), v_max, rtol=1e-9)
        assert np.all(ub <= ub0 + 1e-12) and np.all(lb >= lb0 - 1e-12) and np.all(lb < 0)
        if fraction == 1.0:
            np.testing.assert_allclose(ub, 0.0, atol=1e-12)


@pytest.mark.parametrize("with_previous", [False, True])
def test_compiled_rate_aware_bounds_match_the_numpy_reference(robot, rng, with_previous):
    """Each limit's compiled inequalities equal its numpy reference, inside, near and past the limits."""
    limits = default_limits(robot)
    lim = robot.limits
    for _ in range(100):
        q = rng.uniform(lim.q_lower - 0.05, lim.q_upper + 0.05)
        v = rng.uniform(-1.4, 1.4, robot.nv) * lim.v_max
        state = robot.compute_state(q, v, mass_matrix_inverse=True)
        for limit in limits:
            limit.reset()
            if with_previous:
                limit.commanded(np.clip(state.h + rng.normal(0, 5, robot.nv), -lim.tau_max, lim.tau_max))
            fast = limit.compute_qp_inequalities(state, 1e-3)
            slow = limit.reference_inequalities(state, 1e-3)
            for name in ("lower", "upper", "lb", "ub"):
                a, b = getattr(fast, name), getattr(slow, name)
                if b is None:
                    assert a is None
                else:
                    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-9, err_msg=f"{type(limit).__name__}.{name}")


def test_compiled_clip_matches_the_band(robot, rng):
    limit = TorqueLimit(robot, rate=PANDA_TORQUE_RATE)
    for previous in (None, rng.uniform(-10, 10, robot.nv)):
        limit.reset()
        if previous is not None:
            limit.commanded(previous)
        for _ in range(20):
            tau = rng.uniform(-100, 100, robot.nv)
            low, high = limit.band(1e-3)
            np.testing.assert_array_equal(limit.clip(tau, 1e-3), np.minimum(np.maximum(tau, low), high))

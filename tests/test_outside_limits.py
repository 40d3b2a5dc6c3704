"""Starting outside the limits: a joint past its range, or faster than its limit, is brought back.

The recovery bounds (JointPositionLimit: brake and return where the viable
bounds cross; JointVelocityLimit: decelerate at the datasheet rate beyond the
limit) are intervals, never points, and ask no more than the torque-rate band
reaches, so the QP stays solvable: the fallback chain's relaxed rung may act on
a step or two of the violent start (the arm is in free fall toward its range),
never the J^T law or the brake. The target is where the flange starts, so what
moves the arm is the recovery, not a tracking transient.
"""

from __future__ import annotations

import numpy as np
import pytest

from wbc.limits import JointPositionLimit, JointVelocityLimit
from wbc.limits.joint_position_limit import recovery_bounds
from wbc.apps.sim import MujocoSim
from wbc.stacks import impedance_controller, osc_controller
from wbc.trajectory import Fixed

STACKS = {"impedance": impedance_controller, "osc": osc_controller}

#: Simulated time [s] and the time by which the state must be back within its limits [s].
DURATION, BACK_WITHIN = 0.6, 0.1


def start(robot, case):
    lim = robot.limits
    q0, v0 = robot.home.copy(), np.zeros(robot.nv)
    if case in ("past-upper", "both"):
        q0[3] = lim.q_upper[3] + 0.03  # joint 4, 30 mrad past its upper end
    if case in ("too-fast", "both"):
        v0[0] = 1.3 * lim.v_max[0]
        v0[6] = -1.5 * lim.v_max[6]
    if case == "past-lower-moving-out":
        q0[0] = lim.q_lower[0] - 0.02
        v0[0] = -0.5
    return q0, v0


@pytest.mark.slow
@pytest.mark.parametrize("case", ["past-upper", "too-fast", "both", "past-lower-moving-out"])
@pytest.mark.parametrize("kind", sorted(STACKS))
def test_brought_back_within_the_limits(robot, kind, case):
    lim = robot.limits
    q0, v0 = start(robot, case)
    ee = robot.frame(robot.ee_frame)
    hold = Fixed(robot.compute_state(q0, np.zeros(robot.nv), (ee,)).frame(ee).position)
    controller = STACKS[kind](robot, hold)
    sim = MujocoSim(robot, q0, v0)
    controller.reset()
    controller.start(*sim.observe())
    n = int(round(DURATION / sim.timestep))
    over_q, over_v = np.zeros(n), np.zeros(n)
    for k in range(n):
        q, v = sim.observe()
        tau = controller(q, v, k * sim.timestep)
        assert np.all(np.isfinite(tau)) and np.all(np.abs(tau) <= lim.tau_max + 1e-9), tau
        over_q[k] = np.max(np.maximum(q - lim.q_upper, lim.q_lower - q))
        over_v[k] = np.max(np.abs(v) - lim.v_max)
        sim.step(tau)
    assert controller.fallbacks["jt"] == controller.fallbacks["brake"] == 0, controller.fallbacks
    assert controller.fallbacks["relaxed"] <= 0.01 * n, (
        f"{controller.fallbacks['relaxed']} relaxed steps of {n}: {controller.first_fallbacks}"
    )
    k_back = int(round(BACK_WITHIN / sim.timestep))
    assert over_q[k_back:].max() <= 1e-3, f"a joint is still {over_q[k_back:].max():.4f} rad past its range"
    assert over_v[k_back:].max() <= 1e-3, f"a joint is still {over_v[k_back:].max():.4f} rad/s past its limit"
    if case != "too-fast":
        assert over_q[0] > 0.0, "not a test: the start is within the range"


def test_recovery_bounds_are_an_interval_toward_the_range(robot, rng):
    """Docstring: past the upper end, lb' <= ub' (an interval); full braking while moving out or returning slowly."""
    limit = JointPositionLimit(robot)
    lim = robot.limits
    dt = 1e-3
    for _ in range(50):
        q = lim.q_upper + rng.uniform(0.0, 0.05, robot.nv)
        v = rng.uniform(-1.0, 1.0, robot.nv)
        lb, ub = limit.bounds(q, v, dt)
        assert np.all(lb <= ub)
        slow = v >= -np.sqrt(limit.a_max * (q - limit.q_upper)) + limit.a_max * dt
        np.testing.assert_allclose(ub[slow], -limit.a_max[slow])
        assert np.all(ub <= limit.a_max)
        lb_ref, ub_ref = limit.reference_bounds(q, v, dt)
        np.testing.assert_allclose(lb, lb_ref, rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(ub, ub_ref, rtol=1e-12, atol=1e-9)
    # Returning faster than sqrt(a_max * overshoot): it may brake its return, by a_max at most.
    q = lim.q_upper + 0.01
    a = limit.a_max
    fast_return = -2.0 * np.sqrt(a * 0.01)
    lb, ub = recovery_bounds(q, fast_return, lim.q_lower, lim.q_upper, a, np.full(robot.nv, -1e3),
                             np.full(robot.nv, -2e3), dt)
    np.testing.assert_allclose(ub, a)


def test_velocity_recovery_is_compatible_with_the_position_recovery(robot, rng):
    """Both recoveries at once (past the range and too fast) leave a non-empty interval."""
    pos, vel = JointPositionLimit(robot), JointVelocityLimit(robot)
    lim = robot.limits
    for _ in range(50):
        q = lim.q_upper + rng.uniform(0.0, 0.05, robot.nv)
        v = rng.uniform(1.0, 1.6, robot.nv) * lim.v_max * rng.choice([-1.0, 1.0], robot.nv)
        lb_p, ub_p = pos.bounds(q, v, 1e-3)
        lb_v, ub_v = vel.bounds(v, 1e-3)
        assert np.all(np.maximum(lb_p, lb_v) <= np.minimum(ub_p, ub_v)), (q, v)

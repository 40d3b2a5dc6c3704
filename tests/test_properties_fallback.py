"""Property: over random states, targets and gains, a controller never hands the robot garbage.

For the impedance and OSC QP stacks and the J^T baseline, with states drawn
within and somewhat outside the joint ranges and velocities up to and past
their limits, references near and away from the workspace, stiffnesses over
two decades and now and then an invalid input (a negative or non-finite
gain, a NaN in the state), building the controller and running it for two
steps either raises a :class:`wbc.WbcError` or returns finite torques; for
the QP stacks those torques are within the torque limits, and the second
step's within the torque-rate band around the first. Anything else (a numpy
or solver exception, a NaN, a torque over its limit) fails.

The J^T baseline is the lab's law kept exactly, which leaves clipping to
the motors: its torques are checked finite, not within the limits.
"""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from strategies import (
    joint_velocities,
    panda_limits,
    references,
    stiffnesses,
    times,
    unit_arrays,
    workspace_points,
)

from wbc import WbcError
from wbc.baselines import JTImpedance
from wbc.stacks import impedance_controller, osc_controller

NAN, INF = float("nan"), float("inf")

#: How far past each end of the joint range states are drawn [rad].
OUTSIDE = 0.15

BUILDERS = {
    "impedance": lambda robot, reference, kp: impedance_controller(robot, reference, kp),
    "osc": lambda robot, reference, kp: osc_controller(robot, reference, kp),
    "jt": lambda robot, reference, kp: JTImpedance(robot, reference, stiffness=kp),
}


def joint_positions_around_range() -> st.SearchStrategy[np.ndarray]:
    """Joint positions from ``OUTSIDE`` below the lower limit to ``OUTSIDE`` above the upper one."""
    lim = panda_limits()
    low, high = lim.q_lower - OUTSIDE, lim.q_upper + OUTSIDE
    return unit_arrays(7).map(lambda u: low + u * (high - low))


def states() -> st.SearchStrategy[tuple[np.ndarray, np.ndarray]]:
    """``(q, v)``: mostly valid (velocities up to 1.5 times their limits), sometimes with a NaN or inf."""
    valid = st.tuples(joint_positions_around_range(), joint_velocities(1.5))

    def spoil(state: tuple[np.ndarray, np.ndarray], which: int, joint: int, bad: float):
        q, v = state[0].copy(), state[1].copy()
        (q if which == 0 else v)[joint] = bad
        return q, v

    spoiled = st.builds(spoil, valid, st.integers(0, 1), st.integers(0, 6), st.sampled_from([NAN, INF, -INF]))
    return st.one_of(valid, valid, valid, spoiled)


def gains() -> st.SearchStrategy[float]:
    """Stiffnesses [N/m] over two decades, and now and then an invalid one."""
    return st.one_of(stiffnesses(), stiffnesses(), stiffnesses(), st.sampled_from([-100.0, NAN, INF]))


def targets() -> st.SearchStrategy:
    """Fixed targets and circles in the workspace box, and some far out of reach."""
    far = unit_arrays(3, -1.0, 1.0).map(lambda u: np.array([0.4, 0.0, 0.5]) + 2.0 * u)
    return st.one_of(references(), references(), references(far))


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    kind=st.sampled_from(sorted(BUILDERS)),
    reference=targets(),
    kp=gains(),
    first=states(),
    second=st.tuples(joint_positions_around_range(), joint_velocities(1.5)),
    t=times(),
)
def test_torques_are_finite_and_within_limits_or_a_wbc_error(robot, kind, reference, kp, first, second, t):
    try:
        controller = BUILDERS[kind](robot, reference, kp)
    except WbcError:
        assert not (np.isfinite(kp) and kp >= 0.0), f"a valid stiffness {kp} was refused"
        return
    tau_max = robot.limits.tau_max
    dt = robot.dt
    previous = None
    for q, v, time in ((*first, t), (*second, t + dt)):
        try:
            tau = controller(q, v, time)
        except WbcError:
            assert not np.all(np.isfinite(np.concatenate([q, v]))), (
                f"{kind} refused a finite state q={q.tolist()} v={v.tolist()}"
            )
            continue
        assert isinstance(tau, np.ndarray), f"{kind} returned {tau!r}"
        assert tau.shape == (7,), f"{kind} returned {tau!r}"
        assert np.all(np.isfinite(tau)), f"{kind} returned a non-finite torque {tau.tolist()}"
        if kind == "jt":
            continue
        assert np.all(np.abs(tau) <= tau_max + 1e-9), (
            f"{kind} returned {tau.tolist()} over the limits {tau_max.tolist()} "
            f"(level {getattr(getattr(controller, 'status', None), 'level', '?')})"
        )
        rate = next((lim.rate for lim in controller.limits if getattr(lim, "rate", None) is not None), None)
        if previous is not None and rate is not None:
            jump = np.abs(tau - previous)
            assert np.all(jump <= rate * dt + 1e-9), (
                f"{kind} jumped by {jump.tolist()} N·m in one step, band {(rate * dt).tolist()} "
                f"(level {getattr(getattr(controller, 'status', None), 'level', '?')})"
            )
        previous = tau


def test_the_strategies_reach_outside_the_ranges_and_past_the_velocity_limits():
    """The states of the property really leave the ranges and exceed the velocity limits."""
    from hypothesis import find

    lim = panda_limits()
    find(joint_positions_around_range(), lambda q: np.any(q > lim.q_upper) and np.any(q < lim.q_lower))
    find(joint_velocities(1.5), lambda v: np.any(np.abs(v) > lim.v_max))
    find(workspace_points(), lambda x: x[2] < 0.3)

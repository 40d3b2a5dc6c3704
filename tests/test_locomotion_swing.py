"""Swing trajectories: rest at both ends, the apex at mid-swing, derivatives, continuity when re-targeted."""

from __future__ import annotations

import numpy as np
import pytest

from wbc import TaskDefinitionError
from wbc.locomotion import Quintic, SwingTrajectory

H = 1e-6  # finite-difference step [s]
P0 = np.array([0.20, 0.15, 0.02])
P1 = np.array([0.35, 0.12, 0.00])


def swing() -> SwingTrajectory:
    return SwingTrajectory.plan(P0, P1, t_liftoff=1.0, duration=0.3, apex_height=0.08)


def test_ends_at_rest_and_the_apex():
    traj = swing()
    for t, point in ((1.0, P0), (1.3, P1), (0.5, P0), (2.0, P1)):
        p, v, a = traj(t)
        np.testing.assert_allclose(p, point, atol=1e-12, err_msg=f"t = {t}")
        np.testing.assert_allclose(v, 0.0, atol=1e-12, err_msg=f"t = {t}")
        np.testing.assert_allclose(a, 0.0, atol=1e-9, err_msg=f"t = {t}")
    p, v, _ = traj(1.15)
    assert p[2] == pytest.approx(0.02 + 0.08)  # apex above the higher end, at mid-swing
    assert v[2] == pytest.approx(0.0, abs=1e-12)
    np.testing.assert_allclose(p[:2], (P0[:2] + P1[:2]) / 2)  # the quintic is symmetric
    zs = [traj(t)[0][2] for t in np.linspace(1.0, 1.3, 301)]
    assert max(zs) == pytest.approx(traj.apex)


def test_horizontal_profile_is_the_minimum_jerk_quintic():
    traj = swing()
    for s in (0.1, 0.37, 0.8):
        expected = P0[:2] + (P1[:2] - P0[:2]) * (10 * s**3 - 15 * s**4 + 6 * s**5)
        np.testing.assert_allclose(traj(1.0 + 0.3 * s)[0][:2], expected, atol=1e-12)


@pytest.mark.parametrize("t", [1.01, 1.07, 1.149, 1.151, 1.22, 1.29])
def test_velocity_and_acceleration_match_finite_differences(t):
    traj = swing()
    _, v, a = traj(t)
    np.testing.assert_allclose(v, (traj(t + H)[0] - traj(t - H)[0]) / (2 * H), atol=1e-6)
    np.testing.assert_allclose(a, (traj(t + H)[1] - traj(t - H)[1]) / (2 * H), atol=1e-4)


def test_quintic_meets_general_boundary_conditions(rng):
    start = tuple(rng.normal(size=3) for _ in range(3))
    end = tuple(rng.normal(size=3) for _ in range(3))
    q = Quintic.from_boundary(0.5, 0.7, start, end)
    for got, want in zip(q(0.5), start, strict=True):
        np.testing.assert_allclose(got, want, atol=1e-12)
    for got, want in zip(q(1.2), end, strict=True):
        np.testing.assert_allclose(got, want, atol=1e-9)


@pytest.mark.parametrize("t_move", [1.05, 1.2])  # before and after mid-swing
def test_retarget_keeps_position_velocity_and_acceleration_continuous(t_move):
    traj = swing()
    new = P1 + np.array([0.06, -0.04, 0.03])
    moved = traj.retarget(t_move, new)
    for got, want in zip(moved(t_move), traj(t_move), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-12)
    p, v, a = moved(1.3)
    np.testing.assert_allclose(p, new, atol=1e-12)
    np.testing.assert_allclose(v, 0.0, atol=1e-10)
    np.testing.assert_allclose(a, 0.0, atol=1e-7)
    if t_move < 1.15:  # still rising: the apex follows the new, higher touchdown
        assert moved(1.15)[0][2] == pytest.approx(0.03 + 0.08)
    ts = np.arange(t_move, 1.3, 1e-4)
    positions = np.array([moved(t)[0] for t in ts])
    assert np.max(np.abs(np.diff(positions, axis=0))) < 1e-3  # no jump along the way


def test_late_touchdown_extends_the_swing_downwards():
    traj = swing()
    deeper = traj.retarget(1.3, P1 - np.array([0.0, 0.0, 0.04]), t_touchdown=1.5)
    for got, want in zip(deeper(1.3), traj(1.3), strict=True):
        np.testing.assert_allclose(got, want, atol=1e-12)
    assert deeper(1.4)[1][2] < 0.0  # descending
    np.testing.assert_allclose(deeper(1.5)[0], P1 - np.array([0.0, 0.0, 0.04]), atol=1e-12)


def test_retarget_before_liftoff_plans_anew():
    moved = swing().retarget(0.9, P1 + np.array([0.1, 0.0, 0.0]))
    expected = SwingTrajectory.plan(P0, P1 + np.array([0.1, 0.0, 0.0]), 1.0, 0.3, 0.08)
    for t in (1.0, 1.1, 1.2):
        np.testing.assert_allclose(moved(t)[0], expected(t)[0])


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: SwingTrajectory.plan(P0[:2], P1, 0.0, 0.3, 0.1), "liftoff must have shape (3,), got shape (2,)"),
        (lambda: SwingTrajectory.plan(P0, [0, 0, np.nan], 0.0, 0.3, 0.1), "touchdown must be finite"),
        (lambda: SwingTrajectory.plan(P0, P1, 0.0, 0.0, 0.1), "duration must be > 0, got 0"),
        (lambda: SwingTrajectory.plan(P0, P1, 0.0, 0.3, -0.1), "apex_height must be >= 0, got -0.1"),
        (lambda: swing().retarget(1.2, P1, t_touchdown=1.1), "t_touchdown must be after t = 1.2 s, got 1.1 s"),
    ],
)
def test_errors(make, message):
    with pytest.raises(TaskDefinitionError) as excinfo:
        make()
    assert message in str(excinfo.value)


# -- the float arithmetic against numpy's on arrays (the formulas as written in the module's docstring) ---------


def _numpy_quintic(t0, T, start, end):
    x0, v0, a0 = (np.atleast_1d(np.asarray(a, dtype=float)) for a in start)
    x1, v1, a1 = (np.atleast_1d(np.asarray(a, dtype=float)) for a in end)
    h = x1 - x0
    c3 = (20 * h - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T**2) / (2 * T**3)
    c4 = (-30 * h + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T**2) / (2 * T**4)
    c5 = (12 * h - 6 * (v1 + v0) * T - (a0 - a1) * T**2) / (2 * T**5)
    return np.array([x0, v0, 0.5 * a0, c3, c4, c5])


def _numpy_at(c, t0, T, t):
    s = min(max(t - t0, 0.0), T)
    x = c[0] + s * (c[1] + s * (c[2] + s * (c[3] + s * (c[4] + s * c[5]))))
    v = c[1] + s * (2 * c[2] + s * (3 * c[3] + s * (4 * c[4] + s * 5 * c[5])))
    a = 2 * c[2] + s * (6 * c[3] + s * (12 * c[4] + s * 20 * c[5]))
    return x, v, a


def _numpy_swing(p0, p1, t0, T, h, t):
    rest = lambda x: (np.atleast_1d(x), np.zeros(np.size(x)), np.zeros(np.size(x)))  # noqa: E731
    apex = max(p0[2], p1[2]) + h
    xy = _numpy_at(_numpy_quintic(t0, T, rest(p0[:2]), rest(p1[:2])), t0, T, t)
    if t < t0 + T / 2:
        z = _numpy_at(_numpy_quintic(t0, T / 2, rest(p0[2]), rest(apex)), t0, T / 2, t)
    else:
        z = _numpy_at(_numpy_quintic(t0 + T / 2, T / 2, rest(apex), rest(p1[2])), t0 + T / 2, T / 2, t)
    return tuple(np.append(a, b) for a, b in zip(xy, z, strict=True))


def test_the_float_arithmetic_gives_numpys_numbers_exactly(rng):
    """Coefficients, evaluation and re-plan in floats per coordinate equal numpy's on arrays, bit for bit."""
    for _ in range(200):
        start = tuple(rng.normal(size=2) for _ in range(3))
        end = tuple(rng.normal(size=2) for _ in range(3))
        t0, T = rng.uniform(0.0, 5.0), rng.uniform(0.05, 0.4)
        q = Quintic.from_boundary(t0, T, start, end)
        np.testing.assert_array_equal(q.coefficients, _numpy_quintic(t0, T, start, end))
        for t in (t0 - 0.1, t0 + rng.uniform(0.0, T), t0 + T + 0.1):
            for mine, theirs in zip(q(t), _numpy_at(q.coefficients, t0, T, t), strict=True):
                np.testing.assert_array_equal(mine, theirs)
        p0 = np.array([*rng.uniform(-1.0, 1.0, 2), rng.uniform(-0.01, 0.02)])
        p1 = p0 + np.array([*rng.uniform(-0.2, 0.2, 2), rng.uniform(-0.02, 0.02)])
        swing = SwingTrajectory.plan(p0, p1, t0, T, 0.07)
        for t in (t0, t0 + 0.3 * T, t0 + 0.7 * T, t0 + T + 0.01):
            for mine, theirs in zip(swing(t), _numpy_swing(p0, p1, t0, T, 0.07, t), strict=True):
                np.testing.assert_array_equal(mine, theirs)
        # A re-plan: the horizontal quintic from the state now (numpy's arrays) to the new point at rest.
        t = t0 + rng.uniform(0.01, 0.99) * T
        touchdown = p1 + np.array([*rng.uniform(-0.05, 0.05, 2), 0.0])
        moved = swing.retarget(t, touchdown)
        p, v, a = _numpy_swing(p0, p1, t0, T, 0.07, t)
        expected = _numpy_quintic(t, t0 + T - t, (p[:2], v[:2], a[:2]), (touchdown[:2], np.zeros(2), np.zeros(2)))
        np.testing.assert_array_equal(moved.horizontal.coefficients, expected)
        assert moved.t_touchdown == swing.t_touchdown


def test_scalar_ends_give_a_scalar_quintic():
    q = Quintic.from_boundary(0.0, 1.0, (0.0, 0.0, 0.0), (1.0, 0.0, 0.0))
    assert q.coefficients.shape == (6,)
    x, v, a = q(0.5)
    assert np.shape(x) == () and float(x) == pytest.approx(0.5) and float(v) == pytest.approx(1.875)

"""The bound's pitch plan (:mod:`wbc.locomotion.bound_pitch`) against hand computations and finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.exceptions import TaskDefinitionError
from wbc.locomotion import Gait, plan_bound_pitch, support_moment
from wbc.locomotion.foothold import GRAVITY

# The Go2's standing body (the walker's ``bound_body``): pairs' x from the CoM [m], mass [kg], I_yy [kg m²], height [m].
FRONT_X, REAR_X, MASS, INERTIA, HEIGHT = 0.174, -0.2128, 16.085, 0.5125, 0.316


def test_support_moment_by_hand() -> None:
    """Rear pair alone: +m g |x_r|; front pair alone: -m g x_f; the four-foot phase hands over linearly."""
    gait = Gait.bound(0.4, 0.6)  # front swings [0, 0.16), rear [0.2, 0.36); four feet [0.16, 0.2), [0.36, 0.4)
    w = MASS * GRAVITY
    m = support_moment(gait, np.array([0.05, 0.25, 0.17, 0.19, 0.37]), 0.2, -0.2, w)
    assert m[0] == pytest.approx(0.2 * w)  # rear alone, behind the CoM: nose down (+)
    assert m[1] == pytest.approx(-0.2 * w)  # front alone
    # At 0.17 s the front pair has landed 0.01 s into the 0.04 s four-foot phase; the rear, lifting at 0.2 s, keeps 3/4.
    assert m[2] == pytest.approx(-w * (0.25 * 0.2 + 0.75 * -0.2))
    assert m[3] == pytest.approx(-w * (0.75 * 0.2 + 0.25 * -0.2))
    assert m[4] == pytest.approx(-w * (0.25 * -0.2 + 0.75 * 0.2))  # the front, lifting at 0.4 s, keeps 3/4


def test_support_moment_walks_over_the_feet() -> None:
    """At speed v, a pair is v T_st / 2 ahead of its mean place at touchdown and as far behind at lift-off."""
    gait = Gait.bound(0.4, 0.5)  # no four-foot phase: rear alone [0, 0.2), front alone [0.2, 0.4)
    w, v = MASS * GRAVITY, 0.3
    m = support_moment(gait, np.array([0.0, 0.1, 0.2 - 1e-9]), 0.2, -0.2, w, speed=v)
    assert m == pytest.approx(-w * (-0.2 + v * np.array([0.1, 0.0, -0.1])), abs=1e-6)


def test_pitch_orbit_periodic_zero_mean_and_consistent() -> None:
    """The orbit closes, has zero mean, and its rates and accelerations are its finite differences."""
    gait = Gait.bound(0.24, 0.6)
    plan = plan_bound_pitch(gait, 0.5, FRONT_X, REAR_X, MASS, INERTIA, HEIGHT, speed=0.2, pitch_share=0.7)
    T = gait.period
    for table in (plan.pitch, plan.surge):
        assert table[0] == pytest.approx(table[-1], abs=1e-9)  # periodic: position, velocity, acceleration
    times = 0.5 + np.linspace(0.0, T, 2400, endpoint=False)
    pitch = np.array([plan(t)[0] for t in times])
    surge = np.array([plan(t)[1] for t in times])
    assert np.abs(np.mean(pitch, axis=0)).max() < 1e-6  # zero mean: theta, omega, alpha
    assert abs(np.mean(surge[:, 0]) - plan.com_offset) < 1e-7 and np.abs(np.mean(surge[:, 1:], axis=0)).max() < 1e-6
    assert plan(0.5 + 3 * T + 0.01)[0] == pytest.approx(plan(0.51)[0], abs=1e-9)
    h = 1e-5
    for t in 0.5 + np.array([0.013, 0.07, 0.1, 0.15, 0.21]):
        (p0, s0), (p, s), (p1, s1) = plan(t - h), plan(t), plan(t + h)
        assert (p1[0] - p0[0]) / (2 * h) == pytest.approx(p[1], rel=1e-5, abs=1e-6)
        assert (p1[1] - p0[1]) / (2 * h) == pytest.approx(p[2], rel=1e-4, abs=1e-3)
        assert (s1[0] - s0[0]) / (2 * h) == pytest.approx(s[1], rel=1e-5, abs=1e-7)
        assert (s1[1] - s0[1]) / (2 * h) == pytest.approx(s[2], rel=1e-4, abs=1e-4)


def test_pitch_accelerations_are_the_moments() -> None:
    """I alpha = beta M and m h a = (1 - beta) M, M the supports' moment by hand, with the CoM at the pairs' middle."""
    gait, beta = Gait.bound(0.3, 0.6), 0.6
    plan = plan_bound_pitch(gait, 0.0, FRONT_X, REAR_X, MASS, INERTIA, HEIGHT, pitch_share=beta)
    assert plan.com_offset == pytest.approx(0.5 * (FRONT_X + REAR_X))
    half = 0.5 * (FRONT_X - REAR_X)  # each pair's arm about the centred CoM
    w = MASS * GRAVITY
    assert abs(plan.residual_moment) < 1e-6  # symmetric arms and times: no mean to take out
    rear_alone, front_alone = 0.06, 0.21  # front swings [0, 0.12), rear [0.15, 0.27)
    assert plan(rear_alone)[0][2] * INERTIA == pytest.approx(beta * w * half, rel=1e-9)
    assert plan(front_alone)[0][2] * INERTIA == pytest.approx(-beta * w * half, rel=1e-9)
    assert plan(rear_alone)[1][2] * MASS * HEIGHT == pytest.approx((1 - beta) * w * half, rel=1e-9)
    # Rear alone, nose-down acceleration: the pitch's rate rises through the rear pair's stance.
    assert plan(0.11)[0][1] > plan(0.01)[0][1]


def test_uneven_arms_leave_no_mean_after_centring() -> None:
    """The CoM 1.9 cm off the pairs' middle (the Go2's) is moved there: the pitch orbit stays periodic and bounded."""
    gait = Gait.bound(0.24, 0.6)
    centred = plan_bound_pitch(gait, 0.0, 0.19, -0.19, MASS, INERTIA, HEIGHT)
    uneven = plan_bound_pitch(gait, 0.0, FRONT_X, REAR_X, MASS, INERTIA, HEIGHT)
    arm = 0.5 * (FRONT_X - REAR_X)
    assert uneven.pitch_excursion == pytest.approx(centred.pitch_excursion * arm / 0.19, rel=1e-6)


def test_square_wave_amplitude_by_hand() -> None:
    """Duty 0.5 (no four-foot phase): alpha = +-a, a square wave; omega peaks at a T / 4, theta at a T² / 32."""
    gait = Gait.bound(0.4, 0.5)
    plan = plan_bound_pitch(gait, 0.0, 0.2, -0.2, MASS, INERTIA, HEIGHT, samples=4000)
    a = MASS * GRAVITY * 0.2 / INERTIA
    assert np.abs(plan.pitch[:, 1]).max() == pytest.approx(a * 0.4 / 4, rel=1e-3)
    assert plan.pitch_excursion == pytest.approx(a * 0.4**2 / 32, rel=1e-3)


def test_entry_and_exit_meet_the_orbit_and_rest() -> None:
    gait = Gait.bound(0.24, 0.6)
    plan = plan_bound_pitch(gait, 0.5, FRONT_X, REAR_X, MASS, INERTIA, HEIGHT, pitch_share=0.8)
    pitch, surge = plan.entry(0.5, 0.3)
    assert np.array(pitch(0.2)) == pytest.approx(0.0) and np.array(surge(0.2)) == pytest.approx(0.0)
    assert np.array(pitch(0.5)) == pytest.approx(plan(0.5)[0]) and np.array(surge(0.5)) == pytest.approx(plan(0.5)[1])
    out_pitch, out_surge = plan.exit(1.0, 0.3, *plan(1.0))
    assert np.array(out_pitch(1.0)) == pytest.approx(plan(1.0)[0]) and np.array(out_pitch(1.3)) == pytest.approx(0.0)
    assert np.array(out_surge(1.3)) == pytest.approx(0.0)


def test_bad_input_named() -> None:
    gait = Gait.bound(0.24, 0.6)
    with pytest.raises(TaskDefinitionError, match="front_x"):
        plan_bound_pitch(gait, 0.0, -0.3, -0.2, MASS, INERTIA, HEIGHT)
    with pytest.raises(TaskDefinitionError, match="pitch_share"):
        plan_bound_pitch(gait, 0.0, FRONT_X, REAR_X, MASS, INERTIA, HEIGHT, pitch_share=1.5)
    with pytest.raises(TaskDefinitionError, match="inertia"):
        plan_bound_pitch(gait, 0.0, FRONT_X, REAR_X, MASS, 0.0, HEIGHT)
    with pytest.raises(TaskDefinitionError, match="split a pair"):
        support_moment(Gait.trot(0.4, 0.6), np.array([0.1]), 0.2, -0.2, 100.0)

"""Gaits and the gait schedule against hand-written phase tables."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wbc import TaskDefinitionError
from wbc.locomotion import QUADRUPED_FEET, Gait, GaitSchedule

T, F = True, False


def test_trot_phase_table():
    """Period 0.5 s, duty 0.5: FL+RR swing over [0, 0.25) s of each cycle, FR+RL over [0.25, 0.5)."""
    schedule = GaitSchedule(Gait.trot(period=0.5), start=0.0)
    table = {  # t [s]: stance (FL, FR, RL, RR), swing phase (NaN in stance)
        0.0: ([F, T, T, F], [0.0, np.nan, np.nan, 0.0]),
        0.1: ([F, T, T, F], [0.4, np.nan, np.nan, 0.4]),
        0.25: ([T, F, F, T], [np.nan, 0.0, 0.0, np.nan]),
        0.3: ([T, F, F, T], [np.nan, 0.2, 0.2, np.nan]),
        0.6: ([F, T, T, F], [0.4, np.nan, np.nan, 0.4]),
    }
    for t, (stance, swing) in table.items():
        np.testing.assert_array_equal(schedule.stance(t), stance, err_msg=f"t = {t}")
        np.testing.assert_allclose(schedule.swing_phase(t), swing, err_msg=f"t = {t}")
    # stance phase at t = 0.3: FL landed at 0.25 and lifts at 0.5 -> 0.2
    np.testing.assert_allclose(schedule.stance_phase(0.3), [0.2, np.nan, np.nan, 0.2])
    assert schedule.swing_duration(0.0) == pytest.approx(0.25)
    assert schedule.stance_duration(0.0) == pytest.approx(0.25)


def test_walk_phase_table_and_next_events():
    """Period 1 s, duty 0.75: swings FL [0, .25), RR [.25, .5), FR [.5, .75), RL [.75, 1)."""
    schedule = GaitSchedule(Gait.walk(period=1.0, duty=0.75), start=0.0)
    table = {0.1: [F, T, T, T], 0.3: [T, T, T, F], 0.6: [T, F, T, T], 0.8: [T, T, F, T]}
    for t, stance in table.items():
        np.testing.assert_array_equal(schedule.stance(t), stance, err_msg=f"t = {t}")
        assert schedule.stance(t).sum() == 3  # always three feet down
    np.testing.assert_allclose(schedule.next_liftoff(0.1), [1.0, 0.5, 0.75, 0.25])
    np.testing.assert_allclose(schedule.next_touchdown(0.1), [0.25, 0.75, 1.0, 0.5])
    # FR landed at -0.25 s, lifts at 0.5 s: 0.35 of 0.75 s elapsed
    stance_phase = schedule.stance_phase(0.1)
    # RL landed at 0.0 (lifts at 0.75): 0.1/0.75; RR landed at -0.5 (lifts at 0.25): 0.6/0.75
    np.testing.assert_allclose(stance_phase, [np.nan, 0.35 / 0.75, 0.1 / 0.75, 0.6 / 0.75])
    # an event exactly at t is not "next": at t = 0.25 RR lifts, FL lands
    assert schedule.next_liftoff(0.25)[3] == pytest.approx(1.25)
    assert schedule.next_touchdown(0.25)[0] == pytest.approx(1.25)


def test_pace_bound_and_biped_pairs():
    pace = GaitSchedule(Gait.pace(period=0.4))
    np.testing.assert_array_equal(pace.stance(0.05), [F, T, F, T])  # FL+RL swing first
    bound = GaitSchedule(Gait.bound(period=0.4))
    np.testing.assert_array_equal(bound.stance(0.05), [F, F, T, T])  # the front pair swings first
    np.testing.assert_array_equal(bound.stance(0.25), [T, T, F, F])
    biped = GaitSchedule(Gait.biped_walk(period=1.2, duty=0.6, feet=("l", "r")))
    # left swings [0, 0.48), right [0.6, 1.08): double support [0.48, 0.6) and [1.08, 1.2)
    for t, stance in {0.1: [F, T], 0.5: [T, T], 0.7: [T, F], 1.1: [T, T]}.items():
        np.testing.assert_array_equal(biped.stance(t), stance, err_msg=f"t = {t}")


def test_standing_has_no_events():
    schedule = GaitSchedule(Gait.stand())
    assert schedule.stance(0.37).all()
    assert np.isinf(schedule.next_liftoff(0.0)).all()
    assert np.isinf(schedule.next_touchdown(0.0)).all()
    assert np.isnan(schedule.swing_phase(0.2)).all()


def test_switch_waits_for_the_cycle_boundary_and_cuts_no_swing():
    schedule = GaitSchedule(Gait.trot(period=0.5), start=0.0)
    switch = schedule.request(Gait.walk(period=1.0), 0.6)
    assert switch == pytest.approx(1.0)  # trot cycles begin at 0, 0.5, 1.0: the first at or after 0.6
    assert schedule.gait(0.99).name == "trot"
    assert schedule.gait(1.0).name == "walk"
    # FR and RL land at 1.0 (their trot swing ends there, whole); walk lifts FL at 1.0
    np.testing.assert_allclose(schedule.next_touchdown(0.9)[[1, 2]], [1.0, 1.0])
    np.testing.assert_array_equal(schedule.stance(1.0), [F, T, T, T])
    np.testing.assert_allclose(schedule.next_liftoff(0.9), [1.0, 1.5, 1.75, 1.25])  # the walk's lift-offs
    # every swing across the switch has its full length
    ts = np.arange(0.0, 3.0, 1e-3)
    stance = np.array([schedule.stance(t) for t in ts])
    for foot in range(4):
        lifts = np.flatnonzero(stance[:-1, foot] & ~stance[1:, foot]) + 1
        lands = np.flatnonzero(~stance[:-1, foot] & stance[1:, foot]) + 1
        lands = lands[lands > lifts[0]]
        for lift, land in zip(lifts, lands, strict=False):
            duration = ts[land] - ts[lift]
            assert duration == pytest.approx(0.25, abs=2e-3), (QUADRUPED_FEET[foot], ts[lift])


def test_switch_at_a_boundary_and_superseded_requests():
    schedule = GaitSchedule(Gait.trot(period=0.5), start=0.0)
    assert schedule.request(Gait.stand(), 0.5) == pytest.approx(0.5)  # exactly on a boundary
    assert schedule.request(Gait.walk(), 0.2) == pytest.approx(0.5)  # supersedes the pending stand
    assert [g.name for _, g in schedule.segments] == ["trot", "walk"]
    assert schedule.request(Gait.stand(), 0.5) == pytest.approx(0.5)  # replaces the walk at its own start
    assert [g.name for _, g in schedule.segments] == ["trot", "stand"]
    assert np.isinf(schedule.next_liftoff(0.3)[[1, 2]]).all()  # FR, RL land at 0.5 and stay
    np.testing.assert_allclose(schedule.next_touchdown(0.3)[[1, 2]], [0.5, 0.5])


def test_zero_length_stance_when_the_new_gait_lifts_a_landing_foot():
    """trot -> pace: RL lands at the switch and pace lifts it there (documented): its next swing follows."""
    schedule = GaitSchedule(Gait.trot(period=0.5))
    assert schedule.request(Gait.pace(period=0.5), 0.1) == pytest.approx(0.5)
    assert schedule.next_touchdown(0.4)[2] == pytest.approx(0.5)  # the trot swing ends whole
    assert not schedule.stance(0.5)[2]
    assert schedule.next_touchdown(0.5)[2] == pytest.approx(0.75)


@settings(max_examples=40, deadline=None)
@given(
    period=st.floats(0.2, 2.0),
    duty=st.floats(0.75, 0.95),
    t=st.floats(-3.0, 10.0),
)
def test_events_are_consistent_with_stance(period, duty, t):
    """A foot is in stance iff its next touchdown comes after its next lift-off."""
    schedule = GaitSchedule(Gait.walk(period=period, duty=duty), start=0.3)
    lift, land = schedule.next_liftoff(t), schedule.next_touchdown(t)
    assert np.all(lift > t)
    assert np.all(land > t)
    stance = schedule.stance(t)
    np.testing.assert_array_equal(stance, land > lift)
    swing = ~stance
    np.testing.assert_allclose(land[swing] - t, (1 - schedule.swing_phase(t)[swing]) * (1 - duty) * period,
                               atol=1e-9)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: Gait("g", 0.0, 0.5, (0.0,), ("a",)), "period must be > 0, got 0"),
        (lambda: Gait("g", 1.0, 0.0, (0.0,), ("a",)), "duty must be > 0, got 0"),
        (lambda: Gait("g", 1.0, 1.5, (0.0,), ("a",)), "duty must be <= 1, got 1.5"),
        (lambda: Gait("g", 1.0, 0.5, (1.0,), ("a",)), "offsets[0] must be in [0, 1), got 1"),
        (lambda: Gait("g", 1.0, 0.5, (-0.1,), ("a",)), "offsets[0] must be >= 0, got -0.1"),
        (lambda: Gait("g", 1.0, 0.5, (0.0, 0.5), ("a",)), "offsets must have one entry per foot, shape (1,)"),
        (lambda: Gait("g", 1.0, 0.5, (0.0, 0.5), ("a", "a")), "feet must be one or more distinct non-empty"),
        (lambda: Gait.walk(duty=0.7), "duty must be >= 0.75, got 0.7"),
        (lambda: Gait.walk(duty=1.0), "duty of a walk must be in [0.75, 1), got 1"),
        (lambda: Gait.trot(duty=0.4), "duty must be >= 0.5, got 0.4"),
        (lambda: Gait.bound(duty=1.0), "duty of a bound must be in [0.5, 1), got 1"),
        (lambda: Gait.biped_walk(duty=0.5), "duty must be > 0.5, got 0.5"),
        (lambda: Gait.biped_walk(duty=1.0), "duty of a biped walk must be in (0.5, 1), got 1"),
        (lambda: Gait.biped_walk(feet=("a", "b", "c")), "feet of a biped walk must be two names"),
        (lambda: GaitSchedule("trot"), "gait must be a Gait, got 'trot'"),
        (lambda: GaitSchedule(Gait("flying", 0.5, 0.4, (0.0, 0.5), ("a", "b"))),
         "gait 'flying' must have a clean cycle boundary (every offset <= duty 0.4), got feet ['b']"),
        (lambda: GaitSchedule(Gait.trot()).request(Gait.biped_walk(), 0.0),
         "gait must have the feet ['FL_foot', 'FR_foot', 'RL_foot', 'RR_foot'], got ['left', 'right']"),
        (lambda: GaitSchedule(Gait.trot(), start=float("nan")), "start must be finite, got nan"),
    ],
)
def test_errors(make, message):
    with pytest.raises(TaskDefinitionError) as excinfo:
        make()
    assert message in str(excinfo.value)

"""Contact events on synthesised measurements: an early and a late touchdown, and the force bound's ramp."""

from __future__ import annotations

import numpy as np
import pytest

from wbc import TaskDefinitionError
from wbc.locomotion import ContactEventDetector, ContactState, Gait, GaitSchedule

DT, RAMP = 0.002, 0.02  # control step and ramp time [s]
FL = 0  # the foot under test; trot period 0.5 s: FL swings over [0, 0.25) of each cycle


def recording(schedule, ts):
    """Normal force [N], height [m], vertical velocity [m/s] per step and foot: as scheduled, except FL's
    second swing lands early (0.70 s instead of 0.75 s), its third late (1.30 s instead of 1.25 s), and a
    scuff at 0.52 s (too early in the swing to count)."""
    stance = np.array([schedule.stance(t) for t in ts])
    fl = stance[:, FL].copy()
    fl[(ts >= 0.70 - 1e-9) & (ts < 0.75)] = True  # early
    fl[(ts >= 1.25 - 1e-9) & (ts < 1.30 - 1e-9)] = False  # late
    force = np.where(stance, 120.0, 0.0)
    force[:, FL] = np.where(fl, 120.0, 0.0)
    force[np.isclose(ts, 0.52), FL] = 60.0  # scuff
    height = np.where(force > 0.0, 0.0, 0.06)
    velocity = np.where(force > 0.0, 0.0, -0.3)
    return force, height, velocity


def run(tolerance=0.0):
    schedule = GaitSchedule(Gait.trot(period=0.5), start=0.0)
    ts = 0.3 + DT * np.arange(700)  # 0.3 s to 1.7 s
    detector = ContactEventDetector(schedule, ts[0], ramp_time=RAMP, force_threshold=30.0, timing_tolerance=tolerance)
    force, height, velocity = recording(schedule, ts)
    return ts, [detector.update(t, f, h, v) for t, f, h, v in zip(ts, force, height, velocity, strict=True)]


def state_at(ts, events, t):
    return events[int(np.argmin(np.abs(ts - t)))]


def test_early_touchdown_is_stance_at_once_and_lifts_on_schedule():
    ts, events = run()
    assert state_at(ts, events, 0.45).state[FL] is ContactState.STANCE
    assert state_at(ts, events, 0.49).state[FL] is ContactState.LIFTING  # one ramp before the lift-off at 0.5
    assert state_at(ts, events, 0.53).state[FL] is ContactState.SWING  # the scuff at 0.52 is ignored
    assert state_at(ts, events, 0.702).state[FL] is ContactState.STANCE  # landed early at 0.70
    assert state_at(ts, events, 0.9).state[FL] is ContactState.STANCE
    final = events[-1]
    assert final.early_touchdowns[FL] == 1
    assert final.touchdown_times[FL][0] == pytest.approx(0.70, abs=DT / 2)
    assert final.liftoff_times[FL][:2] == pytest.approx([0.50, 1.00], abs=DT)  # lifts at the scheduled lift-off
    assert final.early_touchdowns[1:].sum() == 0
    assert final.late_touchdowns[1:].sum() == 0


def test_late_touchdown_descends_until_contact():
    ts, events = run()
    assert state_at(ts, events, 1.24).state[FL] is ContactState.SWING
    for t in (1.26, 1.29):
        e = state_at(ts, events, t)
        assert e.state[FL] is ContactState.DESCENDING  # the schedule says stance, no contact yet
        assert not e.active[FL]
    landed = state_at(ts, events, 1.302)
    assert landed.state[FL] is ContactState.STANCE
    assert landed.active[FL]
    assert events[-1].late_touchdowns[FL] == 1
    assert events[-1].touchdown_times[FL][1] == pytest.approx(1.30, abs=DT / 2)


def test_touchdown_offsets_and_the_timing_tolerance():
    """FL lands 50 ms early, then 50 ms late; the other feet on time (the recording's first step at the schedule)."""
    _, events = run()
    offsets = events[-1].touchdown_offsets
    assert offsets[FL][:2] == pytest.approx([-0.05, 0.05], abs=DT / 2)
    assert all(abs(x) <= DT for foot in offsets[1:] for x in foot)
    for tolerance, counted in ((0.049, 1), (0.051, 0)):  # beyond the tolerance it counts, within it not
        final = run(tolerance)[1][-1]
        assert final.early_touchdowns[FL] == counted and final.late_touchdowns[FL] == counted
        assert final.touchdown_offsets == offsets  # the states and times do not depend on it


def test_the_force_bound_ramps_by_at_most_one_step_share():
    ts, events = run()
    scale = np.array([e.force_scale for e in events])
    assert np.all((scale >= 0.0) & (scale <= 1.0))
    assert np.max(np.abs(np.diff(scale, axis=0))) <= DT / RAMP + 1e-12
    assert np.max(np.abs(np.diff(scale, axis=0))) > 0.5 * DT / RAMP  # it does ramp
    fl = scale[:, FL]
    assert fl[np.argmin(np.abs(ts - 0.49))] == pytest.approx(0.5, abs=DT / RAMP)  # half way down at 0.49
    active = np.array([e.active for e in events])
    states = np.array([[s is ContactState.SWING for s in e.state] for e in events])
    assert not np.any(active & states)
    assert np.all(scale[states] == 0.0)


def test_without_a_ramp_lift_off_is_immediate():
    schedule = GaitSchedule(Gait.trot(period=0.5))
    detector = ContactEventDetector(schedule, 0.3, ramp_time=0.0)
    detector.update(0.49, np.full(4, 100.0), np.zeros(4), np.zeros(4))
    e = detector.update(0.5, np.full(4, 100.0), np.zeros(4), np.zeros(4))
    assert e.state[FL] is ContactState.SWING
    assert e.force_scale[FL] == 0.0


def test_height_and_slow_speed_count_as_contact():
    schedule = GaitSchedule(Gait.trot(period=0.5))
    detector = ContactEventDetector(schedule, 0.0, ramp_time=0.0, height_tolerance=0.005, speed_tolerance=0.05)
    fast = detector.update(0.2, np.zeros(4), np.full(4, 0.003), np.full(4, -0.5))
    assert fast.state[FL] is ContactState.SWING  # near the ground but still falling fast
    slow = detector.update(0.21, np.zeros(4), np.full(4, 0.003), np.full(4, -0.01))
    assert slow.state[FL] is ContactState.STANCE


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: ContactEventDetector("trot"), "schedule must have stance, next_liftoff and next_touchdown methods"),
        (lambda: ContactEventDetector(GaitSchedule(Gait.trot()), ramp_time=-0.1), "ramp_time must be >= 0, got -0.1"),
        (lambda: ContactEventDetector(GaitSchedule(Gait.trot()), force_threshold=0.0), "force_threshold must be > 0"),
        (lambda: ContactEventDetector(GaitSchedule(Gait.trot()), min_swing_share=1.5), "min_swing_share must be <= 1"),
        (lambda: ContactEventDetector(GaitSchedule(Gait.trot()), 1.0).update(0.5, [0] * 4, [0] * 4, [0] * 4),
         "t must not go back in time (previous step 1 s), got 0.5 s"),
    ],
)
def test_errors(make, message):
    with pytest.raises(TaskDefinitionError) as excinfo:
        make()
    assert message in str(excinfo.value)


def test_the_latest_events_are_the_last_update_s_without_advancing():
    """`latest` reads the last update's events (a summary's counts), and reading it changes nothing."""
    schedule = GaitSchedule(Gait.trot(period=0.5), start=0.0)
    ts = 0.3 + DT * np.arange(300)
    detector = ContactEventDetector(schedule, ts[0], ramp_time=RAMP, force_threshold=30.0)
    force, height, velocity = recording(schedule, ts)
    last = None
    for t, f, h, v in zip(ts, force, height, velocity, strict=True):
        last = detector.update(t, f, h, v)
    for _ in range(3):
        latest = detector.latest
        assert latest.t == last.t
        assert latest.state == last.state
        assert np.array_equal(latest.force_scale, last.force_scale)
        assert np.array_equal(latest.early_touchdowns, last.early_touchdowns)
        assert np.array_equal(latest.late_touchdowns, last.late_touchdowns)
        assert latest.touchdown_times == last.touchdown_times


def test_a_gait_switch_is_read_again_with_reschedule():
    """Trot, then a stand asked for at 0.3 s (from the cycle boundary at 0.5 s): a foot in stance whose
    lift-off at 0.5 s was read before the switch does not lift once the detector has read the schedule again."""
    n = 4

    def final_state(reschedule):
        schedule = GaitSchedule(Gait.trot(period=0.5), start=0.0)
        detector = ContactEventDetector(schedule, 0.26, ramp_time=RAMP, force_threshold=30.0)
        ground = np.full(n, 120.0), np.zeros(n), np.zeros(n)
        for t in 0.26 + DT * np.arange(10):  # FL lands at its scheduled 0.25 + (FR, RL in stance)
            detector.update(t, *ground)
        assert schedule.request(Gait.stand(), 0.3) == pytest.approx(0.5)
        if reschedule:
            detector.reschedule(0.3)
        events = [detector.update(t, *ground) for t in 0.3 + DT * np.arange(150)]  # to 0.6 s
        return [e.state[FL] for e in events]

    assert ContactState.LIFTING in final_state(False)  # the stale lift-off at 0.5 s
    assert set(final_state(True)) == {ContactState.STANCE}

"""The walking layer (wbc.walker) without a simulator: measurements made up here drive its contact switching.

* Before the scheduled lift-off the foot's normal-force bound ramps from the
  force it carries to zero, one step's share at a time, and the QP's force
  on it never jumps by more than that share; then its contact leaves the QP
  and its swing task follows a trajectory to Raibert's foothold (checked by
  hand).
* A measured touchdown puts the contact back with its bound ramping up.
* The CoM reference moves at the commanded velocity through its rate limit, on a leash.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

import wbc
from wbc.locomotion import ContactState, Gait
from wbc.robots.legged import stance
from wbc.walker import ACCELERATION_LIMIT, LEASH_M, Walker

DT = 0.001
START = 0.05
RAMP = 0.01


@cache
def go2():
    return wbc.go2()


def walker():
    return Walker(go2(), Gait.trot(0.4, 0.55), start=START, ramp_time=RAMP)


def test_a_lifting_foot_ramps_its_force_to_zero_then_swings():
    w = walker()
    w.set_command(0.3, 0.0, 0.0)
    robot = go2()
    q, v = stance(robot), np.zeros(robot.nv)
    n = len(robot.feet)
    loaded, low = np.full(n, 40.0), np.zeros(n)
    fl = w.contacts[0]
    forces, states, bounds = [], [], []
    k = 0
    while True:
        t = k * DT
        step = w.step(q, v, t, loaded, low, low)
        states.append(step.events.state[0])
        forces.append(step.result.forces.get("FL_foot", np.zeros(3))[2])
        bounds.append(fl.normal_force_bound)
        assert str(step.result.rung.value) == "qp"
        if step.events.state[0] is ContactState.SWING:
            break
        k += 1
        assert t < START + 0.05, "FL never lifted"
    lifting = [i for i, s in enumerate(states) if s is ContactState.LIFTING]
    assert len(lifting) >= RAMP / DT - 1  # the ramp took its steps
    carried = forces[lifting[0] - 1]
    assert carried > 10.0  # non-vacuous: the foot carried weight before the ramp
    share = carried * DT / RAMP
    jumps = np.abs(np.diff(forces[lifting[0] - 1 :]))
    assert np.max(jumps) <= share + 1e-6, (np.max(jumps), share)
    for i in lifting:
        assert forces[i] <= bounds[i] + 1e-6
    # The first swing step keeps the contact at a zero bound: nothing left when it goes at the next.
    assert fl.active and forces[-1] == pytest.approx(0.0, abs=1e-6)
    step = w.step(q, v, (k + 1) * DT, loaded, low, low)
    assert not fl.active and fl.name not in step.result.forces
    # The swing: from the foot to Raibert's foothold by hand: the robot stands still (v = 0) under the
    # command (rate-limited from 0.3 m/s: w.smoothed), so the foot lands k (v - v_cmd) = -v_cmd sqrt(z/g)
    # from its standing place.
    trajectory = w.trajectories[0]
    assert trajectory is not None
    assert 0.0 < w.smoothed[0] < 0.3
    k_raibert = np.sqrt(q[2] / 9.81)
    assert trajectory.touchdown[0] == pytest.approx(w.hips[0, 0] + q[0] - w.smoothed[0] * k_raibert, abs=1e-9)
    assert trajectory.touchdown[0] < w.hips[0, 0] + q[0] - 1e-4  # behind its standing place
    assert trajectory.touchdown[1] == pytest.approx(w.hips[0, 1] + q[1], abs=1e-9)
    assert trajectory.touchdown[2] == 0.0
    assert trajectory.apex == pytest.approx(max(trajectory.liftoff[2], trajectory.touchdown[2]) + w.apex)
    assert w.swing_tasks[0].active and not w.swing_tasks[1].active  # FR stays in stance
    assert np.isfinite(step.swing_targets[0]).all() and np.isnan(step.swing_targets[1]).all()


def test_a_measured_touchdown_puts_the_contact_back_ramping_up():
    w = walker()
    robot = go2()
    q, v = stance(robot), np.zeros(robot.nv)
    n = len(robot.feet)
    loaded, low = np.full(n, 40.0), np.zeros(n)
    k = 0
    while w.contacts[0].active or k * DT < START:
        w.step(q, v, k * DT, loaded, low, low)
        k += 1
    # In the air: no force, high up. Then, past half the swing, the foot touches.
    air = loaded.copy()
    air[[0, 3]] = 0.0
    high = np.where(np.arange(n) < 4, 0.05, 0.0)
    while k * DT < START + 0.14:
        step = w.step(q, v, k * DT, air, high, low)
        k += 1
    assert not w.contacts[0].active
    step = w.step(q, v, k * DT, loaded, low, low)
    assert step.events.state[0] is ContactState.STANCE
    assert w.contacts[0].active
    assert w.contacts[0].normal_force_bound is not None
    assert w.contacts[0].normal_force_bound < 0.2 * w.weight  # ramping up from zero, not there yet
    assert not w.swing_tasks[0].active
    assert step.events.early_touchdowns[0] == 1  # before the scheduled touchdown at START + 0.18


def test_the_com_reference_follows_the_rate_limited_command_on_a_leash():
    w = walker()
    w.set_command(0.5, 0.0, 0.0)
    robot = go2()
    q, v = stance(robot), np.zeros(robot.nv)
    n = len(robot.feet)
    loaded, low = np.full(n, 40.0), np.zeros(n)
    k = 0
    first = w.step(q, v, 0.0, loaded, low, low).com_target.copy()
    while (k + 1) * DT < START - 1e-9:  # standing: the reference holds
        k += 1
        assert np.allclose(w.step(q, v, k * DT, loaded, low, low).com_target, first)
    targets, speeds = [], []
    for _ in range(200):
        k += 1
        targets.append(w.step(q, v, k * DT, loaded, low, low).com_target.copy())
        speeds.append(w.smoothed[0])
    targets = np.array(targets)
    assert np.allclose(np.diff(targets[:, 0]), np.array(speeds[1:]) * DT)  # at the smoothed command
    assert np.allclose(np.diff(speeds), ACCELERATION_LIMIT * DT)  # ramped at the rate limit
    assert np.allclose(targets[:, 1:], first[1:])
    for _ in range(500):
        k += 1
        target = w.step(q, v, k * DT, loaded, low, low).com_target
    assert w.smoothed[0] == pytest.approx(0.5)
    assert target[0] - first[0] == pytest.approx(LEASH_M, abs=1e-3)  # the robot did not move: it waits


def test_the_walkers_kept_touchdowns_are_the_schedules():
    """The next touchdowns the walker keeps between steps equal the schedule's at every step, across a gait change."""
    w = walker()
    for k in range(1500):
        t = k * DT
        if k == 700:
            w.request(Gait.walk(0.8, 0.75), t)
        np.testing.assert_array_equal(w._next_touchdowns(t), w.schedule.next_touchdown(t))


def test_the_bounds_orientation_target_pitches_on_its_plan_then_returns_level():
    """Before the bound's entry the target is level; in the bound it is the plan's pitch with its lead
    (kp delta = kd omega + alpha, the orbit by plan_bound_pitch computed here); after a switch to the trot
    it goes back to level over BOUND_EXIT_S, every step continuous."""
    import pinocchio as pin

    from wbc.locomotion import plan_bound_pitch
    from wbc.walker import BOUND_ENTRY_S, BOUND_EXIT_S, BOUND_PITCH_SHARE

    start = 0.4
    w = Walker(go2(), Gait.bound(0.4, 0.55), start=start, ramp_time=RAMP)
    w.set_command(0.2, 0.0, 0.0)
    plan = plan_bound_pitch(Gait.bound(0.4, 0.55), start, *w.bound_body, speed=0.2, pitch_share=BOUND_PITCH_SHARE)
    robot = go2()
    q, v = stance(robot), np.zeros(robot.nv)
    n = len(robot.feet)
    loaded, low = np.full(n, 40.0), np.zeros(n)
    task = w.orientation_task
    pitches, times = [], []
    switch = None
    for k in range(1700):
        t = k * DT
        if k == 1000:
            switch = w.request(Gait.trot(0.4, 0.55), t)
        w.step(q, v, t, loaded, low, low)
        pitches.append(pin.rpy.matrixToRpy(task.target)[1])
        times.append(t)
        if start <= t < (switch if switch is not None else 1.0):
            theta, omega, alpha = plan(t)[0]
            assert pitches[-1] == pytest.approx(theta + (task.kd * omega + alpha) / task.kp, abs=1e-9)
    pitches, times = np.array(pitches), np.array(times)
    assert np.all(pitches[times < start - BOUND_ENTRY_S - DT] == 0.0)
    assert switch == pytest.approx(1.2)
    assert np.all(np.abs(pitches[times >= switch + BOUND_EXIT_S]) < 1e-12)
    assert np.abs(pitches[(times > start) & (times < switch)]).max() > 0.1  # it does pitch
    assert np.abs(np.diff(pitches)).max() < 0.02  # no jump at the entry, the start, the switch or the end


def test_a_bound_asked_for_while_trotting_starts_after_a_stand():
    """The bound's pitch entry needs four feet down: from the trot it starts BOUND_STAND_S after the trot's cycle ends."""
    from wbc.walker import BOUND_STAND_S

    w = walker()  # the trot from START, 0.4 s cycles
    start = w.request(Gait.bound(0.4, 0.55), 0.2)
    boundary = START + 0.4
    assert start == pytest.approx(boundary + BOUND_STAND_S)
    assert w.schedule.gait(boundary + 0.01).name == "stand"
    assert w.schedule.gait(start + 0.01).name == "bound"
    assert w.request(Gait.trot(0.4, 0.55), start + 0.5) == pytest.approx(start + 0.8)  # back: no stand

"""The biped walker's logic on synthetic measurements (no simulator): schedule, ramps, swings, DCM feedback."""

from __future__ import annotations

import math

import numpy as np
import pytest

import wbc
from wbc.biped_walker import BipedWalker
from wbc.locomotion import ContactState, Side
from wbc.robots.legged import stance


@pytest.fixture(scope="module")
def robot():
    return wbc.g1()


def test_footsteps_match_the_schedule(robot):
    walker = BipedWalker(robot, (0.3, 0.0, 0.0), n_steps=5)
    assert len(walker.steps) == 6  # made even: the gait ends on a whole cycle
    assert [s.side for s in walker.steps[:2]] == [Side.LEFT, Side.RIGHT]
    for step in walker.steps:
        i = 0 if step.side is Side.LEFT else 1
        assert walker.schedule.next_liftoff(step.t_liftoff - 1e-3)[i] == pytest.approx(step.t_liftoff)
        assert walker.schedule.next_touchdown(step.t_liftoff + 1e-3)[i] == pytest.approx(step.t_touchdown)
    assert walker.steps[0].t_liftoff == pytest.approx(walker.start)
    lengths = np.diff([s.x for s in walker.steps])
    assert np.allclose(lengths[1:], 0.3 * walker.T)  # each step advances the walking frame by v T
    assert walker.schedule.stance(walker.steps[-1].t_touchdown + 5.0).all()  # standing after the last step


def test_an_odd_footstep_list_ends_on_a_step_in_place(robot):
    walker = BipedWalker(robot, footsteps=[("left", 0.15, 0.12, 0.0), ("right", 0.3, -0.12, 0.0), ("left", 0.45, 0.12, 0.0)])
    assert len(walker.steps) == 4
    assert walker.steps[-1].side is Side.RIGHT and walker.steps[-1].x == pytest.approx(0.3)


def test_a_sole_is_ramped_off_swung_flat_to_its_step_and_added_back_at_the_measured_touchdown(robot):
    walker = BipedWalker(robot, (0.2, 0.0, 0.1), n_steps=4, ramp_time=0.04)
    q, v = stance(robot), np.zeros(robot.nv)
    dt, t = 0.01, 0.0
    loaded, ground = np.full(2, 160.0), np.zeros(2)
    scales, states = [], []
    while t < walker.start - 1e-9:
        out = walker.step(q, v, t, loaded, ground, np.zeros(2))
        scales.append(walker.contacts[0].normal_force_bound)
        states.append(out.events.state[0])
        t = round(t + dt, 6)
    assert ContactState.LIFTING in states
    ramp = [s for s, st in zip(scales, states, strict=True) if st is ContactState.LIFTING]
    assert all(a >= b for a, b in zip(ramp, ramp[1:], strict=False)) and ramp[-1] < ramp[0]
    assert out.result.forces and np.isfinite(out.result.tau).all()
    # the left foot measured in the air: it swings
    air, height = np.array([0.0, 160.0]), np.array([0.03, 0.0])
    out = walker.step(q, v, t, air, height, np.zeros(2))
    # one step in the QP at a zero bound (the foot's force cannot step), then the contact leaves it
    assert out.events.state[0] is ContactState.SWING and walker.contacts[0].active
    assert walker.contacts[0].normal_force_bound == 0.0
    assert not walker.swing_tasks[0].active
    t = round(t + dt, 6)
    out = walker.step(q, v, t, air, height, np.zeros(2))
    assert out.events.state[0] is ContactState.SWING and not walker.contacts[0].active
    step = walker.steps[0]
    trajectory = walker.trajectories[0]
    assert trajectory.touchdown[:2] == pytest.approx([step.x, step.y])
    assert trajectory.t_touchdown == pytest.approx(step.t_touchdown)
    assert walker.swing_tasks[0].active and walker.sole_tasks[0].active
    R = walker.sole_tasks[0].target  # flat, at the yaw plan's (the swing's start: the sole's own)
    assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(walker.yaw_plan.sole(Side.LEFT, t)[0]) and R[2, 2] == pytest.approx(1.0)
    assert not walker.swing_tasks[1].active  # the stance foot has no swing rows
    # an early touchdown, measured (force on the sole) after the minimum swing share: contact back, ramping up
    out = walker.step(q, v, step.t_touchdown - 0.11, air, height, np.zeros(2))
    R = walker.sole_tasks[0].target  # turning to the step's yaw over the swing
    yaw = math.atan2(R[1, 0], R[0, 0])
    assert 0.0 < yaw < step.yaw and yaw == pytest.approx(walker.yaw_plan.sole(Side.LEFT, step.t_touchdown - 0.11)[0])
    R = walker.orientation_task.target  # the pelvis midway between the soles' planned yaws
    assert math.atan2(R[1, 0], R[0, 0]) == pytest.approx(0.5 * yaw) and out.yaw_target == pytest.approx(0.5 * yaw)
    out = walker.step(q, v, step.t_touchdown - 0.1, np.array([120.0, 160.0]), np.zeros(2), np.zeros(2))
    assert out.events.state[0] is ContactState.STANCE and walker.contacts[0].active
    assert 0.0 < walker.contacts[0].force_scale < 1.0
    assert out.events.early_touchdowns[0] == 1
    assert not walker.swing_tasks[0].active and not walker.sole_tasks[0].active


def test_dcm_feedback_sets_the_lip_acceleration_with_the_cop_in_the_soles(robot):
    walker = BipedWalker(robot, (0.0, 0.0, 0.0), n_steps=2)
    q, v = stance(robot), np.zeros(robot.nv)
    walker.step(q, v, 0.0, np.full(2, 160.0), np.zeros(2), np.zeros(2))  # plans from the measured CoM
    v = v.copy()
    v[0] = 0.1  # the base (and CoM) moving forward: the DCM ahead of its plan
    out = walker.step(q, v, 0.01, np.full(2, 160.0), np.zeros(2), np.zeros(2))
    error = out.dcm - out.dcm_ref
    assert error[0] > 0.01
    com = walker.controller.last_state.com if walker.controller.last_state is not None else None
    ref = walker.plan(0.01)
    expected = out.dcm_ref - ref.dcm_velocity / walker.omega + (1.0 + walker.dcm_gain / walker.omega) * error
    support = walker.support([True, True])
    assert out.cop_cmd == pytest.approx(support.closest_point(expected), abs=1e-9)
    assert support.signed_distance(out.cop_cmd) <= 1e-9
    a = walker.com_task.target_acceleration
    c = com if com is not None else out.com_target
    assert a[:2] == pytest.approx(walker.omega**2 * (c[:2] - out.cop_cmd), abs=1e-6)
    assert a[0] < 0.0 and a[2] == 0.0  # braking


def test_a_standing_walker_steps_when_its_capture_point_leaves_the_soles(robot):
    from wbc.locomotion import StepLimits
    from wbc.locomotion.step_recovery import StepRecoveryPolicy

    q, v = stance(robot), np.zeros(robot.nv)
    loaded, ground = np.full(2, 160.0), np.zeros(2)
    still = BipedWalker(robot, footsteps=())
    for k in range(3):
        still.step(q, v, 0.01 * k, loaded, ground, np.zeros(2))
    assert still.steps == () and still.steps_taken == 0 and still.schedule.stance(10.0).all()
    walker = BipedWalker(robot, footsteps=())
    c = walker.contacts[0]
    limits = StepLimits(foot_separation=walker.limits.foot_separation, max_step_length=0.45, max_lateral_step=0.2,
                        max_yaw_step=0.0, min_gap=walker.limits.min_gap)
    walker.recovery = StepRecoveryPolicy(walker.omega, limits, c.half_length, c.half_width, shift_time=0.05,
                                         swing_time=0.25)
    out = walker.step(q, v, 0.0, loaded, ground, np.zeros(2))
    assert walker.recovery_steps == []  # standing still: the capture point over the soles
    v = v.copy()
    v[0] = 0.8  # pushed forward: the capture point beyond the soles' toes
    out = walker.step(q, v, 0.01, loaded, ground, np.zeros(2))
    assert out.dcm[0] > walker.sole_pose(1)[0] + c.half_length
    assert len(walker.recovery_steps) == 1 and walker.steps == tuple(walker.recovery_steps)
    step = walker.steps[0]
    assert step.t_liftoff == pytest.approx(0.06) and step.x > out.dcm[0]  # ahead of the capture point, at once
    out = walker.step(q, v, 0.03, loaded, ground, np.zeros(2))  # its force ramps off; the CoP on the right sole only
    assert out.events.state[0] is ContactState.LIFTING and out.events.state[1] is ContactState.STANCE
    right = walker.support([False, True])
    assert right.signed_distance(out.cop_cmd) <= 1e-9


def test_a_sideways_push_holds_the_cop_beyond_the_soles_sides_and_steps_the_far_foot_in(robot):
    from wbc.locomotion import StepLimits
    from wbc.locomotion.lateral_recovery import LateralRecovery
    from wbc.locomotion.step_recovery import StepRecoveryPolicy

    q, v = stance(robot), np.zeros(robot.nv)
    loaded, ground = np.full(2, 160.0), np.zeros(2)
    walker = BipedWalker(robot, footsteps=())
    c = walker.contacts[0]
    limits = StepLimits(foot_separation=walker.limits.foot_separation, max_step_length=0.45, max_lateral_step=0.2,
                        max_yaw_step=0.0, min_gap=walker.limits.min_gap)
    m = 0.01  # the soles as the CoP clip sees them
    walker.recovery = StepRecoveryPolicy(walker.omega, limits, c.half_length - m, c.half_width - m, shift_time=0.05,
                                         swing_time=0.25, alternate_within=1.0,
                                         lateral=LateralRecovery(gap=0.08, swing_time=0.2, hold_width=0.04))
    walker.step(q, v, 0.0, loaded, ground, np.zeros(2))
    plain, held = walker.support([True, True]), walker.support([True, True], 0.04)
    span = [np.ptp(p.vertices, axis=0) for p in (plain, held)]
    assert span[1] == pytest.approx(span[0] + [0.0, 0.08])  # 4 cm wider on each side, no longer
    v = v.copy()
    v[1] = 0.6  # pushed to the left: the capture point past the left sole's outer side
    out = walker.step(q, v, 0.01, loaded, ground, np.zeros(2))
    left = walker.sole_pose(0)
    assert out.dcm[1] > left[1] + c.half_width
    assert held.signed_distance(out.cop_cmd) <= 1e-9 < plain.signed_distance(out.cop_cmd)  # a CMP beyond the side
    assert len(walker.recovery_steps) == 1
    step = walker.recovery_steps[0]
    assert step.side is Side.RIGHT and step.y == pytest.approx(left[1] - 0.08)  # the far foot, in beside the left
    assert step.t_touchdown - step.t_liftoff == pytest.approx(0.2)
    assert walker.com_task.target[2] == pytest.approx(walker.com_height)  # not lowered

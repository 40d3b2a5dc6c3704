"""Footstep planning: straight, sideways and turning walks within the limits; the CSV file's checks."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from wbc import TaskDefinitionError
from wbc.locomotion import DcmPlan, Side, StepLimits, dcm_steps, footsteps_from_csv, plan_footsteps
from wbc.locomotion.footsteps import relative

LIMITS = StepLimits(foot_separation=0.2, max_step_length=0.3, max_lateral_step=0.1, max_yaw_step=0.3, min_gap=0.12)
LEFT0, RIGHT0 = np.array([0.0, 0.1, 0.0]), np.array([0.0, -0.1, 0.0])


def stance_offsets(steps):
    """Each step's (dx, dy, dyaw) in the frame of the other foot's latest sole."""
    soles = {Side.LEFT: LEFT0, Side.RIGHT: RIGHT0}
    out = []
    for step in steps:
        out.append((step.side, relative(soles[step.side.other], step.pose)))
        soles[step.side] = step.pose
    return out


def test_straight_walking_by_hand():
    steps = plan_footsteps([0.4, 0.0, 0.0], 4, step_duration=0.5, double_support=0.1, limits=LIMITS)
    assert [s.side for s in steps] == [Side.LEFT, Side.RIGHT, Side.LEFT, Side.RIGHT]
    np.testing.assert_allclose([s.pose for s in steps], [[0.2, 0.1, 0], [0.4, -0.1, 0], [0.6, 0.1, 0], [0.8, -0.1, 0]])
    np.testing.assert_allclose([(s.t_liftoff, s.t_touchdown) for s in steps], [(0.1, 0.5), (0.6, 1.0), (1.1, 1.5), (1.6, 2.0)])


def test_step_length_is_clipped():
    steps = plan_footsteps([2.0, 0.0, 0.0], 3, step_duration=0.5, limits=LIMITS)
    np.testing.assert_allclose([s.x for s in steps], [0.3, 0.6, 0.9])


@pytest.mark.parametrize("vy", [0.15, -0.15])
def test_sideways_the_leading_foot_first(vy):
    steps = plan_footsteps([0.0, vy, 0.0], 4, step_duration=0.4, limits=LIMITS)
    leading = Side.LEFT if vy > 0 else Side.RIGHT
    assert steps[0].side is leading
    lateral = [side.sign * d[1] for side, d in stance_offsets(steps)]
    np.testing.assert_allclose(lateral, [0.26, 0.14, 0.26, 0.14])  # w + vy T opening, w - vy T closing
    np.testing.assert_allclose([s.y for s in steps][-1], (0.1 if leading is Side.RIGHT else -0.1) + 4 * vy * 0.4)


def test_lateral_speed_is_clipped_so_the_closing_step_keeps_the_gap():
    steps = plan_footsteps([0.0, 1.0, 0.0], 4, step_duration=0.4, limits=LIMITS)
    lateral = [side.sign * d[1] for side, d in stance_offsets(steps)]
    np.testing.assert_allclose(lateral, [0.28, 0.12, 0.28, 0.12])  # min(max_lateral_step, w - min_gap) = 0.08


def test_turning_in_place_within_the_yaw_limit():
    steps = plan_footsteps([0.0, 0.0, 2.0], 6, step_duration=0.5, limits=LIMITS)
    assert steps[0].side is Side.LEFT  # turning left: the left foot opens first
    offsets = [d for _, d in stance_offsets(steps)]
    np.testing.assert_allclose([d[2] for d in offsets], 0.3)  # 2 rad/s * 0.5 s clipped to 0.3 rad per step
    np.testing.assert_allclose(steps[-1].yaw, 1.8)
    for step in steps:  # the soles stay on a circle of radius w/2 about the start
        assert math.hypot(step.x, step.y) == pytest.approx(0.1)


@settings(max_examples=60, deadline=None)
@given(
    vx=st.floats(-1.0, 1.0), vy=st.floats(-0.6, 0.6), wz=st.floats(-1.5, 1.5), first=st.sampled_from([None, *Side])
)
def test_planned_steps_never_cross_and_stay_in_reach(vx, vy, wz, first):
    steps = plan_footsteps([vx, vy, wz], 8, step_duration=0.5, limits=LIMITS, first=first)
    soles = {Side.LEFT: LEFT0, Side.RIGHT: RIGHT0}
    for k, step in enumerate(steps):
        assert step.side is (steps[0].side if k % 2 == 0 else steps[0].side.other)
        assert LIMITS.violation(step.side, soles[step.side.other], step.pose) is None
        soles[step.side] = step.pose


def test_dcm_steps_walk_through_the_stance_soles():
    steps = plan_footsteps([0.4, 0.0, 0.0], 3, step_duration=0.5, double_support=0.1, limits=LIMITS)
    initial, cops = dcm_steps(steps, LEFT0, RIGHT0)
    np.testing.assert_allclose(initial, [0.0, 0.0])
    np.testing.assert_allclose(cops, [[0.0, -0.1], [0.2, 0.1], [0.4, -0.1], [0.5, 0.0]])
    plan = DcmPlan.plan(cops, [0.5, 0.5, 0.5, 1.0], com_height=0.7, double_support=0.1, initial_cop=initial)
    for step, stance in zip(steps, cops, strict=False):  # the CoP is on the stance sole at lift-off
        np.testing.assert_allclose(plan(step.t_liftoff).cop, stance, atol=1e-12)


def write(tmp_path, text):
    path = tmp_path / "steps.csv"
    path.write_text(text)
    return path


def test_csv_round_trip_in_the_world(tmp_path):
    path = write(tmp_path, "side,x,y,yaw\nleft,0.2,0.1,0.0\nright,0.4,-0.1,0.0\n\nleft,0.6,0.12,0.1\n")
    steps = footsteps_from_csv(path, step_duration=0.5, double_support=0.1, limits=LIMITS, origin=[1.0, 2.0, math.pi / 2])
    assert [s.side for s in steps] == [Side.LEFT, Side.RIGHT, Side.LEFT]
    np.testing.assert_allclose(steps[0].pose, [1.0 - 0.1, 2.0 + 0.2, math.pi / 2])
    np.testing.assert_allclose([s.t_touchdown for s in steps], [0.5, 1.0, 1.5])


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("side,x,y\nleft,0.2,0.1\n", "line 1: the header must be side,x,y,yaw, got side,x,y"),
        ("", "line 1: the header must be side,x,y,yaw, got an empty file"),
        ("side,x,y,yaw\n", "no steps after the header"),
        ("side,x,y,yaw\nleft,0.2,0.1,0\ncentre,0.4,0,0\n", "line 3: unknown side 'centre', expected 'left' or 'right'"),
        ("side,x,y,yaw\nleft,0.2,0.1\n", "line 2: expected 4 fields side,x,y,yaw, got 3"),
        ("side,x,y,yaw\nleft,0.2,abc,0\n", "line 2: x, y, yaw must be numbers [m, m, rad], got 0.2,abc,0"),
        ("side,x,y,yaw\nleft,0.2,nan,0\n", "line 2: x, y, yaw must be finite"),
        ("side,x,y,yaw\nleft,0.2,0.1,0\nleft,0.4,0.1,0\n", "line 3: two left steps in a row, expected the feet to alternate"),
        ("side,x,y,yaw\nleft,0.2,-0.15,0\n",
         "line 2: the left foot crosses the right foot: -0.05 m to its left, expected >= min_gap 0.12 m"),
        ("side,x,y,yaw\nleft,0.5,0.1,0\n", "line 2: step beyond reach: |dx| = 0.5 m, expected <= max_step_length 0.3 m"),
        ("side,x,y,yaw\nleft,0.1,0.35,0\n",
         "line 2: step beyond reach: lateral offset 0.45 m, expected within max_lateral_step 0.1 m"),
        ("side,x,y,yaw\nright,0.1,-0.1,0.5\n", "line 2: step beyond reach: |dyaw| = 0.5 rad, expected <= max_yaw_step 0.3"),
    ],
)
def test_csv_errors_name_the_line_and_the_problem(tmp_path, text, message):
    path = write(tmp_path, text)
    with pytest.raises(TaskDefinitionError) as excinfo:
        footsteps_from_csv(path, step_duration=0.5, limits=LIMITS)
    assert message in str(excinfo.value)
    assert str(path) in str(excinfo.value)
    assert "\n" not in str(excinfo.value)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: footsteps_from_csv("/nonexistent/steps.csv", step_duration=0.5), "cannot read the footstep file"),
        (lambda: plan_footsteps([0.1, 0.0], 2, step_duration=0.5), "command must have shape (3,), got shape (2,)"),
        (lambda: plan_footsteps([0.1, 0, 0], 0, step_duration=0.5), "n_steps must be an integer >= 1, got 0"),
        (lambda: plan_footsteps([0.1, 0, 0], 2, step_duration=0.5, double_support=0.5),
         "double_support must be < step_duration 0.5 s, got 0.5"),
        (lambda: StepLimits(foot_separation=0.2, min_gap=0.3), "min_gap must be <= 0.2, got 0.3"),
        (lambda: StepLimits(max_step_length=0.0), "max_step_length must be > 0, got 0"),
        (lambda: StepLimits(max_yaw_step=-0.1), "max_yaw_step must be >= 0, got -0.1"),
    ],
)
def test_errors(make, message):
    with pytest.raises(TaskDefinitionError) as excinfo:
        make()
    assert message in str(excinfo.value)

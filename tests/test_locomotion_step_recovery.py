"""The recovery step's decision by hand (which foot, where: the LIP's prediction, the clip) and its contact schedule."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbc.exceptions import TaskDefinitionError
from wbc.locomotion import Footstep, Side, StepLimits
from wbc.locomotion.step_recovery import StepRecoveryPolicy
from wbc.locomotion.step_schedule import StepSchedule

LEFT, RIGHT = np.array([0.0, 0.1, 0.0]), np.array([0.0, -0.1, 0.0])
LIMITS = StepLimits(foot_separation=0.2, max_step_length=0.4, max_lateral_step=0.15, max_yaw_step=0.0, min_gap=0.15)


def policy(**kw):
    return StepRecoveryPolicy(3.0, LIMITS, 0.1, 0.05, shift_time=0.05, swing_time=0.25, **kw)


def test_no_step_while_the_capture_point_is_over_the_soles():
    assert policy().decide(1.0, [0.05, 0.12], LEFT, RIGHT) is None
    assert policy().decide(1.0, [0.0, 0.0], LEFT, RIGHT) is None  # between the feet: the hull holds it
    assert policy(margin=0.02).decide(1.0, [0.09, 0.0], LEFT, RIGHT) is not None  # within 2 cm of the edge


def test_a_frontal_step_lands_at_the_predicted_capture_point():
    xi = np.array([0.13, 0.0])
    decision = policy().decide(2.0, xi, LEFT, RIGHT)
    step = decision.step
    assert step.side is Side.LEFT  # the capture point's lateral side (ties go left)
    assert step.t_liftoff == pytest.approx(2.05) and step.t_touchdown == pytest.approx(2.3)
    p = np.array([0.1, -0.05])  # the stance (right) sole's point nearest the capture point
    expected = p + math.exp(3.0 * 0.3) * (xi - p)
    assert decision.capture_at_touchdown == pytest.approx(expected)
    assert not decision.clipped
    assert [step.x, step.y, step.yaw] == pytest.approx([*expected, 0.0])


def test_the_step_is_clipped_to_reach_and_never_crosses():
    decision = policy().decide(0.0, [0.0, 0.3], LEFT, RIGHT)  # far left: the left foot, at most 0.35 from the right
    assert decision.step.side is Side.LEFT and decision.clipped
    assert decision.step.y == pytest.approx(-0.1 + 0.2 + 0.15)
    assert decision.capture_at_touchdown[1] > decision.step.y
    decision = policy().decide(0.0, [0.6, -0.16], LEFT, RIGHT)  # far ahead, right of the right foot: the right foot
    assert decision.step.side is Side.RIGHT and decision.clipped
    assert decision.step.x == pytest.approx(0.4)  # the step's length limit, from the stance (left) sole
    assert LIMITS.violation(Side.RIGHT, LEFT, decision.step.pose) is None


def test_the_landing_is_in_the_stance_soles_frame_and_its_offset_beyond_the_capture_point():
    yaw = 0.5
    c, s = math.cos(yaw), math.sin(yaw)
    left, right = np.array([-0.1 * s, 0.1 * c, yaw]), np.array([0.1 * s, -0.1 * c, yaw])
    decision = policy(offset=0.02).decide(0.0, [0.15 * c, 0.15 * s], left, right)  # ahead along the heading
    assert decision.step.yaw == pytest.approx(yaw)  # parallel to the stance sole
    p, q = decision.capture_at_touchdown, decision.step.pose[:2]
    assert np.linalg.norm(q - p) == pytest.approx(0.02)  # beyond it by the offset, away from the stance sole
    assert np.linalg.norm(q - right[:2]) > np.linalg.norm(p - right[:2])


def test_the_retarget_with_no_time_left_is_the_capture_point_itself():
    landing, predicted, _ = policy().landing([0.2, 0.2], Side.LEFT, RIGHT, 0.0)
    assert predicted == pytest.approx([0.2, 0.2]) and landing[:2] == pytest.approx([0.2, 0.2])
    landing, predicted, _ = policy(landing_time=0.1).landing([0.2, 0.2], Side.LEFT, RIGHT, 0.0)
    p = np.array([0.1, -0.05])
    assert predicted == pytest.approx(p + math.exp(0.3) * (np.array([0.2, 0.2]) - p))


def test_bad_settings_are_refused():
    with pytest.raises(TaskDefinitionError, match="swing_time"):
        StepRecoveryPolicy(3.0, LIMITS, 0.1, 0.05, swing_time=0.0)
    with pytest.raises(TaskDefinitionError, match="margin"):
        StepRecoveryPolicy(3.0, LIMITS, 0.1, 0.05, margin=-0.01)


def test_the_schedule_of_explicit_steps():
    steps = (Footstep(Side.LEFT, 0.3, 0.1, 0.0, 1.0, 1.3), Footstep(Side.RIGHT, 0.3, -0.1, 0.0, 1.4, 1.7))
    schedule = StepSchedule(steps)
    assert schedule.stance(0.9).tolist() == [True, True]
    assert schedule.stance(1.0).tolist() == [False, True] and schedule.stance(1.3).tolist() == [True, True]
    assert schedule.stance(1.5).tolist() == [True, False]
    assert schedule.next_liftoff(0.5).tolist() == [1.0, 1.4]
    assert schedule.next_liftoff(1.0).tolist() == [math.inf, 1.4]
    assert schedule.next_touchdown(1.35).tolist() == [math.inf, 1.7]
    assert schedule.t_end == 1.7 and StepSchedule(()).stance(5.0).all()
    with pytest.raises(TaskDefinitionError, match="before its previous step lands"):
        StepSchedule((steps[0], Footstep(Side.LEFT, 0.5, 0.1, 0.0, 1.2, 1.5)))


def test_a_step_right_after_a_recovery_step_is_the_other_foots():
    # The left foot landed far left at 1.0 s and the capture point is still beyond it: stepping the left foot again
    # would hold the CoP on the right sole; the right foot, unloaded, steps towards it instead (never crossing).
    left = np.array([0.0, 0.35, 0.0])
    landed = Footstep(Side.LEFT, 0.0, 0.35, 0.0, 0.75, 1.0)
    xi = [0.0, 0.45]
    assert policy().decide(1.05, xi, left, RIGHT, landed).step.side is Side.LEFT  # alternate_within 0: as before
    decision = policy(alternate_within=0.5).decide(1.05, xi, left, RIGHT, landed)
    assert decision.step.side is Side.RIGHT
    assert decision.step.y == pytest.approx(0.35 - LIMITS.min_gap)  # as far towards it as the gap lets it
    assert LIMITS.violation(Side.RIGHT, left, decision.step.pose) is None
    late = policy(alternate_within=0.5).decide(1.6, xi, left, RIGHT, landed)  # pushed again later: its own side
    assert late.step.side is Side.LEFT
    with pytest.raises(TaskDefinitionError, match="alternate_within"):
        policy(alternate_within=-1.0)

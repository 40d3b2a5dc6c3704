"""The sideways push's sequence by hand: the hold, the far foot's step in, the near foot's step out, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbc.exceptions import TaskDefinitionError
from wbc.locomotion import Side, StepLimits
from wbc.locomotion.lateral_recovery import LateralRecovery, step_in
from wbc.locomotion.step_recovery import StepRecoveryPolicy

LEFT, RIGHT = np.array([0.0, 0.1, 0.0]), np.array([0.0, -0.1, 0.0])
LIMITS = StepLimits(foot_separation=0.2, max_step_length=0.4, max_lateral_step=0.15, max_yaw_step=0.0, min_gap=0.15)
SEQUENCE = LateralRecovery(gap=0.08, swing_time=0.2, hold_width=0.04, cmp_width=0.03)


def policy(lateral=SEQUENCE, **kw):
    return StepRecoveryPolicy(3.0, LIMITS, 0.1, 0.05, shift_time=0.05, swing_time=0.25, alternate_within=1.0,
                              lateral=lateral, **kw)


def test_the_far_foot_steps_in_beside_the_near_sole_keeping_its_place_along_it():
    pose = step_in([0.02, 0.16], Side.LEFT, LEFT, np.array([0.03, -0.1, 0.0]), 0.05, 0.08)
    assert pose == pytest.approx([0.03, 0.1 - 0.08, 0.0])
    pose = step_in([0.0, -0.2], Side.RIGHT, RIGHT, LEFT, 0.05, 0.08)  # mirrored
    assert pose == pytest.approx([0.0, -0.1 + 0.08, 0.0])


def test_the_step_in_is_in_the_near_soles_frame():
    yaw = 0.4
    c, s = math.cos(yaw), math.sin(yaw)
    near, far = np.array([-0.1 * s, 0.1 * c, yaw]), np.array([0.1 * s + 0.02 * c, -0.1 * c + 0.02 * s, yaw])
    capture = near[:2] + 0.07 * np.array([-s, c])  # 7 cm outwards across the near sole
    pose = step_in(capture, Side.LEFT, near, far, 0.05, 0.08)
    expected = near[:2] + 0.02 * np.array([c, s]) - 0.08 * np.array([-s, c])
    assert pose[:2] == pytest.approx(expected) and pose[2] == pytest.approx(yaw)


@pytest.mark.parametrize(("capture", "far"), [
    ([0.0, 0.14], RIGHT),  # over the near sole (4 cm out of its centre, inside its 5 cm half width)
    ([0.2, 0.0], RIGHT),  # ahead: not sideways
    ([0.0, 0.2], np.array([0.0, 0.015, 0.0])),  # the soles already within the gap and 1 cm
])
def test_no_step_in_unless_the_push_is_sideways_past_the_near_sole(capture, far):
    assert step_in(capture, Side.LEFT, LEFT, far, 0.05, 0.08) is None


def test_a_sideways_push_is_held_the_far_foot_steps_in_then_the_near_foot_out():
    p = policy()
    first = p.decide(1.0, [0.0, 0.17], LEFT, RIGHT)  # 2 cm past the left sole's side
    assert first.inward and first.lateral and first.step.side is Side.RIGHT
    assert first.step.pose == pytest.approx([0.0, 0.02, 0.0])
    assert first.step.t_liftoff == pytest.approx(1.05) and first.step.t_touchdown == pytest.approx(1.25)
    right = first.step.pose
    # the right sole landed; the capture point is still past the left sole: the left foot steps out at once
    out = p.decide(1.3, [0.0, 0.17], LEFT, right, first.step, after_inward=True)
    assert out.step.side is Side.LEFT and out.lateral and not out.inward
    assert out.step.t_touchdown - out.step.t_liftoff == pytest.approx(0.2)  # the sequence's swing
    q = np.array([0.0, right[1] + 0.05])  # the CoP on the right sole, its edge nearest the capture point
    predicted = q + math.exp(3.0 * 0.25) * (np.array([0.0, 0.17]) - q)
    assert out.capture_at_touchdown == pytest.approx(predicted)
    assert out.step.y == pytest.approx(min(predicted[1], right[1] + 0.2 + 0.15))  # then clipped to the reach


def test_the_hold_waits_while_the_capture_point_is_within_its_wider_soles():
    p = policy()
    narrow = np.array([0.0, 0.06, 0.0])  # the right foot already in beside the left: no step in
    assert p.decide(1.0, [0.0, 0.17], LEFT, narrow) is None  # 2 cm past the side, within the 4 cm of the hold
    assert p.decide(1.0, [0.0, 0.2], LEFT, narrow).step.side is Side.LEFT  # past it: the left foot steps out
    assert policy(lateral=None).decide(1.0, [0.0, 0.17], LEFT, narrow).step.side is Side.LEFT  # no hold without it


def test_a_frontal_push_takes_the_usual_step():
    xi = np.array([0.13, 0.0])
    with_it, without = policy().decide(2.0, xi, LEFT, RIGHT), policy(lateral=None).decide(2.0, xi, LEFT, RIGHT)
    assert not with_it.lateral and with_it.step == without.step


def test_the_held_soles_are_wider_sideways_only():
    p = policy()
    assert p.needed([0.0, 0.17], [LEFT, RIGHT]) and not p.needed([0.0, 0.17], [LEFT, RIGHT], held=True)
    assert p.needed([0.12, 0.0], [LEFT, RIGHT], held=True)  # 2 cm past the toes: as without the hold


@pytest.mark.parametrize(("kw", "needle"), [
    ({"gap": 0.0, "swing_time": 0.2}, "gap"),
    ({"gap": 0.08, "swing_time": -0.1}, "swing_time"),
    ({"gap": 0.08, "swing_time": 0.2, "hold_width": -0.01}, "hold_width"),
    ({"gap": 0.08, "swing_time": 0.2, "cmp_width": float("nan")}, "cmp_width"),
])
def test_bad_sequence_parameters_are_refused(kw, needle):
    with pytest.raises(TaskDefinitionError, match=needle):
        LateralRecovery(**kw)


def test_the_policy_refuses_a_sequence_without_alternation_or_of_the_wrong_type():
    with pytest.raises(TaskDefinitionError, match="alternate_within"):
        StepRecoveryPolicy(3.0, LIMITS, 0.1, 0.05, lateral=SEQUENCE)
    with pytest.raises(TaskDefinitionError, match="LateralRecovery"):
        StepRecoveryPolicy(3.0, LIMITS, 0.1, 0.05, alternate_within=1.0, lateral=0.08)
    with pytest.raises(TaskDefinitionError, match="gap"):
        step_in([0.0, 0.2], Side.LEFT, LEFT, RIGHT, 0.05, 0.0)

"""The one contact-switching part both walkers use: a ramp in, a ramp out, one step at a zero bound, then off."""

from __future__ import annotations

import pytest

import wbc
from wbc.contact_switching import Switch, switch_contact
from wbc.locomotion import ContactState

STANCE, LIFTING, SWING, DESCENDING = (ContactState.STANCE, ContactState.LIFTING, ContactState.SWING,
                                      ContactState.DESCENDING)


@pytest.fixture
def foot():
    robot = wbc.go2()
    stack = wbc.Stack(robot)
    return stack.add_contact(wbc.PointContact("FL_foot"))


def test_a_lift_off_ramps_from_the_carried_force_holds_a_zero_bound_one_step_then_leaves(foot):
    asked = []

    def carried():
        asked.append(1)
        return 40.0

    assert switch_contact(foot, STANCE, STANCE, 1.0, carried, 150.0) is Switch.STANCE
    assert foot.active and foot.normal_force_bound is None
    assert switch_contact(foot, LIFTING, STANCE, 0.75, carried, 150.0) is Switch.LIFTING
    assert foot.normal_force_bound == pytest.approx(30.0)  # the carried 40 N scaled
    assert switch_contact(foot, LIFTING, LIFTING, 0.25, carried, 150.0) is Switch.LIFTING
    assert foot.normal_force_bound == pytest.approx(10.0)
    assert len(asked) == 1, "the carried force is asked for once, when the ramp begins"
    assert switch_contact(foot, SWING, LIFTING, 0.0, carried, 150.0) is Switch.RELEASING
    assert foot.active and foot.normal_force_bound == 0.0, "one step in the QP at a zero bound"
    assert switch_contact(foot, SWING, SWING, 0.0, carried, 150.0) is Switch.LIFTED
    assert not foot.active and foot.normal_force_bound is None
    assert switch_contact(foot, SWING, SWING, 0.0, carried, 150.0) is Switch.SWINGING
    assert switch_contact(foot, DESCENDING, SWING, 0.0, carried, 150.0) is Switch.SWINGING
    assert not foot.active


def test_a_touchdown_switches_the_contact_on_with_its_bound_ramping_up_to_none(foot):
    foot.deactivate()
    assert switch_contact(foot, STANCE, SWING, 0.2, lambda: 0.0, 150.0) is Switch.STANCE
    assert foot.active and foot.normal_force_bound == pytest.approx(30.0)  # 0.2 of the weight
    assert switch_contact(foot, STANCE, STANCE, 0.6, lambda: 0.0, 150.0) is Switch.STANCE
    assert foot.normal_force_bound == pytest.approx(90.0)
    assert switch_contact(foot, STANCE, STANCE, 1.0, lambda: 0.0, 150.0) is Switch.STANCE
    assert foot.normal_force_bound is None

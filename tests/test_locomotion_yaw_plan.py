"""The soles' and the pelvis's yaw through a footstep plan: the smoothstep's ends, the short way round, the mean."""

from __future__ import annotations

import math

import pytest

from wbc.exceptions import TaskDefinitionError
from wbc.locomotion import Footstep, Side
from wbc.locomotion.yaw_plan import YawPlan, smoothstep, wrap


def test_the_smoothstep_starts_and_ends_at_rest_and_is_half_way_at_half_time():
    assert smoothstep(0.0) == (0.0, 0.0, 0.0) and smoothstep(1.0) == (1.0, 0.0, 0.0)
    s, ds, dds = smoothstep(0.5)
    assert s == pytest.approx(0.5) and ds == pytest.approx(1.875) and dds == pytest.approx(0.0, abs=1e-12)
    h = 1e-6  # its derivatives against finite differences
    for tau in (0.2, 0.7):
        assert smoothstep(tau)[1] == pytest.approx((smoothstep(tau + h)[0] - smoothstep(tau - h)[0]) / (2 * h), rel=1e-6)
        assert smoothstep(tau)[2] == pytest.approx((smoothstep(tau + h)[1] - smoothstep(tau - h)[1]) / (2 * h), rel=1e-5)


def test_a_sole_turns_over_its_swing_and_holds_in_stance():
    steps = (Footstep(Side.LEFT, 0.1, 0.1, 0.3, 1.0, 1.4), Footstep(Side.RIGHT, 0.2, -0.1, 0.6, 1.6, 2.0))
    plan = YawPlan(steps, (0.0, 0.0))
    assert plan.sole(Side.LEFT, 0.9) == (0.0, 0.0)
    assert plan.sole(Side.LEFT, 1.2)[0] == pytest.approx(0.15)
    assert plan.sole(Side.LEFT, 1.2)[1] == pytest.approx(0.3 * 1.875 / 0.4)
    assert plan.sole(Side.LEFT, 3.0) == (pytest.approx(0.3), 0.0)
    assert plan.sole(Side.RIGHT, 1.5) == (0.0, 0.0)
    assert plan.sole(Side.RIGHT, 1.8)[0] == pytest.approx(0.3)
    # the pelvis midway: after the left step 0.15, after both 0.45
    assert plan.heading(1.5)[0] == pytest.approx(0.15)
    assert plan.heading(2.5) == (pytest.approx(0.45), 0.0)
    assert plan.heading(1.8)[1] == pytest.approx(0.5 * 0.6 * 1.875 / 0.4)


def test_a_turn_past_pi_goes_the_short_way_and_the_heading_does_not_flip():
    steps = (Footstep(Side.LEFT, 0.0, 0.1, -3.0, 1.0, 1.4),)  # from 3.0 rad: +0.283 the short way, past pi
    plan = YawPlan(steps, (3.0, 3.0))
    assert plan.sole(Side.LEFT, 2.0)[0] == pytest.approx(3.0 + (2 * math.pi - 6.0))
    assert abs(wrap(plan.heading(2.0)[0] - (3.0 + math.pi - 3.0))) < 1e-9


def test_a_step_that_lands_before_it_lifts_is_refused():
    with pytest.raises(TaskDefinitionError, match="t_touchdown"):
        YawPlan((Footstep(Side.LEFT, 0.0, 0.1, 0.0, 1.0, 1.0),), (0.0, 0.0))

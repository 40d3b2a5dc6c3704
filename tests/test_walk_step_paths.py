"""The G1 walker's per-step shortcuts give what the plain computations give (issue 30's walker-step time).

The DCM plan's per-segment floats and its remembered segment, the rectangle's hull, the detector's scalar
measurements, and the walker leaving an idle task unedited (so the compiled step does not rewrite it).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import wbc
from wbc.biped_walker import BipedWalker
from wbc.exceptions import TaskDefinitionError
from wbc.locomotion import ContactEventDetector, DcmPlan, Gait, GaitSchedule, SupportPolygon
from wbc.robots.legged import stance


def _fields(ref):
    return np.concatenate([ref.cop, ref.dcm, ref.dcm_velocity, ref.com, ref.com_velocity, ref.com_acceleration])


def test_a_plan_evaluated_out_of_order_gives_what_a_fresh_plan_gives_at_each_time():
    rng = np.random.default_rng(4)
    kwargs = {"com_height": 0.7, "double_support": 0.15, "initial_cop": [0.0, 0.05], "initial_com": [0.01, 0.0], "t0": 0.5}
    cops, durations = rng.normal(size=(6, 2)) * 0.1, rng.uniform(0.3, 0.7, size=6)
    plan = DcmPlan.plan(cops, durations, **kwargs)
    times = rng.uniform(-1.0, plan.t_end + 2.0, size=300)
    for t in [*times, *np.sort(times), *plan.starts, *(plan.starts - 1e-12)]:  # back, forth, on and just before edges
        fresh = DcmPlan.plan(cops, durations, **kwargs)
        assert np.array_equal(_fields(plan(float(t))), _fields(fresh(float(t))))
    # the closed form's own check: the DCM's rate is omega (dcm - cop) and the CoM's acceleration omega² (c - p)
    ref = plan(plan.starts[3] + 0.01)
    assert ref.dcm_velocity == pytest.approx(plan.omega * (ref.dcm - ref.cop))
    assert ref.com_acceleration == pytest.approx(plan.omega**2 * (ref.com - ref.cop))


@pytest.mark.parametrize("yaw", [0.0, math.pi / 2, -math.pi, 0.3, 2.5])
@pytest.mark.parametrize("half", [(0.1, 0.04), (0.1, 0.0), (0.0, 0.0), (1e-13, 0.05)])
def test_a_rectangle_is_the_hull_of_its_corners(yaw, half):
    hl, hw = half
    c, s = math.cos(yaw), math.sin(yaw)
    corners = [(0.2 + a * hl * c - b * hw * s, -0.1 + a * hl * s + b * hw * c) for a, b in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
    rectangle = SupportPolygon.rectangle([0.2, -0.1, 0.3], yaw, hl, hw)
    assert np.allclose(rectangle.vertices, SupportPolygon.from_points(corners).vertices, atol=1e-12)
    assert rectangle.vertices.shape[0] == SupportPolygon.from_points(corners).vertices.shape[0]
    both = SupportPolygon.union(rectangle, SupportPolygon.rectangle([0.2, 0.1], yaw, hl, hw))
    assert np.array_equal(both.vertices, SupportPolygon.from_points(np.vstack([rectangle.vertices, SupportPolygon.rectangle(
        [0.2, 0.1], yaw, hl, hw).vertices])).vertices)


def test_a_rectangle_with_a_non_finite_centre_is_refused():
    with pytest.raises(TaskDefinitionError, match="finite"):
        SupportPolygon.rectangle([math.nan, 0.0], 0.0, 0.1, 0.05)
    with pytest.raises(TaskDefinitionError, match="finite"):
        SupportPolygon.rectangle([0.0, 0.0], math.inf, 0.1, 0.05)


def test_the_detector_takes_one_measurement_for_every_foot_as_the_array_of_it():
    def detector():
        return ContactEventDetector(GaitSchedule(Gait.stand(), 0.0), 0.0, ramp_time=0.02)

    a, b = detector(), detector()
    for t, (f, h, w) in enumerate([(100.0, 0.0, 0.0), (0.0, 0.05, -0.3), (0.0, 0.001, 0.0)]):
        ea, eb = a.update(0.01 * t, f, h, w), b.update(0.01 * t, np.full(4, f), np.full(4, h), np.full(4, w))
        assert ea.state == eb.state and np.array_equal(ea.force_scale, eb.force_scale)
    with pytest.raises(ValueError):
        a.update(0.1, np.zeros(3), np.zeros(4), np.zeros(4))


def test_a_standing_walker_leaves_its_idle_swing_tasks_unedited():
    robot = wbc.g1()
    walker = BipedWalker(robot, (0.3, 0.0, 0.0), n_steps=2)
    q, v = stance(robot), np.zeros(robot.nv)
    loaded, ground = np.full(2, 160.0), np.zeros(2)
    walker.step(q, v, 0.0, loaded, ground, ground)
    tasks = [*walker.swing_tasks, *walker.sole_tasks]
    revisions = [task.revision for task in tasks]
    for t in (0.001, 0.002, 0.003):
        out = walker.step(q, v, t, loaded, ground, ground)
        assert np.isfinite(out.result.tau).all()
    assert [task.revision for task in tasks] == revisions
    assert not any(task.active for task in tasks)
    assert walker.com_task.revision > 0  # (the CoM's target is set every step: its revision moves)

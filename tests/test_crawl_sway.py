"""The crawl's CoM sway (wbc.locomotion.crawl_sway): inside each triangle by its margin, C², advancing at the command."""

from __future__ import annotations

import numpy as np
import pytest

from wbc.exceptions import TaskDefinitionError
from wbc.locomotion import (
    CrawlSway,
    Gait,
    GaitSchedule,
    SupportPhase,
    SupportPolygon,
    inset_triangle,
    phase_margin,
    support_phases,
)

#: A Go2-like stance: the hips' (x, y) about the CoM [m], in the gaits' foot order FL, FR, RL, RR.
HIPS = np.array([[0.19, 0.14], [0.19, -0.14], [-0.19, 0.14], [-0.19, -0.14]])
LEAD = 0.04  # [s]
DT = 0.001  # [s]


def crawl(gait: Gait, velocity: np.ndarray, cycles: int, sway: CrawlSway | None = None) -> dict:
    """A crawl of ``cycles`` cycles on an ideal robot: every foot lands half a stance ahead of its hip on the
    nominal path, the sway re-planned at each touchdown from the last plan's state (as the walker does)."""
    sway = CrawlSway() if sway is None else sway
    schedule = GaitSchedule(gait, 0.0)
    half = velocity * gait.stance_duration / 2.0

    def foothold(i: int, t_td: float) -> np.ndarray:
        return HIPS[i] + velocity * t_td + half

    last = schedule.next_touchdown(-gait.period)  # each foot's last touchdown before 0
    last = np.where(last > 0.0, last - gait.period, last)
    positions = np.array([foothold(i, float(last[i])) for i in range(4)])
    plan = sway.plan(0.0, (np.zeros(2), velocity.copy(), np.zeros(2)), np.zeros(2), velocity,
                     support_phases(schedule, 0.0, positions, foothold, LEAD))
    plans, replans = [plan], []
    touchdowns = sorted({float(x) for k in range(cycles + 2) for x in
                         (np.asarray(gait.offsets) + 1.0 - gait.duty + k) * gait.period if 0.0 < x})
    times = np.arange(0.0, cycles * gait.period + 1e-9, DT)
    p, v, a = (np.zeros((len(times), 2)) for _ in range(3))
    j = 0
    for k, t in enumerate(times):
        if j < len(touchdowns) and t >= touchdowns[j] - 1e-9:
            landing = touchdowns[j]
            i = _landing_foot(gait, landing)
            positions[i] = foothold(i, landing)
            before = plan(t)
            plan = sway.plan(t, before, velocity * t, velocity, support_phases(schedule, t, positions, foothold, LEAD))
            replans.append((t, before, plan(t)))
            plans.append(plan)
            j += 1
        p[k], v[k], a[k] = plan(float(t))
    return {"times": times, "p": p, "v": v, "a": a, "plans": plans, "replans": replans, "schedule": schedule}


def _landing_foot(gait: Gait, t: float) -> int:
    """The foot whose scheduled touchdown is at ``t`` [s]."""
    phase = np.mod(t / gait.period - np.asarray(gait.offsets), 1.0)
    return int(np.argmin(np.abs(phase - (1.0 - gait.duty))))


@pytest.fixture(scope="module")
def steady() -> dict:
    return crawl(Gait.walk(1.4, 0.87), np.array([0.2, 0.0]), cycles=6)


def test_inset_triangle_moves_each_edge_in_by_the_margin(rng):
    for _ in range(20):
        triangle = rng.uniform(-0.3, 0.3, (3, 2))
        e1, e2 = triangle[1] - triangle[0], triangle[2] - triangle[0]
        if abs(e1[0] * e2[1] - e1[1] * e2[0]) < 1e-2:
            continue
        outer = SupportPolygon.from_points(triangle)
        inner = inset_triangle(triangle, 0.01)
        assert inner.vertices.shape == (3, 2)
        # Each inset vertex is the margin inside the two edges it faces across (closed form: lines offset).
        for vertex in inner.vertices:
            assert -outer.signed_distance(vertex) == pytest.approx(0.01, abs=1e-12)
        # A point inside the inset is at least the margin inside the triangle.
        centre = inner.vertices.mean(axis=0)
        assert -outer.signed_distance(centre) >= 0.01 - 1e-12


def test_a_margin_past_the_inradius_leaves_the_incentre():
    triangle = np.array([[0.0, 0.0], [3.0, 0.0], [0.0, 4.0]])  # inradius (3 + 4 - 5) / 2 = 1
    point = inset_triangle(triangle, 2.0)
    assert point.vertices.shape == (1, 2)
    np.testing.assert_allclose(point.vertices[0], [1.0, 1.0], atol=1e-12)
    assert -SupportPolygon.from_points(triangle).signed_distance(point.vertices[0]) == pytest.approx(1.0)


def test_the_planned_com_is_inside_each_triangle_by_its_margin_at_each_liftoff_and_over_its_phase(steady):
    sway = CrawlSway()
    for plan in steady["plans"]:
        assert plan.phases, "each plan covers the coming phases"
        assert phase_margin(plan) >= sway.margin - 1e-9
        for phase in plan.phases:
            triangle = SupportPolygon.from_points(phase.triangle)
            for t in (phase.start, phase.start + LEAD, phase.end):  # the ramp's start, the lift-off, the touchdown
                assert -triangle.signed_distance(plan(t)[0]) >= sway.margin - 1e-9


def test_every_lift_off_of_the_crawl_has_its_triangle_planned(steady):
    schedule, times = steady["schedule"], steady["times"]
    lifts = {round(float(x), 9) for k in range(6) for x in (np.asarray(schedule.gait(0.0).offsets) + k) * 1.4}
    planned = {round(phase.start + LEAD, 9) for plan in steady["plans"] for phase in plan.phases}
    assert {x for x in lifts if 0.1 < x < times[-1]} <= planned


def test_position_and_velocity_are_continuous_and_the_velocity_is_the_position_s_derivative(steady):
    p, v, a = steady["p"], steady["v"], steady["a"]
    # No step in position beyond what the velocity explains, none in velocity beyond the acceleration's.
    assert np.max(np.abs(np.diff(p, axis=0))) <= np.max(np.abs(v)) * DT + 1e-9
    assert np.max(np.abs(np.diff(v, axis=0))) <= np.max(np.abs(a)) * DT + 1e-9
    # The planned velocity and acceleration against central differences of the planned position: a central
    # difference is off by at most J h² / 6 for the velocity, J h / 6 for the acceleration where the jerk
    # (bounded by J) jumps between pieces.
    jerk = np.max(np.abs(np.diff(a, axis=0))) / DT
    fd_v = (p[2:] - p[:-2]) / (2 * DT)
    fd_a = (p[2:] - 2 * p[1:-1] + p[:-2]) / DT**2
    np.testing.assert_allclose(v[1:-1], fd_v, rtol=0, atol=1.1 * jerk * DT**2 / 6 + 1e-9)
    np.testing.assert_allclose(a[1:-1], fd_a, rtol=0, atol=1.1 * jerk * DT / 6 + 1e-6)
    # Each re-plan starts from the plan before's position, velocity and acceleration (C² across it).
    for _, before, after in steady["replans"]:
        for x, y in zip(before, after, strict=True):
            np.testing.assert_allclose(x, y, atol=1e-12)


def test_the_sway_advances_at_the_command_over_whole_cycles(steady):
    times, p = steady["times"], steady["p"]
    period = 1.4
    k0, k1 = np.searchsorted(times, period), np.searchsorted(times, 5 * period)
    mean = (p[k1] - p[k0]) / (times[k1] - times[k0])
    np.testing.assert_allclose(mean, [0.2, 0.0], atol=0.01)  # within 5 % of 0.2 m/s
    # It sways: sideways over each triangle, about the straight path.
    assert np.ptp(p[k0:k1, 1]) > 0.04


def test_a_slower_crawl_keeps_its_margin_and_its_speed():
    run = crawl(Gait.walk(1.4, 0.87), np.array([0.1, 0.0]), cycles=5)
    assert min(phase_margin(plan) for plan in run["plans"]) >= CrawlSway().margin - 1e-9
    k0, k1 = np.searchsorted(run["times"], 1.4), np.searchsorted(run["times"], 4 * 1.4)
    mean = (run["p"][k1] - run["p"][k0]) / (run["times"][k1] - run["times"][k0])
    np.testing.assert_allclose(mean, [0.1, 0.0], atol=0.005)


def test_without_a_four_foot_phase_the_phases_are_shortened_to_leave_the_transition():
    run = crawl(Gait.walk(0.8, 0.75), np.array([0.2, 0.0]), cycles=3)
    sway = CrawlSway()
    for plan in run["plans"]:
        ends = [plan.t0] + [phase.end for phase in plan.phases]
        starts = [phase.start for phase in plan.phases]
        assert all(s - e >= sway.min_transition - 1e-9 for s, e in zip(starts, ends, strict=False))
        assert phase_margin(plan) >= sway.margin - 1e-9  # over what is left of each phase
    assert np.max(np.abs(np.diff(run["p"], axis=0))) <= np.max(np.abs(run["v"])) * DT + 1e-9


def test_support_phases_take_the_next_lifts_and_the_footholds_of_feet_that_lifted_before():
    gait = Gait.walk(1.0, 0.85)
    schedule = GaitSchedule(gait, 0.0)
    positions = np.array(HIPS)

    def foothold(i: int, t_td: float) -> np.ndarray:
        return HIPS[i] + np.array([1.0 + t_td, 0.0])

    phases = support_phases(schedule, 0.1, positions, foothold, 0.03)
    # After 0.1 s the lifts are RR (0.25), FR (0.5), RL (0.75), each swing 0.15 s.
    assert [round(p.start, 9) for p in phases] == [0.22, 0.47, 0.72]
    assert [round(p.end, 9) for p in phases] == [0.4, 0.65, 0.9]
    np.testing.assert_allclose(phases[0].triangle, HIPS[[0, 1, 2]])
    np.testing.assert_allclose(phases[1].triangle, [HIPS[0], HIPS[2], foothold(3, 0.4)])
    np.testing.assert_allclose(phases[2].triangle, [HIPS[0], foothold(1, 0.65), foothold(3, 0.4)])
    # No lift-off of the crawl after its last: a stand from the cycle's end (1 s) leaves RL's lift alone.
    assert len(support_phases(schedule, 0.7, positions, foothold, 0.03)) == 3
    schedule.request(Gait.stand(), 0.1)
    assert len(support_phases(schedule, 0.7, positions, foothold, 0.03)) == 1


@pytest.mark.parametrize(("make", "needle"), [
    (lambda: CrawlSway(margin=-0.01), "margin"),
    (lambda: CrawlSway(min_transition=0.0), "min_transition"),
    (lambda: CrawlSway(speed_weight=-1.0), "speed_weight"),
    (lambda: SupportPhase(1.0, 1.0, HIPS[:3]), "end must be after start"),
    (lambda: SupportPhase(0.0, 1.0, HIPS), "shape (3, 2)"),
    (lambda: SupportPhase(0.0, 1.0, [[0, 0], [1, 1], [2, 2]]), "degenerate"),
    (lambda: CrawlSway().plan(0.0, (np.zeros(2), np.zeros(2)), np.zeros(2), np.zeros(2), []), "start must be"),
    (lambda: CrawlSway().plan(0.0, (np.zeros(2),) * 3, np.zeros(2), np.zeros(2), ["phase"]), "SupportPhase"),
    (lambda: support_phases(GaitSchedule(Gait.walk(), 0.0), 0.0, HIPS, lambda i, t: HIPS[i], 0.0, count=4),
     "count"),
    (lambda: support_phases(GaitSchedule(Gait.walk(), 0.0), 0.0, HIPS[:3], lambda i, t: HIPS[i], 0.0),
     "positions"),
])
def test_bad_input_is_refused_with_a_message(make, needle):
    with pytest.raises(TaskDefinitionError, match=needle.replace("(", r"\(").replace(")", r"\)")):
        make()


def test_a_first_plan_leaves_its_first_transition_and_drops_a_phase_it_cannot_reach():
    triangle = HIPS[[1, 2, 3]]
    phases = [SupportPhase(0.1, 0.3, triangle), SupportPhase(0.45, 0.65, HIPS[[0, 1, 2]])]
    start = (np.zeros(2), np.zeros(2), np.zeros(2))
    plan = CrawlSway().plan(0.0, start, np.zeros(2), np.zeros(2), phases, first_transition=0.2)
    assert [(p.start, p.end) for p in plan.phases] == [(0.2, 0.3), (0.45, 0.65)]
    plan = CrawlSway().plan(0.0, start, np.zeros(2), np.zeros(2), phases, first_transition=0.35)
    assert [(p.start, p.end) for p in plan.phases] == [(0.45, 0.65)]
    assert phase_margin(plan) >= CrawlSway().margin - 1e-9


def test_a_lesser_end_margin_holds_the_margin_at_the_lift_off_and_the_end_margin_at_the_touchdown():
    sway = CrawlSway(margin=0.02, end_margin=0.01)
    run = crawl(Gait.walk(1.4, 0.87), np.array([0.2, 0.0]), cycles=3, sway=sway)
    ends = []
    for plan in run["plans"]:
        assert phase_margin(plan) >= 0.01 - 1e-9
        for phase in plan.phases:
            triangle = SupportPolygon.from_points(phase.triangle)
            assert -triangle.signed_distance(plan(phase.start)[0]) >= 0.02 - 1e-9
            ends.append(-triangle.signed_distance(plan(phase.end)[0]))
    assert min(ends) >= 0.01 - 1e-9
    assert min(ends) < 0.02 - 1e-3  # the lesser margin is used: the CoM nears the edge it crosses next


def test_support_phases_settle_after_the_touchdown():
    schedule = GaitSchedule(Gait.walk(1.0, 0.85), 0.0)
    phases = support_phases(schedule, 0.1, HIPS, lambda i, t: HIPS[i], 0.03, settle=0.02)
    assert [round(p.end, 9) for p in phases] == [0.42, 0.67, 0.92]


def test_an_end_margin_past_the_margin_is_refused():
    with pytest.raises(TaskDefinitionError, match="end_margin"):
        CrawlSway(margin=0.02, end_margin=0.03)

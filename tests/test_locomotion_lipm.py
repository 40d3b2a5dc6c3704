"""The linear inverted pendulum, support polygons and the recovery step against independent computations."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbc import TaskDefinitionError
from wbc.locomotion import (
    SupportPolygon,
    can_stop_without_step,
    capture_point,
    choose_recovery_step,
    lip_solution,
    natural_frequency,
)

SQUARE = SupportPolygon.from_points([[0.1, 0.1], [-0.1, 0.1], [-0.1, -0.1], [0.1, -0.1], [0.0, 0.0]])


def rk4(f, x, t0, t1, steps):
    h = (t1 - t0) / steps
    t = t0
    for _ in range(steps):
        k1 = f(t, x)
        k2 = f(t + h / 2, x + h / 2 * k1)
        k3 = f(t + h / 2, x + h / 2 * k2)
        k4 = f(t + h, x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        t += h
    return x


def test_omega_and_the_capture_point():
    assert natural_frequency(0.8) == pytest.approx(math.sqrt(9.81 / 0.8))
    assert natural_frequency(1.0, gravity=4.0) == pytest.approx(2.0)
    np.testing.assert_allclose(capture_point([0.1, 0.2, 0.8], [0.4, -0.2, 0.0], 2.0), [0.3, 0.1])


def test_analytic_solution_matches_a_fine_integration(rng):
    omega = natural_frequency(0.75)
    c0, v0, p = rng.normal(0, 0.1, 2), rng.normal(0, 0.3, 2), rng.normal(0, 0.05, 2)

    def f(_t, x):
        return np.concatenate([x[2:], omega**2 * (x[:2] - p)])

    for t in (0.1, 0.45, 1.2):
        c, cd, cdd = lip_solution(c0, v0, p, omega, t)
        x = rk4(f, np.concatenate([c0, v0]), 0.0, t, 2000)
        np.testing.assert_allclose(c, x[:2], atol=1e-10)
        np.testing.assert_allclose(cd, x[2:], atol=1e-10)
        np.testing.assert_allclose(cdd, omega**2 * (c - p))


def test_the_capture_point_diverges_from_the_cop_and_a_cop_on_it_stops_the_robot():
    omega = 3.0
    c0, v0 = np.array([0.0, 0.0]), np.array([0.3, 0.0])
    xi0 = capture_point(c0, v0, omega)
    for t in (0.2, 0.7):  # xi(t) = p + e^{omega t} (xi0 - p)
        c, cd, _ = lip_solution(c0, v0, [0.05, 0.0], omega, t)
        np.testing.assert_allclose(capture_point(c, cd, omega), [0.05 + math.exp(omega * t) * 0.05, 0.0])
    c, cd, _ = lip_solution(c0, v0, xi0, omega, 5.0)  # CoP on the capture point: comes to rest over it
    np.testing.assert_allclose(c, xi0, atol=1e-6)
    np.testing.assert_allclose(cd, 0.0, atol=1e-6)


def test_polygon_hull_distance_and_closest_point(rng):
    assert SQUARE.vertices.shape == (4, 2)  # the interior point is not a vertex
    assert SQUARE.signed_distance([0.0, 0.05]) == pytest.approx(-0.05)
    assert SQUARE.signed_distance([0.4, 0.5]) == pytest.approx(math.hypot(0.3, 0.4))
    np.testing.assert_allclose(SQUARE.closest_point([0.3, 0.05]), [0.1, 0.05])
    np.testing.assert_allclose(SQUARE.closest_point([0.02, 0.03]), [0.02, 0.03])
    points = rng.normal(size=(30, 2))
    hull = SupportPolygon.from_points(points)
    assert all(hull.contains(q) for q in points)
    assert not hull.contains(points.max(axis=0) + 0.1)
    segment = SupportPolygon.from_points([[0.0, 0.0], [0.2, 0.0]])
    assert segment.signed_distance([0.1, 0.05]) == pytest.approx(0.05)
    assert not segment.contains([0.1, 0.05])
    sole = SupportPolygon.rectangle([1.0, 0.0], math.pi / 2, 0.1, 0.05)
    np.testing.assert_allclose(np.sort(sole.vertices[:, 1]), [-0.1, -0.1, 0.1, 0.1])


def test_no_step_test_with_a_margin():
    assert can_stop_without_step([0.05, 0.0], SQUARE)
    assert not can_stop_without_step([0.05, 0.0], SQUARE, margin=0.06)
    assert not can_stop_without_step([0.15, 0.0], SQUARE)


def test_recovery_step_by_hand():
    step = choose_recovery_step([0.3, 0.0], SQUARE, reach_center=[0.0, 0.0], reach=1.0, offset=0.05)
    assert step.needed
    assert not step.clipped
    np.testing.assert_allclose(step.location, [0.35, 0.0])
    clipped = choose_recovery_step([0.3, 0.0], SQUARE, reach_center=[0.0, 0.0], reach=0.25, offset=0.05)
    assert clipped.clipped
    np.testing.assert_allclose(clipped.location, [0.25, 0.0])


def test_recovery_step_predicts_the_capture_point_at_touchdown():
    step = choose_recovery_step(
        [0.2, 0.0], SQUARE, reach_center=[0.0, 0.0], reach=1.0, omega=3.0, swing_duration=0.2
    )
    # CoP at the closest point (0.1, 0): xi_td = 0.1 + e^{0.6} (0.2 - 0.1)
    np.testing.assert_allclose(step.capture_point, [0.1 + math.exp(0.6) * 0.1, 0.0])
    np.testing.assert_allclose(step.location, step.capture_point)
    inside = choose_recovery_step([0.05, 0.02], SQUARE, reach_center=[0.0, 0.0], reach=1.0)
    assert not inside.needed
    by_margin = choose_recovery_step([0.05, 0.0], SQUARE, reach_center=[0, 0], reach=1.0, margin=0.06, offset=0.1)
    assert by_margin.needed
    np.testing.assert_allclose(by_margin.location, [0.15, 0.0])  # away from the support's centre


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda: natural_frequency(0.0), "com_height must be > 0, got 0"),
        (lambda: SupportPolygon.from_points([]), "points must be a finite array of shape (k, 2) or (k, 3)"),
        (lambda: SupportPolygon.from_points([[0, np.nan]]), "points must be a finite array"),
        (lambda: SQUARE.contains([0, 0], margin=-1.0), "margin must be >= 0, got -1"),
        (lambda: choose_recovery_step([0, 0], SQUARE, reach_center=[0, 0], reach=0.0), "reach must be > 0, got 0"),
        (lambda: choose_recovery_step([0, 0], SQUARE, reach_center=[0, 0], reach=1.0, swing_duration=0.2),
         "omega must be given (> 0 [1/s]) when swing_duration > 0, got None"),
        (lambda: choose_recovery_step([0, 0, 0], SQUARE, reach_center=[0, 0], reach=1.0),
         "capture must have shape (2,), got shape (3,)"),
        (lambda: choose_recovery_step([0, 0], SQUARE, reach_center=[0, 0], reach=1.0, offset=-0.1),
         "offset must be >= 0, got -0.1"),
    ],
)
def test_errors(make, message):
    with pytest.raises(TaskDefinitionError) as excinfo:
        make()
    assert message in str(excinfo.value)

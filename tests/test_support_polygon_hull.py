"""SupportPolygon's hull against Qhull (scipy.spatial.ConvexHull), and its degenerate cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from wbc.locomotion import SupportPolygon

coordinate = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
cloud = st.lists(st.tuples(coordinate, coordinate), min_size=3, max_size=14)


def signed_area(vertices: np.ndarray) -> float:
    x, y = vertices[:, 0], vertices[:, 1]
    return 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))


@settings(max_examples=150, deadline=None)
@given(cloud)
def test_the_hull_is_qhulls_counter_clockwise(points):
    p = np.array(points)
    try:
        reference = ConvexHull(p)
    except Exception:  # noqa: BLE001 - Qhull refuses flat or too-close sets: nothing to compare there
        return
    if reference.volume < 1e-6:  # near-flat: which points are "on" the hull is a matter of tolerance
        return
    hull = SupportPolygon.from_points(p)
    assert signed_area(hull.vertices) == pytest.approx(reference.volume, rel=1e-9)
    assert signed_area(hull.vertices) > 0.0  # counter-clockwise
    # Its vertices are Qhull's (a vertex within round-off of its neighbours' line may be left out by either)
    expected = {tuple(np.round(p[i], 9)) for i in reference.vertices}
    assert {tuple(np.round(v, 9)) for v in hull.vertices} <= expected
    for q in p:  # every point inside or on it
        assert hull.signed_distance(q) <= 1e-9


def test_duplicates_and_collinear_points_are_left_out():
    square = [[1, 1], [-1, 1], [-1, -1], [1, -1]]
    points = square + [[0, 1], [1, 0], [0, 0], [1, 1], [-1, -1]]  # edge midpoints, the centre, repeats
    hull = SupportPolygon.from_points(points)
    assert hull.vertices.shape == (4, 2)
    assert {tuple(v) for v in hull.vertices} == {tuple(map(float, c)) for c in square}
    assert signed_area(hull.vertices) == pytest.approx(4.0)


@pytest.mark.parametrize(("points", "count"), [([[0.2, 0.1]], 1), ([[0.2, 0.1], [0.2, 0.1]], 1),
                                               ([[0.0, 0.0], [1.0, 0.5]], 2), ([[0, 0], [1, 1], [2, 2]], 2)])
def test_points_and_segments_stay_degenerate(points, count):
    hull = SupportPolygon.from_points(points)
    assert hull.vertices.shape == (count, 2)

"""Convex support polygons in the ground plane: hulls, containment with a margin, closest points.

A polygon is a :class:`SupportPolygon`, its vertices counter-clockwise in
the world's (x, y) [m]. One or two points (a point foot, two point feet)
are degenerate polygons: nothing is strictly inside them, and their
closest point is on the point or the segment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wbc._validation import readonly, scalar
from wbc.exceptions import TaskDefinitionError

__all__ = ["SupportPolygon"]


@dataclass(frozen=True)
class SupportPolygon:
    """A convex polygon in the ground plane.

    Attributes:
        vertices: Shape ``(m, 2)`` [m], counter-clockwise, world (x, y); m >= 1.
    """

    vertices: np.ndarray
    _xy: tuple[tuple[float, float], ...] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # the vertices as Python floats: the queries below loop over a handful of them, where numpy's
        # per-call overhead would cost more than the arithmetic
        object.__setattr__(self, "_xy", tuple(map(tuple, np.asarray(self.vertices, dtype=float).tolist())))

    @classmethod
    def from_points(cls, points: np.ndarray) -> SupportPolygon:
        """The convex hull of ``points``, shape ``(k, 2)`` or ``(k, 3)`` [m] (z ignored), k >= 1.

        Raises:
            TaskDefinitionError: Not a finite array of k >= 1 points of 2 or 3 coordinates.
        """
        try:
            p = np.array(points, dtype=float)
        except (TypeError, ValueError):
            p = np.zeros((0, 0))
        if p.ndim != 2 or p.shape[0] < 1 or p.shape[1] not in (2, 3) or not np.all(np.isfinite(p)):
            msg = f"points must be a finite array of shape (k, 2) or (k, 3) with k >= 1, got {points!r}"
            raise TaskDefinitionError(msg)
        return cls._of_hull(_hull(p[:, :2].tolist()))

    @classmethod
    def _of_hull(cls, rows: list[tuple[float, float]]) -> SupportPolygon:
        """The polygon of hull vertices ``rows`` (Python floats, counter-clockwise)."""
        polygon = cls.__new__(cls)
        object.__setattr__(polygon, "vertices", readonly(np.array(rows, dtype=float).reshape(len(rows), 2)))
        object.__setattr__(polygon, "_xy", tuple(rows))
        return polygon

    @classmethod
    def rectangle(cls, center: np.ndarray, yaw: float, half_length: float, half_width: float) -> SupportPolygon:
        """A sole: a rectangle about ``center`` (x, y) [m], its length along ``yaw`` [rad], half sizes [m].

        Raises:
            TaskDefinitionError: A non-finite centre, yaw or size.
        """
        x, y = (float(v) for v in np.asarray(center, dtype=float)[:2])
        if not all(math.isfinite(v) for v in (x, y, yaw, half_length, half_width)):
            msg = f"a rectangle needs a finite centre, yaw and sizes, got {center!r}, {yaw!r}, {half_length!r}, {half_width!r}"
            raise TaskDefinitionError(msg)
        c, s = math.cos(yaw), math.sin(yaw)
        corners = [(sx * half_length, sy * half_width) for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
        rows = [(x + (a * c + b * -s), y + (a * s + b * c)) for a, b in corners]  # centre + corner @ rot.T
        return cls._of_hull(_rectangle_hull(rows))

    @classmethod
    def union(cls, *polygons: SupportPolygon) -> SupportPolygon:
        """The convex hull of several polygons (the support of several feet)."""
        if not polygons:
            return cls.from_points(np.zeros((0, 2)))  # (its error)
        return cls._of_hull(_hull([row for p in polygons for row in p.vertices.tolist()]))

    def closest_point(self, point: np.ndarray) -> np.ndarray:
        """The polygon's closest point to ``point`` (x, y) [m], shape ``(2,)``: ``point`` itself if inside."""
        q = np.asarray(point, dtype=float)[:2]
        qx, qy = float(q[0]), float(q[1])
        if len(self._xy) >= 3 and self._depth(qx, qy) <= 0.0:
            return q.copy()
        return np.array(self._boundary(qx, qy)[0])

    def _boundary(self, qx: float, qy: float) -> tuple[tuple[float, float], float]:
        """The boundary's closest point to ``(qx, qy)`` [m] and its distance [m]."""
        xy = self._xy
        best, best_d = xy[0], math.inf
        m = len(xy)
        for i in range(m):
            (ax, ay), (bx, by) = xy[i], xy[(i + 1) % m]
            abx, aby = bx - ax, by - ay
            if abx == 0.0 and aby == 0.0:
                s = 0.0
            else:
                s = min(max(((qx - ax) * abx + (qy - ay) * aby) / (abx * abx + aby * aby), 0.0), 1.0)
            cx, cy = ax + s * abx, ay + s * aby
            d = math.hypot(qx - cx, qy - cy)
            if d < best_d:
                best, best_d = (cx, cy), d
        return best, best_d

    def _depth(self, qx: float, qy: float) -> float:
        """The largest of ``(qx, qy)``'s signed distances to the edges' lines [m] (> 0 outside one); >= 3 vertices."""
        xy = self._xy
        m = len(xy)
        inside = -math.inf
        for i in range(m):
            (ax, ay), (bx, by) = xy[i], xy[(i + 1) % m]
            ex, ey = bx - ax, by - ay
            norm = math.sqrt(ex * ex + ey * ey)
            depth = (qx - ax) * (ey / norm) + (qy - ay) * (-ex / norm)  # outward normals: > 0 outside an edge
            inside = max(inside, depth)
        return inside

    def signed_distance(self, point: np.ndarray) -> float:
        """Distance from ``point`` (x, y) [m] to the boundary [m]: negative inside, positive outside."""
        q = np.asarray(point, dtype=float)[:2]
        qx, qy = float(q[0]), float(q[1])
        if len(self._xy) < 3:
            return self._boundary(qx, qy)[1]
        inside = self._depth(qx, qy)
        return inside if inside <= 0.0 else self._boundary(qx, qy)[1]

    def contains(self, point: np.ndarray, margin: float = 0.0) -> bool:
        """Whether ``point`` (x, y) [m] lies inside, at least ``margin`` [m] from the boundary."""
        margin = scalar("margin", margin, minimum=0.0)
        return self.signed_distance(point) <= -margin if margin > 0.0 else self.signed_distance(point) <= 1e-12


def _round12(x: float) -> float:
    """``x`` rounded to 12 decimals as ``np.round(x, 12)`` does (scaled, rounded half to even, scaled back)."""
    return round(x * 1e12) / 1e12


def _rectangle_hull(corners: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """:func:`_hull` of a rectangle's ``corners`` (counter-clockwise): the rounded corners from the lowest, when
    each turns clearly left (else, a degenerate rectangle, :func:`_hull` itself)."""
    pts = [(_round12(x) + 0.0, _round12(y) + 0.0) for x, y in corners]
    for k in range(4):
        (ox, oy), (ax, ay), (bx, by) = pts[k - 2], pts[k - 1], pts[k]
        if (ax - ox) * (by - oy) - (ay - oy) * (bx - ox) <= 1e-12:
            return _hull(corners)
    first = pts.index(min(pts))
    return pts[first:] + pts[:first]


def _hull(points: list) -> list[tuple[float, float]]:
    """Andrew's monotone chain on ``points`` ((x, y) rows of Python floats): the hull's vertices
    counter-clockwise, without collinear points.

    On Python floats (a support has a few to a dozen points: numpy's per-element indexing would cost
    more than the hull); the points rounded to 12 decimals, sorted and deduplicated as ``np.unique``
    of the rounded rows would.
    """
    pts = sorted({(_round12(x) + 0.0, _round12(y) + 0.0) for x, y in points})
    if len(pts) <= 2:
        return pts

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    upper: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 1e-15:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 1e-15:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]

"""Convex support polygons in the ground plane: hulls, containment with a margin, closest points.

A polygon is a :class:`SupportPolygon`, its vertices counter-clockwise in
the world's (x, y) [m]. One or two points (a point foot, two point feet)
are degenerate polygons: nothing is strictly inside them, and their
closest point is on the point or the segment.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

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
        return cls(readonly(_hull(p[:, :2])))

    @classmethod
    def rectangle(cls, center: np.ndarray, yaw: float, half_length: float, half_width: float) -> SupportPolygon:
        """A sole: a rectangle about ``center`` (x, y) [m], its length along ``yaw`` [rad], half sizes [m]."""
        c, s = math.cos(yaw), math.sin(yaw)
        corners = [(sx * half_length, sy * half_width) for sx, sy in ((1, 1), (-1, 1), (-1, -1), (1, -1))]
        rot = np.array([[c, -s], [s, c]])
        return cls.from_points(np.asarray(center, dtype=float)[:2] + np.array(corners) @ rot.T)

    @classmethod
    def union(cls, *polygons: SupportPolygon) -> SupportPolygon:
        """The convex hull of several polygons (the support of several feet)."""
        return cls.from_points(np.vstack([p.vertices for p in polygons]))

    def closest_point(self, point: np.ndarray) -> np.ndarray:
        """The polygon's closest point to ``point`` (x, y) [m], shape ``(2,)``: ``point`` itself if inside."""
        q = np.asarray(point, dtype=float)[:2]
        if self.vertices.shape[0] >= 3 and self.signed_distance(q) <= 0.0:
            return q.copy()
        return self._boundary_point(q)

    def _boundary_point(self, q: np.ndarray) -> np.ndarray:
        """The boundary's closest point to ``q`` (x, y) [m], shape ``(2,)``."""
        best, best_d = self.vertices[0].copy(), math.inf
        m = self.vertices.shape[0]
        for i in range(m):
            a, b = self.vertices[i], self.vertices[(i + 1) % m]
            ab = b - a
            s = 0.0 if not ab.any() else min(max((q - a) @ ab / (ab @ ab), 0.0), 1.0)
            c = a + s * ab
            d = float(np.hypot(*(q - c)))
            if d < best_d:
                best, best_d = c, d
        return best

    def signed_distance(self, point: np.ndarray) -> float:
        """Distance from ``point`` (x, y) [m] to the boundary [m]: negative inside, positive outside."""
        q = np.asarray(point, dtype=float)[:2]
        if self.vertices.shape[0] < 3:
            return float(np.hypot(*(q - self._boundary_point(q))))
        edges = np.roll(self.vertices, -1, axis=0) - self.vertices
        normals = np.column_stack([edges[:, 1], -edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]
        depth = np.einsum("ij,ij->i", q - self.vertices, normals)  # outward normals: > 0 outside an edge
        inside = float(np.max(depth))
        return inside if inside <= 0.0 else float(np.hypot(*(q - self._boundary_point(q))))

    def contains(self, point: np.ndarray, margin: float = 0.0) -> bool:
        """Whether ``point`` (x, y) [m] lies inside, at least ``margin`` [m] from the boundary."""
        margin = scalar("margin", margin, minimum=0.0)
        return self.signed_distance(point) <= -margin if margin > 0.0 else self.signed_distance(point) <= 1e-12


def _hull(points: np.ndarray) -> np.ndarray:
    """Andrew's monotone chain: the hull's vertices counter-clockwise, without collinear points.

    On Python floats (a support has a few to a dozen points: numpy's per-element indexing would cost
    more than the hull); the points rounded to 12 decimals, sorted and deduplicated as ``np.unique``
    of the rounded rows would.
    """
    pts = sorted(set(map(tuple, np.round(points, 12).tolist())))
    if len(pts) <= 2:
        return np.array(pts, dtype=float).reshape(len(pts), 2)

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
    return np.array(lower[:-1] + upper[:-1], dtype=float)

"""The crawl's three-foot support phases: each a triangle and the time it must hold the CoM.

:func:`support_phases` reads them from a gait schedule (the feet's next lift-offs, each foot that
steps before a phase where it lands); :func:`inset_triangle` and :func:`half_planes` give the set
of points a margin inside one, as :class:`~wbc.locomotion.crawl_sway.CrawlSway` constrains its
segments to it. Everything is horizontal, world (x, y) [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from wbc._validation import readonly, scalar, vector
from wbc.exceptions import TaskDefinitionError
from wbc.locomotion.support_polygon import SupportPolygon

if TYPE_CHECKING:
    from collections.abc import Callable

    from wbc.locomotion.gait_schedule import GaitSchedule

__all__ = ["SupportPhase", "half_planes", "inset_triangle", "support_phases"]


@dataclass(frozen=True)
class SupportPhase:
    """A three-foot phase: the triangle the CoM must stay over from ``start`` to ``end`` [s].

    Attributes:
        start: When the CoM must be over the triangle [s] (before its foot lifts: its force ramps down).
        end: When the swing ends [s] (the foot's touchdown), > ``start``.
        triangle: The three feet's contact points, shape ``(3, 2)`` [m], world (x, y), not collinear.
    """

    start: float
    end: float
    triangle: np.ndarray

    def __post_init__(self) -> None:
        start, end = scalar("start", self.start), scalar("end", self.end)
        if end <= start:
            msg = f"end must be after start ({start:g} s), got {end:g} s"
            raise TaskDefinitionError(msg)
        try:
            triangle = np.array(self.triangle, dtype=float)
        except (TypeError, ValueError):
            triangle = np.zeros(0)
        if triangle.shape != (3, 2) or not np.all(np.isfinite(triangle)):
            msg = f"triangle must be a finite array of shape (3, 2) [m], got {self.triangle!r}"
            raise TaskDefinitionError(msg)
        if _incircle(triangle)[1] <= 1e-9:
            msg = f"triangle must not be degenerate (its three points on a line), got {triangle.tolist()!r}"
            raise TaskDefinitionError(msg)
        object.__setattr__(self, "start", start)
        object.__setattr__(self, "end", end)
        object.__setattr__(self, "triangle", readonly(triangle))

    @property
    def middle(self) -> float:
        """The phase's middle [s]."""
        return 0.5 * (self.start + self.end)


def _incircle(triangle: np.ndarray) -> tuple[np.ndarray, float]:
    """The incentre ``(2,)`` [m] and inradius [m] of a triangle ``(3, 2)``."""
    A, B, C = triangle
    a, b, c = float(np.hypot(*(B - C))), float(np.hypot(*(C - A))), float(np.hypot(*(A - B)))
    perimeter = a + b + c
    area = 0.5 * abs(float((B - A)[0] * (C - A)[1] - (B - A)[1] * (C - A)[0]))
    if perimeter <= 0.0:
        return A.copy(), 0.0
    return (a * A + b * B + c * C) / perimeter, 2.0 * area / perimeter


def inset_triangle(triangle: np.ndarray, margin: float) -> SupportPolygon:
    r"""The points of ``triangle`` ``(3, 2)`` [m] at least ``margin`` [m] from its edges.

    Each edge moved inwards by ``margin``: the triangle scaled about its incentre :math:`I` by
    :math:`(r - d) / r` (:math:`r` the inradius, :math:`d` the margin); the incentre alone (a
    one-point polygon) when :math:`d \ge r`.
    """
    margin = scalar("margin", margin, minimum=0.0)
    triangle = np.asarray(triangle, dtype=float)
    centre, radius = _incircle(triangle)
    if margin >= radius:
        return SupportPolygon.from_points(centre[None, :])
    return SupportPolygon.from_points(centre + (triangle - centre) * ((radius - margin) / radius))


def half_planes(vertices: np.ndarray) -> list[tuple[np.ndarray, float]]:
    """A convex polygon's ``(m, 2)`` (counter-clockwise) as ``n . x <= h`` rows; a point as four."""
    if vertices.shape[0] < 3:
        c = vertices.mean(axis=0)
        return [(np.array([1.0, 0.0]), float(c[0])), (np.array([-1.0, 0.0]), -float(c[0])),
                (np.array([0.0, 1.0]), float(c[1])), (np.array([0.0, -1.0]), -float(c[1]))]
    out = []
    for i in range(vertices.shape[0]):
        a, b = vertices[i], vertices[(i + 1) % vertices.shape[0]]
        edge = b - a
        normal = np.array([edge[1], -edge[0]]) / float(np.hypot(*edge))
        out.append((normal, float(normal @ a)))
    return out


def support_phases(schedule: GaitSchedule, t: float, positions: np.ndarray,
                   foothold: Callable[[int, float], np.ndarray], lead: float, count: int = 3,
                   gait: str = "walk", settle: float = 0.0) -> list[SupportPhase]:
    """The next ``count`` three-foot phases of ``schedule`` after ``t`` [s], for :meth:`CrawlSway.plan`.

    The feet's next lift-offs in time order, each one's while the schedule's gait is named ``gait``
    (the first lift-off of another gait ends the list): the phase runs from ``lead`` [s] before the
    lift-off to ``settle`` [s] after the foot's touchdown (its force ramping up), over the other feet: where they are (``positions``), or, for a
    foot that lifted earlier in the list, where it lands (``foothold(foot, touchdown time)``).

    Args:
        schedule: The gait schedule.
        t: Now [s].
        positions: Each foot's contact point now (a swinging foot's: where it lands), ``(n_feet, 2)``
            or ``(n_feet, 3)`` [m], world.
        foothold: The point ``(2,)`` [m] foot ``i`` lands on at a touchdown time [s].
        lead: Time before a lift-off the CoM must be over the triangle [s], >= 0 (the force's ramp).
        count: At most this many phases, in [1, n_feet - 1].
        gait: The name of the one-foot-at-a-time gait.
        settle: Time after a touchdown the CoM stays over the triangle [s], >= 0.
    """
    lead = scalar("lead", lead, minimum=0.0)
    settle = scalar("settle", settle, minimum=0.0)
    n = len(schedule.feet)
    if not isinstance(count, int) or not 1 <= count <= n - 1:
        msg = f"count must be an integer in [1, {n - 1}], got {count!r}"
        raise TaskDefinitionError(msg)
    points = np.asarray(positions, dtype=float)
    if points.ndim != 2 or points.shape[0] != n or points.shape[1] not in (2, 3):
        msg = f"positions must have shape ({n}, 2) or ({n}, 3) [m], got {np.shape(positions)}"
        raise TaskDefinitionError(msg)
    current = [points[i, :2].copy() for i in range(n)]
    liftoffs = schedule.next_liftoff(t)
    phases: list[SupportPhase] = []
    for i in np.argsort(liftoffs, kind="stable").tolist()[:count]:
        lift = float(liftoffs[i])
        if not math.isfinite(lift) or schedule.gait(lift).name != gait:
            break
        land = float(schedule.next_touchdown(lift)[i])
        if not math.isfinite(land):
            break
        others = [current[j] for j in range(n) if j != i]
        if len(others) != 3:
            msg = f"a crawl's phases need four feet, got {n}"
            raise TaskDefinitionError(msg)
        phases.append(SupportPhase(lift - lead, land + settle, np.array(others)))
        current[i] = vector("foothold", np.asarray(foothold(i, land), dtype=float).reshape(-1)[:2], 2)
    return phases

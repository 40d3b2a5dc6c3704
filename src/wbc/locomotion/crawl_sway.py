r"""A statically stable crawl: the CoM swayed over each coming support triangle before its foot lifts.

In a crawl (one foot at a time, :meth:`Gait.walk <wbc.locomotion.gait.Gait.walk>`) three feet hold the
robot while the fourth swings. A CoM that moves straight along the command crosses the edges of those
triangles; a statically stable crawl (McGhee and Frank 1968; the CoM sway of LittleDog's and HyQ's
crawls, Kalakrishnan et al. 2010, Focchi et al. 2017) shifts it, in the four-foot phases between the
swings, into the triangle of the three feet that stay, and keeps it there while the foot is in the air.

:class:`CrawlSway` plans that reference over a few coming three-foot phases (:class:`SupportPhase`:
a triangle and the time it must hold the CoM, from just before its foot lifts to its touchdown):

1. in phase :math:`k` (from :math:`t_k^0` to :math:`t_k^1`) a straight segment from :math:`a_k` to
   :math:`b_k`, in the triangle inset by ``margin`` and ``end_margin`` (:func:`inset_triangle`); the
   first inset holds the second, a convex set :math:`S_k`, so every point between is in it too and the
   whole phase holds ``end_margin``; its velocity
   :math:`u_k = (b_k - a_k) / (t_k^1 - t_k^0)`;
2. between the phases (and from the start, and after the last) quintics matching position, velocity
   and acceleration at both ends (zero acceleration on the segments): the reference is C² throughout,
   and C² across re-plans started from the last plan's state (:meth:`SwayPlan.__call__` at the
   re-plan's time); the last quintic ends on the nominal line
   :math:`c(t) = c_0 + \bar v (t - t_0)` ``tail`` [s] after the last phase, which it then follows;
3. the segments' ends from one small QP (the "inner points" of the triangles, chosen together):

   .. math::

       \min_{a, b}\ \sum_j \int \lVert \ddot p_j \rVert^2 dt
       + w_v \sum_k (t_k^1 - t_k^0) \lVert u_k - \bar v \rVert^2
       + w_p \sum_k \lVert a_k - c(t_k^0) \rVert^2 + \lVert b_k - c(t_k^1) \rVert^2
       \quad \text{s.t.}\quad a_k \in S_k(\text{margin}),\ b_k \in S_k(\text{end\_margin}),

   the first sum over the transitions' quintics (their accelerations are linear in the ends; four
   Gauss-Legendre nodes integrate the square exactly): the smoothest sway between the triangles that
   keeps near the command's speed and path.

The segments' velocities follow the triangles, which advance with the footholds: over whole cycles
the reference advances at the nominal velocity. A phase that does not leave ``min_transition`` [s]
after the one before (a crawl of duty 0.75 has no four-foot phase: the triangles of consecutive swings
on opposite sides of a diagonal then meet only on it) is shortened at that end to leave it, and the
margin holds only over what is left; a phase left shorter than ``min_transition`` is left out.

Everything is horizontal, in the world's (x, y) [m]; the CoM's height is not planned here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from wbc._validation import readonly, scalar, vector
from wbc.exceptions import NoSolutionFound, TaskDefinitionError
from wbc.locomotion.support_polygon import SupportPolygon
from wbc.locomotion.swing import Quintic

if TYPE_CHECKING:
    from collections.abc import Callable

    from wbc.locomotion.gait_schedule import GaitSchedule

__all__ = ["CrawlSway", "SupportPhase", "SwayPlan", "inset_triangle", "phase_margin", "support_phases"]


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


@dataclass(frozen=True)
class SwayPlan:
    """A planned CoM reference: quintic pieces end to end, then the nominal line.

    Attributes:
        pieces: The :class:`~wbc.locomotion.swing.Quintic` pieces ``(2,)`` in time order, each starting where
            the one before ends.
        line: After the last piece, the nominal line's point ``(2,)`` [m] at the last piece's end and
            its velocity ``(2,)`` [m/s].
        phases: The :class:`SupportPhase` planned for (as shortened to leave the transitions).
        segments: Each phase's segment ends ``(a_k, b_k)``, shape ``(n_phases, 2, 2)`` [m].
    """

    pieces: tuple[Quintic, ...]
    line: tuple[np.ndarray, np.ndarray]
    phases: tuple[SupportPhase, ...]
    segments: np.ndarray

    @property
    def t0(self) -> float:
        """The plan's start [s]."""
        return self.pieces[0].t0

    @property
    def t_end(self) -> float:
        """When the plan joins the nominal line [s]."""
        return self.pieces[-1].t1

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The reference's position [m], velocity [m/s] and acceleration [m/s²] at ``t`` [s], each ``(2,)``.

        Before the plan's start: its start; after :attr:`t_end`: the nominal line.
        """
        if t >= self.t_end:
            point, velocity = self.line
            return point + velocity * (t - self.t_end), velocity.copy(), np.zeros(2)
        starts = [piece.t0 for piece in self.pieces]
        k = max(0, int(np.searchsorted(starts, t, side="right")) - 1)
        return self.pieces[k](t)


@dataclass(frozen=True)
class CrawlSway:
    """The crawl's CoM sway planner (the module's steps 1-3).

    Attributes:
        margin: The CoM's distance inside each triangle at the phase's start [m], >= 0.
        end_margin: Its distance inside at the phase's end [m], in [0, ``margin``]; ``None`` for ``margin``.
            The segment between holds at least the smaller (a lesser end margin lets the landing foot
            take its load sooner: the CoM nearer the edge between its triangle and the next).
        min_transition: The least time between two phases, and from the plan's start to the first [s], > 0;
            also the shortest phase kept.
        tail: The time from the last phase's end back onto the nominal line [s], > 0.
        speed_weight: The segments' speed error's weight [1/s²] beside the transitions' integrated squared
            acceleration [m²/s³], >= 0.
        path_weight: The segment ends' distance to the nominal path's weight [1/s³], >= 0.
    """

    margin: float = 0.02
    end_margin: float | None = None
    min_transition: float = 0.05
    tail: float = 0.3
    speed_weight: float = 20.0
    path_weight: float = 2.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "margin", scalar("margin", self.margin, minimum=0.0))
        end = self.margin if self.end_margin is None else scalar("end_margin", self.end_margin, minimum=0.0,
                                                                 maximum=self.margin)
        object.__setattr__(self, "end_margin", end)
        for name in ("min_transition", "tail"):
            object.__setattr__(self, name, scalar(name, getattr(self, name), minimum=0.0, strict_minimum=True))
        for name in ("speed_weight", "path_weight"):
            object.__setattr__(self, name, scalar(name, getattr(self, name), minimum=0.0))

    def plan(self, t0: float, start: tuple[np.ndarray, np.ndarray, np.ndarray], nominal: np.ndarray,
             nominal_velocity: np.ndarray, phases: tuple[SupportPhase, ...] | list[SupportPhase],
             first_transition: float | None = None) -> SwayPlan:
        """The reference from ``t0`` [s] over ``phases``.

        Args:
            t0: The plan's start [s].
            start: The reference's position [m], velocity [m/s] and acceleration [m/s²] at ``t0``, each
                ``(2,)`` (a previous plan's at ``t0`` keeps the reference C²).
            nominal: The nominal CoM ``(2,)`` [m] at ``t0`` (the command integrated).
            nominal_velocity: The nominal CoM's velocity ``(2,)`` [m/s] (the command in the world).
            phases: The coming three-foot phases in time order, each starting after ``t0`` and after the
                one before ends; none for a plan straight back onto the nominal line.
            first_transition: The least time from ``t0`` to the first phase [s] (``None``:
                :attr:`min_transition`): a phase that starts sooner starts then, and one that ends sooner is
                left out. A plan from a reference that was not swaying needs longer than one between phases.

        Raises:
            TaskDefinitionError: Bad shapes, phases not :class:`SupportPhase` or out of order.
        """
        t0 = scalar("t0", t0)
        if len(start) != 3:
            msg = f"start must be (position, velocity, acceleration), got {start!r}"
            raise TaskDefinitionError(msg)
        p0, v0, a0 = (vector(name, x, 2) for name, x in zip(("position", "velocity", "acceleration"), start,
                                                             strict=True))
        c0, cv = vector("nominal", nominal, 2), vector("nominal_velocity", nominal_velocity, 2)
        first = self.min_transition if first_transition is None else scalar("first_transition", first_transition,
                                                                              minimum=0.0, strict_minimum=True)
        phases = self._spaced(t0, phases, first)
        t_line = (phases[-1].end if phases else t0) + self.tail
        line_point = c0 + cv * (t_line - t0)
        ends = self._segment_ends(t0, (p0, v0, a0), c0, cv, phases, line_point)
        pieces: list[Quintic] = []
        state, t = (p0, v0, a0), t0
        for phase, (a, b) in zip(phases, ends, strict=True):
            u = (b - a) / (phase.end - phase.start)
            pieces.append(Quintic.from_boundary(t, phase.start - t, state, (a, u, np.zeros(2))))
            pieces.append(Quintic.from_boundary(phase.start, phase.end - phase.start, (a, u, np.zeros(2)),
                                                (b, u, np.zeros(2))))
            state, t = (b, u, np.zeros(2)), phase.end
        pieces.append(Quintic.from_boundary(t, self.tail, state, (line_point, cv, np.zeros(2))))
        return SwayPlan(tuple(pieces), (readonly(line_point), readonly(cv.copy())), tuple(phases),
                        readonly(np.array(ends).reshape(len(phases), 2, 2)))

    def _segment_ends(self, t0: float, start: tuple[np.ndarray, np.ndarray, np.ndarray], c0: np.ndarray,
                      cv: np.ndarray, phases: list[SupportPhase], line_point: np.ndarray) -> list[np.ndarray]:
        """The segments' ends ``(a_k, b_k)``: the QP of the module's step 3, each ``(2, 2)`` [m].

        The unknowns ``z`` are ``(a_k, b_k)`` of each phase in turn, ``4 n_phases``; every cost term is a
        weighted residual affine in ``z`` (a row of ``[z, 1]``), the constraints each end's three half-planes.
        """
        n = 4 * len(phases)
        if n == 0:
            return []
        rows: list[np.ndarray] = []  # weighted residuals, rows of [z, constant]: r = R z + r0

        def variable(k: int, end: int, d: int) -> np.ndarray:
            row = np.zeros(n + 1)
            row[4 * k + 2 * end + d] = 1.0
            return row

        def constant(value: float) -> np.ndarray:
            row = np.zeros(n + 1)
            row[n] = value
            return row

        def speed(k: int, d: int) -> np.ndarray:
            return (variable(k, 1, d) - variable(k, 0, d)) / (phases[k].end - phases[k].start)

        times = [t0] + [x for p in phases for x in (p.start, p.end)] + [phases[-1].end + self.tail]
        for j in range(len(phases) + 1):  # the transitions: before each phase, then the tail
            duration = times[2 * j + 1] - times[2 * j]
            M = _acceleration_map(duration)
            for d in range(2):
                if j == 0:
                    first = [constant(float(x[d])) for x in start]
                else:
                    first = [variable(j - 1, 1, d), speed(j - 1, d), constant(0.0)]
                if j < len(phases):
                    last = [variable(j, 0, d), speed(j, d), constant(0.0)]
                else:
                    last = [constant(float(line_point[d])), constant(float(cv[d])), constant(0.0)]
                rows.extend(M @ np.array(first + last))
        for k, phase in enumerate(phases):  # the segments: the nominal speed, near the nominal path
            for d in range(2):
                rows.append(math.sqrt(self.speed_weight * (phase.end - phase.start)) * (speed(k, d) - constant(cv[d])))
                for end, at in ((0, phase.start), (1, phase.end)):
                    nominal = float(c0[d] + cv[d] * (at - t0))
                    rows.append(math.sqrt(self.path_weight) * (variable(k, end, d) - constant(nominal)))
        R = np.array(rows)
        P, q = 2.0 * R[:, :n].T @ R[:, :n], 2.0 * R[:, :n].T @ R[:, n]
        G, h = [], []
        for k, phase in enumerate(phases):
            for end, margin in enumerate((self.margin, self.end_margin)):
                vertices = inset_triangle(phase.triangle, margin).vertices  # type: ignore[arg-type]
                for normal, offset in _half_planes(vertices):
                    row = np.zeros(n)
                    row[4 * k + 2 * end: 4 * k + 2 * end + 2] = normal
                    G.append(row)
                    h.append(offset)
        z = _solve(P + 1e-12 * np.eye(n), q, np.array(G), np.array(h))
        return [z[4 * k: 4 * k + 4].reshape(2, 2) for k in range(len(phases))]

    def _spaced(self, t0: float, phases: tuple[SupportPhase, ...] | list[SupportPhase],
                first: float) -> list[SupportPhase]:
        """``phases`` shortened where they leave less than :attr:`min_transition` before them (``first`` [s] from ``t0``)."""
        out: list[SupportPhase] = []
        previous_end = t0
        for k, phase in enumerate(phases):
            if not isinstance(phase, SupportPhase):
                msg = f"phases[{k}] must be a SupportPhase, got {phase!r}"
                raise TaskDefinitionError(msg)
            if out and phase.end <= out[-1].end:
                msg = f"phases[{k}] must end after phases[{k - 1}] ({out[-1].end:g} s), got {phase.end:g} s"
                raise TaskDefinitionError(msg)
            start, gap = phase.start, phase.start - previous_end
            if not out and gap < first:  # from the plan's start: the phase starts later
                start = t0 + first
            elif out and gap < self.min_transition:  # between two phases: each gives up half of what is missing
                half = 0.5 * (self.min_transition - gap)
                before = out[-1]
                if before.end - half > before.start:
                    out[-1] = SupportPhase(before.start, before.end - half, before.triangle)
                    start = phase.start + half
                previous_end = out[-1].end
                start = max(start, previous_end + self.min_transition)
            if phase.end - start < self.min_transition:
                continue  # too little of the phase is left to hold: its segment's speed would be unbounded
            out.append(SupportPhase(start, phase.end, phase.triangle))
            previous_end = phase.end
        return out


#: Gauss-Legendre nodes over each transition for its integrated squared acceleration (a quintic's
#: acceleration is cubic, its square of degree 6: four nodes integrate it exactly).
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(4)


def _acceleration_map(duration: float) -> np.ndarray:
    """``(4, 6)``: a quintic's boundary values ``(x0, v0, a0, x1, v1, a1)`` to its weighted accelerations at the nodes.

    The squared norm of the product is the integral of the squared acceleration over ``duration`` [s].
    """
    s = 0.5 * (_NODES + 1.0) * duration
    out = np.zeros((len(s), 6))
    for j in range(6):
        ends = np.zeros(6)
        ends[j] = 1.0
        quintic = Quintic.from_boundary(0.0, duration, tuple(ends[:3]), tuple(ends[3:]))
        c = quintic.coefficients
        out[:, j] = 2 * c[2] + 6 * c[3] * s + 12 * c[4] * s**2 + 20 * c[5] * s**3
    return out * np.sqrt(0.5 * duration * _WEIGHTS)[:, None]


def _half_planes(vertices: np.ndarray) -> list[tuple[np.ndarray, float]]:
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


def _solve(P: np.ndarray, q: np.ndarray, G: np.ndarray, h: np.ndarray) -> np.ndarray:
    """The small dense QP min ½ zᵀPz + qᵀz, G z <= h (qpsolvers' quadprog, imported on first use)."""
    import qpsolvers

    z = qpsolvers.solve_qp(P, q, G, h, solver="quadprog")
    if z is None:
        msg = "the sway's QP found no solution (its triangles' insets are never empty: a numerical failure)"
        raise NoSolutionFound(msg)
    return np.asarray(z, dtype=float)


def phase_margin(plan: SwayPlan, samples: int = 50) -> float:
    """The least distance inside its triangle of the planned reference over every phase [m] (negative outside).

    Sampled ``samples`` times per phase, its ends included.
    """
    least = math.inf
    for phase in plan.phases:
        polygon = SupportPolygon.from_points(phase.triangle)
        for t in np.linspace(phase.start, phase.end, samples):
            least = min(least, -polygon.signed_distance(plan(float(t))[0]))
    return least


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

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

import numpy as np

from wbc._validation import readonly, scalar, vector
from wbc.exceptions import NoSolutionFound, TaskDefinitionError
from wbc.locomotion.support_phases import SupportPhase, half_planes, inset_triangle, support_phases
from wbc.locomotion.sway_plan import SwayPlan, acceleration_map, phase_margin
from wbc.locomotion.swing import Quintic

__all__ = ["CrawlSway", "SupportPhase", "SwayPlan", "inset_triangle", "phase_margin", "support_phases"]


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
            M = acceleration_map(duration)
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
                for normal, offset in half_planes(vertices):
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


def _solve(P: np.ndarray, q: np.ndarray, G: np.ndarray, h: np.ndarray) -> np.ndarray:
    """The small dense QP min ½ zᵀPz + qᵀz, G z <= h (qpsolvers' quadprog, imported on first use)."""
    import qpsolvers

    z = qpsolvers.solve_qp(P, q, G, h, solver="quadprog")
    if z is None:
        msg = "the sway's QP found no solution (its triangles' insets are never empty: a numerical failure)"
        raise NoSolutionFound(msg)
    return np.asarray(z, dtype=float)

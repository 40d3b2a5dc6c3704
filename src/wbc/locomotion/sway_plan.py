"""A planned CoM sway: quintic pieces end to end, then the nominal line (:class:`SwayPlan`), and its margin."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wbc.locomotion.support_phases import SupportPhase
from wbc.locomotion.support_polygon import SupportPolygon
from wbc.locomotion.swing import Quintic

__all__ = ["SwayPlan", "acceleration_map", "phase_margin"]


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


#: Gauss-Legendre nodes over each transition for its integrated squared acceleration (a quintic's
#: acceleration is cubic, its square of degree 6: four nodes integrate it exactly).
_NODES, _WEIGHTS = np.polynomial.legendre.leggauss(4)


def acceleration_map(duration: float) -> np.ndarray:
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

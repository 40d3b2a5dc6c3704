r"""A swing foot's trajectory: lift-off to touchdown, at rest at both ends, over an apex.

Horizontally the foot follows a quintic from the lift-off point to the
touchdown point, :math:`p(s) = p_0 + (p_1 - p_0)(10 s^3 - 15 s^4 + 6 s^5)`,
:math:`s = (t - t_0)/T`: zero velocity and zero acceleration at both ends.
Vertically it follows two quintic halves, each at rest at its ends: up from
:math:`z_0` to the apex :math:`z_a = \max(z_0, z_1) + h` at mid-swing, then
down to :math:`z_1`, so the apex is the highest point and lies at mid-swing.
Position, velocity and acceleration are continuous (C²) throughout.

Re-planned footholds. :meth:`SwingTrajectory.retarget` moves the touchdown
point (and optionally its time) mid-swing: the horizontal quintic is rebuilt
from the foot's current position, velocity and acceleration to the new
point at rest over the remaining time, and the vertical piece in progress
likewise (towards the new apex before mid-swing, towards the new ground
height after), so position, velocity and acceleration stay continuous. A
late touchdown extends the swing downwards the same way:
``retarget(t, touchdown - [0, 0, depth], t_touchdown=t + duration)``.
Moving the target close to touchdown asks for large accelerations (they
grow as the remaining time to the power -2): freeze the foothold in the
swing's last part.

All positions are in the world frame [m], z up.

The arithmetic runs in Python floats, coordinate by coordinate, the same
operations in the same order as numpy's on the arrays (the same numbers):
a walker evaluates and re-plans these every control step, and numpy's
per-call cost on two- and three-vectors is most of the time there.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from wbc._validation import readonly, scalar, vector
from wbc.exceptions import TaskDefinitionError

__all__ = ["Quintic", "SwingTrajectory"]


@dataclass(frozen=True)
class Quintic:
    r"""A quintic polynomial in time, :math:`x(t) = \sum_k c_k (t - t_0)^k` for :math:`t \in [t_0, t_0 + T]`.

    Outside the interval it holds its end values (position, velocity, acceleration).

    Attributes:
        t0: Start time [s].
        duration: Duration :math:`T` [s], > 0.
        coefficients: Shape ``(6, d)``: row k multiplies :math:`(t - t_0)^k`.
    """

    t0: float
    duration: float
    coefficients: np.ndarray

    @classmethod
    def from_boundary(
        cls, t0: float, duration: float, start: tuple[np.ndarray, ...], end: tuple[np.ndarray, ...]
    ) -> Quintic:
        """The quintic with position, velocity and acceleration ``start`` at ``t0`` and ``end`` at ``t0 + duration``.

        Args:
            t0: Start time [s].
            duration: Duration [s], > 0.
            start: ``(x0, v0, a0)``, each of shape ``(d,)`` [m, m/s, m/s²].
            end: ``(x1, v1, a1)``, each of shape ``(d,)``.
        """
        T = float(duration)
        columns = _columns(*start, *end)
        rows: list[list[float]] = [[], [], [], [], [], []]
        for x0, v0, a0, x1, v1, a1 in columns:
            h = x1 - x0
            rows[0].append(x0)
            rows[1].append(v0)
            rows[2].append(0.5 * a0)
            rows[3].append((20 * h - (8 * v1 + 12 * v0) * T - (3 * a0 - a1) * T**2) / (2 * T**3))
            rows[4].append((-30 * h + (14 * v1 + 16 * v0) * T + (3 * a0 - 2 * a1) * T**2) / (2 * T**4))
            rows[5].append((12 * h - 6 * (v1 + v0) * T - (a0 - a1) * T**2) / (2 * T**5))
        coefficients = np.array(rows)
        if np.ndim(start[0]) == 0:  # scalar ends: coefficients of shape (6,)
            coefficients = coefficients[:, 0]
        return cls(float(t0), T, readonly(coefficients))

    @property
    def t1(self) -> float:
        """End time [s]."""
        return self.t0 + self.duration

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at ``t`` [s], each of shape ``(d,)``."""
        shape = self.coefficients.shape[1:]
        return tuple(np.array(values).reshape(shape) for values in self.values(t))  # type: ignore[return-value]

    def values(self, t: float) -> tuple[list[float], list[float], list[float]]:
        """:meth:`__call__` as lists of floats, one per coordinate."""
        s = min(max(t - self.t0, 0.0), self.duration)
        x, v, a = [], [], []
        c = self.coefficients
        for c0, c1, c2, c3, c4, c5 in (c.T if c.ndim == 2 else c[:, None].T).tolist():
            x.append(c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5)))))
            v.append(c1 + s * (2 * c2 + s * (3 * c3 + s * (4 * c4 + s * 5 * c5))))
            a.append(2 * c2 + s * (6 * c3 + s * (12 * c4 + s * 20 * c5)))
        return x, v, a


def _floats(a: Any) -> list[float]:
    """An end value as a list of floats (a list of floats as it is)."""
    if isinstance(a, list):
        return a
    return np.asarray(a, dtype=float).reshape(-1).tolist()


def _columns(*ends: Any) -> list[tuple[float, ...]]:
    """The six end values per coordinate: ``(x0, v0, a0, x1, v1, a1)`` each."""
    return list(zip(*(_floats(a) for a in ends), strict=True))


def _rest(x: list[float]) -> tuple[list[float], list[float], list[float]]:
    return x, [0.0] * len(x), [0.0] * len(x)


def _point(name: str, point: Any) -> np.ndarray:
    """``vector(name, point, 3)`` (read-only), without its cost for a finite float array of shape (3,)."""
    if isinstance(point, np.ndarray) and point.shape == (3,) and point.dtype == np.float64:
        if all(math.isfinite(x) for x in point.tolist()):
            return readonly(point.copy())
    return readonly(vector(name, point, 3))


@dataclass(frozen=True)
class SwingTrajectory:
    """A swing foot's path; build it with :meth:`plan`, evaluate it with ``trajectory(t)``.

    Attributes:
        liftoff: Lift-off point in the world, shape ``(3,)`` [m].
        touchdown: Touchdown point in the world, shape ``(3,)`` [m].
        t_liftoff: Lift-off time [s].
        t_touchdown: Touchdown time [s].
        apex_height: Height of the apex above the higher end [m], >= 0.
        horizontal: The (x, y) quintic (its ``coefficients`` of shape ``(6, 2)``).
        vertical: The z quintics, consecutive in time (rise then fall).
    """

    liftoff: np.ndarray
    touchdown: np.ndarray
    t_liftoff: float
    t_touchdown: float
    apex_height: float
    horizontal: Quintic
    vertical: tuple[Quintic, ...]

    @classmethod
    def plan(
        cls, liftoff: np.ndarray, touchdown: np.ndarray, t_liftoff: float, duration: float, apex_height: float
    ) -> SwingTrajectory:
        """A swing from ``liftoff`` at ``t_liftoff`` to ``touchdown`` ``duration`` later.

        Args:
            liftoff: Lift-off point, shape ``(3,)`` [m], world frame.
            touchdown: Touchdown point, shape ``(3,)`` [m], world frame.
            t_liftoff: Lift-off time [s].
            duration: Swing duration [s], > 0.
            apex_height: Apex above the higher of the two ends [m], >= 0.

        Raises:
            TaskDefinitionError: A point not of shape ``(3,)`` or not finite, ``duration`` <= 0,
                ``apex_height`` < 0.
        """
        p0 = _point("liftoff", liftoff)
        p1 = _point("touchdown", touchdown)
        t0 = scalar("t_liftoff", t_liftoff)
        T = scalar("duration", duration, minimum=0.0, strict_minimum=True)
        h = scalar("apex_height", apex_height, minimum=0.0)
        start, end = p0.tolist(), p1.tolist()
        horizontal = Quintic.from_boundary(t0, T, _rest(start[:2]), _rest(end[:2]))
        apex = max(start[2], end[2]) + h
        rise = Quintic.from_boundary(t0, T / 2, _rest(start[2:]), _rest([apex]))
        fall = Quintic.from_boundary(t0 + T / 2, T / 2, _rest([apex]), _rest(end[2:]))
        return cls(p0, p1, t0, t0 + T, h, horizontal, (rise, fall))

    @property
    def duration(self) -> float:
        """Swing duration [s]."""
        return self.t_touchdown - self.t_liftoff

    @property
    def apex(self) -> float:
        """The apex's height in the world [m]: ``max(liftoff z, touchdown z) + apex_height``."""
        return max(self.liftoff[2], self.touchdown[2]) + self.apex_height

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position, velocity and acceleration at ``t`` [s], each of shape ``(3,)`` [m, m/s, m/s²].

        Before lift-off the foot is at rest at ``liftoff``, after touchdown at rest at ``touchdown``.
        """
        return tuple(np.array(values) for values in self.values(t))  # type: ignore[return-value]

    def values(self, t: float) -> tuple[list[float], list[float], list[float]]:
        """:meth:`__call__` as lists of three floats."""
        xy, vxy, axy = self.horizontal.values(t)
        piece = next((q for q in self.vertical if t < q.t1), self.vertical[-1])
        z, vz, az = piece.values(t)
        return xy + z, vxy + vz, axy + az

    def retarget(self, t: float, touchdown: np.ndarray, t_touchdown: float | None = None) -> SwingTrajectory:
        """The same swing from time ``t`` on, ending at ``touchdown`` (at ``t_touchdown``, default unchanged).

        Position, velocity and acceleration at ``t`` are those of this
        trajectory; before lift-off the whole swing is planned anew. The
        result describes the swing from ``t`` on (before ``t`` it holds the
        state at ``t``).

        Args:
            t: When the foothold moves [s].
            touchdown: The new touchdown point, shape ``(3,)`` [m], world frame.
            t_touchdown: The new touchdown time [s], > ``t``; ``None`` keeps this one's.

        Raises:
            TaskDefinitionError: ``touchdown`` not of shape ``(3,)``, or the touchdown time not after ``t``.
        """
        p1 = _point("touchdown", touchdown)
        t = scalar("t", t)
        t1 = self.t_touchdown if t_touchdown is None else scalar("t_touchdown", t_touchdown)
        if t1 <= max(t, self.t_liftoff):
            msg = f"t_touchdown must be after t = {max(t, self.t_liftoff):.6g} s, got {t1:.6g} s"
            raise TaskDefinitionError(msg)
        if t <= self.t_liftoff:
            return self.plan(self.liftoff, p1, self.t_liftoff, t1 - self.t_liftoff, self.apex_height)
        p, v, a = self.values(t)
        end = p1.tolist()
        horizontal = Quintic.from_boundary(t, t1 - t, (p[:2], v[:2], a[:2]), _rest(end[:2]))
        apex = float(max(self.liftoff[2], p1[2]) + self.apex_height)
        middle = 0.5 * (self.t_liftoff + t1)
        now = (p[2:], v[2:], a[2:])
        if t < middle:
            rise = Quintic.from_boundary(t, middle - t, now, _rest([apex]))
            vertical = (rise, Quintic.from_boundary(middle, t1 - middle, _rest([apex]), _rest(end[2:])))
        else:
            vertical = (Quintic.from_boundary(t, t1 - t, now, _rest(end[2:])),)
        return SwingTrajectory(self.liftoff, p1, self.t_liftoff, t1, self.apex_height, horizontal, vertical)

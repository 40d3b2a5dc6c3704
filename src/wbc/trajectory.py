"""Reference trajectories for Cartesian tasks."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from wbc._validation import scalar, vector
from wbc.spec import (
    CIRCLE_REFERENCE, FIGURE_EIGHT_REFERENCE, FIXED_REFERENCE, LINE_REFERENCE, MINIMUM_JERK_REFERENCE,
    REFERENCE_PARAMS,
)


def _form(kind: int, *values: object) -> np.ndarray:
    """A reference's compiled form (:mod:`wbc.spec`): its kind, a zero offset, then ``values`` flattened."""
    row = np.zeros(REFERENCE_PARAMS)
    row[0] = kind
    flat = np.concatenate([np.ravel(np.asarray(value, dtype=float)) for value in values])
    row[4 : 4 + flat.shape[0]] = flat
    return row


def compiled_form(reference: object) -> np.ndarray | None:
    """The compiled form of a reference (:mod:`wbc.spec`), or ``None`` for one only Python can evaluate.

    The shipped trajectories have one (their ``compiled_form()``); any other
    callable is evaluated in Python at every step.
    """
    method = getattr(reference, "compiled_form", None)
    return None if method is None else method()


class Reference(Protocol):
    """A Cartesian reference: position, velocity and acceleration at time t."""

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(x, xd, xdd)``, each of shape ``(3,)`` [m, m/s, m/s²]."""
        ...


@dataclass(frozen=True)
class Circle:
    r"""A horizontal circle traced at constant angular rate (the lab's path).

    .. math::

        x(t) = c + r\,[\cos \omega t,\ \sin \omega t,\ 0], \qquad \omega = 2\pi f

    Attributes:
        center: Centre of the circle in the world, shape ``(3,)`` [m].
        radius: Radius [m], >= 0.
        frequency_hz: Laps per second [Hz].
    """

    center: np.ndarray = (0.4, 0.0, 0.5)  # type: ignore[assignment]
    radius: float = 0.10
    frequency_hz: float = 0.25

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", vector("center", self.center, 3))
        object.__setattr__(self, "radius", scalar("radius", self.radius, minimum=0.0))
        object.__setattr__(self, "frequency_hz", scalar("frequency_hz", self.frequency_hz))
        self.center.setflags(write=False)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(x, xd, xdd)`` at time ``t`` [s]."""
        omega = 2.0 * math.pi * self.frequency_hz
        c, s = math.cos(omega * t), math.sin(omega * t)
        r = self.radius
        x = np.array([self.center[0] + r * c, self.center[1] + r * s, self.center[2]])
        xd = np.array([-r * omega * s, r * omega * c, 0.0])
        xdd = np.array([-r * omega * omega * c, -r * omega * omega * s, 0.0])
        return x, xd, xdd

    def compiled_form(self) -> np.ndarray:
        """Centre, radius and frequency as the compiled step evaluates them (:mod:`wbc.spec`)."""
        return _form(CIRCLE_REFERENCE, self.center, self.radius, self.frequency_hz)


@dataclass(frozen=True)
class Fixed:
    """A constant Cartesian target.

    Attributes:
        position: Target position in the world, shape ``(3,)`` [m].
    """

    position: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "position", vector("position", self.position, 3))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(x, 0, 0)``."""
        return self.position.copy(), np.zeros(3), np.zeros(3)

    def compiled_form(self) -> np.ndarray:
        """The position as the compiled step evaluates it (:mod:`wbc.spec`)."""
        return _form(FIXED_REFERENCE, self.position)


@dataclass(frozen=True)
class Line:
    r"""A straight segment traced back and forth at constant speed, a triangle wave in time.

    .. math::

        x(t) = a + s(t)\,(b - a), \qquad s(t) = \text{triangle}(t / T) \in [0, 1]

    The velocity jumps at the ends (a Cartesian task takes it as a step).

    Attributes:
        start: One end, shape ``(3,)`` [m].
        end: The other end, shape ``(3,)`` [m].
        period: Time of one round trip [s], > 0.
    """

    start: np.ndarray
    end: np.ndarray
    period: float = 4.0

    def __post_init__(self) -> None:
        for name in ("start", "end"):
            object.__setattr__(self, name, vector(name, getattr(self, name), 3))
            getattr(self, name).setflags(write=False)
        object.__setattr__(self, "period", scalar("period", self.period, minimum=0.0, strict_minimum=True))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(x, xd, xdd)`` at time ``t`` [s]."""
        phase = (t / self.period) % 1.0
        s, ds = (2.0 * phase, 2.0) if phase < 0.5 else (2.0 - 2.0 * phase, -2.0)
        d = self.end - self.start
        return self.start + s * d, ds / self.period * d, np.zeros(3)

    def compiled_form(self) -> np.ndarray:
        """Ends and period as the compiled step evaluates them (:mod:`wbc.spec`)."""
        return _form(LINE_REFERENCE, self.start, self.end, self.period)


@dataclass(frozen=True)
class FigureEight:
    r"""A horizontal figure eight (a Gerono lemniscate) traced at constant angular rate.

    .. math::

        x(t) = c + [\,a \sin \omega t,\ \tfrac{a}{2} \sin 2\omega t,\ 0\,], \qquad \omega = 2\pi f

    Attributes:
        center: Crossing point, shape ``(3,)`` [m].
        amplitude: Half-length :math:`a` along x [m], >= 0 (half as wide along y).
        frequency_hz: Figures per second [Hz].
    """

    center: np.ndarray = (0.4, 0.0, 0.5)  # type: ignore[assignment]
    amplitude: float = 0.10
    frequency_hz: float = 0.2

    def __post_init__(self) -> None:
        object.__setattr__(self, "center", vector("center", self.center, 3))
        object.__setattr__(self, "amplitude", scalar("amplitude", self.amplitude, minimum=0.0))
        object.__setattr__(self, "frequency_hz", scalar("frequency_hz", self.frequency_hz))
        self.center.setflags(write=False)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(x, xd, xdd)`` at time ``t`` [s]."""
        w, a = 2.0 * math.pi * self.frequency_hz, self.amplitude
        s1, c1, s2, c2 = math.sin(w * t), math.cos(w * t), math.sin(2 * w * t), math.cos(2 * w * t)
        x = self.center + np.array([a * s1, 0.5 * a * s2, 0.0])
        xd = np.array([a * w * c1, a * w * c2, 0.0])
        xdd = np.array([-a * w * w * s1, -2.0 * a * w * w * s2, 0.0])
        return x, xd, xdd

    def compiled_form(self) -> np.ndarray:
        """Centre, amplitude and frequency as the compiled step evaluates them (:mod:`wbc.spec`)."""
        return _form(FIGURE_EIGHT_REFERENCE, self.center, self.amplitude, self.frequency_hz)


@dataclass(frozen=True)
class MinimumJerk:
    r"""A point-to-point move with minimum jerk (Flash and Hogan), at rest at both ends.

    .. math::

        x(t) = a + (b - a)\,(10\tau^3 - 15\tau^4 + 6\tau^5), \qquad \tau = \mathrm{clip}((t - t_0)/T, 0, 1)

    Before ``t0`` it holds ``start``; after ``t0 + duration``, ``end``.

    Attributes:
        start: Start point, shape ``(3,)`` [m].
        end: End point, shape ``(3,)`` [m].
        duration: Length of the move :math:`T` [s], > 0.
        t0: Start time [s].
    """

    start: np.ndarray
    end: np.ndarray
    duration: float = 2.0
    t0: float = 0.0

    def __post_init__(self) -> None:
        for name in ("start", "end"):
            object.__setattr__(self, name, vector(name, getattr(self, name), 3))
            getattr(self, name).setflags(write=False)
        object.__setattr__(self, "duration", scalar("duration", self.duration, minimum=0.0, strict_minimum=True))
        object.__setattr__(self, "t0", scalar("t0", self.t0))

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(x, xd, xdd)`` at time ``t`` [s]."""
        T = self.duration
        tau = min(max((t - self.t0) / T, 0.0), 1.0)
        s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        ds = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
        d = self.end - self.start
        return self.start + s * d, ds * d, dds * d

    def compiled_form(self) -> np.ndarray:
        """Ends, duration and start time as the compiled step evaluates them (:mod:`wbc.spec`)."""
        return _form(MINIMUM_JERK_REFERENCE, self.start, self.end, self.duration, self.t0)


@dataclass(frozen=True)
class Shifted:
    """A reference translated by a constant offset: another frame following the same path.

    Attributes:
        reference: The reference to follow.
        offset: Added to its position, shape ``(3,)`` [m].
    """

    reference: Reference
    offset: np.ndarray

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(x + offset, xd, xdd)`` at time ``t`` [m, m/s, m/s²]."""
        x, xd, xdd = self.reference(t)
        return x + self.offset, xd, xdd

    def compiled_form(self) -> np.ndarray | None:
        """The inner reference's compiled form with the offset added, or ``None`` if it has none (:mod:`wbc.spec`)."""
        inner = compiled_form(self.reference)
        if inner is None:
            return None
        offset = np.asarray(self.offset, dtype=float)
        if offset.shape != (3,) or not np.all(np.isfinite(offset)):
            return None  # evaluated in Python, whose checks name the problem
        inner = inner.copy()
        inner[1:4] += offset
        return inner

"""Reference trajectories for Cartesian tasks."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from wbc._validation import scalar, vector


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

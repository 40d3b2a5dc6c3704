"""Stiffness and damping as one value object."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from wbc._validation import nonnegative_vector, positive_integer, readonly, scalar
from wbc.exceptions import TaskDefinitionError


@dataclass(frozen=True)
class Gains:
    r"""Diagonal spring-damper gains of a task with ``k`` axes.

    The task renders :math:`f = K e + D \dot e` with :math:`K = \mathrm{diag}`
    (stiffness) and :math:`D = \mathrm{diag}` (damping).

    Attributes:
        stiffness: Shape ``(k,)``, >= 0 [N/m] (or [N·m/rad] for angular axes).
        damping: Shape ``(k,)``, >= 0 [N·s/m] (or [N·m·s/rad]).
    """

    stiffness: np.ndarray
    damping: np.ndarray

    def __init__(self, stiffness: Any, damping: Any, size: int = 3) -> None:
        """Build gains, broadcasting scalars to ``size`` axes.

        Raises:
            TaskDefinitionError: A gain is negative, NaN, inf or of the wrong
                shape, or ``size`` is not a positive integer.
        """
        size = positive_integer("size", size)
        object.__setattr__(self, "stiffness", readonly(nonnegative_vector("stiffness", stiffness, size)))
        object.__setattr__(self, "damping", readonly(nonnegative_vector("damping", damping, size)))

    @classmethod
    def critically_damped(cls, stiffness: Any, mass: Any = 1.0, size: int = 3) -> Gains:
        r"""Gains with :math:`D = 2\sqrt{K m}`: critical damping for mass ``m``.

        With ``mass = 1`` this is the lab's rule :math:`K_d = 2\sqrt{K_p}`,
        which is critical only for a 1 kg effective mass.

        Args:
            stiffness: Stiffness per axis, scalar or ``(size,)`` [N/m].
            mass: Effective mass per axis, scalar or ``(size,)`` [kg].
            size: Number of axes.
        """
        K = nonnegative_vector("stiffness", stiffness, size)
        m = nonnegative_vector("mass", mass, size)
        return cls(K, 2.0 * np.sqrt(K * m), size)

    @classmethod
    def with_damping_ratio(cls, stiffness: Any, ratio: float, mass: Any = 1.0, size: int = 3) -> Gains:
        r"""Gains with :math:`D = 2\zeta\sqrt{K m}`.

        Raises:
            TaskDefinitionError: ``ratio`` is negative or above 10.
        """
        zeta = scalar("damping_ratio", ratio, minimum=0.0, maximum=10.0)
        K = nonnegative_vector("stiffness", stiffness, size)
        m = nonnegative_vector("mass", mass, size)
        return cls(K, 2.0 * zeta * np.sqrt(K * m), size)


def updated_gain(name: str, current: np.ndarray, value: Any) -> np.ndarray:
    """Return a task's gain vector with ``value`` set, validated and read-only.

    ``value`` is a scalar or a ``(3,)`` vector for the translational axes (the
    rotational ones, if any, are kept), or a vector of the gain's full size.
    Lists, tuples, integers and arrays are all accepted.

    Raises:
        TaskDefinitionError: A negative, NaN or infinite entry, or a shape that
            is neither 3 nor the gain's size (the message names ``name``).
    """
    size = current.shape[0]
    try:
        shape = np.shape(value) if not isinstance(value, str) else None
    except (TypeError, ValueError):  # ragged lists: refused by the check below
        shape = None
    if shape == (size,) or shape is None:
        return readonly(nonnegative_vector(name, value, size))
    if shape not in ((), (3,)):
        shapes = "shape (3,)" if size == 3 else f"shape (3,) or shape ({size},)"
        msg = f"{name} must be a scalar or {shapes}, got shape {shape}"
        raise TaskDefinitionError(msg)
    translational = nonnegative_vector(name, value, 3)
    out = np.array(current, dtype=float)
    out[:3] = translational
    return readonly(out)

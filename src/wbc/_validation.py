"""Input checks shared by the library's constructors and setters.

Each helper raises :class:`wbc.TaskDefinitionError` with a message that names
the parameter, what was expected and what was received, so bad input never
surfaces as a traceback from deep inside numpy or Pinocchio.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from wbc.exceptions import TaskDefinitionError


def _describe(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."


def _is_complex(value: Any) -> bool:
    try:
        return bool(np.iscomplexobj(value))
    except (TypeError, ValueError):  # ragged or odd input: the conversion below refuses it
        return False


def ndim_of(value: Any) -> int | None:
    """``np.ndim(value)``, or ``None`` for input numpy cannot shape (ragged lists)."""
    try:
        return int(np.ndim(value))
    except (TypeError, ValueError):
        return None


def vector(name: str, value: Any, size: int | None = None) -> np.ndarray:
    """Return ``value`` as a finite float vector, or raise.

    Args:
        name: Parameter name used in the error message.
        value: Anything ``np.asarray`` accepts.
        size: Required length, or ``None`` for any length.

    Returns:
        A new, contiguous float64 array of shape ``(size,)``.

    Raises:
        TaskDefinitionError: Wrong shape, not numeric, NaN or inf.
    """
    if isinstance(value, (bool, np.bool_)) or getattr(value, "dtype", None) == np.bool_:
        msg = f"{name} must be a numeric vector, got booleans {_describe(value)}"
        raise TaskDefinitionError(msg)
    if _is_complex(value):
        msg = f"{name} must be a real vector, got complex {_describe(value)}"
        raise TaskDefinitionError(msg)
    try:
        array = np.array(value, dtype=float)
    except (TypeError, ValueError):
        msg = f"{name} must be a numeric vector, got {_describe(value)}"
        raise TaskDefinitionError(msg) from None
    if array.ndim != 1 or (size is not None and array.shape[0] != size):
        expected = f"({size},)" if size is not None else "(n,)"
        msg = f"{name} must have shape {expected}, got shape {array.shape}"
        raise TaskDefinitionError(msg)
    if not np.all(np.isfinite(array)):
        msg = f"{name} must be finite, got {_describe(value)}"
        raise TaskDefinitionError(msg)
    return array


def scalar(
    name: str,
    value: Any,
    *,
    minimum: float | None = None,
    maximum: float | None = None,
    strict_minimum: bool = False,
) -> float:
    """Return ``value`` as a finite float within bounds, or raise.

    Args:
        name: Parameter name used in the error message.
        value: The value to check.
        minimum: Lower bound, or ``None``.
        maximum: Upper bound, or ``None``.
        strict_minimum: Whether the lower bound itself is excluded.

    Returns:
        The value as a float.

    Raises:
        TaskDefinitionError: Not a number, NaN, inf, or out of range.
    """
    if isinstance(value, (bool, np.bool_, complex, np.complexfloating)):
        msg = f"{name} must be a real number, got {value!r}"
        raise TaskDefinitionError(msg)
    try:
        number = float(value)
    except (TypeError, ValueError):
        msg = f"{name} must be a number, got {_describe(value)}"
        raise TaskDefinitionError(msg) from None
    if not math.isfinite(number):
        msg = f"{name} must be finite, got {number}"
        raise TaskDefinitionError(msg)
    if minimum is not None:
        if strict_minimum and number <= minimum:
            msg = f"{name} must be > {minimum:g}, got {number:g}"
            raise TaskDefinitionError(msg)
        if not strict_minimum and number < minimum:
            msg = f"{name} must be >= {minimum:g}, got {number:g}"
            raise TaskDefinitionError(msg)
    if maximum is not None and number > maximum:
        msg = f"{name} must be <= {maximum:g}, got {number:g}"
        raise TaskDefinitionError(msg)
    return number


def nonnegative_vector(name: str, value: Any, size: int) -> np.ndarray:
    """Return a finite vector of length ``size`` whose entries are all >= 0.

    A scalar is broadcast to every entry.

    Raises:
        TaskDefinitionError: Wrong shape, NaN, inf or a negative entry.
    """
    if ndim_of(value) == 0:
        value = np.full(size, scalar(name, value))
    array = vector(name, value, size)
    if np.any(array < 0.0):
        msg = f"{name} must be >= 0 in every entry, got {array.tolist()}"
        raise TaskDefinitionError(msg)
    return array


def positive_vector(name: str, value: Any, size: int) -> np.ndarray:
    """Return a finite vector of length ``size`` whose entries are all > 0 (a scalar is broadcast).

    Raises:
        TaskDefinitionError: Wrong shape, NaN, inf or an entry <= 0.
    """
    array = nonnegative_vector(name, value, size)
    if np.any(array <= 0.0):
        msg = f"{name} must be > 0 in every entry, got {array.tolist()}"
        raise TaskDefinitionError(msg)
    return array


def rotation_matrix(name: str, value: Any) -> np.ndarray:
    """Return ``value`` as a rotation matrix, or raise.

    Raises:
        TaskDefinitionError: Not a finite (3, 3) orthonormal matrix with det +1.
    """
    try:
        R = np.array(value, dtype=float) if ndim_of(value) == 2 else None
    except (TypeError, ValueError):  # strings, objects
        R = None
    if R is None or R.shape != (3, 3) or not np.all(np.isfinite(R)):
        msg = f"{name} must be a finite (3, 3) rotation matrix, got {_describe(value)}"
        raise TaskDefinitionError(msg)
    orthonormal = np.max(np.abs(R)) <= 1.0 + 1e-6 and np.allclose(R @ R.T, np.eye(3), atol=1e-6)  # no overflow
    if not orthonormal or np.linalg.det(R) < 0.0:
        msg = f"{name} must be a rotation matrix (orthonormal, det +1), got {R.tolist()}"
        raise TaskDefinitionError(msg)
    return R


def reference(name: str, value: Any, optional: bool = True) -> Any:
    """Return ``value`` if it can serve as a reference (callable as ``value(t)``), or raise.

    Args:
        name: Parameter name used in the error message.
        value: The reference, e.g. a :class:`wbc.trajectory.Circle`.
        optional: Whether ``None`` (no reference) is accepted.

    Raises:
        TaskDefinitionError: Not callable (or ``None`` when not optional).
    """
    if value is None and optional:
        return None
    if not callable(value):
        msg = f"{name} must be a reference callable as {name}(t) -> (x, xd, xdd), got {_describe(value)}"
        raise TaskDefinitionError(msg)
    return value


def checked_reference_output(value: Any, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Return a reference's ``(x, xd, xdd)`` at time ``t`` as three float ``(3,)`` arrays, or raise.

    Three float64 ``(3,)`` arrays pass with one shape test each; lists,
    tuples and integer arrays are converted. A non-finite value passes: the
    controller's QP refuses it and its fallback chain acts, as for any
    step it cannot solve.

    Raises:
        TaskDefinitionError: Not three vectors of 3 numbers (the message
            gives the time and what was returned).
    """
    if (
        type(value) is tuple
        and len(value) == 3
        and all(type(a) is np.ndarray and a.shape == (3,) and a.dtype == np.float64 for a in value)
    ):
        return value
    try:
        x, xd, xdd = value
        out = tuple(np.array(a, dtype=float).reshape(3) for a in (x, xd, xdd))
    except (TypeError, ValueError):
        msg = f"reference(t) at t = {t:.6g} s must return (x, xd, xdd), three vectors of shape (3,), got {_describe(value)}"
        raise TaskDefinitionError(msg) from None
    return out  # type: ignore[return-value]


def positive_integer(name: str, value: Any, minimum: int = 1) -> int:
    """Return ``value`` as an int >= ``minimum``, or raise.

    Raises:
        TaskDefinitionError: Not an integer (booleans included) or below ``minimum``.
    """
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)) or value < minimum:
        msg = f"{name} must be an integer >= {minimum}, got {_describe(value)}"
        raise TaskDefinitionError(msg)
    return int(value)


def readonly(array: np.ndarray) -> np.ndarray:
    """Mark ``array`` read-only and return it."""
    array.setflags(write=False)
    return array

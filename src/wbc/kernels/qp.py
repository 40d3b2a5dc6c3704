"""A level QP's bounds and constraints as compiled kernels (numba).

Tightening and checking bounds, a solution's largest violation, and DAQP's
packed arrays; each names its numpy reference in :mod:`wbc.solve`, compared in
``tests/test_kernels.py``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def violation(
    x: np.ndarray, E: np.ndarray, d: np.ndarray, C: np.ndarray, lower: np.ndarray,
    upper: np.ndarray, lb: np.ndarray, ub: np.ndarray,
) -> float:  # pragma: no cover - compiled
    """Largest violation of ``E x = d``, ``lower <= C x <= upper``, ``lb <= x <= ub``.

    NaN if ``x`` has a NaN. Reference: :meth:`wbc.solve.LevelQP.violation`.
    """
    worst = 0.0
    n = x.shape[0]
    for i in range(n):
        if x[i] != x[i]:
            return math.nan
        worst = max(worst, lb[i] - x[i], x[i] - ub[i])
    for i in range(E.shape[0]):
        acc = -d[i]
        for j in range(n):
            acc += E[i, j] * x[j]
        worst = max(worst, abs(acc))
    for i in range(C.shape[0]):
        acc = 0.0
        for j in range(n):
            acc += C[i, j] * x[j]
        worst = max(worst, lower[i] - acc, acc - upper[i])
    return worst


@njit(cache=True)
def tighten_bounds(lb: np.ndarray, ub: np.ndarray, lb_new: np.ndarray, ub_new: np.ndarray) -> None:  # pragma: no cover
    """In place: ``lb = max(lb, lb_new)``, ``ub = min(ub, ub_new)``, NaN propagating as in numpy.

    Reference: ``np.maximum`` / ``np.minimum`` (:meth:`wbc.solve.HierarchicalQP.reference_inequalities`).
    """
    for i in range(lb.shape[0]):
        # "not <=" also takes a NaN: a NaN bound is kept, never silently dropped.
        if not lb_new[i] <= lb[i]:
            lb[i] = lb_new[i]
        if not ub_new[i] >= ub[i]:
            ub[i] = ub_new[i]


@njit(cache=True)
def limits_contradict(lb: np.ndarray, ub: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> bool:  # pragma: no cover
    """Whether some ``lb > ub`` or ``lower > upper`` (NaN bounds count as contradictory).

    Reference: ``(lb > ub).any() or (lower > upper).any()``, plus the NaN rule.
    """
    for i in range(lb.shape[0]):
        if not lb[i] <= ub[i]:
            return True
    for i in range(lower.shape[0]):  # noqa: SIM110 - compiled: a loop, not a generator
        if not lower[i] <= upper[i]:
            return True
    return False


@njit(cache=True)
def pack_daqp(
    H: np.ndarray, c: np.ndarray, E: np.ndarray, d: np.ndarray, C: np.ndarray, lower: np.ndarray,
    upper: np.ndarray, lb: np.ndarray, ub: np.ndarray, H_out: np.ndarray, f_out: np.ndarray,
    A_out: np.ndarray, bu_out: np.ndarray, bl_out: np.ndarray, sense_out: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """Fill DAQP's arrays in place: bounds first, then the equality rows (sense 5), then the inequality rows.

    Reference: :meth:`wbc.solve.LevelQP.daqp_arrays` (numpy stacking).
    """
    n = H.shape[0]
    m_eq = E.shape[0]
    m_in = C.shape[0]
    for i in range(n):
        f_out[i] = c[i]
        for j in range(n):
            H_out[i, j] = H[i, j]
        bu_out[i] = ub[i]
        bl_out[i] = lb[i]
        sense_out[i] = 0
    for r in range(m_eq):
        for j in range(n):
            A_out[r, j] = E[r, j]
        bu_out[n + r] = d[r]
        bl_out[n + r] = d[r]
        sense_out[n + r] = 5
    for r in range(m_in):
        for j in range(n):
            A_out[m_eq + r, j] = C[r, j]
        bu_out[n + m_eq + r] = upper[r]
        bl_out[n + m_eq + r] = lower[r]
        sense_out[n + m_eq + r] = 0

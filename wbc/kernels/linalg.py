"""Small dense products as compiled loops.

numba's ``@`` calls BLAS, whose per-call cost (a few microseconds on the
loaded test machine) dwarfs the arithmetic of a 3x7 product; these loops
cost nanoseconds. Reference: numpy's ``@`` (``tests/test_fast_path.py``).
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def mm(A: np.ndarray, B: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Return ``A @ B``."""
    out = np.empty((A.shape[0], B.shape[1]))
    mm_into(A, B, out)
    return out


@njit(cache=True)
def mm_into(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """``out = A @ B`` (``out`` apart from ``A`` and ``B``)."""
    n, k = A.shape
    m = B.shape[1]
    out[:, :] = 0.0
    for i in range(n):
        for p in range(k):
            a = A[i, p]
            for j in range(m):
                out[i, j] += a * B[p, j]


@njit(cache=True)
def mmt(A: np.ndarray, B: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Return ``A @ B.T``."""
    out = np.empty((A.shape[0], B.shape[0]))
    mmt_into(A, B, out)
    return out


@njit(cache=True)
def mmt_into(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """``out = A @ B.T`` (``out`` apart from ``A`` and ``B``)."""
    n, k = A.shape
    m = B.shape[0]
    for i in range(n):
        for j in range(m):
            acc = 0.0
            for p in range(k):
                acc += A[i, p] * B[j, p]
            out[i, j] = acc


@njit(cache=True)
def mtm(A: np.ndarray, B: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Return ``A.T @ B``."""
    k, n = A.shape
    m = B.shape[1]
    out = np.zeros((n, m))
    for p in range(k):
        for i in range(n):
            a = A[p, i]
            for j in range(m):
                out[i, j] += a * B[p, j]
    return out


@njit(cache=True)
def mv(A: np.ndarray, x: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Return ``A @ x``."""
    out = np.empty(A.shape[0])
    mv_into(A, x, out)
    return out


@njit(cache=True)
def mv_into(A: np.ndarray, x: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """``out = A @ x`` (``out`` apart from ``x``)."""
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * x[j]
        out[i] = acc


@njit(cache=True)
def mtv(A: np.ndarray, x: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Return ``A.T @ x``."""
    out = np.zeros(A.shape[1])
    for i in range(A.shape[0]):
        a = x[i]
        for j in range(A.shape[1]):
            out[j] += A[i, j] * a
    return out


@njit(cache=True)
def add_symmetrized(H: np.ndarray, weight: float, P: np.ndarray) -> None:  # pragma: no cover - compiled
    """``H = (H' + H'^T) / 2`` with ``H' = H + weight P``, in place (a level's regularised objective)."""
    n = H.shape[0]
    for i in range(n):
        for j in range(n):
            H[i, j] += weight * P[i, j]
    for i in range(n):
        for j in range(i + 1, n):
            sym = 0.5 * (H[i, j] + H[j, i])
            H[i, j] = sym
            H[j, i] = sym

"""Small dense linear algebra as compiled loops: products, symmetric eigen-decomposition, Cholesky.

numba's ``@`` calls BLAS, whose per-call cost (a few microseconds on the
loaded test machine) dwarfs the arithmetic of a 3x7 product; these loops
cost nanoseconds. Reference: numpy's ``@`` (``tests/test_fast_path.py``),
``numpy.linalg.eigh`` for the eigen-decomposition (``tests/test_kernels.py``).
"""

from __future__ import annotations

import math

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
    out = np.empty((A.shape[1], B.shape[1]))
    mtm_into(A, B, out)
    return out


@njit(cache=True)
def mtm_into(A: np.ndarray, B: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """``out = A.T @ B`` (``out`` apart from ``A`` and ``B``)."""
    k, n = A.shape
    m = B.shape[1]
    out[:, :] = 0.0
    for p in range(k):
        for i in range(n):
            a = A[p, i]
            for j in range(m):
                out[i, j] += a * B[p, j]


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


_JACOBI_SWEEPS = 50


@njit(cache=True)
def sym_eig_into(A: np.ndarray, a: np.ndarray, V: np.ndarray, w: np.ndarray) -> None:  # pragma: no cover
    """:func:`sym_eig` into given buffers: ``a`` (work, ``A``'s shape), ``V`` and ``w``."""
    n = A.shape[0]
    for i in range(n):
        for j in range(n):
            a[i, j] = A[i, j]
            V[i, j] = 1.0 if i == j else 0.0
    for _ in range(_JACOBI_SWEEPS):
        off = 0.0
        scale = 0.0
        for i in range(n):
            scale += a[i, i] * a[i, i]
            for j in range(i + 1, n):
                off += a[i, j] * a[i, j]
        if off <= 1e-30 * scale:
            break
        for p in range(n - 1):
            for r in range(p + 1, n):
                apr = a[p, r]
                if apr == 0.0:
                    continue
                theta = (a[r, r] - a[p, p]) / (2.0 * apr)
                t = 1.0 / (abs(theta) + math.sqrt(theta * theta + 1.0))
                if theta < 0.0:
                    t = -t
                c = 1.0 / math.sqrt(t * t + 1.0)
                s = t * c
                for k in range(n):
                    akp = a[k, p]
                    akr = a[k, r]
                    a[k, p] = c * akp - s * akr
                    a[k, r] = s * akp + c * akr
                for k in range(n):
                    apk = a[p, k]
                    ark = a[r, k]
                    a[p, k] = c * apk - s * ark
                    a[r, k] = s * apk + c * ark
                for k in range(n):
                    vkp = V[k, p]
                    vkr = V[k, r]
                    V[k, p] = c * vkp - s * vkr
                    V[k, r] = s * vkp + c * vkr
    for i in range(n):
        w[i] = a[i, i]


@njit(cache=True)
def sym_eig(A: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Eigen-decomposition of a small symmetric matrix by cyclic Jacobi rotations.

    Returns ``(w, V)`` with ``A = V diag(w) V^T``; accurate to machine precision.
    Reference: ``numpy.linalg.eigh``.
    """
    n = A.shape[0]
    a = np.empty((n, n))
    V = np.empty((n, n))
    w = np.empty(n)
    sym_eig_into(A, a, V, w)
    return w, V


@njit(cache=True)
def spectral_into(V: np.ndarray, f: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    """``out = V diag(f) V^T``."""
    n = V.shape[0]
    for i in range(n):
        for j in range(i, n):
            acc = 0.0
            for k in range(n):
                acc += V[i, k] * f[k] * V[j, k]
            out[i, j] = acc
            out[j, i] = acc


@njit(cache=True)
def spectral(V: np.ndarray, f: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Return ``V diag(f) V^T``."""
    out = np.empty((V.shape[0], V.shape[0]))
    spectral_into(V, f, out)
    return out


@njit(cache=True)
def cholesky_into(A: np.ndarray, L: np.ndarray) -> bool:  # pragma: no cover - compiled
    """The lower Cholesky factor of the symmetric ``A`` into ``L``, and whether ``A`` is safely positive definite.

    A pivot below ``1e-12`` of the largest diagonal entry counts as singular
    (``False``, ``L`` partial).
    """
    n = A.shape[0]
    for i in range(n):
        for j in range(n):
            L[i, j] = 0.0
    top = 0.0
    for j in range(n):
        top = max(top, abs(A[j, j]))
    for j in range(n):
        acc = A[j, j]
        for k in range(j):
            acc -= L[j, k] * L[j, k]
        if not acc > 1e-12 * top:
            return False
        L[j, j] = math.sqrt(acc)
        for i in range(j + 1, n):
            acc = A[i, j]
            for k in range(j):
                acc -= L[i, k] * L[j, k]
            L[i, j] = acc / L[j, j]
    return True


@njit(cache=True)
def cho_solve_into(L: np.ndarray, b: np.ndarray, x: np.ndarray) -> None:  # pragma: no cover - compiled
    """Solve ``L L^T x = b`` into ``x`` (which may be ``b``): forward, then backward substitution, in place."""
    n = L.shape[0]
    for i in range(n):
        acc = b[i]
        for k in range(i):
            acc -= L[i, k] * x[k]
        x[i] = acc / L[i, i]
    for i in range(n - 1, -1, -1):
        acc = x[i]
        for k in range(i + 1, n):
            acc -= L[k, i] * x[k]
        x[i] = acc / L[i, i]

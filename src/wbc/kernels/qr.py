"""The Householder QR of the compiled contact step (:mod:`wbc.kernels.contact`), LAPACK's convention, into given work."""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True)
def householder(A: np.ndarray, tau: np.ndarray, w: np.ndarray) -> None:  # pragma: no cover - compiled
    r"""The Householder QR of ``A`` (``(m, n)``, ``m >= n``) in place, LAPACK's convention (``dgeqr2``).

    Leaves :math:`R` on and above the diagonal, the reflectors' vectors
    below it (their first entry 1 implied) and their factors in ``tau``: the
    same reflectors as LAPACK's, so :math:`Q` (:func:`apply_q`) is numpy's
    ``qr(A, mode="complete")`` to rounding. Each reflector is applied a row at
    a time (:math:`w^T = v^T B`, then :math:`B \mathrel{-}= \tau v w^T`), so the
    inner loops run along memory without a reduction. ``w``: at least ``n`` floats of work.
    """
    m, n = A.shape
    for j in range(n):
        alpha = A[j, j]
        xnorm = 0.0
        for i in range(j + 1, m):
            xnorm += A[i, j] * A[i, j]
        xnorm = math.sqrt(xnorm)
        tau[j] = 0.0
        if xnorm == 0.0:
            continue
        beta = -math.copysign(math.hypot(alpha, xnorm), alpha)
        t = (beta - alpha) / beta
        tau[j] = t
        scale = 1.0 / (alpha - beta)
        for i in range(j + 1, m):
            A[i, j] *= scale
        A[j, j] = beta
        for k in range(j + 1, n):
            w[k] = A[j, k]
        for i in range(j + 1, m):
            vi = A[i, j]
            for k in range(j + 1, n):
                w[k] += vi * A[i, k]
        for k in range(j + 1, n):
            A[j, k] -= t * w[k]
        for i in range(j + 1, m):
            a = t * A[i, j]
            for k in range(j + 1, n):
                A[i, k] -= a * w[k]


@njit(cache=True)
def apply_q(A: np.ndarray, tau: np.ndarray, B: np.ndarray, w: np.ndarray) -> None:  # pragma: no cover - compiled
    r""":math:`B \leftarrow Q B` with :math:`Q = H_0 H_1 \cdots H_{n-1}` the reflectors :func:`householder` left in ``A`` (``w``: ``B``'s columns of work)."""
    m, n = A.shape
    k_cols = B.shape[1]
    for j in range(n - 1, -1, -1):
        t = tau[j]
        if t == 0.0:
            continue
        for k in range(k_cols):
            w[k] = B[j, k]
        for i in range(j + 1, m):
            vi = A[i, j]
            for k in range(k_cols):
                w[k] += vi * B[i, k]
        for k in range(k_cols):
            B[j, k] -= t * w[k]
        for i in range(j + 1, m):
            a = t * A[i, j]
            for k in range(k_cols):
                B[i, k] -= a * w[k]

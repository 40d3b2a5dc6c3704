"""The mass matrix and its inverse by one Cholesky, as compiled kernels (numba).

Reference: :meth:`wbc.Robot.reference_mass_matrix_terms`, compared in
``tests/test_kernels.py``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wbc.kernels.linalg import cholesky_into


@njit(cache=True)
def mass_matrix_terms(M_raw: np.ndarray, upper_only: bool) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    r"""Return ``(M, M^{-1})``: the symmetric mass matrix and its inverse by Cholesky.

    ``upper_only``: Pinocchio filled the upper triangle only (its 3.x
    releases). Reference: :meth:`wbc.Robot.reference_mass_matrix_terms`
    (``np.triu`` completion and Pinocchio's ``computeMinverse``).
    """
    n = M_raw.shape[0]
    M = np.empty((n, n))
    M_inv = np.empty((n, n))
    if not mass_matrix_into(M_raw, upper_only, M, np.empty((n, n)), np.empty((n, n)), M_inv):
        M_inv[:] = np.nan  # not positive definite: the QP then fails and the fallback chain acts
    return M, M_inv


@njit(cache=True)
def mass_matrix_into(
    M_raw: np.ndarray, upper_only: bool, M: np.ndarray, L: np.ndarray, Li: np.ndarray, M_inv: np.ndarray
) -> bool:  # pragma: no cover - compiled
    """:func:`mass_matrix_terms` into given buffers (``L``, ``Li``: work).

    Returns whether :math:`M` is safely positive definite (:func:`cholesky_into`);
    when not, ``M_inv`` is left unwritten.
    """
    n = M_raw.shape[0]
    for i in range(n):
        for j in range(i, n):
            M[i, j] = M_raw[i, j]
            M[j, i] = M_raw[i, j] if upper_only else M_raw[j, i]
    # Cholesky M = L L^T, then M^-1 = L^-T L^-1.
    for i in range(n):
        for j in range(n):
            Li[i, j] = 0.0
    if not cholesky_into(M, L):
        return False
    for j in range(n):
        Li[j, j] = 1.0 / L[j, j]
        for i in range(j + 1, n):
            acc = 0.0
            for k in range(j, i):
                acc -= L[i, k] * Li[k, j]
            Li[i, j] = acc / L[i, i]
    for i in range(n):
        for j in range(i, n):
            acc = 0.0
            for k in range(j, n):
                acc += Li[k, i] * Li[k, j]
            M_inv[i, j] = acc
            M_inv[j, i] = acc
    return True

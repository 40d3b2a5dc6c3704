"""The projector onto the null space of a matrix, as a compiled kernel (numba).

Reference: :func:`wbc.solve.reference_null_projector` (``numpy.linalg.pinv``),
compared in ``tests/test_kernels.py``.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wbc.kernels.linalg import spectral, sym_eig


@njit(cache=True)
def null_projector(A: np.ndarray, rcond: float) -> np.ndarray:  # pragma: no cover - compiled
    r"""Return :math:`I - A^+ A`, the projector onto the null space of ``A`` (``(k, n)``).

    From the eigen-decomposition :math:`A^TA = V \mathrm{diag}(s^2) V^T`: the
    null space is spanned by the columns of :math:`V` whose singular value is
    at most ``rcond`` times the largest (rank decided to about ``1e-7``
    relative, the precision of :math:`A^TA`). Reference:
    :func:`wbc.solve.reference_null_projector` (``numpy.linalg.pinv``).
    """
    n = A.shape[1]
    AtA = np.zeros((n, n))
    for i in range(n):
        for j in range(i, n):
            acc = 0.0
            for m in range(A.shape[0]):
                acc += A[m, i] * A[m, j]
            AtA[i, j] = acc
            AtA[j, i] = acc
    w, V = sym_eig(AtA)
    top = 0.0
    for i in range(n):
        top = max(top, w[i])
    threshold = max(rcond * rcond * top, 1e-14 * top)
    f = np.zeros(n)
    for i in range(n):
        if w[i] <= threshold:
            f[i] = 1.0
    return spectral(V, f)

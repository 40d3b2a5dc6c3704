"""numpy references of the hierarchy's compiled kernels (the test oracles), and a small-matrix helper."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from wbc.kernels.hierarchy import RANK_RCOND
from wbc.solvers.hierarchy import NULL_SPACE_RCOND

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.solvers.level import LevelQP


def inv3(A: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric 3x3 matrix by its adjugate (several times faster than numpy's)."""
    (a, b, c), (_, e, f), (_, _, i) = A.tolist()
    A00, A01, A02 = e * i - f * f, c * f - b * i, b * f - c * e
    s = 1.0 / (a * A00 + b * A01 + c * A02)
    A11, A12, A22 = a * i - c * c, b * c - a * f, a * e - b * b
    return np.array([[A00 * s, A01 * s, A02 * s], [A01 * s, A11 * s, A12 * s], [A02 * s, A12 * s, A22 * s]])


def reference_null_projector(A: np.ndarray) -> np.ndarray:
    r"""Return :math:`I - A^+ A`, the projector onto the null space of ``A``, with numpy.

    The reference of the compiled :func:`wbc.kernels.projection.null_projector` the
    solve uses (``numpy.linalg.pinv`` costs 50 µs on the 6-row levels of two
    Cartesian tasks, the kernel a fifth of it).
    """
    n = A.shape[1]
    return np.eye(n) - np.linalg.pinv(A, rcond=NULL_SPACE_RCOND) @ A


def reference_closed_form_hierarchy(
    levels: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]], C: np.ndarray, lower: np.ndarray,
    upper: np.ndarray, lb: np.ndarray, ub: np.ndarray,
) -> np.ndarray | None:
    """The hierarchy's closed form with numpy, or ``None`` when a limit is active (:mod:`wbc.kernels.hierarchy`).

    The reference of the compiled :func:`~wbc.kernels.hierarchy.closed_form_hierarchy`.
    ``levels``: per level ``(H, c, A, b)``.
    """

    def independent(E: np.ndarray) -> bool:
        if E.shape[0] == 0:
            return True
        s = np.linalg.svd(E, compute_uv=False)
        return E.shape[0] <= E.shape[1] and s[-1] > RANK_RCOND * s[0]

    def minimiser(H: np.ndarray, c: np.ndarray, E: np.ndarray, d: np.ndarray) -> np.ndarray:
        if E.shape[0] and not independent(E):  # an orthonormal basis of its rows, the same solutions
            U, s, Vt = np.linalg.svd(E, full_matrices=False)
            r = int(np.sum(s > RANK_RCOND * s[0]))
            E, d = Vt[:r], (U[:, :r].T @ d) / s[:r]
        n, m = H.shape[0], E.shape[0]
        K = np.block([[H, E.T], [E, np.zeros((m, m))]])
        return np.linalg.solve(K, np.concatenate([-c, d]))[:n]

    n = levels[0][0].shape[0]
    E, d = np.zeros((0, n)), np.zeros(0)
    x = np.zeros(n)
    for k, (H, c, A, b) in enumerate(levels):
        last = k == len(levels) - 1
        if not last and independent(np.vstack([E, A])) and (E.shape[0] == 0 or independent(E)):
            E, d = np.vstack([E, A]), np.concatenate([d, b])
            continue
        x = minimiser(H, c, E, d)
        within = np.all(lb <= x) and np.all(x <= ub) and np.all(lower <= C @ x) and np.all(C @ x <= upper)
        if not within:
            return None
        E, d = np.vstack([E, A]), np.concatenate([d, A @ x])
    return x


def reference_equality_qp(qp: LevelQP) -> np.ndarray:
    r"""Minimiser of ``qp``'s objective under its equalities alone, with numpy (KKT system).

    The reference of the compiled :func:`wbc.kernels.hierarchy.equality_qp`.
    """
    n, m = qp.H.shape[0], qp.E.shape[0]
    K = np.block([[qp.H, qp.E.T], [qp.E, np.zeros((m, m))]])
    return np.linalg.solve(K, np.concatenate([-qp.c, qp.d]))[:n]

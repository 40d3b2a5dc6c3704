r"""A lower level of the level-by-level solve on the null space of the rows above, and its KKT check at the start.

Two compiled calls the level-by-level solve (:meth:`wbc.solve.HierarchicalQP`)
makes on each level below the first, where numpy's ``svd``, the products and
scipy's ``nnls`` cost about 230 µs a level (more than DAQP's solve; ``benchmarks/bench_step_parts.py``):

* :func:`null_space_level`: an orthonormal basis :math:`N` of the null space
  of the rows above (the Householder QR of :math:`E^T`, :func:`wbc.kernels.contact.householder`)
  and the level's QP on :math:`z`, :math:`x' = x + N z`. Reference:
  :func:`wbc.solve.reference_null_space_level`.
* :func:`start_is_optimal`: whether :math:`z = 0` meets the level's KKT
  conditions, by :func:`nnls`, the non-negative least squares of Lawson and
  Hanson. Reference: :func:`wbc.solve.reference_optimal_at_start`
  (``scipy.optimize.nnls``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wbc.kernels.contact import apply_q, householder
from wbc.kernels.linalg import mm, mtm, mtv, mv

#: A column of the rows above counts as dependent when its QR pivot is below this share of the largest.
PIVOT_RCOND = 1e-12


@njit(cache=True)
def _independent_pivots(R: np.ndarray, p: int, floor: float) -> bool:  # pragma: no cover - compiled
    """Whether the first ``p`` pivots of a Householder QR (``R``'s diagonal) all exceed :data:`PIVOT_RCOND` of the largest (or of ``floor``)."""
    top = 0.0
    for j in range(p):
        top = max(top, abs(R[j, j]))
    for j in range(p):
        if not abs(R[j, j]) > PIVOT_RCOND * max(top, floor):
            return False
    return True


@njit(cache=True)
def null_space_level(E: np.ndarray, H: np.ndarray, c: np.ndarray, x: np.ndarray, C: np.ndarray, lower: np.ndarray,
                     upper: np.ndarray, lb: np.ndarray, ub: np.ndarray, N: np.ndarray, Hz: np.ndarray,
                     cz: np.ndarray, rows: np.ndarray, low: np.ndarray, high: np.ndarray) -> bool:  # pragma: no cover
    r"""The level's QP on :math:`z` into ``N, Hz, cz, rows, low, high``; ``False`` when ``E`` is not of full row rank.

    ``E`` (``(m, n)``, ``m < n``): the rows above (independent:
    :func:`wbc.solvers.hierarchy.stack_equalities` keeps a basis). :math:`N = Q_{:, m:}`
    from :math:`E^T = QR`; :math:`H_z = N^T H N`, :math:`c_z = N^T (H x + c)`;
    ``rows`` :math:`= [C N; N]` with the bounds :math:`l - Cx`, :math:`u - Cx`,
    :math:`lb - x`, :math:`ub - x`, each widened to hold 0.
    """
    m, n = E.shape
    r = n - m
    A = np.ascontiguousarray(E.T)
    tau = np.empty(m)
    householder(A, tau, np.empty(m))
    if not _independent_pivots(A, m, 1.0):
        return False
    for i in range(n):
        for j in range(r):
            N[i, j] = 1.0 if i == m + j else 0.0
    apply_q(A, tau, N, np.empty(r))
    Hz[:, :] = mtm(N, mm(H, N))
    for i in range(r):
        for j in range(i + 1, r):
            Hz[j, i] = Hz[i, j]  # the upper triangle, mirrored: symmetric to the bit
    gx = mv(H, x)
    for i in range(n):
        gx[i] += c[i]
    cz[:] = mtv(N, gx)
    mc = C.shape[0]
    rows[:mc] = mm(C, N)
    Cx = mv(C, x)
    for i in range(mc):
        low[i] = min(lower[i] - Cx[i], 0.0)
        high[i] = max(upper[i] - Cx[i], 0.0)
    for i in range(n):
        for j in range(r):
            rows[mc + i, j] = N[i, j]
        low[mc + i] = min(lb[i] - x[i], 0.0)
        high[mc + i] = max(ub[i] - x[i], 0.0)
    return True


@njit(cache=True)
def _least_squares(A: np.ndarray, b: np.ndarray, passive: np.ndarray, s: np.ndarray) -> bool:  # pragma: no cover
    """``s`` on the passive columns: the least squares of ``A[:, passive] s = b`` (Householder QR); 0 elsewhere.

    ``False`` when the passive columns are more than the rows or dependent.
    """
    m, n = A.shape
    cols = np.flatnonzero(passive)
    p = cols.shape[0]
    for j in range(n):
        s[j] = 0.0
    if p == 0:
        return True
    if p > m:
        return False
    Q = np.empty((m, p))
    for i in range(m):
        for j in range(p):
            Q[i, j] = A[i, cols[j]]
    tau = np.empty(p)
    householder(Q, tau, np.empty(p))
    if not _independent_pivots(Q, p, 1e-300):
        return False
    y = b.copy()
    for j in range(p):  # y <- Q^T y, the reflectors in order
        t = tau[j]
        if t == 0.0:
            continue
        w = y[j]
        for i in range(j + 1, m):
            w += Q[i, j] * y[i]
        y[j] -= t * w
        for i in range(j + 1, m):
            y[i] -= t * Q[i, j] * w
    for j in range(p - 1, -1, -1):  # R s = y
        acc = y[j]
        for k in range(j + 1, p):
            acc -= Q[j, k] * s[cols[k]]
        s[cols[j]] = acc / Q[j, j]
    return True


@njit(cache=True)
def nnls(A: np.ndarray, b: np.ndarray, max_iter: int) -> tuple[np.ndarray, float, bool]:  # pragma: no cover
    r""":math:`\min \|A x - b\|` subject to :math:`x \ge 0` (Lawson and Hanson's active set): ``(x, residual, ok)``.

    ``residual`` is :math:`\|A x - b\|`; ``ok`` is ``False`` when the
    iterations ran out or a subproblem was degenerate (then ``x`` is the
    last feasible iterate, its residual an upper bound of the optimum's).
    Reference: ``scipy.optimize.nnls``.
    """
    m, n = A.shape
    x = np.zeros(n)
    s = np.zeros(n)
    passive = np.zeros(n, dtype=np.bool_)
    w = np.empty(n)
    res = b.copy()
    scale = 0.0
    for i in range(m):
        for j in range(n):
            scale = max(scale, abs(A[i, j]))
    tol = 10.0 * 2.220446049250313e-16 * max(m, n) * max(scale, 1e-300) * max(1.0, math.sqrt(float(b @ b)))
    ok = True
    iterations = 0
    while True:
        for j in range(n):
            acc = 0.0
            for i in range(m):
                acc += A[i, j] * res[i]
            w[j] = acc
        best, j_best = tol, -1
        for j in range(n):
            if not passive[j] and w[j] > best:
                best, j_best = w[j], j
        if j_best < 0:
            break
        if iterations >= max_iter:
            ok = False
            break
        passive[j_best] = True
        while True:
            iterations += 1
            if not _least_squares(A, b, passive, s):
                ok = False
                break
            positive = True
            for j in range(n):
                if passive[j] and s[j] <= 0.0:
                    positive = False
            if positive:
                break
            alpha = 1.0
            for j in range(n):
                if passive[j] and s[j] <= 0.0:
                    alpha = min(alpha, x[j] / (x[j] - s[j]))
            for j in range(n):
                x[j] += alpha * (s[j] - x[j])
                if passive[j] and x[j] <= tol:
                    passive[j] = False
                    x[j] = 0.0
            if iterations >= max_iter:
                ok = False
                break
        if not ok:
            break
        for j in range(n):
            x[j] = s[j]
        for i in range(m):
            acc = b[i]
            for j in range(n):
                acc -= A[i, j] * x[j]
            res[i] = acc
    for i in range(m):
        acc = b[i]
        for j in range(n):
            acc -= A[i, j] * x[j]
        res[i] = acc
    return x, math.sqrt(float(res @ res)), ok


#: Inner and outer iterations of :func:`nnls` before it gives up (its columns are a level's active rows).
NNLS_MAX_ITER = 100


@njit(cache=True)
def start_is_optimal(H: np.ndarray, g: np.ndarray, R: np.ndarray, low: np.ndarray, high: np.ndarray,
                     active_tolerance: float, kkt_tolerance: float) -> bool:  # pragma: no cover - compiled
    r"""Whether :math:`z = 0` minimises :math:`\tfrac12 z^THz + g^Tz` s.t. ``low <= R z <= high`` (``low <= 0 <= high``).

    The rows whose upper (lower) bound is within ``active_tolerance`` of 0 are
    active; :math:`z = 0` is optimal when :math:`g + R_U^T\mu - R_L^T\nu = 0`
    has a solution :math:`\mu, \nu \ge 0`, to ``kkt_tolerance`` of
    :math:`\|g\|` (:func:`nnls` on :math:`[R_U^T, -R_L^T]`). ``False`` also
    for a non-finite ``H`` or ``g`` (the solver's check then names it).
    """
    r = g.shape[0]
    scale = 0.0
    for i in range(r):
        if not math.isfinite(g[i]):
            return False
        scale += g[i] * g[i]
        for j in range(r):
            if not math.isfinite(H[i, j]):
                return False
    scale = math.sqrt(scale)
    if scale == 0.0:
        return True
    m = R.shape[0]
    count = 0
    for i in range(m):
        if high[i] <= active_tolerance:
            count += 1
        if low[i] >= -active_tolerance:
            count += 1
    if count == 0:
        return False
    G = np.empty((r, count))
    k = 0
    for i in range(m):
        if high[i] <= active_tolerance:
            for j in range(r):
                G[j, k] = R[i, j]
            k += 1
        if low[i] >= -active_tolerance:
            for j in range(r):
                G[j, k] = -R[i, j]
            k += 1
    target = np.empty(r)
    for j in range(r):
        target[j] = -g[j]
    _, residual, _ = nnls(G, target, NNLS_MAX_ITER)
    return residual <= kkt_tolerance * scale

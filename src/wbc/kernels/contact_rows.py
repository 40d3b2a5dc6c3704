r"""The rows of the compiled contact step (:mod:`wbc.kernels.contact`) on the solution set of its dynamics.

Each level's objective on :math:`z` (:math:`x = x_p + Z z`) with its null-space
regulariser, and the inequality rows (torque limits, joint-position horizon, friction
pyramids and wrench cones) on :math:`z` and their check on :math:`x`.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from wbc.kernels.contact_layout import (
    BIG,
    NULL_RCOND,
    S_GLOBAL,
    S_HORIZON,
    S_NA,
    S_NF,
    S_NV,
    S_NX,
    S_NZ,
)
from wbc.kernels.hierarchy import smallest_eigenvalue_bound_into, unit_diagonal_for_zero_rows
from wbc.kernels.linalg import add_symmetrized, cholesky_into, mmt_into, mtm_into
from wbc.kernels.projection import null_projector
from wbc.spec import CONTACT_FIXED, CONTACT_UPPER, ROBOT_HORIZON, ROBOT_TAU_MAX, WEIGHT


@njit(cache=True)
def level_null_projector_into(A: np.ndarray, P: np.ndarray, L: np.ndarray, Y: np.ndarray,
                              bound: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    r""":func:`wbc.kernels.projection.null_projector` of ``A`` at :data:`NULL_RCOND`, without an eigen-decomposition when it can.

    The projector keeps the eigenvectors of :math:`A^TA` whose eigenvalue is
    at most :math:`10^{-14}` of the largest. When a Cholesky bound proves every
    eigenvalue of the smaller Gram matrix well above that (with a margin of
    100), the answer is known without the eigenvalues: :math:`0` when
    :math:`A^TA` is that one (full column rank), else
    :math:`I - A^T(AA^T)^{-1}A` (full row rank); it is then written into
    ``P`` (``n x n`` floats; ``L`` and ``Y`` at least ``k x k`` and ``k x n``
    floats of work, ``bound`` that of the Cholesky bound). Otherwise the
    eigenvalues decide (a new array). Returns the projector.
    """
    k, n = A.shape
    Pn = P[: n * n].reshape((n, n))
    if k >= n:
        G = L[: n * n].reshape((n, n))
        mtm_into(A, A, G)
        trace = 0.0
        for i in range(n):
            trace += G[i, i]
        if smallest_eigenvalue_bound_into(G, bound) > 1e-12 * trace:
            Pn[:, :] = 0.0
            return Pn
        return null_projector(A, NULL_RCOND)
    G = P[: k * k].reshape((k, k))
    mmt_into(A, A, G)
    unit_diagonal_for_zero_rows(G, k)  # a zero row is no constraint
    trace = 0.0
    for i in range(k):
        trace += G[i, i]
    Lk = L[: k * k].reshape((k, k))
    if not (cholesky_into(G, Lk) and smallest_eigenvalue_bound_into(G, bound) > 1e-12 * trace):
        return null_projector(A, NULL_RCOND)
    Yk = Y[: k * n].reshape((k, n))  # L^-1 A
    for i in range(k):
        for j in range(n):
            acc = A[i, j]
            for s in range(i):
                acc -= Lk[i, s] * Yk[s, j]
            Yk[i, j] = acc / Lk[i, i]
    Pn[:, :] = 0.0
    for i in range(n):
        Pn[i, i] = 1.0
    for s in range(k):
        for i in range(n):
            a = Yk[s, i]
            for j in range(n):
                Pn[i, j] -= a * Yk[s, j]
    return Pn


@njit(cache=True)
def level_objective(tasks_i: np.ndarray, params: np.ndarray, k: int, r0: int, r1: int, Az: np.ndarray,
                    bz: np.ndarray, H: np.ndarray, c: np.ndarray, regularization: float,
                    work: tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]) -> None:  # pragma: no cover
    r"""Level ``k``'s objective on z (its rows are ``r0:r1`` of ``Az``), as :meth:`ContactQPController.problem`.

    :math:`H = \sum w A^TA + s E^TE + \epsilon s P`, :math:`c = -\sum w A^Tb - s E^Td`. The rows'
    Gram matrix :math:`G` (every row down to this level's) comes in the same pass; when it proves
    the rows of full column rank (:func:`level_null_projector_into`'s test) :math:`P = 0` without more.
    ``work``: ``(G, P, L, Y, bound)``, ``nz x nz`` floats each (``bound``: ``nz x nz + nz``).
    """
    nz = Az.shape[1]
    G_work, P_work, L_work, Y_work, bound = work
    G = G_work[: nz * nz].reshape((nz, nz))
    G[:, :] = 0.0
    for i in range(nz):
        c[i] = 0.0
        for j in range(nz):
            H[i, j] = 0.0
    for t in range(tasks_i.shape[0]):
        if tasks_i[t, 1] != k:
            continue
        w = params[tasks_i[t, 5] + WEIGHT]
        t0, dim = tasks_i[t, 3], tasks_i[t, 4]
        for r in range(t0, t0 + dim):
            for i in range(nz):
                a = Az[r, i]
                if a == 0.0:
                    continue
                c[i] -= w * a * bz[r]
                for j in range(i, nz):  # the upper triangles
                    g = a * Az[r, j]
                    G[i, j] += g
                    H[i, j] += w * g
    trace = 0.0
    for i in range(nz):
        trace += H[i, i]
    scale = max(trace / max(nz, 1), 1e-12)
    for r in range(r0):
        for i in range(nz):
            a = Az[r, i]
            if a == 0.0:
                continue
            c[i] -= scale * a * bz[r]
            for j in range(i, nz):
                g = a * Az[r, j]
                G[i, j] += g
                H[i, j] += scale * g
    for i in range(nz):
        for j in range(i + 1, nz):
            G[j, i] = G[i, j]
            H[j, i] = H[i, j]
    if r1 >= nz:
        gtrace = 0.0
        for i in range(nz):
            gtrace += G[i, i]
        if smallest_eigenvalue_bound_into(G, bound) > 1e-12 * gtrace:
            return  # full column rank: no null space, P = 0
        P = null_projector(Az[:r1], NULL_RCOND)
    else:
        P = level_null_projector_into(Az[:r1], P_work, L_work, Y_work, bound)
    add_symmetrized(H, regularization * scale, P)


@njit(cache=True)
def inequality_rows(contacts_i: np.ndarray, sizes: np.ndarray, relaxed: bool) -> int:  # pragma: no cover
    """How many inequality rows the step has (the joint-position rows leave the relaxed QP)."""
    na = sizes[S_NA]
    m = na + (na if sizes[S_HORIZON] != 0 and not relaxed else 0)
    for k in range(contacts_i.shape[0]):
        m += contacts_i[k, 5]
    return m


@njit(cache=True)
def inequalities_on_z(M: np.ndarray, h: np.ndarray, Jc: np.ndarray, q: np.ndarray, v: np.ndarray,
                      params: np.ndarray, contacts_i: np.ndarray, sizes: np.ndarray, relaxed: bool, xp: np.ndarray,
                      Z: np.ndarray, Cz: np.ndarray, lower: np.ndarray, upper: np.ndarray,
                      Crow: np.ndarray) -> int:  # pragma: no cover
    r"""The inequalities on x (:meth:`ContactQPController.inequalities`) on z: ``lower - C x_p <= C Z z <= upper - C x_p``.

    ``Crow``: ``n_x`` floats of work. Returns the number of rows written.
    """
    nv, na, nf, nx, nz = sizes[S_NV], sizes[S_NA], sizes[S_NF], sizes[S_NX], sizes[S_NZ]
    g = sizes[S_GLOBAL]
    Crow[:] = 0.0
    m = 0
    for i in range(na):
        for j in range(nv):
            Crow[j] = M[6 + i, j]
        for f in range(nf):
            Crow[nv + f] = -Jc[f, 6 + i]
        acc = 0.0
        for s in range(nz):
            Cz[m, s] = 0.0
        for j in range(nx):  # Cz[m] = Crow Z, a row of Z at a time (along memory)
            a = Crow[j]
            acc += a * xp[j]
            for s in range(nz):
                Cz[m, s] += a * Z[j, s]
        tmax = params[g + ROBOT_TAU_MAX + i]
        lower[m] = -tmax - h[6 + i] - acc
        upper[m] = tmax - h[6 + i] - acc
        m += 1
    T = params[g + ROBOT_HORIZON]
    q_low, q_up = g + ROBOT_TAU_MAX + na, g + ROBOT_TAU_MAX + 2 * na  # the joints' lower and upper positions
    if sizes[S_HORIZON] != 0 and not relaxed:
        for i in range(na):
            for s in range(nz):
                Cz[m, s] = Z[6 + i, s]
            qa, va = q[7 + i], v[6 + i]
            lower[m] = 2.0 * (params[q_low + i] - qa - va * T) / (T * T) - xp[6 + i]
            upper[m] = 2.0 * (params[q_up + i] - qa - va * T) / (T * T) - xp[6 + i]
            m += 1
    for k in range(contacts_i.shape[0]):
        size, col, p, n_rows = contacts_i[k, 0], contacts_i[k, 2], contacts_i[k, 3], contacts_i[k, 5]
        rows = p + CONTACT_FIXED
        lows = rows + n_rows * size
        for r in range(n_rows):
            acc = 0.0
            for s in range(nz):
                Cz[m, s] = 0.0
            for i in range(size):
                a = params[rows + r * size + i]
                acc += a * xp[col + i]
                for s in range(nz):
                    Cz[m, s] += a * Z[col + i, s]
            lo = 0.0 if relaxed else params[lows + r]
            lower[m] = lo - acc
            upper[m] = (params[p + CONTACT_UPPER] if r == 0 else BIG) - acc  # the normal-force row's bound (a ramp)
            m += 1
    return m


@njit(cache=True)
def within_on_x(M: np.ndarray, h: np.ndarray, Jc: np.ndarray, q: np.ndarray, v: np.ndarray, params: np.ndarray,
                contacts_i: np.ndarray, sizes: np.ndarray, relaxed: bool, x: np.ndarray) -> bool:  # pragma: no cover
    """Whether ``x`` keeps every inequality on x (the rows of :func:`inequalities_on_z`, unmapped; NaN fails)."""
    nv, na, nf = sizes[S_NV], sizes[S_NA], sizes[S_NF]
    g = sizes[S_GLOBAL]
    for i in range(na):
        acc = 0.0
        for j in range(nv):
            acc += M[6 + i, j] * x[j]
        for f in range(nf):
            acc -= Jc[f, 6 + i] * x[nv + f]
        tmax = params[g + ROBOT_TAU_MAX + i]
        if not -tmax - h[6 + i] <= acc <= tmax - h[6 + i]:
            return False
    T = params[g + ROBOT_HORIZON]
    q_low, q_up = g + ROBOT_TAU_MAX + na, g + ROBOT_TAU_MAX + 2 * na  # the joints' lower and upper positions
    if sizes[S_HORIZON] != 0 and not relaxed:
        for i in range(na):
            qa, va = q[7 + i], v[6 + i]
            lo = 2.0 * (params[q_low + i] - qa - va * T) / (T * T)
            up = 2.0 * (params[q_up + i] - qa - va * T) / (T * T)
            if not lo <= x[6 + i] <= up:
                return False
    for k in range(contacts_i.shape[0]):
        size, col, p, n_rows = contacts_i[k, 0], contacts_i[k, 2], contacts_i[k, 3], contacts_i[k, 5]
        rows = p + CONTACT_FIXED
        lows = rows + n_rows * size
        for r in range(n_rows):
            acc = 0.0
            for i in range(size):
                acc += params[rows + r * size + i] * x[col + i]
            lo = 0.0 if relaxed else params[lows + r]
            if not lo <= acc <= (params[p + CONTACT_UPPER] if r == 0 else BIG):
                return False
    return True

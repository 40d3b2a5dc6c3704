r"""The prioritised QP's closed form when no limit is active, for any number of tasks and levels.

Levels are taken in order. A level whose rows, stacked under those above,
keep full row rank can meet its tasks exactly whatever the levels above did:
its rows join the equalities :math:`E x = d` with their targets. A level
that cannot (its tasks conflict with each other or with the levels above)
gets its optimum :math:`x_k = \arg\min f_k` s.t. :math:`E x = d` from the
KKT system, and its rows join the equalities with :math:`A_k x_k`. The last
level's minimiser is the answer. When every point taken meets every limit
(``lb <= x <= ub``, ``lower <= C x <= upper``), no inequality is active and
this is the lexicographic optimum the level-by-level solve finds; otherwise
``ok`` is ``False`` and the solver runs. With two levels of full row rank
this is the equality-first KKT point of :func:`equality_qp`.

Reference: :func:`wbc.solve.reference_closed_form_hierarchy` (numpy SVD and
``numpy.linalg.solve`` on the KKT blocks).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wbc.kernels.linalg import cho_solve_into, cholesky_into, mmt, mmt_into, mtm, mtv, mv_into, sym_eig

#: Rows count as independent while their smallest singular value exceeds this share of the largest.
RANK_RCOND = 1e-7


@njit(cache=True)
def smallest_eigenvalue_bound(G: np.ndarray) -> float:  # pragma: no cover - compiled
    r"""A lower bound of the smallest eigenvalue of the symmetric ``G``, by Cholesky alone (0: not positive definite).

    With :math:`G = LL^T`, :math:`\lambda_{min} = 1/\|G^{-1}\|_2 \ge 1/\|L^{-1}\|_F^2`.
    """
    m = G.shape[0]
    return smallest_eigenvalue_bound_into(G, np.empty(m * m + m))


#: The unit round-off of float64 (half the machine epsilon).
UNIT_ROUNDOFF = 2.0**-53

#: Stated multiples of the round-off in :func:`surely_independent_rows`'s margins: ``QR_BACKWARD_FACTOR m n u``
#: bounds Householder LQ's backward error (Higham, *Accuracy and Stability*, Thm 19.4, :math:`\tilde\gamma_{mn}`
#: with its constant taken as 16), ``INVERSE_FORWARD_FACTOR m u κ`` the relative error of a triangular inverse
#: (Higham Thm 8.5, constant 4). Both are far below the cut-offs they guard (1e-9 of the largest singular value).
QR_BACKWARD_FACTOR = 16.0
INVERSE_FORWARD_FACTOR = 4.0


@njit(cache=True)
def surely_independent_rows(E: np.ndarray, rcond: float) -> bool:  # pragma: no cover - compiled
    r"""Whether ``E``'s rows surely have :math:`s_{min} > rcond\,\max(s_{max}, 1)` (``False``: not proven).

    Sufficient under round-off: :func:`surely_independent_rows_into`.
    """
    m, n = E.shape
    return surely_independent_rows_into(E, rcond, np.empty(m * n + m))


@njit(cache=True)
def surely_independent_rows_into(E: np.ndarray, rcond: float, work: np.ndarray) -> bool:  # pragma: no cover
    r""":func:`surely_independent_rows` with ``work`` of ``m n + m`` floats (no allocation).

    A Householder LQ factorisation of ``E`` itself (``(m, n)``, :math:`m \le n`),
    never its Gram matrix: forming :math:`EE^T` rounds at :math:`10^{-16}` of
    :math:`s_{max}^2`, which hides :math:`s_{min}^2 = 10^{-18} s_{max}^2`. The
    computed triangle :math:`\hat L` is the exact factor of :math:`E + \Delta E`
    with :math:`\|\Delta E\|_F \le 16\,mnu\,\|E\|_F`; by Weyl's inequality
    and :math:`s_{min}(\hat L) \ge 1/\|\hat L^{-1}\|_F`,

    .. math:: s_{min}(E) \ge \frac{1 - \epsilon_{inv}}{\|\hat L^{-1}\|_F} - 16\,mnu\,\|E\|_F,
        \qquad s_{max}(E) \le \|E\|_F,

    with :math:`\epsilon_{inv} = 4mu\,\|\hat L\|_F\|\hat L^{-1}\|_F` the
    computed inverse's relative error. The rows are claimed independent only
    when that lower bound exceeds ``rcond`` times :math:`\max(\|E\|_F, 1)`.
    Reference: the singular values (``tests/test_fast_path.py``).
    """
    m, n = E.shape
    if m == 0:
        return True
    if m > n:
        return False
    A = work[: m * n].reshape((m, n))
    col = work[m * n : m * n + m]
    frob_E = 0.0
    for i in range(m):
        for j in range(n):
            A[i, j] = E[i, j]
            frob_E += E[i, j] * E[i, j]
    frob_E = math.sqrt(frob_E)
    # LQ: reflect row k's tail onto its first entry, and every row below with it; L is A's lower triangle.
    for k in range(m):
        alpha = 0.0
        for j in range(k, n):
            alpha += A[k, j] * A[k, j]
        alpha = math.sqrt(alpha)
        if alpha == 0.0:
            return False
        if A[k, k] > 0.0:
            alpha = -alpha
        A[k, k] -= alpha  # v = x - alpha e_1, no cancellation (alpha has x_1's opposite sign)
        vv = 0.0
        for j in range(k, n):
            vv += A[k, j] * A[k, j]
        for i in range(k + 1, m):
            dot = 0.0
            for j in range(k, n):
                dot += A[i, j] * A[k, j]
            scale = 2.0 * dot / vv
            for j in range(k, n):
                A[i, j] -= scale * A[k, j]
        A[k, k] = alpha
    frob_L = 0.0
    for i in range(m):
        for j in range(i + 1):
            frob_L += A[i, j] * A[i, j]
    frob_inv = math.sqrt(inverse_frobenius2_lower(A, col))
    relative = INVERSE_FORWARD_FACTOR * m * UNIT_ROUNDOFF * math.sqrt(frob_L) * frob_inv
    if not relative < 0.5:
        return False
    lower = (1.0 - relative) / frob_inv - QR_BACKWARD_FACTOR * m * n * UNIT_ROUNDOFF * frob_E
    return lower > rcond * max(frob_E, 1.0)


@njit(cache=True)
def inverse_frobenius2_lower(L: np.ndarray, col: np.ndarray) -> float:  # pragma: no cover - compiled
    r""":math:`\|L^{-1}\|_F^2` of the lower triangle of ``L`` (``(m, ≥ m)``, nonzero diagonal), with ``col`` of ``m`` floats.

    Forward substitution, column by column of :math:`L^{-1}`.
    """
    m = L.shape[0]
    frob = 0.0
    for j in range(m):
        for i in range(m):
            acc = 1.0 if i == j else 0.0
            for k in range(j, i):
                acc -= L[i, k] * col[k]
            col[i] = acc / L[i, i] if i >= j else 0.0
            frob += col[i] * col[i]
    return frob


@njit(cache=True)
def smallest_eigenvalue_bound_into(G: np.ndarray, work: np.ndarray) -> float:  # pragma: no cover - compiled
    """:func:`smallest_eigenvalue_bound` with ``work`` of ``m² + m`` floats: no allocation."""
    m = G.shape[0]
    L = work[: m * m].reshape((m, m))
    col = work[m * m : m * m + m]
    if not cholesky_into(G, L):  # a pivot under 1e-12 of the largest diagonal: nothing proven
        return 0.0
    return 1.0 / inverse_frobenius2_lower(L, col)


@njit(cache=True)
def surely_well_conditioned(G: np.ndarray, rcond2: float) -> bool:  # pragma: no cover - compiled
    r"""Whether the symmetric ``G`` surely has :math:`\lambda_{min} > rcond_2\,\lambda_{max}`, by Cholesky alone.

    :math:`\lambda_{max} \le \mathrm{tr}\,G` and :func:`smallest_eigenvalue_bound`
    bound the ratio from below. ``False`` means "not proven" (the eigenvalues
    decide): a sufficient test, a few times cheaper than the eigen-decomposition
    it spares.
    """
    m = G.shape[0]
    return surely_well_conditioned_into(G, rcond2, np.empty(m * m + m))


@njit(cache=True)
def surely_well_conditioned_into(G: np.ndarray, rcond2: float, work: np.ndarray) -> bool:  # pragma: no cover
    """:func:`surely_well_conditioned` with ``work`` of ``m² + m`` floats (no allocation)."""
    trace = 0.0
    for i in range(G.shape[0]):
        trace += G[i, i]
    return smallest_eigenvalue_bound_into(G, work) > rcond2 * trace


@njit(cache=True)
def full_row_rank(E: np.ndarray, rcond: float) -> bool:  # pragma: no cover - compiled
    """Whether ``E`` (``(m, n)``) has rank ``m``: the eigenvalues of :math:`EE^T` above ``rcond²`` of the largest.

    A Cholesky bound settles the common, well-conditioned case
    (:func:`surely_well_conditioned`); the eigenvalues decide the rest.
    """
    m = E.shape[0]
    if m == 0:
        return True
    if m > E.shape[1]:
        return False
    G = mmt(E, E)
    if surely_well_conditioned(G, rcond * rcond):
        return True
    w, _ = sym_eig(G)
    return w.min() > rcond * rcond * w.max()


@njit(cache=True)
def unit_diagonal_for_zero_rows(G: np.ndarray, m: int) -> None:  # pragma: no cover - compiled
    """A zero row's entry on the diagonal of the Gram matrix ``G[:m, :m]`` set to the largest (1 if all are 0).

    A zero row (a task the contacts fix, zeroed by the step; :func:`zero_row`) asks nothing: with a unit
    row of its own in ``G`` it is kept apart, so only the other rows' rank is judged, and
    ``A^T G^-1 A`` is the same without it.
    """
    biggest = 0.0
    for i in range(m):
        biggest = max(biggest, G[i, i])
    for i in range(m):
        if G[i, i] == 0.0:
            G[i, i] = biggest if biggest > 0.0 else 1.0


@njit(cache=True)
def zero_row(A: np.ndarray, r: int) -> bool:  # pragma: no cover - compiled
    """Whether row ``r`` of ``A`` is exactly zero: it asks nothing of x, so the hierarchy leaves it out."""
    for j in range(A.shape[1]):
        if A[r, j] != 0.0:
            return False
    return True


@njit(cache=True)
def copy_nonzero_rows(A: np.ndarray, r0: int, r1: int, E: np.ndarray, m: int) -> int:  # pragma: no cover - compiled
    """Rows ``r0:r1`` of ``A`` but the zero ones (:func:`zero_row`) into ``E`` from row ``m``; returns the new count."""
    for r in range(r0, r1):
        if zero_row(A, r):
            continue
        for j in range(A.shape[1]):
            E[m, j] = A[r, j]
        m += 1
    return m


@njit(cache=True)
def row_basis(E: np.ndarray, d: np.ndarray, rcond: float) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    r"""Independent rows spanning ``E``'s, and their targets: :math:`S_r^{-1} U_r^T (E, d)` from :math:`EE^T = U S^2 U^T`.

    For consistent :math:`E x = d` the set of solutions is the same.
    """
    w, U = sym_eig(mmt(E, E))
    return row_basis_from(E, d, w, U, rcond)


@njit(cache=True)
def row_basis_from(E: np.ndarray, d: np.ndarray, w: np.ndarray, U: np.ndarray,
                   rcond: float) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    r""":func:`row_basis` with :math:`EE^T = U\,\mathrm{diag}(w)\,U^T` already computed (by :func:`prefix_decomposition`)."""
    top = w.max()
    keep = np.flatnonzero(w > rcond * rcond * top)
    Ur = np.ascontiguousarray(U[:, keep] / np.sqrt(w[keep]))
    return mtm(Ur, E), mtv(Ur, d)


@njit(cache=True)
def null_projector_from(E: np.ndarray, w: np.ndarray, U: np.ndarray, rcond: float) -> np.ndarray:  # pragma: no cover
    r""":func:`wbc.kernels.projection.null_projector` of ``E`` from :math:`EE^T = U\,\mathrm{diag}(w)\,U^T`.

    :math:`E^TE` has the same nonzero eigenvalues, with eigenvectors
    :math:`E^Tu_i/\sqrt{w_i}`; the same cut-off decides which are kept.
    """
    n = E.shape[1]
    top = w.max()
    threshold = max(rcond * rcond * top, 1e-14 * top)
    P = np.zeros((n, n))
    for i in range(n):
        P[i, i] = 1.0
    vec = np.empty(n)
    for k in range(w.shape[0]):
        if not w[k] > threshold:
            continue
        scale = 1.0 / math.sqrt(w[k])
        for j in range(n):
            acc = 0.0
            for r in range(E.shape[0]):
                acc += E[r, j] * U[r, k]
            vec[j] = acc * scale
        for i in range(n):
            for j in range(n):
                P[i, j] -= vec[i] * vec[j]
    return P


@njit(cache=True)
def kkt(H: np.ndarray, c: np.ndarray, E: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, bool]:  # pragma: no cover
    r"""Minimiser of :math:`\tfrac12 x^THx + c^Tx` s.t. :math:`Ex = d` (``E`` of full row rank), and whether it is sound.

    :math:`x = x_0 - H^{-1}E^T\lambda`, :math:`x_0 = -H^{-1}c`,
    :math:`(EH^{-1}E^T)\lambda = Ex_0 - d`, both by Cholesky. ``False`` when
    :math:`H` or the Schur complement is not safely positive definite, or
    :math:`Ex = d` is off by more than ``1e-9 (1 + |d|)``. Computed by :func:`kkt_into`.
    """
    n, m = H.shape[0], E.shape[0]
    x = np.empty(n)
    ok = kkt_into(H, c, E, d, x, np.empty(kkt_work(n, m)))
    return x, ok


@njit(cache=True)
def kkt_work(n: int, m: int) -> int:  # pragma: no cover - compiled
    """Floats of work :func:`kkt_into` takes (``n`` unknowns, ``m`` equalities)."""
    return n * n + m * n + 2 * m * m + m


@njit(cache=True)
def kkt_into(H: np.ndarray, c: np.ndarray, E: np.ndarray, d: np.ndarray, x: np.ndarray,
             work: np.ndarray) -> bool:  # pragma: no cover - compiled
    """:func:`kkt` into ``x``, with ``work`` of :func:`kkt_work` floats: no allocation (``x`` is 0 when :math:`H` fails)."""
    n, m = H.shape[0], E.shape[0]
    L = work[: n * n].reshape((n, n))
    if not cholesky_into(H, L):
        x[:] = 0.0
        return False
    for i in range(n):
        x[i] = -c[i]
    cho_solve_into(L, x, x)
    if m == 0:
        return True
    o = n * n
    Yt = work[o : o + m * n].reshape((m, n))  # (H^-1 E^T)^T, a row per equality
    S = work[o + m * n : o + m * n + m * m].reshape((m, m))
    o += m * n + m * m
    Ls = work[o : o + m * m].reshape((m, m))
    lam = work[o + m * m : o + m * m + m]
    for r in range(m):
        cho_solve_into(L, E[r], Yt[r])
    mmt_into(E, Yt, S)  # E H^-1 E^T
    if not cholesky_into(S, Ls):
        return False
    mv_into(E, x, lam)
    for i in range(m):
        lam[i] -= d[i]
    cho_solve_into(Ls, lam, lam)
    for i in range(n):
        acc = 0.0
        for j in range(m):
            acc += Yt[j, i] * lam[j]
        x[i] = x[i] - acc
    mv_into(E, x, lam)  # the equalities' residual, in lam's place
    for i in range(m):
        if not abs(lam[i] - d[i]) <= 1e-9 * (1.0 + abs(d[i])):
            return False
    return True


@njit(cache=True)
def equality_qp(
    H: np.ndarray, c: np.ndarray, E: np.ndarray, d: np.ndarray, C: np.ndarray, lower: np.ndarray,
    upper: np.ndarray, lb: np.ndarray, ub: np.ndarray,
) -> tuple[np.ndarray, bool]:  # pragma: no cover - compiled
    r"""Minimiser of :math:`\tfrac12 x^THx + c^Tx` s.t. :math:`Ex = d`, and whether it meets every inequality.

    :func:`kkt`'s point; when it also satisfies :math:`l \le Cx \le u` and
    :math:`lb \le x \le ub` (:func:`within`) it is the optimum of the QP with
    those inequalities too (none is active). ``False`` when it does not, or
    when :func:`kkt` refuses the equalities (redundant or conflicting rows).
    Reference: :func:`wbc.solve.reference_equality_qp` (``numpy.linalg.solve``).
    """
    x, ok = kkt(H, c, E, d)
    return x, ok and within(x, C, lower, upper, lb, ub)


@njit(cache=True)
def within(x: np.ndarray, C: np.ndarray, lower: np.ndarray, upper: np.ndarray, lb: np.ndarray,
           ub: np.ndarray) -> bool:  # pragma: no cover - compiled
    """Whether ``lb <= x <= ub`` and ``lower <= C x <= upper`` (NaN fails)."""
    for i in range(x.shape[0]):
        if not lb[i] <= x[i] <= ub[i]:
            return False
    for r in range(C.shape[0]):
        acc = 0.0
        for k in range(x.shape[0]):
            acc += C[r, k] * x[k]
        if not lower[r] <= acc <= upper[r]:
            return False
    return True


@njit(cache=True)
def prefix_ranks(A: np.ndarray, levels_rows: np.ndarray, rcond: float) -> np.ndarray:  # pragma: no cover
    """Per level but the last: 1 if the rows of the levels down to it have full row rank, 0 if not, -1 unchecked.

    Checked in order up to the first that fails (the levels below it are not
    checked: the hierarchy's closed form stacks their optimum's rows instead).
    """
    return prefix_decomposition(A, levels_rows, rcond)[0]


@njit(cache=True)
def prefix_decomposition(A: np.ndarray, levels_rows: np.ndarray,
                         rcond: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    r""":func:`prefix_ranks`, with the eigen-decomposition of the first deficient prefix's :math:`EE^T`: ``(full, w, U)``.

    The closed form then takes that prefix's row basis and the level's null
    projector from it (:func:`row_basis_from`, :func:`null_projector_from`)
    instead of decomposing the same rows again; ``w, U`` are empty when no
    prefix is deficient. Computed by :func:`prefix_decomposition_into`.
    """
    full = np.empty(levels_rows.shape[0], dtype=np.int64)
    rows = levels_rows[levels_rows.shape[0] - 1, 1]
    w, U = prefix_decomposition_into(A, levels_rows, rcond, full, np.empty(2 * rows * rows + rows))
    return full, w.copy(), U.copy()


@njit(cache=True)
def prefix_decomposition_into(A: np.ndarray, levels_rows: np.ndarray, rcond: float, full: np.ndarray,
                              work: np.ndarray) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """:func:`prefix_decomposition` into ``full``, with ``work`` of ``2 rows² + rows`` floats; returns ``(w, U)``.

    No allocation unless a prefix is deficient (its eigen-decomposition is then
    new arrays); otherwise ``w, U`` are empty views of ``work``. Each prefix is
    a view of ``A``'s first rows, not a copy.
    """
    n_levels = levels_rows.shape[0]
    for k in range(n_levels):
        full[k] = -1
    for k in range(n_levels - 1):
        m = levels_rows[k, 1]
        E = A[:m]
        if m == 0:
            full[k] = 1
            continue
        if m <= E.shape[1]:
            G = work[: m * m].reshape((m, m))
            mmt_into(E, E, G)
            unit_diagonal_for_zero_rows(G, m)  # (closed_form_into leaves zero rows out too)
            if surely_well_conditioned_into(G, rcond * rcond, work[m * m :]):
                full[k] = 1
                continue
            w, U = sym_eig(G)
            if w.min() > rcond * rcond * w.max():
                full[k] = 1
                continue
            full[k] = 0
            return w, U
        full[k] = 0
        break
    return work[:0], work[:0].reshape((0, 0))


@njit(cache=True)
def needing_objectives(full: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """:func:`levels_needing_objectives` from :func:`prefix_ranks`: the last level, and every level from the first deficient one."""
    need = np.zeros(full.shape[0], dtype=np.bool_)
    needing_objectives_into(full, need)
    return need


@njit(cache=True)
def needing_objectives_into(full: np.ndarray, need: np.ndarray) -> None:  # pragma: no cover - compiled
    """:func:`needing_objectives` into ``need`` (booleans or 0/1 integers, one per level)."""
    n_levels = full.shape[0]
    need[:] = 0
    need[n_levels - 1] = 1
    for k in range(n_levels - 1):
        if full[k] == 0:
            for j in range(k, n_levels):
                need[j] = 1
            break


@njit(cache=True)
def levels_needing_objectives(A: np.ndarray, levels_rows: np.ndarray, rcond: float) -> np.ndarray:  # pragma: no cover
    """Which levels' objectives :func:`closed_form_hierarchy` reads: the last, and those that lose full row rank."""
    return needing_objectives(prefix_ranks(A, levels_rows, rcond))


@njit(cache=True)
def closed_form_hierarchy(
    H: np.ndarray, c: np.ndarray, A: np.ndarray, b: np.ndarray, levels_rows: np.ndarray, C: np.ndarray,
    lower: np.ndarray, upper: np.ndarray, lb: np.ndarray, ub: np.ndarray, rcond: float,
) -> tuple[np.ndarray, bool]:  # pragma: no cover - compiled
    """The hierarchy's closed form (module docstring): ``(x, ok)``; :func:`closed_form_with_ranks` with none known."""
    full = np.full(levels_rows.shape[0], -1, dtype=np.int64)
    return closed_form_with_ranks(H, c, A, b, levels_rows, C, lower, upper, lb, ub, rcond, full, np.zeros(0),
                                  np.zeros((0, 0)))


@njit(cache=True)
def closed_form_with_ranks(
    H: np.ndarray, c: np.ndarray, A: np.ndarray, b: np.ndarray, levels_rows: np.ndarray, C: np.ndarray,
    lower: np.ndarray, upper: np.ndarray, lb: np.ndarray, ub: np.ndarray, rcond: float, full: np.ndarray,
    w0: np.ndarray, U0: np.ndarray,
) -> tuple[np.ndarray, bool]:  # pragma: no cover - compiled
    """The hierarchy's closed form (module docstring): ``(x, ok)``; computed by :func:`closed_form_into`.

    Args:
        H: Per level objective, ``(L, n, n)`` (only the levels of
            :func:`levels_needing_objectives` are read).
        c: Per level, ``(L, n)``.
        A: Every level's rows stacked, ``(rows, n)``; ``b`` their targets.
        levels_rows: Per level ``(first row, end row)`` in ``A`` (more columns are not read).
        C, lower, upper, lb, ub: The limits.
        rcond: :data:`RANK_RCOND`.
        full: :func:`prefix_ranks` where already computed (-1: not known), so no rank is computed twice.
        w0, U0: The eigen-decomposition of the first deficient prefix's :math:`EE^T`
            (:func:`prefix_decomposition`; empty: none).
    """
    n = H.shape[1]
    x = np.zeros(n)
    rows = levels_rows[levels_rows.shape[0] - 1, 1]
    ok = closed_form_into(H, c, A, b, levels_rows, C, lower, upper, lb, ub, rcond, full, w0, U0, x,
                          np.empty(closed_form_work(n, rows)))
    return x, ok


@njit(cache=True)
def closed_form_work(n: int, rows: int) -> int:  # pragma: no cover - compiled
    """Floats of work :func:`closed_form_into` takes (``n`` unknowns, ``rows`` rows in all levels)."""
    return rows * n + rows + kkt_work(n, rows)


@njit(cache=True)
def closed_form_into(
    H: np.ndarray, c: np.ndarray, A: np.ndarray, b: np.ndarray, levels_rows: np.ndarray, C: np.ndarray,
    lower: np.ndarray, upper: np.ndarray, lb: np.ndarray, ub: np.ndarray, rcond: float, full: np.ndarray,
    w0: np.ndarray, U0: np.ndarray, x: np.ndarray, work: np.ndarray,
) -> bool:  # pragma: no cover - compiled
    """:func:`closed_form_with_ranks` into ``x``, with ``work`` of :func:`closed_form_work` floats.

    No allocation while the levels keep full row rank; a deficient prefix's row
    basis is new arrays. ``x`` holds the last point taken, also when ``False``.
    """
    n = H.shape[1]
    n_levels = levels_rows.shape[0]
    rows = levels_rows[n_levels - 1, 1]
    E = work[: rows * n].reshape((rows, n))
    d = work[rows * n : rows * n + rows]
    kwork = work[rows * n + rows :]
    m = 0
    deficient = False  # the equalities so far have dependent rows
    x[:] = 0.0
    for k in range(n_levels):
        r0, r1 = levels_rows[k, 0], levels_rows[k, 1]
        last = k == n_levels - 1
        if not last and not deficient:
            # Without a deficiency above, E holds A's nonzero rows down to this level: its rank may be known.
            # (A zero row asks nothing of x: it is left out, as prefix_decomposition_into judged the rank.)
            m1 = copy_nonzero_rows(A, r0, r1, E, m)
            rank_ok = full[k] == 1 if full[k] >= 0 else full_row_rank(E[:m1], rcond)
            if rank_ok:
                i = m
                for r in range(r0, r1):
                    if not zero_row(A, r):
                        d[i] = b[r]
                        i += 1
                m = m1
                continue
        if deficient and m == U0.shape[0]:  # E[:m] holds A's first m rows: the prefix decomposed already
            Eb, db = row_basis_from(E[:m], d[:m].copy(), w0, U0, rcond)
            ok = kkt_into(H[k], c[k], Eb, db, x, kwork)
        elif deficient:
            Eb, db = row_basis(E[:m], d[:m].copy(), rcond)
            ok = kkt_into(H[k], c[k], Eb, db, x, kwork)
        else:
            ok = kkt_into(H[k], c[k], E[:m], d[:m], x, kwork)
        if not ok or not within(x, C, lower, upper, lb, ub):
            return False
        if not last:
            exact = not deficient  # E then holds A's nonzero rows down to this level, whose rank may be known
            m1 = copy_nonzero_rows(A, r0, r1, E, m)
            mv_into(E[m:m1], x, d[m:m1])
            m = m1
            deficient = full[k] == 0 if exact and full[k] >= 0 else not full_row_rank(E[:m], rcond)
    return True

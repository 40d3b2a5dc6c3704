"""Compiled small-matrix kernels of the control step (numba).

A control step handles 3x3 to 7x7 matrices, where each numpy call costs a
microsecond or more of Python overhead, more than the arithmetic. Measured on
the OSC step: 25 numpy calls of glue took 3x the Pinocchio dynamics. These
kernels do the same arithmetic in compiled loops. Each has a readable numpy
reference elsewhere in the package (named in its docstring) and a test that
compares the two (``tests/test_kernels.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wbc.kernels.linalg import mv_into

_JACOBI_SWEEPS = 50


@njit(cache=True)
def _sym_eig_into(A: np.ndarray, a: np.ndarray, V: np.ndarray, w: np.ndarray) -> None:  # pragma: no cover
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
    _sym_eig_into(A, a, V, w)
    return w, V


@njit(cache=True)
def _spectral_into(V: np.ndarray, f: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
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
def _spectral(V: np.ndarray, f: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    """Return ``V diag(f) V^T``."""
    out = np.empty((V.shape[0], V.shape[0]))
    _spectral_into(V, f, out)
    return out


@njit(cache=True)
def _task_inverse_inertia_into(J: np.ndarray, Minv: np.ndarray, JMinv: np.ndarray, Li: np.ndarray) -> None:  # pragma: no cover
    """``JMinv = J M^-1``, ``Li = J M^-1 J^T`` into given buffers."""
    k, n = J.shape
    for i in range(k):
        for j in range(n):
            acc = 0.0
            for m in range(n):
                acc += J[i, m] * Minv[m, j]
            JMinv[i, j] = acc
    for i in range(k):
        for j in range(i, k):
            acc = 0.0
            for m in range(n):
                acc += JMinv[i, m] * J[j, m]
            Li[i, j] = acc
            Li[j, i] = acc


@njit(cache=True)
def osc_work(k: int, n: int) -> int:  # pragma: no cover - compiled
    """Floats of work :func:`osc_terms_into` and :func:`impedance_terms_into` take (``k`` task rows, ``n`` joints)."""
    return k * n + 8 * k * k + 6 * k + n


@njit(cache=True)
def osc_terms(
    J: np.ndarray, Jdv: np.ndarray, Minv: np.ndarray, e: np.ndarray, ed: np.ndarray,
    xdd: np.ndarray, K: np.ndarray, zeta: float, D_fixed: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    r"""OSC task terms: ``(a* - Jdot v, F, Lambda)``.

    :math:`F = K e + D \dot e`, :math:`a^* = \ddot x_d + \Lambda^{-1} F`, with
    :math:`D` critical at ratio ``zeta`` in task space
    (:math:`D = 2\zeta\,\Lambda^{1/2} (\Lambda^{-1/2} K \Lambda^{-1/2})^{1/2} \Lambda^{1/2}`)
    unless ``D_fixed`` (diagonal) has entries. Reference:
    :meth:`wbc.tasks.OSCTask.desired_acceleration` and
    :func:`wbc.tasks.critical_damping`. Computed by :func:`osc_terms_into`.
    """
    k, n = J.shape
    b = np.empty(k)
    F = np.empty(k)
    Lam = np.empty((k, k))
    osc_terms_into(J, Jdv, Minv, e, ed, xdd, K, zeta, D_fixed, b, F, Lam, np.empty(osc_work(k, n)))
    return b, F, Lam


@njit(cache=True)
def osc_terms_into(
    J: np.ndarray, Jdv: np.ndarray, Minv: np.ndarray, e: np.ndarray, ed: np.ndarray,
    xdd: np.ndarray, K: np.ndarray, zeta: float, D_fixed: np.ndarray, b: np.ndarray, F: np.ndarray,
    Lam: np.ndarray, work: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`osc_terms` into ``b``, ``F`` and ``Lam``, with ``work`` of :func:`osc_work` floats: no allocation."""
    k, n = J.shape
    kk = k * k
    _, Li, a, V, w, f = _task_inertia_into(J, Minv, Lam, work)
    o = k * n + 3 * kk + 2 * k
    half = work[o : o + kk].reshape((k, k))
    o += kk
    Ded = work[o : o + k]
    t1 = work[o + k : o + 2 * k]
    t2 = work[o + 2 * k : o + 3 * k]
    o += 3 * k
    if D_fixed.shape[0] == k:
        for i in range(k):
            Ded[i] = D_fixed[i] * ed[i]
    else:
        isotropic = True
        for i in range(1, k):
            if K[i] != K[0]:
                isotropic = False
        for i in range(k):
            f[i] = math.sqrt(1.0 / w[i])
        _spectral_into(V, f, half)  # Lambda^(1/2)
        if isotropic:
            mv_into(half, ed, Ded)
            gain = 2.0 * zeta * math.sqrt(K[0])
            for i in range(k):
                Ded[i] = gain * Ded[i]
        else:
            mhalf = work[o : o + kk].reshape((k, k))
            Kt = work[o + kk : o + 2 * kk].reshape((k, k))
            U = work[o + 2 * kk : o + 3 * kk].reshape((k, k))
            s = work[o + 3 * kk : o + 3 * kk + k]
            for i in range(k):
                f[i] = math.sqrt(w[i])
            _spectral_into(V, f, mhalf)  # Lambda^(-1/2)
            for i in range(k):
                for j in range(k):
                    acc = 0.0
                    for m in range(k):
                        acc += mhalf[i, m] * K[m] * mhalf[m, j]
                    Kt[i, j] = acc
            _sym_eig_into(Kt, a, U, s)
            for i in range(k):
                s[i] = 2.0 * zeta * math.sqrt(max(s[i], 0.0))
            _spectral_into(U, s, Kt)  # the inner square root, in Kt's place
            mv_into(half, ed, t1)
            mv_into(Kt, t1, t2)
            mv_into(half, t2, Ded)
    for i in range(k):
        F[i] = K[i] * e[i] + Ded[i]
    mv_into(Li, F, t1)
    for i in range(k):
        b[i] = xdd[i] + t1[i] - Jdv[i]


@njit(cache=True)
def impedance_terms(
    J: np.ndarray, Minv: np.ndarray, F: np.ndarray, Kq: np.ndarray, v: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    r"""Impedance task terms: ``(J M^-1 (J^T F - K_q v), Lambda)``.

    Reference: :meth:`wbc.tasks.ImpedanceTask.compute_residual` (numpy form in
    its docstring). Computed by :func:`impedance_terms_into`.
    """
    k, n = J.shape
    b = np.empty(k)
    Lam = np.empty((k, k))
    impedance_terms_into(J, Minv, F, Kq, v, b, Lam, np.empty(osc_work(k, n)))
    return b, Lam


@njit(cache=True)
def impedance_terms_into(
    J: np.ndarray, Minv: np.ndarray, F: np.ndarray, Kq: np.ndarray, v: np.ndarray, b: np.ndarray,
    Lam: np.ndarray, work: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`impedance_terms` into ``b`` and ``Lam``, with ``work`` of :func:`osc_work` floats: no allocation."""
    k, n = J.shape
    JMinv = _task_inertia_into(J, Minv, Lam, work)[0]
    o = k * n + 3 * k * k + 2 * k
    tau = work[o : o + n]
    for j in range(n):
        acc = -Kq[j] * v[j]
        for i in range(k):
            acc += J[i, j] * F[i]
        tau[j] = acc
    mv_into(JMinv, tau, b)


@njit(cache=True)
def _task_inertia_into(J: np.ndarray, Minv: np.ndarray, Lam: np.ndarray,
                       work: np.ndarray) -> tuple[np.ndarray, ...]:  # pragma: no cover - compiled
    r"""A task's metric: :math:`JM^{-1}`, :math:`\Lambda^{-1} = JM^{-1}J^T`, its eigen-decomposition, and :math:`\Lambda` into ``Lam``.

    Uses the first ``k n + 3 k² + 2 k`` floats of ``work``; returns views of
    them: ``(JMinv, Li, a, V, w, f)`` (``a``: the eigen-solver's work, free
    again; ``Li = V diag(w) V^T``; ``f = 1 / w``).
    """
    k, n = J.shape
    kk = k * k
    JMinv = work[: k * n].reshape((k, n))
    o = k * n
    Li = work[o : o + kk].reshape((k, k))
    a = work[o + kk : o + 2 * kk].reshape((k, k))
    V = work[o + 2 * kk : o + 3 * kk].reshape((k, k))
    o += 3 * kk
    w = work[o : o + k]
    f = work[o + k : o + 2 * k]
    _task_inverse_inertia_into(J, Minv, JMinv, Li)
    _sym_eig_into(Li, a, V, w)
    for i in range(k):
        f[i] = 1.0 / w[i]
    _spectral_into(V, f, Lam)
    return JMinv, Li, a, V, w, f


@njit(cache=True)
def viable_bounds(
    q: np.ndarray, v: np.ndarray, q_lower: np.ndarray, q_upper: np.ndarray, a_max: np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Acceleration bounds of :class:`wbc.limits.JointPositionLimit`.

    Reference: :func:`wbc.limits.joint_position_limit.viable_upper_bound`
    applied to both sides, and :func:`~wbc.limits.joint_position_limit.recovery_bounds`
    where they cross.
    """
    n = q.shape[0]
    lb = np.empty(n)
    ub = np.empty(n)
    _viable_bounds_into(q, v, q_lower, q_upper, a_max, dt, lb, ub)
    return lb, ub


@njit(cache=True)
def _viable_bounds_into(
    q: np.ndarray, v: np.ndarray, q_lower: np.ndarray, q_upper: np.ndarray, a_max: np.ndarray, dt: float,
    lb: np.ndarray, ub: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`viable_bounds` into given buffers."""
    n = q.shape[0]
    dt2 = dt * dt
    for i in range(n):
        a = a_max[i]
        upper = 0.0
        for side in range(2):
            if side == 0:
                gap, vel = q_upper[i] - q[i], v[i]
            else:
                gap, vel = q[i] - q_lower[i], -v[i]
            position = (2.0 / dt2) * (gap - dt * vel)
            disc = a * (a * dt2 * dt2 - 4.0 * dt2 * dt * vel + 8.0 * dt2 * gap)
            stop = -vel / dt
            viability = stop
            if disc >= 0.0:
                root = math.sqrt(disc) * (0.5 / dt2) - 0.5 * a + stop
                viability = max(root, stop)
            if side == 0:
                upper = min(position, viability)
            else:
                lb[i] = -min(position, viability)
        ub[i] = upper
        if lb[i] > ub[i] or ub[i] < -a or lb[i] > a or q[i] > q_upper[i] or q[i] < q_lower[i]:
            # recovery_bounds: brake and come back, on the side the joint is past,
            # else on the side that asks for more.
            if q[i] > q_upper[i] or (not q[i] < q_lower[i] and lb[i] + ub[i] <= 0.0):
                over = math.sqrt(a * max(q[i] - q_upper[i], 0.0))
                bound = min(max((-over - v[i]) / dt, -a), a)
                ub[i] = bound
                lb[i] = min(lb[i], bound)
            else:
                under = math.sqrt(a * max(q_lower[i] - q[i], 0.0))
                bound = min(max((under - v[i]) / dt, -a), a)
                lb[i] = bound
                ub[i] = max(ub[i], bound)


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
def mass_matrix_terms(M_raw: np.ndarray, upper_only: bool) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover
    r"""Return ``(M, M^{-1})``: the symmetric mass matrix and its inverse by Cholesky.

    ``upper_only``: Pinocchio filled the upper triangle only (its 3.x
    releases). Reference: :meth:`wbc.Robot.reference_mass_matrix_terms`
    (``np.triu`` completion and Pinocchio's ``computeMinverse``).
    """
    n = M_raw.shape[0]
    M = np.empty((n, n))
    M_inv = np.empty((n, n))
    if not _mass_matrix_into(M_raw, upper_only, M, np.empty((n, n)), np.empty((n, n)), M_inv):
        M_inv[:] = np.nan  # not positive definite: the QP then fails and the fallback chain acts
    return M, M_inv


@njit(cache=True)
def _mass_matrix_into(
    M_raw: np.ndarray, upper_only: bool, M: np.ndarray, L: np.ndarray, Li: np.ndarray, M_inv: np.ndarray
) -> bool:  # pragma: no cover - compiled
    """:func:`mass_matrix_terms` into given buffers (``L``, ``Li``: work).

    Returns whether :math:`M` is safely positive definite (:func:`_cholesky_into`);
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
    if not _cholesky_into(M, L):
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
    return _spectral(V, f)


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


@njit(cache=True)
def _cholesky_into(A: np.ndarray, L: np.ndarray) -> bool:  # pragma: no cover - compiled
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


@njit(cache=True)
def joint_torque_terms(
    stiffness: np.ndarray, target: np.ndarray, q: np.ndarray, damping: np.ndarray, v: np.ndarray,
    M_inv: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    r"""Return :math:`(-\tau_0, M^{-1}\tau_0)` with :math:`\tau_0 = K_q (q_d - q) - D_q \dot q`.

    An empty ``stiffness`` means no spring (joint damping alone). Reference:
    :meth:`wbc.tasks.PostureTask.torque` and the numpy product. Computed by
    :func:`joint_torque_terms_into`.
    """
    n = v.shape[0]
    neg_tau0 = np.empty(n)
    b = np.empty(n)
    joint_torque_terms_into(stiffness, target, q, damping, v, M_inv, neg_tau0, b)
    return neg_tau0, b


@njit(cache=True)
def joint_torque_terms_into(
    stiffness: np.ndarray, target: np.ndarray, q: np.ndarray, damping: np.ndarray, v: np.ndarray,
    M_inv: np.ndarray, neg_tau0: np.ndarray, b: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`joint_torque_terms` into ``neg_tau0`` and ``b``: no allocation."""
    n = v.shape[0]
    for i in range(n):
        neg_tau0[i] = -damping[i] * v[i]
        if stiffness.shape[0] == n:
            neg_tau0[i] += stiffness[i] * (target[i] - q[i])
    mv_into(M_inv, neg_tau0, b)  # tau0 is held in neg_tau0 until here
    for i in range(n):
        neg_tau0[i] = -neg_tau0[i]


@njit(cache=True)
def _within_reach(
    lb: np.ndarray, ub: np.ndarray, M_inv: np.ndarray, h: np.ndarray, previous: np.ndarray,
    rate: np.ndarray, dt: float, share: float,
) -> None:  # pragma: no cover - compiled
    """Loosen ``(lb, ub)`` in place so that neither asks for more than the rate band reaches.

    Reference: :func:`wbc.limits.limit.reachable_accelerations`.
    """
    n = h.shape[0]
    for i in range(n):
        a0 = 0.0
        for j in range(n):
            a0 += M_inv[i, j] * (previous[j] - h[j])
        reach = share * rate[i] * dt * M_inv[i, i]
        ub[i] = max(ub[i], a0 - reach)
        lb[i] = min(lb[i], a0 + reach)


@njit(cache=True)
def rate_aware_position_bounds(
    q: np.ndarray, v: np.ndarray, M_inv: np.ndarray, h: np.ndarray, previous: np.ndarray,
    q_lower: np.ndarray, q_upper: np.ndarray, a_max: np.ndarray, rate: np.ndarray, dt: float,
    share: float, has_previous: bool,
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Bounds of :class:`wbc.limits.JointPositionLimit` with a torque rate.

    Reference: :meth:`wbc.limits.JointPositionLimit.reference_inequalities`.
    """
    n = q.shape[0]
    lb = np.empty(n)
    ub = np.empty(n)
    _rate_aware_position_bounds_into(
        q, v, M_inv, h, previous, q_lower, q_upper, a_max, rate, dt, share, has_previous, np.empty(n), lb, ub
    )
    return lb, ub


@njit(cache=True)
def _rate_aware_position_bounds_into(
    q: np.ndarray, v: np.ndarray, M_inv: np.ndarray, h: np.ndarray, previous: np.ndarray,
    q_lower: np.ndarray, q_upper: np.ndarray, a_max: np.ndarray, rate: np.ndarray, dt: float,
    share: float, has_previous: bool, q_ramp: np.ndarray, lb: np.ndarray, ub: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`rate_aware_position_bounds` into given buffers (``q_ramp``: work)."""
    for i in range(q.shape[0]):
        jerk = share * rate[i] * M_inv[i, i]
        q_ramp[i] = q[i] + v[i] * (2.0 * a_max[i] / jerk)
    _viable_bounds_into(q_ramp, v, q_lower, q_upper, a_max, dt, lb, ub)
    if has_previous:
        _within_reach(lb, ub, M_inv, h, previous, rate, dt, share)


@njit(cache=True)
def rate_aware_velocity_bounds(
    v: np.ndarray, M_inv: np.ndarray, h: np.ndarray, previous: np.ndarray, v_max: np.ndarray,
    deceleration: np.ndarray, rate: np.ndarray, dt: float, share: float, has_previous: bool,
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """Bounds of :class:`wbc.limits.JointVelocityLimit` with a torque rate.

    Reference: :meth:`wbc.limits.JointVelocityLimit.reference_inequalities`.
    """
    n = v.shape[0]
    lb = np.empty(n)
    ub = np.empty(n)
    _rate_aware_velocity_bounds_into(v, M_inv, h, previous, v_max, deceleration, rate, dt, share, has_previous, lb, ub)
    return lb, ub


@njit(cache=True)
def _rate_aware_velocity_bounds_into(
    v: np.ndarray, M_inv: np.ndarray, h: np.ndarray, previous: np.ndarray, v_max: np.ndarray,
    deceleration: np.ndarray, rate: np.ndarray, dt: float, share: float, has_previous: bool,
    lb: np.ndarray, ub: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`rate_aware_velocity_bounds` into given buffers."""
    for i in range(v.shape[0]):
        jerk = share * rate[i] * M_inv[i, i]
        if v[i] > v_max[i]:
            ub[i] = max((v_max[i] - v[i]) / dt, -deceleration[i])
        else:
            ub[i] = jerk * (math.sqrt(dt * dt + 2.0 * (v_max[i] - v[i]) / jerk) - dt)
        if v[i] < -v_max[i]:
            lb[i] = min((-v_max[i] - v[i]) / dt, deceleration[i])
        else:
            lb[i] = -jerk * (math.sqrt(dt * dt + 2.0 * (v_max[i] + v[i]) / jerk) - dt)
    if has_previous:
        _within_reach(lb, ub, M_inv, h, previous, rate, dt, share)


@njit(cache=True)
def _band_at(
    i: int, tau_max: np.ndarray, previous: np.ndarray, rate: np.ndarray, dt: float, banded: bool
) -> tuple[float, float]:  # pragma: no cover - compiled
    """Joint ``i``'s admissible torques: the box, and if ``banded`` also ``previous +- rate dt``.

    Reference: :meth:`wbc.limits.TorqueLimit.band`.
    """
    low = -tau_max[i]
    high = tau_max[i]
    if banded:
        low = max(low, previous[i] - rate[i] * dt)
        high = min(high, previous[i] + rate[i] * dt)
    return low, high


@njit(cache=True)
def torque_rows(
    tau_max: np.ndarray, h: np.ndarray, previous: np.ndarray, rate: np.ndarray, dt: float, banded: bool
) -> tuple[np.ndarray, np.ndarray]:  # pragma: no cover - compiled
    """``(lower, upper)`` of :class:`wbc.limits.TorqueLimit`'s rows on ``M qdd``: the band minus ``h``.

    Reference: :meth:`wbc.limits.TorqueLimit.reference_inequalities`. Computed by :func:`torque_rows_into`.
    """
    n = tau_max.shape[0]
    lower = np.empty(n)
    upper = np.empty(n)
    torque_rows_into(tau_max, h, previous, rate, dt, banded, lower, upper)
    return lower, upper


@njit(cache=True)
def torque_rows_into(
    tau_max: np.ndarray, h: np.ndarray, previous: np.ndarray, rate: np.ndarray, dt: float, banded: bool,
    lower: np.ndarray, upper: np.ndarray,
) -> None:  # pragma: no cover - compiled
    """:func:`torque_rows` into ``lower`` and ``upper``: no allocation."""
    for i in range(tau_max.shape[0]):
        low, high = _band_at(i, tau_max, previous, rate, dt, banded)
        lower[i] = low - h[i]
        upper[i] = high - h[i]


@njit(cache=True)
def clip_to_band(
    tau: np.ndarray, tau_max: np.ndarray, previous: np.ndarray, rate: np.ndarray, dt: float, banded: bool
) -> np.ndarray:  # pragma: no cover - compiled
    """``tau`` clipped to the box and, if ``banded``, to ``previous +- rate dt``.

    Reference: :meth:`wbc.limits.TorqueLimit.band` with ``np.minimum(np.maximum(tau, low), high)``.
    Computed by :func:`clip_to_band_in_place` on a copy.
    """
    out = tau.copy()
    clip_to_band_in_place(out, tau_max, previous, rate, dt, banded)
    return out


@njit(cache=True)
def clip_to_band_in_place(
    tau: np.ndarray, tau_max: np.ndarray, previous: np.ndarray, rate: np.ndarray, dt: float, banded: bool
) -> None:  # pragma: no cover - compiled
    """:func:`clip_to_band` in place (``previous`` may be ``tau``: each joint's band is taken before it is clipped).

    NaN stays NaN, as through ``np.maximum`` and ``np.minimum``.
    """
    for i in range(tau.shape[0]):
        low, high = _band_at(i, tau_max, previous, rate, dt, banded)
        t = tau[i]
        if t < low:
            t = low
        if t > high:
            t = high
        tau[i] = t

"""The arm tasks' terms as compiled kernels (numba): OSC, impedance and joint-space torques.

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

from wbc.kernels.linalg import mv_into, spectral_into, sym_eig_into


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
        spectral_into(V, f, half)  # Lambda^(1/2)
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
            spectral_into(V, f, mhalf)  # Lambda^(-1/2)
            for i in range(k):
                for j in range(k):
                    acc = 0.0
                    for m in range(k):
                        acc += mhalf[i, m] * K[m] * mhalf[m, j]
                    Kt[i, j] = acc
            sym_eig_into(Kt, a, U, s)
            for i in range(k):
                s[i] = 2.0 * zeta * math.sqrt(max(s[i], 0.0))
            spectral_into(U, s, Kt)  # the inner square root, in Kt's place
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
    sym_eig_into(Li, a, V, w)
    for i in range(k):
        f[i] = 1.0 / w[i]
    spectral_into(V, f, Lam)
    return JMinv, Li, a, V, w, f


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

r"""The compiled step of the floating-base contact QP (:class:`wbc.contact_qp.ContactQPController`).

One call, :func:`contact_step`, takes what Pinocchio computed (the mass
matrix, the bias, the frames' Jacobians, their time variation and poses, the
centre of mass with its Jacobian and drift) and the structure laid out by
:mod:`wbc.compiled_contact` (integer tables and one parameter array), and
does what :meth:`~wbc.contact_qp.ContactQPController.problem` and
:meth:`~wbc.contact_qp.ContactQPController.inequalities` do with numpy:

* the contacts' Jacobians and the right side of their motion constraints;
* the contact dynamics' solution set :math:`x = x_p + Z z` (the Householder
  QR of :math:`A_0^T`, LAPACK's convention, so :math:`Z` is numpy's to
  rounding; :math:`x_p` is the least-norm solution either way);
* every task's rows on :math:`z` and every level's objective (weighted
  tasks, the levels above with weight :math:`\rho`, the null-space
  regulariser);
* the inequality rows (torque limits, joint-position horizon, friction
  pyramids and wrench cones) on :math:`z`;
* the hierarchy's closed form (:mod:`wbc.kernels.hierarchy`) and the torque.

It returns :data:`CLOSED_FORM` when the closed form met every inequality,
:data:`SOLVE` when one would be violated (the workspace then holds every
level's objective and the inequalities for
:meth:`wbc.solve.HierarchicalQP.solve_assembled`), or :data:`REFERENCE` when
the step is not one the kernel decides (dependent contact rows, dynamics
without a solution, a non-finite input): the numpy path takes it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wbc.kernels.hierarchy import (
    RANK_RCOND,
    closed_form_with_ranks,
    needing_objectives,
    prefix_decomposition,
    smallest_eigenvalue_bound,
)
from wbc.kernels.linalg import add_symmetrized, cholesky_into, mmt, mtm
from wbc.kernels.projection import null_projector
from wbc.kernels.rotation import log3, log6

#: Codes of :func:`contact_step`. INVALID: ``q`` or ``v`` is not finite, or the base quaternion is not of unit
#: norm (to :data:`QUATERNION_TOLERANCE`): the controller's checks then name the problem.
CLOSED_FORM, SOLVE, REFERENCE, INVALID = 0, 1, 2, 3
#: Largest departure of the base quaternion's norm from 1 (as ``FloatingBaseRobot.base_rotation``).
QUATERNION_TOLERANCE = 1e-6

#: Task kinds (WHOLE_POSTURE: a posture whose rows cover the base too; MOMENTUM: the centroidal angular momentum).
COM, ORIENTATION, POSTURE, FRAME_POSITION, CONTACT_FORCE, WHOLE_POSTURE, MOMENTUM = 0, 1, 2, 3, 4, 5, 6
#: Parameters of each kind (POSTURE: 1 + 2 na + nq; WHOLE_POSTURE: 1 + 2 nv + nq).
COM_PARAMS, ORIENTATION_PARAMS, FRAME_PARAMS, FORCE_PARAMS, MOMENTUM_PARAMS = 23, 12, 10, 1, 7
#: Where the CoM task's integrator (integral xyz, last time or NaN) sits in its row.
COM_INTEGRATOR = 19
#: Contact parameters before the inequality rows: kp, kd, offset, anchor position, anchor rotation.
CONTACT_FIXED = 17

#: Columns of ``sizes``.
S_NV, S_NA, S_NF, S_NX, S_NZ, S_ROWS, S_GLOBAL, S_HORIZON, S_NQ = 0, 1, 2, 3, 4, 5, 6, 7, 8
#: Columns of ``mode``.
M_RELAXED, M_ROWS_USED, M_TORQUE_OK = 0, 1, 2
#: Largest torque-limit overshoot accepted (as :data:`wbc.contact_qp.TORQUE_TOLERANCE`).
TORQUE_TOLERANCE = 1e-6

_BIG = 1e10
#: Singular values below this share of the largest count as zero in a level's null space (as the numpy path).
NULL_RCOND = 1e-10
#: Largest relative residual of the contact dynamics (as :data:`wbc.contact_qp.DYNAMICS_TOLERANCE`).
DYNAMICS_TOLERANCE = 1e-6


@njit(cache=True)
def householder(A: np.ndarray, tau: np.ndarray) -> None:  # pragma: no cover - compiled
    r"""The Householder QR of ``A`` (``(m, n)``, ``m >= n``) in place, LAPACK's convention (``dgeqr2``).

    Leaves :math:`R` on and above the diagonal, the reflectors' vectors
    below it (their first entry 1 implied) and their factors in ``tau``: the
    same reflectors as LAPACK's, so :math:`Q` (:func:`apply_q`) is numpy's
    ``qr(A, mode="complete")`` to rounding. Each reflector is applied a row at
    a time (:math:`w^T = v^T B`, then :math:`B \mathrel{-}= \tau v w^T`), so the
    inner loops run along memory without a reduction.
    """
    m, n = A.shape
    w = np.empty(n)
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
def apply_q(A: np.ndarray, tau: np.ndarray, B: np.ndarray) -> None:  # pragma: no cover - compiled
    r""":math:`B \leftarrow Q B` with :math:`Q = H_0 H_1 \cdots H_{n-1}` the reflectors :func:`householder` left in ``A``."""
    m, n = A.shape
    k_cols = B.shape[1]
    w = np.empty(k_cols)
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


@njit(cache=True)
def _rows_on_z(Ax: np.ndarray, bx: np.ndarray, c0: int, c1: int, Z: np.ndarray, xp: np.ndarray, Az: np.ndarray,
               bz: np.ndarray, r0: int) -> None:  # pragma: no cover - compiled
    """Rows ``Ax`` (nonzero on columns ``c0:c1`` of x) as rows ``r0:`` of ``Az z = bz``."""
    nz = Z.shape[1]
    for r in range(Ax.shape[0]):
        acc_b = bx[r]
        for j in range(nz):
            Az[r0 + r, j] = 0.0
        for k in range(c0, c1):
            a = Ax[r, k]
            if a == 0.0:
                continue
            acc_b -= a * xp[k]
            for j in range(nz):
                Az[r0 + r, j] += a * Z[k, j]
        bz[r0 + r] = acc_b


@njit(cache=True)
def _unit_rows_on_z(c0: int, count: int, bx: np.ndarray, Z: np.ndarray, xp: np.ndarray, Az: np.ndarray,
                    bz: np.ndarray, r0: int) -> None:  # pragma: no cover - compiled
    """Rows selecting ``x[c0 : c0 + count]`` (targets ``bx``) as rows ``r0:`` on z."""
    nz = Z.shape[1]
    for r in range(count):
        for j in range(nz):
            Az[r0 + r, j] = Z[c0 + r, j]
        bz[r0 + r] = bx[r] - xp[c0 + r]


@njit(cache=True)
def level_null_projector(A: np.ndarray) -> np.ndarray:  # pragma: no cover - compiled
    r""":func:`wbc.kernels.projection.null_projector` of ``A`` at :data:`NULL_RCOND`, without an eigen-decomposition when it can.

    The projector keeps the eigenvectors of :math:`A^TA` whose eigenvalue is
    at most :math:`10^{-14}` of the largest. When a Cholesky bound proves every
    eigenvalue of the smaller Gram matrix well above that (with a margin of
    100), the answer is known without the eigenvalues: :math:`0` when
    :math:`A^TA` is that one (full column rank), else
    :math:`I - A^T(AA^T)^{-1}A` (full row rank). Otherwise the eigenvalues decide.
    """
    k, n = A.shape
    if k >= n:
        G = mtm(A, A)
        trace = 0.0
        for i in range(n):
            trace += G[i, i]
        if smallest_eigenvalue_bound(G) > 1e-12 * trace:
            return np.zeros((n, n))
        return null_projector(A, NULL_RCOND)
    G = mmt(A, A)
    trace = 0.0
    for i in range(k):
        trace += G[i, i]
    L = np.empty((k, k))
    if not (cholesky_into(G, L) and smallest_eigenvalue_bound(G) > 1e-12 * trace):
        return null_projector(A, NULL_RCOND)
    Y = np.empty((k, n))  # L^-1 A
    for i in range(k):
        for j in range(n):
            acc = A[i, j]
            for s in range(i):
                acc -= L[i, s] * Y[s, j]
            Y[i, j] = acc / L[i, i]
    P = np.zeros((n, n))
    for i in range(n):
        P[i, i] = 1.0
    for s in range(k):
        for i in range(n):
            a = Y[s, i]
            for j in range(n):
                P[i, j] -= a * Y[s, j]
    return P


@njit(cache=True)
def level_objective(tasks_i: np.ndarray, params: np.ndarray, k: int, r0: int, r1: int, Az: np.ndarray,
                    bz: np.ndarray, H: np.ndarray, c: np.ndarray, regularization: float) -> None:  # pragma: no cover
    r"""Level ``k``'s objective on z (its rows are ``r0:r1`` of ``Az``), as :meth:`ContactQPController.problem`.

    :math:`H = \sum w A^TA + s E^TE + \epsilon s P`, :math:`c = -\sum w A^Tb - s E^Td`. The rows'
    Gram matrix :math:`G` (every row down to this level's) comes in the same pass; when it proves
    the rows of full column rank (:func:`level_null_projector`'s test) :math:`P = 0` without more.
    """
    nz = Az.shape[1]
    G = np.zeros((nz, nz))
    for i in range(nz):
        c[i] = 0.0
        for j in range(nz):
            H[i, j] = 0.0
    for t in range(tasks_i.shape[0]):
        if tasks_i[t, 1] != k:
            continue
        w = params[tasks_i[t, 5]]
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
        if smallest_eigenvalue_bound(G) > 1e-12 * gtrace:
            return  # full column rank: no null space, P = 0
        P = null_projector(np.ascontiguousarray(Az[:r1]), NULL_RCOND)
    else:
        P = level_null_projector(np.ascontiguousarray(Az[:r1]))
    add_symmetrized(H, regularization * scale, P)


@njit(cache=True)
def quaternion_matrix(x: float, y: float, z: float, w: float, R: np.ndarray) -> None:  # pragma: no cover
    """The rotation matrix of the unit quaternion ``(x, y, z, w)`` into ``R``."""
    R[0, 0] = 1.0 - 2.0 * (y * y + z * z)
    R[0, 1] = 2.0 * (x * y - z * w)
    R[0, 2] = 2.0 * (x * z + y * w)
    R[1, 0] = 2.0 * (x * y + z * w)
    R[1, 1] = 1.0 - 2.0 * (x * x + z * z)
    R[1, 2] = 2.0 * (y * z - x * w)
    R[2, 0] = 2.0 * (x * z - y * w)
    R[2, 1] = 2.0 * (y * z + x * w)
    R[2, 2] = 1.0 - 2.0 * (x * x + y * y)


@njit(cache=True)
def frame_kinematics(frames: np.ndarray, masks: np.ndarray, Jw: np.ndarray, dJw: np.ndarray,
                     v: np.ndarray) -> None:  # pragma: no cover - compiled
    r"""Each frame's world-aligned Jacobian at its origin and its classical drift, from the joints' world Jacobians.

    Pinocchio's ``data.J`` holds the joints' motion in the world at its
    origin; on the frame's supporting joints (``masks``) the frame's origin
    :math:`p` moves with :math:`J_{lin} - [p]_\times J_{ang}`. With
    :math:`\omega = J_{ang}\nu`, :math:`\alpha = \dot J_{ang}\nu` and
    :math:`\dot p` the origin's velocity, its classical acceleration at zero
    :math:`\ddot q` is :math:`\dot J_{lin}\nu + \alpha\times p + \omega\times\dot p`
    (reference: ``getFrameJacobian`` and ``getFrameClassicalAcceleration``, world-aligned).
    """
    nv = v.shape[0]
    for s in range(masks.shape[0]):
        fr = frames[s]
        J6 = fr[: 6 * nv].reshape(6, nv)
        drift = fr[6 * nv : 6 * nv + 6]
        pose = fr[12 * nv :].reshape(4, 4)
        p0, p1, p2 = pose[0, 3], pose[1, 3], pose[2, 3]
        w0 = w1 = w2 = 0.0
        v0 = v1 = v2 = 0.0
        a0 = a1 = a2 = 0.0
        l0 = l1 = l2 = 0.0
        for j in range(nv):
            if masks[s, j] == 0:
                for i in range(6):
                    J6[i, j] = 0.0
                continue
            x0, x1, x2 = Jw[3, j], Jw[4, j], Jw[5, j]
            J6[3, j], J6[4, j], J6[5, j] = x0, x1, x2
            # J_lin - p x J_ang
            c0 = Jw[0, j] - (p1 * x2 - p2 * x1)
            c1 = Jw[1, j] - (p2 * x0 - p0 * x2)
            c2 = Jw[2, j] - (p0 * x1 - p1 * x0)
            J6[0, j], J6[1, j], J6[2, j] = c0, c1, c2
            vj = v[j]
            w0 += x0 * vj
            w1 += x1 * vj
            w2 += x2 * vj
            v0 += c0 * vj
            v1 += c1 * vj
            v2 += c2 * vj
            a0 += dJw[3, j] * vj
            a1 += dJw[4, j] * vj
            a2 += dJw[5, j] * vj
            l0 += dJw[0, j] * vj
            l1 += dJw[1, j] * vj
            l2 += dJw[2, j] * vj
        drift[0] = l0 + (a1 * p2 - a2 * p1) + (w1 * v2 - w2 * v1)
        drift[1] = l1 + (a2 * p0 - a0 * p2) + (w2 * v0 - w0 * v2)
        drift[2] = l2 + (a0 * p1 - a1 * p0) + (w0 * v1 - w1 * v0)
        drift[3], drift[4], drift[5] = a0, a1, a2


@njit(cache=True)
def contact_step(
    tasks_i: np.ndarray, levels_i: np.ndarray, contacts_i: np.ndarray, sizes: np.ndarray, mode: np.ndarray,
    params: np.ndarray, q: np.ndarray, v: np.ndarray, M_raw: np.ndarray, h: np.ndarray, Jw: np.ndarray,
    dJw: np.ndarray, masks: np.ndarray, frames: np.ndarray, com: np.ndarray, Jcom: np.ndarray, Ag: np.ndarray,
    dAg: np.ndarray, t: float, regularization: float,
    xp: np.ndarray, Z: np.ndarray, Az: np.ndarray, bz: np.ndarray, Hs: np.ndarray, cs: np.ndarray,
    Cz: np.ndarray, lower: np.ndarray, upper: np.ndarray, bounds: np.ndarray, x: np.ndarray, tau: np.ndarray,
    Jc: np.ndarray,
) -> int:  # pragma: no cover - compiled
    """One step of the contact QP (module docstring): :data:`CLOSED_FORM`, :data:`SOLVE`, :data:`REFERENCE` or :data:`INVALID`.

    Args:
        tasks_i: Per task ``(kind, level, frame slot, first row, rows, parameter offset)``.
        levels_i: Per level ``(first row, end row)`` in ``Az``.
        contacts_i: Per active contact ``(size, frame slot, column in x, parameter offset, first inequality row
            among the contact rows, rows)``.
        sizes: :data:`S_NV` ...; mode: :data:`M_RELAXED` (in), :data:`M_ROWS_USED` (out: inequality rows written).
        params: Every task's and contact's numbers, then (at ``sizes[S_GLOBAL]``) the torque limits, the joint
            ranges and the horizon. The CoM task's integrator is updated in place.
        q, v: Pinocchio's state. M_raw: ``crba``'s upper triangle. h: the bias.
        Jw, dJw: Pinocchio's joint Jacobians in the world (``data.J``, ``data.dJ``).
        masks: Per frame slot, 1 on the columns of the joints that move the frame.
        frames: Per frame slot: its pose (4 x 4, last 16 floats, in); its world-aligned Jacobian (6 x nv,
            first) and drift (6, next), written here.
        com: Rows: the centre of mass (in), its velocity and its drift (written here). Jcom: its Jacobian.
        Ag, dAg: Pinocchio's centroidal momentum matrix and its time variation (``data.Ag``, ``data.dAg`` of the
            same ``computeAllTerms``; only their product dA_g v is used, which equals
            ``computeCentroidalMapTimeVariation``'s to rounding).
        xp, Z, Az, bz, Hs, cs, Cz, lower, upper, bounds, x, tau, Jc: Outputs (the workspace).
    """
    nv, na, nf, nx, nz = sizes[S_NV], sizes[S_NA], sizes[S_NF], sizes[S_NX], sizes[S_NZ]
    relaxed = mode[M_RELAXED] != 0
    g = sizes[S_GLOBAL]
    for i in range(q.shape[0]):
        if not math.isfinite(q[i]):
            return INVALID
    for i in range(nv):
        if not math.isfinite(v[i]):
            return INVALID
    if not abs(math.sqrt(q[3] * q[3] + q[4] * q[4] + q[5] * q[5] + q[6] * q[6]) - 1.0) < QUATERNION_TOLERANCE:
        return INVALID
    for i in range(nv):
        if not math.isfinite(h[i]):
            return REFERENCE
    M = np.empty((nv, nv))
    for i in range(nv):
        for j in range(i, nv):
            M[i, j] = M_raw[i, j]
            M[j, i] = M_raw[i, j]
    frame_kinematics(frames, masks, Jw, dJw, v)
    # The centre of mass: its velocity J_com v, its drift from the base's Newton rows, R h_lin / m + g.
    Rb = np.empty((3, 3))
    quaternion_matrix(q[3], q[4], q[5], q[6], Rb)
    mass = params[g + 3 * na + 1]
    for i in range(3):
        acc = 0.0
        for j in range(nv):
            acc += Jcom[i, j] * v[j]
        com[1, i] = acc
        com[2, i] = (Rb[i, 0] * h[0] + Rb[i, 1] * h[1] + Rb[i, 2] * h[2]) / mass + params[g + 3 * na + 2 + i]
    # The contacts' rows.
    rhs = np.empty(nf)
    r = np.empty(3)
    w = np.empty(3)
    al = np.empty(3)
    ac = np.empty(3)
    err = np.empty(3)
    Rerr = np.empty((3, 3))
    for k in range(contacts_i.shape[0]):
        size, slot, col, p = contacts_i[k, 0], contacts_i[k, 1], contacts_i[k, 2], contacts_i[k, 3]
        f0 = col - nv
        fr = frames[slot]
        J6 = fr[: 6 * nv].reshape(6, nv)
        fdrift = fr[6 * nv : 6 * nv + 6]
        pose = fr[12 * nv :].reshape(4, 4)
        kp, kd = params[p], params[p + 1]
        for i in range(3):
            r[i] = pose[i, 0] * params[p + 2] + pose[i, 1] * params[p + 3] + pose[i, 2] * params[p + 4]
        for i in range(3):
            w[i] = 0.0
        for j in range(nv):
            vj = v[j]
            for i in range(3):
                w[i] += J6[3 + i, j] * vj
        for i in range(3):
            ac[i] = fdrift[i]
            al[i] = fdrift[3 + i]
        for j in range(nv):
            # J[:3] - skew(r) J[3:]
            Jc[f0, j] = J6[0, j] - (-r[2] * J6[4, j] + r[1] * J6[5, j])
            Jc[f0 + 1, j] = J6[1, j] - (r[2] * J6[3, j] - r[0] * J6[5, j])
            Jc[f0 + 2, j] = J6[2, j] - (-r[1] * J6[3, j] + r[0] * J6[4, j])
        wr0 = w[1] * r[2] - w[2] * r[1]
        wr1 = w[2] * r[0] - w[0] * r[2]
        wr2 = w[0] * r[1] - w[1] * r[0]
        drift0 = ac[0] + (al[1] * r[2] - al[2] * r[1]) + (w[1] * wr2 - w[2] * wr1)
        drift1 = ac[1] + (al[2] * r[0] - al[0] * r[2]) + (w[2] * wr0 - w[0] * wr2)
        drift2 = ac[2] + (al[0] * r[1] - al[1] * r[0]) + (w[0] * wr1 - w[1] * wr0)
        drift = (drift0, drift1, drift2)
        for i in range(3):
            Jv = 0.0
            for j in range(nv):
                Jv += Jc[f0 + i, j] * v[j]
            position = pose[i, 3] + r[i]
            rhs[f0 + i] = -drift[i] - kp * (position - params[p + 5 + i]) - kd * Jv
        if size == 6:
            for i in range(3):
                for j in range(3):
                    acc = 0.0
                    for s in range(3):
                        acc += pose[i, s] * params[p + 8 + 3 * j + s]  # R @ anchor_R.T
                    Rerr[i, j] = acc
            log3(Rerr, err)
            for i in range(3):
                Jv = 0.0
                for j in range(nv):
                    Jc[f0 + 3 + i, j] = J6[3 + i, j]
                    Jv += J6[3 + i, j] * v[j]
                rhs[f0 + 3 + i] = -al[i] - kp * err[i] - kd * Jv
    # The contact dynamics, A0 x = b0, and their solution set from the QR of A0^T.
    m0 = 6 + nf
    A0 = np.zeros((m0, nx))
    b0 = np.empty(m0)
    for i in range(6):
        for j in range(nv):
            A0[i, j] = M[i, j]
        for f in range(nf):
            A0[i, nv + f] = -Jc[f, i]
        b0[i] = -h[i]
    for f in range(nf):
        for j in range(nv):
            A0[6 + f, j] = Jc[f, j]
        b0[6 + f] = rhs[f]
    R = np.ascontiguousarray(A0.T)  # A0^T = Q R: R on the diagonal and above, the reflectors below
    reflectors = np.empty(m0)
    householder(R, reflectors)
    dmin, dmax = math.inf, 0.0
    for i in range(m0):
        a = abs(R[i, i])
        dmin = min(dmin, a)
        dmax = max(dmax, a)
    if not dmin > 1e-8 * dmax:
        return REFERENCE  # dependent contact rows: the numpy path's SVD decides
    y = np.empty(m0)
    for i in range(m0):  # R^T y = b0
        acc = b0[i]
        for k in range(i):
            acc -= R[k, i] * y[k]
        y[i] = acc / R[i, i]
    # x_p = Q (y, 0) (the least-norm solution) and Z = Q (0, I), the null space's orthonormal basis.
    Y = np.zeros((nx, 1))
    for i in range(m0):
        Y[i, 0] = y[i]
    apply_q(R, reflectors, Y)
    for i in range(nx):
        xp[i] = Y[i, 0]
        for j in range(nz):
            Z[i, j] = 1.0 if i == m0 + j else 0.0
    apply_q(R, reflectors, Z)
    for i in range(m0):
        acc = 0.0
        for j in range(nx):
            acc += A0[i, j] * xp[j]
        if not abs(acc - b0[i]) / (1.0 + abs(b0[i])) <= DYNAMICS_TOLERANCE:
            return REFERENCE  # no solution: the numpy path reports it
    # Every task's rows on z.
    Ax = np.zeros((3, nx))
    bx = np.empty(max(nv, nf, 3))
    e3 = np.empty(3)
    Rd = np.empty((3, 3))  # the whole posture's target rotation, the base's relative pose and its log
    Rrel = np.empty((3, 3))
    prel = np.empty(3)
    error6 = np.empty(6)
    for ti in range(tasks_i.shape[0]):
        kind, slot, row, dim, p = tasks_i[ti, 0], tasks_i[ti, 2], tasks_i[ti, 3], tasks_i[ti, 4], tasks_i[ti, 5]
        if kind == COM:
            mass, ki, limit = params[p + 16], params[p + 17], params[p + 18]
            ig = p + COM_INTEGRATOR
            if ki > 0.0:
                last = params[ig + 3]
                if not math.isnan(last) and t > last:
                    for i in range(3):
                        e = params[p + 7 + i] - com[0, i]
                        params[ig + i] = min(max(params[ig + i] + ki * e * (t - last), -limit), limit)
                elif math.isnan(last) or t < last:
                    for i in range(3):
                        params[ig + i] = 0.0
                params[ig + 3] = t
            for i in range(3):
                e = params[p + 7 + i] - com[0, i]
                force = params[p + 1 + i] * e + params[p + 4 + i] * (params[p + 10 + i] - com[1, i]) + params[ig + i]
                bx[i] = params[p + 13 + i] + force / mass - com[2, i]
                for j in range(nv):
                    Ax[i, j] = Jcom[i, j]
            _rows_on_z(Ax, bx[:3], 0, nv, Z, xp, Az, bz, row)
        elif kind in (ORIENTATION, FRAME_POSITION):
            fr = frames[slot]
            J6 = fr[: 6 * nv].reshape(6, nv)
            pose = fr[12 * nv :].reshape(4, 4)
            o = 3 if kind == ORIENTATION else 0
            for i in range(3):
                Jv = 0.0
                dv = fr[6 * nv + o + i]
                for j in range(nv):
                    Ax[i, j] = J6[o + i, j]
                    Jv += J6[o + i, j] * v[j]
                if kind == FRAME_POSITION:
                    bx[i] = (params[p + 1 + i] * (params[p + 7 + i] - pose[i, 3]) - params[p + 4 + i] * Jv - dv)
                else:
                    bx[i] = -params[p + 2] * Jv - dv
            if kind == ORIENTATION:
                for i in range(3):
                    for j in range(3):
                        acc = 0.0
                        for s in range(3):
                            acc += params[p + 3 + 3 * i + s] * pose[j, s]  # R_d @ R.T
                        Rerr[i, j] = acc
                log3(Rerr, e3)
                for i in range(3):
                    bx[i] += params[p + 1] * e3[i]
            _rows_on_z(Ax, bx[:3], 0, nv, Z, xp, Az, bz, row)
        elif kind == POSTURE:
            for i in range(dim):  # revolute joints: the difference of the coordinates
                error = params[p + 1 + 2 * dim + 7 + i] - q[7 + i]
                bx[i] = params[p + 1 + i] * error - params[p + 1 + dim + i] * v[6 + i]
            _unit_rows_on_z(6, dim, bx, Z, xp, Az, bz, row)
        elif kind == WHOLE_POSTURE:
            # The base: Pinocchio's difference on SE(3), log6(M_q^-1 M_d) (linear part first, in the base's
            # frame); the joints (revolute): the difference of the coordinates.
            target = p + 1 + 2 * dim
            quaternion_matrix(params[target + 3], params[target + 4], params[target + 5], params[target + 6], Rd)
            for i in range(3):
                acc = 0.0
                for s in range(3):
                    acc += Rb[s, i] * (params[target + s] - q[s])
                prel[i] = acc
                for j in range(3):
                    acc = 0.0
                    for s in range(3):
                        acc += Rb[s, i] * Rd[s, j]  # R_q^T R_d (Rb: the base's rotation, from q)
                    Rrel[i, j] = acc
            log6(Rrel, prel, error6)
            for i in range(dim):
                error = error6[i] if i < 6 else params[target + 1 + i] - q[1 + i]
                bx[i] = params[p + 1 + i] * error - params[p + 1 + dim + i] * v[i]
            _unit_rows_on_z(0, dim, bx, Z, xp, Az, bz, row)
        elif kind == MOMENTUM:
            # The rate of the angular momentum L = A_g[3:] v toward D (L_d - L): A_g[3:] qdd = D (L_d - L) - dA_g[3:] v.
            for i in range(3):
                L = 0.0
                drift = 0.0
                for j in range(nv):
                    Ax[i, j] = Ag[3 + i, j]
                    L += Ag[3 + i, j] * v[j]
                    drift += dAg[3 + i, j] * v[j]
                bx[i] = params[p + 1 + i] * (params[p + 4 + i] - L) - drift
            _rows_on_z(Ax, bx[:3], 0, nv, Z, xp, Az, bz, row)
        else:  # CONTACT_FORCE, reference zero
            for i in range(dim):
                bx[i] = 0.0
            _unit_rows_on_z(nv, dim, bx, Z, xp, Az, bz, row)
    for s in range(nz):
        bounds[s] = _BIG
    lb = -bounds
    mode[M_TORQUE_OK] = 0
    # The hierarchy's closed form on z. When only the last level runs a KKT system (the levels above keep
    # full row rank), its point is checked against the inequalities on x, without mapping them to z first.
    full, w0, U0 = prefix_decomposition(Az, levels_i, RANK_RCOND)
    need = needing_objectives(full)
    n_levels = levels_i.shape[0]
    only_last = True
    for k in range(n_levels - 1):
        if need[k]:
            only_last = False
    for k in range(n_levels):
        if need[k]:
            level_objective(tasks_i, params, k, levels_i[k, 0], levels_i[k, 1], Az, bz, Hs[k], cs[k], regularization)
    mapped = False
    if only_last:
        no_rows = np.zeros((0, nz))
        no_bounds = np.zeros(0)
        z, ok = closed_form_with_ranks(Hs, cs, Az, bz, levels_i, no_rows, no_bounds, no_bounds, lb, bounds,
                                       RANK_RCOND, full, w0, U0)
        if ok:
            solution(xp, Z, z, x)
            ok = within_on_x(M, h, Jc, q, v, params, contacts_i, sizes, relaxed, x)
    else:
        m = inequalities_on_z(M, h, Jc, q, v, params, contacts_i, sizes, relaxed, xp, Z, Cz, lower, upper)
        mapped = True
        z, ok = closed_form_with_ranks(Hs, cs, Az, bz, levels_i, Cz[:m], lower[:m], upper[:m], lb, bounds,
                                       RANK_RCOND, full, w0, U0)
        if ok:
            solution(xp, Z, z, x)
    if ok:
        torque(M, h, Jc, x, nv, na, nf, tau)
        if torque_within(tau, params[g : g + na], TORQUE_TOLERANCE):
            mode[M_TORQUE_OK] = 1
            for i in range(na):  # clipped to the limits, as the controller clips every torque
                tau[i] = min(max(tau[i], -params[g + i]), params[g + i])
        mode[M_ROWS_USED] = inequality_rows(contacts_i, sizes, relaxed)
        return CLOSED_FORM
    if not mapped:
        inequalities_on_z(M, h, Jc, q, v, params, contacts_i, sizes, relaxed, xp, Z, Cz, lower, upper)
    mode[M_ROWS_USED] = inequality_rows(contacts_i, sizes, relaxed)
    for k in range(n_levels):
        if not need[k]:
            level_objective(tasks_i, params, k, levels_i[k, 0], levels_i[k, 1], Az, bz, Hs[k], cs[k], regularization)
    return SOLVE


@njit(cache=True)
def solution(xp: np.ndarray, Z: np.ndarray, z: np.ndarray, x: np.ndarray) -> None:  # pragma: no cover - compiled
    """``x = xp + Z z``."""
    for i in range(xp.shape[0]):
        acc = xp[i]
        for s in range(z.shape[0]):
            acc += Z[i, s] * z[s]
        x[i] = acc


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
                      Z: np.ndarray, Cz: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> int:  # pragma: no cover
    r"""The inequalities on x (:meth:`ContactQPController.inequalities`) on z: ``lower - C x_p <= C Z z <= upper - C x_p``.

    Returns the number of rows written.
    """
    nv, na, nf, nx, nz = sizes[S_NV], sizes[S_NA], sizes[S_NF], sizes[S_NX], sizes[S_NZ]
    g = sizes[S_GLOBAL]
    Crow = np.zeros(nx)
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
        tmax = params[g + i]
        lower[m] = -tmax - h[6 + i] - acc
        upper[m] = tmax - h[6 + i] - acc
        m += 1
    T = params[g + 3 * na]
    if sizes[S_HORIZON] != 0 and not relaxed:
        for i in range(na):
            for s in range(nz):
                Cz[m, s] = Z[6 + i, s]
            qa, va = q[7 + i], v[6 + i]
            lower[m] = 2.0 * (params[g + na + i] - qa - va * T) / (T * T) - xp[6 + i]
            upper[m] = 2.0 * (params[g + 2 * na + i] - qa - va * T) / (T * T) - xp[6 + i]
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
            upper[m] = _BIG - acc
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
        tmax = params[g + i]
        if not -tmax - h[6 + i] <= acc <= tmax - h[6 + i]:
            return False
    T = params[g + 3 * na]
    if sizes[S_HORIZON] != 0 and not relaxed:
        for i in range(na):
            qa, va = q[7 + i], v[6 + i]
            lo = 2.0 * (params[g + na + i] - qa - va * T) / (T * T)
            up = 2.0 * (params[g + 2 * na + i] - qa - va * T) / (T * T)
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
            if not lo <= acc <= _BIG:
                return False
    return True


@njit(cache=True)
def torque(M: np.ndarray, h: np.ndarray, Jc: np.ndarray, x: np.ndarray, nv: int, na: int, nf: int,
           tau: np.ndarray) -> None:  # pragma: no cover - compiled
    r""":math:`\tau = M_a \ddot q + h_a - J_a^\top f` into ``tau``."""
    for i in range(na):
        acc = h[6 + i]
        for j in range(nv):
            acc += M[6 + i, j] * x[j]
        for f in range(nf):
            acc -= Jc[f, 6 + i] * x[nv + f]
        tau[i] = acc


@njit(cache=True)
def torque_within(tau: np.ndarray, tau_max: np.ndarray, tolerance: float) -> bool:  # pragma: no cover - compiled
    """Whether every torque is finite and within its limit (up to ``tolerance`` of it)."""
    for i in range(tau.shape[0]):
        if not abs(tau[i]) <= tau_max[i] * (1.0 + tolerance):  # NaN fails
            return False
    return True


@njit(cache=True)
def solution_torque(M_raw: np.ndarray, h: np.ndarray, Jc: np.ndarray, xp: np.ndarray, Z: np.ndarray, z: np.ndarray,
                    sizes: np.ndarray, x: np.ndarray, tau: np.ndarray) -> None:  # pragma: no cover - compiled
    """``x = xp + Z z`` and its torque, after a solver's ``z`` (``M_raw``: ``crba``'s upper triangle)."""
    nv, na, nf, nx = sizes[S_NV], sizes[S_NA], sizes[S_NF], sizes[S_NX]
    M = np.empty((nv, nv))
    for i in range(nv):
        for j in range(i, nv):
            M[i, j] = M_raw[i, j]
            M[j, i] = M_raw[i, j]
    for i in range(nx):
        acc = xp[i]
        for s in range(z.shape[0]):
            acc += Z[i, s] * z[s]
        x[i] = acc
    torque(M, h, Jc, x, nv, na, nf, tau)

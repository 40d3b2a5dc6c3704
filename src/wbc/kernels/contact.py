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

from wbc.kernels.contact_layout import (BIG, CLOSED_FORM, DYNAMICS_TOLERANCE, INVALID, M_RELAXED, M_ROWS_USED,
    M_TORQUE_OK, QUATERNION_TOLERANCE, REFERENCE, S_GLOBAL, S_NA, S_NF, S_NV, S_NX, S_NZ, S_ROWS, SOLVE,
    TORQUE_TOLERANCE)
from wbc.kernels.contact_rows import inequalities_on_z, inequality_rows, level_objective, within_on_x
from wbc.kernels.contact_workspace import (F_A0, F_AX, F_AZ, F_B0, F_BOUND, F_BOUNDS, F_BX, F_BZ, F_CLOSED, F_COM,
    F_CROW, F_CS, F_CZ, F_E3, F_ERROR6, F_FRAMES, F_G, F_HS, F_JC, F_L, F_LB, F_LOWER, F_M, F_MASKS, F_P, F_PARAMS,
    F_PREFIX, F_PREL, F_QR, F_RB, F_RD, F_REFLECT, F_REFLECTORS, F_RERR, F_RHS, F_RREL, F_TAU, F_UPPER, F_VECTORS,
    F_X, F_XP, F_Y, F_Y0, F_YL, F_Z, F_ZSOL, P_FRAMES, P_INEQ, P_LEVELS, at, pinocchio_buffers, plan_tables, viewed)
from wbc.kernels.frames import frame_kinematics
from wbc.kernels.hierarchy import RANK_RCOND, closed_form_into, needing_objectives_into, prefix_decomposition_into
from wbc.kernels.memory import floats
from wbc.kernels.qr import apply_q, householder
from wbc.kernels.rotation import log3, log6, quaternion_matrix
from wbc.spec import (COM, COM_ACCELERATION, COM_DAMPING, COM_INTEGRAL, COM_INTEGRAL_LIMIT, COM_INTEGRATOR, COM_MASS,
    COM_STIFFNESS, COM_TARGET, COM_VELOCITY, CONTACT_ANCHOR, CONTACT_ANCHOR_ROTATION, CONTACT_KD, CONTACT_KP,
    CONTACT_OFFSET, FRAME_ACCELERATION, FRAME_DAMPING, FRAME_OFFSET, FRAME_ON, FRAME_POSITION, FRAME_STIFFNESS,
    FRAME_TARGET, FRAME_VELOCITY, MOMENTUM, MOMENTUM_DAMPING, MOMENTUM_TARGET, ORIENTATION, ORIENTATION_DAMPING,
    ORIENTATION_ON, ORIENTATION_STIFFNESS, ORIENTATION_TARGET, POSTURE, POSTURE_GAINS, ROBOT_GRAVITY, ROBOT_MASS, ROBOT_TAU_MAX,
    WHOLE_POSTURE)


@njit(cache=True)
def _rows_on_z(Ax: np.ndarray, bx: np.ndarray, c0: int, c1: int, Z: np.ndarray, xp: np.ndarray, Az: np.ndarray,
               bz: np.ndarray, r0: int) -> None:  # pragma: no cover - compiled
    """Rows ``Ax`` (nonzero on columns ``c0:c1`` of x) as rows ``r0:`` of ``Az z = bz``.

    A row the contacts fix (a stance sole's orientation: under ``RANK_RCOND`` of its norm on x left on z)
    is made exactly zero, so the hierarchy leaves it out (:func:`~wbc.kernels.hierarchy.zero_row`)
    rather than finding its level rank-deficient.
    """
    nz = Z.shape[1]
    for r in range(Ax.shape[0]):
        acc_b = bx[r]
        for j in range(nz):
            Az[r0 + r, j] = 0.0
        on_x = 0.0
        for k in range(c0, c1):
            a = Ax[r, k]
            if a == 0.0:
                continue
            on_x += a * a
            acc_b -= a * xp[k]
            for j in range(nz):
                Az[r0 + r, j] += a * Z[k, j]
        bz[r0 + r] = acc_b
        _drop_if_fixed(Az, bz, r0 + r, on_x)


@njit(cache=True)
def _drop_if_fixed(Az: np.ndarray, bz: np.ndarray, row: int, on_x: float) -> None:  # pragma: no cover - compiled
    """Zero row ``row`` of ``Az z = bz`` if its squared norm is under ``RANK_RCOND²`` of ``on_x``, its squared norm on x.

    No z moves such a row: its residual is a constant of the level's objective, and as an equality of the
    levels below it would be ``0 = b``. Zeroed, it asks nothing.
    """
    on_z = 0.0
    for j in range(Az.shape[1]):
        on_z += Az[row, j] * Az[row, j]
    if on_z <= RANK_RCOND * RANK_RCOND * on_x:
        for j in range(Az.shape[1]):
            Az[row, j] = 0.0
        bz[row] = 0.0


@njit(cache=True)
def _zero_rows(Ax: np.ndarray, bx: np.ndarray, nv: int, Z: np.ndarray, xp: np.ndarray, Az: np.ndarray, bz: np.ndarray,
               r0: int) -> None:  # pragma: no cover - compiled
    """Three zero rows (a task that is off: an idle swing foot or sole) as rows ``r0:`` on z."""
    for i in range(3):
        bx[i] = 0.0
        for j in range(nv):
            Ax[i, j] = 0.0
    _rows_on_z(Ax, bx[:3], 0, nv, Z, xp, Az, bz, r0)


@njit(cache=True)
def _unit_rows_on_z(c0: int, count: int, bx: np.ndarray, Z: np.ndarray, xp: np.ndarray, Az: np.ndarray,
                    bz: np.ndarray, r0: int) -> None:  # pragma: no cover - compiled
    """Rows selecting ``x[c0 : c0 + count]`` (targets ``bx``) as rows ``r0:`` on z."""
    nz = Z.shape[1]
    for r in range(count):
        for j in range(nz):
            Az[r0 + r, j] = Z[c0 + r, j]
        bz[r0 + r] = bx[r] - xp[c0 + r]
        _drop_if_fixed(Az, bz, r0 + r, 1.0)


@njit(cache=True)
def contact_step(plan: np.ndarray, store: np.ndarray, q: np.ndarray, v: np.ndarray, t: float,
                 regularization: float) -> int:  # pragma: no cover - compiled
    """One step of the contact QP (module docstring): :data:`CLOSED_FORM`, :data:`SOLVE`, :data:`REFERENCE` or :data:`INVALID`.

    Args:
        plan: The sizes (``S_*``), the tables, the addresses of Pinocchio's buffers and the mode
            (:mod:`wbc.kernels.contact_workspace`). Its tables: per task ``(kind, level, frame slot, first row,
            rows, parameter offset)``; per level ``(first row, end row)`` in ``Az``; per active contact ``(size,
            frame slot, column in x, parameter offset, first inequality row among the contact rows, rows)``.
            The mode: :data:`M_RELAXED` (in), :data:`M_ROWS_USED` (out: inequality rows written), :data:`M_TORQUE_OK`.
        store: Every float region (:data:`~wbc.kernels.contact_workspace.FLOATS`): the parameters (every task's
            and contact's numbers, then at ``plan[S_GLOBAL]`` the robot's, :data:`~wbc.spec.ROBOT_HORIZON` ...;
            the CoM task's integrator is updated in place), the frames (per slot its pose, 4 x 4, last 16
            floats, in; its world-aligned Jacobian, 6 x nv, first, and drift, 6, next, written here), their
            supports, the centre of mass (rows: position, in; velocity and drift, written here), the outputs
            (``xp, Z, Az, bz, Hs, cs, Cz, lower, upper, bounds, lb, x, tau, Jc, M``) and the step's work.
        q, v: Pinocchio's state. Pinocchio's ``crba`` (its upper triangle), the bias, the joints' world Jacobians
            and their time variation, the centre of mass's Jacobian and the centroidal momentum matrix with its
            time variation (``data.Ag``, ``data.dAg`` of the same ``computeAllTerms``; only their product
            dA_g v is used, which equals ``computeCentroidalMapTimeVariation``'s to rounding) are read at
            their addresses.
        t: The step's time [s]. regularization: The null-space regulariser (:data:`wbc.solve.REGULARIZATION`).
    """
    plan, store = viewed(plan, store)
    q = floats(q.ctypes.data, q.shape)
    v = floats(v.ctypes.data, v.shape)
    sizes = plan
    tasks_i, levels_i, contacts_i, mode, full, need = plan_tables(plan)
    M_raw, h, Jw, dJw, Jcom, Ag, dAg = pinocchio_buffers(plan)
    nv, na, nf, nx, nz = sizes[S_NV], sizes[S_NA], sizes[S_NF], sizes[S_NX], sizes[S_NZ]
    rows, n_levels, n_frames, n_ineq = sizes[S_ROWS], plan[P_LEVELS], plan[P_FRAMES], plan[P_INEQ]
    params = at(plan, store, F_PARAMS)
    frames = at(plan, store, F_FRAMES).reshape((max(n_frames, 1), 12 * nv + 16))
    masks = at(plan, store, F_MASKS).reshape((n_frames, nv))
    com = at(plan, store, F_COM).reshape((3, 3))
    xp = at(plan, store, F_XP)
    Z = at(plan, store, F_Z).reshape((nx, nz))
    Az = at(plan, store, F_AZ).reshape((rows, nz))
    bz = at(plan, store, F_BZ)
    Hs = at(plan, store, F_HS).reshape((n_levels, nz, nz))
    cs = at(plan, store, F_CS).reshape((n_levels, nz))
    Cz = at(plan, store, F_CZ).reshape((n_ineq, nz))
    lower, upper = at(plan, store, F_LOWER), at(plan, store, F_UPPER)
    bounds, lb = at(plan, store, F_BOUNDS), at(plan, store, F_LB)
    x, tau = at(plan, store, F_X), at(plan, store, F_TAU)
    Jc = at(plan, store, F_JC).reshape((nf, nv))
    M = at(plan, store, F_M).reshape((nv, nv))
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
    symmetric(M_raw, M)
    frame_kinematics(Jw, dJw, masks, v, frames, False)
    # The centre of mass: its velocity J_com v, its drift from the base's Newton rows, R h_lin / m + g.
    Rb = at(plan, store, F_RB).reshape((3, 3))
    quaternion_matrix(q[3], q[4], q[5], q[6], Rb)
    mass = params[g + ROBOT_MASS]
    for i in range(3):
        acc = 0.0
        for j in range(nv):
            acc += Jcom[i, j] * v[j]
        com[1, i] = acc
        com[2, i] = (Rb[i, 0] * h[0] + Rb[i, 1] * h[1] + Rb[i, 2] * h[2]) / mass + params[g + ROBOT_GRAVITY + i]
    # The contacts' rows.
    rhs = at(plan, store, F_RHS)
    vectors = at(plan, store, F_VECTORS)
    r, w, al, ac, err = vectors[0:3], vectors[3:6], vectors[6:9], vectors[9:12], vectors[12:15]
    Rerr = at(plan, store, F_RERR).reshape((3, 3))
    for k in range(contacts_i.shape[0]):
        size, slot, col, p = contacts_i[k, 0], contacts_i[k, 1], contacts_i[k, 2], contacts_i[k, 3]
        f0 = col - nv
        fr = frames[slot]
        J6 = fr[: 6 * nv].reshape(6, nv)
        fdrift = fr[6 * nv : 6 * nv + 6]
        pose = fr[12 * nv :].reshape(4, 4)
        kp, kd = params[p + CONTACT_KP], params[p + CONTACT_KD]
        for i in range(3):
            o = p + CONTACT_OFFSET
            r[i] = pose[i, 0] * params[o] + pose[i, 1] * params[o + 1] + pose[i, 2] * params[o + 2]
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
            rhs[f0 + i] = -drift[i] - kp * (position - params[p + CONTACT_ANCHOR + i]) - kd * Jv
        if size == 6:
            for i in range(3):
                for j in range(3):
                    acc = 0.0
                    for s in range(3):
                        acc += pose[i, s] * params[p + CONTACT_ANCHOR_ROTATION + 3 * j + s]  # R @ anchor_R.T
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
    A0 = at(plan, store, F_A0).reshape((m0, nx))
    b0 = at(plan, store, F_B0)
    for i in range(6):
        for j in range(nv):
            A0[i, j] = M[i, j]
        for f in range(nf):
            A0[i, nv + f] = -Jc[f, i]
        b0[i] = -h[i]
    for f in range(nf):
        for j in range(nv):
            A0[6 + f, j] = Jc[f, j]
        for j in range(nv, nx):
            A0[6 + f, j] = 0.0
        b0[6 + f] = rhs[f]
    R = at(plan, store, F_QR).reshape((nx, m0))  # A0^T = Q R: R on the diagonal and above, the reflectors below
    for i in range(nx):
        for j in range(m0):
            R[i, j] = A0[j, i]
    reflectors = at(plan, store, F_REFLECTORS)
    reflect = at(plan, store, F_REFLECT)
    householder(R, reflectors, reflect)
    dmin, dmax = math.inf, 0.0
    for i in range(m0):
        a = abs(R[i, i])
        dmin = min(dmin, a)
        dmax = max(dmax, a)
    if not dmin > 1e-8 * dmax:
        return REFERENCE  # dependent contact rows: the numpy path's SVD decides
    y = at(plan, store, F_Y0)
    for i in range(m0):  # R^T y = b0
        acc = b0[i]
        for k in range(i):
            acc -= R[k, i] * y[k]
        y[i] = acc / R[i, i]
    # x_p = Q (y, 0) (the least-norm solution) and Z = Q (0, I), the null space's orthonormal basis.
    Y = at(plan, store, F_Y).reshape((nx, 1))
    for i in range(nx):
        Y[i, 0] = y[i] if i < m0 else 0.0
    apply_q(R, reflectors, Y, reflect)
    for i in range(nx):
        xp[i] = Y[i, 0]
        for j in range(nz):
            Z[i, j] = 1.0 if i == m0 + j else 0.0
    apply_q(R, reflectors, Z, reflect)
    for i in range(m0):
        acc = 0.0
        for j in range(nx):
            acc += A0[i, j] * xp[j]
        if not abs(acc - b0[i]) / (1.0 + abs(b0[i])) <= DYNAMICS_TOLERANCE:
            return REFERENCE  # no solution: the numpy path reports it
    # Every task's rows on z.
    Ax = at(plan, store, F_AX).reshape((3, nx))  # (its force columns stay zero)
    bx = at(plan, store, F_BX)
    e3 = at(plan, store, F_E3)
    Rd = at(plan, store, F_RD).reshape((3, 3))  # the whole posture's target rotation, the base's relative pose
    Rrel = at(plan, store, F_RREL).reshape((3, 3))
    prel = at(plan, store, F_PREL)
    error6 = at(plan, store, F_ERROR6)  # and its log
    for ti in range(tasks_i.shape[0]):
        kind, slot, row, dim, p = tasks_i[ti, 0], tasks_i[ti, 2], tasks_i[ti, 3], tasks_i[ti, 4], tasks_i[ti, 5]
        if kind == COM:
            mass, ki, limit = params[p + COM_MASS], params[p + COM_INTEGRAL], params[p + COM_INTEGRAL_LIMIT]
            ig = p + COM_INTEGRATOR
            if ki > 0.0:
                last = params[ig + 3]
                if not math.isnan(last) and t > last:
                    for i in range(3):
                        e = params[p + COM_TARGET + i] - com[0, i]
                        params[ig + i] = min(max(params[ig + i] + ki * e * (t - last), -limit), limit)
                elif math.isnan(last) or t < last:
                    for i in range(3):
                        params[ig + i] = 0.0
                params[ig + 3] = t
            for i in range(3):
                e = params[p + COM_TARGET + i] - com[0, i]
                force = (params[p + COM_STIFFNESS + i] * e
                         + params[p + COM_DAMPING + i] * (params[p + COM_VELOCITY + i] - com[1, i]) + params[ig + i])
                bx[i] = params[p + COM_ACCELERATION + i] + force / mass - com[2, i]
                for j in range(nv):
                    Ax[i, j] = Jcom[i, j]
            _rows_on_z(Ax, bx[:3], 0, nv, Z, xp, Az, bz, row)
        elif kind == FRAME_POSITION:
            # A point fixed in the frame (offset o, r = R o) toward its target with the feed-forward terms:
            # J_p = J_v - [r]x J_w, drift a_o + alpha x r + w x (w x r), b = a_d + K (p_d - p) + D (v_d - J_p v) - drift
            # (a FramePositionTask: o = 0, v_d = a_d = 0). Off (an idle swing foot): zero rows.
            fr = frames[slot]
            if params[p + FRAME_ON] == 0.0:
                _zero_rows(Ax, bx, nv, Z, xp, Az, bz, row)
                continue
            J6 = fr[: 6 * nv].reshape(6, nv)
            pose = fr[12 * nv :].reshape(4, 4)
            fdrift = fr[6 * nv : 6 * nv + 6]
            o = p + FRAME_OFFSET
            for i in range(3):
                r[i] = pose[i, 0] * params[o] + pose[i, 1] * params[o + 1] + pose[i, 2] * params[o + 2]
            for i in range(3):
                w[i] = 0.0
            for j in range(nv):
                vj = v[j]
                for i in range(3):
                    w[i] += J6[3 + i, j] * vj
            for j in range(nv):
                Ax[0, j] = J6[0, j] - (-r[2] * J6[4, j] + r[1] * J6[5, j])
                Ax[1, j] = J6[1, j] - (r[2] * J6[3, j] - r[0] * J6[5, j])
                Ax[2, j] = J6[2, j] - (-r[1] * J6[3, j] + r[0] * J6[4, j])
            for i in range(3):
                ac[i] = fdrift[i]
                al[i] = fdrift[3 + i]
            wr0 = w[1] * r[2] - w[2] * r[1]
            wr1 = w[2] * r[0] - w[0] * r[2]
            wr2 = w[0] * r[1] - w[1] * r[0]
            e3[0] = ac[0] + (al[1] * r[2] - al[2] * r[1]) + (w[1] * wr2 - w[2] * wr1)
            e3[1] = ac[1] + (al[2] * r[0] - al[0] * r[2]) + (w[2] * wr0 - w[0] * wr2)
            e3[2] = ac[2] + (al[0] * r[1] - al[1] * r[0]) + (w[0] * wr1 - w[1] * wr0)
            for i in range(3):
                Jv = 0.0
                for j in range(nv):
                    Jv += Ax[i, j] * v[j]
                position = pose[i, 3] + r[i]
                bx[i] = (params[p + FRAME_ACCELERATION + i]
                         + params[p + FRAME_STIFFNESS + i] * (params[p + FRAME_TARGET + i] - position)
                         + params[p + FRAME_DAMPING + i] * (params[p + FRAME_VELOCITY + i] - Jv) - e3[i])
            _rows_on_z(Ax, bx[:3], 0, nv, Z, xp, Az, bz, row)
        elif kind == ORIENTATION:
            # The frame's rotation toward R_d: K log(R_d R^T) - D w - drift. Off (an idle sole): zero rows.
            if params[p + ORIENTATION_ON] == 0.0:
                _zero_rows(Ax, bx, nv, Z, xp, Az, bz, row)
                continue
            fr = frames[slot]
            J6 = fr[: 6 * nv].reshape(6, nv)
            pose = fr[12 * nv :].reshape(4, 4)
            for i in range(3):
                Jv = 0.0
                dv = fr[6 * nv + 3 + i]
                for j in range(nv):
                    Ax[i, j] = J6[3 + i, j]
                    Jv += J6[3 + i, j] * v[j]
                bx[i] = -params[p + ORIENTATION_DAMPING] * Jv - dv
            for i in range(3):
                for j in range(3):
                    acc = 0.0
                    for s in range(3):
                        acc += params[p + ORIENTATION_TARGET + 3 * i + s] * pose[j, s]  # R_d @ R.T
                    Rerr[i, j] = acc
            log3(Rerr, e3)
            for i in range(3):
                bx[i] += params[p + ORIENTATION_STIFFNESS] * e3[i]
            _rows_on_z(Ax, bx[:3], 0, nv, Z, xp, Az, bz, row)
        elif kind == POSTURE:
            for i in range(dim):  # revolute joints: the difference of the coordinates
                error = params[p + POSTURE_GAINS + 2 * dim + 7 + i] - q[7 + i]
                bx[i] = params[p + POSTURE_GAINS + i] * error - params[p + POSTURE_GAINS + dim + i] * v[6 + i]
            _unit_rows_on_z(6, dim, bx, Z, xp, Az, bz, row)
        elif kind == WHOLE_POSTURE:
            # The base: Pinocchio's difference on SE(3), log6(M_q^-1 M_d) (linear part first, in the base's
            # frame); the joints (revolute): the difference of the coordinates.
            target = p + POSTURE_GAINS + 2 * dim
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
                bx[i] = params[p + POSTURE_GAINS + i] * error - params[p + POSTURE_GAINS + dim + i] * v[i]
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
                bx[i] = params[p + MOMENTUM_DAMPING + i] * (params[p + MOMENTUM_TARGET + i] - L) - drift
            _rows_on_z(Ax, bx[:3], 0, nv, Z, xp, Az, bz, row)
        else:  # CONTACT_FORCE, reference zero
            for i in range(dim):
                bx[i] = 0.0
            _unit_rows_on_z(nv, dim, bx, Z, xp, Az, bz, row)
    for s in range(nz):
        bounds[s] = BIG
        lb[s] = -BIG
    mode[M_TORQUE_OK] = 0
    # The hierarchy's closed form on z. When only the last level runs a KKT system (the levels above keep
    # full row rank), its point is checked against the inequalities on x, without mapping them to z first.
    w0, U0 = prefix_decomposition_into(Az, levels_i, RANK_RCOND, full, at(plan, store, F_PREFIX))
    needing_objectives_into(full, need)
    work = (at(plan, store, F_G), at(plan, store, F_P), at(plan, store, F_L), at(plan, store, F_YL),
            at(plan, store, F_BOUND))
    only_last = True
    for k in range(n_levels - 1):
        if need[k]:
            only_last = False
    for k in range(n_levels):
        if need[k]:
            level_objective(tasks_i, params, k, levels_i[k, 0], levels_i[k, 1], Az, bz, Hs[k], cs[k], regularization,
                            work)
    crow = at(plan, store, F_CROW)
    mapped = False
    z, closed = at(plan, store, F_ZSOL), at(plan, store, F_CLOSED)
    if only_last:
        no_rows = Cz[:0]
        no_bounds = lower[:0]
        ok = closed_form_into(Hs, cs, Az, bz, levels_i, no_rows, no_bounds, no_bounds, lb, bounds, RANK_RCOND, full,
                              w0, U0, z, closed)
        if ok:
            solution(xp, Z, z, x)
            ok = within_on_x(M, h, Jc, q, v, params, contacts_i, sizes, relaxed, x)
    else:
        m = inequalities_on_z(M, h, Jc, q, v, params, contacts_i, sizes, relaxed, xp, Z, Cz, lower, upper, crow)
        mapped = True
        ok = closed_form_into(Hs, cs, Az, bz, levels_i, Cz[:m], lower[:m], upper[:m], lb, bounds, RANK_RCOND, full,
                              w0, U0, z, closed)
        if ok:
            solution(xp, Z, z, x)
    if ok:
        torque(M, h, Jc, x, nv, na, nf, tau)
        if torque_within(tau, params[g + ROBOT_TAU_MAX : g + ROBOT_TAU_MAX + na], TORQUE_TOLERANCE):
            mode[M_TORQUE_OK] = 1
            for i in range(na):  # clipped to the limits, as the controller clips every torque
                tau[i] = min(max(tau[i], -params[g + ROBOT_TAU_MAX + i]), params[g + ROBOT_TAU_MAX + i])
        mode[M_ROWS_USED] = inequality_rows(contacts_i, sizes, relaxed)
        return CLOSED_FORM
    if not mapped:
        inequalities_on_z(M, h, Jc, q, v, params, contacts_i, sizes, relaxed, xp, Z, Cz, lower, upper, crow)
    mode[M_ROWS_USED] = inequality_rows(contacts_i, sizes, relaxed)
    for k in range(n_levels):
        if not need[k]:
            level_objective(tasks_i, params, k, levels_i[k, 0], levels_i[k, 1], Az, bz, Hs[k], cs[k], regularization,
                            work)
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
def symmetric(M_raw: np.ndarray, M: np.ndarray) -> None:  # pragma: no cover - compiled
    """``M`` from ``crba``'s upper triangle ``M_raw``."""
    nv = M.shape[0]
    for i in range(nv):
        for j in range(i, nv):
            M[i, j] = M_raw[i, j]
            M[j, i] = M_raw[i, j]


@njit(cache=True)
def solution_torque(plan: np.ndarray, store: np.ndarray, z: np.ndarray) -> None:  # pragma: no cover - compiled
    """``x = xp + Z z`` and its torque into ``store``'s ``x`` and ``tau``, after a solver's ``z`` (the last step's M)."""
    plan, store = viewed(plan, store)
    nv, na, nf, nx, nz = plan[S_NV], plan[S_NA], plan[S_NF], plan[S_NX], plan[S_NZ]
    M_raw, h = pinocchio_buffers(plan)[:2]
    M = at(plan, store, F_M).reshape((nv, nv))
    symmetric(M_raw, M)
    xp, Z = at(plan, store, F_XP), at(plan, store, F_Z).reshape((nx, nz))
    x = at(plan, store, F_X)
    for i in range(nx):
        acc = xp[i]
        for s in range(z.shape[0]):
            acc += Z[i, s] * z[s]
        x[i] = acc
    torque(M, h, at(plan, store, F_JC).reshape((nf, nv)), x, nv, na, nf, at(plan, store, F_TAU))

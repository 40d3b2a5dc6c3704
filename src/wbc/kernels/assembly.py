r"""One stack's QP in one compiled call: task rows, limits, level objectives, equality-first closed form.

:func:`assemble_step` does, for any stack of the shipped tasks and limits
(any number of tasks and levels, any number of joints), what the reference
path of :class:`~wbc.solve.HierarchicalQP` does in Python, with the same
kernels of :mod:`wbc.kernels` in the same order:

1. :math:`M, M^{-1}` (the Cholesky of :func:`~wbc.kernels.dynamics.mass_matrix_terms`);
2. every task's rows :math:`A`, target :math:`b`, metric and wrench
   (:func:`~wbc.kernels.task_terms.osc_terms`, :func:`~wbc.kernels.task_terms.impedance_terms`,
   :func:`~wbc.kernels.task_terms.joint_torque_terms`; the orientation error by
   :func:`~wbc.kernels.rotation.log3`), but those of a task without a compiled
   form (:data:`~wbc.spec.PYTHON_ROWS`), which Python wrote into the workspace
   with their metric before the call (the hybrid step);
3. every limit's rows and bounds (:func:`~wbc.kernels.limits.torque_rows`, the
   viable and rate-aware bounds), tightened in order;
4. the objectives of the levels the hierarchy's closed form reads, then
   that closed form (:func:`~wbc.kernels.hierarchy.closed_form_hierarchy`):
   if its point meets every limit it is the QP's optimum, and the torque
   :math:`M\ddot q + h`, clipped, is written;
5. otherwise every level's objective, for the solver.

The stack's structure is fixed when the controller is built
(:class:`wbc.compiled_stack.CompiledStack`) and passed as integer tables;
the numbers that change between steps travel in one parameter array (layout:
:mod:`wbc.spec`). Results go into one float workspace, carved by ``layout``,
whose last part (:func:`step_work` floats) is the scratch of every phase: each
kernel above has an ``_into`` form that writes into given arrays, and the
levels' flags are integers at the end of the plan, so a step allocates nothing
(the allocating forms, which the reference path's tasks and limits call, wrap
the same ``_into`` code).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wbc.kernels.dynamics import mass_matrix_into
from wbc.kernels.frames import frame_kinematics, frame_poses
from wbc.kernels.hierarchy import (
    RANK_RCOND,
    closed_form_into,
    closed_form_work,
    needing_objectives_into,
    null_projector_from,
    prefix_decomposition_into,
)
from wbc.kernels.limits import (
    clip_to_band_in_place,
    rate_aware_position_bounds_into,
    rate_aware_velocity_bounds_into,
    torque_rows_into,
    viable_bounds_into,
)
from wbc.kernels.linalg import add_symmetrized, mm_into, mmt_into, mv_into
from wbc.kernels.memory import floats, floats_f, ints
from wbc.kernels.projection import null_projector
from wbc.kernels.qp import limits_contradict, tighten_bounds
from wbc.kernels.reference import evaluate
from wbc.kernels.rotation import log3
from wbc.kernels.task_terms import impedance_terms_into, joint_torque_terms_into, osc_terms_into, osc_work
from wbc.limits.limit import JERK_SHARE
from wbc.spec import (
    CARTESIAN_ACCELERATION,
    CARTESIAN_DAMPING,
    CARTESIAN_FIXED,
    CARTESIAN_FIXED_DAMPING,
    CARTESIAN_POSITION,
    CARTESIAN_RATIO,
    CARTESIAN_REFERENCE,
    CARTESIAN_ROTATION,
    CARTESIAN_STIFFNESS,
    CARTESIAN_VELOCITY,
    JOINT,
    JOINT_GAINS,
    JOINT_SPRING,
    OSC,
    POSITION,
    POSITION_BODY,
    PYTHON_ROWS,
    REFERENCE_PARAMS,
    ROWS_FULL_RANK,
    ROWS_METRIC,
    TORQUE,
    TORQUE_BODY,
    VELOCITY_BODY,
    WEIGHT,
)

#: Return codes of :func:`assemble_step` (``NOT_FINITE``: ``q`` or ``v`` holds a NaN or an infinity).
CLOSED_FORM, SOLVE, CONTRADICT, NOT_FINITE = 0, 1, 2, 3

#: Offsets in ``layout`` (indices into the workspace).
(L_M, L_MINV, L_A, L_B, L_LAM, L_H, L_C_LEVEL, L_C, L_LOWER, L_UPPER, L_LB, L_UB, L_X, L_TAU, L_WRENCH,
 L_NEGTAU0, L_WORK) = range(17)
#: Entries of ``mode``: try the closed form, clip (0 none, 1 box, 2 band), the torque limit that
#: clips, where the robot's torque limits are in ``params``.
M_TRY, M_CLIP, M_TORQUE, M_BOX = range(4)
#: Entries of ``layout`` and of ``mode``.
N_LAYOUT, N_MODE = 17, 4
#: The header of :func:`assemble_step`'s integer argument: the numbers of tasks, levels, limits and frames, the
#: floats of the parameters and of the workspace, the robot's joints (Pinocchio's, the universe with them), and
#: the addresses of Pinocchio's buffers the step reads (:mod:`wbc.kernels.memory`): ``data.M``, ``data.nle``,
#: ``data.J``, ``data.dJ`` and the joints' poses (:func:`~wbc.kernels.frames.joint_pose_table`).
H_TASKS, H_LEVELS, H_LIMITS, H_FRAMES, H_PARAMS, H_WS, H_JOINTS, H_M, H_NLE, H_J, H_DJ, H_POSES = range(12)
PLAN_HEADER = 12
#: Floats between the parameters and the frames in :func:`assemble_step`'s float argument: dt, the
#: null-space regulariser and its cut-off.
STORE_CONSTANTS = 3

_BIG = 1e10


@njit(cache=True)
def velocity_bounds(v: np.ndarray, v_max: np.ndarray, deceleration: np.ndarray, dt: float,
                    lb: np.ndarray, ub: np.ndarray) -> None:  # pragma: no cover - compiled
    """Bounds of :class:`wbc.limits.JointVelocityLimit` without a torque rate, into ``lb, ub``.

    Reference: :meth:`wbc.limits.JointVelocityLimit.bounds` without ``M_inv``.
    """
    for i in range(v.shape[0]):
        lb[i] = (-v_max[i] - v[i]) / dt
        ub[i] = (v_max[i] - v[i]) / dt
        if v[i] > v_max[i]:
            ub[i] = max(ub[i], -deceleration[i])
        if v[i] < -v_max[i]:
            lb[i] = min(lb[i], deceleration[i])


@njit(cache=True, inline="always")
def limit_body(kind: int, n: int) -> int:  # pragma: no cover - compiled
    """Floats of a limit's row before its ``has_rate`` flag (:func:`wbc.spec.limit_params`)."""
    return (TORQUE_BODY if kind == TORQUE else (POSITION_BODY if kind == POSITION else VELOCITY_BODY)) * n


@njit(cache=True)
def commanded(limits_i: np.ndarray, params: np.ndarray, n: int, tau: np.ndarray) -> None:  # pragma: no cover
    """Record ``tau`` as every limit's previous command, as :meth:`wbc.limits.Limit.commanded` does.

    The last ``n + 1`` floats of a limit's row are its previous command and
    1.0 when there is one (:mod:`wbc.spec`); the torque limit records always,
    a joint limit only with a torque rate (its ``has_rate`` flag).
    """
    for j in range(limits_i.shape[0]):
        kind, p = limits_i[j, 0], limits_i[j, 1]
        body = limit_body(kind, n)
        if kind == TORQUE or params[p + body] == 1.0:
            for i in range(n):
                params[p + body + 1 + i] = tau[i]
            params[p + body + 1 + n] = 1.0


@njit(cache=True)
def _level_objective(k: int, tasks_i: np.ndarray, levels_i: np.ndarray, params: np.ndarray, M: np.ndarray,
                     A: np.ndarray, b: np.ndarray, lam: np.ndarray, negtau0: np.ndarray, H: np.ndarray,
                     c: np.ndarray, reg: float, rcond: float, w0: np.ndarray,
                     U0: np.ndarray, work: np.ndarray) -> None:  # pragma: no cover - compiled
    r"""Level ``k``'s :math:`(H, c)` into ``H[k], c[k]``, as :meth:`wbc.solve.HierarchicalQP._level_objective`.

    Each task's :math:`\tfrac{w}{2}(Ax-b)^TW(Ax-b)`, the joint tasks by their
    :math:`(wM, -w\tau_0)`; summed tasks 1.. first, then task 0 (the
    reference's order); plus :math:`\epsilon\,\bar h\,(I - A^+A)` when no
    task of the level is full rank. ``work``: ``6 n`` floats (``W A`` of a
    task); no allocation but the null projector's.
    """
    n = M.shape[0]
    r0, r1, t0, t1 = levels_i[k, 0], levels_i[k, 1], levels_i[k, 2], levels_i[k, 3]
    Hk = H[k]
    ck = c[k]
    Hk[:, :] = 0.0
    ck[:] = 0.0
    full_rank = False
    for step in range(t1 - t0):
        t = t0 + 1 + step if step + 1 < t1 - t0 else t0  # tasks 1.. then task 0
        kind, dim, p, row = tasks_i[t, 0], tasks_i[t, 4], tasks_i[t, 5], tasks_i[t, 6]
        w = params[p + WEIGHT]
        if kind == JOINT:
            full_rank = True
            for i in range(n):
                for j in range(n):
                    Hk[i, j] += w * M[i, j]
                ck[i] += w * negtau0[t, i]
        else:
            J = A[row:row + dim]
            WA = work[: dim * n].reshape((dim, n))
            if kind == PYTHON_ROWS:  # the metric Python wrote with the rows (the hybrid step)
                if params[p + ROWS_FULL_RANK] == 1.0:
                    full_rank = True
                mm_into(params[p + ROWS_METRIC:p + ROWS_METRIC + dim * dim].reshape((dim, dim)), J, WA)
            else:
                mm_into(lam[t][:dim, :dim], J, WA)
            for i in range(n):  # + w A^T W A
                for j in range(n):
                    acc = 0.0
                    for p2 in range(dim):
                        acc += J[p2, i] * WA[p2, j]
                    Hk[i, j] += w * acc
            for j in range(n):  # - w A^T W b
                acc = 0.0
                for i in range(dim):
                    acc += WA[i, j] * b[row + i]
                ck[j] += -w * acc
    if not full_rank:
        trace = 0.0
        for i in range(n):
            trace += Hk[i, i]
        scale = max(trace / n, 1e-12)
        if r0 == 0 and r1 == U0.shape[0]:  # the level's rows are the prefix decomposed already
            P = null_projector_from(A[r0:r1], w0, U0, rcond)
        else:
            P = null_projector(A[r0:r1], rcond)
        add_symmetrized(Hk, reg * scale, P)


@njit(cache=True)
def step_work(n: int, rows: int) -> int:  # pragma: no cover - compiled
    """Floats of work :func:`assemble_step` takes (``n`` joints, ``rows`` task rows in all levels), at the workspace's end."""
    task = 48 + osc_work(6, n)  # J̇v, velocity, errors, R_d R^T, the terms' work
    limits = 3 * n
    prefix = 2 * rows * rows + rows
    return max(2 * n * n, task, limits, 6 * n, prefix, closed_form_work(n, rows) + n)


@njit(cache=True)
def assemble_step(plan: np.ndarray, store: np.ndarray, q: np.ndarray, v: np.ndarray,
                  now: float, frames_made: bool) -> int:  # pragma: no cover - compiled
    """One step of a stack (module docstring): :func:`assemble` on the arrays ``plan`` and ``store`` hold.

    A compiled call costs per array argument (numba types it and wraps it in
    a reference-counted handle): the stack's tables travel in one integer
    array and its numbers in one float array, laid out by
    :class:`wbc.compiled_stack.CompiledStack`; Pinocchio's buffers are read
    at the addresses ``plan``'s header holds (:mod:`wbc.kernels.memory`).
    Every array the step reads is viewed from its address, so the views the
    phases take of them carry no reference count. The frames' poses are made
    first, from the joints' (:func:`~wbc.kernels.frames.frame_poses`), in the same call, unless
    ``frames_made``: the hybrid step's :func:`user_state_step` made them (and their Jacobians) this step.

    Args:
        plan: ``PLAN_HEADER`` entries (``H_*``: sizes, then addresses), then ``tasks_i``, ``levels_i``,
            ``limits_i`` (row-major), each frame's parent joint, then ``layout``, ``mode`` and three integers per
            level (:func:`assemble`'s ``level_flags``).
        store: ``params``, then dt, the regulariser and its cut-off, then ``frames``, ``supports``, each
            frame's placement on its joint (:func:`~wbc.kernels.frames.frame_placements`) and the workspace ``ws`` (:func:`assemble`).
        q, v, now: As :func:`assemble`'s.

    Returns:
        :func:`assemble`'s code.
    """
    n = v.shape[0]
    q = floats(q.ctypes.data, (n,))
    v = floats(v.ctypes.data, (n,))
    plan = ints(plan.ctypes.data, plan.shape)
    store = floats(store.ctypes.data, store.shape)
    M_raw = floats_f(plan[H_M], (n, n))
    h = floats(plan[H_NLE], (n,))
    joint_J = floats_f(plan[H_J], (6, n))
    joint_dJ = floats_f(plan[H_DJ], (6, n))
    joint_poses = floats(plan[H_POSES], (plan[H_JOINTS], 12))
    n_tasks, n_levels, n_limits, n_frames = plan[H_TASKS], plan[H_LEVELS], plan[H_LIMITS], plan[H_FRAMES]
    n_params, n_ws = plan[H_PARAMS], plan[H_WS]
    o = PLAN_HEADER
    tasks_i = plan[o:o + 7 * n_tasks].reshape((n_tasks, 7))
    o += 7 * n_tasks
    levels_i = plan[o:o + 4 * n_levels].reshape((n_levels, 4))
    o += 4 * n_levels
    limits_i = plan[o:o + 3 * n_limits].reshape((n_limits, 3))
    o += 3 * n_limits
    frame_joints = plan[o:o + n_frames]
    o += n_frames
    layout = plan[o:o + N_LAYOUT]
    mode = plan[o + N_LAYOUT:o + N_LAYOUT + N_MODE]
    level_flags = plan[o + N_LAYOUT + N_MODE:o + N_LAYOUT + N_MODE + 3 * n_levels].reshape((3, n_levels))
    params = store[:n_params]
    dt, reg, rcond = store[n_params], store[n_params + 1], store[n_params + 2]
    o = n_params + STORE_CONSTANTS
    width, slots = 12 * n + 16, max(n_frames, 1)
    frames = store[o:o + slots * width].reshape((slots, width))
    o += slots * width
    supports = store[o:o + n_frames * n].reshape((n_frames, n))
    o += n_frames * n
    placements = store[o:o + n_frames * 12].reshape((n_frames, 12))
    o += n_frames * 12
    ws = store[o:o + n_ws]
    if not frames_made:
        frame_poses(joint_poses, frame_joints, placements, frames, n)
    return assemble(tasks_i, levels_i, limits_i, layout, mode, params, q, v, M_raw, h, frames, joint_J, joint_dJ,
                    supports, now, dt, reg, rcond, ws, level_flags, frames_made)


@njit(cache=True)
def user_state_step(plan: np.ndarray, store: np.ndarray, q: np.ndarray, v: np.ndarray) -> None:  # pragma: no cover
    r"""The state the hybrid step's Python tasks read, in ``store`` after the workspace (before :func:`assemble_step`).

    Every frame slot's pose, world-aligned :math:`J` and :math:`\dot J` from
    the joints' (as :func:`assemble_step` makes them, which is then told they are made); ``q`` and ``v`` copied; then per slot the Python tasks read
    (``plan``'s entries after the level flags: their count, then the slots)
    :math:`\dot J\nu` and :math:`J\nu`, six floats each, after them.
    """
    n = v.shape[0]
    q = floats(q.ctypes.data, (n,))
    v = floats(v.ctypes.data, (n,))
    plan = ints(plan.ctypes.data, plan.shape)
    store = floats(store.ctypes.data, store.shape)
    joint_J = floats_f(plan[H_J], (6, n))
    joint_dJ = floats_f(plan[H_DJ], (6, n))
    joint_poses = floats(plan[H_POSES], (plan[H_JOINTS], 12))
    n_tasks, n_levels, n_limits, n_frames = plan[H_TASKS], plan[H_LEVELS], plan[H_LIMITS], plan[H_FRAMES]
    o = PLAN_HEADER + 7 * n_tasks + 4 * n_levels + 3 * n_limits
    frame_joints = plan[o:o + n_frames]
    o += n_frames + N_LAYOUT + N_MODE + 3 * n_levels
    n_user = plan[o]
    user_slots = plan[o + 1:o + 1 + n_user]
    width, slots = 12 * n + 16, max(n_frames, 1)
    o = plan[H_PARAMS] + STORE_CONSTANTS
    frames = store[o:o + slots * width].reshape((slots, width))
    o += slots * width
    supports = store[o:o + n_frames * n].reshape((n_frames, n))
    o += n_frames * n
    placements = store[o:o + n_frames * 12].reshape((n_frames, 12))
    o += n_frames * 12 + plan[H_WS]
    frame_poses(joint_poses, frame_joints, placements, frames, n)
    frame_kinematics(joint_J, joint_dJ, supports, v, frames, True)
    store[o:o + n] = q
    store[o + n:o + 2 * n] = v
    o += 2 * n
    for i in range(n_user):
        fr = frames[user_slots[i]]
        mv_into(fr[6 * n:12 * n].reshape((6, n)), v, store[o:o + 6])
        mv_into(fr[:6 * n].reshape((6, n)), v, store[o + 6:o + 12])
        o += 12


@njit(cache=True)
def assemble(
    tasks_i: np.ndarray, levels_i: np.ndarray, limits_i: np.ndarray, layout: np.ndarray, mode: np.ndarray,
    params: np.ndarray, q: np.ndarray, v: np.ndarray, M_raw: np.ndarray, h: np.ndarray, frames: np.ndarray,
    joint_J: np.ndarray, joint_dJ: np.ndarray, supports: np.ndarray,
    now: float, dt: float, reg: float, rcond: float, ws: np.ndarray, level_flags: np.ndarray,
    frames_made: bool,
) -> int:  # pragma: no cover - compiled
    """Assemble one step of a stack into ``ws`` and try its equality-first closed form (module docstring).

    Args:
        tasks_i: Per task ``(kind, level, frame slot, row0, dim, param offset, row offset)``, in level order.
        levels_i: Per level ``(first row, end row, first task, end task)``.
        limits_i: Per limit ``(kind, param offset, row offset in C)``.
        layout: Workspace offsets (``L_*``).
        mode: ``M_*`` entries.
        params: Task rows, limit rows, the robot's torque limits.
        q: Joint positions [rad] (``n_q = n_v``).
        v: Joint velocities [rad/s].
        M_raw: Pinocchio's ``crba`` output.
        h: Pinocchio's ``nonLinearEffects`` [N·m].
        frames: Per frame slot: ``J`` and ``J̇`` (6 x n each, row-major, world-aligned; written here by
            :func:`~wbc.kernels.frames.frame_kinematics`), the placement (4 x 4 homogeneous, row-major; the caller's).
        joint_J, joint_dJ: Pinocchio's ``data.J`` and ``data.dJ`` (``computeJointJacobiansTimeVariation``).
        supports: Per frame slot, 1.0 on the velocity indices of the joints that move the frame.
        now: The step's time [s] (the shipped references are evaluated here, :mod:`wbc.kernels.reference`).
        dt: Control period [s].
        reg: Null-space regulariser (:data:`wbc.solve.REGULARIZATION`).
        rcond: Null-space cut-off (:data:`wbc.solve.NULL_SPACE_RCOND`).
        ws: The workspace.
        level_flags: ``(3, levels)`` integers: which levels' objectives are written, which have full row
            rank, which the closed form reads (the step's work, so that it allocates nothing).
        frames_made: Whether ``frames`` hold this step's Jacobians and drifts already (the hybrid step's
            :func:`user_state_step`); else they are made here from the joints'.

    Returns:
        :data:`CLOSED_FORM` (torque written), :data:`SOLVE` (every level's
        objective written: the solver's turn), :data:`CONTRADICT` (some
        bounds cross) or :data:`NOT_FINITE` (nothing written: the caller's
        state check names the problem).
    """
    n = v.shape[0]
    if not frames_made:  # else user_state_step made them this step, from the same joints
        frame_kinematics(joint_J, joint_dJ, supports, v, frames, True)
    for i in range(n):
        if not (math.isfinite(q[i]) and math.isfinite(v[i])):
            return NOT_FINITE
    n_tasks, n_levels = tasks_i.shape[0], levels_i.shape[0]
    rows = levels_i[n_levels - 1, 1]
    M = ws[layout[L_M]:layout[L_M] + n * n].reshape((n, n))
    Minv = ws[layout[L_MINV]:layout[L_MINV] + n * n].reshape((n, n))
    A = ws[layout[L_A]:layout[L_A] + rows * n].reshape((rows, n))
    b = ws[layout[L_B]:layout[L_B] + rows]
    lam = ws[layout[L_LAM]:layout[L_LAM] + n_tasks * 36].reshape((n_tasks, 6, 6))
    H = ws[layout[L_H]:layout[L_H] + n_levels * n * n].reshape((n_levels, n, n))
    c = ws[layout[L_C_LEVEL]:layout[L_C_LEVEL] + n_levels * n].reshape((n_levels, n))
    m = (layout[L_UPPER] - layout[L_LOWER])
    C = ws[layout[L_C]:layout[L_C] + m * n].reshape((m, n))
    lower = ws[layout[L_LOWER]:layout[L_LOWER] + m]
    upper = ws[layout[L_UPPER]:layout[L_UPPER] + m]
    lb = ws[layout[L_LB]:layout[L_LB] + n]
    ub = ws[layout[L_UB]:layout[L_UB] + n]
    x_out = ws[layout[L_X]:layout[L_X] + n]
    tau = ws[layout[L_TAU]:layout[L_TAU] + n]
    wrench = ws[layout[L_WRENCH]:layout[L_WRENCH] + n_tasks * 6].reshape((n_tasks, 6))
    negtau0 = ws[layout[L_NEGTAU0]:layout[L_NEGTAU0] + n_tasks * n].reshape((n_tasks, n))
    work = ws[layout[L_WORK]:]  # scratch, step_work(n, rows) floats: each phase below carves its own

    if not mass_matrix_into(M_raw, True, M, work[: n * n].reshape((n, n)), work[n * n : 2 * n * n].reshape((n, n)),
                             Minv):
        Minv[:, :] = np.nan  # not positive definite: the QP then fails and the fallback chain acts
    # Tasks.
    for t in range(n_tasks):
        kind, slot, row0, dim, p, row = (
            tasks_i[t, 0], tasks_i[t, 2], tasks_i[t, 3], tasks_i[t, 4], tasks_i[t, 5], tasks_i[t, 6]
        )
        if kind == PYTHON_ROWS:  # its rows A, b are in the workspace already (wbc.compiled_stack, the hybrid step)
            continue
        if kind == JOINT:
            spring = params[p + JOINT_SPRING] == 1.0
            g = p + JOINT_GAINS
            K = params[g:g + n] if spring else params[g:g]
            q_d = params[g + n:g + 2 * n]
            D = params[g + 2 * n:g + 3 * n]
            A[row:row + n, :] = 0.0
            for i in range(n):
                A[row + i, i] = 1.0
            joint_torque_terms_into(K, q_d if spring else q, q, D, v, Minv, negtau0[t], b[row:row + n])
            continue
        form = params[p + CARTESIAN_REFERENCE:p + CARTESIAN_REFERENCE + REFERENCE_PARAMS]
        if form[0] != 0.0:
            evaluate(form, now, params[p + CARTESIAN_POSITION:p + CARTESIAN_ROTATION])
        fr = frames[slot]
        J6 = fr[:6 * n].reshape((6, n))
        dJ6 = fr[6 * n:12 * n].reshape((6, n))
        pose = fr[12 * n:12 * n + 16].reshape((4, 4))
        jdv = work[:6]
        vel = work[6:12]
        e = work[12:12 + dim]
        ed = work[18:18 + dim]
        xdd = work[24:24 + dim]
        err = work[30:39].reshape((3, 3))
        e_R = work[39:42]
        terms = work[48:]
        mv_into(dJ6[row0:row0 + dim], v, jdv[:dim])  # this task's rows of J̇ v
        mv_into(J6, v, vel)
        k = 0
        if row0 == 0:
            for i in range(3):
                e[i] = params[p + CARTESIAN_POSITION + i] - pose[i, 3]
                ed[i] = params[p + CARTESIAN_VELOCITY + i] - vel[i]
                xdd[i] = params[p + CARTESIAN_ACCELERATION + i]
            k = 3
        if row0 + dim == 6:
            R_d = params[p + CARTESIAN_ROTATION:p + CARTESIAN_ROTATION + 9].reshape((3, 3))
            mmt_into(R_d, pose[:3, :3], err)  # R_d R^T
            log3(err, e_R)
            for i in range(3):
                e[k + i] = e_R[i]
                ed[k + i] = 0.0 - vel[3 + i]
                xdd[k + i] = 0.0
        K = params[p + CARTESIAN_STIFFNESS:p + CARTESIAN_STIFFNESS + dim]
        J = A[row:row + dim]
        J[:, :] = J6[row0:row0 + dim]
        F = wrench[t, :dim]
        Lam = lam[t, :dim, :dim]
        if kind == OSC:
            d = p + CARTESIAN_DAMPING
            D_fixed = params[d:d + dim] if params[p + CARTESIAN_FIXED_DAMPING] == 1.0 else params[d:d]
            osc_terms_into(J, jdv[:dim], Minv, e, ed, xdd, K, params[p + CARTESIAN_RATIO], D_fixed, b[row:row + dim], F, Lam,
                           terms)
        else:  # IMPEDANCE
            for i in range(dim):
                F[i] = K[i] * e[i] + params[p + CARTESIAN_DAMPING + i] * ed[i]
            Kq = params[p + CARTESIAN_FIXED:p + CARTESIAN_FIXED + n]
            impedance_terms_into(J, Minv, F, Kq, v, b[row:row + dim], Lam, terms)
    # Limits.
    lb[:] = -_BIG
    ub[:] = _BIG
    lo = work[:n]
    hi = work[n:2 * n]
    ramp = work[2 * n:3 * n]
    for j in range(limits_i.shape[0]):
        kind, p, r = limits_i[j, 0], limits_i[j, 1], limits_i[j, 2]
        body = limit_body(kind, n)
        has_rate = params[p + body] == 1.0
        has_prev = params[p + body + 1 + n] == 1.0
        prev = params[p + body + 1:p + body + 1 + n] if has_prev else h
        if kind == TORQUE:
            tau_max, rate = params[p:p + n], params[p + n:p + 2 * n]
            banded = has_rate and has_prev
            torque_rows_into(tau_max, h, prev if banded else h, rate if banded else tau_max, dt, banded,
                             lower[r:r + n], upper[r:r + n])
            C[r:r + n] = M
        elif kind == POSITION:
            q_lo, q_up, a_max, rate = params[p:p + n], params[p + n:p + 2 * n], params[p + 2 * n:p + 3 * n], params[p + 3 * n:p + 4 * n]
            if has_rate:
                rate_aware_position_bounds_into(q, v, Minv, h, prev, q_lo, q_up, a_max, rate, dt, JERK_SHARE, has_prev,
                                                 ramp, lo, hi)
            else:
                viable_bounds_into(q, v, q_lo, q_up, a_max, dt, lo, hi)
            tighten_bounds(lb, ub, lo, hi)
        else:  # VELOCITY
            v_max, decel, rate = params[p:p + n], params[p + n:p + 2 * n], params[p + 2 * n:p + 3 * n]
            if has_rate:
                rate_aware_velocity_bounds_into(v, Minv, h, prev, v_max, decel, rate, dt, JERK_SHARE, has_prev, lo, hi)
            else:
                velocity_bounds(v, v_max, decel, dt, lo, hi)
            tighten_bounds(lb, ub, lo, hi)
    if limits_contradict(lb, ub, lower, upper):
        return CONTRADICT
    done, full, need = level_flags[0], level_flags[1], level_flags[2]
    done[:] = 0
    if mode[M_TRY] == 1:
        w0, U0 = prefix_decomposition_into(A, levels_i, RANK_RCOND, full, work)
        needing_objectives_into(full, need)
        for k in range(n_levels):
            if need[k]:
                _level_objective(k, tasks_i, levels_i, params, M, A, b, lam, negtau0, H, c, reg, rcond, w0, U0, work)
                done[k] = 1
        x = work[:n]
        inactive = closed_form_into(H, c, A, b, levels_i, C, lower, upper, lb, ub, RANK_RCOND, full, w0, U0, x,
                                    work[n:])
        if inactive:
            x_out[:] = x
            mv_into(M, x, tau)
            for i in range(n):
                tau[i] += h[i]
            clip = mode[M_CLIP]
            if clip == 2:
                p = limits_i[mode[M_TORQUE], 1]
                tau_max, rate = params[p:p + n], params[p + n:p + 2 * n]
                body = TORQUE_BODY * n
                banded = params[p + body] == 1.0 and params[p + body + 1 + n] == 1.0
                prev = params[p + body + 1:p + body + 1 + n]
                clip_to_band_in_place(tau, tau_max, prev if banded else tau, rate if banded else tau_max, dt, banded)
            elif clip == 1:  # the box alone: the band without its rate
                box = params[mode[M_BOX]:mode[M_BOX] + n]
                clip_to_band_in_place(tau, box, tau, box, dt, False)
            commanded(limits_i, params, n, tau)
            return CLOSED_FORM
    no_w, no_U = work[:0], work[:0].reshape((0, 0))
    for k in range(n_levels):
        if not done[k]:
            _level_objective(k, tasks_i, levels_i, params, M, A, b, lam, negtau0, H, c, reg, rcond, no_w, no_U, work)
    return SOLVE

r"""The frames' kinematics of both compiled steps: poses from the joints', world-aligned Jacobians, J̇ or J̇v.

:func:`frame_poses` makes each frame's pose from its parent joint's (a view
of Pinocchio's ``data.oMi``, :func:`joint_pose_table`); :func:`frame_kinematics`
each frame's world-aligned Jacobian from the joints' (``data.J``), and either
its time derivative :math:`\dot J` (the fixed base's step,
:mod:`wbc.kernels.assembly`) or only the drift :math:`\dot J\nu` (the
floating base's, :mod:`wbc.kernels.contact`). A frame slot's row of
``frames`` holds :math:`J` (``6 x n_v``, row-major), then :math:`\dot J`
(``6 x n_v``) or the drift (its first 6 floats), then the pose (4 x 4,
row-major). :func:`frame_supports` says which joints move each frame.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True)
def frame_poses(joint_poses: np.ndarray, joints: np.ndarray, placements: np.ndarray, frames: np.ndarray,
                nv: int) -> None:  # pragma: no cover - compiled
    r"""Each frame slot's pose :math:`{}^oM_f = {}^oM_i\,{}^iM_f` into its row's last 16 floats (4 x 4, row-major).

    ``joint_poses`` is :func:`joint_pose_table`'s view of Pinocchio's
    ``data.oMi`` (each kinematics pass, ``forwardKinematics`` or
    ``computeJointJacobiansTimeVariation``, updates it in place): row :math:`i` holds joint :math:`i`'s rotation column-major, then
    its translation. ``joints[s]`` is slot :math:`s`'s parent joint and
    ``placements[s]`` its fixed placement on that joint,
    ``model.frames[f].placement``: its rotation row-major, then its
    translation. What ``updateFramePlacement`` computes, without a Python call
    per frame and a copy of each pose (a test checks it to rounding).
    """
    o = 12 * nv
    for s in range(placements.shape[0]):
        P = joint_poses[joints[s]]
        f = placements[s]
        for i in range(3):
            r0, r1, r2 = P[i], P[3 + i], P[6 + i]  # row i of the column-major rotation
            for j in range(3):
                frames[s, o + 4 * i + j] = r0 * f[j] + r1 * f[3 + j] + r2 * f[6 + j]
            frames[s, o + 4 * i + 3] = r0 * f[9] + r1 * f[10] + r2 * f[11] + P[9 + i]
        frames[s, o + 12] = 0.0
        frames[s, o + 13] = 0.0
        frames[s, o + 14] = 0.0
        frames[s, o + 15] = 1.0


#: Bytes of one of Pinocchio's ``SE3`` in ``data.oMi``: its rotation (3 x 3, column-major), then its translation.
_SE3_BYTES = 12 * 8


def joint_pose_table(model: object, data: object) -> np.ndarray | None:
    """A ``(njoints, 12)`` view of ``data.oMi``: per joint its rotation column-major, then its translation.

    Pinocchio keeps the joints' poses in one contiguous vector of ``SE3``
    (rotation, then translation, doubles), which its passes update in place;
    one view of it lets a compiled call read every joint's pose, where a
    tuple of per-joint views costs numba a type per length. The layout is
    checked on the addresses of every pose (and the values read back):
    ``None`` if this Pinocchio's differs, and the caller takes its reference
    path. The view is valid while ``data`` lives.
    """
    n = model.njoints  # type: ignore[attr-defined]
    poses = data.oMi  # type: ignore[attr-defined]
    first = poses[0].rotation
    base = first.__array_interface__["data"][0]
    for j in range(n):
        rotation, translation = poses[j].rotation, poses[j].translation
        if (rotation.__array_interface__["data"][0] != base + j * _SE3_BYTES or rotation.strides != (8, 24)
                or translation.__array_interface__["data"][0] != base + j * _SE3_BYTES + 72):
            return None
    table = np.lib.stride_tricks.as_strided(first, shape=(n, 12), strides=(_SE3_BYTES, 8))
    for j in range(n):
        if not (np.array_equal(table[j, :9].reshape(3, 3).T, poses[j].rotation)
                and np.array_equal(table[j, 9:], poses[j].translation)):
            return None
    return table


def frame_placements(model: object, frame_ids: tuple) -> tuple[np.ndarray, np.ndarray]:
    """What :func:`frame_poses` reads for ``frame_ids`` besides the joints' poses: their parent joints, their placements.

    Returns:
        ``(joints, placements)``: each frame's parent joint (int64), and an array of
        one row per frame (its placement's rotation row-major, then its translation).
    """
    joints = np.array([model.frames[fid].parentJoint for fid in frame_ids], dtype=np.int64)  # type: ignore[attr-defined]
    placements = np.zeros((len(frame_ids), 12))
    for s, fid in enumerate(frame_ids):
        placement = model.frames[fid].placement  # type: ignore[attr-defined]
        placements[s, :9] = placement.rotation.reshape(9)
        placements[s, 9:] = placement.translation
    return joints, placements



@njit(cache=True)
def frame_kinematics(joint_J: np.ndarray, joint_dJ: np.ndarray, supports: np.ndarray, v: np.ndarray,
                     frames: np.ndarray, derivative: bool) -> None:  # pragma: no cover - compiled
    r"""Each frame's world-aligned :math:`J`, and :math:`\dot J` or :math:`\dot J\nu`, from the joints' (``data.J``, ``data.dJ``).

    Pinocchio's joint Jacobians are spatial velocities at the world's origin,
    :math:`(v_O, \omega)`; the frame's origin :math:`p` (its pose, in
    ``frames``) moves at :math:`v_O + \omega \times p`. So, on the columns of
    the joints that support the frame (``supports``; zero elsewhere),

    .. math:: J = \begin{bmatrix} J_v - [p]_\times J_\omega \\ J_\omega \end{bmatrix}, \qquad
              \dot J = \begin{bmatrix} \dot J_v - [p]_\times \dot J_\omega - [\dot p]_\times J_\omega \\ \dot J_\omega \end{bmatrix},

    :math:`\dot p = (J \nu)_{1:3}`: ``getFrameJacobian`` and
    ``getFrameJacobianTimeVariation`` in ``LOCAL_WORLD_ALIGNED`` (a test checks
    them to rounding). With ``derivative`` false only the drift is written,
    :math:`\dot J\nu = (\dot J_v\nu + \alpha\times p + \omega\times\dot p,\ \alpha)` with
    :math:`\omega = J_\omega\nu`, :math:`\alpha = \dot J_\omega\nu`: the frame's classical
    acceleration at zero :math:`\ddot q` (``getFrameClassicalAcceleration``, world-aligned).
    """
    n = v.shape[0]
    for s in range(supports.shape[0]):
        fr = frames[s]
        J = fr[: 6 * n].reshape((6, n))
        px, py, pz = fr[12 * n + 3], fr[12 * n + 7], fr[12 * n + 11]
        vx = vy = vz = 0.0
        w0 = w1 = w2 = 0.0
        a0 = a1 = a2 = 0.0
        l0 = l1 = l2 = 0.0
        for j in range(n):
            if supports[s, j] == 0.0:
                for r in range(6):
                    J[r, j] = 0.0
                continue
            wx, wy, wz = joint_J[3, j], joint_J[4, j], joint_J[5, j]
            J[0, j] = joint_J[0, j] - (py * wz - pz * wy)
            J[1, j] = joint_J[1, j] - (pz * wx - px * wz)
            J[2, j] = joint_J[2, j] - (px * wy - py * wx)
            J[3, j], J[4, j], J[5, j] = wx, wy, wz
            vj = v[j]
            vx += J[0, j] * vj
            vy += J[1, j] * vj
            vz += J[2, j] * vj
            if not derivative:
                w0 += wx * vj
                w1 += wy * vj
                w2 += wz * vj
                a0 += joint_dJ[3, j] * vj
                a1 += joint_dJ[4, j] * vj
                a2 += joint_dJ[5, j] * vj
                l0 += joint_dJ[0, j] * vj
                l1 += joint_dJ[1, j] * vj
                l2 += joint_dJ[2, j] * vj
        if not derivative:
            drift = fr[6 * n : 6 * n + 6]
            drift[0] = l0 + (a1 * pz - a2 * py) + (w1 * vz - w2 * vy)
            drift[1] = l1 + (a2 * px - a0 * pz) + (w2 * vx - w0 * vz)
            drift[2] = l2 + (a0 * py - a1 * px) + (w0 * vy - w1 * vx)
            drift[3], drift[4], drift[5] = a0, a1, a2
            continue
        dJ = fr[6 * n : 12 * n].reshape((6, n))
        for j in range(n):
            if supports[s, j] != 0.0:
                _frame_derivative_column(joint_J, joint_dJ, j, px, py, pz, vx, vy, vz, dJ)
            else:
                dJ[:, j] = 0.0


@njit(cache=True, inline="always")
def _frame_derivative_column(joint_J: np.ndarray, joint_dJ: np.ndarray, j: int, px: float, py: float, pz: float,
                             vx: float, vy: float, vz: float, dJ: np.ndarray) -> None:  # pragma: no cover - compiled
    r"""Column ``j`` of :math:`\dot J` (:func:`frame_kinematics`): the frame at :math:`p` moving at :math:`\dot p`."""
    wx, wy, wz = joint_J[3, j], joint_J[4, j], joint_J[5, j]
    dwx, dwy, dwz = joint_dJ[3, j], joint_dJ[4, j], joint_dJ[5, j]
    dJ[0, j] = joint_dJ[0, j] - (py * dwz - pz * dwy) - (vy * wz - vz * wy)
    dJ[1, j] = joint_dJ[1, j] - (pz * dwx - px * dwz) - (vz * wx - vx * wz)
    dJ[2, j] = joint_dJ[2, j] - (px * dwy - py * dwx) - (vx * wy - vy * wx)
    dJ[3, j], dJ[4, j], dJ[5, j] = dwx, dwy, dwz


def frame_supports(model: object, frame_ids: tuple, nv: int) -> np.ndarray:
    """Per frame of ``frame_ids``: 1.0 on the velocity indices of the joints that move it, ``(len(frame_ids), nv)``."""
    supports = np.zeros((len(frame_ids), nv))
    for s, fid in enumerate(frame_ids):
        for joint in model.supports[model.frames[fid].parentJoint]:  # type: ignore[attr-defined]
            if joint > 0:
                first = model.joints[joint].idx_v  # type: ignore[attr-defined]
                supports[s, first : first + model.joints[joint].nv] = 1.0  # type: ignore[attr-defined]
    return supports

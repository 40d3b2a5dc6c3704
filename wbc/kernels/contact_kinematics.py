"""The frames' kinematics of the compiled contact step (:mod:`wbc.kernels.contact`): poses, Jacobians, drifts."""

from __future__ import annotations

import numpy as np
from numba import njit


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

"""The SO(3) and SE(3) logarithms and a quaternion's rotation matrix, compiled (reference: Pinocchio's ``log3``, ``log6``)."""

from __future__ import annotations

import math

import numpy as np
from numba import njit

#: Below this angle the Taylor series of theta / sin(theta) is used [rad].
_SMALL_ANGLE = 1e-4
#: Within this of pi the axis is read from the diagonal [rad].
_NEAR_PI = 1e-2


@njit(cache=True)
def log3(R: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    r"""Write :math:`\log(R) \in \mathbb{R}^3` (axis times angle, angle in [0, pi]) into ``out``.

    Away from pi: :math:`\omega = \frac{\theta}{2\sin\theta}(R - R^T)^\vee`;
    near pi, where that ratio loses its digits, the axis comes from the
    diagonal, :math:`\omega_i^2 = \theta^2 (R_{ii} - \cos\theta) / (1 - \cos\theta)`
    (as Pinocchio does), the largest component's sign from :math:`(R - R^T)^\vee`
    and the others' from :math:`R + R^T` (consistent at pi itself, where the
    log is defined up to the sign of the axis).
    Reference: ``pinocchio.log3``.
    """
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    cos = min(max(0.5 * (tr - 1.0), -1.0), 1.0)
    theta = math.acos(cos)
    a0 = R[2, 1] - R[1, 2]
    a1 = R[0, 2] - R[2, 0]
    a2 = R[1, 0] - R[0, 1]
    if theta < math.pi - _NEAR_PI:
        if theta < _SMALL_ANGLE:
            t = 0.5 * (1.0 + theta * theta / 6.0)
        else:
            t = 0.5 * theta / math.sin(theta)
        out[0], out[1], out[2] = t * a0, t * a1, t * a2
        return
    scale = theta * theta / (1.0 - cos)
    w = np.empty(3)
    for i in range(3):
        w[i] = math.sqrt(max((R[i, i] - cos) * scale, 0.0))
    a = (a0, a1, a2)
    # The largest component's sign comes from the antisymmetric part (2 sin(theta) w_i, still
    # informative there); the others' relative signs from the symmetric part, R_ij + R_ji ~ 2 w_i w_j
    # near pi, which stays informative at pi itself.
    k = 0
    for i in range(1, 3):
        if w[i] > w[k]:
            k = i
    sign_k = 1.0 if a[k] >= 0.0 else -1.0
    for i in range(3):
        if i == k:
            out[i] = sign_k * w[i]
        else:
            out[i] = (sign_k if R[i, k] + R[k, i] >= 0.0 else -sign_k) * w[i]


@njit(cache=True)
def log6(R: np.ndarray, p: np.ndarray, out: np.ndarray) -> None:  # pragma: no cover - compiled
    r"""Write :math:`\log(R, p) \in \mathbb{R}^6` (linear part first, as a Pinocchio motion) into ``out``.

    :math:`\omega = \log_3 R`, :math:`\theta = \|\omega\|`, and the linear part
    :math:`V(\omega)^{-1} p = \alpha p - \tfrac12\,\omega \times p + \beta\,(\omega \cdot p)\,\omega` with
    :math:`\alpha = \frac{\theta \sin\theta}{2(1 - \cos\theta)}`,
    :math:`\beta = \frac{1}{\theta^2} - \frac{\sin\theta}{2\theta(1 - \cos\theta)}`
    (their Taylor series below :data:`_SMALL_ANGLE`). Reference: ``pinocchio.log6``.
    """
    w = out[3:6]  # the angular part, first (no allocation)
    log3(R, w)
    t2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    theta = math.sqrt(t2)
    if theta < _SMALL_ANGLE:
        alpha = 1.0 - t2 / 12.0 - t2 * t2 / 720.0
        beta = 1.0 / 12.0 + t2 / 720.0
    else:
        st, ct = math.sin(theta), math.cos(theta)
        alpha = theta * st / (2.0 * (1.0 - ct))
        beta = 1.0 / t2 - st / (2.0 * theta * (1.0 - ct))
    wp = w[0] * p[0] + w[1] * p[1] + w[2] * p[2]
    cross = (w[1] * p[2] - w[2] * p[1], w[2] * p[0] - w[0] * p[2], w[0] * p[1] - w[1] * p[0])
    for i in range(3):
        out[i] = alpha * p[i] - 0.5 * cross[i] + beta * wp * w[i]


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

"""The SO(3) logarithm, compiled (reference: Pinocchio's ``log3``)."""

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
    diagonal, :math:`\omega_i^2 = \theta^2 (R_{ii} - \cos\theta) / (1 - \cos\theta)`,
    with the signs of :math:`(R - R^T)^\vee`, as Pinocchio does.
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
    m0 = math.sqrt(max((R[0, 0] - cos) * scale, 0.0))
    m1 = math.sqrt(max((R[1, 1] - cos) * scale, 0.0))
    m2 = math.sqrt(max((R[2, 2] - cos) * scale, 0.0))
    out[0] = m0 if a0 >= 0.0 else -m0
    out[1] = m1 if a1 >= 0.0 else -m1
    out[2] = m2 if a2 >= 0.0 else -m2

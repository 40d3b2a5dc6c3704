r"""The shipped trajectories evaluated in compiled code, from their compiled form (:mod:`wbc.spec`).

Each formula is the one of the class's ``__call__`` in :mod:`wbc.trajectory`,
written in the same order of operations; ``tests/test_trajectory.py``
checks that both agree at random times.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from wbc.spec import (
    CIRCLE_REFERENCE,
    FIGURE_EIGHT_REFERENCE,
    FIXED_REFERENCE,
    LINE_REFERENCE,
    MINIMUM_JERK_REFERENCE,
)


@njit(cache=True)
def evaluate(form: np.ndarray, t: float, out: np.ndarray) -> bool:  # pragma: no cover - compiled
    """Write ``(x, xd, xdd)`` of the reference ``form`` at time ``t`` [s] into ``out[0:9]``.

    Returns ``False`` (``out`` untouched) for kind 0, a reference only Python evaluates.
    """
    kind = int(form[0])
    p = form[4:]
    for i in range(9):
        out[i] = 0.0
    if kind == FIXED_REFERENCE:
        for i in range(3):
            out[i] = p[i]
    elif kind == CIRCLE_REFERENCE:
        r, omega = p[3], 2.0 * math.pi * p[4]
        c, s = math.cos(omega * t), math.sin(omega * t)
        out[0] = p[0] + r * c
        out[1] = p[1] + r * s
        out[2] = p[2]
        out[3] = -r * omega * s
        out[4] = r * omega * c
        out[6] = -r * omega * omega * c
        out[7] = -r * omega * omega * s
    elif kind == LINE_REFERENCE:
        period = p[6]
        phase = (t / period) % 1.0
        if phase < 0.5:
            s, ds = 2.0 * phase, 2.0
        else:
            s, ds = 2.0 - 2.0 * phase, -2.0
        for i in range(3):
            d = p[3 + i] - p[i]
            out[i] = p[i] + s * d
            out[3 + i] = ds / period * d
    elif kind == FIGURE_EIGHT_REFERENCE:
        w, a = 2.0 * math.pi * p[4], p[3]
        s1, c1, s2, c2 = math.sin(w * t), math.cos(w * t), math.sin(2 * w * t), math.cos(2 * w * t)
        out[0] = p[0] + a * s1
        out[1] = p[1] + 0.5 * a * s2
        out[2] = p[2] + 0.0
        out[3] = a * w * c1
        out[4] = a * w * c2
        out[6] = -a * w * w * s1
        out[7] = -2.0 * a * w * w * s2
    elif kind == MINIMUM_JERK_REFERENCE:
        T, t0 = p[6], p[7]
        tau = min(max((t - t0) / T, 0.0), 1.0)
        s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau * tau)
        ds = 30.0 * tau**2 * (1.0 - tau) ** 2 / T
        dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau) / (T * T)
        for i in range(3):
            d = p[3 + i] - p[i]
            out[i] = p[i] + s * d
            out[3 + i] = ds * d
            out[6 + i] = dds * d
    else:
        return False
    for i in range(3):
        out[i] += form[1 + i]
    return True

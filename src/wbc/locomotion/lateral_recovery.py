r"""A biped's recovery from a sideways push: the far foot steps in first, then the near foot steps out.

Pushed sideways, a biped's capture point :math:`\xi` leaves the sole on the
push's side (the *near* sole) over its outer edge. Stepping that foot out at
once (:class:`~wbc.locomotion.step_recovery.StepRecoveryPolicy`'s default)
first moves the CoP :math:`p` onto the *far* sole, a stance away, and over
the shift and swing of duration :math:`T` the capture point runs to
:math:`p + e^{\omega T} (\xi - p)` (:mod:`wbc.locomotion.capture`): on the G1
(a 0.24 m stance, :math:`\omega` 3.8 1/s) a 200 N × 0.1 s push sends it past
any sole its ankle rolls (±15°) hold flat. Instead, without crossing the feet:

1. **Hold**: the near sole carries the CoP at its outer edge, and the
   commanded CoP may go :attr:`LateralRecovery.hold_width` beyond the soles'
   sides: a centroidal moment pivot (CMP) outside them, the CoM's
   acceleration the soles cannot give left to the centroidal angular
   momentum (the upper body rolls: the hip strategy). It holds the capture
   point near the edge for a few tenths of a second.
2. **Step in**: meanwhile the far foot, which carries nothing, steps in
   beside the near sole to :attr:`LateralRecovery.gap` between the soles'
   centres (:func:`step_in`).
3. **Step out**: the near foot steps out towards the capture point (the
   policy's landing, clipped to reach) with the CoP on the far sole, now a
   gap away from it instead of a stance, the CMP again up to
   :attr:`LateralRecovery.cmp_width` beyond its side; the divergence
   :math:`e^{\omega T} (\xi - p)` starts from a distance several times
   smaller.

Then the DCM comes to rest midway between the soles (both ankles back within
their roll), and the CoM is not lowered (a crouch would lean the legs
further sideways). Poses are world ``(x, y, yaw)`` [m, m, rad].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wbc._validation import scalar, vector
from wbc.locomotion.footsteps import Side, compose, relative

__all__ = ["LateralRecovery", "step_in"]


@dataclass(frozen=True)
class LateralRecovery:
    """The sideways push's sequence: hold, the far foot in, the near foot out.

    Attributes:
        gap: The far sole's centre lands this far from the near sole's, across it [m], > 0.
        swing_time: Each of the two steps' swing [s], > 0.
        hold_width: Standing, the commanded CoP may go this far beyond the soles' sides [m], >= 0 (the CMP of the
            hold; along the soles nothing changes).
        cmp_width: Over the two steps, the commanded CoP may go this far beyond the stance sole's sides [m], >= 0.
    """

    gap: float
    swing_time: float
    hold_width: float = 0.0
    cmp_width: float = 0.0

    def __post_init__(self) -> None:
        for name in ("gap", "swing_time"):
            object.__setattr__(self, name, scalar(name, getattr(self, name), minimum=0.0, strict_minimum=True))
        for name in ("hold_width", "cmp_width"):
            object.__setattr__(self, name, scalar(name, getattr(self, name), minimum=0.0))


def step_in(capture: np.ndarray, side: Side, near: np.ndarray, far: np.ndarray, half_width: float,
            gap: float) -> np.ndarray | None:
    """The far foot's landing beside the ``near`` sole, or ``None`` when the push is not sideways past it.

    Args:
        capture: The capture point, shape ``(2,)`` [m].
        side: The near sole's side (the capture point's side of the stance).
        near, far: The soles' poses (x, y, yaw).
        half_width: The near sole's half width [m], > 0: the capture point must be further than this outwards
            of its centre, across it.
        gap: The landing's distance from the near sole's centre across it [m], > 0; wanted only if the soles
            are more than 1 cm further apart than that.

    Returns:
        The far sole's landing pose (its position along the near sole and the near sole's heading kept).
    """
    xi = vector("capture", capture, 2)
    near, far = vector("near", near, 3), vector("far", far, 3)
    half_width = scalar("half_width", half_width, minimum=0.0, strict_minimum=True)
    gap = scalar("gap", gap, minimum=0.0, strict_minimum=True)
    outwards = side.sign * relative(near, np.array([*xi, near[2]]))[1]
    along, across, _ = relative(near, far)
    if outwards <= half_width or -side.sign * across <= gap + 0.01:
        return None
    return compose(near, np.array([along, -side.sign * gap, 0.0]))

r"""Step recovery's choice of step: where to put a foot when the capture point leaves the support.

When the measured capture point :math:`\xi` leaves the support polygon
shrunk by a margin, no CoP the feet can apply stops the robot
(:func:`~wbc.locomotion.lipm.can_stop_without_step`): it must step. During
a swing of duration :math:`T_{sw}` the capture point keeps diverging from
the CoP :math:`p` (by default the support's point closest to it, the CoP
that slows it most):

.. math:: \xi_{td} = p + e^{\omega T_{sw}} (\xi - p).

The step goes to :math:`\xi_{td} + o\,u`, with :math:`u` the unit vector
from the support towards :math:`\xi_{td}` and :math:`o \ge 0` an offset
that puts the capture point strictly inside the new support (between the
feet left behind and the new one; :math:`o = 0` centres a sole on it),
then is clipped to the leg's reach, a disc about the hip's (or the stance
foot's) ground projection. Vectors are world (x, y) [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wbc._validation import scalar, vector
from wbc.exceptions import TaskDefinitionError
from wbc.locomotion.support_polygon import SupportPolygon

__all__ = ["RecoveryStep", "choose_recovery_step"]


@dataclass(frozen=True)
class RecoveryStep:
    """The step recovery's decision.

    Attributes:
        needed: Whether the capture point left the (shrunk) support: a step is needed.
        location: Where to step, shape ``(2,)`` [m] (the clipped target; computed even when not needed).
        capture_point: The capture point predicted at touchdown, shape ``(2,)`` [m].
        clipped: Whether the reach clipped the location (the step may not capture the robot).
    """

    needed: bool
    location: np.ndarray
    capture_point: np.ndarray
    clipped: bool


def choose_recovery_step(
    capture: np.ndarray,
    support: SupportPolygon,
    *,
    reach_center: np.ndarray,
    reach: float,
    margin: float = 0.0,
    offset: float = 0.0,
    omega: float | None = None,
    swing_duration: float = 0.0,
    cop: np.ndarray | None = None,
) -> RecoveryStep:
    r"""Choose the recovery step for the capture point ``capture``.

    Args:
        capture: The measured capture point :math:`\xi`, shape ``(2,)`` [m].
        support: The current support polygon.
        reach_center: The centre of the leg's reach, shape ``(2,)`` [m].
        reach: The reach's radius [m], > 0.
        margin: Distance inside the support the capture point must keep [m], >= 0.
        offset: Step this far beyond the predicted capture point [m], >= 0.
        omega: The pendulum's natural frequency [1/s]; needed when ``swing_duration`` > 0.
        swing_duration: The step's swing :math:`T_{sw}` [s], >= 0 (0: no prediction).
        cop: The CoP held during the swing, shape ``(2,)`` [m]; default the support's closest point.

    Raises:
        TaskDefinitionError: A value out of range, or ``swing_duration`` > 0 without ``omega``.
    """
    xi = vector("capture", capture, 2)
    centre = vector("reach_center", reach_center, 2)
    reach = scalar("reach", reach, minimum=0.0, strict_minimum=True)
    margin = scalar("margin", margin, minimum=0.0)
    offset = scalar("offset", offset, minimum=0.0)
    swing_duration = scalar("swing_duration", swing_duration, minimum=0.0)
    needed = not support.contains(xi, margin)
    if swing_duration > 0.0:
        if omega is None:
            msg = "omega must be given (> 0 [1/s]) when swing_duration > 0, got None"
            raise TaskDefinitionError(msg)
        omega = scalar("omega", omega, minimum=0.0, strict_minimum=True)
        p = support.closest_point(xi) if cop is None else vector("cop", cop, 2)
        xi = p + math.exp(omega * swing_duration) * (xi - p)
    away = xi - support.closest_point(xi)
    if not np.any(away):  # inside (the margin asked for the step): away from the support's centre
        away = xi - np.mean(support.vertices, axis=0)
    norm = float(np.hypot(*away))
    target = xi + (offset * away / norm if norm > 0.0 else 0.0)
    reach_offset = target - centre
    distance = float(np.hypot(*reach_offset))
    clipped = distance > reach
    location = centre + reach_offset * (reach / distance) if clipped else target
    return RecoveryStep(needed, location, xi, clipped)

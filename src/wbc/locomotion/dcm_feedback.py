r"""DCM tracking: the commanded CoP that makes the DCM error decay (Englsberger 2015, eq. 9's law).

With the pendulum's :math:`\dot\xi = \omega (\xi - p)`, the CoP

.. math::

    p_{cmd} = \xi_{ref} - \frac{\dot\xi_{ref}}{\omega}
              + \Big(1 + \frac{k_\xi}{\omega}\Big)(\xi - \xi_{ref})

gives the error :math:`e = \xi - \xi_{ref}` the dynamics
:math:`\dot e = -k_\xi e`. The CoP a robot can apply lies in its support
polygon, so the command is clipped to it (to the polygon's closest point);
the error then decays more slowly, or grows if the support cannot hold the
DCM: that is when a step is needed (:mod:`wbc.locomotion.capture`).
Vectors are world (x, y) [m].
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from wbc._validation import scalar
from wbc.locomotion.support_polygon import SupportPolygon

__all__ = ["DcmFeedback"]


@dataclass(frozen=True)
class DcmFeedback:
    r"""The DCM feedback law.

    Attributes:
        omega: The pendulum's natural frequency :math:`\omega` [1/s], > 0.
        gain: The DCM error's decay rate :math:`k_\xi` [1/s], >= 0.
    """

    omega: float
    gain: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "omega", scalar("omega", self.omega, minimum=0.0, strict_minimum=True))
        object.__setattr__(self, "gain", scalar("gain", self.gain, minimum=0.0))

    def __call__(
        self,
        dcm: np.ndarray,
        dcm_ref: np.ndarray,
        dcm_velocity_ref: np.ndarray,
        support: SupportPolygon | None = None,
    ) -> np.ndarray:
        r"""The commanded CoP, shape ``(2,)`` [m].

        Args:
            dcm: The measured DCM :math:`\xi`, shape ``(2,)`` [m].
            dcm_ref: The reference :math:`\xi_{ref}`, shape ``(2,)`` [m].
            dcm_velocity_ref: The reference :math:`\dot\xi_{ref}`, shape ``(2,)`` [m/s].
            support: The support polygon to clip to; ``None`` for no clip.
        """
        xi, xi_ref, xid_ref = (np.asarray(x, dtype=float)[:2].tolist() for x in (dcm, dcm_ref, dcm_velocity_ref))
        k = 1.0 + self.gain / self.omega  # (on Python floats: the same arithmetic as on the 2-vectors, cheaper)
        p = np.array([r - v / self.omega + k * (x - r) for x, r, v in zip(xi, xi_ref, xid_ref, strict=True)])
        return p if support is None else support.closest_point(p)

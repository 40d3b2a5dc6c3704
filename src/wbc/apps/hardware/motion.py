r"""What a real arm is asked to do: reach the circle from where it stands, then trace it.

A simulation starts on the lab's home; a robot starts wherever it was left.
:class:`LeadInCircle` is a reference with no jump: a minimum-jerk segment from
the flange's start position to the circle's first point (zero velocity at both
ends), then the circle with its angular rate ramped from 0 to :math:`\omega`
over ``ramp`` seconds, so the reference velocity is continuous everywhere.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import scalar, vector
from wbc.trajectory import Circle

if TYPE_CHECKING:
    from wbc.apps.scenario import RunLog

#: Peak speed of the lead-in [m/s]; its duration follows from the distance.
LEAD_IN_SPEED = 0.1

#: Shortest lead-in [s].
LEAD_IN_MIN = 2.0


@dataclass(frozen=True)
class LeadInCircle:
    r"""Minimum-jerk from ``start`` to the circle, then the circle with a ramped rate.

    With :math:`T` = ``lead_in``, :math:`s = t / T` and :math:`d` = circle(0) - start:

    .. math::

        x(t) = x_0 + d\,(10 s^3 - 15 s^4 + 6 s^5), \qquad t < T

    then, with :math:`\tau = t - T` and :math:`R` = ``ramp``, the phase
    :math:`\theta = \omega \tau^2 / (2R)` for :math:`\tau < R` and
    :math:`\theta = \omega (\tau - R/2)` after, on the circle
    :math:`c + r [\cos\theta, \sin\theta, 0]`.

    Attributes:
        circle: The circle traced.
        start: Flange position at t = 0, shape ``(3,)`` [m].
        lead_in: Length of the lead-in [s], > 0.
        ramp: Length of the angular-rate ramp [s], >= 0.
    """

    circle: Circle
    start: np.ndarray
    lead_in: float
    ramp: float = 1.0

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", vector("start", self.start, 3))
        object.__setattr__(self, "lead_in", scalar("lead_in", self.lead_in, minimum=0.0, strict_minimum=True))
        object.__setattr__(self, "ramp", scalar("ramp", self.ramp, minimum=0.0))

    @classmethod
    def from_start(cls, circle: Circle, start: np.ndarray, ramp: float = 1.0) -> LeadInCircle:
        """The lead-in whose peak speed is :data:`LEAD_IN_SPEED` (at least :data:`LEAD_IN_MIN` long)."""
        start = vector("start", start, 3)
        distance = float(np.linalg.norm(circle(0.0)[0] - start))
        return cls(circle, start, max(LEAD_IN_MIN, 1.875 * distance / LEAD_IN_SPEED), ramp)

    @property
    def circle_start(self) -> float:
        """Time the circle is traced at full rate [s]."""
        return self.lead_in + self.ramp

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(x, xd, xdd)`` at time ``t`` [s], each ``(3,)`` [m, m/s, m/s²]."""
        if t < self.lead_in:
            T = self.lead_in
            s = max(t, 0.0) / T
            d = self.circle(0.0)[0] - self.start
            shape = 10 * s**3 - 15 * s**4 + 6 * s**5
            rate = (30 * s**2 - 60 * s**3 + 30 * s**4) / T
            accel = (60 * s - 180 * s**2 + 120 * s**3) / T**2
            return self.start + d * shape, d * rate, d * accel
        omega = 2.0 * math.pi * self.circle.frequency_hz
        tau = t - self.lead_in
        if tau < self.ramp:
            theta, dtheta, ddtheta = omega * tau**2 / (2 * self.ramp), omega * tau / self.ramp, omega / self.ramp
        else:
            theta, dtheta, ddtheta = omega * (tau - self.ramp / 2), omega, 0.0
        c, s_ = math.cos(theta), math.sin(theta)
        r = self.circle.radius
        x = np.array([self.circle.center[0] + r * c, self.circle.center[1] + r * s_, self.circle.center[2]])
        tangent = np.array([-s_, c, 0.0])
        radial = np.array([c, s_, 0.0])
        return x, r * dtheta * tangent, r * ddtheta * tangent - r * dtheta**2 * radial


#: Keys of ``wbc push --json`` that mean something only with a push; a run on a robot has none.
PUSH_ONLY_KEYS = (
    "peak_disp_m", "peak_force_n", "push_force_n", "push_start_s", "push_duration_s", "static_disp_pred_m",
    "peak_sensor_force_n",
)

#: Start-up excluded from the mean tracking error once the circle runs at full rate [s] (the push scenario's 1 s).
SETTLE = 1.0


def circle_metrics(log: RunLog, reference: LeadInCircle) -> dict[str, Any]:
    """The push scenario's figures of a run of :class:`LeadInCircle`, under the same keys where they mean the same.

    ``mean_err_m`` is the mean of :math:`|x - x_d|` from :data:`SETTLE` after
    the circle reaches its full rate to the end (``null`` if the run ends
    before); the keys that need a push (:data:`PUSH_ONLY_KEYS`) are left out.
    """
    metrics = {k: v for k, v in log.metrics().items() if k not in PUSH_ONLY_KEYS}
    window = log.t >= reference.circle_start + SETTLE
    err = log.error
    metrics["mean_err_m"] = float(np.mean(err[window])) if window.any() else float("nan")
    metrics["max_err_m"] = float(np.max(err[window])) if window.any() else float("nan")
    metrics["circle_start_s"] = reference.circle_start
    metrics["error_window_s"] = [reference.circle_start + SETTLE, float(log.t[-1]) if len(log.t) else float("nan")]
    return metrics

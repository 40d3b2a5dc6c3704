r"""The soles' and the pelvis's yaw through a footstep plan: each sole turns over its swing, the pelvis between them.

A sole's yaw is constant while it stands and moves from its lift-off yaw
:math:`\psi_0` to its step's yaw :math:`\psi_1` over the swing
:math:`[t_{lo}, t_{td}]` along the quintic smoothstep

.. math:: \psi(t) = \psi_0 + (\psi_1 - \psi_0)\, s(\tau), \quad s(\tau) = 10\tau^3 - 15\tau^4 + 6\tau^5,
          \quad \tau = \frac{t - t_{lo}}{t_{td} - t_{lo}},

(zero rate and acceleration at both ends; :math:`\psi_1 - \psi_0` taken the
short way, in :math:`[-\pi, \pi)`). The pelvis's yaw is the mean of the two
soles' planned yaws (half their difference from one, so the yaws never wrap
apart): it turns with every step, smoothly, and sits midway between the
feet. Yaws [rad], about z, counter-clockwise positive.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from wbc._validation import scalar
from wbc.exceptions import TaskDefinitionError
from wbc.locomotion.footsteps import Footstep, Side

__all__ = ["YawPlan", "smoothstep", "wrap"]


def wrap(angle: float) -> float:
    """``angle`` [rad] wrapped to [-pi, pi)."""
    return (angle + math.pi) % (2.0 * math.pi) - math.pi


def smoothstep(tau: float) -> tuple[float, float, float]:
    """The quintic :math:`s(\\tau)` clipped to [0, 1] and its first two derivatives in :math:`\\tau`."""
    if tau <= 0.0 or tau >= 1.0:
        return (0.0 if tau <= 0.0 else 1.0), 0.0, 0.0
    s = tau**3 * (10.0 - 15.0 * tau + 6.0 * tau**2)
    ds = 30.0 * tau**2 * (1.0 - tau) ** 2
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    return s, ds, dds


@dataclass(frozen=True)
class YawPlan:
    """Each sole's yaw over time through ``steps`` (in order), from its starting yaw.

    Attributes:
        steps: The footsteps, in the order taken.
        start_yaws: The left and right soles' yaws before the first step [rad].
    """

    steps: tuple[Footstep, ...]
    start_yaws: tuple[float, float]
    _swings: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        left = scalar("start_yaws[0]", self.start_yaws[0])
        right = scalar("start_yaws[1]", self.start_yaws[1])
        object.__setattr__(self, "start_yaws", (left, right))
        for k, step in enumerate(self.steps):
            if not step.t_touchdown > step.t_liftoff:
                msg = f"steps[{k}]: t_touchdown must be after t_liftoff {step.t_liftoff:g} s, got {step.t_touchdown:g}"
                raise TaskDefinitionError(msg)
        # per sole, each swing's lift-off, duration, yaw before it and turn, and the yaw after the last, once
        swings = []
        for side, yaw in zip((Side.LEFT, Side.RIGHT), (left, right), strict=True):
            rows = []
            for step in self.steps:
                if step.side is side:
                    delta = wrap(step.yaw - yaw)
                    rows.append((step.t_liftoff, step.t_touchdown - step.t_liftoff, yaw, delta))
                    yaw += delta
            swings.append((tuple(rows), yaw))
        object.__setattr__(self, "_swings", tuple(swings))

    def sole(self, side: Side, t: float) -> tuple[float, float]:
        """The ``side`` sole's planned yaw [rad] (unwrapped from its start) and yaw rate [rad/s] at ``t`` [s]."""
        rows, final = self._swings[0 if side is Side.LEFT else 1]
        for t_liftoff, T, yaw, delta in rows:
            if t <= t_liftoff:
                return yaw, 0.0
            s, ds, _ = smoothstep((t - t_liftoff) / T)
            if s < 1.0:
                return yaw + delta * s, delta * ds / T
        return final, 0.0

    def heading(self, t: float) -> tuple[float, float]:
        """The pelvis's planned yaw [rad] (the soles' mean) and yaw rate [rad/s] at ``t`` [s]."""
        left, left_rate = self.sole(Side.LEFT, t)
        right, right_rate = self.sole(Side.RIGHT, t)
        return wrap(left + 0.5 * wrap(right - left)), 0.5 * (left_rate + right_rate)

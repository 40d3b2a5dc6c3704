r"""Foothold selection: Raibert's heuristic with a capture-point term (MIT Cheetah 3's choice).

For a foot about to land, with its hip at :math:`p_h` and the base moving at
:math:`v` (commanded :math:`v_{cmd}`), the foothold on the ground is

.. math::

    p = \hat p_h + v_h \frac{T_{st}}{2} + k\,(v - v_{cmd}), \qquad
    k = \sqrt{z_{c} / g} \ \text{by default},

where :math:`v_h = v + \dot\psi\,\hat z \times (p_h - p_b)` is the hip's
velocity (the base's plus the yaw rate's share, :math:`p_b` the base
position), :math:`\hat p_h = p_h + v_h\,t_{td}` the hip predicted at
touchdown, :math:`T_{st}` the stance duration: the foot lands half a stance
ahead of the hip so the hip passes over it at mid-stance (Raibert), and
moves further along the velocity error by the linear inverted pendulum's
capture-point gain (:math:`k = 1/\omega`), which brings the base back to
the commanded velocity.

The horizontal offset :math:`d = p - \hat p_h` is then clipped to the disc
of radius :math:`\min(r_{reach},\ m\,\mu\,h)` about :math:`\hat p_h`:
:math:`r_{reach}` is the leg's reach, and :math:`|d| \le m \mu h` (with
:math:`h` the hip's height above the ground, :math:`\mu` the friction
coefficient and :math:`m \le 1` a margin) keeps the force along the leg,
from the foot to the hip, inside the friction cone. Everything is in the
world frame; the foothold's z is the ground height given.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wbc._validation import scalar

__all__ = ["GRAVITY", "RaibertFoothold"]

#: Standard gravity [m/s²].
GRAVITY = 9.81


@dataclass(frozen=True)
class RaibertFoothold:
    r"""Raibert footholds with a capture-point term, clipped to the leg's reach and the friction cone.

    Attributes:
        com_height: The CoM's height above the ground :math:`z_c` [m], > 0 (sets the default gain).
        gain: The velocity-error gain :math:`k` [s], >= 0; ``None`` for :math:`\sqrt{z_c/g}`.
        reach: Largest horizontal distance from the hip's ground projection [m], > 0.
        friction: Friction coefficient :math:`\mu` [-], > 0; ``inf`` for no friction clip.
        friction_margin: Share :math:`m` of the friction cone used, in (0, 1] [-].
        gravity: Gravity's magnitude [m/s²], > 0.
    """

    com_height: float
    gain: float | None = None
    reach: float = math.inf
    friction: float = math.inf
    friction_margin: float = 0.8
    gravity: float = GRAVITY

    def __post_init__(self) -> None:
        def positive(name: str, value: float) -> float:
            return scalar(name, value, minimum=0.0, strict_minimum=True) if value != math.inf else math.inf

        object.__setattr__(self, "com_height", scalar("com_height", self.com_height, minimum=0.0, strict_minimum=True))
        object.__setattr__(self, "gravity", scalar("gravity", self.gravity, minimum=0.0, strict_minimum=True))
        gain = math.sqrt(self.com_height / self.gravity) if self.gain is None else self.gain
        object.__setattr__(self, "gain", scalar("gain", gain, minimum=0.0))
        object.__setattr__(self, "reach", positive("reach", self.reach))
        object.__setattr__(self, "friction", positive("friction", self.friction))
        margin = scalar("friction_margin", self.friction_margin, minimum=0.0, maximum=1.0, strict_minimum=True)
        object.__setattr__(self, "friction_margin", margin)

    def radius(self, hip_height: float) -> float:
        """The clipping radius about the hip's projection for a hip ``hip_height`` [m] above the ground [m]."""
        friction = self.friction_margin * self.friction * max(hip_height, 0.0) if self.friction != math.inf else math.inf
        return min(self.reach, friction)

    def __call__(
        self,
        hip: np.ndarray,
        velocity: np.ndarray,
        velocity_command: np.ndarray,
        stance_duration: float,
        *,
        ground_height: float = 0.0,
        yaw_rate: float = 0.0,
        base_position: np.ndarray | None = None,
        time_to_touchdown: float = 0.0,
    ) -> np.ndarray:
        r"""The footholds of feet whose hips are at ``hip``.

        Args:
            hip: Hip positions in the world, shape ``(3,)`` or ``(n, 3)`` [m].
            velocity: The base's linear velocity in the world, shape ``(2,)`` or ``(3,)``
                (z ignored) [m/s].
            velocity_command: The commanded base velocity, same shape [m/s].
            stance_duration: The coming stance's duration :math:`T_{st}` [s].
            ground_height: The ground's height under the feet [m].
            yaw_rate: The base's yaw rate :math:`\dot\psi` [rad/s], counter-clockwise positive.
            base_position: The base's position, shape ``(3,)`` [m], the centre the hips turn
                about; ``None`` leaves the yaw-rate term out.
            time_to_touchdown: Time until the foot lands [s]; the hip is predicted there.

        Returns:
            The footholds, shape like ``hip`` [m], world frame, z = ``ground_height``.
        """
        hip = np.asarray(hip, dtype=float)
        if hip.ndim != 1:  # one foothold per hip, each as below
            rows = [self(h, velocity, velocity_command, stance_duration, ground_height=ground_height,
                         yaw_rate=yaw_rate, base_position=base_position, time_to_touchdown=time_to_touchdown)
                    for h in hip.reshape(-1, 3)]
            return np.array(rows).reshape(hip.shape)
        # In floats (the same operations in the same order as on numpy's two-vectors: the same numbers), a
        # walker asks this every control step for each swinging foot.
        hx, hy, hz = hip.tolist()
        vx, vy = np.asarray(velocity, dtype=float)[:2].tolist()
        cx, cy = np.asarray(velocity_command, dtype=float)[:2].tolist()
        yaw_rate, ahead, ground = float(yaw_rate), float(time_to_touchdown), float(ground_height)
        ux, uy = vx, vy  # the hip's velocity
        if base_position is not None:
            bx, by = np.asarray(base_position, dtype=float)[:2].tolist()
            ux, uy = ux + yaw_rate * -(hy - by), uy + yaw_rate * (hx - bx)
        half, gain = 0.5 * stance_duration, float(self.gain)  # type: ignore[arg-type]
        ox, oy = ux * half + gain * (vx - cx), uy * half + gain * (vy - cy)
        radius = self.radius(hz - ground)
        norm = math.sqrt(ox * ox + oy * oy)
        scale = radius / max(norm, 1e-300) if norm > radius else 1.0
        return np.array([hx + ux * ahead + ox * scale, hy + uy * ahead + oy * scale, ground])

r"""The bound's planned pitch: the trunk rocks on the moments of the pair of feet it stands on.

In a bound one pair of feet carries the weight at a time: the rear pair, behind the centre of mass,
while the front pair swings, then the front pair. The weight :math:`m g` on a pair at :math:`x_p` along
the heading from the CoM makes the pitch moment (about the CoM, :math:`+y` of the yawed frame, positive
nose down)

.. math:: M(\tau) = -m g \sum_p s_p(\tau)\, x_p(\tau),

with :math:`s_p` the pair's share of the weight (1 alone, handed over linearly to the pair that
landed across each four-foot phase) and :math:`x_p(\tau) = \bar x_p + v (T_{st}/2 - \sigma_p)` the
pair's place as the body walks over it at :math:`v` (:math:`\sigma_p` the time since it landed,
:math:`T_{st}` its stance). A level trunk cannot carry that moment: the QP gave up the height instead
(docs/walking.md). The single rigid body's pitch and fore-aft dynamics share it,

.. math:: I_{yy} \ddot\theta = \beta M(\tau), \qquad m h \ddot x = (1 - \beta) M(\tau),

(the horizontal force :math:`f_x = m \ddot x` at the CoM's height :math:`h` above the feet makes
:math:`-h f_x`; :math:`\beta` the pitch's share). Over a cycle of period :math:`T` each is
integrated into the zero-mean periodic orbit: :math:`\alpha = \ddot\theta` less its mean (what is
left for the QP's feedback, ``residual_moment``), :math:`\omega = \int \alpha` less its mean,
:math:`\theta = \int \omega` less its mean; likewise the surge :math:`x`. The CoM is first moved
along the heading to the pairs' midpoint (``com_offset``): off it, the weight's moment has a mean
over a cycle that no periodic pitch carries.

:math:`\alpha` is piecewise linear on a grid of the cycle, :math:`\omega` and :math:`\theta` its exact
integrals (piecewise quadratic and cubic), so :math:`\dot\theta = \omega` and :math:`\dot\omega = \alpha`
hold to rounding. :meth:`BoundPitchPlan.entry` is a quintic from rest onto the orbit (planned while
all four feet stand, before the bound), :meth:`BoundPitchPlan.exit` one from a state back to rest.
Pure numpy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wbc._validation import scalar
from wbc.exceptions import TaskDefinitionError
from wbc.locomotion.foothold import GRAVITY
from wbc.locomotion.gait import Gait
from wbc.locomotion.swing import Quintic

__all__ = ["BoundPitchPlan", "plan_bound_pitch", "support_moment"]

#: The front pair's and the rear pair's feet in the quadruped order FL, FR, RL, RR.
FRONT, REAR = (0, 1), (2, 3)


def support_moment(gait: Gait, tau: np.ndarray, front_x: float, rear_x: float, weight: float,
                   speed: float = 0.0) -> np.ndarray:
    """The weight's pitch moment about the CoM [N·m] at ``tau`` [s] of the cycle (module docstring, :math:`M`).

    Args:
        gait: A gait of the front pair and the rear pair (feet FL, FR, RL, RR; each pair's feet together).
        tau: Times since the cycle began [s], shape ``(n,)``.
        front_x, rear_x: The pairs' mean places along the heading from the CoM [m].
        weight: :math:`m g` [N].
        speed: The forward speed [m/s] the body passes over its stance feet at.

    Raises:
        TaskDefinitionError: A pair's feet that do not stand together, or no foot down at some time.
    """
    tau = np.asarray(tau, dtype=float)
    T, stance_time = gait.period, gait.stance_duration
    offsets = np.asarray(gait.offsets)
    for pair in (FRONT, REAR):
        if abs(offsets[pair[0]] - offsets[pair[1]]) > 1e-9:
            msg = f"a bound's pairs lift together: offsets {list(gait.offsets)} split a pair"
            raise TaskDefinitionError(msg)
    phases = np.array([gait.phase(x)[[FRONT[0], REAR[0]]] for x in tau.ravel()]).reshape(*tau.shape, 2)
    swing = 1.0 - gait.duty
    down = phases >= swing - 1e-12
    since = (phases - swing) * T  # the time since each pair landed [s] (in stance)
    until = T - phases * T  # the time to its lift-off [s]
    both = down[..., 0] & down[..., 1]
    if np.any(~down[..., 0] & ~down[..., 1]):
        msg = f"a bound with both pairs in the air (duty {gait.duty:g}) has no support to plan on"
        raise TaskDefinitionError(msg)
    four = max(stance_time - 0.5 * T, 0.0)  # each four-foot phase [s] (offsets half a cycle apart)
    share = down.astype(float)
    if four > 0.0:  # in a four-foot phase, the pair lifting next hands its share over linearly
        leaving = np.where(until[..., 0] < until[..., 1], 0, 1)
        out = np.clip(np.take_along_axis(until, leaving[..., None], -1)[..., 0] / four, 0.0, 1.0)
        share_front = np.where(leaving == 0, out, 1.0 - out)
        share[..., 0] = np.where(both, share_front, share[..., 0])
        share[..., 1] = np.where(both, 1.0 - share_front, share[..., 1])
    places = np.array([front_x, rear_x]) + speed * (0.5 * stance_time - since)
    return -weight * np.sum(share * places, axis=-1)


@dataclass(frozen=True)
class BoundPitchPlan:
    """A periodic pitch and surge orbit over the bound's cycle, from :func:`plan_bound_pitch`.

    Attributes:
        period: The cycle [s].
        t0: A time the cycle begins [s] (the bound's start: the front pair lifts).
        tau: The grid over one cycle ``(n + 1,)`` [s], from 0 to ``period``.
        pitch: :math:`\\theta, \\omega, \\alpha` on the grid ``(n + 1, 3)`` [rad, rad/s, rad/s²].
        surge: The CoM's fore-aft offset, velocity, acceleration on the grid ``(n + 1, 3)`` [m, m/s, m/s²],
            about the nominal path less ``com_offset``.
        com_offset: The constant offset along the heading that puts the CoM at the pairs' midpoint [m].
        residual_moment: The mean of the pitch's share of the moment over a cycle, taken out [N·m].
        moment: The weight's moment on the grid ``(n + 1,)`` [N·m].
    """

    period: float
    t0: float
    tau: np.ndarray
    pitch: np.ndarray
    surge: np.ndarray
    com_offset: float
    residual_moment: float
    moment: np.ndarray

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray]:
        """The pitch ``(theta, omega, alpha)`` and the surge ``(x, v, a)`` at ``t`` [s] (``com_offset`` added to x)."""
        tau = (float(t) - self.t0) % self.period
        h = float(self.tau[1] - self.tau[0])
        k = min(int(tau / h), len(self.tau) - 2)
        s = tau - k * h
        out = []
        for table, offset in ((self.pitch, 0.0), (self.surge, self.com_offset)):
            p, v, a = table[k]
            jerk = (table[k + 1, 2] - a) / h
            out.append(np.array([p + v * s + a * s * s / 2.0 + jerk * s**3 / 6.0 + offset,
                                 v + a * s + jerk * s * s / 2.0, a + jerk * s]))
        return out[0], out[1]

    def entry(self, t_start: float, duration: float) -> tuple[Quintic, Quintic]:
        """Quintics of the pitch and the surge from rest at ``t_start - duration`` onto the orbit at ``t_start``."""
        duration = scalar("duration", duration, minimum=0.0, strict_minimum=True)
        pitch, surge = self(t_start)
        rest = (0.0, 0.0, 0.0)
        return (Quintic.from_boundary(t_start - duration, duration, rest, tuple(pitch)),
                Quintic.from_boundary(t_start - duration, duration, rest, tuple(surge)))

    @staticmethod
    def exit(t: float, duration: float, pitch: np.ndarray, surge: np.ndarray) -> tuple[Quintic, Quintic]:
        """Quintics from the state ``pitch``, ``surge`` (each ``(p, v, a)``) at ``t`` to rest ``duration`` later."""
        duration = scalar("duration", duration, minimum=0.0, strict_minimum=True)
        rest = (0.0, 0.0, 0.0)
        return (Quintic.from_boundary(t, duration, tuple(pitch), rest),
                Quintic.from_boundary(t, duration, tuple(surge), rest))

    @property
    def pitch_excursion(self) -> float:
        """The orbit's largest pitch, :math:`\\max |\\theta|` [rad]."""
        return float(np.max(np.abs(self.pitch[:, 0])))


def _orbit(tau: np.ndarray, accel: np.ndarray) -> tuple[np.ndarray, float]:
    """The zero-mean periodic ``(p, v, a)`` of the piecewise linear ``accel`` on ``tau``, and ``accel``'s mean."""
    h = np.diff(tau)
    T = float(tau[-1] - tau[0])
    mean_a = float(np.sum(h * (accel[:-1] + accel[1:]) / 2.0)) / T
    a = accel - mean_a
    v = np.concatenate([[0.0], np.cumsum(h * (a[:-1] + a[1:]) / 2.0)])
    v -= float(np.sum(h * (v[:-1] + v[1:]) / 2.0 + h**2 * (a[:-1] - a[1:]) / 12.0)) / T  # exact mean
    p = np.concatenate([[0.0], np.cumsum(h * v[:-1] + h**2 * (2.0 * a[:-1] + a[1:]) / 6.0)])
    p -= float(np.sum(h * p[:-1] + h**2 * v[:-1] / 2.0 + h**3 * a[:-1] / 6.0
                      + h**3 * (a[1:] - a[:-1]) / 24.0)) / T
    return np.column_stack([p, v, a]), mean_a


def plan_bound_pitch(gait: Gait, t0: float, front_x: float, rear_x: float, mass: float, inertia: float,
                     height: float, speed: float = 0.0, pitch_share: float = 1.0,
                     samples: int = 2000) -> BoundPitchPlan:
    """The bound's periodic pitch and surge orbit (module docstring).

    Args:
        gait: The bound (front pair and rear pair; :meth:`Gait.bound`).
        t0: A time its cycle begins [s].
        front_x, rear_x: The front and rear pairs' standing places along the heading from the CoM [m],
            front ahead of rear.
        mass: :math:`m` [kg]; inertia: :math:`I_{yy}` about the CoM [kg·m²]; height: :math:`h` [m].
        speed: The forward speed [m/s].
        pitch_share: :math:`\\beta` in [0, 1]: the moment's share carried by the pitch, the rest by the surge.
        samples: Grid intervals over the cycle.

    Raises:
        TaskDefinitionError: A bad number, the front pair not ahead of the rear pair, or a gait not a bound's.
    """
    if not isinstance(gait, Gait) or gait.n_feet != 4:
        msg = f"gait must be a four-foot Gait, got {gait!r}"
        raise TaskDefinitionError(msg)
    t0 = scalar("t0", t0)
    front_x, rear_x = scalar("front_x", front_x), scalar("rear_x", rear_x)
    if not front_x > rear_x:
        msg = f"front_x must be ahead of rear_x {rear_x:g} m, got {front_x:g}"
        raise TaskDefinitionError(msg)
    mass = scalar("mass", mass, minimum=0.0, strict_minimum=True)
    inertia = scalar("inertia", inertia, minimum=0.0, strict_minimum=True)
    height = scalar("height", height, minimum=0.0, strict_minimum=True)
    speed = scalar("speed", speed)
    beta = scalar("pitch_share", pitch_share, minimum=0.0, maximum=1.0)
    if not isinstance(samples, int) or samples < 8:
        msg = f"samples must be an int >= 8, got {samples!r}"
        raise TaskDefinitionError(msg)
    middle = 0.5 * (front_x + rear_x)
    tau = np.linspace(0.0, gait.period, samples + 1)
    moment = support_moment(gait, tau, front_x - middle, rear_x - middle, mass * GRAVITY, speed)
    pitch, mean_alpha = _orbit(tau, beta * moment / inertia)
    surge, _ = _orbit(tau, (1.0 - beta) * moment / (mass * height))
    if not (np.all(np.isfinite(pitch)) and math.isfinite(mean_alpha)):  # (not reached with checked numbers)
        msg = "the pitch plan is not finite"
        raise TaskDefinitionError(msg)
    return BoundPitchPlan(gait.period, t0, tau, pitch, surge, middle, mean_alpha * inertia, moment)

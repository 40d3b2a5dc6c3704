r"""The linear inverted pendulum (Kajita 2001): its natural frequency, its capture point, its solution.

A CoM :math:`c` at a constant height :math:`z_c` above the ground, pushed
by the centre of pressure :math:`p` on the ground, moves in the horizontal
plane as

.. math:: \ddot c = \omega^2 (c - p), \qquad \omega = \sqrt{g / z_c}.

About a fixed CoP the solution is

.. math::

    c(t) = p + (c_0 - p)\cosh \omega t + \frac{\dot c_0}{\omega} \sinh \omega t,

and the capture point (the divergent component of motion, DCM)
:math:`\xi = c + \dot c / \omega` obeys :math:`\dot \xi = \omega (\xi - p)`:
it runs away from the CoP, and the CoM follows it,
:math:`\dot c = \omega (\xi - c)`. The robot can stop without a step iff it
can put its CoP on the capture point, i.e. iff :math:`\xi` lies in its
support polygon (:func:`can_stop_without_step`).

Vectors are the horizontal (x, y) in the world [m]; a trailing z, if given,
is ignored.
"""

from __future__ import annotations

import math

import numpy as np

from wbc._validation import scalar
from wbc.locomotion.foothold import GRAVITY
from wbc.locomotion.support_polygon import SupportPolygon

__all__ = ["can_stop_without_step", "capture_point", "lip_solution", "natural_frequency"]


def natural_frequency(com_height: float, gravity: float = GRAVITY) -> float:
    r"""The pendulum's :math:`\omega = \sqrt{g / z_c}` [1/s].

    Args:
        com_height: The CoM's height above the ground :math:`z_c` [m], > 0.
        gravity: Gravity's magnitude [m/s²], > 0.

    Raises:
        TaskDefinitionError: A value not > 0.
    """
    z = scalar("com_height", com_height, minimum=0.0, strict_minimum=True)
    return math.sqrt(scalar("gravity", gravity, minimum=0.0, strict_minimum=True) / z)


def capture_point(com: np.ndarray, com_velocity: np.ndarray, omega: float) -> np.ndarray:
    r"""The capture point (DCM) :math:`\xi = c + \dot c / \omega`, shape ``(2,)`` [m].

    Args:
        com: The CoM's position, shape ``(2,)`` or ``(3,)`` [m].
        com_velocity: Its velocity, same shape [m/s].
        omega: The pendulum's natural frequency [1/s].
    """
    return np.asarray(com, dtype=float)[:2] + np.asarray(com_velocity, dtype=float)[:2] / omega


def lip_solution(
    com: np.ndarray, com_velocity: np.ndarray, cop: np.ndarray, omega: float, t: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r"""The pendulum's state ``t`` [s] after ``(com, com_velocity)``, its CoP held at ``cop``.

    Args:
        com: Initial CoM position :math:`c_0`, shape ``(2,)`` [m].
        com_velocity: Initial CoM velocity :math:`\dot c_0`, shape ``(2,)`` [m/s].
        cop: The fixed centre of pressure :math:`p`, shape ``(2,)`` [m].
        omega: Natural frequency [1/s].
        t: Elapsed time [s].

    Returns:
        ``(c, c_dot, c_ddot)`` at ``t``, each of shape ``(2,)`` [m, m/s, m/s²].
    """
    c0 = np.asarray(com, dtype=float)[:2]
    v0 = np.asarray(com_velocity, dtype=float)[:2]
    p = np.asarray(cop, dtype=float)[:2]
    ch, sh = math.cosh(omega * t), math.sinh(omega * t)
    c = p + (c0 - p) * ch + v0 / omega * sh
    cd = omega * (c0 - p) * sh + v0 * ch
    return c, cd, omega**2 * (c - p)


def can_stop_without_step(capture: np.ndarray, support: SupportPolygon, margin: float = 0.0) -> bool:
    """Whether the capture point lies in the support polygon, ``margin`` [m] inside its boundary.

    Args:
        capture: The capture point, shape ``(2,)`` [m].
        support: The support polygon (the stance feet's hull).
        margin: Required distance inside the boundary [m], >= 0 (for the CoP's tracking error).
    """
    return support.contains(capture, margin)

r"""Biped footsteps: sole placements from a velocity command, within the legs' reach, feet never crossing.

A sole's pose is ``(x, y, yaw)`` [m, m, rad] in the world, yaw about z,
counter-clockwise positive; x is the walking direction of a sole at yaw 0
and the left foot is at +y of the right one. A step is judged in the frame
of the stance sole (the latest sole of the other side): its forward offset
``dx``, its lateral offset ``dy`` and its relative yaw ``dyaw``
(:meth:`StepLimits.violation`).

Planning from a command :math:`(v_x, v_y, \dot\psi)` (body frame [m/s, m/s,
rad/s]) with steps of duration :math:`T` (touchdown to touchdown): a walking
frame starts midway between the starting soles and advances by
:math:`(v_x T, v_y T, \dot\psi T)` per step, clipped to the limits, in its
own axes; step k puts its sole at the frame's pose offset sideways by
half the nominal separation, then clips it to the limits relative to the
stance sole (and the frame follows a clipped sole). Walking sideways or
turning, the foot on the side of the motion steps first (left for
:math:`v_y > 0`, else :math:`\dot\psi > 0`), so the feet open before they
close and never cross.

Timing: step k lifts off at :math:`t_0 + kT + T_{ds}` and lands at
:math:`t_0 + (k + 1)T`; :func:`dcm_steps` turns the steps into the CoP
sequence of :class:`~wbc.locomotion.dcm.DcmPlan` with the same timing.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np

from wbc._validation import positive_integer, scalar, vector
from wbc.exceptions import TaskDefinitionError

__all__ = ["Footstep", "Side", "StepLimits", "dcm_steps", "plan_footsteps"]


class Side(enum.Enum):
    """A foot's side."""

    LEFT = "left"
    RIGHT = "right"

    @property
    def sign(self) -> float:
        """+1 for the left foot, -1 for the right (its lateral side)."""
        return 1.0 if self is Side.LEFT else -1.0

    @property
    def other(self) -> Side:
        """The other foot."""
        return Side.RIGHT if self is Side.LEFT else Side.LEFT


@dataclass(frozen=True)
class Footstep:
    """One step: the sole it lands and when.

    Attributes:
        side: Which foot steps.
        x: Sole centre's x in the world [m].
        y: Sole centre's y [m].
        yaw: Sole's yaw [rad].
        t_liftoff: When the foot lifts off [s].
        t_touchdown: When it lands [s].
    """

    side: Side
    x: float
    y: float
    yaw: float
    t_liftoff: float
    t_touchdown: float

    @property
    def pose(self) -> np.ndarray:
        """``(x, y, yaw)`` [m, m, rad], shape ``(3,)``."""
        return np.array([self.x, self.y, self.yaw])


def compose(pose: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """``pose ⊕ offset``: ``offset`` (dx, dy, dyaw), in ``pose``'s axes, applied to ``pose`` (x, y, yaw)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    return np.array([pose[0] + c * offset[0] - s * offset[1], pose[1] + s * offset[0] + c * offset[1], pose[2] + offset[2]])


def relative(pose: np.ndarray, other: np.ndarray) -> np.ndarray:
    """``other`` in ``pose``'s frame: ``(dx, dy, dyaw)``, dyaw wrapped to [-pi, pi)."""
    c, s = math.cos(pose[2]), math.sin(pose[2])
    d = other[:2] - pose[:2]
    dyaw = (other[2] - pose[2] + math.pi) % (2 * math.pi) - math.pi
    return np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1], dyaw])


@dataclass(frozen=True)
class StepLimits:
    """Reach limits of a step, in the stance sole's frame.

    Attributes:
        foot_separation: Nominal lateral distance between the soles' centres :math:`w` [m], > 0.
        max_step_length: Largest forward or backward offset ``|dx|`` [m], > 0.
        max_lateral_step: Largest change of the lateral offset from :math:`w`, ``||dy| - w|`` [m], >= 0.
        max_yaw_step: Largest relative yaw ``|dyaw|`` [rad], >= 0.
        min_gap: Smallest lateral offset on the foot's own side [m], in [0, w]: the feet never cross.
    """

    foot_separation: float = 0.2
    max_step_length: float = 0.3
    max_lateral_step: float = 0.1
    max_yaw_step: float = 0.3
    min_gap: float = 0.12

    def __post_init__(self) -> None:
        w = scalar("foot_separation", self.foot_separation, minimum=0.0, strict_minimum=True)
        object.__setattr__(self, "foot_separation", w)
        length = scalar("max_step_length", self.max_step_length, minimum=0.0, strict_minimum=True)
        object.__setattr__(self, "max_step_length", length)
        object.__setattr__(self, "max_lateral_step", scalar("max_lateral_step", self.max_lateral_step, minimum=0.0))
        object.__setattr__(self, "max_yaw_step", scalar("max_yaw_step", self.max_yaw_step, minimum=0.0))
        object.__setattr__(self, "min_gap", scalar("min_gap", self.min_gap, minimum=0.0, maximum=w))

    def violation(self, side: Side, stance: np.ndarray, sole: np.ndarray) -> str | None:
        """Why the ``side`` foot may not land at ``sole`` with the other foot at ``stance``, or ``None``.

        Args:
            side: The stepping foot.
            stance: The stance sole's pose (x, y, yaw) [m, m, rad].
            sole: The landing pose [m, m, rad].
        """
        dx, dy, dyaw = relative(np.asarray(stance, dtype=float), np.asarray(sole, dtype=float))
        lateral = side.sign * dy
        other = side.other.value
        tol = 1e-9
        if lateral < self.min_gap - tol:
            return (f"the {side.value} foot crosses the {other} foot: {lateral:.3g} m to its {side.value}, "
                    f"expected >= min_gap {self.min_gap:g} m")
        if abs(dx) > self.max_step_length + tol:
            return f"step beyond reach: |dx| = {abs(dx):.3g} m, expected <= max_step_length {self.max_step_length:g} m"
        if abs(lateral - self.foot_separation) > self.max_lateral_step + tol:
            return (f"step beyond reach: lateral offset {lateral:.3g} m, expected within max_lateral_step "
                    f"{self.max_lateral_step:g} m of foot_separation {self.foot_separation:g} m")
        if abs(dyaw) > self.max_yaw_step + tol:
            return f"step beyond reach: |dyaw| = {abs(dyaw):.3g} rad, expected <= max_yaw_step {self.max_yaw_step:g} rad"
        return None

    def clip(self, side: Side, stance: np.ndarray, sole: np.ndarray) -> np.ndarray:
        """The pose nearest ``sole`` (per axis, in the stance frame) that passes :meth:`violation`."""
        dx, dy, dyaw = relative(stance, sole)
        w, reach = self.foot_separation, self.max_lateral_step
        lateral = float(np.clip(side.sign * dy, max(self.min_gap, w - reach), w + reach))
        return compose(stance, np.array([
            float(np.clip(dx, -self.max_step_length, self.max_step_length)),
            side.sign * lateral,
            float(np.clip(dyaw, -self.max_yaw_step, self.max_yaw_step)),
        ]))


def plan_footsteps(
    command: np.ndarray,
    n_steps: int,
    *,
    step_duration: float,
    double_support: float = 0.0,
    limits: StepLimits | None = None,
    start_left: np.ndarray | None = None,
    start_right: np.ndarray | None = None,
    first: Side | None = None,
    t0: float = 0.0,
) -> tuple[Footstep, ...]:
    """Plan ``n_steps`` steps for the body-frame command ``(vx, vy, yaw_rate)`` [m/s, m/s, rad/s].

    Args:
        command: The velocity command, shape ``(3,)``.
        n_steps: Number of steps, >= 1.
        step_duration: Touchdown to touchdown :math:`T` [s], > ``double_support``.
        double_support: Both feet down after each touchdown :math:`T_{ds}` [s], >= 0.
        limits: The reach limits; default :class:`StepLimits()`.
        start_left: The left sole's starting pose [m, m, rad]; default ``(0, w/2, 0)``.
        start_right: The right sole's; default ``(0, -w/2, 0)``.
        first: The first foot to step; default the side of the motion (left if neither).
        t0: When the first step's double support begins [s].

    Raises:
        TaskDefinitionError: A value out of range or of the wrong shape.
    """
    limits = StepLimits() if limits is None else limits
    vx, vy, wz = vector("command", command, 3)
    n_steps = positive_integer("n_steps", n_steps)
    T = scalar("step_duration", step_duration, minimum=0.0, strict_minimum=True)
    t_ds = scalar("double_support", double_support, minimum=0.0)
    if t_ds >= T:
        msg = f"double_support must be < step_duration {T:g} s, got {t_ds:g}"
        raise TaskDefinitionError(msg)
    w = limits.foot_separation
    soles = {
        Side.LEFT: vector("start_left", (0.0, w / 2, 0.0) if start_left is None else start_left, 3),
        Side.RIGHT: vector("start_right", (0.0, -w / 2, 0.0) if start_right is None else start_right, 3),
    }
    if first is None:
        first = Side.RIGHT if (vy < 0.0 or (vy == 0.0 and wz < 0.0)) else Side.LEFT
    lateral = min(limits.max_lateral_step, w - limits.min_gap)
    increment = np.array([np.clip(vx * T, -limits.max_step_length, limits.max_step_length),
                          np.clip(vy * T, -lateral, lateral), np.clip(wz * T, -limits.max_yaw_step, limits.max_yaw_step)])
    mean_yaw = math.atan2(sum(math.sin(p[2]) for p in soles.values()), sum(math.cos(p[2]) for p in soles.values()))
    frame = np.append((soles[Side.LEFT][:2] + soles[Side.RIGHT][:2]) / 2, mean_yaw)
    side, steps = first, []
    for k in range(n_steps):
        frame = compose(frame, increment)
        sole = limits.clip(side, soles[side.other], compose(frame, np.array([0.0, side.sign * w / 2, 0.0])))
        frame = compose(sole, np.array([0.0, -side.sign * w / 2, 0.0]))
        soles[side] = sole
        steps.append(Footstep(side, *map(float, sole), t0 + k * T + t_ds, t0 + (k + 1) * T))
        side = side.other
    return tuple(steps)


def dcm_steps(
    steps: tuple[Footstep, ...], start_left: np.ndarray, start_right: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The CoPs a :class:`~wbc.locomotion.dcm.DcmPlan` walks ``steps`` with: ``(initial_cop, cops)``.

    ``cops`` has shape ``(n + 1, 2)`` [m]: during step k's swing the CoP is
    on the stance sole; the last entry is midway between the final soles
    (where the plan comes to rest). ``initial_cop`` (shape ``(2,)``) is
    midway between the starting soles. Give the plan durations
    ``[T] * n + [T_rest]``, ``double_support`` :math:`T_{ds}`, and ``t0`` of
    the steps: the CoP reaches each stance sole when the swing foot lifts off.
    """
    soles = {Side.LEFT: np.asarray(start_left, dtype=float)[:2], Side.RIGHT: np.asarray(start_right, dtype=float)[:2]}
    initial = (soles[Side.LEFT] + soles[Side.RIGHT]) / 2
    cops = []
    for step in steps:
        cops.append(soles[step.side.other].copy())
        soles[step.side] = np.array([step.x, step.y])
    cops.append((soles[Side.LEFT] + soles[Side.RIGHT]) / 2)
    return initial, np.array(cops)

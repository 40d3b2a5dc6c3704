r"""A biped's recovery step: when the capture point leaves the soles, which foot steps, where and when.

The capture point :math:`\xi = c + \dot c / \omega` of the linear inverted
pendulum comes to rest only over a CoP the feet can apply: once it leaves
the support polygon of the soles on the ground (or a ``margin`` inside its
edge), standing still cannot stop the robot and a step is taken at once.

* **Which foot**: the one on the capture point's side of the stance (the
  sign of its lateral offset from the soles' midpoint, in the soles' mean
  heading); the other foot holds the CoP. A step taken right after another
  recovery step (within ``alternate_within``) is the *other* foot's: the
  foot that just landed carries the CoP, and unloading it again would move
  the CoP away from the capture point, onto the far sole, for the whole
  shift and swing (after a lateral push that is the fall). The other foot
  steps towards the capture point as far as ``limits`` let it (never
  crossing: ``min_gap``), as in a sideways walk. With ``lateral``
  (:mod:`~wbc.locomotion.lateral_recovery`) a capture point past a sole's
  outer side makes the far foot step in beside that sole first, the CoP
  held beyond the soles' sides meanwhile, and the near foot then steps out.
* **When**: the weight goes to the stance sole over ``shift_time`` (the
  stepping sole's force ramps to zero), then the foot swings for
  ``swing_time``.
* **Where**: over both, the capture point keeps diverging from the CoP
  :math:`p` held on the stance sole (its point closest to :math:`\xi`), to
  :math:`\xi_{td} = p + e^{\omega (T_{shift} + T_{sw})} (\xi - p)`
  (:func:`~wbc.locomotion.capture.choose_recovery_step`); the sole goes
  there (plus ``offset`` beyond it), parallel to the stance sole, then is
  clipped to ``limits`` in the stance sole's frame
  (:meth:`StepLimits.clip <wbc.locomotion.footsteps.StepLimits.clip>`:
  the leg's reach, and no crossing of the feet).

Poses are world ``(x, y, yaw)`` [m, m, rad].
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wbc._validation import scalar, vector
from wbc.exceptions import TaskDefinitionError
from wbc.locomotion.capture import choose_recovery_step
from wbc.locomotion.footsteps import Footstep, Side, StepLimits, compose, relative
from wbc.locomotion.lateral_recovery import LateralRecovery, step_in
from wbc.locomotion.support_polygon import SupportPolygon

__all__ = ["RecoveryDecision", "StepRecoveryPolicy"]


@dataclass(frozen=True)
class RecoveryDecision:
    """A recovery step decided at ``t``.

    Attributes:
        step: The step (side, landing pose, lift-off and touchdown times).
        capture_at_touchdown: The capture point predicted at touchdown, shape ``(2,)`` [m].
        clipped: Whether the limits moved the landing from the predicted capture point.
        inward: Whether it is the far foot's step in beside the other sole (:attr:`StepRecoveryPolicy.lateral`), not
            aimed at the capture point.
        lateral: Whether it is a step of the sideways push's sequence (the step in, or the step out after it).
    """

    step: Footstep
    capture_at_touchdown: np.ndarray
    clipped: bool
    inward: bool = False
    lateral: bool = False


@dataclass(frozen=True)
class StepRecoveryPolicy:
    """When and where a standing (or walking) biped steps to recover.

    Attributes:
        omega: The pendulum's natural frequency :math:`\\sqrt{g / z_c}` [1/s], > 0.
        limits: The recovery step's reach, in the stance sole's frame.
        half_length, half_width: A sole's half sizes [m], > 0.
        margin: The capture point may come this close to the soles' edge before a step [m], >= 0.
        shift_time: The weight's shift onto the stance sole before lift-off [s], > 0.
        swing_time: The swing [s], > 0.
        offset: Land this far beyond the predicted capture point [m], >= 0.
        close: Whether the other foot then steps beside the landed sole (back to the nominal stance).
        landing_time: After touchdown, the time the landed sole takes to carry the CoP (its force ramp) [s], >= 0:
            the prediction runs to its end.
        crouch: From the first recovery step on, the CoM is held this much lower [m], >= 0 (a long step's reach).
        alternate_within: A step decided this soon after the last recovery step's touchdown [s], >= 0, is the other
            foot's (0: never alternate).
        lateral: The sideways push's sequence (:mod:`wbc.locomotion.lateral_recovery`: hold, the far foot in, the near
            foot out), taken when the capture point leaves a sole over its outer side; ``None``: that foot steps out
            at once. Needs ``alternate_within`` > 0 (the step out is the other foot's).
    """

    omega: float
    limits: StepLimits
    half_length: float
    half_width: float
    margin: float = 0.0
    shift_time: float = 0.1
    swing_time: float = 0.35
    offset: float = 0.0
    close: bool = False
    landing_time: float = 0.0
    crouch: float = 0.0
    alternate_within: float = 0.0
    lateral: LateralRecovery | None = None

    def __post_init__(self) -> None:
        for name in ("omega", "half_length", "half_width", "shift_time", "swing_time"):
            object.__setattr__(self, name, scalar(name, getattr(self, name), minimum=0.0, strict_minimum=True))
        for name in ("margin", "offset", "landing_time", "crouch", "alternate_within"):
            object.__setattr__(self, name, scalar(name, getattr(self, name), minimum=0.0))
        if self.lateral is not None and not isinstance(self.lateral, LateralRecovery):
            msg = f"lateral must be a LateralRecovery or None, got {self.lateral!r}"
            raise TaskDefinitionError(msg)
        if self.lateral is not None and self.alternate_within == 0.0:
            msg = "lateral needs alternate_within > 0 [s] (its step out is the other foot's), got 0"
            raise TaskDefinitionError(msg)

    def sole(self, pose: np.ndarray, widen: float = 0.0) -> SupportPolygon:
        """The sole's rectangle at ``pose``, ``widen`` [m] wider on each side."""
        return SupportPolygon.rectangle(np.asarray(pose[:2], dtype=float), float(pose[2]), self.half_length,
                                        self.half_width + widen)

    def needed(self, capture: np.ndarray, soles: list[np.ndarray], held: bool = False) -> bool:
        """Whether the capture point ``capture`` (2,) is outside the soles on the ground (``soles`` their poses).

        ``held``: the soles as the lateral sequence's hold sees them (``lateral.hold_width`` wider on each side).
        """
        widen = self.lateral.hold_width if held and self.lateral is not None else 0.0
        support = SupportPolygon.union(*(self.sole(p, widen) for p in soles))
        return not support.contains(vector("capture", capture, 2), self.margin)

    def decide(self, t: float, capture: np.ndarray, left: np.ndarray, right: np.ndarray,
               previous: Footstep | None = None, after_inward: bool = False) -> RecoveryDecision | None:
        """The step to take from time ``t`` [s] with both soles down (``left``, ``right`` poses), or ``None``.

        Args:
            t: Now [s].
            capture: The measured capture point, shape ``(2,)`` [m].
            left, right: The soles' poses (x, y, yaw).
            previous: The last recovery step taken, if any: landed within :attr:`alternate_within` of ``t``, the
                other foot steps.
            after_inward: Whether ``previous`` was the lateral sequence's step in (then this is its step out).

        With :attr:`lateral`: a capture point past a sole's outer side makes the far foot step in first
        (:func:`~wbc.locomotion.lateral_recovery.step_in`); while it stays within the hold's wider soles no other
        step is taken.
        """
        xi = vector("capture", capture, 2)
        left, right = vector("left", left, 3), vector("right", right, 3)
        if not self.needed(xi, [left, right]):
            return None
        heading = left[2] + 0.5 * ((right[2] - left[2] + math.pi) % (2 * math.pi) - math.pi)
        middle = np.array([*(0.5 * (left[:2] + right[:2])), heading])
        side = Side.LEFT if relative(middle, np.array([*xi, heading]))[1] >= 0.0 else Side.RIGHT
        t_liftoff = t + self.shift_time
        lateral = self.lateral
        out = False  # the lateral sequence's step out
        if previous is not None and t - previous.t_touchdown <= self.alternate_within:
            side = previous.side.other
            out = after_inward and lateral is not None
        elif lateral is not None:
            near, far = (left, right) if side is Side.LEFT else (right, left)
            pose = step_in(xi, side, near, far, self.half_width, lateral.gap)
            if pose is not None:
                step = Footstep(side.other, *map(float, pose), t_liftoff, t_liftoff + lateral.swing_time)
                return RecoveryDecision(step, xi.copy(), False, inward=True, lateral=True)
            if not self.needed(xi, [left, right], held=True):
                return None  # held by the CMP beyond the soles' sides
        stance = right if side is Side.LEFT else left
        swing = lateral.swing_time if out and lateral is not None else self.swing_time
        landing, predicted, clipped = self.landing(xi, side, stance, self.shift_time + swing)
        step = Footstep(side, *map(float, landing), t_liftoff, t_liftoff + swing)
        return RecoveryDecision(step, predicted, clipped, lateral=out)

    def landing(self, capture: np.ndarray, side: Side, stance: np.ndarray,
                remaining: float) -> tuple[np.ndarray, np.ndarray, bool]:
        """Where the ``side`` foot lands ``remaining`` [s] from now (then :attr:`landing_time`), the other foot at ``stance``.

        Returns the landing pose (parallel to the stance sole, clipped to :attr:`limits`), the capture
        point predicted at touchdown (2,) [m], and whether the limits clipped it. Called again during
        the swing with the measured capture point, it re-targets the step.
        """
        xi = vector("capture", capture, 2)
        stance = vector("stance", stance, 3)
        remaining = scalar("remaining", remaining, minimum=0.0) + self.landing_time
        support = self.sole(stance)
        far = 10.0 * (1.0 + float(np.hypot(*(xi - stance[:2]))))  # the reach is the limits' (clipped below)
        choice = choose_recovery_step(xi, support, reach_center=stance[:2], reach=far, offset=self.offset,
                                      omega=self.omega, swing_duration=remaining)
        wanted = np.array([*choice.location, stance[2]])
        landing = self.limits.clip(side, stance, wanted)
        return landing, choice.capture_point, bool(np.hypot(*(landing[:2] - wanted[:2])) > 1e-9)

    def closing(self, decision: RecoveryDecision, t_liftoff: float) -> Footstep:
        """The step after ``decision``: the other foot next to the landed sole at the nominal separation.

        Args:
            decision: The recovery step.
            t_liftoff: The other foot's lift-off [s]; it swings for :attr:`swing_time`.
        """
        step = decision.step
        side = step.side.other
        target = compose(step.pose, np.array([0.0, side.sign * self.limits.foot_separation, 0.0]))
        return Footstep(side, *map(float, target), t_liftoff, t_liftoff + self.swing_time)

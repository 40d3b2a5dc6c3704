"""The soak's schedule: random pushes and target jumps on the circle (:func:`random_schedule`), and its constants.

See :mod:`wbc.apps.soak` for the scenario and how its pushes are scored.
"""

from __future__ import annotations

import bisect
import itertools
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import scalar, vector
from wbc.apps.scenario import Push
from wbc.exceptions import TaskDefinitionError
from wbc.status import FALLBACK_CHAIN
from wbc.trajectory import Circle

if TYPE_CHECKING:
    from wbc.trajectory import Reference

#: Start-up time before the first event [s].
SETTLE_S = 2.0
#: Quiet gap before each push [s] (uniform).
GAP_RANGE_S = (0.5, 1.5)
#: Push magnitude [N] (uniform).
FORCE_RANGE_N = (10.0, 120.0)
#: Push length [s] (uniform).
PUSH_DURATION_RANGE_S = (0.1, 1.0)
#: Time after a push's end within which the error must come back [s].
RECOVERY_WINDOW_S = 2.0
#: Time the error must stay within the band to count as back [s].
HOLD_S = 0.1
#: Band above the pre-push error level [m].
RECOVERY_TOLERANCE_M = 0.005
#: Window before a push whose mean error is the push's baseline [s].
BASELINE_WINDOW_S = 0.2
#: Pushes below this magnitude count in ``recovered_within_2s`` [N].
RECOVERY_FORCE_BELOW_N = 60.0
#: Probability of a target jump after each push's recovery window.
JUMP_PROBABILITY = 0.5
#: Largest delay of a jump after the recovery window [s] (uniform).
JUMP_DELAY_MAX_S = 0.5
#: Quiet time after a jump before the next push's gap starts [s].
JUMP_SETTLE_S = 2.0
#: Radius of the ball the circle's centre offset is drawn in [m].
JUMP_RADIUS_M = 0.05

#: Fallback levels of :class:`wbc.qp_controller.QPController`, mildest first.
FALLBACK_LEVELS = tuple(rung.value for rung in FALLBACK_CHAIN)


@dataclass(frozen=True)
class TargetJump:
    """The circle's centre moves at once to ``offset`` from its nominal place.

    Attributes:
        time: When [s], >= 0.
        offset: New centre offset in the world, shape ``(3,)`` [m].
    """

    time: float
    offset: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "time", scalar("jump time", self.time, minimum=0.0))
        object.__setattr__(self, "offset", vector("jump offset", self.offset, 3))
        self.offset.setflags(write=False)


class JumpingReference:
    """A reference whose position jumps by a piecewise-constant offset.

    ``x(t) = x_base(t) + offset(t)``, with ``offset(t)`` the offset of the
    last jump at or before ``t`` (zero before the first); velocity and
    acceleration are the base's (a jump is a step in position).

    Args:
        base: The reference that jumps (e.g. the lab's :class:`~wbc.trajectory.Circle`).
        jumps: The jumps, any order.
    """

    def __init__(self, base: Reference, jumps: tuple[TargetJump, ...] | list[TargetJump] = ()) -> None:
        if not callable(base):
            msg = f"base must be a reference, callable as base(t), got {base!r}"
            raise TaskDefinitionError(msg)
        ordered = sorted(jumps, key=lambda j: j.time)
        self.base = base
        self.jumps = tuple(ordered)
        self._times = [j.time for j in ordered]

    def offset(self, t: float) -> np.ndarray:
        """The offset in force at time ``t``, shape ``(3,)`` [m]."""
        i = bisect.bisect_right(self._times, t) - 1
        return self.jumps[i].offset if i >= 0 else np.zeros(3)

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(x, xd, xdd)`` at time ``t`` [m, m/s, m/s²]."""
        x, xd, xdd = self.base(t)
        return x + self.offset(t), xd, xdd

    def __repr__(self) -> str:
        return f"JumpingReference(base={self.base!r}, jumps={len(self.jumps)})"


@dataclass(frozen=True)
class SoakSchedule:
    """The random events of one soak.

    Attributes:
        duration: Simulated time [s], > 0.
        pushes: Pushes in time order, none overlapping another.
        jumps: Target jumps in time order.
        seed: The seed it was drawn from (``None`` if built by hand).

    Raises:
        TaskDefinitionError: Overlapping pushes, or an event outside the run.
    """

    duration: float
    pushes: tuple[Push, ...] = ()
    jumps: tuple[TargetJump, ...] = ()
    seed: int | None = None

    def __post_init__(self) -> None:
        duration = scalar("duration", self.duration, minimum=0.0, strict_minimum=True)
        object.__setattr__(self, "duration", duration)
        pushes = tuple(sorted(self.pushes, key=lambda p: p.start))
        jumps = tuple(sorted(self.jumps, key=lambda j: j.time))
        for a, b in itertools.pairwise(pushes):
            if b.start < a.end:
                msg = f"pushes must not overlap: one from {a.start:g} s to {a.end:g} s, the next from {b.start:g} s"
                raise TaskDefinitionError(msg)
        for p in pushes:
            if p.start >= duration:
                msg = f"push start must be within the run (duration {duration:g} s), got {p.start:g} s"
                raise TaskDefinitionError(msg)
        for j in jumps:
            if j.time >= duration:
                msg = f"jump time must be within the run (duration {duration:g} s), got {j.time:g} s"
                raise TaskDefinitionError(msg)
        object.__setattr__(self, "pushes", pushes)
        object.__setattr__(self, "jumps", jumps)

    def reference(self, base: Reference | None = None) -> JumpingReference:
        """The reference the controller tracks: ``base`` (default the lab's circle) with the jumps."""
        return JumpingReference(Circle() if base is None else base, self.jumps)

    def describe(self) -> dict[str, Any]:
        """The schedule as JSON-ready data."""
        return {
            "seed": self.seed,
            "duration_s": self.duration,
            "pushes": [
                {"start_s": p.start, "duration_s": p.duration, "force_n": p.force.tolist()} for p in self.pushes
            ],
            "jumps": [{"time_s": j.time, "offset_m": j.offset.tolist()} for j in self.jumps],
        }


def random_schedule(duration: float, seed: int) -> SoakSchedule:
    """Draw the soak's schedule (see the module docstring for the rules).

    Args:
        duration: Simulated time [s], > 0.
        seed: Seed of the generator (``numpy.random.default_rng``), >= 0.

    Raises:
        TaskDefinitionError: A bad duration or seed.
    """
    duration = scalar("duration", duration, minimum=0.0, strict_minimum=True)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        msg = f"seed must be a non-negative integer, got {seed!r}"
        raise TaskDefinitionError(msg)
    rng = np.random.default_rng(int(seed))
    pushes: list[Push] = []
    jumps: list[TargetJump] = []
    t = SETTLE_S
    while True:
        start = t + rng.uniform(*GAP_RANGE_S)
        length = rng.uniform(*PUSH_DURATION_RANGE_S)
        direction = rng.normal(size=3)
        direction /= np.linalg.norm(direction)
        magnitude = rng.uniform(*FORCE_RANGE_N)
        t = start + length + RECOVERY_WINDOW_S + HOLD_S
        if t > duration:
            break
        pushes.append(Push(magnitude * direction, start, length))
        if rng.random() < JUMP_PROBABILITY:
            when = t + rng.uniform(0.0, JUMP_DELAY_MAX_S)
            if when >= duration:
                break
            jumps.append(TargetJump(when, _in_ball(rng, JUMP_RADIUS_M)))
            t = when + JUMP_SETTLE_S
    return SoakSchedule(duration, tuple(pushes), tuple(jumps), int(seed))


def _in_ball(rng: np.random.Generator, radius: float) -> np.ndarray:
    """A point drawn uniformly in the ball of ``radius`` around the origin."""
    direction = rng.normal(size=3)
    direction /= np.linalg.norm(direction)
    return radius * rng.random() ** (1.0 / 3.0) * direction



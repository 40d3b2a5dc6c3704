"""A biped's contact schedule from an explicit footstep list: each foot swings over its steps' intervals.

:class:`StepSchedule` is a :class:`~wbc.locomotion.contact_events.ContactSchedule`
(what :class:`~wbc.locomotion.contact_events.ContactEventDetector` expects)
for steps that need not be periodic, such as a recovery step planned at
once: foot ``i`` (0 left, 1 right) is in swing on ``[t_liftoff,
t_touchdown)`` of each of its steps and in stance otherwise; its next
lift-off and touchdown are those of its next step (``inf`` after the last).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from wbc.exceptions import TaskDefinitionError
from wbc.locomotion.footsteps import Footstep, Side

__all__ = ["StepSchedule"]


@dataclass(frozen=True)
class StepSchedule:
    """The contact schedule of ``steps`` for the feet (left, right).

    Attributes:
        steps: The footsteps, in the order taken; a foot's swings must not overlap.
    """

    steps: tuple[Footstep, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "steps", tuple(self.steps))
        for side in Side:
            mine = [s for s in self.steps if s.side is side]
            for a, b in zip(mine, mine[1:], strict=False):
                if b.t_liftoff < a.t_touchdown:
                    msg = (f"the {side.value} foot lifts off at {b.t_liftoff:g} s before its previous step lands "
                           f"({a.t_touchdown:g} s)")
                    raise TaskDefinitionError(msg)
            for s in mine:
                if not s.t_touchdown > s.t_liftoff:
                    msg = f"a {side.value} step lands at {s.t_touchdown:g} s, expected after its lift-off {s.t_liftoff:g} s"
                    raise TaskDefinitionError(msg)

    def _feet(self) -> tuple[list[Footstep], list[Footstep]]:
        return [s for s in self.steps if s.side is Side.LEFT], [s for s in self.steps if s.side is Side.RIGHT]

    def stance(self, t: float) -> np.ndarray:
        """Scheduled stance per foot at ``t`` [s], shape ``(2,)`` bool."""
        return np.array([not any(s.t_liftoff <= t < s.t_touchdown for s in foot) for foot in self._feet()])

    def next_liftoff(self, t: float) -> np.ndarray:
        """The first lift-off per foot strictly after ``t`` [s], shape ``(2,)`` (``inf``: none)."""
        return np.array([min((s.t_liftoff for s in foot if s.t_liftoff > t), default=math.inf) for foot in self._feet()])

    def next_touchdown(self, t: float) -> np.ndarray:
        """The first touchdown per foot strictly after ``t`` [s], shape ``(2,)`` (``inf``: none)."""
        return np.array([min((s.t_touchdown for s in foot if s.t_touchdown > t), default=math.inf)
                         for foot in self._feet()])

    @property
    def t_end(self) -> float:
        """The last touchdown [s] (``-inf`` with no step)."""
        return max((s.t_touchdown for s in self.steps), default=-math.inf)

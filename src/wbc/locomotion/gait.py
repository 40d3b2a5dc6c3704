r"""Periodic gaits: which foot swings when, as a phase per foot.

Convention (one for every gait of the package). A gait of period :math:`T`
[s], duty factor :math:`d \in (0, 1]` and per-foot offsets
:math:`o_i \in [0, 1)` gives foot :math:`i`, at the time :math:`\tau` [s]
since the gait's cycle began, the phase

.. math:: \varphi_i(\tau) = \operatorname{frac}(\tau / T - o_i) \in [0, 1).

The foot **lifts off at phase 0**: it swings for :math:`\varphi_i \in [0, 1 - d)`
and stands for :math:`\varphi_i \in [1 - d, 1)`. So :math:`o_i` is the share
of the cycle at which foot :math:`i` lifts off, and its touchdown comes
:math:`(1 - d) T` later. A gait whose every swing lies inside one cycle
(:math:`o_i \le d` for every foot) has a *clean boundary*: no foot is in the
air when a cycle begins or ends, which is where :class:`GaitSchedule
<wbc.locomotion.gait_schedule.GaitSchedule>` switches gaits. Every
constructor below builds gaits with clean boundaries.

The quadruped constructors use the Go2's foot order ``FL_foot, FR_foot,
RL_foot, RR_foot`` (:data:`QUADRUPED_FEET`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from wbc._validation import scalar
from wbc.exceptions import TaskDefinitionError

__all__ = ["BIPED_FEET", "QUADRUPED_FEET", "Gait"]

#: The quadruped foot order of the constructors (the Go2's foot links).
QUADRUPED_FEET = ("FL_foot", "FR_foot", "RL_foot", "RR_foot")
#: Phases closer than this to an event count as at the event [-] (a share of the cycle).
PHASE_TOLERANCE = 1e-9
#: The biped foot order of :meth:`Gait.biped_walk`.
BIPED_FEET = ("left", "right")


@dataclass(frozen=True)
class Gait:
    """A periodic gait: period, duty factor and each foot's lift-off phase.

    Attributes:
        name: A label (``"trot"``, ``"walk"``, ...).
        period: Duration of one cycle [s], > 0.
        duty: Share of the cycle each foot is in stance, in (0, 1]; 1 is standing.
        offsets: Per foot, the share of the cycle at which it lifts off, each in [0, 1),
            shape ``(n_feet,)`` (a tuple).
        feet: The feet's names, ``n_feet`` distinct strings, in the order of ``offsets``.
    """

    name: str
    period: float
    duty: float
    offsets: tuple[float, ...]
    feet: tuple[str, ...]

    def __post_init__(self) -> None:
        object.__setattr__(self, "period", scalar("period", self.period, minimum=0.0, strict_minimum=True))
        object.__setattr__(self, "duty", scalar("duty", self.duty, minimum=0.0, maximum=1.0, strict_minimum=True))
        feet = tuple(self.feet) if not isinstance(self.feet, str) else (self.feet,)
        if not feet or not all(isinstance(f, str) and f for f in feet) or len(set(feet)) != len(feet):
            msg = f"feet must be one or more distinct non-empty names, got {list(feet)!r}"
            raise TaskDefinitionError(msg)
        offsets = np.atleast_1d(np.asarray(self.offsets, dtype=object))
        if offsets.ndim != 1 or offsets.shape[0] != len(feet):
            msg = f"offsets must have one entry per foot, shape ({len(feet)},), got {list(offsets)!r}"
            raise TaskDefinitionError(msg)
        checked = tuple(scalar(f"offsets[{i}]", o, minimum=0.0) for i, o in enumerate(offsets))
        for i, o in enumerate(checked):
            if o >= 1.0:
                msg = f"offsets[{i}] must be in [0, 1), got {o:g}"
                raise TaskDefinitionError(msg)
        object.__setattr__(self, "offsets", checked)
        object.__setattr__(self, "feet", feet)

    @property
    def n_feet(self) -> int:
        """Number of feet."""
        return len(self.feet)

    @property
    def swing_duration(self) -> float:
        """Each foot's swing, :math:`(1 - d) T` [s] (0 when standing)."""
        return (1.0 - self.duty) * self.period

    @property
    def stance_duration(self) -> float:
        """Each foot's stance, :math:`d T` [s]."""
        return self.duty * self.period

    @property
    def clean_boundary(self) -> bool:
        """Whether no swing crosses a cycle boundary (every offset <= duty): the gait can be switched."""
        return all(o <= self.duty + PHASE_TOLERANCE for o in self.offsets)

    def phase(self, tau: float) -> np.ndarray:
        """Each foot's phase at ``tau`` [s] since a cycle began, shape ``(n_feet,)``, in [0, 1)."""
        phase = np.mod(tau / self.period - np.asarray(self.offsets), 1.0)
        return np.where(phase >= 1.0 - PHASE_TOLERANCE, 0.0, phase)  # an event rounded below counts as at t

    def stance(self, tau: float) -> np.ndarray:
        """Each foot's stance flag at ``tau`` [s] since a cycle began, shape ``(n_feet,)`` bool."""
        # :meth:`phase`'s arithmetic on Python floats (a few feet, each control step); ``%`` is ``np.mod``'s
        x, low = tau / self.period, 1.0 - self.duty - PHASE_TOLERANCE
        phases = [(x - offset) % 1.0 for offset in self.offsets]
        return np.array([(0.0 if p >= 1.0 - PHASE_TOLERANCE else p) >= low for p in phases], dtype=bool)

    # --- constructors ------------------------------------------------------------------------

    @classmethod
    def stand(cls, feet: Any = QUADRUPED_FEET, period: float = 1.0) -> Gait:
        """All feet in stance, always (duty 1); ``period`` [s] only sets where cycles begin."""
        return cls("stand", period, 1.0, (0.0,) * len(tuple(feet)), tuple(feet))

    @classmethod
    def trot(cls, period: float = 0.5, duty: float = 0.5) -> Gait:
        """Diagonal pairs FL+RR then FR+RL, offsets (0, 0.5, 0.5, 0); ``duty`` in [0.5, 1) [-]."""
        return cls("trot", period, _paired_duty("trot", duty), (0.0, 0.5, 0.5, 0.0), QUADRUPED_FEET)

    @classmethod
    def pace(cls, period: float = 0.5, duty: float = 0.5) -> Gait:
        """Lateral pairs FL+RL then FR+RR, offsets (0, 0.5, 0, 0.5); ``duty`` in [0.5, 1) [-]."""
        return cls("pace", period, _paired_duty("pace", duty), (0.0, 0.5, 0.0, 0.5), QUADRUPED_FEET)

    @classmethod
    def bound(cls, period: float = 0.4, duty: float = 0.5) -> Gait:
        """Front pair then rear pair, offsets (0, 0, 0.5, 0.5); ``duty`` in [0.5, 1) [-]."""
        return cls("bound", period, _paired_duty("bound", duty), (0.0, 0.0, 0.5, 0.5), QUADRUPED_FEET)

    @classmethod
    def walk(cls, period: float = 1.0, duty: float = 0.75) -> Gait:
        """One foot at a time, FL, RR, FR, RL (the crawl's cycle RL, FL, RR, FR started at FL).

        Each foot lifts a quarter cycle after the previous one; with
        ``duty`` >= 0.75 there are always three feet on the ground, and a
        rear foot lifts just before the front foot of its side, so the
        front foot never lands where the rear foot stands. The cycle starts
        with FL and ends with RL's touchdown, so a switch to or from
        :meth:`trot` at a cycle boundary lifts no foot at the instant it lands.

        Args:
            period: Cycle [s], > 0.
            duty: Stance share in [0.75, 1) [-].
        """
        duty = scalar("duty", duty, minimum=0.75)
        if duty >= 1.0:
            msg = f"duty of a walk must be in [0.75, 1), got {duty:g}"
            raise TaskDefinitionError(msg)
        return cls("walk", period, duty, (0.0, 0.5, 0.75, 0.25), QUADRUPED_FEET)

    @classmethod
    def biped_walk(cls, period: float = 1.2, duty: float = 0.6, feet: Any = BIPED_FEET) -> Gait:
        """Alternating steps of two feet, the first lifting at phase 0, the second half a cycle later.

        Args:
            period: One stride (two steps) [s], > 0.
            duty: Stance share in (0.5, 1) [-]: above one half so the feet overlap
                in double support for ``(duty - 0.5) * period`` [s] at each step.
            feet: The two feet's names, e.g. ``("left_ankle_roll_link", "right_ankle_roll_link")``.
        """
        duty = scalar("duty", duty, minimum=0.5, strict_minimum=True)
        if duty >= 1.0:
            msg = f"duty of a biped walk must be in (0.5, 1), got {duty:g}"
            raise TaskDefinitionError(msg)
        feet = tuple(feet)
        if len(feet) != 2:
            msg = f"feet of a biped walk must be two names, got {list(feet)!r}"
            raise TaskDefinitionError(msg)
        return cls("biped_walk", period, duty, (0.0, 0.5), feet)


def _paired_duty(name: str, duty: Any) -> float:
    """A paired gait's duty in [0.5, 1): each pair's swing fits in its half cycle (a clean boundary)."""
    duty = scalar("duty", duty, minimum=0.5)
    if duty >= 1.0:
        msg = f"duty of a {name} must be in [0.5, 1), got {duty:g}"
        raise TaskDefinitionError(msg)
    return duty

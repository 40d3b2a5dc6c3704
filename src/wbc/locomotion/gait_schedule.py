r"""A gait schedule: the gait in force over time, its contact schedule, and gait switches.

:class:`GaitSchedule` holds a sequence of segments, each a :class:`Gait`
started at a time; the first starts at the schedule's ``start`` time and
the last runs forever. :meth:`GaitSchedule.request` appends a switch.

Switching. A switch asked for at time :math:`t` takes effect at the first
cycle boundary of the gait in force at :math:`t` that is at or after
:math:`t`; the new gait starts its own cycle there (its phase 0). Both
gaits must have clean boundaries (:attr:`Gait.clean_boundary`: no swing
crosses a cycle boundary), so at the switch every foot is on the ground or
just touching down: **a swing is never cut short**. A foot that touches down
at the switch and lifts off at the new gait's phase 0 goes straight into
its next swing (a stance of zero length): trot <-> walk avoids it (the walk
starts with FL, in stance at the end of a trot cycle), trot -> pace or
bound does not (one foot of each new pair lands at the switch); go through
:meth:`Gait.stand` for a cycle to avoid it. A new request supersedes any switch still
pending after its own time.

Before ``start`` the first gait is extended backwards periodically.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from wbc._validation import scalar
from wbc.exceptions import TaskDefinitionError
from wbc.locomotion.gait import PHASE_TOLERANCE, Gait

__all__ = ["GaitSchedule"]

_EPS = 1e-9  # [s] events closer than this to t count as at t


class GaitSchedule:
    """The gait in force at every time, and each foot's stance, phases and next events.

    Args:
        gait: The gait from ``start`` on; it must have a clean boundary.
        start: The time its first cycle begins [s].

    Raises:
        TaskDefinitionError: ``gait`` is not a :class:`Gait`, has no clean boundary, or
            ``start`` is not finite.
    """

    def __init__(self, gait: Gait, start: float = 0.0) -> None:
        _check_gait("gait", gait)
        self._starts: list[float] = [scalar("start", start)]
        self._gaits: list[Gait] = [gait]

    @property
    def feet(self) -> tuple[str, ...]:
        """The feet's names, in the order of every per-foot array."""
        return self._gaits[0].feet

    @property
    def segments(self) -> tuple[tuple[float, Gait], ...]:
        """The ``(start [s], gait)`` pairs, in time order (the last runs forever)."""
        return tuple(zip(self._starts, self._gaits, strict=True))

    def request(self, gait: Gait, t: float) -> float:
        """Switch to ``gait`` at the first cycle boundary at or after ``t`` [s].

        Args:
            gait: The new gait, with the same feet in the same order, and a clean boundary.
            t: When the switch is asked for [s].

        Returns:
            The time the new gait starts [s].

        Raises:
            TaskDefinitionError: Another set of feet, no clean boundary, or ``t`` not finite.
        """
        _check_gait("gait", gait)
        t = scalar("t", t)
        if gait.feet != self.feet:
            msg = f"gait must have the feet {list(self.feet)!r}, got {list(gait.feet)!r}"
            raise TaskDefinitionError(msg)
        while len(self._starts) > 1 and self._starts[-1] > t + _EPS:  # supersede pending switches
            self._starts.pop()
            self._gaits.pop()
        start, current = self._starts[-1], self._gaits[-1]
        switch = start + max(0, math.ceil((t - start) / current.period - PHASE_TOLERANCE)) * current.period
        if switch <= start + _EPS:  # at the segment's own start: the new gait replaces it
            self._gaits[-1] = gait
            return start
        self._starts.append(switch)
        self._gaits.append(gait)
        return switch

    def _segment(self, t: float) -> int:
        return max(0, int(np.searchsorted(np.asarray(self._starts), t + _EPS, side="right")) - 1)

    def gait(self, t: float) -> Gait:
        """The gait in force at ``t`` [s]."""
        return self._gaits[self._segment(t)]

    def phase(self, t: float) -> np.ndarray:
        """Each foot's gait phase at ``t`` [s], shape ``(n_feet,)``, in [0, 1) (lift-off at 0)."""
        k = self._segment(t)
        return self._gaits[k].phase(t - self._starts[k])

    def stance(self, t: float) -> np.ndarray:
        """Each foot's scheduled stance at ``t`` [s], shape ``(n_feet,)`` bool."""
        k = self._segment(t)
        return self._gaits[k].stance(t - self._starts[k])

    def swing_phase(self, t: float) -> np.ndarray:
        """Progress through the swing, shape ``(n_feet,)``: 0 at lift-off to 1 at touchdown, NaN in stance."""
        gait = self.gait(t)
        progress = self.phase(t) / max(1.0 - gait.duty, 1e-300)
        return np.where(self.stance(t), np.nan, np.clip(progress, 0.0, 1.0))

    def stance_phase(self, t: float) -> np.ndarray:
        """Progress through the stance, shape ``(n_feet,)``: 0 at touchdown to 1 at lift-off, NaN in swing."""
        gait = self.gait(t)
        progress = (self.phase(t) - (1.0 - gait.duty)) / gait.duty
        progress = np.where(gait.duty >= 1.0, self.phase(t), progress)  # standing: the cycle's progress
        return np.where(self.stance(t), np.clip(progress, 0.0, 1.0), np.nan)

    def swing_duration(self, t: float) -> float:
        """The swing duration of the gait in force at ``t`` [s]."""
        return self.gait(t).swing_duration

    def stance_duration(self, t: float) -> float:
        """The stance duration of the gait in force at ``t`` [s]."""
        return self.gait(t).stance_duration

    def next_liftoff(self, t: float) -> np.ndarray:
        """Each foot's first lift-off strictly after ``t`` [s], shape ``(n_feet,)``; ``inf`` if none."""
        return self._next_event(t, touchdown=False)

    def next_touchdown(self, t: float) -> np.ndarray:
        """Each foot's first touchdown strictly after ``t`` [s], shape ``(n_feet,)``; ``inf`` if none."""
        return self._next_event(t, touchdown=True)

    def _next_event(self, t: float, touchdown: bool) -> np.ndarray:
        out = np.full(len(self.feet), np.inf)
        first = self._segment(t)
        for k in range(first, len(self._gaits)):
            gait, start = self._gaits[k], self._starts[k]
            if gait.duty >= 1.0:
                continue
            end = self._starts[k + 1] if k + 1 < len(self._starts) else np.inf
            period = gait.period
            # events at start + (n + shift) T: lift-offs at the offsets, touchdowns one swing later
            shift = np.asarray(gait.offsets) + (1.0 - gait.duty if touchdown else 0.0)
            if k == first:  # strictly after t
                n = np.floor((t - start) / period - shift + PHASE_TOLERANCE) + 1.0
            elif touchdown:  # strictly after the start: a touchdown there ends the previous segment's swing
                n = np.floor(-shift + PHASE_TOLERANCE) + 1.0
            else:  # a lift-off at the start belongs to this segment
                n = np.ceil(-shift - PHASE_TOLERANCE)
            times = start + (n + shift) * period
            inside = times <= end + _EPS if touchdown else times < end - _EPS
            out = np.where(np.isinf(out) & inside, times, out)
            if np.all(np.isfinite(out)):
                break
        return out


def _check_gait(name: str, gait: Any) -> None:
    if not isinstance(gait, Gait):
        msg = f"{name} must be a Gait, got {gait!r}"
        raise TaskDefinitionError(msg)
    if not gait.clean_boundary:
        swinging = [f for f, o in zip(gait.feet, gait.offsets, strict=True) if o > gait.duty + PHASE_TOLERANCE]
        msg = (
            f"{name} {gait.name!r} must have a clean cycle boundary (every offset <= duty {gait.duty:g}), "
            f"got feet {swinging} swinging across it"
        )
        raise TaskDefinitionError(msg)

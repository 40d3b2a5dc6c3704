"""Touchdown and lift-off as events from measurements, with the schedule as the expectation.

Each foot runs a state machine (:class:`ContactState`), advanced once per
control step by :meth:`ContactEventDetector.update` with the time and each
foot's measured normal force [N], height above the ground [m] and vertical
velocity [m/s]:

* ``STANCE``: the contact is active; its normal-force upper-bound scale
  ramps up to 1 after a touchdown. When the scheduled lift-off is one ramp
  away, the foot goes to
* ``LIFTING``: the scale ramps down to 0 (by at most one step's share,
  ``dt / ramp_time``, per step), then the contact is removed:
* ``SWING``: no contact. Touchdown is detected when the normal force exceeds
  ``force_threshold``, or the foot is within ``height_tolerance`` of the
  ground moving slowly (``|ż| <= speed_tolerance``). Detected before the
  scheduled touchdown (an early touchdown), it is accepted once
  ``min_swing_share`` of the scheduled swing has passed and the foot is in
  ``STANCE`` at once. When the schedule says stance and nothing is detected
  (a late touchdown) the foot is
* ``DESCENDING``: still in swing, the swing task should extend its
  trajectory downwards (:meth:`SwingTrajectory.retarget
  <wbc.locomotion.swing.SwingTrajectory.retarget>`), until touchdown is
  detected.

A foot in ``STANCE`` lifts at the first scheduled lift-off after its
touchdown, whether it landed early, on time or late. The QP's contact is
active in ``STANCE`` and ``LIFTING``, with its normal force bounded by
``force_scale * f_max`` (and the minimum normal force relaxed to 0 while
the scale is below 1).
"""

from __future__ import annotations

import enum
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from wbc._validation import readonly, scalar
from wbc.exceptions import TaskDefinitionError

__all__ = ["ContactEventDetector", "ContactEvents", "ContactSchedule", "ContactState"]


class ContactState(enum.Enum):
    """A foot's contact state."""

    STANCE = "stance"
    LIFTING = "lifting"
    SWING = "swing"
    DESCENDING = "descending"


class ContactSchedule(Protocol):
    """The expectation: :class:`~wbc.locomotion.gait_schedule.GaitSchedule` is one."""

    def stance(self, t: float) -> np.ndarray:
        """Scheduled stance per foot at ``t`` [s], shape ``(n_feet,)`` bool."""
        ...

    def next_liftoff(self, t: float) -> np.ndarray:
        """First scheduled lift-off per foot strictly after ``t`` [s], shape ``(n_feet,)``."""
        ...

    def next_touchdown(self, t: float) -> np.ndarray:
        """First scheduled touchdown per foot strictly after ``t`` [s], shape ``(n_feet,)``."""
        ...


@dataclass(frozen=True)
class ContactEvents:
    """The detector's output at one step (per-foot arrays of shape ``(n_feet,)``, read-only).

    Attributes:
        t: The step's time [s].
        state: Each foot's :class:`ContactState`.
        force_scale: The normal-force upper bound's scale, in [0, 1] [-].
        active: Whether the contact is in the QP (``STANCE`` or ``LIFTING``).
        early_touchdowns: Touchdowns so far more than the timing tolerance before the scheduled time, per foot.
        late_touchdowns: Touchdowns so far more than it after (from ``DESCENDING``), per foot.
        touchdown_times: The measured touchdown times so far, a tuple per foot [s].
        liftoff_times: The lift-off times so far (the ramp's end), a tuple per foot [s].
        touchdown_offsets: Each measured touchdown's time less its scheduled time so far, a tuple per foot [s]
            (negative: early).
    """

    t: float
    state: tuple[ContactState, ...]
    force_scale: np.ndarray
    active: np.ndarray
    early_touchdowns: np.ndarray
    late_touchdowns: np.ndarray
    touchdown_times: tuple[tuple[float, ...], ...]
    liftoff_times: tuple[tuple[float, ...], ...]
    touchdown_offsets: tuple[tuple[float, ...], ...] = ()


class ContactEventDetector:
    """Per-foot contact state machines driven by measurements, expecting ``schedule``.

    Args:
        schedule: The contact schedule (stance, next lift-off, next touchdown per foot).
        t0: The first step's time [s]; each foot starts in the schedule's state there.
        ramp_time: Time for the force bound to ramp between 0 and 1 [s], >= 0.
        force_threshold: Normal force above which a foot is in contact [N], > 0.
        height_tolerance: Height above the ground within which a slow foot is in contact [m], >= 0.
        speed_tolerance: Largest ``|ż|`` of such a foot [m/s], >= 0.
        min_swing_share: Share of the scheduled swing before which no touchdown is accepted, in [0, 1].
        timing_tolerance: A touchdown counts as early (late) when it comes more than this before (after)
            its scheduled time [s], >= 0. A swing that ends at rest on the ground spends its last few
            milliseconds within a fraction of a millimetre of it, where the contact's softness and the
            swing's tracking error decide the first touch: within that window "early" and "late" say
            nothing about the gait.
    """

    def __init__(
        self,
        schedule: ContactSchedule,
        t0: float = 0.0,
        *,
        ramp_time: float = 0.02,
        force_threshold: float = 20.0,
        height_tolerance: float = 0.005,
        speed_tolerance: float = 0.05,
        min_swing_share: float = 0.5,
        timing_tolerance: float = 0.0,
    ) -> None:
        for method in ("stance", "next_liftoff", "next_touchdown"):
            if not callable(getattr(schedule, method, None)):
                msg = f"schedule must have stance, next_liftoff and next_touchdown methods, got {schedule!r}"
                raise TaskDefinitionError(msg)
        self._schedule = schedule
        self._ramp = scalar("ramp_time", ramp_time, minimum=0.0)
        self._force = scalar("force_threshold", force_threshold, minimum=0.0, strict_minimum=True)
        self._height = scalar("height_tolerance", height_tolerance, minimum=0.0)
        self._speed = scalar("speed_tolerance", speed_tolerance, minimum=0.0)
        self._share = scalar("min_swing_share", min_swing_share, minimum=0.0, maximum=1.0)
        self._tolerance = scalar("timing_tolerance", timing_tolerance, minimum=0.0)
        t0 = scalar("t0", t0)
        stance = np.asarray(schedule.stance(t0), dtype=bool)
        n = stance.shape[0]
        self._t = t0
        self._state = [ContactState.STANCE if s else ContactState.SWING for s in stance]
        # per foot, Python lists (a few feet, updated each control step: numpy's per-element access costs more)
        self._scale = stance.astype(float).tolist()
        self._lift_at = np.asarray(schedule.next_liftoff(t0), dtype=float).tolist()  # a stance foot's lift-off
        self._swing_from = [t0] * n  # a swinging foot's lift-off and scheduled touchdown
        self._land_at = np.asarray(schedule.next_touchdown(t0), dtype=float).tolist()
        self._early, self._late = [0] * n, [0] * n
        self._touchdowns: list[list[float]] = [[] for _ in range(n)]
        self._liftoffs: list[list[float]] = [[] for _ in range(n)]
        self._offsets: list[list[float]] = [[] for _ in range(n)]
        self._times: tuple | None = None  # the events' tuples of times, made again after an event

    def update(
        self, t: float, normal_force: np.ndarray, height: np.ndarray, vertical_velocity: np.ndarray
    ) -> ContactEvents:
        """Advance every foot to time ``t`` [s] with this step's measurements.

        Args:
            t: The step's time [s], not before the previous step's.
            normal_force: Each foot's measured normal force, shape ``(n_feet,)`` [N].
            height: Each foot's height above the ground, shape ``(n_feet,)`` [m].
            vertical_velocity: Each foot's vertical velocity, shape ``(n_feet,)`` [m/s], up positive.

        Raises:
            TaskDefinitionError: ``t`` before the previous step.
        """
        if t < self._t:
            msg = f"t must not go back in time (previous step {self._t:.6g} s), got {t:.6g} s"
            raise TaskDefinitionError(msg)
        dt, self._t = t - self._t, t
        rate = np.inf if self._ramp == 0.0 else dt / self._ramp
        n = len(self._state)
        force, z, zd = (np.broadcast_to(a, (n,)).tolist() if a.shape != (n,) else a.tolist()  # (a scalar for all)
                        for a in (np.asarray(x, dtype=float) for x in (normal_force, height, vertical_velocity)))
        contact = [f > self._force or (h <= self._height and abs(w) <= self._speed) for f, h, w in zip(force, z, zd)]
        scheduled = np.asarray(self._schedule.stance(t), dtype=bool).tolist()
        for i, state in enumerate(self._state):
            if state is ContactState.STANCE:
                self._scale[i] = min(1.0, self._scale[i] + rate)
                if t >= self._lift_at[i] - self._ramp * self._scale[i]:
                    state = ContactState.LIFTING
            elif state in (ContactState.SWING, ContactState.DESCENDING):
                share = (t - self._swing_from[i]) / max(self._land_at[i] - self._swing_from[i], 1e-12)
                if contact[i] and (scheduled[i] or state is ContactState.DESCENDING or share >= self._share):
                    offset = t - self._land_at[i]
                    self._early[i] += int(not scheduled[i] and state is ContactState.SWING
                                          and offset < -self._tolerance)
                    self._late[i] += int(state is ContactState.DESCENDING and offset > self._tolerance)
                    self._touchdowns[i].append(t)
                    self._offsets[i].append(float(offset))
                    self._lift_at[i] = float(self._schedule.next_liftoff(t)[i])
                    self._times = None
                    self._scale[i] = min(1.0, rate)  # ramped back in from 0, one step's share
                    state = ContactState.STANCE
                elif scheduled[i] and share >= 1.0:
                    state = ContactState.DESCENDING
            if state is ContactState.LIFTING:
                ramping = self._state[i] is ContactState.LIFTING or self._ramp == 0.0  # not on the step it began
                self._scale[i] = max(0.0, self._scale[i] - (rate if ramping else 0.0))
                if self._scale[i] <= 0.0:
                    state = ContactState.SWING
                    self._liftoffs[i].append(t)
                    self._swing_from[i] = t
                    self._land_at[i] = float(self._schedule.next_touchdown(t)[i])
                    self._times = None
            self._state[i] = state
        return self._events()

    def reschedule(self, t: float) -> None:
        """Read the schedule's events again from ``t`` [s] on, after it changed (a gait switch asked for).

        A foot in ``STANCE`` takes the schedule's next lift-off after ``t``, a swinging one its next
        touchdown; a foot ``LIFTING`` finishes its ramp. Without this, each foot keeps the event it read
        at its last touchdown or lift-off, which a switch may have removed or moved.
        """
        t = scalar("t", t)
        liftoffs, touchdowns = self._schedule.next_liftoff(t), self._schedule.next_touchdown(t)
        for i, state in enumerate(self._state):
            if state is ContactState.STANCE:
                self._lift_at[i] = float(liftoffs[i])
            elif state in (ContactState.SWING, ContactState.DESCENDING):
                self._land_at[i] = float(touchdowns[i])

    @property
    def latest(self) -> ContactEvents:
        """The events of the last :meth:`update` (its counts and measured times so far), without advancing."""
        return self._events()

    def _events(self) -> ContactEvents:
        active = np.array([s in (ContactState.STANCE, ContactState.LIFTING) for s in self._state])
        if self._times is None:
            self._times = tuple(tuple(tuple(ts) for ts in times) for times in (self._touchdowns, self._liftoffs,
                                                                                self._offsets))
        scale, early, late = np.array(self._scale, dtype=float), np.array(self._early, dtype=int), np.array(self._late, dtype=int)
        return ContactEvents(self._t, tuple(self._state), readonly(scale), readonly(active), readonly(early),
                             readonly(late), *self._times)

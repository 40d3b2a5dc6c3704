r"""The soak: the lab's circle for minutes, under random pushes and random target jumps.

A soak runs one controller through a long random schedule and measures what
the robot was handed: NaN torques, torques over their limits, torque rates,
joints past their ranges, the fallback levels that acted, and how well the
tracking came back after each push.

**The schedule** (:func:`random_schedule`, reproducible from its seed).
After a settling time of :data:`SETTLE_S` (the start-up transient), it
repeats, until the next push would not fit in the run:

1. a quiet gap drawn in :data:`GAP_RANGE_S` (this makes the push start
   random; the last :data:`BASELINE_WINDOW_S` of it give the error level
   "just before the push");
2. a push: direction uniform on the sphere, magnitude uniform in
   :data:`FORCE_RANGE_N`, length uniform in :data:`PUSH_DURATION_RANGE_S`,
   on the robot's ``push_body`` (the Panda's hand) at its centre of mass,
   as in :func:`wbc.apps.scenario.run`;
3. the recovery window: :data:`RECOVERY_WINDOW_S` plus :data:`HOLD_S`
   after the push's end, in which nothing else happens;
4. with probability :data:`JUMP_PROBABILITY`, a target jump at a time drawn
   in the first :data:`JUMP_DELAY_MAX_S` after the recovery window, followed
   by :data:`JUMP_SETTLE_S` in which nothing else happens. A jump moves the
   circle's centre, at once, to a new offset drawn uniformly in a ball of
   radius :data:`JUMP_RADIUS_M` around the nominal centre: offsets do not
   accumulate, so the target always stays within ``JUMP_RADIUS_M`` of the
   lab's circle (reachable), and one jump moves it by at most twice that.

So no jump falls in a push's baseline or recovery window, and pushes never
overlap. :func:`push_recovery` still checks it (a schedule built by hand may
do otherwise): a push whose window holds a jump is excluded from the
recovery fraction and reported as excluded.

**Recovery** (:func:`push_recovery`). With :math:`e(t) = |x - x_d|` the
tracking error at the flange [m] and :math:`\bar e` its mean over the
:data:`BASELINE_WINDOW_S` before the push, the recovery time is the first
instant :math:`t \ge t_{end}` from which :math:`e \le \bar e +` 5 mm
(:data:`RECOVERY_TOLERANCE_M`) holds for :data:`HOLD_S` (so an error that
only crosses the band on its way past does not count), minus the push's end.
A push is recovered within 2 s if that time is at most
:data:`RECOVERY_WINDOW_S`. ``recovered_within_2s`` is the fraction of the
pushes under :data:`RECOVERY_FORCE_BELOW_N` (and not excluded) that were.
"""

from __future__ import annotations

import bisect
import itertools
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc import stacks
from wbc._io import save_npz
from wbc._validation import scalar, vector
from wbc.exceptions import TaskDefinitionError
from wbc.apps.scenario import Push, RunAborted, describe
from wbc.apps.runner import Hook, Runner
from wbc.status import FALLBACK_CHAIN
from wbc.trajectory import Circle

if TYPE_CHECKING:
    from collections.abc import Sequence
    from pathlib import Path

    from wbc.qp_controller import QPController
    from wbc.robot import Robot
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


@dataclass(frozen=True)
class PushRecord:
    r"""What one push did and how the tracking came back.

    Attributes:
        index: Position in the schedule.
        start: Push start [s].
        duration: Push length [s].
        force: Force, world frame, shape ``(3,)`` [N].
        baseline_err: Mean tracking error in the window before the push [m].
        peak_err: Largest error from the push's start to the end of its
            recovery window [m].
        recovery: Time from the push's end until the error came back within
            the band for good (see :func:`push_recovery`) [s]; ``None`` if it
            did not within the recovery window.
        excluded: Why the push is left out of the recovery fraction (a jump
            in its window, or a window cut by the end of the run), or ``None``.
        fallback_steps: Steps on which a fallback level acted, from the push's
            start to the end of its recovery window.
        load: The push's own joint torque over the torque limits, at its
            peak over the push: :math:`\max_{t, j} |J_p^T f|_j / \tau_{max,j}`
            (:func:`push_load`). Above 1, some joint's motor could not hold
            against the push even at its full torque.
    """

    index: int
    start: float
    duration: float
    force: np.ndarray
    baseline_err: float
    peak_err: float
    recovery: float | None
    excluded: str | None = None
    fallback_steps: int = 0
    load: float = float("nan")

    @property
    def magnitude(self) -> float:
        """|force| [N]."""
        return float(np.linalg.norm(self.force))

    @property
    def recovered(self) -> bool:
        """Whether the error came back within :data:`RECOVERY_WINDOW_S` of the push's end."""
        return self.recovery is not None and self.recovery <= RECOVERY_WINDOW_S + 1e-9

    @property
    def overloads(self) -> bool:
        """Whether the push asked more of some joint than its motor's torque limit (:attr:`load` > 1)."""
        return self.load > 1.0

    @property
    def window_end(self) -> float:
        """End of the push's recovery window [s]."""
        return self.start + self.duration + RECOVERY_WINDOW_S + HOLD_S

    @property
    def counted(self) -> bool:
        """Whether the push counts in ``recovered_within_2s`` (under 60 N and not excluded)."""
        return self.excluded is None and self.magnitude < RECOVERY_FORCE_BELOW_N

    def describe(self) -> dict[str, Any]:
        """The record as JSON-ready data."""
        return {
            "index": self.index, "start_s": self.start, "duration_s": self.duration,
            "force_n": self.force.tolist(), "magnitude_n": self.magnitude,
            "baseline_err_m": self.baseline_err, "peak_err_m": self.peak_err,
            "recovery_s": self.recovery, "recovered_within_2s": self.recovered,
            "counted": self.counted, "excluded": self.excluded, "fallback_steps": self.fallback_steps,
            "load": self.load, "overloads": self.overloads,
        }


def push_recovery(
    t: np.ndarray,
    error: np.ndarray,
    push: Push,
    jumps: tuple[TargetJump, ...] | list[TargetJump] = (),
    index: int = 0,
    fallback: np.ndarray | None = None,
    load: np.ndarray | None = None,
) -> PushRecord:
    """Measure one push's recovery from a logged tracking error.

    Args:
        t: Step times, increasing, shape ``(T,)`` [s].
        error: Tracking error at each step, shape ``(T,)`` [m].
        push: The push.
        jumps: Target jumps of the run; one inside the push's window (from
            its baseline window to the end of its recovery window) excludes it.
        index: The push's position in the schedule.
        fallback: Whether a fallback level acted at each step, shape ``(T,)``.
        load: :func:`push_load` at each step, shape ``(T,)``; its peak during
            the push is the record's ``load`` (NaN without it).

    Returns:
        The record; see the module docstring for the definitions.
    """
    t = np.asarray(t, dtype=float)
    error = np.asarray(error, dtype=float)
    before = (t >= push.start - BASELINE_WINDOW_S) & (t < push.start)
    window_end = push.end + RECOVERY_WINDOW_S + HOLD_S
    during = (t >= push.start) & (t < window_end)
    baseline = float(np.mean(error[before])) if before.any() else float("nan")
    peak = float(np.max(error[during])) if during.any() else float("nan")
    steps = int(np.sum(fallback[during])) if fallback is not None else 0
    pushing = (t >= push.start) & (t < push.end)
    peak_load = float(np.max(load[pushing])) if load is not None and pushing.any() else float("nan")
    excluded = None
    if any(push.start - BASELINE_WINDOW_S <= j.time < window_end for j in jumps):
        excluded = "target jump in the push's window"
    elif not before.any() or t.size == 0 or t[-1] < window_end - _step(t):
        excluded = "window outside the run"
    recovery = None
    if excluded is None:
        recovery = _recovery_time(t, error, push.end, baseline + RECOVERY_TOLERANCE_M, window_end)
    return PushRecord(
        index, push.start, push.duration, push.force.copy(), baseline, peak, recovery, excluded, steps, peak_load
    )


def push_load(push_torque: np.ndarray, tau_max: np.ndarray) -> float:
    r"""How much of the motors a push takes: :math:`\max_j |\tau_{push,j}| / \tau_{max,j}`.

    Args:
        push_torque: The push's joint torques :math:`J_p^T f`
            (:meth:`wbc.apps.sim.MujocoSim.push_joint_torque`), shape ``(n_v,)`` [N·m].
        tau_max: Torque limits, shape ``(n_v,)`` [N·m].
    """
    return float(np.max(np.abs(push_torque) / tau_max))


def _step(t: np.ndarray) -> float:
    return float(t[1] - t[0]) if t.size > 1 else 0.0


def _recovery_time(t: np.ndarray, error: np.ndarray, end: float, bound: float, window_end: float) -> float | None:
    """First ``t - end`` (``t >= end``) from which ``error <= bound`` holds for :data:`HOLD_S`, or ``None``.

    Only instants whose hold ends by ``window_end`` are considered.
    """
    after = np.flatnonzero((t >= end) & (t < window_end))
    if after.size == 0:
        return None
    ok = error[after] <= bound  # NaN compares False: never "back"
    hold = max(1, round(HOLD_S / _step(t))) if t.size > 1 else 1
    # Index i is back for good if ok[i : i + hold] are all True.
    runs = np.convolve(ok.astype(int), np.ones(hold, dtype=int), mode="valid")
    good = np.flatnonzero(runs == hold)
    if good.size == 0:
        return None
    return float(t[after[good[0]]] - end)


@dataclass
class SoakLog:
    """Every step of a soak, and what it measured.

    Attributes:
        controller: Controller name.
        schedule: The events of the run.
        t: Step times, ``(T,)`` [s].
        q: Joint positions, ``(T, n_v)`` [rad].
        tau: Commanded torques, ``(T, n_v)`` [N·m] (NaN kept as returned).
        error: Tracking error :math:`|x - x_d|` at the flange, ``(T,)`` [m].
        level: Fallback level that acted at each step (``"qp"`` when none).
        compute_us: Controller time per step, ``(T,)`` [µs].
        tau_limit: Torque limits, ``(n_v,)`` [N·m].
        q_lower, q_upper: Joint ranges, ``(n_v,)`` [rad].
        dt: Control period [s].
        fallbacks: Steps by fallback level (the controller's own count when it
            keeps one).
        tau_rate_limit: The controller's torque-rate limit [N·m/s], if it has one.
        meta: Controller parameters (gains, solver).
        load: :func:`push_load` at each step, ``(T,)`` (0 with no push in
            force); ``None`` if not recorded.
    """

    controller: str
    schedule: SoakSchedule
    t: np.ndarray
    q: np.ndarray
    tau: np.ndarray
    error: np.ndarray
    level: np.ndarray
    compute_us: np.ndarray
    tau_limit: np.ndarray
    q_lower: np.ndarray
    q_upper: np.ndarray
    dt: float
    fallbacks: dict[str, int]
    tau_rate_limit: float | None = None
    meta: dict[str, Any] = field(default_factory=dict)
    load: np.ndarray | None = None

    def push_records(self) -> list[PushRecord]:
        """One :class:`PushRecord` per push of the schedule."""
        fallback = self.level != "qp"
        return [
            push_recovery(self.t, self.error, p, self.schedule.jumps, i, fallback, self.load)
            for i, p in enumerate(self.schedule.pushes)
        ]

    def metrics(self) -> dict[str, Any]:
        """The soak's summary: the keys of ``wbc soak --json``."""
        records = self.push_records()
        counted = [r for r in records if r.counted]
        finite = np.all(np.isfinite(self.tau), axis=1)
        over = np.abs(self.tau[finite]) - self.tau_limit
        past = np.max(np.maximum(self.q - self.q_upper, self.q_lower - self.q), axis=1)  # per step
        beyond = np.zeros(self.t.shape, dtype=bool)  # in the window of a push the motors cannot hold
        for r in records:
            if r.overloads:
                beyond |= (self.t >= r.start) & (self.t < r.window_end)
        fine = finite[1:] & finite[:-1]
        rate = np.abs(np.diff(self.tau, axis=0))[fine] / self.dt
        recovery = [r.recovery for r in counted if r.recovery is not None]
        kp = self.meta.get("kp")
        figures = {
            "controller": self.controller,
            "seed": self.schedule.seed,
            "duration_s": self.schedule.duration,
            "kp": kp,
            "posture_stiffness": self.meta.get("posture_stiffness"),
            "solver": self.meta.get("solver"),
            "dt_s": self.dt,
            "steps": len(self.t),
            "pushes": len(self.schedule.pushes),
            "target_jumps": len(self.schedule.jumps),
            "max_tau_over_limit_nm": float(max(0.0, np.max(over))) if over.size else 0.0,
            "max_joint_over_range_rad": float(max(0.0, np.max(past))) if past.size else 0.0,
            "overloading_pushes": sum(r.overloads for r in records),
            "max_joint_over_range_within_capacity_rad": (
                float(max(0.0, np.max(past[~beyond]))) if past[~beyond].size else 0.0
            ),
            "nan_steps": int(np.sum(~finite)),
            "fallbacks": dict(self.fallbacks),
            "recovered_within_2s": (sum(r.recovered for r in counted) / len(counted)) if counted else None,
            "recovery_pushes": len(counted),
            "recovered_pushes": sum(r.recovered for r in counted),
            "excluded_pushes": sum(r.excluded is not None for r in records),
            "max_recovery_s": max(recovery) if recovery else None,
            "max_tau_rate_nm_s": float(np.max(rate)) if rate.size else 0.0,
            "tau_rate_limit_nm_s": self.tau_rate_limit,
            "max_tracking_error_m": float(np.max(self.error)) if self.error.size else None,
            "step_us_p50": float(np.percentile(self.compute_us, 50)),
            "step_us_p99": float(np.percentile(self.compute_us, 99)),
        }
        return {**figures, **self._notes(figures, records)}

    def _notes(self, figures: dict[str, Any], records: list[PushRecord]) -> dict[str, str]:
        """A ``*_note`` key saying why for each figure that has no sample (``None``)."""
        below = [r for r in records if r.magnitude < RECOVERY_FORCE_BELOW_N]
        if not records:
            eligible = f"no push in the run ({self.schedule.duration:g} s)"
        elif not below:
            eligible = (f"no push under {RECOVERY_FORCE_BELOW_N:g} N among the {len(records)} pushes "
                        "(only those count)")
        else:
            eligible = (f"all {len(below)} pushes under {RECOVERY_FORCE_BELOW_N:g} N were excluded: "
                        + "; ".join(sorted({str(r.excluded) for r in below})))
        notes = {}
        if figures["recovered_within_2s"] is None:
            notes["recovered_within_2s_note"] = eligible
        if figures["max_recovery_s"] is None:
            notes["max_recovery_s_note"] = eligible if not figures["recovery_pushes"] else (
                f"none of the {figures['recovery_pushes']} counted pushes came back within the error band"
            )
        if figures["tau_rate_limit_nm_s"] is None:
            notes["tau_rate_limit_nm_s_note"] = "the stack has no torque-rate limit"
        if figures["max_tracking_error_m"] is None:
            notes["max_tracking_error_m_note"] = "the run has no step"
        return notes

    def save(self, path: str | Path) -> Path:
        """Write the steps, the schedule, the per-push records and the summary to an ``.npz`` file.

        Arrays by name (``level`` as strings); ``meta`` holds the summary
        (``metrics``), the schedule and the records (``push_records``) as JSON.

        Raises:
            TaskDefinitionError: The path does not end in ``.npz``.
        """
        arrays = {
            "t": self.t, "q": self.q, "tau": self.tau, "error": self.error, "level": self.level.astype(str),
            "compute_us": self.compute_us, "tau_limit": self.tau_limit, "q_lower": self.q_lower,
            "q_upper": self.q_upper, **({} if self.load is None else {"load": self.load}),
        }
        meta = {
            **self.meta, "controller": self.controller, "metrics": self.metrics(),
            "schedule": self.schedule.describe(), "push_records": [r.describe() for r in self.push_records()],
        }
        return save_npz(path, arrays, meta)


def step_level(controller: QPController) -> str:
    """The fallback level that acted on the controller's last step (``"qp"`` when none)."""
    return controller.status.level


def torque_rate_limit(controller: QPController) -> float | None:
    """The tightest torque-rate limit of the controller [N·m/s], or ``None``."""
    rate = controller.torque_rate
    return None if rate is None else float(np.min(rate))


class _SoakRecorder(Hook):
    """The soak's part of the loop: the schedule's pushes, the last finite torque held, the log."""

    def __init__(self, robot: Robot, schedule: SoakSchedule, reference: Reference, steps: int) -> None:
        nv, n = robot.nv, steps
        self.robot, self.reference = robot, reference
        self.t, self.q, self.tau = np.zeros(n), np.zeros((n, nv)), np.zeros((n, nv))
        self.err, self.compute_us, self.load = np.zeros(n), np.zeros(n), np.zeros(n)
        self.levels = np.empty(n, dtype=object)
        self.pushes = list(schedule.pushes)
        self.starts = [p.start for p in self.pushes]
        self.current = -1  # index of the push set on the plant
        self.safe = np.zeros(nv)

    def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Arm the push of the schedule in force at ``t``, if any, and measure its load."""
        i = bisect.bisect_right(self.starts, t) - 1
        if i >= 0 and self.pushes[i].active(t):
            push = self.pushes[i]
            if i != self.current:
                runner.sim.set_push(push.force, push.body or self.robot.push_body, push.offset)
                self.current = i
            runner.push_active = True
            self.load[k] = push_load(runner.sim.push_joint_torque(), self.robot.limits.tau_max)

    def command(self, runner: Runner, k: int, t: float, tau: np.ndarray) -> np.ndarray:
        """Send the torque if finite, else the last finite one."""
        tau = np.asarray(tau, dtype=float)
        if np.all(np.isfinite(tau)):
            self.safe = tau
        return self.safe

    def after(
        self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, compute_us: float
    ) -> None:
        """Log step ``k``: the commanded torque, the rung, the tracking error after the step."""
        self.compute_us[k] = compute_us
        self.levels[k] = step_level(runner.controller)  # type: ignore[arg-type]
        self.tau[k] = tau
        self.t[k] = t
        self.q[k] = q
        self.err[k] = math.dist(runner.sim.ee_position(), self.reference(t)[0])


def run_soak(
    robot: Robot,
    controller: QPController,
    schedule: SoakSchedule,
    reference: Reference,
    q0: np.ndarray | None = None,
    hooks: Sequence[Hook] = (),
) -> SoakLog:
    """Run a controller through a soak schedule in MuJoCo.

    Each step as in :func:`wbc.apps.scenario.run`: MuJoCo computes the state, the
    controller returns torques from ``(q, v, t)`` (timed), the push in force
    (if any) acts on the robot's ``push_body``, MuJoCo integrates one period.
    A step whose torque is not finite is counted and the plant gets the
    previous step's torque instead.

    Args:
        robot: The robot.
        controller: The QP controller; it must track ``reference`` (build it
            with ``schedule.reference(...)``). It is reset first, then started
            from the initial state (the torque-rate band starts at the torque
            that holds the arm).
        schedule: The events.
        reference: The reference the tracking error is measured against.
        q0: Start configuration [rad]; default the robot's home.
        hooks: More parts of the loop, called first (a
            :class:`wbc.apps.runner.StopRequest` ends the soak early: the log
            holds the steps taken and ``meta["stopped_at_s"]`` says when).

    Returns:
        The log.

    Raises:
        RunAborted: The controller raised mid-run (a reference or a callback
            that failed): the run stopped there, the exception's ``log`` keeps
            every step before it and says when (``meta["error"]``). A
            reference that returns NaN does not stop the soak: the QP refuses
            it, the fallback chain gives the torque (and a torque that is not
            finite is counted and replaced by the last finite one).
    """
    runner = Runner(robot, controller, q0=q0, catch_errors=True)
    dt = runner.dt
    n = runner.steps_for(schedule.duration)
    recorder = _SoakRecorder(robot, schedule, reference, n)
    runner.hooks = [*hooks, recorder]
    runner.run(n)
    k = runner.k
    t_log, q_log, tau_log, err = recorder.t[:k], recorder.q[:k], recorder.tau[:k], recorder.err[:k]
    compute_us, load, levels = recorder.compute_us[:k], recorder.load[:k], recorder.levels[:k]
    meta = describe(controller)
    if runner.stopped:
        meta["stopped_at_s"] = k * dt
    fallbacks = {key: int(controller.fallbacks[key]) for key in FALLBACK_LEVELS}
    lim = robot.limits
    log = SoakLog(
        controller=controller.name, schedule=schedule, t=t_log, q=q_log, tau=tau_log, error=err,
        level=levels.astype(str), compute_us=compute_us, tau_limit=lim.tau_max.copy(),
        q_lower=lim.q_lower.copy(), q_upper=lim.q_upper.copy(), dt=dt, fallbacks=fallbacks,
        tau_rate_limit=torque_rate_limit(controller), meta=meta, load=load,
    )
    if runner.error is not None:
        t_error, cause = runner.error
        log.meta["error"] = f"at t = {t_error:.6g} s: {type(cause).__name__}: {cause}"
        raise RunAborted(t_error, cause, log) from cause
    return log


#: Controllers :func:`soak` builds, by registry name (:data:`wbc.stacks.REGISTRY`).
SOAK_CONTROLLERS = stacks.names("soak")


def soak(
    robot: Robot,
    controller: str = "impedance",
    duration: float = 120.0,
    seed: int = 0,
    kp: float = 1500.0,
    solver: str | None = None,
    start: str = "ik",
    posture_stiffness: float | None = None,
    hooks: Sequence[Hook] = (),
) -> SoakLog:
    """Draw a schedule, build a stack on the lab's circle with its jumps, and run the soak.

    Args:
        robot: The robot.
        controller: ``"impedance"`` or ``"osc"`` (:mod:`wbc.stacks`).
        duration: Simulated time [s], > 0.
        seed: Seed of the schedule, >= 0.
        kp: Task stiffness [N/m], > 0.
        solver: QP solver; default the stacks' (native proxsuite).
        start: ``"ik"`` to start on the circle (inverse kinematics) or
            ``"home"`` for the robot's home (0.21 m from the circle's start).
        posture_stiffness: The stack's null-space posture stiffness
            [N·m/rad], >= 0; ``None`` for the stacks' default
            (:data:`wbc.stacks.POSTURE_STIFFNESS`). 0 makes the impedance stack
            the lab's law exactly.
        hooks: More parts of the loop (:func:`run_soak`).

    Raises:
        TaskDefinitionError: An unknown controller or start, or a bad number.
    """
    if controller not in SOAK_CONTROLLERS:
        msg = f"controller must be one of {', '.join(SOAK_CONTROLLERS)}, got {controller!r}"
        raise TaskDefinitionError(msg)
    if start not in ("ik", "home"):
        msg = f"start must be 'ik' or 'home', got {start!r}"
        raise TaskDefinitionError(msg)
    kp = scalar("kp", kp, minimum=0.0, strict_minimum=True)
    schedule = random_schedule(duration, seed)
    reference = schedule.reference(robot.circle)
    if posture_stiffness is not None:
        posture_stiffness = scalar("posture_stiffness", posture_stiffness, minimum=0.0)
    ctrl = stacks.controller(
        controller, robot, reference, stiffness=kp, solver=solver, posture_stiffness=posture_stiffness
    )
    q0 = None
    if start == "ik":
        from wbc.ik import solve_position_ik

        q0 = solve_position_ik(robot, reference(0.0)[0])
    return run_soak(robot, ctrl, schedule, reference, q0, hooks)

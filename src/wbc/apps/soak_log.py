"""The soak's log (:class:`SoakLog`) and how each push is scored (:func:`push_recovery`, :class:`PushRecord`)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._io import save_npz
from wbc.apps.log import Log
from wbc.apps.soak_schedule import (
    BASELINE_WINDOW_S,
    HOLD_S,
    RECOVERY_FORCE_BELOW_N,
    RECOVERY_TOLERANCE_M,
    RECOVERY_WINDOW_S,
    SoakSchedule,
    TargetJump,
)
from wbc.apps.scenario import Push
from wbc.exceptions import TaskDefinitionError

if TYPE_CHECKING:
    from pathlib import Path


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


#: The per-step arrays of a :class:`SoakLog` (``load`` too, if recorded).
SOAK_LOGGED = ("t", "q", "tau", "error", "level", "compute_us")


class SoakLog(Log):
    """Every step of a soak, and what it measured: a :class:`wbc.apps.log.Log` of array columns.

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

    Raises:
        TaskDefinitionError: Arrays that are not the logged ones (:data:`SOAK_LOGGED`), or of different lengths.
    """

    def __init__(self, controller: str, schedule: SoakSchedule, tau_limit: np.ndarray, q_lower: np.ndarray,
                 q_upper: np.ndarray, dt: float, fallbacks: dict[str, int], tau_rate_limit: float | None = None,
                 meta: dict[str, Any] | None = None, load: np.ndarray | None = None, **arrays: np.ndarray) -> None:
        super().__init__()
        if set(arrays) != set(SOAK_LOGGED):
            msg = f"a SoakLog holds the arrays {', '.join(SOAK_LOGGED)} (and load); got {', '.join(sorted(arrays))}"
            raise TaskDefinitionError(msg)
        self.adopt({name: arrays[name] for name in SOAK_LOGGED} | ({} if load is None else {"load": load}))
        self.controller, self.schedule, self.dt, self.fallbacks = controller, schedule, dt, fallbacks
        self.tau_limit, self.q_lower, self.q_upper = tau_limit, q_lower, q_upper
        self.tau_rate_limit, self.meta = tau_rate_limit, {} if meta is None else meta

    @property
    def load(self) -> np.ndarray | None:
        """:func:`push_load` at each step, ``(T,)``, or ``None`` if not recorded."""
        return self.column("load") if "load" in self else None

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



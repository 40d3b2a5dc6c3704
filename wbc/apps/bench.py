r"""Timing of the control step: every stack on every solver, on the push scenario.

:func:`run_benchmark` runs the push scenario (:mod:`wbc.apps.scenario`) once per
*configuration*, a stack with a solver and a warm-start setting, and times
every control step:

* ``total``: the controller call as a control loop makes it,
  ``tau = controller(q, v, t)`` (state checks included), [µs]. The row's
  ``p50_us``, ``p99_us``, ``max_us`` and ``deadline_miss_1khz`` (the share of
  steps whose total exceeds 1 ms) are taken over it.
* the phases of :attr:`wbc.qp_controller.QPController.phase_us`: ``dynamics``
  (Pinocchio), ``assembly`` (tasks, limits, checks, the torque) and
  ``solve`` (the solver calls), and their sum ``total``. A step the compiled
  step took (:mod:`wbc.compiled_stack`: no limit active, the hierarchy's
  closed form in the one kernel call that assembles the QP) calls no solver: its ``solve`` is 0 and the kernel
  counts in ``assembly``. For the closed-form
  laws, which have no QP, ``solve`` is 0, ``dynamics`` is the same Pinocchio
  call as the law's, timed again right after the step (outside the timed
  call), and ``assembly`` is the rest of the step.

Nothing is rescued: the QP controllers run with ``second_opinion=None``, so a
level the solver fails on is not re-solved by another solver. A step counts
as a *failure* when the solver failed on its first level (the controller fell
back to the brake torque), failed on a lower level (the controller kept the
levels above: ``degraded``), or returned a solution that violates one of the
QP's constraints by more than :data:`VIOLATION_TOLERANCE` (``violating``).
The physical result, ``mean_err_m``, shows a fast solver that solves badly.

The closed-form laws, the stacks ``jt`` (the lab's J^T law,
:class:`wbc.baselines.JTImpedance`) and ``osc-closed-form``
(:class:`wbc.baselines.ClosedFormOSC`), run in the same benchmark with the
solver ``"closed-form"``; ``jt`` always runs, since every row carries
``ratio_to_jt``, its ``p50_us`` over the J^T law's.

The J^T law's row runs at another moment than the row it is compared with, and
a shared machine's speed drifts between the two (over three runs, the compiled ``osc`` step's
rows gave 0.65-1.95 times the ``jt`` row). So every row also times the J^T
law on its own states, in its own loop, right after each step
(``jt_same_states_p50_us``; its result is not applied): ``ratio_to_jt_same_states``,
the row's ``p50_us`` over it, compares the two under the same load.

The hybrid force stack (``hybrid``, :func:`wbc.stacks.hybrid_controller`)
runs the push scenario in free space: no table, a 0 N force target along
the world z axis and a zero measured wrench, so the z axis is damped and the
in-plane position follows the circle. A step costs the same there as in
contact (the same task, the same QP sizes); its ``mean_err_m`` includes the
unsprung z drift, so it is no tracking figure (``wbc wipe`` measures the
hybrid law in contact).

**Adding a stack**: register a :class:`StackSpec` in :data:`STACKS`. Its ``make`` builds the
controller for a solver; a stack that needs another scene than the push
scenario (a table to press on) gives its own ``robot`` and ``scenario``
factories, and a controller that needs the plant's measurements each step
(a measured wrench) reads them in its own ``compute``.
"""

from __future__ import annotations

import contextlib
import importlib.metadata
import json
import logging
import math
import os
import platform
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from wbc.apps.checks import make_folder
from wbc._io import json_safe, silence_native_stdout
from wbc import stacks
from wbc.apps.runner import LeaveRun
from wbc.controller import Controller
from wbc.exceptions import UnknownStack, WbcError
from wbc.solvers.registry import NATIVE_PROXSUITE, NOT_REALTIME_REASON, available_solvers, check_solver, realtime

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator, Sequence

    from wbc.robot import Robot
    from wbc.apps.scenario import RunLog, Scenario
    from wbc.trajectory import Reference

#: Solver name of the closed-form rows.
CLOSED_FORM = "closed-form"

#: The stack every row is compared with (``ratio_to_jt``).
REFERENCE_STACK = "jt"

#: qpsolvers back-ends whose interface takes a warm start (``initvals``); the
#: others (quadprog) run cold only, the native proxsuite path warm only.
WARM_START_SOLVERS = frozenset({"proxqp", "osqp", "daqp", "highs", "piqp", "qpalm", "clarabel", "scs"})

#: Largest constraint violation of a returned solution not counted as a failure.
VIOLATION_TOLERANCE = 1e-6

#: The control period whose deadline ``deadline_miss_1khz`` counts [µs].
DEADLINE_US = 1000.0

#: Default budget of controller time per row [s]: a back-end that spends seconds
#: per step (an ill-conditioned QP) stops the row instead of the benchmark.
ROW_BUDGET_S = 600.0

#: Keys of a row in :meth:`BenchResult.to_json`, in order (the issue's shape).
ROW_KEYS = (
    "stack", "solver", "warm_start", "p50_us", "p99_us", "max_us", "deadline_miss_1khz",
    "phase_p50_us", "iterations_p50", "failures", "mean_err_m", "ratio_to_jt", "cpu_p99_us", "path_share",
    "jt_same_states_p50_us", "ratio_to_jt_same_states", "realtime",
)

#: Phases of a step, in the order of :attr:`QPController.phase_us`.
PHASES = ("dynamics", "assembly", "solve", "total")

#: Libraries whose versions a result records (distribution name, label).
LIBRARIES = (
    ("numpy", "numpy"), ("pin", "pinocchio"), ("mujoco", "mujoco"), ("proxsuite", "proxsuite"),
    ("qpsolvers", "qpsolvers"), ("osqp", "osqp"), ("daqp", "daqp"), ("quadprog", "quadprog"),
    ("mink", "mink"), ("wbc", "wbc"),
)


@dataclass(frozen=True)
class StackSpec:
    """How to build one benchmarked stack.

    Attributes:
        name: Name in the table and on the command line.
        description: One line for the table's legend.
        make: ``make(robot, reference, kp, solver, warm_start) -> Controller``;
            ``kp`` is the task stiffness [N/m]; a QP stack must pass
            ``second_opinion=None`` to its :class:`~wbc.qp_controller.QPController`.
        qp: Whether the stack solves a QP (else it is closed form and runs once,
            with the solver :data:`CLOSED_FORM`).
        dynamics: For a closed-form law, ``dynamics(robot, data, q, v)`` makes
            the law's own Pinocchio call, to time the dynamics phase.
        robot: Factory of the robot it runs on; ``None`` for the Panda.
        scenario: ``scenario(duration_s) -> Scenario``; ``None`` for the lab's
            push scenario (circle, 30 N push from 3 s for 1 s) of that duration.
    """

    name: str
    description: str
    make: Callable[[Robot, Reference, float, str, bool], Controller]
    qp: bool = True
    dynamics: Callable[[Robot, Any, np.ndarray, np.ndarray], Any] | None = None
    robot: Callable[[], Robot] | None = None
    scenario: Callable[[float], Scenario] | None = None


def _maker(name: str) -> Callable[[Robot, Reference, float, str, bool], Controller]:
    """``make`` of the registry's controller ``name`` (:func:`wbc.stacks.controller`), raw solver failures counted."""

    def make(robot: Robot, reference: Reference, kp: float, solver: str, warm_start: bool) -> Controller:
        if not stacks.entry(name).qp:
            return stacks.controller(name, robot, reference, stiffness=kp)
        return stacks.controller(
            name, robot, reference, stiffness=kp, solver=solver, warm_start=warm_start, second_opinion=None
        )

    return make


def _jt_dynamics(robot: Robot, data: Any, q: np.ndarray, v: np.ndarray) -> Any:
    # The Pinocchio calls of JTImpedance's lab law (it builds no RobotState).
    import pinocchio as pin

    model, fid = robot.pin_model, robot.frame(robot.ee_frame)
    pin.forwardKinematics(model, data, q, v)
    pin.computeJointJacobians(model, data)
    pin.updateFramePlacement(model, data, fid)
    pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    return pin.nonLinearEffects(model, data, q, v)


def _osc_dynamics(robot: Robot, data: Any, q: np.ndarray, v: np.ndarray) -> Any:
    return robot.compute_state(
        q, v, (robot.frame(robot.ee_frame),), data, mass_matrix_inverse=True, validate=False
    )


#: Bench-only facts of some registered stacks: the Pinocchio calls that time a closed form's dynamics.
_DYNAMICS: dict[str, Callable[[Robot, Any, np.ndarray, np.ndarray], Any]] = {
    "jt": _jt_dynamics,
    "osc-closed-form": _osc_dynamics,
}

#: Stiffness [N/m] and push [N] of the ``osc-limits`` row: the limits bind on a good share of its steps.
OSC_LIMITS_KP = 6000.0
OSC_LIMITS_PUSH_N = 250.0


def _make_osc_limits(robot: Robot, reference: Reference, kp: float, solver: str, warm_start: bool) -> Controller:
    return stacks.osc_controller(
        robot, reference, OSC_LIMITS_KP, solver, warm_start=warm_start, second_opinion=None, name="osc-limits"
    )


def _osc_limits_scenario(duration: float) -> Scenario:
    from wbc.apps.scenario import Push, Scenario
    from wbc.trajectory import Circle

    return Scenario(reference=Circle(), push=Push(force=(OSC_LIMITS_PUSH_N, 0.0, 0.0)), duration=duration)


#: The benchmarked stacks, by name (closed-form laws first): every controller of
#: :data:`wbc.stacks.REGISTRY`, then ``osc-limits`` (the ``osc`` stack, stiff, under a hard push).
STACKS: dict[str, StackSpec] = {
    **{
        name: StackSpec(name, entry.description, _maker(name), qp=entry.qp, dynamics=_DYNAMICS.get(name))
        for name, entry in stacks.REGISTRY.items()
        if not entry.floating  # the legged rows are wbc.apps.bench_legged's
    },
    "osc-limits": StackSpec(
        "osc-limits", f"QP: the osc stack at Kp {OSC_LIMITS_KP:g} N/m under a {OSC_LIMITS_PUSH_N:g} N push "
        "(the torque-rate band and the torque limits bind on many steps)", _make_osc_limits,
        scenario=_osc_limits_scenario,
    ),
}


def default_stacks() -> list[str]:
    """Return every registered stack name."""
    return list(STACKS)


def default_solvers() -> list[str]:
    """Return the solvers benchmarked by default: every available one."""
    return available_solvers()


def warm_start_settings(solver: str) -> tuple[bool, ...]:
    """Return the warm-start settings to benchmark for ``solver``.

    The native proxsuite path always warm-starts; qpsolvers back-ends in
    :data:`WARM_START_SOLVERS` run cold and warm, the others cold.
    """
    if solver == NATIVE_PROXSUITE:
        return (True,)
    return (False, True) if solver in WARM_START_SOLVERS else (False,)


@dataclass(frozen=True)
class Configuration:
    """One row of the benchmark: a stack, a solver and a warm-start setting."""

    stack: str
    solver: str
    warm_start: bool

    @property
    def label(self) -> str:
        """Short label, e.g. ``osc/proxqp (warm)``."""
        if self.solver == CLOSED_FORM:
            return f"{self.stack}"
        return f"{self.stack}/{self.solver} ({'warm' if self.warm_start else 'cold'})"


def configurations(stacks: Sequence[str] | None = None, solvers: Sequence[str] | None = None) -> list[Configuration]:
    """Return the rows to run: closed-form stacks once, QP stacks per solver and warm start.

    The reference stack ``jt`` is always included.

    Raises:
        UnknownStack: A stack name is not in :data:`STACKS`.
        SolverNotAvailable: A solver name is unknown (the message lists the available ones).
    """
    stacks = default_stacks() if stacks is None else list(stacks)
    solvers = default_solvers() if solvers is None else list(solvers)
    for name in stacks:
        if name not in STACKS:
            raise UnknownStack(name, list(STACKS))
    for solver in solvers:
        check_solver(solver)
    if REFERENCE_STACK not in stacks:
        stacks = [REFERENCE_STACK, *stacks]
    rows = []
    for name in dict.fromkeys(stacks):
        if not STACKS[name].qp:
            rows.append(Configuration(name, CLOSED_FORM, False))
            continue
        for solver in dict.fromkeys(solvers):
            rows.extend(Configuration(name, solver, warm) for warm in warm_start_settings(solver))
    return rows


class ProgressBar:
    """A one-line progress bar on a text stream (stderr by default).

    On a terminal the line is redrawn in place; elsewhere (a log file, a
    pipe) one line is written per finished row, so logs stay readable.

    Args:
        total: Number of steps of the whole benchmark.
        stream: Where to draw; default ``sys.stderr``.
        width: Bar width [characters].
    """

    def __init__(self, total: int, stream: TextIO | None = None, width: int = 30) -> None:
        self.total = max(int(total), 1)
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.done = 0
        self.label = ""
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._start = time.monotonic()
        self._drawn = 0.0

    def advance(self, steps: int, label: str | None = None) -> None:
        """Count ``steps`` more steps done (redraw at most 10 times a second)."""
        self.done = min(self.done + int(steps), self.total)
        if label is not None:
            self.label = label
        now = time.monotonic()
        if self._tty and (now - self._drawn > 0.1 or self.done == self.total):
            self._drawn = now
            self.stream.write("\r" + self._line())
            self.stream.flush()

    def row_done(self, label: str) -> None:
        """Report a finished row (one line when not on a terminal)."""
        if not self._tty:
            self.stream.write(self._line(label) + "\n")
            self.stream.flush()

    def close(self) -> None:
        """End the bar's line."""
        if self._tty:
            self.stream.write("\r" + self._line() + "\n")
            self.stream.flush()

    def _line(self, label: str | None = None) -> str:
        share = self.done / self.total
        filled = int(round(share * self.width))
        elapsed = time.monotonic() - self._start
        eta = elapsed / share - elapsed if share > 0 else float("nan")
        eta_text = f"{eta:4.0f} s left" if math.isfinite(eta) else "   ? s left"
        text = label if label is not None else self.label
        return f"wbc bench [{'#' * filled}{'.' * (self.width - filled)}] {share * 100:5.1f} % {eta_text}  {text:<32}"


class _BudgetExceeded(LeaveRun):
    """The row's controller-time budget is spent: stop its run."""


class _Recorder(Controller):
    """Wrap a controller: time each call, and read its phases, iterations and failures."""

    def __init__(self, inner: Controller, spec: StackSpec, steps: int,
                 progress: ProgressBar | None, label: str, budget_s: float | None = None,
                 jt: Controller | None = None) -> None:
        super().__init__(inner.robot)
        self.jt = jt
        self.jt_us = np.full(steps, np.nan)
        self.budget_us = math.inf if budget_s is None else budget_s * 1e6
        self.elapsed_us = 0.0
        self.inner = inner
        self.name = inner.name
        self.spec = spec
        self.progress = progress
        self.label = label
        self.total_us = np.full(steps, np.nan)
        self.phase_us = {phase: np.full(steps, np.nan) for phase in PHASES}
        self.iterations = np.full(steps, np.nan)
        self.brake = np.zeros(steps, dtype=bool)
        self.degraded = np.zeros(steps, dtype=bool)
        self.violation = np.zeros(steps)
        self.cpu_us = np.full(steps, np.nan)
        self.paths: list[str] = []
        self.k = 0
        self._data = inner.robot.create_data()

    # run() reads these from the controller it is given.
    @property  # type: ignore[override]
    def task_force(self) -> np.ndarray:
        return self.inner.task_force

    @task_force.setter
    def task_force(self, value: np.ndarray) -> None:
        pass  # Controller.__init__ and reset() set it; the inner controller owns it

    @property  # type: ignore[override]
    def qp_failures(self) -> int:
        return self.inner.qp_failures

    @qp_failures.setter
    def qp_failures(self, value: int) -> None:
        pass

    @property
    def gains(self) -> Any:
        return getattr(self.inner, "gains", None)

    @property
    def solver(self) -> str:
        return getattr(self.inner, "solver", CLOSED_FORM)

    def reset(self) -> None:
        self.inner.reset()

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        inner = self.inner
        degraded_before = getattr(inner, "degraded_steps", 0)
        cpu_start = time.thread_time_ns()
        start = time.perf_counter_ns()
        tau = inner(q, v, t)
        end = time.perf_counter_ns()
        cpu = (time.thread_time_ns() - cpu_start) * 1e-3
        total = (end - start) * 1e-3
        if self.k < self.cpu_us.shape[0]:
            self.cpu_us[self.k] = cpu
            self.paths.append(getattr(inner, "last_path", "closed-form"))
            if self.jt is not None:  # the J^T law on the same state, under the same load (not applied)
                jt_start = time.perf_counter_ns()
                self.jt(q, v, t)
                self.jt_us[self.k] = (time.perf_counter_ns() - jt_start) * 1e-3
        self._record(q, v, total, degraded_before)
        self.elapsed_us += total
        if self.elapsed_us > self.budget_us:
            raise _BudgetExceeded
        return tau

    def compute(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:  # pragma: no cover
        return self(q, v, t)

    def _record(self, q: np.ndarray, v: np.ndarray, total: float, degraded_before: int) -> None:
        k = self.k
        if k >= self.total_us.shape[0]:
            return
        self.k += 1
        self.total_us[k] = total
        inner = self.inner
        phases = getattr(inner, "phase_us", None)
        if self.spec.qp and phases:
            for phase in PHASES:
                self.phase_us[phase][k] = phases[phase]
            info = inner.qp.info  # type: ignore[attr-defined]
            reported = [i for i in info.iterations if i >= 0]
            if reported:
                self.iterations[k] = sum(reported)
            self.brake[k] = bool(inner.failed)  # type: ignore[attr-defined]
            self.degraded[k] = inner.degraded_steps > degraded_before  # type: ignore[attr-defined]
            problems = inner.qp.last_problems  # type: ignore[attr-defined]
            if not self.brake[k] and problems:
                self.violation[k] = problems[0].violation(inner.last_ddq)  # type: ignore[attr-defined]
        elif self.spec.dynamics is not None:
            start = time.perf_counter_ns()
            self.spec.dynamics(self.robot, self._data, q, v)
            dynamics = min((time.perf_counter_ns() - start) * 1e-3, total)
            self.phase_us["dynamics"][k] = dynamics
            self.phase_us["assembly"][k] = total - dynamics
            self.phase_us["solve"][k] = 0.0
            self.phase_us["total"][k] = total
        if self.progress is not None and (self.k % 100 == 0 or self.k == self.total_us.shape[0]):
            self.progress.advance(100 if self.k % 100 == 0 else self.k % 100, self.label)


@dataclass
class Row:
    """The measurements of one configuration (pooled over repeats).

    Attributes:
        config: The configuration.
        total_us: Measured call time of every timed step, shape ``(T,)`` [µs].
        phase_us: Phases of every timed step, each ``(T,)`` [µs] (NaN if unknown).
        iterations: Solver iterations per step, summed over the step's level
            QPs that report them, ``(T,)`` (NaN when none does: DAQP through
            qpsolvers, and a failed solve, report no count).
        brake: Steps whose first level failed (brake torque), ``(T,)``.
        degraded: Steps on which a lower level failed, ``(T,)``.
        violation: Largest constraint violation of the returned solution, ``(T,)``.
        mean_err_m: Mean tracking error of each run [m] (see :func:`mean_tracking_error`;
            NaN for a run stopped by its budget).
        steps: Steps per run; ``warmup`` of them are left out of the timings.
        unrun: Steps not run because the row's time budget was spent (they
            count as failures: the controller did not deliver them).
    """

    config: Configuration
    total_us: np.ndarray
    phase_us: dict[str, np.ndarray]
    iterations: np.ndarray
    brake: np.ndarray
    degraded: np.ndarray
    violation: np.ndarray
    mean_err_m: list[float] = field(default_factory=list)
    steps: int = 0
    warmup: int = 0
    unrun: int = 0
    cpu_us: np.ndarray = field(default_factory=lambda: np.zeros(0))
    paths: list[str] = field(default_factory=list)
    jt_us: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def path_share(self) -> dict[str, float]:
        """Share of the timed steps taken by each path (:attr:`wbc.StepResult.path`), largest first."""
        if not self.paths:
            return {}
        names, counts = np.unique(np.array(self.paths), return_counts=True)
        order = np.argsort(-counts)
        return {str(names[i]): float(counts[i] / len(self.paths)) for i in order}

    def cpu_p99(self) -> float:
        """99th percentile of the controller's CPU time per step (its thread) [µs]."""
        values = self.cpu_us[np.isfinite(self.cpu_us)]
        return float(np.percentile(values, 99)) if values.size else float("nan")

    @property
    def violating(self) -> np.ndarray:
        """Steps whose returned solution violates a constraint by more than the tolerance."""
        return ~(self.violation <= VIOLATION_TOLERANCE)

    @property
    def failure_steps(self) -> np.ndarray:
        """Steps that count as failures (brake, degraded or violating)."""
        return self.brake | self.degraded | self.violating

    def percentile(self, q: float) -> float:
        """Percentile ``q`` of the step time [µs]."""
        return float(np.percentile(self.total_us, q))

    def phase_p50(self) -> dict[str, float | None]:
        """Median of each phase [µs] (``None`` when not measured)."""
        out: dict[str, float | None] = {}
        for phase in PHASES:
            values = self.phase_us[phase]
            out[phase] = float(np.median(values)) if np.all(np.isfinite(values)) and values.size else None
        return out

    def iterations_p50(self) -> float | None:
        """Median solver iterations per step, over the steps that report them (``None`` if none does)."""
        its = self.iterations[np.isfinite(self.iterations)]
        return float(np.median(its)) if its.size else None

    def summary(self, jt_p50: float | None) -> dict[str, Any]:
        """Return the row in the issue's shape (keys :data:`ROW_KEYS`)."""
        p50 = self.percentile(50)
        return {
            "stack": self.config.stack,
            "solver": self.config.solver,
            "warm_start": self.config.warm_start,
            "p50_us": p50,
            "p99_us": self.percentile(99),
            "max_us": float(np.max(self.total_us)),
            "deadline_miss_1khz": float(np.mean(self.total_us > DEADLINE_US)),
            "phase_p50_us": self.phase_p50(),
            "iterations_p50": self.iterations_p50(),
            "failures": int(np.sum(self.failure_steps)) + self.unrun,
            "mean_err_m": float(np.mean(self.mean_err_m)) if self.mean_err_m else float("nan"),
            "ratio_to_jt": p50 / jt_p50 if jt_p50 else None,
            "cpu_p99_us": self.cpu_p99(),
            "path_share": self.path_share(),
            "jt_same_states_p50_us": self.jt_same_states_p50(),
            "ratio_to_jt_same_states": p50 / jt_same if (jt_same := self.jt_same_states_p50()) else None,
            # The qpsolvers back-ends are measured but exempt from the 1 ms target (wbc.solvers.registry).
            "realtime": self.config.solver == CLOSED_FORM or realtime(self.config.solver),
        }

    def jt_same_states_p50(self) -> float | None:
        """Median time of the J^T law on this row's states, in its loop [µs] (``None`` if not timed)."""
        values = self.jt_us[np.isfinite(self.jt_us)]
        return float(np.median(values)) if values.size else None


def mean_tracking_error(log: RunLog) -> float:
    """Mean ``|x - x_d|`` over ``[min(1 s, T/2), min(t_push, T))`` [m].

    On a run that reaches the push this is ``RunLog.metrics()["mean_err_m"]``
    (from 1 s, after the start-up from the home, to the push start); a
    shorter run (a quick check) averages its second half before any push.
    """
    duration = float(log.t[-1]) + (float(log.t[1] - log.t[0]) if log.t.size > 1 else 0.0)
    start = min(1.0, duration / 2.0)
    end = min(log.push.start, duration)
    mask = log.window(start, end)
    return float(np.mean(log.error[mask])) if mask.any() else float("nan")


def machine_info() -> dict[str, Any]:
    """Return the CPU model, core count, OS and architecture (and the load when it ran)."""
    cpu = platform.processor() or ""
    with contextlib.suppress(OSError):
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    if not cpu and sys.platform == "darwin":
        import subprocess

        with contextlib.suppress(OSError, subprocess.SubprocessError):
            cpu = subprocess.run(
                ["sysctl", "-n", "machdep.cpu.brand_string"], capture_output=True, text=True, check=False
            ).stdout.strip()
    info: dict[str, Any] = {
        "cpu": cpu or "unknown",
        "cores": os.cpu_count(),
        "os": platform.platform(),
        "arch": platform.machine(),
    }
    with contextlib.suppress(OSError, AttributeError):
        info["load_average_1min"] = round(os.getloadavg()[0], 2)
    return info


def library_versions() -> dict[str, str | None]:
    """Return the versions of the libraries on the hot path, and Python's."""
    versions: dict[str, str | None] = {}
    for dist, label in LIBRARIES:
        try:
            versions[label] = importlib.metadata.version(dist)
        except importlib.metadata.PackageNotFoundError:
            versions[label] = None
    versions["python"] = platform.python_version()
    versions["wbc_commit"] = _git_commit()
    return versions


def _git_commit() -> str | None:
    """The commit of the wbc checkout (``+dirty`` with local changes), or ``None`` outside git."""
    import subprocess

    root = Path(__file__).resolve().parent.parent
    try:
        head = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"],
                              capture_output=True, text=True, check=True, timeout=5).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, check=True, timeout=5).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return head + ("+dirty" if dirty else "") if head else None


@dataclass
class BenchResult:
    """What :func:`run_benchmark` measured.

    Attributes:
        machine: :func:`machine_info`.
        versions: :func:`library_versions`.
        rows: One :class:`Row` per configuration, in run order.
        settings: Steps, warm-up, repeats, stiffness of the run.
    """

    machine: dict[str, Any]
    versions: dict[str, str | None]
    rows: list[Row]
    settings: dict[str, Any] = field(default_factory=dict)

    def jt_p50(self) -> float | None:
        """The J^T law's median step time [µs]."""
        for row in self.rows:
            if row.config.stack == REFERENCE_STACK:
                return row.percentile(50)
        return None

    def summaries(self) -> list[dict[str, Any]]:
        """Every row in the issue's shape."""
        jt = self.jt_p50()
        return [row.summary(jt) for row in self.rows]

    def to_json(self) -> dict[str, Any]:
        """Return ``{"machine", "versions", "rows"}`` (NaN and inf as ``None``), and ``interrupted``
        (``runs_done``, ``runs_planned``) for a run stopped by Ctrl-C."""
        report = {"machine": self.machine, "versions": self.versions, "rows": self.summaries()}
        if self.settings.get("interrupted"):
            report["interrupted"] = {k: self.settings[k] for k in ("runs_done", "runs_planned")}
        return json_safe(report)

    def to_markdown(self, command: str | None = None) -> str:
        """Return the table as Markdown, with the machine, the versions and the failure split."""
        lines = []
        s = self.settings
        lines.append(
            f"Push scenario on the {s.get('robot', 'panda')}, Kp = {s.get('kp', float('nan')):g} N/m, "
            f"{s.get('steps')} steps of 1 ms per run "
            f"(first {s.get('warmup')} left out of the timings), {s.get('repeat', 1)} run(s) per row. "
            f"Machine: {self.machine.get('cpu')}, {self.machine.get('cores')} cores, {self.machine.get('os')}"
            + (f" (1-min load {self.machine['load_average_1min']} at start)" if "load_average_1min" in self.machine else "")
            + "."
        )
        lines.append("")
        lines.append("Versions: " + ", ".join(f"{k} {v}" for k, v in self.versions.items() if v) + ".")
        if command:
            lines += ["", f"Command: `{command}`"]
        if s.get("interrupted"):
            lines += ["", f"Interrupted (Ctrl-C) after {s.get('runs_done')} of {s.get('runs_planned')} runs: "
                      "the table holds the configurations that ran."]
        lines += [
            "",
            "| stack | solver | warm | p50 [µs] | p99 [µs] | max [µs] | > 1 ms | dynamics p50 | assembly p50 "
            "| solve p50 | iters p50 | failures (brake / degraded / violating) | mean err [mm] | ratio to jt "
            "| ratio to jt, same states | CPU p99 [µs] | steps by path |",
            "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: "
            "| ---: | --- |",
        ]
        jt = self.jt_p50()
        for row in self.rows:
            r = row.summary(jt)
            ph = r["phase_p50_us"]
            warm = "-" if r["solver"] == CLOSED_FORM else ("warm" if r["warm_start"] else "cold")
            its = "-" if r["iterations_p50"] is None else f"{r['iterations_p50']:g}"
            fail = (
                f"{r['failures']} ({int(row.brake.sum())} / {int(row.degraded.sum())} / {int(row.violating.sum())}"
                + (f" / {row.unrun} not run: budget spent" if row.unrun else "") + ")"
            )
            solver = r["solver"] if r["realtime"] else f"{r['solver']} (not real-time)"
            lines.append(
                f"| `{r['stack']}` | {solver} | {warm} | {r['p50_us']:.0f} | {r['p99_us']:.0f} "
                f"| {r['max_us']:.0f} | {r['deadline_miss_1khz'] * 100:.1f} % | {_fmt(ph['dynamics'])} "
                f"| {_fmt(ph['assembly'])} | {_fmt(ph['solve'])} | {its} | {fail} "
                f"| {_fmt(r['mean_err_m'] * 1000, '.3f')} | {_fmt(r['ratio_to_jt'], '.2f')} "
                f"| {_fmt(r['ratio_to_jt_same_states'], '.2f')} | {_fmt(r['cpu_p99_us'], '.0f')} | "
                + ", ".join(f"{name} {share * 100:.1f} %" for name, share in r["path_share"].items()) + " |"
            )
        lines += [
            "",
            "Times are the controller call per control step [µs]; phases are medians of "
            "`QPController.phase_us` (closed-form rows: their Pinocchio call timed again, the rest is "
            "assembly). `> 1 ms`: share of steps over the 1 kHz deadline. Failures are steps on which "
            "the solver failed on the first level (brake torque), on a lower level (levels above kept), "
            f"or returned a point violating a constraint by more than {VIOLATION_TOLERANCE:g}; no second "
            "solver rescues a level; counted over all runs of the row (warm-up steps included). "
            "`mean err`: mean |x - x_d| from 1 s to the push start. `ratio to jt`: p50 over the `jt` "
            "row's; `ratio to jt, same states`: p50 over the J^T law's timed on this row's states in its "
            "own loop, right after each step (the same load; the machine's speed drifts between rows). "
            "`CPU p99`: the controller thread's "
            "CPU time per step (the wall time less what other processes took). `steps by path`: "
            "`compiled` (the compiled step's closed form, no solver), `kkt` (the reference path's closed "
            "form), `equality-first` (one QP, the levels above as equalities), `levels` (level by level), "
            "or a fallback rung. `(not real-time)`: a back-end reached through qpsolvers, measured but "
            "exempt from the 1 ms target (JSON `realtime: false`): "
            + "; ".join(f"{name}: {why}" for name, why in NOT_REALTIME_REASON.items()) + ".",
        ]
        return "\n".join(lines) + "\n"

    def plot(self, path: str | Path) -> Path:
        """Write the bar chart: median step time per row, p99 whisker, log scale, the 1 ms line."""
        from matplotlib.figure import Figure  # no pyplot: no GUI backend, never a window

        path = Path(path)
        summaries = self.summaries()
        n = len(summaries)
        fig = Figure(figsize=(max(7.0, 0.75 * n + 2.5), 5.2), layout="constrained")
        ax = fig.subplots()
        stacks = list(dict.fromkeys(r["stack"] for r in summaries))
        colors = {name: f"C{i}" for i, name in enumerate(stacks)}
        x = np.arange(n)
        p50 = np.array([r["p50_us"] for r in summaries])
        p99 = np.array([r["p99_us"] for r in summaries])
        ax.bar(x, p50, color=[colors[r["stack"]] for r in summaries], width=0.7, zorder=2)
        ax.vlines(x, p50, np.maximum(p99, p50), color="k", lw=1, zorder=3)
        ax.scatter(x, p99, marker="_", s=120, color="k", zorder=3, label="p99")
        for i, r in enumerate(summaries):
            if r["failures"]:
                ax.annotate(f"{r['failures']}\nfailed", (i, p99[i]), textcoords="offset points", xytext=(0, 4),
                            ha="center", fontsize=7, color="C3")
        ax.axhline(DEADLINE_US, color="C3", ls="--", lw=1.2, label="1 kHz deadline (1 ms)", zorder=1)
        ax.set_yscale("log")
        ax.set_xticks(x)
        ax.set_xticklabels(
            ["closed\nform" if r["solver"] == CLOSED_FORM
             else f"{r['solver']}\n{'warm' if r['warm_start'] else 'cold'}" for r in summaries],
            fontsize=8,
        )
        ax.set_xlabel("solver and warm start (bars coloured by stack)")
        ax.set_ylabel("controller step time [µs], log scale (bar: p50, tick: p99)")
        handles = [_patch(colors[name], name) for name in stacks]
        legend1 = ax.legend(handles=handles, title="stack", loc="upper left", fontsize=8)
        ax.add_artist(legend1)
        ax.legend(loc="upper right", fontsize=8)
        ax.grid(axis="y", which="both", alpha=0.3, zorder=0)
        top = max(float(np.nanmax(p99)), DEADLINE_US) * 3.0
        ax.set_ylim(max(1.0, float(np.nanmin(p50)) / 3.0), top)
        ax.set_title(
            f"Control step time per stack and solver, push scenario ({self.settings.get('steps')} steps; "
            f"{self.machine.get('cpu')}, {self.machine.get('cores')} cores)", fontsize=9,
        )
        make_folder(path.parent)
        fig.savefig(path, dpi=120)
        return path

    def write(self, out_dir: str | Path, command: str | None = None) -> dict[str, Path]:
        """Write ``bench.md``, ``bench.json`` and ``bench.png`` into ``out_dir``; return their paths."""
        out = Path(out_dir)
        make_folder(out)
        paths = {"md": out / "bench.md", "json": out / "bench.json", "png": out / "bench.png"}
        paths["md"].write_text(self.to_markdown(command))
        paths["json"].write_text(json.dumps(self.to_json(), indent=2, allow_nan=False) + "\n")
        self.plot(paths["png"])
        return paths


def _patch(color: str, label: str) -> Any:
    from matplotlib.patches import Patch

    return Patch(color=color, label=label)


def _fmt(value: float | None, spec: str = ".0f") -> str:
    return "-" if value is None or not math.isfinite(value) else format(value, spec)


@contextlib.contextmanager
def _quiet() -> Iterator[None]:
    """Silence solver warnings and the controllers' first-failure log: the table counts them."""
    logger = logging.getLogger("wbc.qp_controller")
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings(), silence_native_stdout():
            warnings.simplefilter("ignore")
            yield
    finally:
        logger.setLevel(level)


def run_configuration(
    config: Configuration,
    steps: int,
    warmup: int = 50,
    kp: float = 1500.0,
    progress: ProgressBar | None = None,
    robot: Robot | None = None,
    budget_s: float | None = ROW_BUDGET_S,
) -> Row:
    """Run one configuration through the push scenario and return its measurements.

    Args:
        config: Stack, solver and warm start.
        steps: Control steps of the run (1 ms each on the Panda).
        warmup: First steps left out of the timings (they are simulated, and
            count in ``mean_err_m``).
        kp: Task stiffness [N/m].
        progress: Progress bar to advance, or ``None``.
        robot: The robot (built once by :func:`run_benchmark`); default the
            stack's own.
        budget_s: Controller time after which the run stops [s] (the steps
            not run count as failures); ``None`` for no limit.

    Raises:
        UnknownStack: ``config.stack`` is not registered.
    """
    from wbc.robots import panda
    from wbc.apps.scenario import Scenario

    spec = STACKS.get(config.stack)
    if spec is None:
        raise UnknownStack(config.stack, list(STACKS))
    if robot is None:
        robot = spec.robot() if spec.robot is not None else panda()
    dt = float(robot.dt)
    duration = steps * dt
    scenario = (spec.scenario(duration) if spec.scenario is not None
                else Scenario(reference=robot.circle, duration=duration))
    controller = spec.make(robot, scenario.reference, kp, config.solver, config.warm_start)
    jt = STACKS[REFERENCE_STACK].make(robot, scenario.reference, kp, CLOSED_FORM, False)
    return time_controller(robot, controller, scenario, config, warmup, spec.dynamics, progress, budget_s, jt)[0]


def time_controller(
    robot: Robot,
    controller: Controller,
    scenario: Scenario,
    config: Configuration,
    warmup: int = 50,
    dynamics: Callable[[Robot, Any, np.ndarray, np.ndarray], Any] | None = None,
    progress: ProgressBar | None = None,
    budget_s: float | None = None,
    jt: Controller | None = None,
) -> tuple[Row, RunLog | None]:
    """Run any controller through a scenario and time every step, as :func:`run_configuration` does.

    For a study of controllers that are not in :data:`STACKS` (the scaling
    study in ``benchmarks/``): a :class:`~wbc.qp_controller.QPController`
    gives its phases, iterations and failures; any other controller its call
    time (and its dynamics phase if ``dynamics`` repeats its Pinocchio call).

    Args:
        robot: The robot.
        controller: The controller (a QP controller should have ``second_opinion=None``).
        scenario: What to run; its duration sets the number of steps.
        config: Labels of the row (stack, solver, warm start).
        warmup: First steps left out of the timings.
        dynamics: ``dynamics(robot, data, q, v)``, the law's Pinocchio call, for non-QP controllers.
        progress: Progress bar to advance, or ``None``.
        budget_s: Controller time after which the run stops [s]; ``None`` for no limit.
        jt: The J^T law to time on the same states after each step (``jt_same_states_p50_us``), or ``None``.

    Returns:
        The row and the run's log (``None`` if the budget stopped the run).
    """
    from wbc.qp_controller import QPController
    from wbc.apps.scenario import run

    steps = int(round(scenario.duration / float(robot.dt)))
    spec = StackSpec(config.stack, "", lambda *_: controller, qp=isinstance(controller, QPController),
                     dynamics=dynamics)
    recorder = _Recorder(controller, spec, steps, progress, config.label, budget_s, jt)
    log: RunLog | None
    with _quiet():
        try:
            log = run(robot, recorder, scenario)
        except _BudgetExceeded:
            log = None
            if progress is not None:
                progress.advance(steps - (recorder.k - recorder.k % 100))
    k = recorder.k
    timed = slice(warmup if k > warmup else 0, k)
    row = Row(
        config=config,
        total_us=recorder.total_us[timed].copy(),
        phase_us={p: v[timed].copy() for p, v in recorder.phase_us.items()},
        iterations=recorder.iterations[timed].copy(),
        brake=recorder.brake[: recorder.k].copy(),
        degraded=recorder.degraded[: recorder.k].copy(),
        violation=recorder.violation[: recorder.k].copy(),
        mean_err_m=[mean_tracking_error(log) if log is not None else float("nan")],
        steps=steps,
        warmup=warmup,
        unrun=steps - k,
        cpu_us=recorder.cpu_us[timed].copy(),
        paths=recorder.paths[timed],
        jt_us=recorder.jt_us[timed].copy(),
    )
    return row, log


def _merge(a: Row, b: Row) -> Row:
    return Row(
        config=a.config,
        total_us=np.concatenate([a.total_us, b.total_us]),
        phase_us={p: np.concatenate([a.phase_us[p], b.phase_us[p]]) for p in PHASES},
        iterations=np.concatenate([a.iterations, b.iterations]),
        brake=np.concatenate([a.brake, b.brake]),
        degraded=np.concatenate([a.degraded, b.degraded]),
        violation=np.concatenate([a.violation, b.violation]),
        mean_err_m=a.mean_err_m + b.mean_err_m,
        steps=a.steps,
        warmup=a.warmup,
        unrun=a.unrun + b.unrun,
        cpu_us=np.concatenate([a.cpu_us, b.cpu_us]),
        paths=a.paths + b.paths,
        jt_us=np.concatenate([a.jt_us, b.jt_us]),
    )


def run_benchmark(
    stacks: Sequence[str] | None = None,
    solvers: Sequence[str] | None = None,
    steps: int = 8000,
    warmup: int = 50,
    kp: float = 1500.0,
    repeat: int = 1,
    progress: bool | ProgressBar = False,
    budget_s: float | None = ROW_BUDGET_S,
    robot: Robot | None = None,
    stop: Callable[[], bool] | None = None,
) -> BenchResult:
    """Time every configuration on the push scenario.

    Once ``stop()`` returns true (Ctrl-C), no further run starts: the result
    holds the configurations that ran (``settings["interrupted"]`` is then
    true, ``settings["runs_done"]`` and ``settings["runs_planned"]`` count them).

    Args:
        stacks: Stack names (default all of :data:`STACKS`); ``jt`` is always added.
        solvers: Solver names (default every available one).
        steps: Control steps per run, > ``warmup``; 8000 is the lab's 8 s scenario.
        warmup: First steps of each run left out of the timings, >= 0.
        kp: Task stiffness of every stack [N/m].
        repeat: Runs per configuration, interleaved (every configuration once,
            then again, in rotated order), so a change of the machine's load
            hits every row alike; the timings are pooled.
        progress: Draw a progress bar on stderr (or pass a :class:`ProgressBar`).
        budget_s: Controller time per run after which it stops [s]; the
            steps not run count as failures (``None``: no limit).
        robot: The robot of the stacks that bring none of their own, on its
            circle (``robot.circle``); default the Panda.
        stop: Asked before each run; ``None`` never stops.

    Returns:
        The measurements, with the machine and the library versions.

    Raises:
        UnknownStack: Unknown stack name.
        SolverNotAvailable: Unknown solver name (the message lists the available ones).
        WbcError: ``steps``, ``warmup`` or ``repeat`` out of range.
    """
    steps, warmup, repeat = int(steps), int(warmup), int(repeat)
    if warmup < 0 or steps <= warmup:
        msg = f"steps must exceed warmup >= 0, got steps = {steps}, warmup = {warmup}"
        raise WbcError(msg)
    if repeat < 1:
        msg = f"repeat must be >= 1, got {repeat}"
        raise WbcError(msg)
    if not (math.isfinite(kp) and kp > 0):
        msg = f"kp must be a positive number [N/m], got {kp}"
        raise WbcError(msg)
    configs = configurations(stacks, solvers)
    bar = progress if isinstance(progress, ProgressBar) else (
        ProgressBar(len(configs) * repeat * steps) if progress else None
    )
    from wbc.robots import panda

    machine = machine_info()
    robots: dict[str, Robot] = {}
    rows: dict[Configuration, Row] = {}
    done, interrupted = 0, False
    try:
        for r in range(repeat):
            shift = r % len(configs)
            for config in configs[shift:] + configs[:shift]:
                if stop is not None and stop():
                    interrupted = True
                    break
                spec = STACKS[config.stack]
                key = spec.name if spec.robot is not None else ""
                if key not in robots:
                    robots[key] = spec.robot() if spec.robot is not None else (robot or panda())
                row = run_configuration(config, steps, warmup, kp, bar, robots[key], budget_s)
                rows[config] = _merge(rows[config], row) if config in rows else row
                done += 1
                if bar is not None:
                    bar.row_done(config.label)
            if interrupted:
                break
    finally:
        if bar is not None:
            bar.close()
    settings: dict[str, Any] = {"steps": steps, "warmup": warmup, "kp": kp, "repeat": repeat, "budget_s": budget_s,
                                "robot": "panda" if robot is None else robot.name}
    if interrupted:
        settings.update(interrupted=True, runs_done=done, runs_planned=len(configs) * repeat)
    return BenchResult(machine, library_versions(), [rows[c] for c in configs if c in rows], settings)

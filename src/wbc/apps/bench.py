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
import logging
import math
import time
import warnings
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._io import json_safe, silence_native_stdout  # noqa: F401 - re-exported for the benchmarks
from wbc.apps.bench_result import (  # noqa: F401 - re-exported: the results are part of wbc.apps.bench
    BenchResult,
    Row,
    library_versions,
    machine_info,
    mean_tracking_error,
)
from wbc.apps.bench_stacks import (  # noqa: F401 - re-exported: the stacks are part of wbc.apps.bench
    CLOSED_FORM,
    DEADLINE_US,
    LIBRARIES,
    PHASES,
    REFERENCE_STACK,
    ROW_BUDGET_S,
    ROW_KEYS,
    STACKS,
    VIOLATION_TOLERANCE,
    WARM_START_SOLVERS,
    Configuration,
    StackSpec,
    configurations,
    default_solvers,
    default_stacks,
    warm_start_settings,
)
from wbc.apps.bench_custom import user_task
from wbc.apps.bench_progress import ProgressBar  # noqa: F401 - re-exported: the bar is part of wbc.apps.bench
from wbc.apps.runner import LeaveRun
from wbc.controller import Controller, StepResult, parameters
from wbc.exceptions import UnknownStack, WbcError
from wbc.solve import prepare_level_kernels
from wbc.status import Rung

if TYPE_CHECKING:
    from collections.abc import Callable, Iterator, Sequence

    from wbc.apps.scenario import RunLog, Scenario
    from wbc.robot import Robot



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
        #: The user's Python task of an osc-custom controller (its residual timed on each step's state), or None.
        self.user_task = user_task(inner)
        self.user_us = np.full(steps, np.nan)
        self.user_warm_us = np.full(steps, np.nan)  # the same call again right after the step (warm caches)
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

    def describe(self) -> dict[str, Any]:
        return parameters(self.name, self.gains, solver=self.solver)

    def reset(self) -> None:
        self.inner.reset()

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        return self.step(q, v, t).tau

    def step(self, q: np.ndarray, v: np.ndarray, t: float) -> StepResult:
        """The timed call ``inner(q, v, t)`` and its record; the result holds its torque and time.

        The runner's entry point (one call a step around the timed one, as
        15af133's ``__call__``): the rung of the result is a closed-form law's,
        so the runner counts no fallback; the row counts the inner controller's.
        """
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
            if self.user_task is not None:  # the user task's own compute_residual, timed in the step it ran in
                step = inner.compiled_step  # type: ignore[attr-defined]
                if step is not None and step.hybrid:
                    self.user_us[self.k] = step.user_us
                    self.user_warm_us[self.k] = _timed_residual(self.user_task, step.user_state, t)
        self._record(q, v, total, degraded_before)
        self.elapsed_us += total
        if self.elapsed_us > self.budget_us:
            raise _BudgetExceeded
        return StepResult(tau, None, Rung.CLOSED_FORM, "closed-form", phase_us={"total": total})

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


def _timed_residual(task: Any, state: Any, t: float) -> float:
    """The time of ``task.compute_residual(state, t)`` [µs]."""
    start = time.perf_counter_ns()
    task.compute_residual(state, t)
    return (time.perf_counter_ns() - start) * 1e-3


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
    if spec.qp:  # set-up, not a step: the level-by-level solve's kernels load (or compile) once, untimed
        prepare_level_kernels()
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
        user_us=recorder.user_us[timed].copy(),
        user_warm_us=recorder.user_warm_us[timed].copy(),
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
        user_us=np.concatenate([a.user_us, b.user_us]),
        user_warm_us=np.concatenate([a.user_warm_us, b.user_warm_us]),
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
    order = [c for r in range(repeat) for c in configs[r % len(configs):] + configs[:r % len(configs)]]
    bar = progress if isinstance(progress, ProgressBar) else (
        ProgressBar(len(configs) * repeat * steps, plan=[c.label for c in order]) if progress else None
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

"""The one simulation loop: a controller on the MuJoCo plant, step by step, with hooks.

Every application that simulates (the push scenario, the soak, the wipe, the
live viewer) runs this loop; what differs between them lives in hooks. One
step at time :math:`t = k\\,\\Delta t`:

1. MuJoCo computes the state; ``(q, v)`` are read (:meth:`MujocoSim.observe`).
2. Each hook's :meth:`Hook.before` sees the state: it sets targets, arms a
   push on the plant (:attr:`Runner.push_active`), adds wrenches
   (:attr:`Runner.xfrc`), or stops the run (:meth:`Runner.stop`: the step
   is then not taken).
3. The controller's step (:meth:`wbc.Controller.step`) returns the
   :class:`wbc.StepResult` of ``(q, v, t)``, timed: the torque, the rung and
   path that produced it, the phases' times, the contact forces. It is
   :attr:`Runner.result` for the hooks of that step, and the runner counts the
   steps of each fallback rung (:attr:`Runner.fallbacks`).
4. Each hook's :meth:`Hook.command` may replace the torque sent (the soak
   holds the last finite one).
5. MuJoCo applies it (its motors clip to their range) with the push and the
   wrenches, and integrates one period.
6. Each hook's :meth:`Hook.after` logs what it needs.

Real-time pacing belongs to the caller that has a clock to keep (the viewer
steps the runner as many times as wall time asks).
"""

from __future__ import annotations

import math
import sys
import time
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from wbc.apps.sim import MujocoSim
from wbc.controller import Controller, StepResult
from wbc.exceptions import TaskDefinitionError
from wbc.status import FALLBACK_CHAIN, ControlStatus, Rung

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from wbc.robot import Robot


class LeaveRun(Exception):
    """Raised by a controller (a timing wrapper) to leave the loop at once: never caught by the runner."""


#: The per-step methods of a hook, in the order a step calls them.
PHASES = ("before", "command", "after")


class Hook:
    """A part of a run; each method is optional (the defaults do nothing, and the runner does not call them)."""

    def does(self, phase: str) -> bool:
        """Whether the hook does something at ``phase`` (one of :data:`PHASES`); the runner calls only those.

        Asked when the run starts and when :attr:`Runner.hooks` is set; by default whether the
        hook's method is its own, not this class's (which does nothing).
        """
        return getattr(getattr(self, phase), "__func__", None) is not getattr(Hook, phase)

    def start(self, runner: Runner) -> None:
        """Called once, after the controller was reset and started, before the first step."""

    def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Called with the state of step ``k`` at time ``t`` [s], before the controller."""

    def command(self, runner: Runner, k: int, t: float, tau: np.ndarray) -> np.ndarray:
        """Return the torque to send [N·m] given the controller's ``tau``; default ``tau``."""
        return tau

    def after(
        self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, compute_us: float
    ) -> None:
        """Called after MuJoCo's step, with the state read before it and the controller's time [µs]."""


class StopRequest(Hook):
    """Stops the run at the next step once :meth:`request` was called (a signal handler calls it).

    The step under way when the request comes is finished and logged; the
    next one is not taken, so a run's log ends on a whole step.
    """

    def __init__(self) -> None:
        self.requested = False

    def request(self) -> None:
        """Ask the run to stop before its next step (safe to call from a signal handler)."""
        self.requested = True

    def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Stop the runner if asked."""
        if self.requested:
            runner.stop()


class Progress(Hook):
    """Reports a long run's progress on a text stream: simulated time done, wall time spent.

    On a terminal one line is rewritten in place; elsewhere a line is
    written at the first step and then every ``interval`` seconds of wall time.

    Args:
        stream: Where to write (``sys.stderr``).
        steps: Steps the run will take.
        label: What starts each line (``"wbc push"``).
        interval: Wall time between two reports [s].
    """

    def __init__(self, stream: TextIO, steps: int, label: str, interval: float = 5.0) -> None:
        self.stream, self.steps, self.label, self.interval = stream, steps, label, interval
        self.tty = stream.isatty()
        self.begin = self.last = 0.0
        self.written = False

    def start(self, runner: Runner) -> None:
        """Start the wall clock."""
        self.begin = time.perf_counter()
        self.last = -math.inf

    def after(
        self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, compute_us: float
    ) -> None:
        """Report if the interval has passed (checked every 100 steps)."""
        if k % 100:
            return
        now = time.perf_counter()
        if now - self.last < self.interval:
            return
        self.last = now
        done = k + 1
        line = (f"{self.label}: {done * runner.dt:.1f} s of {self.steps * runner.dt:g} s simulated "
                f"({100.0 * done / self.steps:.1f} %) in {now - self.begin:.1f} s; Ctrl-C stops and keeps what ran")
        self.stream.write(f"\r{line}" if self.tty else f"{line}\n")
        self.stream.flush()
        self.written = True

    def close(self) -> None:
        """End the in-place line on a terminal."""
        if self.tty and self.written:
            self.stream.write("\n")
            self.stream.flush()


class Runner:
    """A controller on a robot's MuJoCo plant, stepped one control period at a time.

    Args:
        robot: The robot (its ``mj_model`` is the plant).
        controller: The controller, a :class:`wbc.Controller` (its
            :meth:`~wbc.Controller.step` gives each step's
            :class:`wbc.StepResult`) or a driver with ``reset()``,
            ``start(q, v)`` and ``driver(q, v, t) -> tau`` or a
            :class:`wbc.StepResult` (a walker's: a bare torque makes
            steps' results hold the torque and its time only); it is reset and
            started on the first step.
        hooks: The run's parts, called in order each step (those whose
            :meth:`Hook.does` says so at each phase); read when the run
            starts and whenever :attr:`hooks` is set again, not when the list
            is changed in place.
        q0: Start configuration [rad]; ``None`` for the robot's home (a
            floating robot's balance stance).
        catch_errors: Whether an exception the controller raises ends the run
            (kept in :attr:`error`, the step not taken) instead of leaving
            the loop; :func:`wbc.apps.scenario.run` sets it.
        sim: The plant, if not a :class:`~wbc.apps.sim.MujocoSim` of the
            robot started at ``q0``: anything with ``timestep``, ``observe()``
            and ``step(tau, push, xfrc)``.

    Attributes:
        controller: The controller in the loop; a new one (the live viewer's
            switch) takes the next step.
        hooks: The run's parts.
        sim: The plant.
        result: The :class:`wbc.StepResult` of the step under way (of the last
            one after it), ``None`` before the first.
        fallbacks: Steps of the run each fallback rung produced, by rung name
            (``relaxed``, ``jt``, ``brake``), from the steps' results.
        first_fallback: The first fallback step's status
            (:meth:`wbc.status.ControlStatus.as_dict`), or ``None``.
        support_lost: On a floating base, when and why the support was lost
            (:func:`support_lost`: the first step the controller fell to the
            brake, or a contact's normal force was negative), as ``{"t_s",
            "why", "rung", "reason"}``; ``None`` while it holds. Said once on
            stderr when it happens.
        k: Steps taken.
        push_active: Whether the push set on the plant (``sim.set_push``)
            acts in the coming step; hooks set it in :meth:`Hook.before`,
            it is cleared after each step.
        xfrc: Extra wrenches on the bodies in the coming step, ``(n_body, 6)``
            [N, N·m], or ``None``; cleared after each step.
        stopped: Whether a hook stopped the run.
        error: ``(t, exception)`` if the controller raised at time ``t`` (a
            reference or a user callback that failed) or a hook failed the
            step (:meth:`fail`): the run stopped there, that step not taken;
            ``None`` otherwise.
    """

    def __init__(
        self,
        robot: Robot,
        controller: Controller,
        hooks: Sequence[Hook] = (),
        q0: np.ndarray | None = None,
        catch_errors: bool = False,
        sim: Any = None,
    ) -> None:
        self.robot = robot
        self.controller = controller
        self._stepping: Any = None  # the controller self._step is of (bound on the step it is first seen)
        self._step: Callable[..., StepResult] | None = None
        self.hooks = list(hooks)
        self._hooked: list[Hook] | None = None  # the list self._calls are of (bound when the run starts)
        self._calls: dict[str, list[Any]] = {phase: [] for phase in PHASES}
        self.sim = MujocoSim(robot, q0) if sim is None else sim
        self.dt = self.sim.timestep
        self.k = 0
        self.push_active = False
        self.xfrc: np.ndarray | None = None
        self.stopped = False
        self.error: tuple[float, Exception] | None = None
        self.catch_errors = catch_errors
        self.result: StepResult | None = None
        self.fallbacks = {rung.value: 0 for rung in FALLBACK_CHAIN}
        self.first_fallback: dict[str, Any] | None = None
        self.support_lost: dict[str, Any] | None = None
        self._floating = robot.floating
        self._started = False

    @property
    def support_lost_at(self) -> float | None:
        """The time the support was lost [s] (:attr:`support_lost`), or ``None`` (the JSON's ``support_lost_at_s``)."""
        return None if self.support_lost is None else self.support_lost["t_s"]

    @property
    def t(self) -> float:
        """Time of the next step [s]."""
        return self.k * self.dt

    def stop(self) -> None:
        """End the run after the current step (a hook calls it)."""
        self.stopped = True

    def fail(self, t: float, error: Exception) -> None:
        """End the run on an error at time ``t`` [s] (kept in :attr:`error`); the step under way is not taken.

        The runner calls it when the controller raises (with ``catch_errors``);
        a hook calls it from :meth:`Hook.before` or :meth:`Hook.command` when
        a user callback it runs fails, or the torque is unusable.
        """
        if self.error is None:
            self.error = (t, error)
        self.stopped = True

    def start(self) -> None:
        """Reset and start the controller on the plant's state, then the hooks (once)."""
        if self._started:
            return
        self._started = True
        self.controller.reset()
        self.controller.start(*self.sim.observe())
        for hook in self.hooks:
            hook.start(self)
        self._bind_hooks()

    def _bind_hooks(self) -> None:
        """Keep each phase's methods of the hooks that do something there (:meth:`Hook.does`)."""
        hooks = self._hooked = self.hooks
        self._calls = {phase: [getattr(h, phase) for h in hooks if _does(h, phase)] for phase in PHASES}

    def step(self) -> np.ndarray:
        """Run one control step and return the torque the controller commanded [N·m].

        If a hook stops the run in :meth:`Hook.before`, nothing is commanded
        or integrated and zeros are returned.
        """
        if not self._started:
            self.start()
        if self.hooks is not self._hooked:
            self._bind_hooks()
        controller = self.controller
        if controller is not self._stepping:  # (identity, no call a step: a new controller is bound once)
            self._stepping = controller
            self._step = controller.step if isinstance(controller, Controller) else _driver_step(controller)
        calls = self._calls
        k = self.k
        t = k * self.dt
        q, v = self.sim.observe()
        for before in calls["before"]:
            before(self, k, t, q, v)
        if self.stopped:  # a hook ended the run before this step's command
            self.push_active, self.xfrc = False, None
            return np.zeros(self.robot.nv)
        begin = time.perf_counter_ns()
        try:
            result = self._step(q, v, t)  # type: ignore[misc]
        except LeaveRun:
            raise
        except Exception as error:  # a reference or callback that raised ends the run, kept
            if not self.catch_errors:
                raise
            self.fail(t, error)
            self.push_active, self.xfrc = False, None
            return np.zeros(self.robot.nv)
        compute_us = (time.perf_counter_ns() - begin) * 1e-3
        self.result = result
        tau = result.tau
        if result.rung in FALLBACK_CHAIN:
            self.fallbacks[result.rung.value] += 1
            if self.first_fallback is None:
                self.first_fallback = ControlStatus(result.rung, t, result.reason, result.violations,
                                                    result.shortfalls, result.kept_levels).as_dict()
        if self._floating and self.support_lost is None:
            self.support_lost = support_lost(t, result)
            if self.support_lost is not None:
                lost = self.support_lost
                print(f"support lost at t = {t:.4f} s: {lost['why']}"
                      + (f" ({lost['reason']})" if lost["reason"] else ""), file=sys.stderr)
        sent = tau
        for command in calls["command"]:
            sent = command(self, k, t, sent)
        if self.error is not None:  # a hook failed the step (:meth:`fail`): it is not taken
            self.push_active, self.xfrc = False, None
            return np.zeros(self.robot.nv)
        self.sim.step(sent, push=self.push_active, xfrc=self.xfrc)
        for after in calls["after"]:
            after(self, k, t, q, v, tau, compute_us)
        self.push_active = False
        self.xfrc = None
        self.k += 1
        return tau

    def run(self, steps: int) -> int:
        """Run up to ``steps`` steps (fewer if a hook stops the run); return the number run.

        Raises:
            TaskDefinitionError: ``steps`` is below 1.
        """
        if steps < 1:
            msg = f"a run needs at least one control period ({self.dt:g} s), got {steps} steps"
            raise TaskDefinitionError(msg)
        done = 0
        while done < steps and not self.stopped:
            self.step()
            done += 1
        return done

    def steps_for(self, duration: float) -> int:
        """Number of control periods in ``duration`` [s].

        Raises:
            TaskDefinitionError: Shorter than one period.
        """
        n = round(duration / self.dt)
        if n < 1:
            msg = f"duration must be at least one control period ({self.dt:g} s), got {duration:g} s"
            raise TaskDefinitionError(msg)
        return int(n)


#: A contact's normal force below this is pulling on the floor [N]: the support is lost
#: (a relaxed QP's zero forces come out as ``-1e-12``, not a pull).
PULL_N = -1e-6


def support_lost(t: float, result: StepResult) -> dict[str, Any] | None:
    """Whether the step at time ``t`` [s] of a floating base lost its support, and why; ``None`` if not.

    Lost: the controller fell to the brake (no QP held the contacts), or a
    contact's normal force (the QP's, or the brake's held forces, world
    :math:`z`) is below :data:`PULL_N`, the floor pulling the foot.

    Returns:
        ``{"t_s", "why", "rung", "reason"}``: the time, what was seen (the
        brake, the contacts that pull and their forces [N]), the rung and the
        status reason of the step.
    """
    pulling = {name: float(f[2]) for name, f in result.forces.items() if f[2] < PULL_N}
    pull = ", ".join(f"{name} {fz:.1f} N" for name, fz in pulling.items())
    if result.rung is Rung.BRAKE:
        why = "the controller fell to the brake" + (f"; held normal forces negative: {pull}" if pull else "")
    elif pulling:
        why = f"negative normal force at {pull} on the {result.rung.value} rung"
    else:
        return None
    return {"t_s": t, "why": why, "rung": result.rung.value, "reason": result.reason}


def _does(hook: Any, phase: str) -> bool:
    """Whether ``hook`` does something at ``phase`` (:meth:`Hook.does`; an object that is no :class:`Hook`: yes)."""
    does = getattr(hook, "does", None)
    return bool(does(phase)) if does is not None else True


def _driver_step(driver: Callable[[np.ndarray, np.ndarray, float], np.ndarray]) -> Callable[..., StepResult]:
    """A driver's ``driver(q, v, t)`` as a step giving a :class:`wbc.StepResult`: its own, or its torque and time."""

    def step(q: np.ndarray, v: np.ndarray, t: float) -> StepResult:
        start = time.perf_counter_ns()
        tau = driver(q, v, t)
        total = (time.perf_counter_ns() - start) * 1e-3
        if isinstance(tau, StepResult):  # a driver that gives its controller's result
            return tau
        return StepResult(tau, None, Rung.CLOSED_FORM, "driver", phase_us={"total": total})

    return step

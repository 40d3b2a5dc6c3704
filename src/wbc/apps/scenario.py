"""The one scenario of every application (:class:`Scenario`, :class:`Push`), and the arm's push run (:func:`run`).

The push run traces a reference, gets pushed, logs everything
(:class:`wbc.apps.log.RunLog`) and measures.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import reference as validated_reference
from wbc._validation import scalar, vector
from wbc.apps.faults import Faults
from wbc.apps.log import LOGGED, Columns, Log, RunLog, columns_of  # noqa: F401 - the push run's log, re-exported
from wbc.apps.runner import Hook, Runner
from wbc.apps.stream import CHUNK_STEPS
from wbc.exceptions import TaskDefinitionError, WbcError

if TYPE_CHECKING:
    from collections.abc import Sequence
    from pathlib import Path

    from wbc.controller import Controller
    from wbc.robot import Robot
    from wbc.trajectory import Reference


class RunAborted(WbcError):
    """The controller raised mid-run (a reference or a user callback that failed).

    :func:`run`, :func:`wbc.apps.soak.run_soak`, :func:`wbc.apps.wipe.run_wipe`
    and the live viewer (:class:`wbc.apps.viewer.LiveSession`) raise it.

    Attributes:
        t: Time of the step that failed [s].
        cause: What the controller (or the callback) raised.
        log: The run's log up to that step (a :class:`RunLog`, a
            :class:`wbc.apps.soak.SoakLog`, a :class:`wbc.apps.wipe.WipeLog`
            or a :class:`wbc.apps.viewer.LiveLog`), every step before it kept.
    """

    def __init__(self, t: float, cause: Exception, log: Any, controller: str | None = None,
                 steps: int | None = None) -> None:
        self.t, self.cause, self.log = t, cause, log
        name = log.controller if controller is None else controller
        steps = len(log.t) if steps is None else steps
        super().__init__(
            f"the controller {name!r} raised at t = {t:.6g} s (step {steps}): "
            f"{type(cause).__name__}: {cause}; the log keeps the {steps} steps before it"
        )


@dataclass(frozen=True)
class Push:
    """A constant external force on a body during a time window.

    Attributes:
        force: Force in world coordinates, shape ``(3,)`` [N]; the lab's is
            30 N along +x.
        start: Start time [s], >= 0.
        duration: Length of the window [s], >= 0.
        body: MuJoCo body it acts on; ``None`` for the robot's ``push_body``
            (the Panda's hand, as in the lab).
        offset: Point of application in the body frame, shape ``(3,)`` [m];
            ``None`` for the body's centre of mass (the lab's choice).
    """

    force: np.ndarray = (30.0, 0.0, 0.0)  # type: ignore[assignment]
    start: float = 3.0
    duration: float = 1.0
    body: str | None = None
    offset: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", vector("push force", self.force, 3))
        object.__setattr__(self, "start", scalar("push start", self.start, minimum=0.0))
        object.__setattr__(self, "duration", scalar("push duration", self.duration, minimum=0.0))
        if self.offset is not None:
            object.__setattr__(self, "offset", vector("push offset", self.offset, 3))
        if self.body is not None and (not isinstance(self.body, str) or not self.body):
            msg = f"push body must be a MuJoCo body name (a non-empty string) or None, got {self.body!r}"
            raise TaskDefinitionError(msg)

    @property
    def end(self) -> float:
        """End of the window [s]."""
        return self.start + self.duration

    def active(self, t: float, step: float = 0.0) -> bool:
        """Whether the push acts at time ``t`` (window ``[start, end)``).

        ``step``: the control step [s]. The ends are then compared half a step off, so the window holds
        ``duration / step`` steps from the one at ``start`` even when ``start`` and ``t`` are sums of
        steps that differ from ``duration`` by a rounding error (a push started at a key press's time).
        """
        half = 0.5 * step
        return self.start - half <= t < self.end - half


#: The push's fields by the legged constructors' names (``Scenario.push_start`` is ``Scenario.push.start``).
_PUSH_FIELDS = {"push_start": "start", "push_duration": "duration", "push_body": "body"}


@dataclass(frozen=True)
class Scenario:
    """What one run of any application does: its robot, how long, the push, the start, and the application's part.

    One class for every application. The fields every run has are here; what
    only one application reads is its ``settings``, a frozen dataclass of its
    own (:class:`wbc.apps.balance_scenario.BalanceSettings` for ``wbc balance``,
    :class:`wbc.apps.walk.WalkSettings` for the Go2's walk,
    :class:`wbc.apps.biped_walk.BipedSettings` for the G1's,
    :class:`wbc.apps.wipe_scenario.WipeScenario` for the wipe; ``None`` for the
    arm's push run, whose own part is ``reference``). The applications' old
    constructors (``wbc.apps.balance.Scenario(push_force=...)``,
    ``wbc.apps.walk.Scenario``, ``BipedScenario``) build this class, and a
    settings field reads as the scenario's own (``scenario.gait``).

    Attributes:
        reference: The arm's end-effector reference the run is scored against;
            ``None`` for the controller's own (:attr:`wbc.Controller.reference`:
            its first Cartesian task's target, or a closed-form law's reference).
        push: Perturbation; default the lab's 30 N, 1 s push at t = 3 s (the
            legged constructors' default: no force).
        duration: Simulated time [s], > 0.
        q0: Start configuration [rad]; ``None`` for the robot's home (the lab's;
            a floating base's balance stance).
        robot: The robot by name, for the applications that load their own
            (``"go2"``, ``"g1"``); ``None`` where the run is handed its robot
            (the arm's) or has one (the G1's walk).
        settings: The application's own part (above), or ``None``.
        faults: The plant's faults and model error for a floating base's run
            (:class:`wbc.apps.faults.Faults`: sensor noise and delay, the motors, an
            unmodelled payload, the floor's friction), or ``None`` for none.
    """

    reference: Reference | None = None
    push: Push = field(default_factory=Push)
    duration: float = 8.0
    q0: np.ndarray | None = None
    robot: str | None = None
    settings: Any = None
    faults: Any = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "duration", scalar("duration", self.duration, minimum=0.0, strict_minimum=True))
        validated_reference("reference", self.reference, optional=True)
        if not isinstance(self.push, Push):
            msg = f"push must be a wbc.apps.scenario.Push, got {self.push!r}"
            raise TaskDefinitionError(msg)
        if self.q0 is not None:
            object.__setattr__(self, "q0", vector("q0", self.q0))
        if self.faults is not None and not isinstance(self.faults, Faults):
            msg = f"faults must be a wbc.apps.faults.Faults or None, got {self.faults!r}"
            raise TaskDefinitionError(msg)
        if self.robot is not None and (not isinstance(self.robot, str) or not self.robot):
            msg = f"robot must be a robot's name (a non-empty string) or None, got {self.robot!r}"
            raise TaskDefinitionError(msg)
        if self.settings is not None and (not dataclasses.is_dataclass(self.settings) or isinstance(self.settings, type)):
            msg = f"settings must be an application's settings (a dataclass instance) or None, got {self.settings!r}"
            raise TaskDefinitionError(msg)

    def __getattr__(self, name: str) -> Any:
        """A field of :attr:`settings` read as the scenario's own (``scenario.gait``); ``push_start``,
        ``push_duration``, ``push_body``: the push's ``start`` [s], ``duration`` [s] and ``body`` (the legged
        constructors' names)."""
        if name in _PUSH_FIELDS and "push" in self.__dict__:
            return getattr(self.__dict__["push"], _PUSH_FIELDS[name])
        settings = self.__dict__.get("settings")
        if not name.startswith("__") and settings is not None and name in {f.name for f in dataclasses.fields(settings)}:
            return getattr(settings, name)
        msg = f"'Scenario' object has no attribute {name!r} (nor have its settings, {type(settings).__name__})"
        raise AttributeError(msg)

    def settings_of(self, kind: type, app: str) -> Any:
        """:attr:`settings`, checked to be a ``kind`` (the settings of the application ``app``).

        Raises:
            TaskDefinitionError: Another kind of settings (another application's scenario).
        """
        if not isinstance(self.settings, kind):
            msg = (f"{app} runs a Scenario whose settings are a {kind.__name__}, "
                   f"got {type(self.settings).__name__}: {self.settings!r}")
            raise TaskDefinitionError(msg)
        return self.settings

    @property
    def push_force(self) -> float:
        """The push's magnitude :math:`|f|` [N]."""
        return float(np.linalg.norm(self.push.force))

    @property
    def pushed(self) -> bool:
        """Whether the push exerts a force at all (a non-zero force over a non-zero window)."""
        return self.push_force > 0.0 and self.push.duration > 0.0


def directed_push(magnitude: float, direction: Any, start: float, duration: float, body: str | None = None) -> Push:
    """The :class:`Push` of ``magnitude`` [N] along ``direction`` (normalised), from ``start`` for ``duration`` [s].

    The legged constructors' push (``push_force``, ``push_direction``).

    Raises:
        TaskDefinitionError: A magnitude that is not finite or below 0, a direction that is not 3 finite
            numbers, or a zero direction for a non-zero magnitude.
    """
    magnitude = scalar("push_force", magnitude, minimum=0.0)
    direction = vector("push_direction", direction, 3)
    norm = float(np.linalg.norm(direction))
    if magnitude > 0.0 and not norm > 0.0:
        msg = "push_direction must be a non-zero vector"
        raise TaskDefinitionError(msg)
    unit = direction / norm if norm > 0.0 else direction
    return Push(force=magnitude * unit, start=start, duration=duration, body=body)


class PushHook(Hook):
    """Arms a :class:`Push` on the plant and lets it act in its window."""

    def __init__(self, push: Push) -> None:
        self.push = push

    def start(self, runner: Runner) -> None:
        """Set the push's force, body and point on the plant."""
        push = self.push
        runner.sim.set_push(push.force, push.body or runner.robot.push_body, push.offset)

    def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Let the push act if ``t`` is in its window."""
        if self.push.active(t, runner.dt):
            runner.push_active = True


class ArmColumns(Columns):
    """The columns of the arm's push run (:class:`RunLog`), written in place each step.

    The log holds them in arrays sized for the run, or, for a run longer than
    its chunk, streams them to files (:class:`wbc.apps.stream.Rows`).

    Args:
        robot: The robot.
        reference: The reference logged as ``x_des``, ``xd_des``.
    """

    names = (*LOGGED, "R")

    def __init__(self, robot: Robot, reference: Reference) -> None:
        nv = robot.nv
        self.reference = reference
        self.shapes = {  # type: ignore[misc]
            "t": (), "q": (nv,), "qd": (nv,), "tau": (nv,), "tau_applied": (nv,), "x": (3,), "R": (3, 3),
            "xd": (3,), "x_des": (3,), "xd_des": (3,), "task_force": (3,), "push_force": (3,),
            "sensor_wrench": (6,), "compute_us": (),
        }

    def after(self, log: Log, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
              compute_us: float) -> None:
        """Store the step in the log's row."""
        a, i, sim = log.rows.arrays, log.rows.row, runner.sim
        x_des, xd_des, _ = self.reference(t)
        a["t"][i] = t
        a["q"][i] = q
        a["qd"][i] = v
        a["tau"][i] = tau
        a["tau_applied"][i] = sim.applied_torque()
        a["x"][i] = sim.ee_position()
        a["R"][i] = sim.ee_rotation()
        a["xd"][i] = sim.ee_velocity()
        a["x_des"][i] = x_des
        a["xd_des"][i] = xd_des
        a["task_force"][i] = runner.controller.task_force
        a["push_force"][i] = sim.push_force if runner.push_active else 0.0
        a["sensor_wrench"][i] = sim.flange_wrench()
        a["compute_us"][i] = compute_us


def run(
    robot: Robot,
    controller: Controller,
    scenario: Scenario | None = None,
    hooks: Sequence[Hook] = (),
    chunk: int | None = None,
    folder: str | Path | None = None,
) -> RunLog:
    """Run a controller through a scenario in MuJoCo and log every step.

    The loop is :class:`wbc.apps.runner.Runner`'s: MuJoCo computes the state
    at time t, the controller returns torques from ``(q, v, t)`` (timed), the
    push is applied if active (:class:`PushHook`), and MuJoCo integrates one
    period with the motors clipping the torques (:class:`ArmColumns` log it).

    Args:
        robot: The robot (its ``mj_model`` is the plant).
        controller: The controller; it is reset first.
        scenario: What to run; default the lab's push (the controller's own
            reference, 30 N along +x from 3 s for 1 s, 8 s).
        hooks: More parts of the loop, called first each step (a
            :class:`wbc.apps.runner.StopRequest` ends the run early: the log
            then holds the steps taken, ``meta["stopped_at_s"]`` says when).
        chunk: Steps a run keeps in memory (default
            :data:`wbc.apps.stream.CHUNK_STEPS`, 65.5 s at 1 kHz); a longer run
            streams its log to files (:class:`wbc.apps.stream.Rows`, :attr:`RunLog.stream`).
        folder: Where a streamed run's files go (default the system's temporary folder).

    Returns:
        The log of every step taken.

    Raises:
        TaskDefinitionError: No reference in the scenario and none in the controller.
        RunAborted: The controller raised mid-run (a failing reference or
            callback); the exception's ``log`` keeps every step before it.
    """
    scenario = scenario or Scenario()
    reference = scenario.reference or controller.reference
    if reference is None:
        msg = (
            f"the scenario has no reference and the controller {controller.name!r} tracks none "
            "(no Cartesian task): give Scenario(reference=...)"
        )
        raise TaskDefinitionError(msg)
    push = scenario.push
    runner = Runner(robot, controller, q0=scenario.q0, catch_errors=True)
    n = runner.steps_for(scenario.duration)
    lim = robot.limits
    log = RunLog(controller.name, push, lim.tau_max.copy(), lim.q_lower.copy(), lim.q_upper.copy(),
                 ArmColumns(robot, reference), capacity=n, chunk=CHUNK_STEPS if chunk is None else int(chunk),
                 folder=folder)
    runner.hooks = [*hooks, PushHook(push), log]
    runner.run(n)
    if log.stream is not None:
        log.stream.flush()
    meta: dict[str, Any] = {**controller.describe(), "dt": runner.dt}
    if runner.stopped:
        meta["stopped_at_s"] = runner.k * runner.dt
    log.qp_failures, log.meta = controller.qp_failures, meta
    log.fallbacks, log.first_fallback = dict(runner.fallbacks), runner.first_fallback
    if runner.error is not None:
        t_error, cause = runner.error
        log.meta["error"] = f"at t = {t_error:.6g} s: {type(cause).__name__}: {cause}"
        raise RunAborted(t_error, cause, log) from cause
    return log


def fallback_report(controller: Controller) -> dict[str, Any]:
    """Return ``fallbacks`` (steps per rung) and ``first_fallback`` (the first one's status) of a controller's steps.

    For a controller run outside the simulation loop (the robot bridge, :mod:`wbc.apps.hardware`); the
    loop counts them from its steps' results (:attr:`wbc.apps.runner.Runner.fallbacks`).
    """
    counts = getattr(controller, "fallbacks", None)
    firsts = getattr(controller, "first_fallbacks", None) or {}
    first = min(firsts.values(), key=lambda status: status.t) if firsts else None
    return {
        "fallbacks": dict(counts) if counts is not None else {"relaxed": 0, "jt": 0, "brake": 0},
        "first_fallback": None if first is None else first.as_dict(),
    }

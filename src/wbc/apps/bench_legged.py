"""The floating-base rows of ``wbc bench``: the contact QP standing (and reaching) in MuJoCo, timed step by step.

Each row runs a balance scenario of :mod:`wbc.apps.balance` (the Go2 or the
G1 on its feet, the G1's hand reaching 0.2 m ahead for ``g1-reach``, the angular momentum damped and
the posture over the base too for ``g1-momentum``; the Go2 trotting at
0.5 m/s for ``go2-trot``, :class:`wbc.walker.Walker` on the ``wbc walk``
plant, its contacts ramping and switching; the G1 walking at 0.3 m/s for
``g1-walk``, :class:`wbc.biped_walker.BipedWalker` as ``wbc walk --robot g1``
runs it, its soles' wrenches ramping and switching) and
times every control step of :class:`wbc.QPController` on a legged stack, wall and
thread CPU time. On the same states, in the same loop, it times the
closed-form contact-consistent inverse dynamics
(:class:`wbc.ContactInverseDynamics`, the contact QP's closed form when no
inequality is active), the floating base's counterpart of the arm rows'
J^T law, and reports each row's p50 over it. The QP's size (variables,
equalities, inequalities) is the controller's last step's.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from wbc import ContactInverseDynamics
from wbc.apps import balance
from wbc.apps.runner import Runner
from wbc.apps.sim import MujocoSim
from wbc.controller import Controller, StepResult
from wbc.exceptions import TaskDefinitionError
from wbc.qp_controller import QPController
from wbc.solve import prepare_level_kernels
from wbc.solvers.registry import realtime
from wbc.tasks import CoMTask, FramePositionTask

#: The floating-base rows: robot and task of each. A row runs the compiled contact step
#: (:mod:`wbc.compiled_contact`); its ``-numpy`` twin runs the reference numpy path on the same scenario.
STACKS: dict[str, tuple[str, str | None]] = {
    "go2-stand": ("go2", None),
    "g1-stand": ("g1", None),
    "g1-reach": ("g1", "reach"),
    "g1-momentum": ("g1", "momentum"),
    "go2-trot": ("go2", "trot"),
    "g1-walk": ("g1", "walk"),
}
#: Suffix of a row that runs the numpy path (``balance_controller(..., compiled=False)``).
REFERENCE_SUFFIX = "-numpy"
STACKS.update({name + REFERENCE_SUFFIX: spec for name, spec in list(STACKS.items())})

#: Simulated time of a row [s]; the first :data:`WARMUP_STEPS` steps are left out of the timings.
DURATION_S = 2.0
WARMUP_STEPS = 50

#: Keys of a floating-base row (``wbc bench --json``'s ``floating_base_rows``).
ROW_KEYS = (
    "stack", "solver", "variables", "equalities", "inequalities", "steps", "p50_us", "p99_us", "max_us",
    "deadline_miss_1khz", "cpu_p99_us", "qp_failures", "fell", "closed_form_p50_us", "ratio_to_closed_form",
    "path_share", "realtime",
)


class _Timed(Controller):
    """The controller as the runner calls it, each step timed, with the closed form timed on the same state."""

    def __init__(self, inner: QPController, closed_form: ContactInverseDynamics) -> None:
        super().__init__(inner.robot)
        self.inner = inner
        self.closed_form = closed_form
        self.wall_us: list[float] = []
        self.cpu_us: list[float] = []
        self.closed_us: list[float] = []
        self.paths: list[str] = []

    def reset(self) -> None:
        """Reset the controller timed."""
        self.inner.reset()

    def start(self, q: np.ndarray, v: np.ndarray) -> None:
        """Start the controller timed."""
        self.inner.start(q, v)

    def step(self, q: np.ndarray, v: np.ndarray, t: float) -> StepResult:
        """The controller's call, timed (wall and thread CPU time), then the closed form's on the same state.

        The call ``tau = controller(q, v, t)`` is timed, as a control loop makes it (the arm's rows time the
        same); the step's result, the torque with its rung and path, is read after the clock stops.
        """
        inner = self.inner
        cpu, wall = time.thread_time_ns(), time.perf_counter_ns()
        tau = inner(q, v, t)
        self.wall_us.append((time.perf_counter_ns() - wall) * 1e-3)
        self.cpu_us.append((time.thread_time_ns() - cpu) * 1e-3)
        path = inner.last_path
        self.paths.append(path)
        start = time.perf_counter_ns()
        self.closed_form(q, v, t)
        self.closed_us.append((time.perf_counter_ns() - start) * 1e-3)
        return StepResult(tau, None, inner.status.rung, path)

    def compute(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """The torque of :meth:`step`."""
        return self.step(q, v, t).tau


def check_stacks(names: list[str]) -> None:
    """Refuse an unknown floating-base row.

    Raises:
        TaskDefinitionError: A name not in :data:`STACKS`.
    """
    for name in names:
        if name not in STACKS:
            msg = f"unknown floating-base stack {name!r}: choose from {sorted(STACKS)}"
            raise TaskDefinitionError(msg)


#: Simulated time of a ``go2-trot`` row [s]: the stand's 0.5 s, then 3.5 s of the trot (35 lift-offs and touchdowns).
TROT_DURATION_S = 4.0
#: Simulated time of a ``g1-walk`` row [s]: the stand's 1 s, then 4 s of the walk at 0.3 m/s (6 steps of 0.6 s,
#: each sole ramped off, swung and landed).
G1_WALK_DURATION_S = 5.0
#: Extra keys of the walking rows (``go2-trot``, ``g1-walk``): the whole walker step (the planners, the
#: detector, the targets and the controller's call), wall p50 / p99 and CPU p99 [µs].
TROT_KEYS = ("walker_p50_us", "walker_p99_us", "walker_cpu_p99_us")
#: The walking rows' task: robot's walk at its bench speed [m/s].
WALK_SPEEDS = {"trot": 0.5, "walk": 0.3}


def _walker(name: str, task: str, solver: str, duration: float) -> tuple[Any, Any, Any, list[Any], Any]:
    """The robot, walker, driver class, the run's command hooks and the figures' function of walking row ``name``."""
    from wbc.apps import walk

    compiled = not name.endswith(REFERENCE_SUFFIX)
    if task == "trot":
        from wbc.walker import Walker

        robot = balance.load("go2")
        walker = Walker(robot, walk.GAITS["trot"](), start=walk.GAIT_START_S, solver=solver, compiled=compiled)
        commands = [walk.Commands(walker, walk.Scenario(speed=(WALK_SPEEDS[task], 0.0)))]
        return robot, walker, walk.WalkLog, commands, walk.summarise
    from wbc.apps import biped_walk

    robot = balance.load("g1")
    scenario = biped_walk.biped_scenario(speed=(WALK_SPEEDS[task], 0.0), duration=duration)
    walker = biped_walk.make_walker(robot, scenario, solver=solver, compiled=compiled)

    def summarise(robot: Any, walker: Any, figures: Any) -> dict[str, Any]:
        return biped_walk.summarise_biped(robot, walker, figures, figures)

    return robot, walker, biped_walk.BipedLog, [], summarise


def _walk_row(name: str, task: str, solver: str, duration: float) -> dict[str, Any]:
    """A walking row: ``wbc walk``'s run, the walker's controller call timed (and the whole walker step)."""
    from wbc.apps import walk

    robot, walker, log_class, commands, summarise = _walker(name, task, solver, duration)
    controller = walker.controller
    closed_form = ContactInverseDynamics(robot, target=balance.stance(robot))
    wall_us: list[float] = []
    cpu_us: list[float] = []
    closed_us: list[float] = []
    closed_cpu_us: list[float] = []
    paths: list[str] = []
    step = controller.step

    def timed_step(q: np.ndarray, v: np.ndarray, t: float) -> Any:
        cpu, wall = time.thread_time_ns(), time.perf_counter_ns()
        result = step(q, v, t)
        wall_us.append((time.perf_counter_ns() - wall) * 1e-3)
        cpu_us.append((time.thread_time_ns() - cpu) * 1e-3)
        paths.append(controller.last_path)
        cpu, start = time.thread_time_ns(), time.perf_counter_ns()
        closed_form(q, v, t)
        closed_us.append((time.perf_counter_ns() - start) * 1e-3)
        closed_cpu_us.append((time.thread_time_ns() - cpu) * 1e-3)
        return result

    controller.step = timed_step  # the walker's call of its controller, timed
    measurements = walk.Measurements(robot, [c.offset for c in walker.contacts])

    class Driver(walk.WalkerDriver):
        def __init__(self) -> None:
            super().__init__(walker, measurements)
            self.cpu_us: list[float] = []

        def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
            cpu = time.thread_time_ns()
            tau = super().__call__(q, v, t)
            self.cpu_us.append((time.thread_time_ns() - cpu) * 1e-3)
            return tau

    driver = Driver()
    figures = log_class(driver)
    hooks: list[Any] = [*commands, measurements, figures]
    runner = Runner(robot, driver, hooks, sim=MujocoSim(robot))  # type: ignore[arg-type]
    runner.run(runner.steps_for(duration))
    summary = summarise(robot, walker, figures)
    wall, cpu, closed = (np.array(x[WARMUP_STEPS:]) for x in (wall_us, cpu_us, closed_us))
    # The whole walker step without the closed form timed inside it.
    whole = np.array(figures.step_us[WARMUP_STEPS:]) - closed
    whole_cpu = np.array(driver.cpu_us[WARMUP_STEPS:]) - np.array(closed_cpu_us[WARMUP_STEPS:])
    kinds, counts = np.unique(paths, return_counts=True)
    p50, closed_p50 = float(np.median(wall)), float(np.median(closed))
    return {
        "stack": name, "solver": solver, **{key: int(controller.sizes[key]) for key in ("variables", "equalities",
                                                                                        "inequalities")},
        "steps": len(wall_us), "p50_us": p50, "p99_us": float(np.percentile(wall, 99)),
        "max_us": float(wall.max()), "deadline_miss_1khz": float(np.mean(wall > 1000.0)),
        "cpu_p99_us": float(np.percentile(cpu, 99)), "qp_failures": int(controller.qp_failures),
        "fell": bool(summary["fell"]), "closed_form_p50_us": closed_p50,
        "ratio_to_closed_form": p50 / closed_p50 if closed_p50 > 0.0 else math.nan,
        "path_share": {str(p): float(c) / len(paths) for p, c in zip(kinds, counts, strict=True)},
        "realtime": realtime(solver),
        "walker_p50_us": float(np.median(whole)), "walker_p99_us": float(np.percentile(whole, 99)),
        "walker_cpu_p99_us": float(np.percentile(whole_cpu, 99)),
    }


def run_row(name: str, solver: str = balance.SOLVER, duration: float | None = None) -> dict[str, Any]:
    """Run one floating-base row and return it (:data:`ROW_KEYS`; a walking row :data:`TROT_KEYS` too).

    ``duration``: simulated time [s]; default :data:`DURATION_S` (:data:`TROT_DURATION_S` for ``go2-trot``,
    :data:`G1_WALK_DURATION_S` for ``g1-walk``).
    """
    check_stacks([name])
    prepare_level_kernels()  # set-up, not a step: a level-by-level step's kernels load (or compile) untimed
    robot_name, task = STACKS[name]
    if task in WALK_SPEEDS:
        default = TROT_DURATION_S if task == "trot" else G1_WALK_DURATION_S
        return _walk_row(name, task, solver, default if duration is None else duration)
    duration = DURATION_S if duration is None else duration
    robot = balance.load(robot_name)
    controller = balance.balance_controller(robot, reach=task == "reach", solver=solver, momentum=task == "momentum",
                                            compiled=not name.endswith(REFERENCE_SUFFIX))
    tasks = list(controller.stack.tasks)
    com_task = next(t for t in tasks if isinstance(t, CoMTask))
    hand_task = next((t for t in tasks if isinstance(t, FramePositionTask)), None)
    timed = _Timed(controller, ContactInverseDynamics(robot, target=balance.stance(robot)))
    figures = balance.BalanceLog(controller, com_task, hand_task)
    hooks: list[Any] = [figures]
    if hand_task is not None:
        hooks.insert(0, balance.Reach(hand_task))
    runner = Runner(robot, timed, hooks, sim=MujocoSim(robot))  # type: ignore[arg-type]
    runner.run(runner.steps_for(duration))
    summary = balance.summarise(robot, controller, figures, balance.Scenario(robot=robot_name, duration=duration,
                                                                             task=task, solver=solver))
    wall = np.array(timed.wall_us[WARMUP_STEPS:])
    cpu = np.array(timed.cpu_us[WARMUP_STEPS:])
    closed = np.array(timed.closed_us[WARMUP_STEPS:])
    paths, counts = np.unique(timed.paths, return_counts=True)
    p50, closed_p50 = float(np.median(wall)), float(np.median(closed))
    return {
        "stack": name, "solver": solver, **{key: int(controller.sizes[key]) for key in ("variables", "equalities",
                                                                                        "inequalities")},
        "steps": len(timed.wall_us), "p50_us": p50, "p99_us": float(np.percentile(wall, 99)),
        "max_us": float(wall.max()), "deadline_miss_1khz": float(np.mean(wall > 1000.0)),
        "cpu_p99_us": float(np.percentile(cpu, 99)), "qp_failures": int(controller.qp_failures),
        "fell": bool(summary["fell"]), "closed_form_p50_us": closed_p50,
        "ratio_to_closed_form": p50 / closed_p50 if closed_p50 > 0.0 else math.nan,
        "path_share": {str(p): float(c) / len(timed.paths) for p, c in zip(paths, counts, strict=True)},
        "realtime": realtime(solver),
    }


def to_markdown(rows: list[dict[str, Any]], duration: float = DURATION_S) -> str:
    """The floating-base rows as a table, with its legend."""
    lines = [
        "",
        f"Floating-base rows: the contact QP on its feet in MuJoCo, {duration:g} s per row (first "
        f"{WARMUP_STEPS} steps left out), against the closed-form contact-consistent inverse dynamics "
        "(`wbc.ContactInverseDynamics`) timed on the same states in the same loop."
        + (f" `go2-trot`: the `wbc walk` trot at 0.5 m/s, {TROT_DURATION_S:g} s (the stand's 0.5 s, then the "
           "gait: lift-offs, swings, touchdowns), the walker's controller call timed; the whole walker step "
           "(planners, detector, targets and the call) in the JSON's `walker_p50_us`, `walker_p99_us`, "
           "`walker_cpu_p99_us`." if any(r["stack"].startswith("go2-trot") for r in rows) else "")
        + (f" `g1-walk`: `wbc walk --robot g1` at 0.3 m/s, {G1_WALK_DURATION_S:g} s (the stand's 1 s, then "
           "steps of 0.6 s: each sole's wrench ramped off, the swing, the touchdown), timed as `go2-trot`."
           if any(r["stack"].startswith("g1-walk") for r in rows) else ""),
        "",
        "| stack | solver | QP size (variables / equalities / inequalities) | p50 [µs] | p99 [µs] | max [µs] | > 1 ms "
        "| CPU p99 [µs] | QP failures | fell | closed form p50 [µs] | ratio to closed form | steps by path |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: | ---: | ---: | --- | ---: | ---: | --- |",
    ]
    for r in rows:
        share = ", ".join(f"{p} {s * 100:.1f} %" for p, s in sorted(r["path_share"].items(), key=lambda x: -x[1]))
        lines.append(
            f"| `{r['stack']}` | {r['solver']} | {r['variables']} / {r['equalities']} / {r['inequalities']} "
            f"| {r['p50_us']:.0f} | {r['p99_us']:.0f} | {r['max_us']:.0f} | {r['deadline_miss_1khz'] * 100:.1f} % "
            f"| {r['cpu_p99_us']:.0f} | {r['qp_failures']} | {'yes' if r['fell'] else 'no'} "
            f"| {r['closed_form_p50_us']:.0f} | {r['ratio_to_closed_form']:.2f} | {share} |"
        )
    return "\n".join(lines) + "\n"

"""The stacks ``wbc bench`` times and its configurations (a stack, a solver, a warm-start setting).

**Adding a stack**: register a :class:`StackSpec` in :data:`STACKS` (see :mod:`wbc.apps.bench`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc import stacks
from wbc.apps.bench_custom import osc_custom
from wbc.exceptions import UnknownStack
from wbc.solvers.registry import NATIVE_PROXSUITE, available_solvers, check_solver

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from wbc.apps.scenario import Scenario
    from wbc.controller import Controller
    from wbc.robot import Robot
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
    "jt_same_states_p50_us", "ratio_to_jt_same_states", "realtime", "user_task_us", "user_task_warm_us",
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
    "osc-custom": StackSpec(
        "osc-custom", "QP: the osc stack plus a user's task in plain Python (wbc.apps.bench_custom.PointHoldTask, "
        "no compiled form: the hybrid step), the forearm held at level 1", osc_custom,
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


r"""What a control step's QP is made of, chosen from the stack: the formulation, and the fixed base's.

:class:`wbc.QPController` runs one step for every robot: the state's check,
the compiled closed form when it takes the step, the fallback chain when the
QP fails, the timings and the :class:`~wbc.StepResult`, written once. What
differs between a fixed and a floating base is a :class:`Formulation`, the
object the controller picks from its stack (by whether its robot floats):

* :class:`FixedBase`: the variables are :math:`\ddot q` and
  :math:`\tau = M\ddot q + h`; the stack's limits are the inequalities; the
  fallback rungs are the relaxed solve (:class:`wbc.relax.RelaxedQP`), the
  J^T law of the first Cartesian task and the brake
  :math:`\mathrm{clip}(h - D\dot q)`; the compiled step is
  :class:`wbc.compiled_stack.CompiledStack`.
* :class:`wbc.contact_qp.ContactFormulation`: the variables are
  :math:`(\ddot q, f)`, the Newton-Euler rows and the contacts' motion
  eliminated, :math:`\tau = M_a\ddot q + h_a - J_a^\top f`; no J^T rung; the
  compiled step is :class:`wbc.compiled_contact.CompiledContactQP`.

A step, as the controller drives it: :meth:`Formulation.begin` (Pinocchio,
and the compiled kernel when there is one: the torque and variables when its
closed form gave the step, ``None`` otherwise), else :meth:`Formulation.solve`
for each rung in turn (the QP first), each candidate torque passed through
:meth:`Formulation.accept`, :meth:`Formulation.brake` when every rung failed,
and :meth:`Formulation.commit` of the torque sent.
"""

from __future__ import annotations

import abc
import time
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import nonnegative_vector
from wbc.compiled_stack import CLOSED_FORM, CONTRADICT, NOT_FINITE, RESHAPE, CompiledStack
from wbc.controller import check_step
from wbc.exceptions import NoSolutionFound, TaskDefinitionError
from wbc.limits import TorqueLimit
from wbc.relax import RelaxedQP
from wbc.solvers.hierarchy import HierarchicalQP
from wbc.solvers.level import SolveInfo
from wbc.status import FALLBACK_CHAIN, Rung
from wbc.tasks.cartesian_task import CartesianTask

if TYPE_CHECKING:
    from wbc.stack import Stack
    from wbc.state import RobotState
    from wbc.status import TaskShortfall, Violation

#: What :meth:`Formulation.solve` returns: the variables (``None`` for a law without any), the raw torque,
#: and the relaxed solve's diagnosis (the soft limits violated, the top tasks missed).
Candidate = tuple["np.ndarray | None", np.ndarray, "tuple[Violation, ...]", "tuple[TaskShortfall, ...]"]


class Formulation(abc.ABC):
    r"""The decision variables of a stack's QP and what follows from them (see the module docstring).

    Attributes:
        robot: The robot.
        stack: The stack.
        qp: The hierarchical QP (:class:`wbc.solve.HierarchicalQP`) the QP rung solves.
        limits: The stack's limits (a floating base's QP holds its torque limits itself: none).
        rungs: The fallback rungs this formulation has, in the chain's order (the brake last).
        name: The controller's default name.
        shapes: The shapes of ``q`` and ``v`` a step takes.
        safe_damping: :math:`D` of the brake [N·m·s/rad], one per actuated joint.
        dynamics_us: Pinocchio's time in the step under way [µs].
        kernel_closed: Whether the compiled kernel's closed form solved the step's QP rung.
        compiled_reason: Why the reference (numpy) path runs this stack ('' when the compiled step does).
    """

    rungs: tuple[Rung, ...] = FALLBACK_CHAIN
    name = "qp"
    dynamics_us = 0.0
    kernel_closed = False
    #: The compiled step of a fixed base (:mod:`wbc.compiled_stack`), ``None`` elsewhere.
    compiled_step: CompiledStack | None = None
    #: The torque limit of the stack whose torque-rate band every torque keeps, or ``None``.
    torque_limit: TorqueLimit | None = None
    #: The contacts (a floating base's).
    contacts: Any = ()
    #: The horizon of a floating base's joint-position rows [s], ``None`` without them.
    joint_limit_horizon: float | None = None
    compiled_reason = ""

    def __init__(self, stack: Stack, qp: HierarchicalQP, safe_damping: Any, size: int) -> None:
        self.robot = stack.robot
        self.stack = stack
        self.qp = qp
        self.limits: list[Any] = []
        robot = self.robot
        self.shapes = ((robot.nq,), (robot.nv,))
        self.safe_damping = nonnegative_vector(
            "safe_damping", robot.joint_damping if safe_damping is None else safe_damping, size
        )
        #: The last QP's size (a floating base's: ``variables``, ``equalities``, ``inequalities``).
        self.sizes = {"variables": 0, "equalities": 0, "inequalities": 0}

    @property
    def compiled(self) -> Any:
        """The compiled step, or ``None`` (the reference path runs every step)."""
        return None

    def check(self, q: Any, v: Any, t: Any) -> tuple[np.ndarray, np.ndarray, float]:
        """``(q, v, t)`` as float arrays and a float, checked: shapes, finite.

        Raises:
            TaskDefinitionError: The first problem, named.
        """
        return check_step(self.robot, q, v, t)

    @abc.abstractmethod
    def begin(self, q: np.ndarray, v: np.ndarray, t: float, checked: bool) -> tuple[np.ndarray, np.ndarray] | None:
        """Run Pinocchio (and the compiled kernel) on the step's state.

        ``checked``: the state passed :meth:`check`; else its types and
        shapes are right and the values are checked here (or by the kernel).

        Returns:
            The torque and the variables when the compiled closed form gave
            the step (within the limits, committed: nothing else is called),
            else ``None`` (:meth:`solve` follows).

        Raises:
            TaskDefinitionError: A state the kernel found not finite (the message names the problem).
        """

    @abc.abstractmethod
    def solve(self, rung: Rung, t: float) -> Candidate:
        """The candidate of one rung (the QP, or a fallback) for the step :meth:`begin` started.

        Raises:
            NoSolutionFound: The rung has no answer (the message says why).
        """

    @abc.abstractmethod
    def accept(self, rung: Rung, raw: np.ndarray) -> tuple[np.ndarray, str]:
        """A rung's raw torque bounded to the limits, and why it is refused ('' when it is not)."""

    @abc.abstractmethod
    def brake(self) -> np.ndarray:
        """The last rung's torque, finite whatever the state [N·m]."""

    @abc.abstractmethod
    def commit(self, rung: Rung, x: np.ndarray | None, tau: np.ndarray) -> None:
        """Record the torque sent, from ``rung`` (with its variables ``x``, ``None`` for a law without any)."""

    @abc.abstractmethod
    def clip(self, tau: np.ndarray) -> np.ndarray:
        """Clip ``tau`` to the torque limits [N·m]."""

    @abc.abstractmethod
    def qp_path(self, info: SolveInfo) -> str:
        """How the last step's QP was solved (:attr:`wbc.StepResult.path`), by the hierarchy's ``info``."""

    def reset(self) -> None:
        """Forget the warm starts and what the previous run left."""
        self.qp.reset()

    def start(self, q: np.ndarray, v: np.ndarray) -> None:  # noqa: B027 - a formulation may hold nothing to start
        """Begin a run from ``(q, v)``."""

    @property
    def forces(self) -> dict[str, np.ndarray]:
        """The last step's contact forces by contact name (none on a fixed base)."""
        return {}

    @property
    def last_state(self) -> Any:
        """A floating base's state of the last step (``None`` on a fixed base)."""
        return None

    @property
    def cartesian(self) -> CartesianTask | None:
        """The first Cartesian task by level (the J^T rung's), or ``None``."""
        return None

    @staticmethod
    def hierarchy_path(info: SolveInfo) -> str:
        """The path of a solve by the hierarchy: ``kkt``, ``equality-first`` or ``levels``."""
        if info.equality_first:
            return "kkt" if info.closed_form else "equality-first"
        return "levels"


class FixedBase(Formulation):
    r"""A fixed base's QP: variables :math:`\ddot q`, :math:`\tau = M\ddot q + h`, the stack's limits.

    Args:
        stack: The stack (no contacts).
        solver: The QP back-end; ``warm_start`` and ``second_opinion`` as :class:`wbc.QPController`.
        dt: The control period the limits use [s].
        safe_damping: :math:`D_{safe}` of the brake, scalar or ``(n_v,)`` [N·m·s/rad].
        compiled: Plan the compiled step (:mod:`wbc.compiled_stack`) when every task and limit has a compiled form.
    """

    def __init__(self, stack: Stack, solver: str, warm_start: bool, second_opinion: str | None, dt: float,
                 safe_damping: Any, compiled: bool) -> None:
        robot = stack.robot
        if stack.contacts:
            msg = f"contacts need a floating base; the {robot.name} is fixed"
            raise TaskDefinitionError(msg)
        self.tasks = list(stack.tasks)
        limits = list(stack.limits)
        qp = HierarchicalQP(self.tasks, limits, solver, warm_start, second_opinion=second_opinion)
        super().__init__(stack, qp, safe_damping, robot.nv)
        self.limits = limits
        self.dt = dt
        self.relaxed = RelaxedQP(robot, self.tasks, self.limits)
        self.torque_limit = next((lim for lim in self.limits if isinstance(lim, TorqueLimit)), None)
        self.frames = tuple(sorted({f for task in self.tasks for f in task.frames}))
        self.data = robot.create_data()
        self._cartesian = next(
            (t for t in sorted(self.tasks, key=lambda t: t.priority) if isinstance(t, CartesianTask)), None
        )
        #: The compiled step (:mod:`wbc.compiled_stack`), or ``None`` (a task or limit without a compiled form,
        #: or ``compiled=False``).
        self.compiled_step = CompiledStack.plan(robot, qp.levels, self.limits, self.data, dt) if compiled else None
        self._step: CompiledStack | None = None  # the compiled step this step runs on (None: the reference path)
        self._code = 0
        self._tried = False
        self._state: RobotState | None = None

    @property
    def compiled(self) -> CompiledStack | None:
        """The compiled step, or ``None``."""
        return self.compiled_step

    @property
    def compiled_reason(self) -> str:
        """Why the reference path runs this stack ('' when the compiled step does)."""
        return "" if self.compiled_step is not None else (
            "a limit, or a task of the library's, without a compiled form, or compiled=False")

    @property
    def cartesian(self) -> CartesianTask | None:
        """The first Cartesian task by level, or ``None``."""
        return self._cartesian

    def begin(self, q: np.ndarray, v: np.ndarray, t: float, checked: bool) -> tuple[np.ndarray, np.ndarray] | None:
        """Pinocchio and the compiled assembly, or the reference state (see :meth:`Formulation.begin`).

        The compiled closed form's torque and :math:`\\ddot q`: the kernel recorded the torque as every
        limit's previous command (:meth:`wbc.limits.Limit.keep_previous_in`) and each task's wrench.
        """
        qp = self.qp
        step = self.compiled_step
        if step is not None and step.limits != qp.limits:
            # The limits were changed after the build: lay the stack out again.
            step = self.compiled_step = CompiledStack.plan(self.robot, qp.levels, qp.limits, self.data, self.dt,
                                                           step.user_dims)
        self._step = step
        self._state = None
        if step is not None:
            tried = self._tried = qp.tries_closed_form
            code, self.dynamics_us = step(q, v, t, tried)
            if code == RESHAPE:
                # A Python task's rows changed in number (or were evaluated for the first time): lay the stack
                # out again with them, and run the step on the new layout with the residuals already made.
                pending = step.pending
                step = self._step = self.compiled_step = CompiledStack.plan(
                    self.robot, qp.levels, qp.limits, self.data, self.dt, step.user_dims)
                step.pending = pending  # type: ignore[union-attr]
                code, self.dynamics_us = step(q, v, t, tried)  # type: ignore[misc]
            self._code = code
            if code == NOT_FINITE:
                self.robot.check_state(q, v)  # names the problem
                msg = "q and v must be finite"
                raise TaskDefinitionError(msg)
            closed = self.kernel_closed = code == CLOSED_FORM
            return (step.tau.copy(), step.x) if closed else None  # type: ignore[union-attr]
        if not checked:  # no compiled form (compiled=False, or laid out again without one): nothing checked it yet
            q, v, t = self.check(q, v, t)
        clock = time.perf_counter_ns
        start = clock()
        self._state = self.robot.compute_state(q, v, self.frames, self.data, mass_matrix_inverse=True, validate=False)
        self.dynamics_us = (clock() - start) * 1e-3
        self.kernel_closed = False
        return None

    def state(self) -> RobotState:
        """The step's :class:`~wbc.RobotState` (made from the compiled step's Pinocchio data when it ran)."""
        if self._state is None:
            self._state = self._step.state()  # type: ignore[union-attr]
        return self._state

    def solve(self, rung: Rung, t: float) -> Candidate:
        """The QP on the compiled assembly or the reference state, the relaxed solve, or the J^T law."""
        if rung is Rung.QP:
            qp, step = self.qp, self._step
            if step is None:
                state = self._state
                ddq = qp.solve(state, t, self.dt)  # type: ignore[arg-type]
                return ddq, state.M @ ddq + state.h, (), ()  # type: ignore[union-attr, operator]
            if self._code == CONTRADICT:
                qp.info = SolveInfo()
                qp.contradiction(step.lb, step.ub)
            ddq = qp.solve_assembled(step.level_views, step.C, step.lower, step.upper, step.lb, step.ub, self._tried)
            return ddq, step.M @ ddq + step.h, (), ()
        state = self.state()
        if rung is Rung.RELAXED:
            relaxed = self.relaxed.solve(state, t, self.dt)
            return relaxed.ddq, state.M @ relaxed.ddq + state.h, relaxed.violations, relaxed.shortfalls
        raw = self.jt_law(state, t)
        if raw is None:
            msg = "the stack has no Cartesian task with a stiffness"
            raise NoSolutionFound(msg)
        return None, raw, (), ()

    def accept(self, rung: Rung, raw: np.ndarray) -> tuple[np.ndarray, str]:
        """The torque clipped to the limits and the rate band (the QP's only when the stack has limits: it
        keeps them up to the solver's tolerance); refused when not finite.
        """
        tau = self.clip(raw) if self.limits or rung is not Rung.QP else raw
        return tau, "" if np.all(np.isfinite(tau)) else "the torque is not finite"

    def brake(self) -> np.ndarray:
        r""":math:`\mathrm{clip}(h - D_{safe}\dot q)` (:meth:`safe_torque`) at the step's state."""
        state = self.state()
        return self.safe_torque(state.h, state.v)

    def commit(self, rung: Rung, x: np.ndarray | None, tau: np.ndarray) -> None:
        """Every limit records the torque as its previous command (the torque-rate band's)."""
        for limit in self.limits:
            limit.commanded(tau)

    def qp_path(self, info: SolveInfo) -> str:
        """``compiled`` (the compiled closed form), ``hybrid`` (that closed form with Python tasks' rows in it),
        else the hierarchy's path."""
        if self.kernel_closed:
            return "hybrid" if self._step.hybrid else "compiled"  # type: ignore[union-attr]
        return self.hierarchy_path(info)

    def reset(self) -> None:
        """Forget the warm starts and every limit's memory (the previous command)."""
        super().reset()
        for limit in self.limits:
            limit.reset()

    def start(self, q: np.ndarray, v: np.ndarray) -> None:
        r"""The holding torque :math:`\mathrm{clip}(h(q, \dot q))` is the previous command (a bumpless start)."""
        if self.torque_limit is not None:
            q, v = self.robot.check_state(q, v)
            h = self.robot.compute_state(q, v, (), self.data, mass_matrix=False, validate=False).h
            hold = np.clip(h, -self.torque_limit.tau_max, self.torque_limit.tau_max)
            for limit in self.limits:
                limit.commanded(hold)

    def clip(self, tau: np.ndarray) -> np.ndarray:
        """Clip ``tau`` to the torque limits and the torque-rate band [N·m]."""
        if self.torque_limit is not None:
            return self.torque_limit.clip(tau, self.dt)
        return self.robot.clip_torque(tau)

    def safe_torque(self, h: np.ndarray, v: np.ndarray) -> np.ndarray:
        r"""The brake torque :math:`\mathrm{clip}(h - D_{safe}\dot q)` [N·m].

        Where the dynamics overflowed (an absurd but finite velocity makes
        :math:`h` infinite), the joint brakes with its whole torque against
        its motion, so the brake's torque is finite whatever the state.
        """
        raw = h - self.safe_damping * v
        if not np.all(np.isfinite(raw)):
            against = -np.sign(np.nan_to_num(v, nan=0.0))
            raw = np.where(np.isfinite(raw), raw, against * np.finfo(float).max)
        return self.clip(raw)

    def jt_law(self, state: RobotState, t: float) -> np.ndarray | None:
        r"""The J^T law of the first Cartesian task, unclipped, or ``None`` without one [N·m].

        :math:`\tau = J^T(K e + D\dot e) - K_q \dot q + h`, over the task's rows
        (3, or 6 with orientation); :math:`K, D` are the task's gains, with the
        lab's :math:`D = 2\sqrt{K}` where it has a stiffness only, and
        :math:`K_q` the robot's joint damping.
        """
        task = self._cartesian
        if task is None:
            return None
        gains = getattr(task, "gains", None)
        if gains is not None:
            K, D = gains.stiffness, gains.damping
        else:
            K = getattr(task, "stiffness", None)
            if K is None:
                return None
            fixed = getattr(task, "damping", None)
            D = fixed if isinstance(fixed, np.ndarray) and fixed.shape == K.shape else 2.0 * np.sqrt(K)
        ee = state.frame(task.frame_id)
        e, ed, _ = task.errors(ee, t)
        k = min(K.shape[0], e.shape[0])
        F = K[:k] * e[:k] + D[:k] * ed[:k]
        return task.jacobian(ee)[:k].T @ F - self.robot.joint_damping * state.v + state.h

"""A torque controller that solves the task stack's QP at every step, for a fixed or a floating base."""

from __future__ import annotations

import logging
import math
import time
import warnings
import weakref
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import nonnegative_vector, scalar
from wbc.compiled_stack import CLOSED_FORM, CONTRADICT, NOT_FINITE, CompiledStack
from wbc.contact_qp import JOINT_LIMIT_HORIZON, ContactSteps
from wbc.controller import Controller, StepResult
from wbc.exceptions import NoSolutionFound, TaskDefinitionError
from wbc.limits import TorqueLimit
from wbc.relax import RelaxedQP
from wbc.solvers.hierarchy import SECOND_OPINION, HierarchicalQP
from wbc.solvers.level import SolveInfo
from wbc.solvers.registry import NATIVE_PROXSUITE
from wbc.stack import Stack
from wbc.status import FALLBACK_CHAIN, ControlStatus, Rung
from wbc.tasks.cartesian_task import CartesianTask

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.contacts import Contact
    from wbc.state import RobotState

logger = logging.getLogger(__name__)
_FLOAT = np.dtype(np.float64)
_NO_FORCE = np.full(3, np.nan)

# The controller each stack drives: tasks and limits hold per-run state, so a stack serves one controller.
_CONTROLLER: weakref.WeakKeyDictionary[Stack, QPController] = weakref.WeakKeyDictionary()
#: The keys of :attr:`QPController.steps_by_path`.
STEP_PATHS = ("compiled", "closed_form", "solver", "fallback")


class QPController(ContactSteps, Controller):
    r"""Solve the prioritised task QP every step and return :math:`\tau = M\ddot q + h`.

    One controller for every robot. On a fixed base the decision variables
    are the joint accelerations :math:`\ddot q`. On a floating base the stack
    holds the contacts (:meth:`wbc.Stack.add_contact`) and the variables are
    :math:`(\ddot q, f)`, the active contacts' forces with them: the torque
    :math:`\tau = M_a\ddot q + h_a - J_a^\top f` of the actuated joints, the
    floating base's Newton-Euler rows and the contacts' motion held as
    equalities, the friction cones and the torque limits as inequalities
    (:mod:`wbc.contact_qp`). :attr:`forces` then holds the contact forces of
    the last step, and :meth:`set_contact_active` switches a contact.

    Pinocchio runs once per step (kinematics, Jacobians, :math:`\dot J\dot q`,
    :math:`M`, :math:`M^{-1}`, :math:`h`); every task and limit reads the same
    :class:`~wbc.RobotState`.

    Failure policy. A level the solver fails on is re-solved once by the
    ``second_opinion`` solver. If a lower level still fails, the solution of
    the levels above is kept (it meets every limit and their tasks; the step
    counts in ``degraded_steps``). If the first level fails, the fallback chain
    runs, in this order (:data:`wbc.status.FALLBACK_CHAIN`):

    1. ``relaxed``: one QP with the soft limits (joint position and velocity)
       relaxed by heavily weighted slacks, the torque limits kept
       (:class:`wbc.relax.RelaxedQP`); its slacks say which limit could not be
       met and by how much.
    2. ``jt``: the lab's J^T impedance law on the first Cartesian task,
       :math:`\tau = J^T(K e + D \dot e) - K_q\dot q + h` with the task's
       gains (:math:`D = 2\sqrt{K}` where the task has no Cartesian damping),
       clipped to the torque limits.
    3. ``brake``: :math:`\tau = \mathrm{clip}(h - D_{safe}\dot q)` (gravity
       and Coriolis compensation plus joint damping).

    A rung that fails (no solution, no Cartesian task, a non-finite torque)
    passes to the next; the brake always gives a torque. Every torque, QP or
    fallback, is clipped to the torque limits and the torque-rate band of the
    :class:`~wbc.limits.TorqueLimit`. :attr:`status` says what the step did,
    :attr:`fallbacks` counts the steps of each rung, ``qp_failures`` their sum;
    the first step of each rung is logged with its diagnosis.

    Args:
        stack: The tasks with their levels and weights, and the limits
            (:class:`wbc.Stack`); one stack drives one controller.
        solver: ``"proxsuite"`` (native, warm-started) or any qpsolvers name.
        dt: Control period used by the limits [s]; default ``robot.dt``.
        warm_start: Warm-start qpsolvers back-ends.
        safe_damping: :math:`D_{safe}` of the brake, scalar or ``(n_v,)``
            [N·m·s/rad]; default the robot's ``joint_damping``.
        name: Name in logs and reports.
        second_opinion: Solver that re-solves a level the chosen one failed on
            (default daqp; ``None`` to count raw solver failures).
        fallback_chain: The rungs to try, a subsequence of
            :data:`~wbc.status.FALLBACK_CHAIN` (the brake is always last).
        joint_limit_horizon: A floating base's :math:`T` of the joint-position
            rows [s] (each actuated joint's :math:`q + \dot q T + \ddot q T^2/2`
            kept in its range), ``None`` for none; a fixed base's joint limits
            are its stack's limits.
        compiled: Run every step through :mod:`wbc.compiled_stack` when
            every task and limit has a compiled form (the shipped ones but
            the hybrid task): the stack assembled in one compiled call, the
            hierarchy's closed form tried there, the solver on the same
            arrays when a limit is active; the same torque as the reference
            path. ``False`` always runs the readable reference path
            (:meth:`wbc.solve.HierarchicalQP.solve`).

    Raises:
        SolverNotAvailable: Unknown solver (the message lists the available ones).
        TaskDefinitionError: Not a stack, a stack already driving a
            controller, an empty stack or gapped priorities, bad ``dt``,
            damping or chain.
    """

    def __init__(
        self,
        stack: Stack,
        solver: str = NATIVE_PROXSUITE,
        *,
        dt: float | None = None,
        warm_start: bool = True,
        safe_damping: Any = None,
        name: str | None = None,
        second_opinion: str | None = SECOND_OPINION,
        fallback_chain: Sequence[Rung | str] = FALLBACK_CHAIN,
        joint_limit_horizon: float | None = JOINT_LIMIT_HORIZON,
        compiled: bool = True,
    ) -> None:
        if not isinstance(stack, Stack):
            msg = f"stack must be a wbc.Stack (stack = wbc.Stack(robot); stack.add(task)), got {type(stack).__name__}"
            raise TaskDefinitionError(msg)
        owner = _CONTROLLER.get(stack)
        if owner is not None:
            msg = f"the stack already drives the controller {owner.name!r}: build one stack per controller"
            raise TaskDefinitionError(msg)
        stack.levels  # noqa: B018 - refuses an empty stack or gapped priorities before any work
        robot = stack.robot
        super().__init__(robot)
        self._floating = robot.floating
        self._cartesian: CartesianTask | None = None
        self._stepped = False
        if self._floating:
            self._torque = None
            self.compiled_step = None
            self._n = (robot.nv,)  # never a floating state's (n_q differs): the compiled arm step is skipped
            self._init_contacts(stack, solver, second_opinion, safe_damping, name or "contact-qp",
                                joint_limit_horizon, compiled)
            _CONTROLLER[stack] = self
            return
        if stack.contacts:
            msg = f"contacts need a floating base; the {robot.name} is fixed"
            raise TaskDefinitionError(msg)
        _CONTROLLER[stack] = self
        self.name = name or "qp"
        self.stack = stack
        self.tasks = list(stack.tasks)
        self.limits = list(stack.limits)
        self.qp = HierarchicalQP(self.tasks, self.limits, solver, warm_start, second_opinion=second_opinion)
        self.solver = solver
        self.dt = scalar("dt", robot.dt if dt is None else dt, minimum=0.0, strict_minimum=True)
        self.safe_damping = nonnegative_vector(
            "safe_damping", robot.joint_damping if safe_damping is None else safe_damping, robot.nv
        )
        self.fallback_chain = _check_chain(fallback_chain)
        self._relaxed = RelaxedQP(robot, self.tasks, self.limits)
        self._torque = next((lim for lim in self.limits if isinstance(lim, TorqueLimit)), None)
        self._frames = tuple(sorted({f for task in self.tasks for f in task.frames}))
        self._data = robot.create_data()
        self._cartesian = next(
            (t for t in sorted(self.tasks, key=lambda t: t.priority) if isinstance(t, CartesianTask)), None
        )
        self._last_ddq = np.zeros(robot.nv)
        #: Whether a step has run since the build or the last reset (:attr:`task_force` reads the task's then).
        self._stepped = False
        self._n = (robot.nv,)  # the state's shape (a fixed base: n_q = n_v) the compiled step takes
        self.failed = False
        #: Steps on which a lower level failed and the levels above were kept.
        self.degraded_steps = 0
        #: Steps on which each fallback rung produced the torque.
        self.fallbacks: dict[str, int] = {rung.value: 0 for rung in FALLBACK_CHAIN}
        #: What the last step did.
        self.status = ControlStatus()
        #: Steps by the path that produced them: ``compiled`` (the compiled
        #: step, no QP built), ``closed_form`` (the general path's one QP,
        #: solved from its KKT system, no solver call), ``solver`` (a QP
        #: solver was called and succeeded), ``fallback`` (the QP failed).
        self.steps_by_path: dict[str, int] = dict.fromkeys(STEP_PATHS, 0)
        #: The first step of each fallback rung (for reports).
        self.first_fallbacks: dict[str, ControlStatus] = {}
        #: Phases of the last step [µs]: dynamics, assembly, solve, total.
        self.phase_us: dict[str, float] = {}
        #: The compiled step (:mod:`wbc.compiled_stack`), or ``None`` (a task or limit without a
        #: compiled form, or ``compiled=False``).
        self.compiled_step = (
            CompiledStack.plan(robot, self.qp.levels, self.limits, self._data, self.dt) if compiled else None
        )
        self._compiled_info = SolveInfo(
            equality_first=True, closed_form=True, levels=len(self.qp.levels), iterations=[0]
        )

    @property
    def gains(self) -> Any:
        """Translational gains of the first Cartesian task (for logs), or ``None``."""
        from wbc.gains import Gains

        task = self._cartesian
        if task is None:
            return None
        gains = getattr(task, "gains", None)
        if gains is not None:
            return Gains(gains.stiffness[:3], gains.damping[:3])
        stiffness = getattr(task, "stiffness", None)
        return None if stiffness is None else Gains(stiffness[:3], np.zeros(3))

    @property
    def cartesian_task(self) -> CartesianTask | None:
        """The first Cartesian task by level (the one the J^T rung and the reports use), or ``None``."""
        return self._cartesian

    @property
    def reference(self) -> Any:  # type: ignore[override]
        """The first Cartesian task's target as a reference, ``reference(t) -> (x, xd, xdd)``, or ``None``."""
        return None if self._cartesian is None else self._cartesian.target

    @property
    def last_ddq(self) -> np.ndarray:
        r"""The last step's :math:`\ddot q` [rad/s²] (a copy; zeros before the first step).

        The compiled step leaves it in its workspace, and it is copied only
        when read: a step spends no time on it.
        """
        return self._last_ddq.copy()

    @last_ddq.setter
    def last_ddq(self, ddq: np.ndarray) -> None:
        self._last_ddq = ddq

    @property
    def task_force(self) -> np.ndarray:
        """The first Cartesian task's force of the last step, world frame [N] (:attr:`wbc.Controller.task_force`).

        Read from the task when asked (the compiled step writes it there): NaN
        when the stack has no Cartesian task; before the first step, the value
        last set (:class:`wbc.Controller` and :meth:`reset` set NaN).
        """
        if not self._stepped:
            return self._force_set.copy()
        return self._cartesian.force.copy() if self._cartesian is not None else _NO_FORCE.copy()

    @task_force.setter
    def task_force(self, force: np.ndarray) -> None:
        self._force_set = np.array(force, dtype=float)
        self._stepped = False

    @property
    def torque_rate(self) -> np.ndarray | None:
        """The torque-rate limit [N·m/s], or ``None``."""
        return None if self._torque is None else self._torque.rate

    def reset(self) -> None:
        """Reset counters, warm starts and the torque-rate memory (a floating base: the contacts' anchors too)."""
        super().reset()
        if self._floating:
            self._reset_contacts()
            return
        self.qp.reset()
        for limit in self.limits:
            limit.reset()
        self.failed = False
        self.degraded_steps = 0
        self.fallbacks = {rung.value: 0 for rung in FALLBACK_CHAIN}
        self.first_fallbacks = {}
        self.steps_by_path = dict.fromkeys(STEP_PATHS, 0)
        self.status = ControlStatus()

    def start(self, q: np.ndarray, v: np.ndarray) -> None:
        r"""Begin a run from ``(q, v)``: the holding torque :math:`\mathrm{clip}(h(q, \dot q))` is the previous command.

        Under the torque-rate band the first command then does not jump
        either (a bumpless start). A floating base's contacts anchor where they are at the first step.
        """
        if self._floating:
            self._start_contacts()
            return
        if self._torque is not None:
            q, v = self.robot.check_state(q, v)
            h = self.robot.compute_state(q, v, (), self._data, mass_matrix=False, validate=False).h
            hold = np.clip(h, -self._torque.tau_max, self._torque.tau_max)
            for limit in self.limits:
                limit.commanded(hold)

    def clip(self, tau: np.ndarray) -> np.ndarray:
        """Clip ``tau`` to the torque limits and the torque-rate band [N·m]."""
        if self._torque is not None:
            return self._torque.clip(tau, self.dt)
        return self.robot.clip_torque(tau)

    def safe_torque(self, h: np.ndarray, v: np.ndarray) -> np.ndarray:
        r"""Return the brake torque :math:`\mathrm{clip}(h - D_{safe}\dot q)` [N·m].

        Where the dynamics overflowed (an absurd but finite velocity makes
        :math:`h` infinite), the joint brakes with its whole torque against
        its motion, so the brake's torque is finite whatever the state.
        """
        raw = h - self.safe_damping * v
        if not np.all(np.isfinite(raw)):
            against = -np.sign(np.nan_to_num(v, nan=0.0))
            raw = np.where(np.isfinite(raw), raw, against * np.finfo(float).max)
        return self.clip(raw)

    def jt_torque(self, state: RobotState, t: float) -> np.ndarray | None:
        r"""Return the J^T law of the first Cartesian task, clipped, or ``None`` without one [N·m].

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
        return self.clip(task.jacobian(ee)[:k].T @ F - self.robot.joint_damping * state.v + state.h)

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Return joint torques for state ``(q, v)`` at time ``t`` (:meth:`wbc.Controller.__call__`).

        With the compiled step, the kernel checks that the state is finite
        (one pass over it, no numpy call): here only the shapes, types and
        ``t`` are checked.

        Raises:
            TaskDefinitionError: As :meth:`wbc.Controller.__call__`.
        """
        n = self._n
        if (
            self.compiled_step is None
            or type(q) is not np.ndarray
            or type(v) is not np.ndarray
            or q.shape != n
            or v.shape != n
            or q.dtype is not _FLOAT
            or v.dtype is not _FLOAT
            or type(t) is not float
            or not math.isfinite(t)
        ):
            if self._floating:
                return self._call_contacts(q, v, t)
            return super().__call__(q, v, t)
        return self.compute(q, v, t)

    def step(self, q: np.ndarray, v: np.ndarray, t: float) -> StepResult:
        """Run one control step and return the torque with the QP's accelerations, rung, path and phases.

        Raises:
            TaskDefinitionError: ``q`` or ``v`` of the wrong shape or not finite, a bad ``t``.
        """
        tau = self(q, v, t)
        status = self.status
        return StepResult(
            tau, self.last_ddq, status.rung, self.last_path, status.reason, status.violations,
            status.shortfalls, status.kept_levels, dict(self.phase_us),
            forces=dict(self.forces) if self._floating else {},
        )

    @property
    def last_path(self) -> str:
        """How the last step was computed (see :attr:`wbc.StepResult.path`)."""
        if self._floating:
            return self._contacts_last_path()
        if self.status.rung is not Rung.QP:
            return self.status.level
        info = self.qp.info
        if info is self._compiled_info:
            return "compiled"
        if info.equality_first:
            return "kkt" if info.closed_form else "equality-first"
        return "levels"

    def compute(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Solve the QP for a validated state and return the torque [N·m].

        Fills :attr:`phase_us` with the step's phases: ``dynamics`` (Pinocchio),
        ``solve`` (the QP solver calls), ``assembly`` (everything else:
        tasks, limits, checks, the torque). A step the compiled closed form
        takes (:mod:`wbc.compiled_stack`) calls no solver: ``solve`` is 0 and
        the kernel counts in ``assembly``.
        """
        if self._floating:
            return self._compute_contacts(q, v, t)
        clock = time.perf_counter_ns
        start = clock()
        qp = self.qp
        step = self.compiled_step
        if step is not None and step.limits != qp.limits:
            # The limits were changed after the build: lay the stack out again.
            step = self.compiled_step = CompiledStack.plan(self.robot, qp.levels, qp.limits, self._data, self.dt)
        state: RobotState | None = None
        try:
            if step is not None:
                tried = qp.tries_closed_form
                code, dynamics_us = step(q, v, t, tried)
                if code == CLOSED_FORM:
                    # The kernel already recorded the torque as every limit's previous command
                    # (wbc.limits.Limit.keep_previous_in) and each task's wrench (CartesianTask.keep_wrench_in):
                    # what is left is the reference path's bookkeeping.
                    tau = step.tau.copy()
                    self.failed = False
                    self.steps_by_path["compiled"] += 1
                    status = self.status
                    if status.rung is not Rung.QP or status.kept_levels:
                        self.status = ControlStatus(Rung.QP, t)
                    self._last_ddq = step.x  # copied when read (last_ddq)
                    self._stepped = True
                    qp.info = self._compiled_info
                    if qp.last_problems:
                        qp.last_problems = []
                    total = (clock() - start) * 1e-3
                    self.phase_us = {"dynamics": dynamics_us, "assembly": total - dynamics_us, "solve": 0.0,
                                     "total": total}
                    return tau
                if code == NOT_FINITE:
                    self.robot.check_state(q, v)  # names the problem
                    msg = "q and v must be finite"
                    raise TaskDefinitionError(msg)
                after_dynamics = start + int(dynamics_us * 1e3)
                if code == CONTRADICT:
                    self.qp.info = SolveInfo()
                    self.qp.contradiction(step.lb, step.ub)
                ddq = qp.solve_assembled(step.level_views, step.C, step.lower, step.upper, step.lb, step.ub, tried)
                M, h = step.M, step.h
            else:
                state = self.robot.compute_state(
                    q, v, self._frames, self._data, mass_matrix_inverse=True, validate=False
                )
                after_dynamics = clock()
                ddq = self.qp.solve(state, t, self.dt)
                M, h = state.M, state.h
        except NoSolutionFound as error:
            self.failed = True
            if state is None:
                state = step.state()  # type: ignore[union-attr]
            self.steps_by_path["fallback"] += 1
            tau = self._fallback(state, t, str(error))
        else:
            self.failed = False
            self.steps_by_path["closed_form" if self.qp.info.closed_form else "solver"] += 1
            kept = self.qp.info.kept_levels
            if kept:
                self.degraded_steps += 1
                self.status = ControlStatus(Rung.QP, t, self.qp.info.message, kept_levels=tuple(kept))
            elif self.status.rung is not Rung.QP or self.status.kept_levels:
                self.status = ControlStatus(Rung.QP, t)
            self._last_ddq = ddq
            self._stepped = True
            # The QP keeps tau within its limits up to the solver tolerance; clip that residue.
            tau = M @ ddq + h
            if self.limits:
                tau = self.clip(tau)
        for limit in self.limits:
            limit.commanded(tau)
        end = clock()
        solve = sum(self.qp.info.solve_us)
        dynamics = (after_dynamics - start) * 1e-3
        total = (end - start) * 1e-3
        self.phase_us = {"dynamics": dynamics, "assembly": total - dynamics - solve, "solve": solve, "total": total}
        return tau

    def _fallback(self, state: RobotState, t: float, reason: str) -> np.ndarray:
        """Run the fallback chain after the QP failed; set :attr:`status`; return the torque.

        The chain serves problems the QP could not, absurd but finite ones
        among them (a target 1e300 m away): what overflows on a rung is not
        finite, and the rung's own check passes to the next (the brake's
        torque is finite whatever the state), so overflow warns nothing.
        """
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            return self._fallback_chain(state, t, reason)

    def _fallback_chain(self, state: RobotState, t: float, reason: str) -> np.ndarray:
        self.qp_failures += 1
        reasons = [f"QP: {reason}"]
        tau: np.ndarray | None = None
        status: ControlStatus | None = None
        for rung in self.fallback_chain:
            if rung is Rung.RELAXED:
                try:
                    relaxed = self._relaxed.solve(state, t, self.dt)
                except NoSolutionFound as error:
                    reasons.append(f"relaxed: {error}")
                    continue
                candidate = self.clip(state.M @ relaxed.ddq + state.h)
                if np.all(np.isfinite(candidate)):
                    tau, self._last_ddq = candidate, relaxed.ddq
                    status = ControlStatus(
                        rung, t, "; ".join(reasons), relaxed.violations, relaxed.shortfalls
                    )
                    break
                reasons.append("relaxed: non-finite torque")
            elif rung is Rung.JT:
                candidate = self.jt_torque(state, t)
                if candidate is None:
                    reasons.append("jt: the stack has no Cartesian task with a stiffness")
                    continue
                if np.all(np.isfinite(candidate)):
                    tau, status = candidate, ControlStatus(rung, t, "; ".join(reasons))
                    break
                reasons.append("jt: non-finite torque")
        if tau is None or status is None:
            tau = self.safe_torque(state.h, state.v)
            status = ControlStatus(Rung.BRAKE, t, "; ".join(reasons))
        self.status = status
        self.fallbacks[status.level] += 1
        if status.level not in self.first_fallbacks:
            self.first_fallbacks[status.level] = status
            logger.warning("%s: fallback %s", self.name, status.describe())
        self._stepped = True
        return tau

    def __repr__(self) -> str:
        if self._floating:
            return f"QPController(solver={self.solver!r}, contacts={self.contacts!r}, tasks={list(self.stack.tasks)!r})"
        return f"QPController(solver={self.solver!r}, tasks={self.tasks!r}, limits={self.limits!r})"


def ContactQPController(stack: Stack, contacts: Sequence[Contact], solver: str = NATIVE_PROXSUITE,
                        **options: Any) -> QPController:
    """Deprecated: declare the contacts on the stack (:meth:`wbc.Stack.add_contact`) and build :class:`QPController`.

    Adds each of ``contacts`` the stack does not hold yet and returns
    ``QPController(stack, solver, **options)``. Kept one release for old code.
    """
    warnings.warn(
        "wbc.ContactQPController is deprecated: add the contacts to the stack (stack.add_contact(contact)) "
        "and build wbc.QPController(stack)", DeprecationWarning, stacklevel=2,
    )
    held = stack.contacts
    for contact in contacts:
        if contact not in held:
            stack.add_contact(contact)
    return QPController(stack, solver, **options)


def _check_chain(chain: Sequence[Rung | str]) -> tuple[Rung, ...]:
    """Return ``chain`` as rungs in the declared order, the brake last.

    Raises:
        TaskDefinitionError: An unknown rung, a repeat, or the order changed.
    """
    names = [rung.value for rung in FALLBACK_CHAIN]
    try:
        rungs = tuple(Rung(r) for r in chain)
    except ValueError:
        msg = f"fallback_chain must hold rungs from {names}, got {list(chain)!r}"
        raise TaskDefinitionError(msg) from None
    order = [FALLBACK_CHAIN.index(r) for r in rungs if r in FALLBACK_CHAIN]
    if len(order) != len(rungs) or order != sorted(set(order)):
        msg = f"fallback_chain must be a subsequence of {names} (no QP, no repeats, this order), got {list(chain)!r}"
        raise TaskDefinitionError(msg)
    return rungs if rungs and rungs[-1] is Rung.BRAKE else (*rungs, Rung.BRAKE)

"""A torque controller that solves the task stack's QP at every step, for a fixed or a floating base."""

from __future__ import annotations

import logging
import math
import time
import warnings
import weakref
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import scalar
from wbc.contact_qp import JOINT_LIMIT_HORIZON, ContactFormulation
from wbc.controller import Controller, StepResult, parameters
from wbc.exceptions import NoSolutionFound, TaskDefinitionError
from wbc.formulation import FixedBase, Formulation
from wbc.kernels import interpreted
from wbc.solvers.hierarchy import SECOND_OPINION
from wbc.solvers.level import SolveInfo
from wbc.solvers.registry import NATIVE_PROXSUITE
from wbc.stack import Stack
from wbc.status import FALLBACK_CHAIN, ControlStatus, Rung

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.contacts import Contact
    from wbc.floating_state import FloatingState
    from wbc.tasks.cartesian_task import CartesianTask

logger = logging.getLogger(__name__)
_FLOAT = np.dtype(np.float64)
_NO_FORCE = np.full(3, np.nan)

# The controller each stack drives: tasks and limits hold per-run state, so a stack serves one controller.
_CONTROLLER: weakref.WeakKeyDictionary[Stack, QPController] = weakref.WeakKeyDictionary()
#: The keys of :attr:`QPController.steps_by_path`.
STEP_PATHS = ("compiled", "closed_form", "solver", "fallback")


class QPController(Controller):
    r"""Solve the prioritised task QP every step and return the torque: one controller for every robot.

    What the QP is made of follows from the stack, as a formulation object
    (:mod:`wbc.formulation`) the controller picks and calls; the step
    itself (the state's check, the compiled closed form, the QP, the
    fallback chain, the counters, the timings, the :class:`~wbc.StepResult`)
    is written once here. On a fixed base the decision variables are the
    joint accelerations :math:`\ddot q` and :math:`\tau = M\ddot q + h`
    (:class:`wbc.formulation.FixedBase`). On a floating base the stack holds
    the contacts (:meth:`wbc.Stack.add_contact`) and the variables are
    :math:`(\ddot q, f)`, the active contacts' forces with them: the torque
    :math:`\tau = M_a\ddot q + h_a - J_a^\top f` of the actuated joints, the
    floating base's Newton-Euler rows and the contacts' motion held as
    equalities, the friction cones and the torque limits as inequalities
    (:class:`wbc.contact_qp.ContactFormulation`). :attr:`forces` then holds
    the contact forces of the last step, and :meth:`set_contact_active`
    switches a contact.

    Pinocchio runs once per step (kinematics, Jacobians, :math:`\dot J\dot q`,
    :math:`M`, :math:`M^{-1}`, :math:`h`); every task and limit reads the same
    :class:`~wbc.RobotState`.

    Failure policy. A level the solver fails on is re-solved once by the
    ``second_opinion`` solver. If a lower level still fails, the solution of
    the levels above is kept (it meets every limit and their tasks; the step
    counts in ``degraded_steps``). If the first level fails, or its torque is
    refused (not finite; on a floating base beyond its limits), the fallback
    chain runs, in this order (:data:`wbc.status.FALLBACK_CHAIN`), each rung
    the formulation has:

    1. ``relaxed``: on a fixed base one QP with the soft limits (joint
       position and velocity) relaxed by heavily weighted slacks, the torque
       limits kept (:class:`wbc.relax.RelaxedQP`; its slacks say which limit
       could not be met and by how much); on a floating base the contact QP
       without its soft rows (the joint positions, the minimum normal forces).
    2. ``jt`` (a fixed base only): the lab's J^T impedance law on the first
       Cartesian task, :math:`\tau = J^T(K e + D \dot e) - K_q\dot q + h`
       with the task's gains (:math:`D = 2\sqrt{K}` where the task has no
       Cartesian damping), clipped to the torque limits.
    3. ``brake``: on a fixed base :math:`\tau = \mathrm{clip}(h - D_{safe}\dot q)`
       (gravity and Coriolis compensation plus joint damping); on a floating
       base the last QP torque with joint damping,
       :math:`\mathrm{clip}(\tau_{last} - D_{safe}\dot q_a)`.

    A rung that fails (no solution, no Cartesian task, a refused torque)
    passes to the next; the brake always gives a torque. Every torque is
    clipped to the torque limits (on a fixed base, to the torque-rate band
    of the :class:`~wbc.limits.TorqueLimit` too). :attr:`status` says what
    the step did (its reason ``"<rung>: <why>"`` for each rung that failed),
    :attr:`fallbacks` counts the steps of each rung, ``qp_failures`` their
    sum; the first step of each rung is logged with its diagnosis.

    Args:
        stack: The tasks with their levels and weights, and the limits
            (:class:`wbc.Stack`); one stack drives one controller.
        solver: ``"proxsuite"`` (native, warm-started) or any qpsolvers name.
        dt: Control period used by the limits [s]; default ``robot.dt``.
        warm_start: Warm-start qpsolvers back-ends.
        safe_damping: :math:`D_{safe}` of the brake, scalar or one per
            actuated joint [N·m·s/rad]; default the robot's ``joint_damping``.
        name: Name in logs and reports.
        second_opinion: Solver that re-solves a level the chosen one failed on
            (default daqp; ``None`` to count raw solver failures).
        fallback_chain: The rungs to try, a subsequence of
            :data:`~wbc.status.FALLBACK_CHAIN` (the brake is always last; the
            rungs the formulation lacks, a floating base's ``jt``, are left out).
        joint_limit_horizon: A floating base's :math:`T` of the joint-position
            rows [s] (each actuated joint's :math:`q + \dot q T + \ddot q T^2/2`
            kept in its range), ``None`` for none; a fixed base's joint limits
            are its stack's limits.
        compiled: Run every step through the compiled step
            (:mod:`wbc.compiled_stack`, :mod:`wbc.compiled_contact`) when
            every limit and contact has a compiled form (the shipped ones): on
            a fixed base a task without one (a user's, not the hybrid force
            task) is evaluated in Python for its rows, the rest compiled (the
            hybrid step, path ``hybrid``; counted as ``compiled`` in
            :attr:`steps_by_path`): the stack assembled in one compiled
            call, the hierarchy's closed form tried there, the solver on the
            same arrays when an inequality is active; the same torque as the
            reference path. ``False`` always runs the readable reference
            (numpy) path; :attr:`compiled_reason` says why it runs.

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
        self.dt = scalar("dt", robot.dt if dt is None else dt, minimum=0.0, strict_minimum=True)
        chain = _check_chain(fallback_chain)
        interpreted.cover_new_modules()  # the first run's Python kernels, in the modules imported since it began
        form: Formulation
        if robot.floating:
            form = ContactFormulation(stack, solver, warm_start, second_opinion, safe_damping, joint_limit_horizon,
                                      compiled)
        else:
            form = FixedBase(stack, solver, warm_start, second_opinion, self.dt, safe_damping, compiled)
        #: What the stack's QP is made of (:mod:`wbc.formulation`): the variables, rows, torque and compiled step.
        self.formulation = form
        _CONTROLLER[stack] = self
        self.name = name or form.name
        self.stack = stack
        self.qp = form.qp
        self.tasks = list(stack.tasks)
        self.limits = form.limits
        self.solver = solver
        #: The fallback rungs tried in order when the QP fails (those the formulation has; the brake last).
        self.fallback_chain = tuple(rung for rung in chain if rung in form.rungs)
        self._shapes = form.shapes  # read on every step: the robot's sizes are properties
        self._cartesian = form.cartesian  # fixed at the build (the stack's tasks then), read on every step's log
        self._last_x = np.zeros(robot.nv)
        #: Whether a step has run since the build or the last reset (:attr:`task_force` reads the task's then).
        self._stepped = False
        self.failed = False
        #: Steps on which a lower level failed and the levels above were kept.
        self.degraded_steps = 0
        #: Steps on which each fallback rung produced the torque.
        self.fallbacks: dict[str, int] = dict.fromkeys((rung.value for rung in form.rungs), 0)
        #: What the last step did.
        self.status = ControlStatus()
        #: Steps by the path that produced them: ``compiled`` (the compiled
        #: step's closed form, no QP built), ``closed_form`` (the reference
        #: path's QP solved from its KKT system, no solver call), ``solver`` (a
        #: QP solver was called and succeeded), ``fallback`` (the QP failed).
        self.steps_by_path: dict[str, int] = dict.fromkeys(STEP_PATHS, 0)
        #: The first step of each fallback rung (for reports).
        self.first_fallbacks: dict[str, ControlStatus] = {}
        #: Phases of the last step [µs]: dynamics, assembly, solve, total.
        self.phase_us: dict[str, float] = {}
        self._compiled_info = SolveInfo(
            equality_first=True, closed_form=True, levels=len(self.qp.levels), iterations=[0]
        )

    # -- what the formulation holds ------------------------------------------------------------------------------

    @property
    def compiled(self) -> Any:
        """The compiled step (:mod:`wbc.compiled_stack` or :mod:`wbc.compiled_contact`), or ``None``."""
        return self.formulation.compiled

    @property
    def compiled_step(self) -> Any:
        """A fixed base's compiled step (:class:`wbc.compiled_stack.CompiledStack`), or ``None``."""
        return self.formulation.compiled_step

    @property
    def compiled_reason(self) -> str:
        """Why the reference (numpy) path runs this controller ('' when the compiled step does)."""
        return self.formulation.compiled_reason

    @property
    def safe_damping(self) -> np.ndarray:
        """:math:`D` of the brake, one per actuated joint [N·m·s/rad]."""
        return self.formulation.safe_damping

    @property
    def contacts(self) -> list[Contact]:
        """The stack's contacts (a floating base's)."""
        return list(self.formulation.contacts)

    @property
    def joint_limit_horizon(self) -> float | None:
        """A floating base's horizon of the joint-position rows [s], or ``None``."""
        return self.formulation.joint_limit_horizon

    @property
    def forces(self) -> dict[str, np.ndarray]:
        """The last step's force of each active contact by name (world axes; a sole's wrench about its centre)."""
        return self.formulation.forces

    @property
    def last_state(self) -> FloatingState | None:
        """A floating base's state of the last step (made on demand after a compiled step), else ``None``."""
        return self.formulation.last_state

    @property
    def sizes(self) -> dict[str, int]:
        """A floating base's last QP size: ``variables``, ``equalities``, ``inequalities``."""
        return self.formulation.sizes

    def contact(self, name: str) -> Contact:
        """The contact named ``name`` (:meth:`wbc.Stack.contact`).

        Raises:
            TaskDefinitionError: No such contact (the message lists them).
        """
        return self.stack.contact(name)

    def set_contact_active(self, name: str, active: bool) -> None:
        """Switch a contact on (anchored where it is at the next step) or off (:meth:`wbc.Stack.set_contact_active`)."""
        self.stack.set_contact_active(name, active)

    @property
    def gains(self) -> Any:
        """Translational gains of the first Cartesian task (for logs), or ``None``."""
        from wbc.gains import Gains

        task = self.formulation.cartesian
        if task is None:
            return None
        gains = getattr(task, "gains", None)
        if gains is not None:
            return Gains(gains.stiffness[:3], gains.damping[:3])
        stiffness = getattr(task, "stiffness", None)
        return None if stiffness is None else Gains(stiffness[:3], np.zeros(3))

    def describe(self) -> dict[str, Any]:
        """The parameters a log records: the first Cartesian task's gains (or its damping ratio), the solver, the posture."""
        from wbc.tasks import HybridForceTask, OSCTask, PostureTask

        task = self.formulation.cartesian
        ratio = task.damping_ratio if isinstance(task, (OSCTask, HybridForceTask)) and task.damping is None else None
        # A posture's stiffness in N·m/rad, a fixed base's: a floating base's posture gains are accelerations.
        postures = [t.stiffness for t in self.tasks if isinstance(t, PostureTask) and not self.robot.floating]
        return parameters(self.name, self.gains, ratio, self.solver, postures[0] if postures else np.zeros(1))

    @property
    def cartesian_task(self) -> CartesianTask | None:
        """The first Cartesian task by level (the one the J^T rung and the reports use), or ``None``."""
        return self.formulation.cartesian

    @property
    def reference(self) -> Any:  # type: ignore[override]
        """The first Cartesian task's target as a reference, ``reference(t) -> (x, xd, xdd)``, or ``None``."""
        task = self.formulation.cartesian
        return None if task is None else task.target

    @property
    def last_x(self) -> np.ndarray:
        r"""The last QP solution (:math:`\ddot q`, then a floating base's contact forces; a copy)."""
        return self._last_x.copy()

    @property
    def last_ddq(self) -> np.ndarray:
        r"""The last step's :math:`\ddot q` [rad/s²] (a copy; zeros before the first step).

        The compiled step leaves it in its workspace, and it is copied only
        when read: a step spends no time on it.
        """
        return self._last_x[: self.robot.nv].copy()

    @property
    def task_force(self) -> np.ndarray:
        """The first Cartesian task's force of the last step, world frame [N] (:attr:`wbc.Controller.task_force`).

        Read from the task when asked (the compiled step writes it there): NaN
        when the stack has no Cartesian task; before the first step, the value
        last set (:class:`wbc.Controller` and :meth:`reset` set NaN).
        """
        if not self._stepped:
            return self._force_set.copy()
        task = self._cartesian
        return task.force.copy() if task is not None else _NO_FORCE.copy()

    @task_force.setter
    def task_force(self, force: np.ndarray) -> None:
        self._force_set = np.array(force, dtype=float)
        self._stepped = False

    @property
    def torque_rate(self) -> np.ndarray | None:
        """The torque-rate limit [N·m/s], or ``None``."""
        limit = self.formulation.torque_limit
        return None if limit is None else limit.rate

    def clip(self, tau: np.ndarray) -> np.ndarray:
        """Clip ``tau`` to the torque limits (and a fixed base's torque-rate band) [N·m]."""
        return self.formulation.clip(tau)

    # -- the step ------------------------------------------------------------------------------------------------

    def reset(self) -> None:
        """Reset counters, warm starts, the torque-rate memory (a floating base: the contacts' anchors too)."""
        super().reset()
        self.formulation.reset()
        self.failed = False
        self.degraded_steps = 0
        self.fallbacks = dict.fromkeys(self.fallbacks, 0)
        self.first_fallbacks = {}
        self.steps_by_path = dict.fromkeys(STEP_PATHS, 0)
        self.status = ControlStatus()

    def start(self, q: np.ndarray, v: np.ndarray) -> None:
        r"""Begin a run from ``(q, v)``.

        A fixed base: the holding torque :math:`\mathrm{clip}(h(q, \dot q))`
        is the previous command, so under the torque-rate band the first
        command does not jump either (a bumpless start). A floating base's
        contacts anchor where they are at the first step.
        """
        self.formulation.start(q, v)

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Return joint torques for state ``(q, v)`` at time ``t`` (:meth:`wbc.Controller.__call__`).

        One control step: the compiled closed form, else the QP, else the
        fallback chain. A state of the right types and shapes goes to the
        formulation unchecked: the compiled kernel checks its values (one
        pass, no numpy call), or the formulation does (a floating base's numpy
        path in a few operations, a fixed base's by
        :meth:`wbc.formulation.Formulation.check`); any other state is checked
        first. Written as one method: a call less is time a step does not spend.

        Fills :attr:`phase_us` with the step's phases: ``dynamics`` (Pinocchio),
        ``solve`` (the QP solver calls), ``assembly`` (everything else:
        tasks, limits, checks, the torque). A step the compiled closed form
        takes calls no solver: ``solve`` is 0 and the kernel counts in ``assembly``.

        Raises:
            TaskDefinitionError: As :meth:`wbc.Controller.__call__`; a floating
                base's quaternion not of unit norm.
        """
        form = self.formulation
        n_q, n_v = self._shapes
        checked = not (
            type(q) is np.ndarray
            and type(v) is np.ndarray
            and q.shape == n_q
            and v.shape == n_v
            and q.dtype is _FLOAT
            and v.dtype is _FLOAT
            and type(t) is float
            and math.isfinite(t)
        )
        if checked:
            q, v, t = form.check(q, v, t)
        clock = time.perf_counter_ns
        start = clock()
        qp = self.qp
        closed = form.begin(q, v, t, checked)
        if closed is not None:
            tau, x = closed
            self.failed = False
            self.steps_by_path["compiled"] += 1
            status = self.status
            if status.rung is not Rung.QP or status.reason or status.kept_levels:
                self.status = ControlStatus(Rung.QP, t)
            self._last_x = x  # copied when read (last_ddq)
            self._stepped = True
            qp.info = self._compiled_info
            if qp.last_problems:
                qp.last_problems = []
            total = (clock() - start) * 1e-3
            dynamics = form.dynamics_us
            self.phase_us = {"dynamics": dynamics, "assembly": total - dynamics, "solve": 0.0, "total": total}
            return tau
        try:
            x, raw, _, _ = form.solve(Rung.QP, t)
        except NoSolutionFound as error:
            tau = self._fallback(t, f"qp: {error}")
        else:
            tau, refused = form.accept(Rung.QP, raw)
            if refused:
                tau = self._fallback(t, f"qp: {refused}")
            else:
                self._solved(x, tau, t)  # type: ignore[arg-type]
        solve = sum(qp.info.solve_us)
        dynamics = form.dynamics_us
        total = (clock() - start) * 1e-3
        self.phase_us = {"dynamics": dynamics, "assembly": total - dynamics - solve, "solve": solve, "total": total}
        return tau

    def compute(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Solve the QP for a state and return the torque [N·m]: the step of :meth:`__call__`."""
        return self(q, v, t)

    def step(self, q: np.ndarray, v: np.ndarray, t: float) -> StepResult:
        """Run one control step and return the torque with the QP's accelerations, rung, path, phases and forces.

        Raises:
            TaskDefinitionError: ``q`` or ``v`` of the wrong shape or not finite, a bad ``t``.
        """
        tau = self(q, v, t)
        status = self.status
        return StepResult(
            tau, self.last_ddq, status.rung, self.last_path, status.reason, status.violations,
            status.shortfalls, status.kept_levels, dict(self.phase_us), forces=dict(self.formulation.forces),
        )

    @property
    def last_path(self) -> str:
        """How the last step was computed (see :attr:`wbc.StepResult.path`)."""
        if self.status.rung is not Rung.QP:
            return self.status.level
        return self.formulation.qp_path(self.qp.info)

    def _solved(self, x: np.ndarray, tau: np.ndarray, t: float) -> None:
        """Record a step the QP solved."""
        form, qp = self.formulation, self.qp
        self.failed = False
        if form.kernel_closed:  # the kernel's closed form, its torque refused then accepted by the checks
            qp.info = self._compiled_info
            self.steps_by_path["compiled"] += 1
        else:
            self.steps_by_path["closed_form" if qp.info.closed_form else "solver"] += 1
        kept = qp.info.kept_levels
        status = self.status
        if kept:
            self.degraded_steps += 1
            self.status = ControlStatus(Rung.QP, t, qp.info.message, kept_levels=tuple(kept))
        elif status.rung is not Rung.QP or status.reason or status.kept_levels:
            self.status = ControlStatus(Rung.QP, t)
        self._last_x = x
        self._stepped = True
        form.commit(Rung.QP, x, tau)

    def _fallback(self, t: float, reason: str) -> np.ndarray:
        """Run the fallback chain after the QP failed; set :attr:`status`; return the torque.

        Each rung of :attr:`fallback_chain` is tried in turn; one that has no
        answer or whose torque the formulation refuses (not finite; on a
        floating base beyond its limits too) passes to the next, and the
        brake always gives a torque. The chain serves problems the QP could
        not, absurd but finite ones among them (a target 1e300 m away): what
        overflows on a rung is not finite, and the rung's own check passes to
        the next (the brake's torque is finite whatever the state), so
        overflow warns nothing.
        """
        form = self.formulation
        self.failed = True
        self.steps_by_path["fallback"] += 1
        self.qp_failures += 1
        reasons = [reason]
        status: ControlStatus | None = None
        x: np.ndarray | None = None
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for rung in self.fallback_chain:
                if rung is Rung.BRAKE:
                    break
                try:
                    x, raw, violations, shortfalls = form.solve(rung, t)
                except NoSolutionFound as error:
                    reasons.append(f"{rung.value}: {error}")
                    continue
                tau, refused = form.accept(rung, raw)
                if refused:
                    reasons.append(f"{rung.value}: {refused}")
                    continue
                status = ControlStatus(rung, t, "; ".join(reasons), violations, shortfalls)
                break
            if status is None:
                x = None
                tau = form.brake()
                status = ControlStatus(Rung.BRAKE, t, "; ".join(reasons))
        if x is not None:
            self._last_x = x
        self.status = status
        self.fallbacks[status.level] += 1
        if status.level not in self.first_fallbacks:
            self.first_fallbacks[status.level] = status
            logger.warning("%s: fallback %s", self.name, status.describe())
        self._stepped = True
        form.commit(status.rung, x, tau)
        return tau

    def __repr__(self) -> str:
        form = self.formulation
        if form.contacts:
            return f"QPController(solver={self.solver!r}, contacts={self.contacts!r}, tasks={self.tasks!r})"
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

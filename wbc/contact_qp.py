r"""Whole-body control with a floating base: the contact QP, solved by the same hierarchical QP as the arm's.

Decision variables :math:`x = (\ddot q, f)` (:mod:`wbc.floating_state`):
Pinocchio's tangent-space acceleration and the active contacts' forces
(:mod:`wbc.contacts`). The actuated torque is eliminated,

.. math:: \tau = M_a \ddot q + h_a - J_a^\top f,

so the actuated rows of :math:`M\ddot q + h = S^\top\tau + J_c^\top f` hold
by construction. The other rows are equalities (:class:`ContactDynamics`):
the six floating-base rows :math:`M_u \ddot q + h_u = J_u^\top f` and every
active contact's motion constraint. They are eliminated too: the QP runs on
their solution set, :math:`x = x_p + Z z` (a particular solution and a basis
of their null space, from one SVD), so they hold to rounding whatever the
solver does. On :math:`z` the user's stack is solved by the arm's
hierarchical QP (:class:`wbc.solve.HierarchicalQP`: its closed form,
equality-first shortcut, level-by-level solve and second opinion), under the
inequalities: the torque limits
:math:`-\tau_{max} \le M_a \ddot q + h_a - J_a^\top f \le \tau_{max}` and
each contact's friction pyramid and minimum normal force (a sole's wrench
cone) with its upper bound when it has one (a ramp), all rows on :math:`x`
mapped through :math:`x_p + Z z`.

Each level's objective is its weighted tasks plus two terms that change
nothing on the set the levels above leave (so no task is biased, and the
answer is the closed form's when no inequality is active):
:math:`\rho\|E x - d\|^2` with :math:`E x = d` the levels above (constant
there), and :math:`\epsilon\|P x\|^2` with :math:`P` the projector onto the
null space of the level's rows stacked under those above (directions that
move no task). Together they make every level's Hessian positive definite.
"""

from __future__ import annotations

import math
import time
from typing import Any

import numpy as np

from wbc._validation import nonnegative_vector, scalar, vector
from wbc.compiled_contact import CLOSED_FORM, INVALID, REFERENCE, CompiledContactQP, why_not_compiled
from wbc.contacts import Contact
from wbc.exceptions import NoSolutionFound, TaskDefinitionError
from wbc.floating_state import FloatingState
from wbc.kernels.projection import null_projector
from wbc.objective import Residual
from wbc.solvers.hierarchy import REGULARIZATION, HierarchicalQP
from wbc.stack import Stack
from wbc.status import ControlStatus, Rung
from wbc.tasks.task import Task

__all__ = ["DYNAMICS_TOLERANCE", "ContactDynamics", "ContactSteps"]

#: Largest residual of the contact dynamics (relative to :math:`1 + |b|`) a solution may leave.
DYNAMICS_TOLERANCE = 1e-6

#: Horizon of the joint-position rows [s].
JOINT_LIMIT_HORIZON = 0.05

#: Largest torque-limit overshoot accepted from a solution, relative to the limit.
TORQUE_TOLERANCE = 1e-6

_BIG = 1e10

#: Singular values below this share of the largest count as zero in a level's null space.
_NULL_RCOND = 1e-10


def _solution_set(A: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    r"""A particular solution of :math:`Ax = b` and a basis of :math:`A`'s null space (orthonormal columns).

    From the QR factorisation of :math:`A^\top` when :math:`A` has full row
    rank (its triangle's diagonal well away from zero), else from the SVD
    (dependent rows: the least-squares solution).
    """
    m, n = A.shape
    if m < n:
        Q, R = np.linalg.qr(A.T, mode="complete")
        diagonal = np.abs(np.diag(R[:m]))
        if diagonal.min() > 1e-8 * diagonal.max():
            y = np.linalg.solve(R[:m].T, b)  # R^T y = b, lower triangular
            return Q[:, :m] @ y, np.ascontiguousarray(Q[:, m:])
    U, s, Vt = np.linalg.svd(A)
    rank = int(np.sum(s > _NULL_RCOND * s[0]))
    return Vt[:rank].T @ ((U[:, :rank].T @ b) / s[:rank]), np.ascontiguousarray(Vt[rank:].T)


class ContactDynamics(Task):
    r"""The top level of every contact QP: the floating base's Newton-Euler rows and the contacts' motion.

    Rows :math:`[M_u, -J_u^\top]\,x = -h_u` (the base, six) and
    :math:`[J_c, 0]\,x = -\dot J_c\nu - K_p e - K_d J_c \nu` (the contacts).
    """

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The rows as a residual."""
        A, b = self.rows(state)
        return Residual(A, b)

    def rows(self, state: FloatingState) -> tuple[np.ndarray, np.ndarray]:
        """The rows ``(A, b)`` of ``A x = b``."""
        nv, nf = state.nv, state.nf
        A = np.zeros((6 + nf, state.nx))
        A[:6, :nv] = state.M[:6]
        A[:6, nv:] = -state.Jc[:, :6].T
        A[6:, :nv] = state.Jc
        b = np.concatenate([-state.h[:6], state.contact_rhs])
        return A, b


class ContactSteps:
    r"""The floating-base half of :class:`wbc.QPController`: the contact QP every step.

    :class:`wbc.QPController` runs these methods when its stack's robot floats;
    a newcomer builds ``wbc.QPController(stack)`` on a stack holding the
    contacts (:meth:`wbc.Stack.add_contact`), never this class.

    Args:
        stack: The tasks with their levels and weights, and the contacts
            (:meth:`wbc.Stack.add_contact`; switch them with
            :meth:`set_contact_active` at run time), built as
            ``wbc.Stack(robot)``: no limits, the contact QP holds the torque
            limits itself.
        solver: As :class:`wbc.QPController` (``"proxsuite"`` or a qpsolvers name).
        second_opinion: Solver that re-solves a level the chosen one failed on.
        safe_damping: :math:`D` of the fallback [N·m·s/rad], scalar or ``(na,)``.
        name: Name in logs and reports.
        joint_limit_horizon: :math:`T` of the joint-position rows [s]: each
            actuated joint's acceleration keeps :math:`q + \dot q T + \ddot q T^2/2`
            within its range; ``None`` for no such rows.
        compiled: Run the compiled step (:mod:`wbc.compiled_contact`) when every
            task and contact has a compiled form; ``False`` for the numpy path
            alone (the reference). :attr:`compiled_reason` says why a
            controller runs the numpy path.

    Fallback chain: when the QP fails (no solution, a torque beyond its limit
    or not finite), the same QP without its soft rows (the joint positions,
    the minimum normal forces lowered to zero) is tried (rung ``relaxed``);
    when that fails too the step holds the last QP torque with joint damping,
    :math:`\tau = \mathrm{clip}(\tau_{last} - D\dot q_a)` (rung ``brake``).
    :attr:`qp_failures` counts both, :attr:`fallbacks` each. Every torque is
    clipped to the limits.

    Attributes:
        forces: The last step's force of each active contact by name (world axes; a sole's wrench about its centre).
        last_ddq: The last step's :math:`\ddot q`.
        last_x: The last step's whole solution.
        status: What the last step did.
        sizes: The last QP's size: ``variables``, ``equalities``, ``inequalities``.
    """

    def _init_contacts(
        self,
        stack: Stack,
        solver: str,
        second_opinion: str | None,
        safe_damping: Any,
        name: str,
        joint_limit_horizon: float | None,
        compiled: bool,
    ) -> None:
        """Set the controller up for a floating-base stack (:class:`wbc.QPController`'s constructor calls it)."""
        if stack.limits:
            msg = "stack must have no limits (wbc.Stack(robot, limits=[])): the contact QP holds the torque limits itself"
            raise TaskDefinitionError(msg)
        stack.levels  # noqa: B018 - refuses an empty stack or gapped priorities
        robot = stack.robot
        self.name = name
        self.stack = stack
        self.contacts = list(stack.contacts)
        if not self.contacts:
            msg = (f"the {robot.name} floats: its stack needs at least one contact "
                   f"(stack.add_contact(wbc.PointContact(...)), or wbc.foot_contacts(robot))")
            raise TaskDefinitionError(msg)
        self.dynamics = ContactDynamics()
        self.qp = HierarchicalQP(list(stack.tasks), [], solver, second_opinion=second_opinion)
        self.solver = solver
        self.safe_damping = nonnegative_vector(
            "safe_damping", robot.joint_damping if safe_damping is None else safe_damping, robot.na
        )
        self.joint_limit_horizon = (
            None if joint_limit_horizon is None
            else scalar("joint_limit_horizon", joint_limit_horizon, minimum=0.0, strict_minimum=True)
        )
        self._data = robot.pin_model.createData()
        self._shapes = ((robot.nq,), (robot.nv,))  # read on every step: the robot's sizes are properties
        self._layout: tuple[str, ...] = ()
        self._forces: dict[str, np.ndarray] | None = {}
        self._force_source: tuple[tuple[Contact, ...], tuple[slice, ...], np.ndarray] | None = None
        self._state: FloatingState | None = None
        self._state_source: tuple[np.ndarray, np.ndarray] | None = None
        self._state_data: Any = None
        self._path: str | None = None
        reason = "" if compiled else "compiled=False"
        reason = reason or why_not_compiled(robot, list(stack.tasks), self.contacts)
        #: Why the numpy path runs this controller ('' when the compiled step does).
        self.compiled_reason = reason
        self.compiled: CompiledContactQP | None = (
            None if reason else CompiledContactQP(robot, self.qp.levels, self.contacts, self.joint_limit_horizon)
        )
        self._last_ddq = np.zeros(robot.nv)
        self.last_x = np.zeros(robot.nv)
        self.status = ControlStatus()
        self.sizes = {"variables": 0, "equalities": 0, "inequalities": 0}
        self.fallbacks = {"relaxed": 0, "brake": 0}
        self.phase_us: dict[str, float] = {}
        self._last_tau = np.zeros(robot.na)

    @property
    def forces(self) -> dict[str, np.ndarray]:
        """The last step's force of each active contact by name (world axes; a sole's wrench about its centre)."""
        if self._forces is None and self._force_source is not None:
            contacts, slices, x = self._force_source
            self._forces = {c.name: x[s].copy() for c, s in zip(contacts, slices, strict=True)}
        return self._forces if self._forces is not None else {}

    @forces.setter
    def forces(self, value: dict[str, np.ndarray]) -> None:
        self._forces = value
        self._force_source = None

    @property
    def last_state(self) -> FloatingState | None:
        """The :class:`~wbc.floating_state.FloatingState` of the last step (made on demand after a compiled step)."""
        if self._state is None and self._state_source is not None:
            q, v = self._state_source
            if self._state_data is None:
                self._state_data = self.robot.pin_model.createData()
            # One Data for these states, as the numpy path's share one (a state reads its frames from it).
            self._state = FloatingState(self.robot, self._state_data, q, v, self.contacts)
            self._state_source = None
        return self._state

    @last_state.setter
    def last_state(self, value: FloatingState | None) -> None:
        self._state = value
        self._state_source = None

    def contact(self, name: str) -> Contact:
        """The contact named ``name`` (:meth:`wbc.Stack.contact`).

        Raises:
            TaskDefinitionError: No such contact (the message lists them).
        """
        return self.stack.contact(name)

    def set_contact_active(self, name: str, active: bool) -> None:
        """Switch a contact on (anchored where it is at the next step) or off (:meth:`wbc.Stack.set_contact_active`)."""
        self.stack.set_contact_active(name, active)

    def _reset_contacts(self) -> None:
        """Forget warm starts, counters, the anchors and the last torque."""
        self.qp.reset()
        for contact in self.contacts:
            contact.anchor = None
        self.fallbacks = {"relaxed": 0, "brake": 0}
        self.status = ControlStatus()
        self._last_tau = np.zeros(self.robot.na)

    def _start_contacts(self) -> None:
        """Begin a run: the contacts anchor where they are at the first step."""
        for contact in self.contacts:
            contact.anchor = None

    def _call_contacts(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """The actuated joints' torques [N·m] at Pinocchio's state ``(q, v)`` (see :meth:`wbc.Controller.__call__`).

        With the compiled step, the kernel checks that the state is finite and the base quaternion of
        unit norm (one pass over it, no numpy call; :meth:`check` then names the problem): here only
        the types, shapes and ``t`` are.

        Raises:
            TaskDefinitionError: ``q`` or ``v`` of the wrong shape or not finite, a base quaternion not of
                unit norm, a bad ``t``.
        """
        q_shape, v_shape = self._shapes
        if (type(q) is np.ndarray and type(v) is np.ndarray and type(t) is float and q.dtype == np.float64
                and v.dtype == np.float64 and q.shape == q_shape and v.shape == v_shape):
            compiled = self.compiled
            if compiled is not None and math.isfinite(t) and compiled.prepare():
                tau = self._compute_compiled(compiled, q.copy(), v.copy(), t)
                if tau is not None:
                    return tau
                # The kernel handed the step to the numpy path: the state is finite, of unit quaternion.
                return self._compute_reference(q.copy(), v.copy(), t)
            # The numpy path's common case, checked in a few operations: finite (an inf or a NaN makes
            # the sums so; an overflow too, which the full checks then sort out) and a unit quaternion.
            x, y, z, w = float(q[3]), float(q[4]), float(q[5]), float(q[6])
            if (math.isfinite(float(q @ q) + float(v @ v) + t)
                    and abs(math.sqrt(x * x + y * y + z * z + w * w) - 1.0) < 1e-6):
                return self._compute_contacts(q.copy(), v.copy(), t)
        return self._compute_contacts(*self.check(q, v, t))

    def check(self, q: Any, v: Any, t: Any) -> tuple[np.ndarray, np.ndarray, float]:
        """``(q, v, t)`` as float arrays and a float, checked: shapes, finite, a unit base quaternion.

        Raises:
            TaskDefinitionError: The first problem, named.
        """
        robot = self.robot
        q = vector("q", q, robot.nq)
        robot.base_rotation(q)  # a unit quaternion
        v = vector("v", v, robot.nv)
        t = float(vector("t", [t], 1)[0])
        return q, v, t

    def _contacts_last_path(self) -> str:
        """How the last step was solved: ``kkt``, ``equality-first``, ``levels``, ``relaxed`` or ``brake``.

        A compiled step's is ``compiled-kkt`` (the kernel's closed form), or
        ``compiled-equality-first`` / ``compiled-levels`` (the solver on the kernel's assembly).
        """
        if self.status.rung is not Rung.QP:
            return self.status.level
        info = self.qp.info
        if self._path is not None:
            if self._path == "compiled-kkt":
                return self._path
            return "compiled-equality-first" if info.equality_first else "compiled-levels"
        if info.equality_first:
            return "kkt" if info.closed_form else "equality-first"
        return "levels"

    def problem(self, state: FloatingState, t: float, relaxed: bool = False) -> tuple[np.ndarray, np.ndarray, list[tuple[np.ndarray, ...]],
                                                              tuple[np.ndarray, ...]]:
        r"""The QP of one step on the contact dynamics' solution set, :math:`x = x_p + Z z`.

        Returns ``(x_p, Z, levels, inequalities)``: a particular solution of
        the contact dynamics and a basis of their null space, per level
        ``(H, c, A, b)`` on :math:`z`, and ``(C, lower, upper, lb, ub)`` on :math:`z`.

        Raises:
            NoSolutionFound: The contact dynamics have no solution (the contacts contradict each other).
        """
        A0, b0 = self.dynamics.rows(state)
        x_p, Z = _solution_set(A0, b0)
        gap = np.abs(A0 @ x_p - b0) / (1.0 + np.abs(b0))
        if not float(gap.max()) <= DYNAMICS_TOLERANCE:
            msg = f"the contact dynamics have no solution (off by {float(gap.max()):.3g}): the contacts contradict"
            raise NoSolutionFound(msg)
        nz = Z.shape[1]
        levels = []
        E, d = np.zeros((0, nz)), np.zeros(0)
        for level in self.qp.levels:
            residuals = [task.compute_residual(state, t) for task in level]
            H = np.zeros((nz, nz))
            c = np.zeros(nz)
            rows, targets = [], []
            for task, r in zip(level, residuals, strict=True):
                A = r.A @ Z
                b = r.b - r.A @ x_p
                H += task.weight * (A.T @ A)
                c -= task.weight * (A.T @ b)
                rows.append(A)
                targets.append(b)
            A, b = np.vstack(rows), np.concatenate(targets)
            scale = max(float(np.trace(H)) / max(nz, 1), 1e-12)
            if E.shape[0]:
                H += scale * (E.T @ E)
                c -= scale * (E.T @ d)
            H += REGULARIZATION * scale * null_projector(np.vstack([E, A]), _NULL_RCOND)
            levels.append((0.5 * (H + H.T), c, A, b))
            E, d = np.vstack([E, A]), np.concatenate([d, b])
        C, lower, upper = self.inequalities(state, relaxed)
        Cz = C @ Z
        Cx = C @ x_p
        bounds = np.full(nz, _BIG)
        return x_p, Z, levels, (Cz, lower - Cx, upper - Cx, -bounds, bounds)

    def inequalities(self, state: FloatingState, relaxed: bool = False) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The torque limits and the contacts' rows on ``x``: ``(C, lower, upper)``, ``lower <= C x <= upper``.

        ``relaxed``: without the soft rows (the joint positions, and each
        contact's minimum normal force lowered to zero), the fallback's first rung.
        """
        robot, nv = self.robot, state.nv
        C_tau = np.hstack([state.M[6:], -state.Jc[:, 6:].T])
        rows, lows, ups = [C_tau], [-robot.tau_max - state.h[6:]], [robot.tau_max - state.h[6:]]
        T = self.joint_limit_horizon
        if T is not None and not relaxed:
            qa, va = state.q[7:], state.v[6:]
            C = np.zeros((robot.na, state.nx))
            C[:, 6:nv] = np.eye(robot.na)
            rows.append(C)
            lows.append(2.0 * (robot.q_lower - qa - va * T) / T**2)
            ups.append(2.0 * (robot.q_upper - qa - va * T) / T**2)
        for contact, s in zip(state.contacts, state.slices, strict=True):
            C_local, lower = contact.inequalities()
            if relaxed:
                lower = np.zeros_like(lower)  # the minimum normal force is the only non-zero bound
            C = np.zeros((C_local.shape[0], state.nx))
            C[:, s] = C_local
            rows.append(C)
            lows.append(lower)
            ups.append(contact.upper(_BIG))  # the normal-force row's bound (a ramp), else none
        return np.vstack(rows), np.concatenate(lows), np.concatenate(ups)

    def torque(self, state: FloatingState, x: np.ndarray) -> np.ndarray:
        r""":math:`\tau = M_a \ddot q + h_a - J_a^\top f` of a solution ``x`` [N·m]."""
        nv = state.nv
        return state.M[6:] @ x[:nv] + state.h[6:] - state.Jc[:, 6:].T @ x[nv:]

    def _compute_contacts(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """Solve the contact QP for a validated state and return the actuated torque [N·m]."""
        compiled = self.compiled
        if compiled is not None and compiled.prepare():
            tau_compiled = self._compute_compiled(compiled, q, v, t)
            if tau_compiled is not None:
                return tau_compiled
        return self._compute_reference(q, v, t)

    def _compute_reference(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        """:meth:`compute` by the numpy path (the reference)."""
        self._path = None
        clock = time.perf_counter_ns
        start = clock()
        state = FloatingState(self.robot, self._data, q, v, self.contacts)
        layout = tuple(c.name for c in state.contacts)
        if layout != self._layout:  # a contact switched: the problem's shape changed, no warm start fits
            self.qp.reset()
            self._layout = layout
        after_dynamics = clock()
        self.last_state = state
        reasons: list[str] = []
        x: np.ndarray | None = None
        tau: np.ndarray | None = None
        rung = Rung.QP
        for attempt in (Rung.QP, Rung.RELAXED):
            x, tau = None, None
            try:
                x_p, Z, levels, (C, lower, upper, lb, ub) = self.problem(state, t, relaxed=attempt is Rung.RELAXED)
                if attempt is Rung.QP:
                    self.sizes = {
                        "variables": state.nx, "equalities": 6 + state.nf, "inequalities": int(C.shape[0]),
                    }
                z = self.qp.solve_assembled(levels, C, lower, upper, lb, ub, False)
                x = x_p + Z @ z
            except NoSolutionFound as error:
                reasons.append(f"{attempt.value}: {error}")
                continue
            tau = self.torque(state, x)
            if not np.all(np.isfinite(tau)):
                reasons.append(f"{attempt.value}: the torque is not finite")
            elif not np.all(np.abs(tau) <= self.robot.tau_max * (1.0 + TORQUE_TOLERANCE)):
                reasons.append(f"{attempt.value}: the torque exceeds its limits")
            else:
                rung = attempt
                break
            x, tau = None, None
        solved = clock()
        if x is None or tau is None:
            rung = Rung.BRAKE
            tau = np.clip(self._last_tau - self.safe_damping * v[6:], -self.robot.tau_max, self.robot.tau_max)
            self.forces = {c.name: np.full(c.size, np.nan) for c in state.contacts}
        else:
            tau = np.clip(tau, -self.robot.tau_max, self.robot.tau_max)
            self.last_x = x
            self._last_ddq = x[: state.nv].copy()
            self.forces = {c.name: f for c, f in zip(state.contacts, state.forces(x), strict=True)}
            self._last_tau = tau
        self._end_step(rung, reasons, t, (start, after_dynamics, solved, clock()))
        return tau

    def _end_step(self, rung: Rung, reasons: list[str], t: float, clocks: tuple[int, int, int, int]) -> None:
        """Record a step's rung, its failures and its phases (``clocks``: start, after dynamics, solved, end [ns])."""
        self.status = ControlStatus(rung, t, "; ".join(reasons))
        if rung is not Rung.QP:
            self.qp_failures += 1
            self.fallbacks[rung.value] += 1
        start, after_dynamics, solved, end = clocks
        self.phase_us = {
            "dynamics": (after_dynamics - start) * 1e-3, "solve": (solved - after_dynamics) * 1e-3,
            "total": (end - start) * 1e-3,
        }

    def _compute_compiled(self, compiled: CompiledContactQP, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray | None:
        """:meth:`compute` by the compiled step; ``None`` when the kernel hands the step to the numpy path."""
        clock = time.perf_counter_ns
        start = clock()
        if compiled.layout_changed:  # a contact switched: the problem's shape changed, no warm start fits
            self.qp.reset()
        code = compiled(q, v, t)
        if code == INVALID:
            self.check(q, v, t)  # raises, naming the problem
            return None  # (the kernel's test and the checks disagree at the tolerance's edge: the numpy path)
        if code == REFERENCE:
            return None
        after_dynamics = start + int(compiled.dynamics_us * 1e3)
        reasons: list[str] = []
        x: np.ndarray | None = None
        tau: np.ndarray | None = None
        rung = Rung.QP
        path = "compiled-kkt"
        self.sizes = compiled.sizes
        for attempt in (Rung.QP, Rung.RELAXED):
            x, tau = None, None
            if attempt is Rung.RELAXED:
                code = compiled(q, v, t, relaxed=True)
            if code == CLOSED_FORM:
                if attempt is Rung.QP and compiled.torque_ok:  # finite and within the limits, the kernel checked
                    return self._closed_form_step(compiled, t, start)
                x, tau = compiled.x.copy(), compiled.tau.copy()
                path = "compiled-kkt"
                if compiled.torque_ok:
                    rung = attempt
                    break
            else:
                try:
                    z = self.qp.solve_assembled(*compiled.assembled(), True)
                except NoSolutionFound as error:
                    reasons.append(f"{attempt.value}: {error}")
                    continue
                x, tau = compiled.finish(z)
                path = "compiled-solve"
            if not np.all(np.isfinite(tau)):
                reasons.append(f"{attempt.value}: the torque is not finite")
            elif not np.all(np.abs(tau) <= self.robot.tau_max * (1.0 + TORQUE_TOLERANCE)):
                reasons.append(f"{attempt.value}: the torque exceeds its limits")
            else:
                rung = attempt
                break
            x, tau = None, None
        solved = clock()
        self._state = None
        self._state_source = compiled.state_arguments
        self._path = path
        if x is None or tau is None:
            rung = Rung.BRAKE
            tau = np.clip(self._last_tau - self.safe_damping * v[6:], -self.robot.tau_max, self.robot.tau_max)
            self.forces = {c.name: np.full(c.size, np.nan) for c in compiled.active}
        else:
            tau = np.clip(tau, -self.robot.tau_max, self.robot.tau_max)
            self.last_x = x
            self._last_ddq = x[: compiled.nv].copy()
            self._forces = None
            self._force_source = (compiled.active, compiled.slices, x)
            self._last_tau = tau
        self._end_step(rung, reasons, t, (start, after_dynamics, solved, clock()))
        return tau

    def _closed_form_step(self, compiled: CompiledContactQP, t: float, start: int) -> np.ndarray:
        """The end of a compiled step the closed form decided (the common case, kept short)."""
        solved = time.perf_counter_ns()
        x = compiled.x.copy()
        tau = compiled.tau.copy()  # finite, within the limits and clipped to them (the kernel did it)
        self._state = None
        self._state_source = compiled.state_arguments
        self._path = "compiled-kkt"
        self.last_x = x
        self._last_ddq = x[: compiled.nv]
        self._forces = None
        self._force_source = (compiled.active, compiled.slices, x)
        self._last_tau = tau
        status = self.status
        if status.rung is not Rung.QP or status.reason:  # as the arm's controller: a new status when it changes
            self.status = ControlStatus(Rung.QP, t, "")
        end = time.perf_counter_ns()
        dynamics = compiled.dynamics_us
        self.phase_us = {"dynamics": dynamics, "solve": (solved - start) * 1e-3 - dynamics, "total": (end - start) * 1e-3}
        return tau

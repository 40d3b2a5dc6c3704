r"""Whole-body control with a floating base: the contact QP's formulation, solved by the arm's hierarchical QP.

:class:`ContactFormulation` is what :class:`wbc.QPController` runs on a
stack whose robot floats (:mod:`wbc.formulation`): the controller's step and
fallback chain are the arm's, the rows, the torque and the compiled step
(:mod:`wbc.compiled_contact`) are this module's.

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
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import scalar, vector
from wbc.compiled_contact import CLOSED_FORM, INVALID, REFERENCE, CompiledContactQP, why_not_compiled
from wbc.contacts import Contact
from wbc.exceptions import NoSolutionFound, TaskDefinitionError
from wbc.floating_state import FloatingState
from wbc.formulation import Candidate, Formulation
from wbc.kernels.projection import null_projector
from wbc.objective import Residual
from wbc.solvers.hierarchy import REGULARIZATION, HierarchicalQP
from wbc.status import Rung
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from wbc.stack import Stack

__all__ = ["DYNAMICS_TOLERANCE", "JOINT_LIMIT_HORIZON", "ContactDynamics", "ContactFormulation"]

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


class ContactFormulation(Formulation):
    r"""A floating base's QP: variables :math:`(\ddot q, f)`, the contact dynamics eliminated (see the module docstring).

    :class:`wbc.QPController` builds it when its stack's robot floats; a
    newcomer builds ``wbc.QPController(stack)`` on a stack holding the
    contacts (:meth:`wbc.Stack.add_contact`), never this class.

    Args:
        stack: The tasks with their levels and weights, and the contacts
            (:meth:`wbc.Stack.add_contact`), built as ``wbc.Stack(robot)``:
            no limits, the contact QP holds the torque limits itself.
        solver: As :class:`wbc.QPController`; ``warm_start`` and ``second_opinion`` too.
        safe_damping: :math:`D` of the brake [N·m·s/rad], scalar or ``(na,)``.
        joint_limit_horizon: :math:`T` of the joint-position rows [s]: each
            actuated joint's acceleration keeps :math:`q + \dot q T + \ddot q T^2/2`
            within its range; ``None`` for no such rows.
        compiled: Run the compiled step (:mod:`wbc.compiled_contact`) when every
            task and contact has a compiled form; ``False`` for the numpy path
            alone (the reference). :attr:`compiled_reason` says why a
            controller runs the numpy path.

    Rungs: the QP; the same QP without its soft rows (the joint positions,
    the minimum normal forces lowered to zero, rung ``relaxed``); the brake,
    :math:`\tau = \mathrm{clip}(\tau_{last} - D\dot q_a)` (no J^T rung). A QP
    torque beyond its limits or not finite is refused as a failed solve.

    Attributes:
        contacts: The stack's contacts.
        dynamics: The contact dynamics' rows (:class:`ContactDynamics`).
        sizes: The last QP's size: ``variables``, ``equalities``, ``inequalities``.
    """

    rungs = (Rung.RELAXED, Rung.BRAKE)
    name = "contact-qp"

    def __init__(self, stack: Stack, solver: str, warm_start: bool, second_opinion: str | None, safe_damping: Any,
                 joint_limit_horizon: float | None, compiled: bool) -> None:
        robot = stack.robot
        if stack.limits:
            msg = "stack must have no limits (wbc.Stack(robot, limits=[])): the contact QP holds the torque limits itself"
            raise TaskDefinitionError(msg)
        self.contacts = list(stack.contacts)
        if not self.contacts:
            msg = (f"the {robot.name} floats: its stack needs at least one contact "
                   f"(stack.add_contact(wbc.PointContact(...)), or wbc.foot_contacts(robot))")
            raise TaskDefinitionError(msg)
        super().__init__(stack, HierarchicalQP(list(stack.tasks), [], solver, warm_start, second_opinion=second_opinion),
                         safe_damping, robot.na)
        self.dynamics = ContactDynamics()
        self.joint_limit_horizon = (
            None if joint_limit_horizon is None
            else scalar("joint_limit_horizon", joint_limit_horizon, minimum=0.0, strict_minimum=True)
        )
        self._data = robot.pin_model.createData()
        self._layout: tuple[str, ...] = ()
        self._forces: dict[str, np.ndarray] | None = {}
        self._force_source: tuple[tuple[Contact, ...], tuple[slice, ...], np.ndarray] | None = None
        self._state: FloatingState | None = None
        self._state_source: tuple[np.ndarray, np.ndarray] | None = None
        self._state_data: Any = None
        self._path: str | None = None
        self._code: int | None = None  # the kernel's answer this step (None: the reference path)
        self._step_state: tuple[np.ndarray, np.ndarray, float] = (np.zeros(robot.nq), np.zeros(robot.nv), 0.0)
        reason = "" if compiled else "compiled=False"
        reason = reason or why_not_compiled(robot, list(stack.tasks), self.contacts)
        self.compiled_reason = reason
        self._compiled: CompiledContactQP | None = (
            None if reason else CompiledContactQP(robot, self.qp.levels, self.contacts, self.joint_limit_horizon)
        )
        self._last_tau = np.zeros(robot.na)

    @property
    def compiled(self) -> CompiledContactQP | None:
        """The compiled step (:mod:`wbc.compiled_contact`), or ``None``."""
        return self._compiled

    @property
    def forces(self) -> dict[str, np.ndarray]:
        """The last step's force of each active contact by name (world axes; a sole's wrench about its centre)."""
        if self._forces is None and self._force_source is not None:
            contacts, slices, x = self._force_source
            self._forces = {c.name: x[s].copy() for c, s in zip(contacts, slices, strict=True)}
        return self._forces if self._forces is not None else {}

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

    def begin(self, q: np.ndarray, v: np.ndarray, t: float, checked: bool) -> tuple[np.ndarray, np.ndarray] | None:
        """The compiled kernel when it can take the step, else the numpy path's :class:`FloatingState`.

        The kernel's closed form is returned when it holds: finite, within the
        limits and clipped to them (the kernel did it). The kernel checks that the state is finite and the base quaternion
        of unit norm (one pass, no numpy call; :meth:`check` then names the
        problem); the numpy path checks an unchecked state in a few
        operations (an inf or a NaN makes the sums so).
        """
        self._path = None
        self.kernel_closed = False
        compiled = self._compiled
        if compiled is not None and math.isfinite(t) and compiled.prepare():
            if not checked:
                q, v = q.copy(), v.copy()
            if compiled.layout_changed:  # a contact switched: the problem's shape changed, no warm start fits
                self.qp.reset()
            code = compiled(q, v, t)
            if code == INVALID:
                self.check(q, v, t)  # raises, naming the problem
                # (the kernel's test and the checks disagree at the tolerance's edge: the numpy path)
            elif code != REFERENCE:
                self._code = code
                self._step_state = (q, v, t)
                self.dynamics_us = compiled.dynamics_us
                self.sizes = compiled.sizes
                self._state = None
                self._state_source = compiled.state_arguments
                if code == CLOSED_FORM and compiled.torque_ok:  # finite and within the limits, the kernel checked
                    self.kernel_closed = True
                    self._path = "compiled-kkt"
                    x = compiled.x.copy()
                    tau = compiled.tau.copy()
                    self._forces = None
                    self._force_source = (compiled.active, compiled.slices, x)
                    self._last_tau = tau
                    return tau, x
                return None
        elif not checked:
            x, y, z, w = float(q[3]), float(q[4]), float(q[5]), float(q[6])
            if (math.isfinite(float(q @ q) + float(v @ v) + t)
                    and abs(math.sqrt(x * x + y * y + z * z + w * w) - 1.0) < 1e-6):
                q, v = q.copy(), v.copy()
            else:
                q, v, t = self.check(q, v, t)
        self._code = None
        clock = time.perf_counter_ns
        start = clock()
        state = FloatingState(self.robot, self._data, q, v, self.contacts)
        layout = tuple(c.name for c in state.contacts)
        if layout != self._layout:  # a contact switched: the problem's shape changed, no warm start fits
            self.qp.reset()
            self._layout = layout
        self.dynamics_us = (clock() - start) * 1e-3
        self._step_state = (q, v, t)
        self._state = state
        self._state_source = None
        return None

    def solve(self, rung: Rung, t: float) -> Candidate:
        """The QP (``relaxed``: without its soft rows) by the kernel's assembly or the numpy path's."""
        compiled = self._compiled
        if self._code is not None and compiled is not None:
            code = self._code
            if rung is Rung.RELAXED:
                q, v, _ = self._step_state
                code = compiled(q, v, t, relaxed=True)
            if code == CLOSED_FORM:
                self._path = "compiled-kkt"
                self.kernel_closed = rung is Rung.QP
                return compiled.x.copy(), compiled.tau.copy(), (), ()
            z = self.qp.solve_assembled(*compiled.assembled(), True)
            x, tau = compiled.finish(z)
            self._path = "compiled-solve"
            return x, tau, (), ()
        state = self._state
        x_p, Z, levels, (C, lower, upper, lb, ub) = self.problem(state, t, relaxed=rung is Rung.RELAXED)  # type: ignore[arg-type]
        if rung is Rung.QP:
            self.sizes = {"variables": state.nx, "equalities": 6 + state.nf, "inequalities": int(C.shape[0])}  # type: ignore[union-attr]
        z = self.qp.solve_assembled(levels, C, lower, upper, lb, ub, False)
        x = x_p + Z @ z
        return x, self.torque(state, x), (), ()  # type: ignore[arg-type]

    def accept(self, rung: Rung, raw: np.ndarray) -> tuple[np.ndarray, str]:
        """The torque clipped to its limits; refused when not finite or beyond them (past the solver's tolerance)."""
        tau_max = self.robot.tau_max
        if not np.all(np.isfinite(raw)):
            return raw, "the torque is not finite"
        if not np.all(np.abs(raw) <= tau_max * (1.0 + TORQUE_TOLERANCE)):
            return raw, "the torque exceeds its limits"
        return np.clip(raw, -tau_max, tau_max), ""

    def brake(self) -> np.ndarray:
        r""":math:`\mathrm{clip}(\tau_{last} - D\dot q_a)`: the last QP torque with joint damping."""
        v = self._step_state[1]
        return self.clip(self._last_tau - self.safe_damping * v[6:])

    def commit(self, rung: Rung, x: np.ndarray | None, tau: np.ndarray) -> None:
        """Keep the solution, the contact forces and the torque the brake starts from.

        After the brake no QP gave forces: they are :meth:`held_forces` of the brake's torque.
        """
        compiled = self._compiled if self._code is not None else None
        if rung is Rung.BRAKE or x is None:
            self._forces = self.held_forces(tau)
            self._force_source = None
            return
        if compiled is not None:
            self._forces = None
            self._force_source = (compiled.active, compiled.slices, x)
        else:
            state = self._state
            self._forces = {c.name: f for c, f in zip(state.contacts, state.forces(x), strict=True)}  # type: ignore[union-attr]
            self._force_source = None
        self._last_tau = tau

    def held_forces(self, tau: np.ndarray) -> dict[str, np.ndarray]:
        r"""The forces the active contacts would exert if they held under ``tau``: the rigid-contact dynamics.

        :math:`M\ddot q + h = S^\top\tau + J_c^\top f` with the contacts' motion constraints
        :math:`J_c\ddot q = r`, solved for :math:`(\ddot q, f)` in the least-squares sense (a
        redundant contact set has many; the least-norm one). They need not lie in the friction
        cones (no QP could find forces that do): a figure of what the step asked, never NaN.
        """
        state = self.last_state
        if state is None or not state.contacts:
            return {}
        nv, nf = state.nv, state.nf
        K = np.zeros((nv + nf, nv + nf))
        K[:nv, :nv], K[:nv, nv:], K[nv:, :nv] = state.M, -state.Jc.T, state.Jc
        rhs = np.concatenate([-state.h, state.contact_rhs])
        rhs[6:nv] += tau
        solution = np.linalg.lstsq(K, rhs, rcond=None)[0]
        return {c.name: solution[part].copy() for c, part in zip(state.contacts, state.slices, strict=True)}

    def clip(self, tau: np.ndarray) -> np.ndarray:
        """Clip ``tau`` to the actuated joints' torque limits [N·m]."""
        tau_max = self.robot.tau_max
        return np.clip(tau, -tau_max, tau_max)

    def qp_path(self, info: Any) -> str:
        """``compiled-kkt`` (the kernel's closed form), ``compiled-equality-first`` / ``compiled-levels`` (the
        solver on the kernel's assembly), else the numpy path's ``kkt``, ``equality-first`` or ``levels``.
        """
        if self._path is None:
            return self.hierarchy_path(info)
        if self._path == "compiled-kkt":
            return self._path
        return "compiled-equality-first" if info.equality_first else "compiled-levels"

    def reset(self) -> None:
        """Forget the warm starts, the anchors and the last torque."""
        super().reset()
        for contact in self.contacts:
            contact.anchor = None
        self._last_tau = np.zeros(self.robot.na)

    def start(self, q: np.ndarray, v: np.ndarray) -> None:
        """Begin a run: the contacts anchor where they are at the first step."""
        for contact in self.contacts:
            contact.anchor = None

    def problem(self, state: FloatingState, t: float, relaxed: bool = False) -> tuple[
            np.ndarray, np.ndarray, list[tuple[np.ndarray, ...]], tuple[np.ndarray, ...]]:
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


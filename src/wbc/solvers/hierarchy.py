r"""The per-step hierarchical QP over the joint accelerations: :class:`HierarchicalQP`.

Variables: :math:`x = \ddot q \in \mathbb{R}^{n_v}`; the torque is eliminated,
:math:`\tau = M\ddot q + h`, so the rigid-body dynamics hold by construction
and torque limits become rows :math:`-\tau_{max} - h \le M\ddot q \le \tau_{max} - h`.

Priorities are solved lexicographically. Level :math:`k` solves

.. math::

    \min_x \; \sum_{i \in k} \tfrac{w_i}{2} \|A_i x - b_i\|^2_{W_i} + \tfrac{\epsilon}{2} \|P_k x\|^2
    \quad \text{s.t.} \quad E_{<k}\, x = E_{<k}\, x^*_{<k}, \quad l \le C x \le u, \quad lb \le x \le ub

where :math:`E_{<k}` stacks the task matrices of the levels above and
:math:`x^*_{<k}` their solutions: each level keeps the task-space optimum of
those above (a least-squares objective's minimisers share :math:`A x`), so a
lower level acts only in their null space. :math:`P_k` projects onto the null
space of the level's own task rows: the regulariser makes every level strictly
convex without biasing its tasks, so with no active constraint every task is
met exactly as its closed-form law would. The solver sees a lower level on
that null space, :math:`x = x^*_{k-1} + N z` with :math:`E_{<k} N = 0`
(:func:`~wbc.solvers.null_space.null_space_level`): the equalities then hold by construction.
"""

from __future__ import annotations

import logging
import time
from typing import TYPE_CHECKING

import numpy as np

from wbc.exceptions import NoSolutionFound, SolverNotAvailable, TaskDefinitionError
from wbc.kernels.hierarchy import (
    RANK_RCOND,
    closed_form_hierarchy,
    levels_needing_objectives,
    surely_independent_rows,
)
from wbc.kernels.projection import null_projector
from wbc.kernels.qp import limits_contradict, tighten_bounds
from wbc.solvers.level import BIG, LevelQP, SolveInfo
from wbc.solvers.null_space import null_space_level, optimal_at_start
from wbc.solvers.registry import NATIVE_DAQP, NATIVE_PROXSUITE, bridged_solvers, check_solver, create_backend

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence
    from typing import NoReturn

    from wbc.limits import Limit
    from wbc.objective import Residual
    from wbc.solvers.registry import Backend
    from wbc.state import RobotState
    from wbc.tasks import Task

logger = logging.getLogger(__name__)

#: Relative size of the null-space regulariser.
REGULARIZATION = 1e-6

#: Steps to skip the equality-first attempt after it failed (a binding limit
#: usually binds for a while).
EQUALITY_FIRST_BACKOFF = 20

#: Solver asked again when a level fails (dual active-set: exact on small dense QPs).
SECOND_OPINION = "daqp"


#: Largest constraint violation accepted from a solver.
FEASIBILITY_TOLERANCE = 1e-6

#: Singular values below this share of the largest count as zero in a level's null space.
NULL_SPACE_RCOND = 1e-10


class HierarchicalQP:
    """Assemble and solve the prioritised QP of one control step.

    Args:
        tasks: The task stack; ``task.priority`` groups them in levels.
        limits: Hard constraints applied at every level.
        solver: ``"proxsuite"`` (native, warm-started), ``"daqp-native"``
            (DAQP called directly) or a qpsolvers name.
        warm_start: Warm-start qpsolvers back-ends from the previous step
            (the native path always does).
        eps_abs: Absolute tolerance of the proxsuite solvers.
        equality_first: Try the one-QP shortcut (higher levels as equalities)
            before the level-by-level solve; the answer is the same.
        second_opinion: qpsolvers back-end that re-solves a level the chosen
            solver failed on (``None`` to report the failure as it is, as the
            benchmarks do).
        closed_form_first: In the equality-first QP, take the minimiser of its
            equality-constrained KKT system when it meets every inequality (it
            is then the QP's optimum) before calling the solver; the
            attribute of the same name switches it.

    Raises:
        SolverNotAvailable: Unknown solver.
        TaskDefinitionError: Empty task stack.
    """

    def __init__(
        self,
        tasks: Sequence[Task],
        limits: Sequence[Limit] = (),
        solver: str = NATIVE_PROXSUITE,
        warm_start: bool = True,
        eps_abs: float = 1e-9,
        equality_first: bool = True,
        second_opinion: str | None = SECOND_OPINION,
        closed_form_first: bool = True,
    ) -> None:
        if not tasks:
            msg = "tasks must contain at least one task, got an empty stack"
            raise TaskDefinitionError(msg)
        self.tasks = list(tasks)
        self.limits = list(limits)
        self.solver = check_solver(solver)
        self.warm_start = warm_start
        self.equality_first = equality_first
        self.closed_form_first = bool(closed_form_first)
        self._backoff = 0
        bridged = bridged_solvers()  # qpsolvers' back-ends, sorted
        if second_opinion is not None and second_opinion not in bridged:
            raise SolverNotAvailable(str(second_opinion), bridged)
        self._second_opinion = (
            create_backend(second_opinion, eps_abs, False)
            if second_opinion in bridged and solver not in (second_opinion, NATIVE_DAQP)
            else None
        )
        priorities = sorted({task.priority for task in self.tasks})
        self.levels = [[t for t in self.tasks if t.priority == p] for p in priorities]
        self.backend: Backend = create_backend(solver, eps_abs, warm_start)
        self.info = SolveInfo()
        self.last_problems: list[LevelQP] = []
        self._sized_for = -1

    def _size(self, n: int) -> None:
        """Allocate the per-step templates for ``n`` joint velocities (once)."""
        self._lb_init = np.full(n, -BIG)
        self._ub_init = np.full(n, BIG)
        self._no_rows = np.zeros((0, n))
        self._no_bounds = np.zeros(0)
        self._sized_for = n

    def reset(self) -> None:
        """Drop warm-start data."""
        self.backend.reset()
        self._backoff = 0

    def inequalities(self, state: RobotState, dt: float) -> tuple[np.ndarray, ...]:
        r"""Stack every limit into ``(C, lower, upper, lb, ub)``.

        The bounds start at :math:`\pm 10^{10}` (solvers want finite ones)
        and are tightened in place by each limit's (a NaN bound stays NaN, and
        the solve reports the limits as contradictory). The reference is
        :meth:`reference_inequalities`.
        """
        if state.v.shape[0] != self._sized_for:
            self._size(state.v.shape[0])
        rows, lows, ups = [], [], []
        lb, ub = self._lb_init.copy(), self._ub_init.copy()
        for limit in self.limits:
            ineq = limit.compute_qp_inequalities(state, dt)
            if ineq.C is not None:
                rows.append(ineq.C)
                lows.append(ineq.lower)
                ups.append(ineq.upper)
            if ineq.lb is not None or ineq.ub is not None:
                tighten_bounds(lb, ub, lb if ineq.lb is None else ineq.lb, ub if ineq.ub is None else ineq.ub)
        if len(rows) == 1:
            return rows[0], lows[0], ups[0], lb, ub
        if rows:
            return np.vstack(rows), np.concatenate(lows), np.concatenate(ups), lb, ub
        return self._no_rows, self._no_bounds, self._no_bounds, lb, ub

    def reference_inequalities(self, state: RobotState, dt: float) -> tuple[np.ndarray, ...]:
        """:meth:`inequalities` computed with numpy (the reference of the compiled path)."""
        n = state.v.shape[0]
        rows, lows, ups = [], [], []
        lb = ub = None
        for limit in self.limits:
            ineq = limit.compute_qp_inequalities(state, dt)
            if ineq.C is not None:
                rows.append(ineq.C)
                lows.append(ineq.lower)
                ups.append(ineq.upper)
            if ineq.lb is not None:
                lb = ineq.lb if lb is None else np.maximum(lb, ineq.lb)
            if ineq.ub is not None:
                ub = ineq.ub if ub is None else np.minimum(ub, ineq.ub)
        lb = np.full(n, -BIG) if lb is None else np.maximum(lb, -BIG)
        ub = np.full(n, BIG) if ub is None else np.minimum(ub, BIG)
        if rows:
            return np.vstack(rows), np.concatenate(lows), np.concatenate(ups), lb, ub
        return np.zeros((0, n)), np.zeros(0), np.zeros(0), lb, ub

    def solve(self, state: RobotState, t: float, dt: float) -> np.ndarray:
        """Return the joint accelerations of the prioritised solution [rad/s²].

        With several levels, one QP is tried first in which every level but
        the last is imposed as equalities (its tasks met exactly): when that
        QP is feasible its solution *is* the lexicographic one, since no level
        can do better than a zero residual. When it is not (a limit binds, or
        tasks of a level conflict) the levels are solved one after the other.

        Raises:
            NoSolutionFound: The first level's QP failed or returned an infeasible point.
        """
        C, lower, upper, lb, ub = self.inequalities(state, dt)
        self.info = SolveInfo()
        self.last_problems = []
        if limits_contradict(lb, ub, lower, upper):
            self.contradiction(lb, ub)
        residuals = [[task.compute_residual(state, t) for task in level] for level in self.levels]
        level_rows = [
            (level[0].A, level[0].b) if len(level) == 1
            else (np.vstack([r.A for r in level]), np.concatenate([r.b for r in level]))
            for level in residuals
        ]

        def objective(k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            return self._level_objective(self.levels[k], residuals[k])

        return self._solve_levels(objective, level_rows, C, lower, upper, lb, ub, None)

    def solve_assembled(
        self, levels: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]], C: np.ndarray,
        lower: np.ndarray, upper: np.ndarray, lb: np.ndarray, ub: np.ndarray, closed_form_tried: bool,
    ) -> np.ndarray:
        """:meth:`solve` on a QP assembled elsewhere (the compiled step, :mod:`wbc.compiled_stack`).

        Args:
            levels: Per level ``(H, c, A, b)``: its objective (with the
                regulariser) and its tasks' rows, as :meth:`solve` makes them.
            C: Inequality rows; ``lower``, ``upper`` their bounds; ``lb``, ``ub`` the bounds on x.
            closed_form_tried: The caller already took the equality-first KKT
                point and found a limit active (do not try it again).

        The arrays are copied (the caller's workspace is overwritten next step).

        Raises:
            NoSolutionFound: As :meth:`solve`.
        """
        self.info = SolveInfo()
        self.last_problems = []
        copies = [tuple(np.array(a) for a in level) for level in levels]
        C, lower, upper, lb, ub = (np.array(a) for a in (C, lower, upper, lb, ub))

        def objective(k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
            return copies[k][:3]  # type: ignore[return-value]

        level_rows = [(level[2], level[3]) for level in copies]
        return self._solve_levels(
            objective, level_rows, C, lower, upper, lb, ub, False if closed_form_tried else None
        )

    def contradiction(self, lb: np.ndarray, ub: np.ndarray) -> NoReturn:
        """Report limits that no point satisfies, naming the crossed joints, without asking a solver.

        (Some solvers iterate to their budget before they give up.)

        Raises:
            NoSolutionFound: Always.
        """
        crossed = np.flatnonzero(~(lb <= ub))
        where = ", ".join(f"joint {i}: {lb[i]:.4g} > {ub[i]:.4g} rad/s²" for i in crossed) or "torque rows"
        self.info.success = False
        self.info.message = f"the limits contradict each other before any task ({where})"
        raise NoSolutionFound(self.info.message)

    @property
    def tries_closed_form(self) -> bool:
        """Whether a solve starts with the hierarchy's closed form (:mod:`wbc.kernels.hierarchy`)."""
        return self.equality_first and self.closed_form_first

    def _solve_levels(self, objective: Callable[[int], tuple[np.ndarray, np.ndarray, np.ndarray]],
                      level_rows: list[tuple[np.ndarray, np.ndarray]], C: np.ndarray, lower: np.ndarray,
                      upper: np.ndarray, lb: np.ndarray, ub: np.ndarray, closed_form: bool | None) -> np.ndarray:
        """The closed form, then equality-first (unless backing off), then level by level.

        ``closed_form=False``: the caller already found the closed form's point
        outside a limit.
        """
        if self.equality_first and self.closed_form_first and closed_form is None:
            x = self._closed_form(objective, level_rows, C, lower, upper, lb, ub)
            if x is not None:
                return x
        if len(self.levels) > 1 and self.equality_first:
            if self._backoff > 0:
                self._backoff -= 1
            else:
                E = np.vstack([A for A, _ in level_rows[:-1]])
                d = np.concatenate([b for _, b in level_rows[:-1]])
                asks = np.any(E != 0.0, axis=1)  # a zero row (the compiled contact step's fixed rows) asks nothing
                if not asks.all():
                    E, d = E[asks], d[asks]
                x = self._solve_equality_first(objective, E, d, C, lower, upper, lb, ub)
                if x is not None:
                    return x
                self._backoff = EQUALITY_FIRST_BACKOFF
        return self._solve_lexicographic(objective, C, lower, upper, lb, ub)

    def _closed_form(self, objective: Callable[[int], tuple[np.ndarray, np.ndarray, np.ndarray]],
                     level_rows: list[tuple[np.ndarray, np.ndarray]], C: np.ndarray, lower: np.ndarray,
                     upper: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray | None:
        """The hierarchy's closed form (:func:`wbc.kernels.hierarchy.closed_form_hierarchy`) if no limit is active."""
        start = time.perf_counter_ns()
        A = np.vstack([A for A, _ in level_rows])
        b = np.concatenate([b for _, b in level_rows])
        ends = np.cumsum([r.shape[0] for r, _ in level_rows])
        rows = np.stack([ends - [r.shape[0] for r, _ in level_rows], ends], axis=1).astype(np.int64)
        n, n_levels = A.shape[1], len(level_rows)
        H, c = np.zeros((n_levels, n, n)), np.zeros((n_levels, n))
        for k in np.flatnonzero(levels_needing_objectives(A, rows, RANK_RCOND)):
            H[k], c[k], _ = objective(int(k))
        x, ok = closed_form_hierarchy(H, c, A, b, rows, C, lower, upper, lb, ub, RANK_RCOND)
        info = self.info
        info.solve_us.append((time.perf_counter_ns() - start) * 1e-3)
        if not ok:
            return None
        info.iterations.append(0)
        E = A[: rows[-1, 0]]
        self.last_problems.append(LevelQP(H[-1], c[-1], E, E @ x, C, lower, upper, lb, ub))
        info.equality_first = info.closed_form = True
        info.levels = n_levels
        return x

    def _level_objective(self, level: list[Task], residuals: list[Residual]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Return ``(H, c, A)`` of a level: weighted sum plus null-space regulariser."""
        if len(level) == 1:
            residual = residuals[0]
            if residual.unweighted is not None and level[0].weight == 1.0:
                H, c = residual.unweighted
            else:
                objective = residual.objective(level[0].weight)
                H, c = objective.H, objective.c
            A = residual.A
            full_rank = residual.full_rank
        else:
            parts = [r.objective(task.weight) for task, r in zip(level, residuals)]
            H = sum(p.H for p in parts[1:]) + parts[0].H
            c = sum(p.c for p in parts[1:]) + parts[0].c
            A = np.vstack([r.A for r in residuals])
            full_rank = any(r.full_rank for r in residuals)
        if not full_rank:
            n = H.shape[0]
            scale = max(float(np.trace(H)) / n, 1e-12)
            H = H + REGULARIZATION * scale * null_projector(A, NULL_SPACE_RCOND)
            H = 0.5 * (H + H.T)
        return H, c, A

    def _check(self, qp: LevelQP, x: np.ndarray | None, label: str) -> str:
        """Return why ``x`` is not a usable solution of ``qp`` ('' if it is)."""
        if x is None:
            return f"{label}: solver {self.solver} found no solution"
        violation = qp.violation(x)
        if not violation <= FEASIBILITY_TOLERANCE * (1.0 + float(np.abs(x).max())):  # NaN fails too
            if not np.all(np.isfinite(x)):
                return f"{label}: solver {self.solver} returned a non-finite solution"
            return f"{label}: solver {self.solver} returned a point violating the constraints by {violation:.3g}"
        return ""

    def _timed_solve(
        self, key: int, qp: LevelQP, info: SolveInfo, x0: np.ndarray | None = None
    ) -> np.ndarray | None:
        start = time.perf_counter_ns()
        x, iterations = self.backend.solve(key, qp, x0)
        info.solve_us.append((time.perf_counter_ns() - start) * 1e-3)
        info.iterations.append(iterations)
        return x

    def _solve_equality_first(self, objective: Callable[[int], tuple[np.ndarray, np.ndarray, np.ndarray]],
                              E: np.ndarray, d: np.ndarray, C: np.ndarray, lower: np.ndarray,
                              upper: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> np.ndarray | None:
        if E.shape[0] >= E.shape[1]:
            return None
        H, c, _ = objective(len(self.levels) - 1)
        qp = LevelQP(H, c, E, d, C, lower, upper, lb, ub)
        info = self.info
        x = self._timed_solve(_EQUALITY_FIRST, qp, info)
        if self._check(qp, x, "equality-first") != "":
            info.equality_first = False
            return None
        self.last_problems.append(qp)
        info.equality_first = True
        info.levels = len(self.levels)
        return x

    @staticmethod
    def _start_if_optimal(qp: LevelQP, info: SolveInfo) -> np.ndarray | None:
        """``z = 0`` when it is the null-space level's optimum (:func:`~wbc.solvers.null_space.optimal_at_start`), with no solver call; else ``None``.

        The levels above then leave this level no feasible descent: the most
        common lower level when a limit binds.
        """
        start = time.perf_counter_ns()
        if not optimal_at_start(qp):
            return None
        info.solve_us.append((time.perf_counter_ns() - start) * 1e-3)
        info.iterations.append(0)
        info.optimal_at_start += 1
        return np.zeros(qp.c.shape[0])

    def _solve_lexicographic(self, objective: Callable[[int], tuple[np.ndarray, np.ndarray, np.ndarray]],
                             C: np.ndarray, lower: np.ndarray, upper: np.ndarray, lb: np.ndarray,
                             ub: np.ndarray) -> np.ndarray:
        """Level 0 on x, then each level below on the null space of the rows above (:func:`~wbc.solvers.null_space.null_space_level`)."""
        n = C.shape[1] if C.shape[0] else lb.shape[0]
        E, d = np.zeros((0, n)), np.zeros(0)
        x: np.ndarray | None = None
        info = self.info
        for k, level in enumerate(self.levels):
            H, c, A = objective(k)
            if x is None:
                qp = LevelQP(H, c, E, d, C, lower, upper, lb, ub)
                N = None
            else:
                if E.shape[0] >= n:
                    break  # no freedom left for the lower levels
                qp, N = null_space_level(H, c, E, x, C, lower, upper, lb, ub)
            # The level's QP on x (below level 0: the levels above as exact equalities), as the solver sees it
            # when N is None, else the problem its null-space form parametrises.
            self.last_problems.append(qp if N is None else LevelQP(H, c, E, E @ x, C, lower, upper, lb, ub))
            z = None if N is None else self._start_if_optimal(qp, info)
            if z is None:
                z = self._timed_solve(k, qp, info, None if N is None else np.zeros(N.shape[1]))
            problem = self._check(qp, z, "")
            if problem:
                names = ", ".join(type(task).__name__ for task in level)
                problem = self._check(qp, z, f"level {k} ({names})")
            if problem and self._second_opinion is not None:
                # Proximal and ADMM solvers can misjudge the thin feasible sets that
                # binding limits leave; a dual active-set solver settles it exactly.
                info.second_opinions += 1
                start = time.perf_counter_ns()
                z, _ = self._second_opinion.solve(k, qp, None)
                info.solve_us.append((time.perf_counter_ns() - start) * 1e-3)
                if not self._check(qp, z, ""):
                    problem = ""
            if problem:
                if x is None:
                    info.success = False
                    info.message = problem
                    raise NoSolutionFound(problem, problem=qp, solution=z)
                # The levels above already gave a point that meets every limit and
                # keeps their optima: keep it, so this level just does not improve.
                info.kept_levels.append(k)
                info.message = problem
                logger.debug("%s; keeping the solution of the levels above", problem)
                break
            x = z if N is None else x + N @ z
            info.levels = k + 1
            if k + 1 < len(self.levels):
                E, d = stack_equalities(E, d, A, A @ x)
                if E.shape[0] >= n:
                    break  # no freedom left for the lower levels
        return x  # type: ignore[return-value]  # the first level always runs


_EQUALITY_FIRST = -1


def surely_independent(E: np.ndarray) -> bool:
    r"""Whether ``E``'s rows are surely independent at the cut-off below (:math:`s_{min} > 10^{-9}\max(s_{max}, 1)`).

    A Cholesky bound on :math:`EE^T` proves it without an SVD in the common
    case (:func:`wbc.kernels.hierarchy.surely_independent_rows`); when the
    bound proves nothing, the singular values decide.
    """
    if surely_independent_rows(E, 1e-9):
        return True
    s = np.linalg.svd(E, compute_uv=False)
    return bool(s[-1] > 1e-9 * max(s[0], 1.0))


def stack_equalities(E: np.ndarray, d: np.ndarray, A: np.ndarray, Ax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Append ``A x = Ax`` to ``E x = d``: as they are when surely independent, else an orthonormal basis of them."""
    E2 = np.concatenate((E, A))
    d2 = np.concatenate((d, Ax))
    if E2.shape[0] <= E2.shape[1] and surely_independent(E2):
        return E2, d2
    U, s, Vt = np.linalg.svd(E2, full_matrices=False)
    rank = int(np.sum(s > 1e-9 * max(s[0], 1.0)))
    return Vt[:rank], (U[:, :rank].T @ d2) / s[:rank]

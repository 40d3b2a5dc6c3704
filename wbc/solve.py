r"""The per-step hierarchical QP over the joint accelerations.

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
(:func:`null_space_level`): the equalities then hold by construction.
"""

from __future__ import annotations

import contextlib
import logging
import math
import time
import warnings
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np
import qpsolvers
from proxsuite import proxqp
from scipy.sparse import csc_matrix

from wbc._io import silence_native_stdout
from wbc.exceptions import NoSolutionFound, SolverNotAvailable, TaskDefinitionError
from wbc.kernels import cached_on_disk
from wbc.kernels.hierarchy import (
    RANK_RCOND,
    closed_form_hierarchy,
    levels_needing_objectives,
    surely_independent_rows,
)
from wbc.kernels.levels import null_space_level as null_space_level_kernel
from wbc.kernels.levels import start_is_optimal
from wbc.kernels.projection import null_projector
from wbc.kernels.qp import limits_contradict, pack_daqp, tighten_bounds, violation

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence
    from typing import NoReturn

    from wbc.limits import Limit
    from wbc.objective import Residual
    from wbc.state import RobotState
    from wbc.tasks import Task

logger = logging.getLogger(__name__)

#: Name of the native proxsuite backend (one problem per level, updated in
#: place and warm-started from the previous step).
NATIVE_PROXSUITE = "proxsuite"

#: Name of the native DAQP backend (called directly, without qpsolvers).
NATIVE_DAQP = "daqp-native"

#: Relative size of the null-space regulariser.
REGULARIZATION = 1e-6

#: Iteration budget of a level's native proxsuite solve (outer and inner). A solve that runs out of it
#: goes to the second opinion. 200 iterations cost about 2.9 ms on a 7-joint level, and the solves
#: that took more than 60 (1.4 % of the osc-2task stack's, 0.2 % of osc-3level's, replaying the lab's
#: states) mostly ran out at 200 anyway: at 60 the CPU p99 of the proxsuite bench rows osc-2task,
#: osc-3level and osc-limits fell from 4.0, 1.9 and 3.4 ms to 1.4, 1.6 and 1.8 ms, same failures.
PROXSUITE_MAX_ITER = 60

#: Iteration budget of the one-QP equality-first attempt.
EQUALITY_FIRST_MAX_ITER = 30

#: proxsuite's threshold for a certificate of primal infeasibility on the levels below the first (its
#: default, 1e-4, on the first level and the equality-first attempt). Those levels are feasible by
#: construction (z = 0), yet at a degenerate vertex, with the objective nearly flat along a direction,
#: a certificate within 1e-4 appears after a dozen iterations: a level of `osc-3level` that DAQP started
#: from z = 0 and quadprog solve (tests/test_null_space_levels.py) is solved in 18 iterations at 1e-8.
PROXSUITE_LOWER_LEVEL_PRIMAL_INF = 1e-10

#: Steps to skip the equality-first attempt after it failed (a binding limit
#: usually binds for a while).
EQUALITY_FIRST_BACKOFF = 20

#: Solver asked again when a level fails (dual active-set: exact on small dense QPs).
SECOND_OPINION = "daqp"


#: Largest constraint violation accepted from a solver.
FEASIBILITY_TOLERANCE = 1e-6


def available_solvers() -> list[str]:
    """Return the solver names :class:`HierarchicalQP` accepts."""
    return [NATIVE_PROXSUITE, NATIVE_DAQP, *sorted(qpsolvers.available_solvers)]


def check_solver(name: str) -> str:
    """Return ``name`` if it is an available solver.

    Raises:
        SolverNotAvailable: Unknown or not installed; the message lists the available ones.
    """
    if not isinstance(name, str) or name not in available_solvers():
        raise SolverNotAvailable(name if isinstance(name, str) else repr(name)[:80], available_solvers())
    return name


@dataclass
class LevelQP:
    r"""One level's QP, :math:`\min \tfrac12 x^THx + c^Tx` s.t. :math:`Ex = d`, :math:`l \le Cx \le u`, bounds.

    Attributes:
        H: Shape ``(n, n)``.
        c: Shape ``(n,)``.
        E: Equality rows, shape ``(m_eq, n)`` (may have 0 rows).
        d: Shape ``(m_eq,)``.
        C: Inequality rows, shape ``(m_in, n)`` (may have 0 rows).
        lower: Shape ``(m_in,)``.
        upper: Shape ``(m_in,)``.
        lb: Shape ``(n,)``.
        ub: Shape ``(n,)``.
    """

    H: np.ndarray
    c: np.ndarray
    E: np.ndarray
    d: np.ndarray
    C: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    lb: np.ndarray
    ub: np.ndarray

    def problem(self, sparse: bool = False) -> qpsolvers.Problem:
        """Return the same QP as a :class:`qpsolvers.Problem` (``G x <= h`` form); with ``sparse``, ``P, G, A`` as CSC."""
        G = np.vstack([self.C, -self.C]) if self.C.shape[0] else None
        h = np.concatenate([self.upper, -self.lower]) if self.C.shape[0] else None
        A = self.E if self.E.shape[0] else None
        b = self.d if self.E.shape[0] else None
        # Some back-ends (daqp) write into their inputs: hand them copies.
        P, A = np.array(self.H), None if A is None else np.array(A)
        if sparse:  # the back-ends that want CSC matrices (qpsolvers converts and warns otherwise)
            P, G, A = csc_matrix(P), None if G is None else csc_matrix(G), None if A is None else csc_matrix(A)
        return qpsolvers.Problem(
            P, np.array(self.c), G, h, A, None if b is None else np.array(b), np.array(self.lb), np.array(self.ub),
        )

    def daqp_arrays(self) -> tuple[np.ndarray, ...]:
        """Return DAQP's ``(H, f, A, bupper, blower, sense)`` built with numpy.

        The reference of the compiled :func:`wbc.kernels.qp.pack_daqp`: bounds
        first, then the equality rows (sense 5), then the inequality rows.
        """
        n, m_eq, m_in = self.H.shape[0], self.E.shape[0], self.C.shape[0]
        sense = np.zeros(n + m_eq + m_in, dtype=np.intc)
        sense[n : n + m_eq] = 5
        return (
            np.array(self.H), np.array(self.c), np.vstack([self.E, self.C]),
            np.concatenate([self.ub, self.d, self.upper]), np.concatenate([self.lb, self.d, self.lower]), sense,
        )

    def violation(self, x: np.ndarray) -> float:
        """Largest constraint violation of ``x`` (0 when feasible, NaN if ``x`` is not finite)."""
        return float(violation(x, self.E, self.d, self.C, self.lower, self.upper, self.lb, self.ub))

    def reference_violation(self, x: np.ndarray) -> float:
        """:meth:`violation` computed with numpy (the reference of the compiled kernel)."""
        parts = [self.lb - x, x - self.ub]
        if self.E.shape[0]:
            r = self.E @ x - self.d
            parts += [r, -r]
        if self.C.shape[0]:
            Cx = self.C @ x
            parts += [self.lower - Cx, Cx - self.upper]
        return max(0.0, float(np.concatenate(parts).max()))


@dataclass
class SolveInfo:
    """What the last hierarchical solve did.

    Attributes:
        success: Whether every level solved.
        levels: Number of levels solved.
        iterations: Solver iterations per level.
        solve_us: Solver time per level [µs].
        message: Why the solve failed, when it did.
        kept_levels: Levels whose QP failed and whose higher-level solution was
            kept (still within every limit); their tasks were not served.
        equality_first: Whether the one-QP shortcut gave the solution.
        closed_form: Whether that QP's solution came from its KKT system
            (:mod:`wbc.kernels.hierarchy`) with no inequality active, no
            solver call needed.
        second_opinions: Levels re-solved with :data:`SECOND_OPINION` after the
            chosen solver failed on them.
        optimal_at_start: Levels below the first whose optimum was the point of
            the levels above, proven by their KKT conditions
            (:func:`optimal_at_start`): no solver call.
    """

    success: bool = True
    kept_levels: list[int] = field(default_factory=list)
    equality_first: bool = False
    closed_form: bool = False
    second_opinions: int = 0
    optimal_at_start: int = 0
    levels: int = 0
    iterations: list[int] = field(default_factory=list)
    solve_us: list[float] = field(default_factory=list)
    message: str = ""


class _NativeProxsuite:
    """proxsuite's dense proxqp, one problem per level, updated in place and warm-started."""

    def __init__(self, eps_abs: float) -> None:
        self.eps_abs = eps_abs
        self._qps: dict[int, tuple[tuple[int, int, int], proxqp.dense.QP]] = {}

    def _create(self, level: int, qp: LevelQP, dims: tuple[int, int, int]) -> proxqp.dense.QP:
        solver = proxqp.dense.QP(dims[0], dims[1], dims[2], True)
        solver.settings.eps_abs = self.eps_abs
        solver.settings.eps_rel = 0.0
        solver.settings.verbose = False
        # A feasible warm-started step converges in a handful of iterations. The
        # budget bounds the time of a step the solver cannot settle (an
        # infeasible or badly conditioned one: it ran for seconds at proxsuite's
        # defaults); the second-opinion solver takes over from there. The
        # equality-first attempt, infeasible whenever a limit binds the top
        # level, gets a smaller budget still.
        budget = PROXSUITE_MAX_ITER if level >= 0 else EQUALITY_FIRST_MAX_ITER
        solver.settings.max_iter = budget
        solver.settings.max_iter_in = budget
        if level > 0:
            solver.settings.eps_primal_inf = PROXSUITE_LOWER_LEVEL_PRIMAL_INF
        self._qps[level] = (dims, solver)
        return solver

    def solve(self, level: int, qp: LevelQP, x0: np.ndarray | None) -> tuple[np.ndarray | None, int]:
        n, m_eq, m_in = qp.H.shape[0], qp.E.shape[0], qp.C.shape[0]
        dims = (n, m_eq, m_in)
        E, d = (qp.E, qp.d) if m_eq else (None, None)
        C, lower, upper = (qp.C, qp.lower, qp.upper) if m_in else (None, None, None)
        entry = self._qps.get(level)
        warm = entry is not None and entry[0] == dims  # a lower level's null space may change size
        if warm:
            solver = entry[1]  # type: ignore[index]
            # The preconditioner computed at init suits the nearby problems of later
            # steps; recomputing it costs five times the solve.
            solver.update(
                H=qp.H, g=qp.c, A=E, b=d, C=C, l=lower, u=upper, l_box=qp.lb, u_box=qp.ub,
                update_preconditioner=False,
            )
            solver.solve()
            if solver.results.info.status == _SOLVED:
                return solver.results.x, int(solver.results.info.iter)
            # A warm start or a preconditioner of an earlier problem misled it: in an osc push run 45 of
            # 210 level-0 solves failed so (a brake step each without a second opinion; none with a fresh
            # set-up: benchmarks/lower_levels.py before and after). Solve this step's problem afresh.
            iterations = int(solver.results.info.iter)
        else:
            iterations = 0
        solver = self._create(level, qp, dims)
        solver.init(qp.H, qp.c, E, d, C, lower, upper, qp.lb, qp.ub)
        solver.solve()
        # Warm-starting needs a previous result: proxsuite 0.8 crashes without one.
        solver.settings.initial_guess = _WARM
        results = solver.results
        info = results.info
        iterations += int(info.iter)
        if info.status == _SOLVED:
            return results.x, iterations
        # A failed solve leaves an iterate that is no start for the next step (nor
        # its preconditioner, computed on another problem, a fit): warm-started
        # from it, the equality-first attempt of the impedance stack ran out of its
        # budget on every later step, from 100 to 2 iterations once re-initialised.
        # The next step sets this level up afresh.
        del self._qps[level]
        return None, iterations

    def reset(self) -> None:
        self._qps.clear()


_SOLVED = proxqp.QPSolverOutput.PROXQP_SOLVED
_WARM = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT


class _NativeDaqp:
    """DAQP called directly (dual active-set, exact): no qpsolvers conversion layer.

    DAQP starts from the unconstrained optimum and adds the constraints it
    violates, so a step whose limits do not bind costs one Cholesky
    factorisation. Bounds go first in its constraint list, then the equality
    rows (``sense`` 5), then the inequality rows. Its arrays are kept per
    problem shape and filled in place by one compiled call
    (:func:`wbc.kernels.qp.pack_daqp`): its interface wants writable arrays,
    and the state's are read-only.
    """

    def __init__(self) -> None:
        import daqp

        self._solve = daqp.solve
        self._buffers: dict[tuple[int, int, int], tuple[np.ndarray, ...]] = {}

    def solve(self, level: int, qp: LevelQP, x0: np.ndarray | None) -> tuple[np.ndarray | None, int]:
        H = qp.H
        n, m_eq, m_in = H.shape[0], qp.E.shape[0], qp.C.shape[0]
        key = (n, m_eq, m_in)
        buffers = self._buffers.get(key)
        if buffers is None:
            m = n + m_eq + m_in
            buffers = (
                np.zeros((n, n)), np.zeros(n), np.zeros((m_eq + m_in, n)), np.zeros(m), np.zeros(m),
                np.zeros(m, dtype=np.intc),
            )
            self._buffers[key] = buffers
        Hb, f, A, upper, lower, sense = buffers
        pack_daqp(H, qp.c, qp.E, qp.d, qp.C, qp.lower, qp.upper, qp.lb, qp.ub, Hb, f, A, upper, lower, sense)
        x, _, exitflag, info = self._solve(Hb, f, A, upper, lower, sense)
        iterations = int(info["iterations"])
        if exitflag < 1 and x0 is not None:
            # x0 is a feasible point (a null-space level's z = 0). Where more of its rows meet at x0 than
            # there are variables (a degenerate vertex) and the objective is nearly flat along a direction,
            # DAQP can call the level infeasible from its unconstrained start: `osc-3level`'s orientation
            # level was, at one step, on a 1e-14 change of input (tests/test_null_space_levels.py). Started
            # from x0's active set it solves. (DAQP leaves its arguments as they were: no second pack.)
            x, _, exitflag, info = self._solve(Hb, f, A, upper, lower, sense, primal_start=x0)
            iterations += int(info["iterations"])
        if exitflag < 1:
            return None, iterations
        return x, iterations

    def reset(self) -> None:
        self._buffers.clear()


_SPARSE_SOLVERS = frozenset({"osqp", "scs", "clarabel", "piqp", "highs", "qpalm"})

#: Back-ends whose C code prints on file descriptor 1 even when not verbose.
_PRINTING_SOLVERS = frozenset({"osqp"})


#: The settings wbc passes to a qpsolvers back-end, by name (none for the others).
QPSOLVERS_SETTINGS: dict[str, dict[str, float | bool]] = {
    "proxqp": {"eps_abs": 1e-9, "eps_rel": 0.0},
    "osqp": {"eps_abs": 1e-7, "eps_rel": 1e-7, "polishing": True, "max_iter": 20000, "verbose": False},
    "daqp": {},
    "quadprog": {},
}


class _Qpsolvers:
    """Any qpsolvers back-end, by name (settings :data:`QPSOLVERS_SETTINGS`); warm-started from the previous step if allowed."""

    def __init__(self, name: str, warm_start: bool) -> None:
        self.name = name
        self.warm_start = warm_start
        self._last: dict[int, np.ndarray] = {}

    def solve(self, level: int, qp: LevelQP, x0: np.ndarray | None) -> tuple[np.ndarray | None, int]:
        kwargs = dict(QPSOLVERS_SETTINGS.get(self.name, {}))
        last = self._last.get(level)
        if self.warm_start and last is not None and last.shape == qp.c.shape:  # a null space may change size
            kwargs["initvals"] = last
        problem = qp.problem(sparse=self.name in _SPARSE_SOLVERS)
        quiet = silence_native_stdout() if self.name in _PRINTING_SOLVERS else contextlib.nullcontext()
        try:
            with warnings.catch_warnings(), quiet:
                # A failure is reported by the return value; the solvers' own
                # "exited with status ..." warnings would only repeat it.
                warnings.filterwarnings("ignore", message=".*exited with status", category=UserWarning)
                solution = qpsolvers.solve_problem(problem, solver=self.name, **kwargs)
        except Exception as error:  # noqa: BLE001 - each back-end raises its own types
            logger.debug("solver %s raised %s: %s", self.name, type(error).__name__, error)
            return None, -1
        if not solution.found or solution.x is None:
            return None, -1
        self._last[level] = solution.x
        return np.asarray(solution.x), _iterations(solution.extras or {})

    def reset(self) -> None:
        self._last.clear()


def inv3(A: np.ndarray) -> np.ndarray:
    """Inverse of a symmetric 3x3 matrix by its adjugate (several times faster than numpy's)."""
    (a, b, c), (_, e, f), (_, _, i) = A.tolist()
    A00, A01, A02 = e * i - f * f, c * f - b * i, b * f - c * e
    s = 1.0 / (a * A00 + b * A01 + c * A02)
    A11, A12, A22 = a * i - c * c, b * c - a * f, a * e - b * b
    return np.array([[A00 * s, A01 * s, A02 * s], [A01 * s, A11 * s, A12 * s], [A02 * s, A12 * s, A22 * s]])


def _iterations(extras: dict[str, object]) -> int:
    """Read the iteration count from a qpsolvers solution's extras (-1 if absent)."""
    info = extras.get("info")
    for value in (getattr(info, "iter", None), extras.get("iterations"), extras.get("iter")):
        if value is not None:
            flat = np.asarray(value).ravel()
            if flat.size:
                return int(flat[0])
    return -1


def reference_null_projector(A: np.ndarray) -> np.ndarray:
    r"""Return :math:`I - A^+ A`, the projector onto the null space of ``A``, with numpy.

    The reference of the compiled :func:`wbc.kernels.projection.null_projector` the
    solve uses (``numpy.linalg.pinv`` costs 50 µs on the 6-row levels of two
    Cartesian tasks, the kernel a fifth of it).
    """
    n = A.shape[1]
    return np.eye(n) - np.linalg.pinv(A, rcond=NULL_SPACE_RCOND) @ A


def reference_closed_form_hierarchy(
    levels: Sequence[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]], C: np.ndarray, lower: np.ndarray,
    upper: np.ndarray, lb: np.ndarray, ub: np.ndarray,
) -> np.ndarray | None:
    """The hierarchy's closed form with numpy, or ``None`` when a limit is active (:mod:`wbc.kernels.hierarchy`).

    The reference of the compiled :func:`~wbc.kernels.hierarchy.closed_form_hierarchy`.
    ``levels``: per level ``(H, c, A, b)``.
    """

    def independent(E: np.ndarray) -> bool:
        if E.shape[0] == 0:
            return True
        s = np.linalg.svd(E, compute_uv=False)
        return E.shape[0] <= E.shape[1] and s[-1] > RANK_RCOND * s[0]

    def minimiser(H: np.ndarray, c: np.ndarray, E: np.ndarray, d: np.ndarray) -> np.ndarray:
        if E.shape[0] and not independent(E):  # an orthonormal basis of its rows, the same solutions
            U, s, Vt = np.linalg.svd(E, full_matrices=False)
            r = int(np.sum(s > RANK_RCOND * s[0]))
            E, d = Vt[:r], (U[:, :r].T @ d) / s[:r]
        n, m = H.shape[0], E.shape[0]
        K = np.block([[H, E.T], [E, np.zeros((m, m))]])
        return np.linalg.solve(K, np.concatenate([-c, d]))[:n]

    n = levels[0][0].shape[0]
    E, d = np.zeros((0, n)), np.zeros(0)
    x = np.zeros(n)
    for k, (H, c, A, b) in enumerate(levels):
        last = k == len(levels) - 1
        if not last and independent(np.vstack([E, A])) and (E.shape[0] == 0 or independent(E)):
            E, d = np.vstack([E, A]), np.concatenate([d, b])
            continue
        x = minimiser(H, c, E, d)
        within = np.all(lb <= x) and np.all(x <= ub) and np.all(lower <= C @ x) and np.all(C @ x <= upper)
        if not within:
            return None
        E, d = np.vstack([E, A]), np.concatenate([d, A @ x])
    return x


def reference_equality_qp(qp: LevelQP) -> np.ndarray:
    r"""Minimiser of ``qp``'s objective under its equalities alone, with numpy (KKT system).

    The reference of the compiled :func:`wbc.kernels.hierarchy.equality_qp`.
    """
    n, m = qp.H.shape[0], qp.E.shape[0]
    K = np.block([[qp.H, qp.E.T], [qp.E, np.zeros((m, m))]])
    return np.linalg.solve(K, np.concatenate([-qp.c, qp.d]))[:n]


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
        if second_opinion is not None and second_opinion not in qpsolvers.available_solvers:
            raise SolverNotAvailable(str(second_opinion), sorted(qpsolvers.available_solvers))
        self._second_opinion = (
            _Qpsolvers(second_opinion, warm_start=False)
            if second_opinion in qpsolvers.available_solvers and solver not in (second_opinion, NATIVE_DAQP)
            else None
        )
        priorities = sorted({task.priority for task in self.tasks})
        self.levels = [[t for t in self.tasks if t.priority == p] for p in priorities]
        if solver == NATIVE_PROXSUITE:
            self.backend: _NativeProxsuite | _NativeDaqp | _Qpsolvers = _NativeProxsuite(eps_abs)
        elif solver == NATIVE_DAQP:
            self.backend = _NativeDaqp()
        else:
            self.backend = _Qpsolvers(solver, warm_start)
        self.info = SolveInfo()
        self.last_problems: list[LevelQP] = []
        self._sized_for = -1

    def _size(self, n: int) -> None:
        """Allocate the per-step templates for ``n`` joint velocities (once)."""
        self._lb_init = np.full(n, -_BIG)
        self._ub_init = np.full(n, _BIG)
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
        lb = np.full(n, -_BIG) if lb is None else np.maximum(lb, -_BIG)
        ub = np.full(n, _BIG) if ub is None else np.minimum(ub, _BIG)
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
        """``z = 0`` when it is the null-space level's optimum (:func:`optimal_at_start`), with no solver call; else ``None``.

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
        """Level 0 on x, then each level below on the null space of the rows above (:func:`null_space_level`)."""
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
                E, d = _stack_equalities(E, d, A, A @ x)
                if E.shape[0] >= n:
                    break  # no freedom left for the lower levels
        return x  # type: ignore[return-value]  # the first level always runs


#: A null-space level's row counts as active at z = 0 when its bound is within this of 0 [the row's units].
ACTIVE_TOLERANCE = 1e-9
#: Largest residual of the KKT conditions at z = 0, relative to the gradient (:func:`optimal_at_start`).
KKT_TOLERANCE = 1e-9


def optimal_at_start(qp: LevelQP) -> bool:
    r"""Whether :math:`z = 0` is the optimum of a null-space level (:func:`null_space_level`), by its KKT conditions.

    With :math:`g` the gradient at 0 and the rows :math:`R` whose upper (lower)
    bound is active there, :math:`z = 0` is optimal exactly when
    :math:`g + R_U^T\mu - R_L^T\nu = 0` has a solution with
    :math:`\mu, \nu \ge 0`: a non-negative least squares decides it
    (sufficient for a convex QP, and necessary). So a level the ones above leave no feasible descent costs one
    small NNLS instead of a solve, and proximal and ADMM solvers no longer
    meet those degenerate optima: on proxsuite it proves 158 of the 210
    level-1 problems of an ``osc`` push run (``benchmarks/lower_levels.py``).

    One compiled call, :func:`wbc.kernels.levels.start_is_optimal` (its
    Lawson-Hanson NNLS; reference :func:`reference_optimal_at_start`).
    """
    return bool(start_is_optimal(qp.H, qp.c, qp.C, qp.lower, qp.upper, ACTIVE_TOLERANCE, KKT_TOLERANCE))


def reference_optimal_at_start(qp: LevelQP) -> bool:
    """:func:`optimal_at_start` with numpy and ``scipy.optimize.nnls`` (the test oracle of the compiled check)."""
    from scipy.optimize import nnls  # here: importing scipy.optimize costs a process about 0.3 s
    g = qp.c
    scale = float(np.linalg.norm(g))
    if not (math.isfinite(scale) and np.all(np.isfinite(qp.H))):
        return False  # a task's NaN: the solver's check reports it
    if scale == 0.0:
        return True
    up, low = qp.upper <= ACTIVE_TOLERANCE, qp.lower >= -ACTIVE_TOLERANCE
    if not (up.any() or low.any()):
        return False
    G = np.hstack([qp.C[up].T, -qp.C[low].T])
    _, residual = nnls(G, -g)
    return bool(residual <= KKT_TOLERANCE * scale)


def reference_null_space_basis(E: np.ndarray) -> np.ndarray:
    """An orthonormal basis of the null space of ``E`` as columns, ``(n, n - rank E)`` (rank cut-off as :func:`_stack_equalities`)."""
    n = E.shape[1]
    if E.shape[0] == 0:
        return np.eye(n)
    _, s, Vt = np.linalg.svd(E, full_matrices=True)
    rank = int(np.sum(s > 1e-9 * max(float(s[0]), 1.0)))
    return np.ascontiguousarray(Vt[rank:].T)


def null_space_level(H: np.ndarray, c: np.ndarray, E: np.ndarray, x: np.ndarray, C: np.ndarray, lower: np.ndarray,
                     upper: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> tuple[LevelQP, np.ndarray]:
    """:func:`reference_null_space_level` on the null space of ``E``, and that basis ``N``, in one compiled call.

    :func:`wbc.kernels.levels.null_space_level` takes :math:`N` from the QR of
    :math:`E^T`; rows it finds dependent go to numpy's SVD
    (:func:`reference_null_space_basis`).
    """
    if not _LEVEL_KERNELS_READY:
        prepare_level_kernels()
    n, m = E.shape[1], E.shape[0]
    r, mc = n - m, C.shape[0]
    N, Hz, cz = np.empty((n, r)), np.empty((r, r)), np.empty(r)
    rows, low, high = np.empty((mc + n, r)), np.empty(mc + n), np.empty(mc + n)
    arrays = [_kernel_array(a) for a in (E, H, c, x, C, lower, upper, lb, ub)]
    if not null_space_level_kernel(*arrays, N, Hz, cz, rows, low, high):
        N = reference_null_space_basis(E)
        return reference_null_space_level(H, c, N, x, C, lower, upper, lb, ub), N
    return LevelQP(Hz, cz, np.zeros((0, r)), np.zeros(0), rows, low, high, np.full(r, -_BIG), np.full(r, _BIG)), N


#: Time numba takes to compile :mod:`wbc.kernels.levels` with a cold cache [s] (13 s measured on the 2-core machine).
LEVEL_KERNELS_COMPILE_S = 15

_LEVEL_KERNELS_READY = False


def prepare_level_kernels() -> None:
    """Compile (or load from numba's cache) the null-space level's kernels, once per process.

    The first level-by-level step of a process calls it: 13 s with a cold cache (the first process after
    an install says so on stderr), about 0.5 s from the cache. Not at set-up, so a process that never
    goes level by level, and every process's first step, are spared it (a second ``wbc push`` process
    reaches its first step in under 3 s); the FR3 bridge's warm-up
    (:func:`wbc.apps.hardware.franka.warm_up`) takes the level-by-level path before its 1 kHz loop.
    """
    global _LEVEL_KERNELS_READY
    if _LEVEL_KERNELS_READY:
        return
    _LEVEL_KERNELS_READY = True
    import sys

    if not cached_on_disk(start_is_optimal):
        print(f"wbc: compiling the level-by-level solve's kernels, once: about {LEVEL_KERNELS_COMPILE_S} s",
              file=sys.stderr, flush=True)
    qp, _ = null_space_level(np.eye(2), np.zeros(2), np.ones((1, 2)), np.zeros(2), np.ones((1, 2)), -np.ones(1),
                             np.ones(1), -np.ones(2), np.ones(2))
    optimal_at_start(qp)


def _kernel_array(a: np.ndarray) -> np.ndarray:
    """``a`` as the kernels take it, copied only if it must be: float, C-contiguous and writable.

    (numba compiles a kernel once per array type, and a read-only or strided array is another type.)
    """
    if type(a) is np.ndarray and a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64)


def reference_null_space_level(H: np.ndarray, c: np.ndarray, N: np.ndarray, x: np.ndarray, C: np.ndarray,
                               lower: np.ndarray, upper: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> LevelQP:
    r"""A lower level's QP on :math:`z`, :math:`x' = x + N z`: the levels above kept exactly by construction.

    :math:`\min \tfrac12 z^T N^T H N z + (N^T (H x + c))^T z` s.t. the limits on
    :math:`x + N z` (the box on x as rows :math:`N z`). Written on x, with the
    optima of the levels above as equalities, a binding limit leaves a feasible
    set a point thick in some directions, which proximal, ADMM and
    interior-point solvers fail on (proxqp failed 197 of the 206 level-1
    problems of an ``osc`` push run written so, DAQP none of its 210:
    ``benchmarks/lower_levels.py`` on the tree before). On z those equalities
    are gone. Each bound is widened to hold
    :math:`z = 0`, the point of the levels above, which their solver may have
    left off a bound by its tolerance: a lower level never fails for that,
    and never makes it worse.
    """
    Hz = N.T @ H @ N
    Hz = 0.5 * (Hz + Hz.T)
    Cx = C @ x
    rows = np.vstack([C @ N, N])
    low = np.minimum(np.concatenate([lower - Cx, lb - x]), 0.0)
    high = np.maximum(np.concatenate([upper - Cx, ub - x]), 0.0)
    r = N.shape[1]
    return LevelQP(Hz, N.T @ (H @ x + c), np.zeros((0, r)), np.zeros(0), rows, low, high,
                   np.full(r, -_BIG), np.full(r, _BIG))


_EQUALITY_FIRST = -1
_BIG = 1e10


def _surely_independent(E: np.ndarray) -> bool:
    r"""Whether ``E``'s rows are surely independent at the cut-off below (:math:`s_{min} > 10^{-9}\max(s_{max}, 1)`).

    A Cholesky bound on :math:`EE^T` proves it without an SVD in the common
    case (:func:`wbc.kernels.hierarchy.surely_independent_rows`); when the
    bound proves nothing, the singular values decide.
    """
    if surely_independent_rows(E, 1e-9):
        return True
    s = np.linalg.svd(E, compute_uv=False)
    return bool(s[-1] > 1e-9 * max(s[0], 1.0))


def _stack_equalities(E: np.ndarray, d: np.ndarray, A: np.ndarray, Ax: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Append ``A x = Ax`` to ``E x = d``: as they are when surely independent, else an orthonormal basis of them."""
    E2 = np.concatenate((E, A))
    d2 = np.concatenate((d, Ax))
    if E2.shape[0] <= E2.shape[1] and _surely_independent(E2):
        return E2, d2
    U, s, Vt = np.linalg.svd(E2, full_matrices=False)
    rank = int(np.sum(s > 1e-9 * max(s[0], 1.0)))
    return Vt[:rank], (U[:, :rank].T @ d2) / s[:rank]

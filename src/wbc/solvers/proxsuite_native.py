"""The native proxsuite back-end: dense proxqp, one problem per level, updated in place and warm-started.

Registered as :data:`~wbc.solvers.registry.NATIVE_PROXSUITE` when proxsuite imports (:mod:`wbc.solvers`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from proxsuite import proxqp

if TYPE_CHECKING:
    import numpy as np

    from wbc.solvers.level import LevelQP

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


class NativeProxsuite:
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
        """Solve ``qp``, the QP of ``level`` (:meth:`wbc.solvers.registry.Backend.solve`)."""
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
        """Drop warm-start data."""
        self._qps.clear()


_SOLVED = proxqp.QPSolverOutput.PROXQP_SOLVED
_WARM = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT

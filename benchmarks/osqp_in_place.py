"""OSQP set up once and updated in place, against OSQP through qpsolvers and DAQP, on one bench row's QPs.

Why the ``osqp`` rows of ``wbc bench`` spend milliseconds: is it qpsolvers' set-up at every call
(the matrices converted to CSC, OSQP's KKT system factorised from scratch), or OSQP itself?

1. Runs a ``wbc bench`` row's push scenario (``--stack``, default ``osc-limits``) with DAQP, exact,
   and keeps the first level's QP of every step the solver took (from
   ``HierarchicalQP.last_problems``): the QP every solver step hands its back-end first, the same
   whatever the back-end. (The lower levels' QPs depend on the point the level above found.)
2. Solves each, in the order recorded, three ways, CPU time per solve:
   - **OSQP in place**: one ``osqp.OSQP`` per problem shape, set up on its first QP with the whole
     dense pattern, then ``update(q, l, u, Px, Ax)`` and a warm-started ``solve`` (what a native
     back-end would do); wbc's OSQP settings (:data:`wbc.solve.QPSOLVERS_SETTINGS`);
   - **OSQP through qpsolvers**, the same settings, no warm start (what ``wbc bench``'s ``osqp``
     rows call);
   - **DAQP**, ``daqp.solve`` on the same arrays.
3. Prints each one's p50, p99 and largest CPU time, its iterations, and how many solves it did not
   finish: no point, or one the check of wbc's solve refuses (a constraint violated by more than
   :data:`wbc.solve.FEASIBILITY_TOLERANCE`, relative).

Usage::

    python benchmarks/osqp_in_place.py [--stack osc-limits] [--steps 8000] [--max-iter N]
"""

from __future__ import annotations

import argparse
import time
import warnings
from typing import Any

import numpy as np
import osqp
import qpsolvers
import scipy.sparse as sp

from wbc.apps import bench
from wbc.apps.scenario import Scenario, run
from wbc.robots import panda
from wbc.solve import FEASIBILITY_TOLERANCE, NATIVE_DAQP, QPSOLVERS_SETTINGS, LevelQP


class InPlaceOSQP:
    """One ``osqp.OSQP`` per problem shape, updated in place; the whole dense pattern of ``P`` (upper) and ``A``."""

    def __init__(self, settings: dict[str, Any]) -> None:
        self.settings = {**settings, "warm_starting": True}
        self.solvers: dict[tuple[int, int, int], list[Any]] = {}

    def solve(self, qp: LevelQP) -> tuple[np.ndarray | None, int]:
        n, m_eq, m_in = qp.H.shape[0], qp.E.shape[0], qp.C.shape[0]
        m = m_eq + m_in + n
        entry = self.solvers.get((n, m_eq, m_in))
        if entry is None:
            rows, cols = np.triu_indices(n)
            order = np.lexsort((rows, cols))  # CSC: column by column
            a_rows, a_cols = (index.T.ravel() for index in np.indices((m, n)))
            A = np.zeros((m, n))
            A[m_eq + m_in:] = np.eye(n)
            entry = [None, rows[order], cols[order], a_rows, a_cols, A, np.empty(m), np.empty(m)]
            self.solvers[(n, m_eq, m_in)] = entry
        solver, p_rows, p_cols, a_rows, a_cols, A, lower, upper = entry
        A[:m_eq], A[m_eq:m_eq + m_in] = qp.E, qp.C
        lower[:m_eq], lower[m_eq:m_eq + m_in], lower[m_eq + m_in:] = qp.d, qp.lower, qp.lb
        upper[:m_eq], upper[m_eq:m_eq + m_in], upper[m_eq + m_in:] = qp.d, qp.upper, qp.ub
        Px, Ax = qp.H[p_rows, p_cols], A[a_rows, a_cols]
        if solver is None:
            solver = osqp.OSQP()
            solver.setup(sp.csc_matrix((Px, (p_rows, p_cols)), shape=(n, n)), qp.c,
                         sp.csc_matrix((Ax, (a_rows, a_cols)), shape=(m, n)), lower, upper, **self.settings)
            entry[0] = solver
        else:
            solver.update(q=qp.c, l=lower, u=upper, Px=Px, Ax=Ax)
        result = solver.solve()
        solved = result.info.status_val in (osqp.constant("OSQP_SOLVED"), osqp.constant("OSQP_SOLVED_INACCURATE"))
        return (np.array(result.x) if solved else None), int(result.info.iter)


def through_qpsolvers(qp: LevelQP, settings: dict[str, Any]) -> tuple[np.ndarray | None, int]:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        problem = qp.problem(sparse=True)
        solution = qpsolvers.solve_problem(problem, solver="osqp", **settings)
    info = (solution.extras or {}).get("info")
    return (solution.x if solution.found else None), int(getattr(info, "iter", -1))


def with_daqp(qp: LevelQP) -> tuple[np.ndarray | None, int]:
    import daqp

    H, f, A, bupper, blower, sense = qp.daqp_arrays()
    x, _, exitflag, info = daqp.solve(H, f, A, bupper, blower, sense)
    return (np.array(x) if exitflag >= 1 else None), int(info.get("iterations", -1))


def finished(qp: LevelQP, x: np.ndarray | None) -> bool:
    """Whether ``x`` passes the check wbc puts a solver's point to (:data:`wbc.solve.FEASIBILITY_TOLERANCE`)."""
    return x is not None and bool(qp.violation(x) <= FEASIBILITY_TOLERANCE * (1.0 + float(np.abs(x).max())))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stack", default="osc-limits", help="a wbc bench stack (default: osc-limits)")
    parser.add_argument("--steps", type=int, default=8000, help="control steps (default: 8000)")
    parser.add_argument("--max-iter", type=int, default=None, help="OSQP's iteration budget (default: wbc's)")
    args = parser.parse_args()

    spec = bench.STACKS[args.stack]
    robot = panda()
    duration = args.steps * robot.dt
    scenario = spec.scenario(duration) if spec.scenario else Scenario(reference=robot.circle, duration=duration)
    controller = spec.make(robot, scenario.reference, 1500.0, NATIVE_DAQP, False)  # as wbc bench's row
    problems: list[LevelQP] = []
    inner_call = controller.compute

    def compute(q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        tau = inner_call(q, v, t)
        problems.extend(qp for qp in controller.qp.last_problems if qp.E.shape[0] == 0)
        return tau

    controller.compute = compute  # type: ignore[method-assign]
    run(robot, controller, scenario)

    settings = dict(QPSOLVERS_SETTINGS["osqp"])
    if args.max_iter is not None:
        settings["max_iter"] = args.max_iter
    in_place = InPlaceOSQP(settings)
    ways = {
        "OSQP in place": in_place.solve,
        "OSQP through qpsolvers": lambda qp: through_qpsolvers(qp, settings),
        "DAQP": with_daqp,
    }
    clock = time.process_time_ns
    print(f"{args.stack}: {len(problems)} QPs on {args.steps} steps (DAQP's run); OSQP settings {settings}")
    print("| solver | p50 [µs] | p99 [µs] | max [µs] | iterations p50 / p99 | not finished |")
    print("| --- | ---: | ---: | ---: | ---: | ---: |")
    for name, solve in ways.items():
        times, iterations, misses = np.empty(len(problems)), np.empty(len(problems)), 0
        for k, qp in enumerate(problems):
            start = clock()
            x, iterations[k] = solve(qp)
            times[k] = (clock() - start) * 1e-3
            misses += not finished(qp, x)
        print(f"| {name} | {np.median(times):.0f} | {np.percentile(times, 99):.0f} | {times.max():.0f} | "
              f"{np.median(iterations):.0f} / {np.percentile(iterations, 99):.0f} | {misses} |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Where a level-by-level step's time goes on one `wbc bench` row: each function of the solve, timed per call.

Runs the row's push scenario (as ``wbc bench``, no second opinion) with a timer around each function of
the level-by-level path (:class:`wbc.solve.HierarchicalQP`'s ``solve_assembled``, ``_solve_levels``,
``_solve_lexicographic``, ``_solve_equality_first``, ``_timed_solve`` (the back-end's call), ``_check``,
and the module's ``null_space_level``, ``_stack_equalities``, ``optimal_at_start``) and prints each one's
calls, median and p90 per call [µs]. The timers add about a microsecond a call; compare functions within
one run, and trees by running it from each checkout::

    python benchmarks/level_step_parts.py --stack osc-3level --solver daqp-native
    git worktree add /tmp/old <commit>; cd /tmp/old && PYTHONPATH=/tmp/old python benchmarks/level_step_parts.py ...
"""

from __future__ import annotations

import argparse
import collections
import time
from typing import Any

import numpy as np

from wbc import solve
from wbc.apps import bench

METHODS = ("solve_assembled", "_solve_levels", "_solve_lexicographic", "_solve_equality_first", "_timed_solve",
           "_check")
FUNCTIONS = ("null_space_level", "_stack_equalities", "optimal_at_start")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stack", default="osc-3level", help="a wbc bench stack (default: osc-3level)")
    parser.add_argument("--solver", default="daqp-native", help="the QP back-end (default: daqp-native)")
    parser.add_argument("--steps", type=int, default=8000, help="control steps (default: 8000)")
    args = parser.parse_args()

    calls: dict[str, list[int]] = collections.defaultdict(list)

    def timed(owner: Any, name: str) -> None:
        function = getattr(owner, name)

        def wrapper(*a: Any, **k: Any) -> Any:
            start = time.perf_counter_ns()
            result = function(*a, **k)
            calls[name].append(time.perf_counter_ns() - start)
            return result

        setattr(owner, name, wrapper)

    for name in METHODS:
        timed(solve.HierarchicalQP, name)
    for name in FUNCTIONS:
        timed(solve, name)
    # The first level-by-level step loads the level kernels from numba's cache (about 0.5 s): not a step's cost.
    solve.prepare_level_kernels()
    row = bench.run_configuration(bench.Configuration(args.stack, args.solver, True), args.steps, budget_s=None)
    paths = collections.Counter(row.paths)
    print(f"{args.stack} / {args.solver}, {args.steps} steps; by path: "
          + ", ".join(f"{path} {count}" for path, count in paths.most_common()))
    print(f"{'function':24s} {'calls':>6s} {'median [µs]':>12s} {'p90 [µs]':>9s}")
    for name in sorted(calls, key=lambda n: -float(np.median(calls[n]))):
        us = np.array(calls[name]) * 1e-3
        print(f"{name:24s} {len(us):6d} {np.median(us):12.1f} {np.percentile(us, 90):9.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

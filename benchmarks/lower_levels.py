"""What the level-by-level solve does on one `wbc bench` row: per level, the solves, the failures, the levels proven optimal.

Runs the row's push scenario (as ``wbc bench``, no second opinion) and counts, for each level of the
level-by-level solve (-1 is the one-QP equality-first attempt), how many QPs went to the back-end,
how many it failed on (no point, or one violating a constraint by more than the tolerance), and how
many lower levels were proven optimal at the point of the levels above without a solver call
(``wbc.solve.optimal_at_start``; a tree without it reports none). Run it from any checkout to
compare trees::

    python benchmarks/lower_levels.py --stack osc --solver proxsuite
    git worktree add /tmp/old <commit>; cd /tmp/old && PYTHONPATH=/tmp/old python benchmarks/lower_levels.py ...
"""

from __future__ import annotations

import argparse
import collections

from wbc import solve
from wbc.apps import bench


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stack", default="osc", help="a wbc bench stack (default: osc)")
    parser.add_argument("--solver", default="proxsuite", help="the QP back-end (default: proxsuite)")
    parser.add_argument("--cold", action="store_true", help="no warm start (qpsolvers back-ends)")
    parser.add_argument("--steps", type=int, default=8000, help="control steps (default: 8000)")
    args = parser.parse_args()

    solves: collections.Counter[int] = collections.Counter()
    failed: collections.Counter[int] = collections.Counter()
    proven = collections.Counter()
    timed = solve.HierarchicalQP._timed_solve

    def counted(self, key, qp, info, x0=None):  # type: ignore[no-untyped-def]
        x = timed(self, key, qp, info, x0)
        solves[key] += 1
        failed[key] += self._check(qp, x, "") != ""
        return x

    solve.HierarchicalQP._timed_solve = counted  # type: ignore[method-assign]
    start_if_optimal = getattr(solve.HierarchicalQP, "_start_if_optimal", None)
    if start_if_optimal is not None:
        def proving(qp, info):  # type: ignore[no-untyped-def]
            z = start_if_optimal(qp, info)
            proven["lower"] += z is not None
            return z

        solve.HierarchicalQP._start_if_optimal = staticmethod(proving)  # type: ignore[method-assign]
    config = bench.Configuration(args.stack, args.solver, not args.cold)
    bench.run_configuration(config, args.steps, budget_s=None)
    print(f"{args.stack} / {args.solver} ({'cold' if args.cold else 'warm'}), {args.steps} steps")
    for level in sorted(solves):
        name = "equality-first" if level < 0 else f"level {level}"
        print(f"  {name:15s} solver calls {solves[level]:5d}   failed {failed[level]:5d}")
    print(f"  lower levels proven optimal at the point above, no solver call: "
          f"{proven['lower'] if start_if_optimal is not None else 'none (this tree has no such check)'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Every stack on every solver on the push scenario: ``wbc bench``'s study, written to benchmarks/results/.

Runs :func:`wbc.apps.bench.run_benchmark` (the J^T law and closed-form OSC, the QP impedance and OSC
stacks on every available solver, cold and warm where the solver allows) and writes
``benchmarks/results/solvers/bench.md`` (the table), ``bench.json`` (``wbc bench --json``'s
object) and ``bench.png`` (the chart). The same as::

    wbc bench --repeat 3 --out benchmarks/results/solvers

    python benchmarks/bench_solvers.py [--steps 8000] [--repeat 3] [--stacks ...] [--solvers ...]
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from wbc.apps.bench import ROW_BUDGET_S, configurations, run_benchmark

OUT = Path(__file__).resolve().parent / "results" / "solvers"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Time every stack on every solver; write benchmarks/results/solvers.")
    parser.add_argument("--steps", type=int, default=8000, help="control steps per run (default: 8000, the lab's 8 s)")
    parser.add_argument("--warmup", type=int, default=50, help="untimed first steps (default: 50)")
    parser.add_argument("--repeat", type=int, default=3, help="interleaved runs per row (default: 3)")
    parser.add_argument("--stacks", nargs="+", help="stacks (default: all)")
    parser.add_argument("--solvers", nargs="+", help="solvers (default: every available one)")
    parser.add_argument("--budget", type=float, default=ROW_BUDGET_S, help="controller time per run [s]")
    parser.add_argument("--out", type=Path, default=OUT, help="output folder (default: benchmarks/results/solvers)")
    args = parser.parse_args(argv)
    configurations(args.stacks, args.solvers)  # refuse unknown names before running anything
    result = run_benchmark(args.stacks, args.solvers, steps=args.steps, warmup=args.warmup, repeat=args.repeat,
                           progress=True, budget_s=args.budget)
    command = "python benchmarks/bench_solvers.py " + " ".join(shlex.quote(a) for a in (argv or sys.argv[1:]))
    paths = result.write(args.out, command.strip())
    print(result.to_markdown(command.strip()), end="")
    print(f"wrote {paths['md']}, {paths['json']}, {paths['png']}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())

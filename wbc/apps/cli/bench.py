"""``wbc bench``: time the control step of every stack on every solver (:mod:`wbc.apps.bench`)."""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from typing import Any

from wbc.apps.cli._common import add_robot_options, integer, positive, robot_from_args


def _names(values: list[str] | None) -> list[str] | None:
    """Accept ``a b``, ``a,b`` and mixes of both."""
    if values is None:
        return None
    return [name for value in values for name in value.split(",") if name]


def add_parser(sub: Any) -> None:
    """Register ``wbc bench``."""
    p = sub.add_parser(
        "bench",
        help="time the control step of every stack on every solver, with the closed-form laws",
        description="Run the push scenario once per stack, solver and warm-start setting; time every "
        "control step (dynamics, QP assembly, solve, total) and report p50, p99, max, the share of "
        "steps over a 1 ms (1 kHz) deadline, solver iterations, failures (no second solver rescues a "
        "level), the tracking error, and each row's p50 over the J^T law's (jt always runs).",
    )
    p.add_argument("--steps", type=integer(2), default=8000,
                   help="control steps (1 ms) per run; 8000 is the lab's 8 s scenario (default: 8000)")
    p.add_argument("--warmup", type=integer(0), default=50,
                   help="first steps of each run left out of the timings (default: 50)")
    p.add_argument("--stacks", nargs="+", metavar="STACK",
                   help="stacks to run, space or comma separated: jt, osc-closed-form, impedance, osc, hybrid, and any "
                   "registered in wbc.apps.bench.STACKS (default: all; jt always runs)")
    p.add_argument("--solvers", nargs="+", metavar="SOLVER",
                   help="QP solvers, space or comma separated (default: every available one)")
    p.add_argument("--kp", type=positive, default=1500.0, help="task stiffness [N/m] (default: 1500)")
    add_robot_options(p)
    p.add_argument("--repeat", type=integer(1), default=1,
                   help="runs per row, interleaved, timings pooled (default: 1)")
    p.add_argument("--budget", type=positive, default=600.0, metavar="S",
                   help="controller time per run after which the run stops; the steps not run count as "
                   "failures (default: 600 s)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of the table")
    p.add_argument("--out", metavar="DIR", help="write bench.md, bench.json and bench.png into DIR")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=cmd_bench)


def cmd_bench(args: argparse.Namespace) -> int:
    """Run ``wbc bench``."""
    from wbc.apps.bench import configurations, run_benchmark

    stacks, solvers = _names(args.stacks), _names(args.solvers)
    configurations(stacks, solvers)  # refuse unknown names before any run
    if args.out:
        from wbc.apps.checks import check_output_folder

        check_output_folder("--out", args.out)
    from wbc.apps.cli._common import INTERRUPTED, interruptible
    from wbc.apps.runner import StopRequest

    robot = robot_from_args(args)
    stop = StopRequest()
    with interruptible(stop.request):  # Ctrl-C: the run under way finishes, no other starts
        result = run_benchmark(
            stacks, solvers, steps=args.steps, warmup=args.warmup, kp=args.kp, repeat=args.repeat,
            progress=not args.no_progress, budget_s=args.budget, robot=robot, stop=lambda: stop.requested,
        )
    interrupted = result.settings.get("interrupted", False)
    if interrupted and not result.rows:
        print("wbc bench: interrupted before the first run finished; nothing to report", file=sys.stderr)
        return INTERRUPTED
    command = "wbc bench " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if sys.argv[1:2] == ["bench"] else None
    if args.out:
        paths = result.write(args.out, command)
        print(f"wrote {paths['md']}, {paths['json']}, {paths['png']}", file=sys.stderr)
    if args.json:
        print(json.dumps(result.to_json(), allow_nan=False))
    else:
        print(result.to_markdown(command), end="")
    if interrupted:
        s = result.settings
        print(f"wbc bench: interrupted after {s['runs_done']} of {s['runs_planned']} runs; the table holds "
              "the configurations that ran", file=sys.stderr)
        return INTERRUPTED
    return 0

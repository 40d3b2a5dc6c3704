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
                   "registered in wbc.apps.bench.STACKS (default: all; jt always runs with them); and the "
                   "floating-base rows go2-stand, g1-stand, g1-reach, g1-momentum (the contact QP standing in MuJoCo), go2-trot (the "
                   "Go2 trotting at 0.5 m/s, its walker's controller call timed, the whole walker step too), g1-walk (the G1 "
                   "walking at 0.3 m/s, timed likewise), against "
                   "the closed-form contact inverse dynamics; run when named; each with a -numpy twin, e.g. "
                   "go2-stand-numpy, that runs the reference numpy path instead of the compiled step)")
    p.add_argument("--solvers", nargs="+", metavar="SOLVER",
                   help="QP solvers, space or comma separated (default: every available one)")
    p.add_argument("--stiffness", "--kp", dest="kp", type=positive, default=1500.0,
                   help="the Cartesian task's stiffness [N/m] (--kp, its older name, still works) (default: 1500)")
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

    from wbc.apps import bench_legged

    stacks, solvers = _names(args.stacks), _names(args.solvers)
    legged = [name for name in stacks or () if name in bench_legged.STACKS]
    if stacks is not None:
        stacks = [name for name in stacks if name not in bench_legged.STACKS]
    if not stacks and legged:
        stacks = None if not legged else []
    if stacks != []:
        configurations(stacks, solvers)  # refuse unknown names before any run
    elif solvers is not None:
        configurations(["jt"], solvers)  # the solver names only
    if args.out:
        from wbc.apps.checks import check_output_folder

        check_output_folder("--out", args.out)
    from wbc.apps.cli._common import INTERRUPTED, interruptible
    from wbc.apps.runner import StopRequest

    if stacks == []:  # floating-base rows only
        return _legged_only(legged, solvers, args)
    robot = robot_from_args(args)
    stop = StopRequest()
    with interruptible(stop.request):  # Ctrl-C: the run under way finishes, no other starts
        result = run_benchmark(
            stacks, solvers, steps=args.steps, warmup=args.warmup, kp=args.kp, repeat=args.repeat,
            progress=not args.no_progress, budget_s=args.budget, robot=robot, stop=lambda: stop.requested,
        )
        legged_rows = [] if stop.requested else _legged_rows(legged, solvers, stop)
    interrupted = result.settings.get("interrupted", False) or bool(legged) and stop.requested
    if interrupted and not result.rows:
        print("wbc bench: interrupted before the first run finished; nothing to report", file=sys.stderr)
        return INTERRUPTED
    command = "wbc bench " + " ".join(shlex.quote(a) for a in sys.argv[2:]) if sys.argv[1:2] == ["bench"] else None
    document = result.to_json()
    if legged_rows:
        document["floating_base_rows"] = legged_rows
    if args.out:
        paths = result.write(args.out, command)
        if legged_rows:
            with open(paths["md"], "a", encoding="utf-8") as md:
                md.write(bench_legged.to_markdown(legged_rows))
            paths["json"].write_text(json.dumps(document, indent=2, allow_nan=False) + "\n", encoding="utf-8")
        print(f"wrote {paths['md']}, {paths['json']}, {paths['png']}", file=sys.stderr)
    if args.json:
        print(json.dumps(document, allow_nan=False))
    else:
        print(result.to_markdown(command), end="")
        if legged_rows:
            print(bench_legged.to_markdown(legged_rows), end="")
    if interrupted:
        s = result.settings
        print(f"wbc bench: interrupted after {s['runs_done']} of {s['runs_planned']} runs; the table holds "
              "the configurations that ran", file=sys.stderr)
        return INTERRUPTED
    return 0


def _legged_rows(names: list[str], solvers: list[str] | None, stop: Any) -> list[dict[str, Any]]:
    """The floating-base rows (:mod:`wbc.apps.bench_legged`), each with the solvers asked (default DAQP)."""
    from wbc.apps import bench_legged
    from wbc.apps.balance import SOLVER

    rows = []
    for name in names:
        for solver in solvers or [SOLVER]:
            if stop.requested:
                return rows
            rows.append(bench_legged.run_row(name, solver))
    return rows


def _legged_only(names: list[str], solvers: list[str] | None, args: argparse.Namespace) -> int:
    """``wbc bench --stacks go2-stand ...`` with floating-base rows alone."""
    from wbc.apps import bench_legged
    from wbc.apps.cli._common import INTERRUPTED, interruptible
    from wbc.apps.runner import StopRequest

    stop = StopRequest()
    with interruptible(stop.request):
        rows = _legged_rows(names, solvers, stop)
    if args.out:
        from pathlib import Path

        from wbc.apps.checks import make_folder

        out = Path(args.out)
        make_folder(out)
        (out / "bench.md").write_text(bench_legged.to_markdown(rows), encoding="utf-8")
        (out / "bench.json").write_text(json.dumps({"floating_base_rows": rows}, indent=2, allow_nan=False) + "\n",
                                        encoding="utf-8")
        print(f"wrote {out / 'bench.md'}, {out / 'bench.json'}", file=sys.stderr)
    if args.json:
        print(json.dumps({"floating_base_rows": rows}, allow_nan=False))
    else:
        print(bench_legged.to_markdown(rows), end="")
    return INTERRUPTED if stop.requested else 0

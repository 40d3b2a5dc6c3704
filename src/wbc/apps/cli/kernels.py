"""``wbc compile``: compile the kernels into numba's on-disk cache now, not at the first run (:mod:`wbc.apps.warm`)."""

from __future__ import annotations

import json
import os
from typing import TYPE_CHECKING, Any

from wbc.apps.cli._common import integer

if TYPE_CHECKING:
    import argparse


def add_parser(sub: Any) -> None:
    """Register ``wbc compile``."""
    from wbc.apps.warm import PARTS

    p = sub.add_parser(
        "compile",
        help="compile wbc's kernels into numba's cache once, after an install, so no run pays it",
        description="Take every path of the shipped controllers on a few states, in one process per part, so "
        "numba compiles every kernel into its on-disk cache: arm (the Panda's QP stacks on the compiled step), "
        "reference (the numpy reference path and the closed-form laws), legged (the Go2's and G1's balance "
        "stacks). Later processes load the kernels from the cache.",
    )
    p.add_argument("--parts", nargs="+", choices=PARTS, default=list(PARTS), metavar="PART",
                   help=f"the parts to compile: {', '.join(PARTS)} (default: all)")
    p.add_argument("--jobs", type=integer(1), default=min(len(PARTS), os.cpu_count() or 1),
                   help="parts compiled at once, one process each (default: the cores, at most 3)")
    p.add_argument("--json", action="store_true", help="print one JSON object instead of a summary")
    p.set_defaults(func=cmd_compile)


def first_run(args: argparse.Namespace) -> None:
    """Before ``wbc push`` (a QP stack), ``wbc balance`` or ``wbc walk``: compile its kernels in the background if they are not cached.

    The run steps meanwhile with the kernels as Python (:func:`wbc.apps.warm.first_run`);
    ``WBC_FIRST_RUN=wait`` keeps the old way (compile in the run, at the first step).
    """
    if os.environ.get("WBC_FIRST_RUN", "") == "wait":
        return
    from wbc.apps import warm

    command = getattr(args.func, "__name__", "").removeprefix("cmd_")  # `wbc walk` has an option --command
    if command == "push":
        from wbc import stacks

        if stacks.entry(args.controller).qp:
            duration = None if args.viewer and args.duration is None else (args.duration or 8.0)
            warm.first_run("push", args.controller, args.solver, duration=duration)
    elif command in ("balance", "walk"):
        warm.first_run("balance", args.robot, duration=args.duration)


def cmd_compile(args: argparse.Namespace) -> int:
    """Run ``wbc compile``."""
    from wbc.apps.warm import compile_kernels

    parts = list(dict.fromkeys(args.parts))
    if not args.json:
        print(f"wbc compile: {', '.join(parts)}, {args.jobs} at a time", flush=True)
    done = compile_kernels(parts, args.jobs)
    if args.json:
        print(json.dumps({"parts": {d.part: {"seconds": round(d.seconds, 2), "compiled": d.compiled,
                                              "loaded": d.loaded} for d in done}}))
        return 0
    for d in done:
        print(f"  {d.part:<10} {d.seconds:6.1f} s  {d.compiled:3d} kernels compiled, {d.loaded:3d} from the cache")
    return 0

"""Time a user's first run of a command: interpreter start to its first control step, and to its end.

Each run is a fresh process running the CLI (``wbc.apps.cli.main``) with the
arguments given, with ``NUMBA_CACHE_DIR`` pointed at a directory: a new empty
one (``--cold``, what the first run after an install meets) or the one named
by ``--cache`` (reused: warm after its first run). The child records when its
first control step begins (the first call of a QP controller's step), and
each kernel numba compiles in it, with the seconds spent compiling that
kernel alone (its callees' compiles counted apart), and the kernels called
from Python (the entries, compiled or loaded at a call from Python, not while
another compiles). It prints one JSON line on stderr; the command's own output
is kept (``--output``) to compare cold and warm runs.

Usage::

    python benchmarks/first_run.py [--cold | --cache DIR] [--kernels] [--json FILE] -- push --controller osc
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time

_CHILD = r"""
import json, sys, time, atexit
start = time.perf_counter()
record = {"first_step_s": None, "kernels": [], "entries": []}
import numba.core.dispatcher as dispatcher
original = dispatcher.Dispatcher.compile  # numba's documented Dispatcher.compile(signature)
stack = []

def misses(d):
    return sum(d.stats.cache_misses.values())

def timed(self, sig):
    t0 = time.perf_counter()
    before = misses(self)
    entry = not stack  # called from Python, not while compiling a caller
    stack.append(0.0)
    try:
        return original(self, sig)
    finally:
        inner = stack.pop()
        total = time.perf_counter() - t0
        if stack:
            stack[-1] += total
        name = self.py_func.__module__ + "." + self.py_func.__qualname__
        if misses(self) > before:
            record["kernels"].append([name, round(total - inner, 2)])
        if entry and name not in record["entries"]:
            record["entries"].append(name)

dispatcher.Dispatcher.compile = timed
from wbc import qp_controller
step = qp_controller.QPController._step

steps = [0]

def first(self, *args):
    steps[0] += 1
    if record["first_step_s"] is not None:
        return step(self, *args)
    try:
        return step(self, *args)
    finally:
        record["first_step_s"] = time.perf_counter() - start
        record["first_step_cpu_s"] = time.process_time()

qp_controller.QPController._step = first
try:
    from wbc.kernels import interpreted
except ImportError:  # a version without the first-run mechanism
    interpreted = None
if interpreted is not None:
    compiled = interpreted.use_compiled

    def switched():
        if "switch_s" not in record:
            record["switch_s"] = time.perf_counter() - start
            record["python_steps"] = steps[0]
        compiled()

    interpreted.use_compiled = switched

def report():
    record["total_s"] = time.perf_counter() - start
    record["total_cpu_s"] = time.process_time()
    record["steps"] = steps[0]
    record["kernels"] = [k for k in record["kernels"] if k[1] >= 0.05]
    print("FIRST_RUN " + json.dumps(record), file=sys.stderr, flush=True)

atexit.register(report)
from wbc.apps.cli import main
code = main(sys.argv[1:])
sys.stdout.flush()
sys.exit(code)
"""

def run(args: list[str], cache: str) -> tuple[dict, str, str]:
    """Run the command in a fresh process on ``cache``; return (its record, stdout, stderr without the record)."""
    env = dict(os.environ, NUMBA_CACHE_DIR=cache)
    done = subprocess.run([sys.executable, "-c", _CHILD, *args], capture_output=True, text=True, env=env, check=False)
    lines = done.stderr.splitlines()
    record = next(json.loads(x[10:]) for x in reversed(lines) if x.startswith("FIRST_RUN "))
    record["exit"] = done.returncode
    rest = "\n".join(x for x in lines if not x.startswith("FIRST_RUN "))
    return record, done.stdout, rest


def main(argv: list[str] | None = None) -> int:
    """Run the command once and print its times (and, with ``--kernels``, what compiled)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cold", action="store_true", help="a new empty numba cache")
    parser.add_argument("--cache", default=None, help="the numba cache directory to use (kept)")
    parser.add_argument("--kernels", action="store_true", help="list the kernels compiled and their seconds")
    parser.add_argument("--output", default=None, help="write the command's stdout to this file")
    parser.add_argument("--json", default=None, help="write the child's record (and the load averages) to this file")
    parser.add_argument("command", nargs=argparse.REMAINDER)
    args = parser.parse_args(argv)
    command = [a for a in args.command if a != "--"]
    load_before = os.getloadavg()
    with tempfile.TemporaryDirectory() as fresh:
        cache = fresh if args.cold or args.cache is None else args.cache
        record, stdout, stderr = run(command, cache)
    record["load"] = [round(x, 2) for x in (*load_before, *os.getloadavg())]
    if args.json:
        with open(args.json, "w") as f:
            json.dump(record, f)
    if args.output:
        with open(args.output, "w") as f:
            f.write(stdout)
    kernels = record["kernels"]
    first = record["first_step_s"]
    print(f"{' '.join(command)}: first step {first if first is None else round(first, 2)} s "
          f"(CPU {record.get('first_step_cpu_s', float('nan')):.2f} s), "
          f"total {record['total_s']:.2f} s (CPU {record['total_cpu_s']:.2f} s), "
          f"compiled kernels from {record.get('switch_s', 0.0):.1f} s "
          f"(steps as Python {record.get('python_steps', 0)} of {record['steps']}), exit {record['exit']}, {len(kernels)} kernels compiled "
          f"({sum(k[1] for k in kernels):.1f} s); load average (1, 5, 15 min) before {record['load'][:3]}, "
          f"after {record['load'][3:]}")
    for line in stderr.splitlines():
        if line.startswith("wbc:"):
            print("  stderr:", line)
    if args.kernels:
        for name, seconds in sorted(kernels, key=lambda k: -k[1]):
            print(f"  {seconds:7.2f} s  {name}")
        print("  called from Python:", ", ".join(record["entries"]) or "none")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

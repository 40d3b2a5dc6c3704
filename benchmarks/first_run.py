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

    python benchmarks/first_run.py [--cold | --cache DIR] [--kernels] [--json FILE] [--output FILE] -- push --controller osc
    python benchmarks/first_run.py --compare cold.json warm.json     # or two logs, .npz or .csv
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
# The controller's step: its __call__ since the overhead round folded _step into it (an older tree's _step).
STEP = "_step" if hasattr(qp_controller.QPController, "_step") else "__call__"
step = getattr(qp_controller.QPController, STEP)

steps = [0]

def first(self, *args):
    steps[0] += 1
    if record["first_step_s"] is not None:
        return step(self, *args)
    record["python_at_first_step"] = interpreted is not None and interpreted.active()
    try:
        return step(self, *args)
    finally:
        record["first_step_s"] = time.perf_counter() - start
        record["first_step_cpu_s"] = time.process_time()

setattr(qp_controller.QPController, STEP, first)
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


#: Fields that are times of the run (the step's compute time), not its figures: left out of :func:`compare`.
TIMES = ("_us", "_us_p50", "_us_p99", "compute_us", "step_us", "wall", "seconds")


def _numbers(value, path=""):
    """Every number in a JSON value, by its path (lists and dicts walked), times of the run left out."""
    if isinstance(value, dict):
        for key, item in value.items():
            if not any(t in str(key) for t in TIMES):
                yield from _numbers(item, f"{path}.{key}")
    elif isinstance(value, list):
        for k, item in enumerate(value):
            yield from _numbers(item, f"{path}[{k}]")
    elif isinstance(value, (int, float)) and not isinstance(value, bool):
        yield path, float(value)
    else:
        yield path, value


def compare(a: str, b: str, rtol: float = 1e-6) -> tuple[int, float, list[str]]:
    """Compare two runs' figures: their ``--json`` outputs (``.json``), or their logs (``.npz``, ``.csv``).

    Returns (numbers compared, the largest relative difference, the paths
    that differ by more than ``rtol`` relative, or that are not numbers and differ).
    """
    import numpy as np

    if a.endswith(".npz"):
        x, y = np.load(a, allow_pickle=False), np.load(b, allow_pickle=False)
        pairs = [(k, x[k], y[k]) for k in x.files if not any(t in k for t in TIMES) and x[k].dtype.kind in "fiub"]
    elif a.endswith(".csv"):
        x, y = np.genfromtxt(a, delimiter=",", names=True), np.genfromtxt(b, delimiter=",", names=True)
        pairs = [(k, x[k], y[k]) for k in x.dtype.names if not any(t in k for t in TIMES)]
    else:
        with open(a) as f, open(b) as g:
            first, second = dict(_numbers(json.loads(f.read().strip().splitlines()[-1]))), dict(
                _numbers(json.loads(g.read().strip().splitlines()[-1])))
        bad = sorted(set(first) ^ set(second))
        pairs = []
        for key in sorted(set(first) & set(second)):
            u, w = first[key], second[key]
            if isinstance(u, float) and isinstance(w, float):
                pairs.append((key, np.array(u), np.array(w)))
            elif u != w:
                bad.append(key)
        return _differences(pairs, rtol, bad)
    return _differences(pairs, rtol, [])


def _differences(pairs, rtol, bad):
    import numpy as np

    worst, count = 0.0, 0
    for key, u, w in pairs:
        if u.shape != w.shape:
            bad.append(f"{key} (shape {u.shape} against {w.shape})")
            continue
        u, w = u.astype(float), w.astype(float)
        both = np.isfinite(u) & np.isfinite(w)
        if not np.array_equal(np.isfinite(u), np.isfinite(w)) or not np.array_equal(
                u[~both], w[~both], equal_nan=True):
            bad.append(f"{key} (not finite in one)")
        # relative to the larger of the two values, with a floor of 1e-9 of the field's largest magnitude (a
        # torque of 1e-15 N·m against 4e-15 is no difference of the run)
        scale = np.maximum(np.abs(u[both]), np.abs(w[both]))
        floor = 1e-9 * float(scale.max()) if scale.size else 0.0
        scale = np.maximum(scale, floor)
        rel = np.abs(u[both] - w[both]) / np.where(scale > 0, scale, 1.0)
        count += int(u.size)
        if rel.size:
            worst = max(worst, float(rel.max()))
            if rel.max() > rtol:
                bad.append(f"{key} ({rel.max():.2e})")
    return count, worst, bad


def switch(record: dict) -> str:
    """When the run's kernels switched from their Python twins to the compiled ones, in words."""
    if not record.get("python_at_first_step"):
        return "every step on the compiled kernels"
    if "switch_s" not in record:
        return f"every step as Python ({record['steps']}): the run ended before the background compile"
    return (f"steps as Python until {record['switch_s']:.1f} s ({record['python_steps']} of {record['steps']}), "
            "then compiled")


def main(argv: list[str] | None = None) -> int:
    """Run the command once and print its times (and, with ``--kernels``, what compiled)."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cold", action="store_true", help="a new empty numba cache")
    parser.add_argument("--cache", default=None, help="the numba cache directory to use (kept)")
    parser.add_argument("--kernels", action="store_true", help="list the kernels compiled and their seconds")
    parser.add_argument("--output", default=None, help="write the command's stdout to this file")
    parser.add_argument("--json", default=None, help="write the child's record (and the load averages) to this file")
    parser.add_argument("--compare", nargs=2, metavar=("A", "B"), default=None,
                        help="compare two runs' --json outputs or logs (.npz, .csv) to 1e-6 relative, times aside")
    parser.add_argument("command", nargs=argparse.REMAINDER)
    args = parser.parse_args(argv)
    if args.compare:
        count, worst, bad = compare(*args.compare)
        print(f"{count} numbers compared, largest relative difference {worst:.2e}"
              + (f"; over 1e-6: {', '.join(bad)}" if bad else "; none over 1e-6"))
        return 1 if bad else 0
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
          f"{switch(record)}, exit {record['exit']}, {len(kernels)} kernels compiled "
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

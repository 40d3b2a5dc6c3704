"""Time a fresh process from its start to its first control step, as ``wbc push --controller osc`` begins.

Each run is a new Python process that imports ``wbc``, builds the robot and
the ``osc`` controller (:func:`wbc.stacks.controller`), and makes one control
step; it reports the time from interpreter start to the end of that step. With
``--cold`` the numba cache points at an empty directory, so the kernels are
compiled (what the first process after an install pays, announced on stderr);
without it the cache of earlier processes is used.

Usage::

    python benchmarks/first_step.py [--runs 3] [--cold]
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

_CHILD = """
import time
start = time.perf_counter()
import numpy as np
from wbc import stacks
from wbc.robots import panda
from wbc.trajectory import Circle
robot = panda()
controller = stacks.controller("osc", robot, Circle())
controller.start(robot.home, np.zeros(robot.nv))
controller(robot.home, np.zeros(robot.nv), 0.0)
print(time.perf_counter() - start)
"""


def first_step_seconds(cold: bool) -> tuple[float, float, str]:
    """Run one fresh process; return (wall time of the process [s], its own time to the first step [s], stderr)."""
    env = dict(os.environ)
    with tempfile.TemporaryDirectory() as cache:
        if cold:
            env["NUMBA_CACHE_DIR"] = cache
        start = time.perf_counter()
        done = subprocess.run([sys.executable, "-c", _CHILD], capture_output=True, text=True, env=env, check=True)
        wall = time.perf_counter() - start
    return wall, float(done.stdout.strip().splitlines()[-1]), done.stderr


def main(argv: list[str] | None = None) -> int:
    """Run the processes and print their times."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=3, help="processes to time (default: 3)")
    parser.add_argument("--cold", action="store_true", help="an empty numba cache: compile the kernels")
    args = parser.parse_args(argv)
    for k in range(args.runs):
        wall, own, stderr = first_step_seconds(args.cold)
        note = " (announced: " + stderr.strip().splitlines()[-1] + ")" if "compiling" in stderr else ""
        print(f"run {k + 1}: process {wall:.2f} s, interpreter start to first step {own:.2f} s{note}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

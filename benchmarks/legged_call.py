"""The legged balance controller's call, timed alone on fixed states: one commit against another.

Builds the registry's standing stack of the Go2 or the G1 (``wbc.balance_stack.balance_controller``),
steps it on 200 states near the stance (the base's velocity drawn, seed 0), 15 passes, and prints the
p50 and p10 of ``controller(q, v, t)`` [µs] and the path of the last step. Run it from a worktree of
each commit, alternately, to compare two commits under the same load::

    PYTHONPATH=<worktree> python benchmarks/legged_call.py g1
"""

from __future__ import annotations

import sys
import time

import numpy as np

import wbc.apps.balance as balance


def main(argv: list[str] | None = None) -> None:
    name = (argv if argv is not None else sys.argv[1:] or ["g1"])[0]
    robot = balance.load(name)
    controller = balance.balance_controller(robot)
    q, v = balance.stance(robot), np.zeros(robot.nv)
    rng = np.random.default_rng(0)
    states = []
    for _ in range(200):
        moving = v.copy()
        moving[:6] = rng.normal(0.0, 0.05, 6)
        states.append((q.copy(), moving))
    t = 0.0
    for q_, v_ in states[:20]:  # warm-up: the first steps compile and warm the solver
        controller(q_, v_, t)
        t += 0.001
    times = []
    for _ in range(15):
        for q_, v_ in states:
            start = time.perf_counter_ns()
            controller(q_, v_, t)
            times.append(time.perf_counter_ns() - start)
            t += 0.001
    us = np.array(times) / 1e3
    print(f"{name} p50 {np.median(us):.1f} us p10 {np.percentile(us, 10):.1f} path {controller.last_path}")


if __name__ == "__main__":
    main()

"""Profile the compiled step against the lab's J^T law, hot, on the states of a push run.

The push scenario is run once with the OSC stack; its states are then replayed
through the OSC stack (compiled step on) and the J^T law, step by step, without
the simulation in between (warm caches: the floor of each step, where
``wbc bench`` measures them in the control loop). Prints each one's median step,
their ratio, the OSC stack's median phases and the median time of the compiled
kernel alone (timed by wrapping it).

Usage::

    python benchmarks/profile_compiled_step.py [--repeat 3]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import wbc.compiled_step as compiled_step
from wbc.baselines import JTImpedance
from wbc.robots import panda
from wbc.apps.scenario import Scenario, run
from wbc.stacks import osc_controller
from wbc.trajectory import Circle


def main(argv: list[str] | None = None) -> int:
    """Run the profile and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="replays of the run (default: 3)")
    args = parser.parse_args(argv)
    robot, scenario = panda(), Scenario(reference=Circle())
    osc = osc_controller(robot, scenario.reference, 1500.0, "daqp-native")
    log = run(robot, osc, scenario)
    jt = JTImpedance(robot, scenario.reference)
    kernel = compiled_step.two_level_step
    kernel_ns: list[int] = []

    def timed_kernel(*a: object) -> bool:
        start = time.perf_counter_ns()
        ok = kernel(*a)
        kernel_ns.append(time.perf_counter_ns() - start)
        return ok

    compiled_step.two_level_step = timed_kernel
    try:
        for _ in range(args.repeat):
            kernel_ns.clear()
            times = {"osc": [], "jt": []}
            phases: dict[str, list[float]] = {"dynamics": [], "assembly": [], "solve": []}
            for name, controller in (("osc", osc), ("jt", jt)):
                controller.reset()
                controller.start(log.q[0], log.qd[0])
                for q, v, t in zip(log.q, log.qd, log.t, strict=True):
                    start = time.perf_counter_ns()
                    controller(q, v, t)
                    times[name].append(time.perf_counter_ns() - start)
                    if name == "osc":
                        for key in phases:
                            phases[key].append(osc.phase_us[key])
            p50 = {name: float(np.median(ts)) * 1e-3 for name, ts in times.items()}
            print(
                f"osc {p50['osc']:.1f} us, jt {p50['jt']:.1f} us, ratio {p50['osc'] / p50['jt']:.2f}; "
                + ", ".join(f"{k} {np.median(v):.1f}" for k, v in phases.items())
                + f" us; kernel {np.median(kernel_ns) * 1e-3:.2f} us "
                f"({osc.compiled_step.steps} compiled steps so far)"
            )
    finally:
        compiled_step.two_level_step = kernel
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

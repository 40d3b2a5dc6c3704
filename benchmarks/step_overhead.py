"""Where a compiled arm step spends its time, phase by phase, on the states of the push scenario.

Runs from any tree's root (it reads only what both the current tree and older
ones have: ``wbc.apps.bench.STACKS``, ``controller.compiled_step`` and
:func:`wbc.kernels.assembly.assemble_step`), so two trees are compared by
running it in each, interleaved::

    python benchmarks/step_overhead.py --stacks osc impedance --rounds 5

It records the states of one push-scenario run of each stack in MuJoCo, then
replays them ``--rounds`` times, each phase in a pass of its own over the
states, one MuJoCo step of the plant between two timed calls (as in the
simulation loop; ``--hot`` for none):

* ``call``: ``controller(q, v, t)``, what ``wbc bench`` times;
* ``compiled``: the compiled step's own call (Pinocchio, the task inputs, the kernel);
* ``pinocchio``: its three Pinocchio passes alone;
* ``kernel``: :func:`~wbc.kernels.assembly.assemble_step` alone.

The medians over the states of each round, then the median over rounds, are
printed (``--json`` for one JSON object). ``call - compiled`` is the Python
around the compiled step (the controller and the formulation);
``compiled - pinocchio - kernel`` is the compiled shell's own Python.
"""

from __future__ import annotations

import argparse
import inspect
import json
import statistics
import sys
import time
from typing import Any

import mujoco
import numpy as np
import pinocchio as pin

from wbc.apps.bench import STACKS
from wbc.apps.scenario import Scenario, run
from wbc.controller import Controller
from wbc.kernels import assembly
from wbc.robots import panda

PHASES = ("call", "compiled", "pinocchio", "kernel")


class _Record(Controller):
    """Pass every step to ``inner`` and keep the state it saw."""

    def __init__(self, inner: Any) -> None:
        super().__init__(inner.robot)
        self.inner = inner
        self.states: list[tuple[np.ndarray, np.ndarray, float]] = []

    @property
    def reference(self) -> Any:
        return self.inner.reference

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        self.states.append((q.copy(), v.copy(), float(t)))
        return self.inner(q, v, t)

    def compute(self, q: np.ndarray, v: np.ndarray, t: float) -> np.ndarray:
        return self(q, v, t)


def _states(name: str, steps: int) -> list[tuple[np.ndarray, np.ndarray, float]]:
    robot = panda()
    scenario = Scenario(reference=robot.circle, duration=steps * robot.dt)
    recorder = _Record(STACKS[name].make(robot, scenario.reference, 1500.0, "proxsuite", True))
    run(robot, recorder, scenario)
    return recorder.states


def time_stack(name: str, steps: int, rounds: int, cold: bool) -> dict[str, float]:
    """Median per phase [µs] of one stack over ``rounds`` replays of its recorded states."""
    states = _states(name, steps)
    robot = panda()
    controller = STACKS[name].make(robot, robot.circle, 1500.0, "proxsuite", True)
    step = controller.compiled_step
    if step is None:
        msg = f"{name}: no compiled step"
        raise SystemExit(msg)
    model, data = step.model, step.data
    clock = time.perf_counter_ns
    kernel = assembly.assemble_step
    plant = mujoco.MjData(robot.mj_model)

    def pinocchio(q: np.ndarray, v: np.ndarray, t: float) -> None:
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        pin.crba(model, data, q)
        pin.nonLinearEffects(model, data, q, v)

    # The hybrid step's flag (frames made by a user's task) is a later argument: a tree before it has five.
    extra = (False,) if "frames_made" in inspect.signature(kernel.py_func).parameters else ()
    calls = {
        "call": controller,
        "compiled": lambda q, v, t: step(q, v, t, True),
        "pinocchio": pinocchio,
        "kernel": lambda q, v, t: kernel(step.plan, step.store, q, v, t, *extra),
    }
    per_round: dict[str, list[float]] = {p: [] for p in PHASES}
    for _ in range(rounds):
        for phase, call in calls.items():
            samples = []
            for q, v, t in states:
                if cold:  # what the simulation does between two control steps
                    mujoco.mj_step(robot.mj_model, plant)
                a = clock()
                call(q, v, t)
                samples.append(clock() - a)
            per_round[phase].append(statistics.median(samples) * 1e-3)
    return {p: statistics.median(values) for p, values in per_round.items()}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stacks", nargs="+", default=["osc", "impedance"])
    parser.add_argument("--steps", type=int, default=2000, help="states recorded per stack (1 ms each)")
    parser.add_argument("--rounds", type=int, default=5, help="replays of the recorded states")
    parser.add_argument("--hot", action="store_true", help="no MuJoCo step between two timed calls")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args(argv)
    out = {name: time_stack(name, args.steps, args.rounds, not args.hot) for name in args.stacks}
    if args.json:
        print(json.dumps(out))
        return 0
    for name, phases in out.items():
        shell = phases["compiled"] - phases["pinocchio"] - phases["kernel"]
        around = phases["call"] - phases["compiled"]
        cells = "  ".join(f"{p} {phases[p]:6.2f}" for p in PHASES)
        print(f"{name:12s} {cells}  shell {shell:5.2f}  around {around:5.2f}", file=sys.stdout)
    return 0


if __name__ == "__main__":
    sys.exit(main())

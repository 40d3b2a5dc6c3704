"""Where the Go2 walker's step spends its time: each phase's CPU time per 1 ms step of a 0.5 m/s trot.

    python benchmarks/walk_step_parts.py --duration 6 [--json out.json]

Runs the ``wbc walk`` trot (the walker, MuJoCo, the feet's measurements) and
times, per control step, with the thread's CPU clock: the whole
``Walker.step``; inside it the contact detector's update, the reference's
advance, the contacts' switching (force ramps), the swing and foothold
planning, the swing tasks' targets and ``controller.step``. "other" is the
whole step less those (Pinocchio's CoM and frame passes, the base's rotation,
the loop's Python). The phases are timed by wrapping the walker's own
callables on this instance (the walker's code is not changed); each wrapper
adds about a microsecond per call, reported as ``timer_overhead_us``. The
first 500 steps (compilation, the stand) are left out.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

import wbc.walker as walker_module
from wbc.apps import balance, walk
from wbc.apps.runner import Runner
from wbc.apps.sim import MujocoSim
from wbc.locomotion.swing import SwingTrajectory
from wbc.walker import Walker

WARMUP_STEPS = 500


class Clock:
    """Per-step CPU time [µs] of named phases, summed over their calls within the step."""

    def __init__(self) -> None:
        self.current: dict[str, float] = {}
        self.steps: list[dict[str, float]] = []

    def wrap(self, name: str, function: Any) -> Any:
        def timed(*args: Any, **kwargs: Any) -> Any:
            start = time.thread_time_ns()
            try:
                return function(*args, **kwargs)
            finally:
                self.current[name] = self.current.get(name, 0.0) + (time.thread_time_ns() - start) * 1e-3
        return timed

    def close_step(self) -> None:
        self.steps.append(self.current)
        self.current = {}


def overhead_us(n: int = 20000) -> float:
    """The wrapper's own CPU cost per call [µs] (a wrapped no-op)."""
    clock = Clock()
    noop = clock.wrap("noop", lambda: None)
    start = time.thread_time_ns()
    for _ in range(n):
        noop()
    return (time.thread_time_ns() - start) * 1e-3 / n


def run(duration: float, speed: float) -> dict[str, Any]:
    robot = balance.load("go2")
    walker = Walker(robot, walk.GAITS["trot"](), start=walk.GAIT_START_S)
    clock = Clock()
    walker.controller.step = clock.wrap("controller.step", walker.controller.step)
    walker._advance_reference = clock.wrap("reference", walker._advance_reference)  # noqa: SLF001
    walker._foothold = clock.wrap("foothold", walker._foothold)  # noqa: SLF001
    detector_update = type(walker.detector).update
    timed_update = clock.wrap("detector", detector_update)

    def update(*args: Any) -> Any:
        return timed_update(walker.detector, *args)  # the walker may replace its detector (a gait request)

    switching = walker_module.switch_contact
    walker_module.switch_contact = clock.wrap("switching", switching)
    plan, retarget = SwingTrajectory.plan, SwingTrajectory.retarget
    SwingTrajectory.plan = staticmethod(clock.wrap("swing plan", plan))  # type: ignore[method-assign]
    SwingTrajectory.retarget = clock.wrap("swing plan", retarget)  # type: ignore[method-assign]
    task_methods = {}
    for name in ("follow", "idle", "set_target", "desired"):
        cls = type(walker.swing_tasks[0])
        task_methods[name] = getattr(cls, name)
        setattr(cls, name, clock.wrap("swing targets", task_methods[name]))
    whole: list[float] = []
    step = walker.step

    def timed_step(*args: Any) -> Any:
        walker.detector.update = update
        start = time.thread_time_ns()
        result = step(*args)
        whole.append((time.thread_time_ns() - start) * 1e-3)
        clock.close_step()
        return result

    walker.step = timed_step
    try:
        measurements = walk.Measurements(robot, [c.offset for c in walker.contacts])
        driver = walk.WalkerDriver(walker, measurements)
        figures = walk.WalkLog(driver)
        hooks: list[Any] = [walk.Commands(walker, walk.Scenario(speed=(speed, 0.0))), measurements, figures]
        runner = Runner(robot, driver, hooks, sim=MujocoSim(robot))  # type: ignore[arg-type]
        runner.run(runner.steps_for(duration))
        summary = walk.summarise(robot, walker, figures)
    finally:
        walker_module.switch_contact = switching
        SwingTrajectory.plan, SwingTrajectory.retarget = staticmethod(plan), retarget  # type: ignore[method-assign]
        for name, method in task_methods.items():
            setattr(type(walker.swing_tasks[0]), name, method)
    names = ["detector", "reference", "switching", "swing plan", "foothold", "swing targets", "controller.step"]
    return {"fell": bool(summary["fell"]), "mean_speed_mps": summary["mean_speed_mps"],
            **phase_table(clock.steps, whole, names)}


def phase_table(steps: list[dict[str, float]], whole: list[float], names: list[str],
                counts: list[dict[str, int]] | None = None) -> dict[str, Any]:
    """Each phase's mean, p50, p99 and share of the whole step's mean [µs] after :data:`WARMUP_STEPS`.

    ``steps``: per step, each phase's time; ``whole``: per step, the whole step's; ``counts``: per step, each
    phase's calls (``calls_per_step`` in the rows when given). ``other`` is the whole less the phases.
    """
    steps, total = steps[WARMUP_STEPS:], np.array(whole[WARMUP_STEPS:])
    parts = {n: np.array([s.get(n, 0.0) for s in steps]) for n in names}
    parts["other"] = total - sum(parts[n] for n in names)
    rows = {n: {"mean_us": float(p.mean()), "p50_us": float(np.median(p)), "p99_us": float(np.percentile(p, 99)),
                "share_of_mean": float(p.mean() / total.mean())} for n, p in parts.items()}
    if counts is not None:
        for n in names:
            rows[n]["calls_per_step"] = float(np.mean([c.get(n, 0) for c in counts[WARMUP_STEPS:]]))
        rows["other"]["calls_per_step"] = 0.0
    return {"steps": int(total.size),
            "walker_step": {"mean_us": float(total.mean()), "p50_us": float(np.median(total)),
                            "p99_us": float(np.percentile(total, 99))},
            "parts": rows, "timer_overhead_us": overhead_us()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=6.0, help="simulated seconds [s]")
    parser.add_argument("--speed", type=float, default=0.5, help="the trot's forward speed [m/s]")
    parser.add_argument("--json", help="write the figures here")
    args = parser.parse_args()
    out = run(args.duration, args.speed)
    w = out["walker_step"]
    print(f"walker step CPU over {out['steps']} steps: mean {w['mean_us']:.0f} µs, p50 {w['p50_us']:.0f}, "
          f"p99 {w['p99_us']:.0f} (fell: {out['fell']}; wrapper {out['timer_overhead_us']:.2f} µs a call)")
    print(f"{'phase':<18}{'mean µs':>9}{'p50 µs':>9}{'p99 µs':>9}{'share':>8}")
    for name, row in out["parts"].items():
        print(f"{name:<18}{row['mean_us']:>9.1f}{row['p50_us']:>9.1f}{row['p99_us']:>9.1f}{row['share_of_mean']:>8.1%}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as stream:
            json.dump(out, stream, indent=1)


if __name__ == "__main__":
    main()

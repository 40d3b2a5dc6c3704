"""Where the G1 walker's step spends its time: each phase's CPU time per 1 ms step of the 0.3 m/s walk.

    python benchmarks/g1_step_parts.py --duration 5 [--json out.json] [--profile out.txt]

Runs the bench's ``g1-walk`` (``wbc walk --robot g1 --speed 0.3 0``: the
walker, MuJoCo, the soles' measurements) and times, per control step, with
the thread's CPU clock: the whole ``BipedWalker.step``; inside it the DCM
plan's evaluation, the contact detector's update, the contacts' switching,
the swing planning and re-aiming, the support polygon and the CoP feedback
(its clipping), the yaw plan, the swing and sole tasks' targets and
``controller.step``. "other" is the whole step less those (Pinocchio's
kinematics and CoM, the sole points, the loop's Python). The phases are timed
by wrapping the walker's own callables on this instance or class (the
walker's code is not changed; :mod:`benchmarks.walk_step_parts`'s way); each
wrapper adds about a microsecond a call, reported as ``timer_overhead_us``,
and the calls per step are counted. The first 500 steps (compilation, part
of the stand) are left out. ``--profile``: instead of the phases, cProfile
the walker's steps after the warm-up (cumulative and own time, top 45).
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import pstats
import sys
import time
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parent))

import wbc.biped_walker as biped_module  # noqa: E402
from walk_step_parts import WARMUP_STEPS, Clock, phase_table  # noqa: E402
from wbc.apps import biped_walk, walk  # noqa: E402
from wbc.apps.balance import load  # noqa: E402
from wbc.apps.runner import Runner  # noqa: E402
from wbc.apps.sim import MujocoSim  # noqa: E402
from wbc.locomotion.dcm import DcmPlan  # noqa: E402
from wbc.locomotion.swing import SwingTrajectory  # noqa: E402

NAMES = ["dcm plan", "detector", "switching", "swing plan", "support", "cop feedback", "yaw plan", "task targets",
         "controller.step"]


class CountingClock(Clock):
    """:class:`Clock` that also counts each phase's calls per step."""

    def __init__(self) -> None:
        super().__init__()
        self.calls: dict[str, int] = {}

    def wrap(self, name: str, function: Any) -> Any:
        timed = super().wrap(name, function)

        def counted(*args: Any, **kwargs: Any) -> Any:
            self.calls[name] = self.calls.get(name, 0) + 1
            return timed(*args, **kwargs)
        return counted


def _simulate(robot: Any, walker: Any, duration: float, on_step: Any) -> dict[str, Any]:
    step = walker.step

    def wrapped(*args: Any) -> Any:
        return on_step(step, *args)

    walker.step = wrapped
    measurements = walk.Measurements(robot, [c.offset for c in walker.contacts])
    driver = walk.WalkerDriver(walker, measurements)
    figures = biped_walk.BipedLog(driver)
    runner = Runner(robot, driver, [measurements, figures], sim=MujocoSim(robot))  # type: ignore[arg-type]
    runner.run(runner.steps_for(duration))
    return biped_walk.summarise_biped(robot, walker, figures, figures)


def _walker(duration: float) -> tuple[Any, Any]:
    robot = load("g1")
    scenario = biped_walk.biped_scenario(speed=(0.3, 0.0), duration=duration)
    return robot, biped_walk.make_walker(robot, scenario)


def profile(duration: float, top: int = 45) -> str:
    robot, walker = _walker(duration)
    profiler, count = cProfile.Profile(), [0]

    def on_step(step: Any, *args: Any) -> Any:
        count[0] += 1
        if count[0] <= WARMUP_STEPS:
            return step(*args)
        profiler.enable()
        try:
            return step(*args)
        finally:
            profiler.disable()

    summary = _simulate(robot, walker, duration, on_step)
    out = io.StringIO()
    out.write(f"{count[0] - WARMUP_STEPS} profiled walker steps; fell: {summary['fell']}\n")
    stats = pstats.Stats(profiler, stream=out)
    stats.sort_stats("tottime").print_stats(top)
    stats.sort_stats("cumulative").print_stats(top)
    return out.getvalue()


def run(duration: float) -> dict[str, Any]:
    robot, walker = _walker(duration)
    clock = CountingClock()
    walker.controller.step = clock.wrap("controller.step", walker.controller.step)
    walker.support = clock.wrap("support", walker.support)
    walker.feedback = clock.wrap("cop feedback", walker.feedback)
    saved: list[tuple[Any, str, Any]] = []

    def patch(owner: Any, attribute: str, name: str, static: bool = False) -> None:
        original = owner.__dict__[attribute]
        function = getattr(owner, attribute) if static else original  # a class method's, bound to its class
        saved.append((owner, attribute, original))
        wrapped = clock.wrap(name, function)
        setattr(owner, attribute, staticmethod(wrapped) if static else wrapped)

    patch(biped_module, "switch_contact", "switching")
    patch(SwingTrajectory, "plan", "swing plan", static=True)
    patch(SwingTrajectory, "retarget", "swing plan")
    patch(type(walker.detector), "update", "detector")
    patch(type(walker.yaw_plan), "heading", "yaw plan")
    patch(type(walker.yaw_plan), "sole", "yaw plan")
    patch(DcmPlan, "__call__", "dcm plan")
    for cls in {type(walker.swing_tasks[0]), type(walker.sole_tasks[0])}:
        for attribute in ("follow", "idle", "set_target", "desired"):
            if attribute in cls.__dict__:
                patch(cls, attribute, "task targets")
    whole: list[float] = []
    calls: list[dict[str, int]] = []

    def on_step(step: Any, *args: Any) -> Any:
        start = time.thread_time_ns()
        result = step(*args)
        whole.append((time.thread_time_ns() - start) * 1e-3)
        clock.close_step()
        calls.append(clock.calls)
        clock.calls = {}
        return result

    try:
        summary = _simulate(robot, walker, duration, on_step)
    finally:
        for owner, attribute, original in saved:
            setattr(owner, attribute, original)
    return {"fell": bool(summary["fell"]), **phase_table(clock.steps, whole, list(NAMES), calls)}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=5.0, help="simulated seconds [s]")
    parser.add_argument("--json", help="write the figures here")
    parser.add_argument("--profile", help="cProfile the walker's steps instead; write the table here")
    args = parser.parse_args()
    if args.profile:
        text = profile(args.duration)
        Path(args.profile).write_text(text, encoding="utf-8")
        print(text[:6000])
        return
    out = run(args.duration)
    w = out["walker_step"]
    print(f"walker step CPU over {out['steps']} steps: mean {w['mean_us']:.0f} µs, p50 {w['p50_us']:.0f}, "
          f"p99 {w['p99_us']:.0f} (fell: {out['fell']}; wrapper {out['timer_overhead_us']:.2f} µs a call)")
    print(f"{'phase':<18}{'mean µs':>9}{'p50 µs':>9}{'p99 µs':>9}{'share':>8}{'calls':>7}")
    for name, row in out["parts"].items():
        print(f"{name:<18}{row['mean_us']:>9.1f}{row['p50_us']:>9.1f}{row['p99_us']:>9.1f}{row['share_of_mean']:>8.1%}"
              f"{row['calls_per_step']:>7.2f}")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as stream:
            json.dump(out, stream, indent=1)


if __name__ == "__main__":
    main()

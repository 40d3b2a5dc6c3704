"""The bench's time estimate follows each row's measured pace, and no set-up is timed as a step (issue 31 (e))."""

from __future__ import annotations

import io

import pytest

from wbc.apps import bench
from wbc.apps.bench import ProgressBar


class Clock:
    def __init__(self) -> None:
        self.now = 0.0

    def __call__(self) -> float:
        return self.now


@pytest.fixture
def clock(monkeypatch):
    c = Clock()
    monkeypatch.setattr(bench.time, "monotonic", c)
    return c


def run_row(bar: ProgressBar, clock: Clock, label: str, steps: int, pace_s: float, setup_s: float = 0.0,
            slow_chunk_s: float = 0.0) -> None:
    """``steps`` steps of ``label`` in chunks of 100 at ``pace_s`` a step, after ``setup_s``; one chunk slower."""
    for k in range(steps // 100):
        clock.now += 100 * pace_s + (setup_s if k == 0 else 0.0) + (slow_chunk_s if k == 3 else 0.0)
        bar.advance(100, label)
    bar.row_done(label)


def test_one_slow_step_does_not_set_the_estimate(clock):
    """A row with a 7-s step among 10 ms steps: the next row of 1000 steps is estimated at about 10 s, its set-up."""
    plan = ["osc/proxqp (cold)", "osc/proxqp (warm)"]
    bar = ProgressBar(2000, stream=io.StringIO(), plan=plan)
    run_row(bar, clock, plan[0], 1000, pace_s=0.01, setup_s=1.0, slow_chunk_s=7.0)
    assert bar.seconds_left() == pytest.approx(1000 * 0.01 + 1.0, rel=0.05)
    # the mean pace so far (what the bar used to say) would be 19 s for the 11 s left
    assert clock.now / 0.5 - clock.now > 1.6 * bar.seconds_left()


def test_a_row_not_begun_takes_its_solvers_pace(clock):
    """After a slow solver's row and a fast one's, a later row on the slow solver is estimated at its pace."""
    plan = ["osc/osqp (cold)", "osc/daqp-native (cold)", "impedance/osqp (cold)", "impedance/daqp-native (cold)"]
    bar = ProgressBar(4000, stream=io.StringIO(), plan=plan)
    run_row(bar, clock, plan[0], 1000, pace_s=0.05)
    run_row(bar, clock, plan[1], 1000, pace_s=0.01)
    assert bar.seconds_left() == pytest.approx(1000 * 0.05 + 1000 * 0.01, rel=0.05)
    # half-way through the third row: its own pace for its rest
    for _ in range(5):
        clock.now += 100 * 0.04
        bar.advance(100, plan[2])
    assert bar.seconds_left() == pytest.approx(500 * 0.04 + 1000 * 0.01, rel=0.05)


def test_without_a_plan_the_estimate_is_the_steps_pace(clock):
    bar = ProgressBar(1000, stream=io.StringIO())
    assert bar.seconds_left() != bar.seconds_left()  # NaN before any step
    for _ in range(3):
        clock.now += 100 * 0.02
        bar.advance(100, "jt")
    assert bar.seconds_left() == pytest.approx(700 * 0.02)


def test_the_level_kernels_load_before_the_first_timed_step(monkeypatch):
    """Loading (or compiling, 16 s on an empty cache) the level-by-level kernels is set-up, never a timed step."""
    from wbc.apps.bench_stacks import Configuration
    from wbc.robots import panda

    order = []
    monkeypatch.setattr(bench, "prepare_level_kernels", lambda: order.append("prepare"))
    robot = panda()
    config = Configuration("osc", "daqp-native", False)
    recorder_step = bench._Recorder.step  # the runner's entry point, around the timed call

    def step(self, q, v, t):
        order.append("step")
        return recorder_step(self, q, v, t)

    monkeypatch.setattr(bench._Recorder, "step", step)
    bench.run_configuration(config, steps=20, warmup=5, kp=1500.0, progress=None, robot=robot)
    assert order[0] == "prepare"
    assert order.count("prepare") == 1
    assert order.count("step") == 20

"""``wbc balance --robot go2 --step-recovery``: the Go2 stands on the walker and trots in place when pushed past its feet.

The Go2 stands with :class:`wbc.walker.Walker` (its stand gait, a zero
command). When the measured capture point :math:`c + \\dot c / \\omega`
leaves the feet's support polygon, the walker is asked for a trot
(:meth:`~wbc.walker.Walker.request`) with the command still zero: its
footholds' capture term (:class:`~wbc.locomotion.RaibertFoothold`) puts the
swinging feet where the body is going, and after :data:`TROT_CYCLES` cycles
it is asked to stand again. Only the walker's public API is used.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc.apps.balance import load
from wbc.apps.runner import Hook, Runner
from wbc.apps.scenario import PushHook
from wbc.apps.walk import Measurements, WalkerDriver, WalkLog, simulate, summarise
from wbc.locomotion import Gait, SupportPolygon
from wbc.walker import Walker

if TYPE_CHECKING:
    from wbc.apps.scenario import Scenario

#: The recovery trot: period [s], duty [-]; how many cycles before standing again; the stand's cycle [s].
#: Its duty is longer than the walking trot's 0.55: on a diagonal pair alone the trunk sank 14 cm of its 33.5 cm
#: while the legs braked a 200 N x 0.1 s lateral push (the knees at their 45.4 N·m); at 0.7 the four feet share
#: 30 % of each cycle and it sinks 9 cm, the knees within their limits.
TROT_PERIOD_S, TROT_DUTY, TROT_CYCLES, STAND_CYCLE_S = 0.4, 0.7, 3, 0.02


class CaptureTrigger(Hook):
    """Trot when the capture point leaves the feet; stand again :data:`TROT_CYCLES` cycles later."""

    def __init__(self, walker: Walker) -> None:
        self.walker = walker
        self.data = walker.robot.pin_model.createData()
        self.trot_until: float | None = None
        self.trots = 0

    def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Check the capture point against the feet on the ground."""
        if self.trot_until is not None:
            if t >= self.trot_until:
                self.walker.request(Gait.stand(period=STAND_CYCLE_S), t)
                self.trot_until = None
            return
        com = pin.centerOfMass(self.walker.robot.pin_model, self.data, q, v)
        capture = com[:2] + self.data.vcom[0][:2] / math.sqrt(9.81 / com[2])
        support = SupportPolygon.from_points(runner.sim.foot_positions()[:, :2])
        if not support.contains(capture):
            start = self.walker.request(Gait.trot(TROT_PERIOD_S, TROT_DUTY), t)
            self.trot_until = start + TROT_CYCLES * TROT_PERIOD_S
            self.trots += 1


def run_go2_stepping(scenario: Scenario, video: str | None = None, fps: float = 25.0) -> tuple[dict[str, Any], WalkLog]:
    """Run a Go2 ``--step-recovery`` scenario; the Go2 walk's figures with ``steps_taken`` and ``recovery_trots``."""
    robot = load("go2")
    walker = Walker(robot, Gait.stand(period=STAND_CYCLE_S), start=0.5)
    measurements = Measurements(robot, [c.offset for c in walker.contacts])
    driver = WalkerDriver(walker, measurements)
    figures = WalkLog(driver)
    push = PushHook(scenario.push)
    trigger = CaptureTrigger(walker)
    hooks: list[Hook] = [trigger, push, measurements, figures]
    runner, frames = simulate(robot, driver, hooks, scenario.duration, video, fps, scenario.q0)
    summary = summarise(robot, walker, figures)
    summary["steps_taken"] = int(sum(len(ts) for ts in walker.detector.latest.touchdown_times))
    summary["recovery_trots"] = trigger.trots
    base = figures.array("base")
    summary["max_base_disp_m"] = float(np.max(np.linalg.norm(base - base[0], axis=1)))
    summary["min_base_height_m"] = float(np.min(base[:, 2]))  # the trunk's lowest, against base[0, 2] standing
    if frames is not None and video is not None:
        from wbc.apps.balance import render_balance_video

        render_balance_video(robot, frames, push, video, "go2, contact QP, step recovery")
    return summary, figures

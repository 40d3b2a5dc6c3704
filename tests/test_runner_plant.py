"""The one plant for every robot, and the runner reading each step's result.

The plant (:class:`wbc.apps.sim.MujocoSim`) holds a fixed or a floating base: its state is read and set in
Pinocchio's coordinates, checked here against MuJoCo's own arrays. The runner takes each step's
:class:`wbc.StepResult` and counts the fallback rungs from it, checked against a controller whose rungs are
known in advance.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

import wbc
from wbc.apps.balance import LeggedSim
from wbc.apps.runner import Hook, Runner
from wbc.apps.sim import MujocoSim
from wbc.controller import Controller, StepResult
from wbc.exceptions import TaskDefinitionError
from wbc.robots.legged import stance
from wbc.status import Rung, Violation


@pytest.fixture(scope="module")
def go2():
    return wbc.go2()


def test_the_legged_plant_is_the_one_plant(go2):
    assert LeggedSim is MujocoSim
    sim = MujocoSim(go2)
    q, v = sim.observe()
    assert q == pytest.approx(stance(go2), abs=1e-12), "a floating robot starts in its balance stance"
    assert v == pytest.approx(np.zeros(go2.nv), abs=1e-12)


def test_a_floating_state_goes_in_and_out_in_pinocchios_coordinates(go2, rng):
    q0 = stance(go2).copy()
    quat = rng.standard_normal(4)
    q0[3:7] = quat / np.linalg.norm(quat)  # x, y, z, w
    q0[7:] += 0.05 * rng.standard_normal(go2.na)
    v0 = 0.3 * rng.standard_normal(go2.nv)
    sim = MujocoSim(go2, q0, v0)
    d = sim.data
    x, y, z, w = q0[3:7]
    assert d.qpos[3:7] == pytest.approx([w, x, y, z], abs=1e-15), "MuJoCo's quaternion is w first"
    R = go2.base_rotation(q0)
    assert d.qvel[:3] == pytest.approx(R @ v0[:3], abs=1e-12), "MuJoCo's free-joint velocity is in the world"
    assert d.qvel[3:6] == pytest.approx(v0[3:6], abs=1e-15), "and its angular velocity in the base frame"
    mujoco.mj_step1(sim.model, d)  # what observe() computes, from the arrays set
    q, v = sim.observe()
    assert q == pytest.approx(q0, abs=1e-12) and v == pytest.approx(v0, abs=1e-12)


def test_the_arm_plant_has_no_feet_and_a_legged_one_no_flange(robot, go2):
    assert MujocoSim(robot).foot_positions().shape == (0, 3)
    sim = MujocoSim(go2)
    assert sim.foot_positions().shape == (len(go2.feet), 3)
    with pytest.raises(TaskDefinitionError, match=r"^the MuJoCo model of 'go2' has no flange sensors"):
        sim.flange_wrench()


def test_the_legged_push_moves_the_base_as_mujoco_applies_it(go2):
    """A push on the base through the plant against the same force written into MuJoCo's ``xfrc_applied``."""
    force = np.array([0.0, 80.0, 0.0])
    pushed, by_hand = MujocoSim(go2), MujocoSim(go2)
    pushed.set_push(force, go2.base_frame)
    base = go2.mj_model.body(go2.base_frame).id
    tau = np.zeros(go2.na)
    for _ in range(20):
        pushed.observe()
        pushed.step(tau, push=True)
        by_hand.observe()
        xfrc = np.zeros((go2.mj_model.nbody, 6))
        xfrc[base, :3] = force
        by_hand.step(tau, xfrc=xfrc)
    assert pushed.data.qpos == pytest.approx(by_hand.data.qpos, abs=1e-12)
    assert pushed.data.qpos[1] > MujocoSim(go2).data.qpos[1] + 1e-4, "pushed along +y"


class Scripted(Controller):
    """Gravity-free zero torques whose step reports the rungs of a script, one per step."""

    name = "scripted"

    def __init__(self, robot, rungs):
        super().__init__(robot)
        self.rungs = list(rungs)
        self.k = 0

    def compute(self, q, v, t):
        return np.zeros(self.robot.nv)

    def step(self, q, v, t):
        rung = self.rungs[self.k]
        self.k += 1
        violations = (Violation("JointVelocityLimit", "joint1", 0.5, "upper"),) if rung is Rung.RELAXED else ()
        return StepResult(self(q, v, t), None, rung, rung.value, reason=f"step {self.k - 1}",
                          violations=violations, forces={"foot": np.full(3, float(self.k))})


class Results(Hook):
    def __init__(self):
        self.seen = []

    def after(self, runner, k, t, q, v, tau, compute_us):
        self.seen.append(runner.result)


def test_the_runner_counts_the_rungs_of_the_steps_results(robot):
    rungs = [Rung.QP, Rung.QP, Rung.JT, Rung.RELAXED, Rung.QP, Rung.BRAKE, Rung.RELAXED, Rung.QP]
    controller = Scripted(robot, rungs)
    results = Results()
    runner = Runner(robot, controller, [results])
    runner.run(len(rungs))
    assert [r.rung for r in results.seen] == rungs, "each hook sees the result of its own step"
    assert [r.forces["foot"][0] for r in results.seen] == [1.0 + i for i in range(len(rungs))]
    assert runner.fallbacks == {"relaxed": 2, "jt": 1, "brake": 1}
    first = runner.first_fallback
    assert first == {"level": "jt", "t_s": pytest.approx(2 * runner.dt), "reason": "step 2", "violations": [],
                     "shortfalls": [], "kept_levels": []}


def test_a_plain_driver_runs_and_its_results_hold_its_torque(robot):
    """A driver with no step (``driver(q, v, t) -> tau``): each result is its torque, no fallback counted."""

    class Driver:
        def reset(self):
            pass

        def start(self, q, v):
            pass

        def __call__(self, q, v, t):
            return np.full(robot.nv, 0.1)

    results = Results()
    runner = Runner(robot, Driver(), [results])
    runner.run(3)
    assert all(r.tau == pytest.approx(np.full(robot.nv, 0.1)) and r.path == "driver" for r in results.seen)
    assert runner.fallbacks == {"relaxed": 0, "jt": 0, "brake": 0} and runner.first_fallback is None


class Zero:
    """A driver commanding no torque."""

    def __init__(self, n):
        self.n = n

    def reset(self):
        pass

    def start(self, q, v):
        pass

    def __call__(self, q, v, t):
        return np.zeros(self.n)


class Pushed(Hook):
    def __init__(self):
        self.steps = []

    def after(self, runner, k, t, q, v, tau, compute_us):
        if runner.push_active:
            self.steps.append(k)


@pytest.mark.parametrize(("start", "duration"), [(0.05, 0.02), (0.013, 0.007), (0.0, 0.001)])
def test_the_legged_push_acts_its_duration_in_steps_from_the_step_at_its_start(go2, start, duration):
    """The balance push is the push run's hook: ``duration / dt`` steps, the first the one at ``start``."""
    from wbc.apps.balance import legged_push

    pushed = Pushed()
    push = legged_push((0.0, 50.0, 0.0), go2.base_frame, start, duration)
    runner = Runner(go2, Zero(go2.na), [push, pushed])
    runner.run(80)
    first = round(start / runner.dt)
    assert pushed.steps == list(range(first, first + round(duration / runner.dt)))


class Constant(Controller):
    """A torque of ``value`` on every joint."""

    def __init__(self, robot, value):
        super().__init__(robot)
        self.value = value

    def compute(self, q, v, t):
        return np.full(self.robot.nv, self.value)


class Seen(Hook):
    """Records the phases it is called at, as ``(phase, k)``; ``skips`` names the phases its does() declines."""

    def __init__(self, seen, skips=()):
        self.seen, self.skips = seen, skips

    def does(self, phase):
        return phase not in self.skips and super().does(phase)

    def before(self, runner, k, t, q, v):
        self.seen.append(("before", k))

    def after(self, runner, k, t, q, v, tau, compute_us):
        self.seen.append(("after", k))


class Duck:
    """A hook that is no wbc Hook (no does()): every phase is called."""

    def __init__(self, seen):
        self.seen = seen

    def start(self, runner):
        pass

    def before(self, runner, k, t, q, v):
        self.seen.append(("duck before", k))

    def command(self, runner, k, t, tau):
        self.seen.append(("duck command", k))
        return tau

    def after(self, runner, k, t, q, v, tau, compute_us):
        self.seen.append(("duck after", k))


def test_a_hook_does_the_phases_it_has_its_own_method_for():
    assert [Hook().does(p) for p in ("before", "command", "after")] == [False, False, False]
    assert [Seen([]).does(p) for p in ("before", "command", "after")] == [True, False, True]
    plain = Hook()
    plain.after = lambda *_: None  # a method set on the instance is its own
    assert plain.does("after") and not plain.does("before")


def test_a_log_does_before_only_when_a_set_records_before():
    from wbc.apps.log import Columns, Log

    class After(Columns):
        names = ("x",)

        def after(self, log, runner, k, t, q, v, tau, compute_us):
            log.append("x", k)

    class Both(After):
        names = ("y",)

        def before(self, log, runner, k, t, q, v):
            log.append("y", k)

    assert (Log(After()).does("before"), Log(After()).does("after"), Log(After()).does("command")) == (
        False, True, False)
    assert Log(After(), Both()).does("before")


def test_the_runner_calls_what_the_hooks_do_and_reads_new_hooks_and_controllers(robot):
    seen = []
    runner = Runner(robot, Constant(robot, 0.0), [Seen(seen, skips=("after",)), Duck(seen)])
    runner.step()
    assert seen == [("before", 0), ("duck before", 0), ("duck command", 0), ("duck after", 0)], (
        "a phase a hook declines is not called; an object without does() is called at every phase")
    seen.clear()
    runner.hooks = [Seen(seen)]  # a new list: read at the next step
    runner.controller = Constant(robot, 1.5)  # the live viewer's switch: takes the next step
    tau = runner.step()
    assert seen == [("before", 1), ("after", 1)]
    assert tau == pytest.approx(np.full(robot.nv, 1.5))
    assert runner.result.tau == pytest.approx(np.full(robot.nv, 1.5))

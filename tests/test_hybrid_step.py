"""A user's task without a compiled form: the hybrid step gives the general path's torque.

The controller keeps the compiled step for the shipped tasks and limits and
evaluates the user's task once per step in Python, its rows written into the
kernel's workspace (:mod:`wbc.compiled_stack`). Against a controller built
with ``compiled=False`` (the general path, every task in Python) on random
states: 1e-9 N·m where the closed form took the step (no limit active), and
where a limit is active and both call the solver (DAQP, an exact active-set
method, on inputs equal to round-off). The user's task at the OSC task's level
(a weighted compromise) and one below (strict priority). The step names the
path ``hybrid``; a task whose rows change in number lays the step out again;
the library's own task without a compiled form keeps the general path.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import random_state

from wbc import QPController, Stack
from wbc.apps.bench_custom import FRAME, PointHoldTask, osc_custom, user_task
from wbc.compiled_stack import python_task
from wbc.limits import default_limits
from wbc.objective import Residual
from wbc.tasks import HybridForceTask, OSCTask, PostureTask
from wbc.trajectory import Fixed

TOL_NM = 1e-9


def build(robot, target, point, priority, compiled, solver="daqp-native"):
    stack = Stack(robot, default_limits(robot))
    stack.add(OSCTask(robot, 1500.0, damping_ratio=1.0, reference=Fixed(target)), priority=0)
    stack.add(PostureTask(robot, stiffness=10.0), priority=1)
    stack.add(PointHoldTask(robot, FRAME, point), priority=priority, weight=0.5)
    return QPController(stack, solver, compiled=compiled, second_opinion=None)


@pytest.mark.parametrize("priority", [0, 1])
def test_random_states_give_the_general_path_torque(robot, rng, priority):
    ee, forearm = robot.frame(robot.ee_frame), robot.frame(FRAME)
    steps = {"hybrid": 0, "solver": 0}
    for k in range(40):
        if k % 4 == 3:  # anywhere, fast: limits active
            q, v = random_state(robot, rng, speed=0.5)
        else:  # calm: often no limit active
            q = robot.home + rng.uniform(-0.3, 0.3, robot.nv)
            v = rng.uniform(-0.1, 0.1, robot.nv) * robot.limits.v_max
        state = robot.compute_state(q, np.zeros(robot.nv), (ee, forearm))
        target = state.frame(ee).position + rng.uniform(-0.03, 0.03, 3)
        point = state.frame(forearm).position + rng.uniform(-0.03, 0.03, 3)
        hybrid, general = (build(robot, target, point, priority, compiled) for compiled in (True, False))
        assert hybrid.compiled_step is not None and hybrid.compiled_step.hybrid
        assert general.compiled_step is None
        t = float(rng.uniform(0.0, 5.0))
        a, b = hybrid.step(q, v, t), general.step(q, v, t)
        closed = general.qp.info.closed_form
        assert hybrid.qp.info.closed_form == closed
        if closed:
            assert a.path == "hybrid", a.path
            assert a.phase_us["solve"] == 0.0
            steps["hybrid"] += 1
        else:
            assert a.path == b.path, (a.path, b.path)
            steps["solver"] += 1
        np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=TOL_NM * max(1.0, float(np.max(np.abs(b.tau)))))
        np.testing.assert_allclose(a.ddq, b.ddq, rtol=0, atol=TOL_NM * max(1.0, float(np.max(np.abs(b.ddq)))))
    assert steps["hybrid"] > 0 and steps["solver"] > 0, steps


def test_a_run_steps_on_the_hybrid_path_and_tracks_like_the_general_path(robot):
    from wbc.apps.scenario import Scenario, run

    scenario = Scenario(reference=robot.circle, duration=0.5)
    hybrid = osc_custom(robot, scenario.reference, 1500.0, "daqp-native", False)
    general = osc_custom(robot, scenario.reference, 1500.0, "daqp-native", False, compiled=False)
    log = run(robot, general, scenario)
    for c in (hybrid, general):
        c.reset()
        c.start(log.q[0], log.qd[0])
    paths = []
    for q, v, t in zip(log.q, log.qd, log.t, strict=True):
        a, b = hybrid.step(q, v, t), general.step(q, v, t)
        paths.append(a.path)
        if general.qp.info.closed_form:
            np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=TOL_NM * max(1.0, float(np.max(np.abs(b.tau)))))
    assert paths.count("hybrid") > 0.5 * len(paths), {p: paths.count(p) for p in set(paths)}
    assert user_task(hybrid) is not None and python_task(user_task(hybrid))


class _Growing(PointHoldTask):
    """A user's task whose rows change in number: 2 rows (x, y), then 3 after ``switch`` [s]."""

    switch = 0.5

    def compute_residual(self, state, t):
        residual = super().compute_residual(state, t)
        rows = 3 if t >= self.switch else 2
        return Residual(residual.A[:rows], residual.b[:rows])


def test_rows_changing_in_number_lay_the_step_out_again(robot, rng):
    forearm = robot.frame(FRAME)
    q = robot.home + rng.uniform(-0.1, 0.1, robot.nv)
    v = rng.uniform(-0.05, 0.05, robot.nv)
    point = robot.compute_state(q, v, (forearm,)).frame(forearm).position + 0.01

    def make(compiled):
        stack = Stack(robot)
        stack.add(PostureTask(robot, stiffness=10.0), priority=1)
        stack.add(_Growing(robot, FRAME, point), priority=0)
        return QPController(stack, compiled=compiled, second_opinion=None)

    hybrid, general = make(True), make(False)
    for t in (0.0, 0.1, 0.6, 0.7):
        a, b = hybrid.step(q, v, t), general.step(q, v, t)
        np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=TOL_NM * max(1.0, float(np.max(np.abs(b.tau)))))
        assert a.path == b.path or (a.path == "hybrid" and b.path == "kkt"), (a.path, b.path)
        growing = next(task for task in hybrid.tasks if isinstance(task, _Growing))
        assert hybrid.compiled_step.user_dims[growing] == (3 if t >= 0.5 else 2)


def test_the_library_s_own_task_without_a_compiled_form_keeps_the_general_path(robot):
    task = HybridForceTask(robot)
    assert not python_task(task)
    stack = Stack(robot)
    stack.add(task)
    assert QPController(stack).compiled_step is None


def test_a_variant_of_a_shipped_task_runs_its_own_formulas_in_the_hybrid_step(robot, rng):
    class Mirrored(OSCTask):
        """A user's variant whose error the compiled form does not know."""

        def errors(self, ee, t):
            e, ed, xdd = super().errors(ee, t)
            return -e, -ed, xdd

    def make(compiled):
        stack = Stack(robot, default_limits(robot))
        stack.add(Mirrored(robot, 1500.0, reference=robot.circle), priority=0)
        stack.add(PostureTask(robot), priority=1)
        return QPController(stack, compiled=compiled, second_opinion=None)

    hybrid, general = make(True), make(False)
    assert hybrid.compiled_step.hybrid
    for _ in range(5):
        q = robot.home + rng.uniform(-0.2, 0.2, robot.nv)
        v = rng.uniform(-0.05, 0.05, robot.nv) * robot.limits.v_max
        for c in (hybrid, general):
            c.reset()
        a, b = hybrid.step(q, v, 0.0), general.step(q, v, 0.0)
        np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=TOL_NM * max(1.0, float(np.max(np.abs(b.tau)))))


def test_the_bench_has_the_osc_custom_row_with_its_user_task_time():
    from wbc.apps.bench import run_benchmark

    result = run_benchmark(stacks=["osc-custom"], solvers=["daqp-native"], steps=700, warmup=350)  # past the start-up, which binds the rate band
    rows = {row["stack"]: row for row in result.to_json()["rows"]}
    row = rows["osc-custom"]
    assert row["path_share"].get("hybrid", 0.0) > 0.5, row["path_share"]
    assert row["user_task_us"] > 0.0 and row["user_task_warm_us"] > 0.0
    assert rows["jt"]["user_task_us"] is None

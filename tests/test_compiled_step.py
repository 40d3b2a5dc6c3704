"""Every stack's compiled step (wbc.compiled_stack) gives the reference path's torque.

(a) Runs: the push scenario replayed step by step through a controller with
    the compiled step and one with ``compiled=False`` (the readable
    reference path), for the shipped stacks and the composed ones
    (``osc-pose``, ``osc-3level``, ``osc-2task``), and the ``osc`` stack at
    6000 N/m under a 250 N push (limits bind on many steps). Where the
    reference took the closed form, both agree to 1e-9 N·m. Where both ran
    the solver, the solver's inputs agree to round-off, and its answer to what
    its conditioning allows: the level-by-level QPs keep the levels above to
    within a relative slack of 1e-9, a thin feasible set, and a 1e-16 change
    of input changed DAQP's active-set path and a torque by up to 2e-4 N·m
    (measured on ``osc-3level``); the torque-rate band carries such a
    difference to the next steps. There 1e-3 N·m is asked (the lab's runs, solved by DAQP, an exact active-set
    method; proxsuite's iterates on those thin sets moved a three-level
    stack's torque across its whole 2 N·m band between the two paths) and,
    at 6000 N/m, where a difference can move a torque across its band, the
    closed-form steps only.
    Each run counts the steps of each path, and each path must have run.
(b) Random states, targets, gains and previous torques: the same.
(c) A gain changed between steps is read at the next step.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import random_state

from wbc.apps.scenario import Push, Scenario, run
from wbc.stacks import (
    impedance_controller,
    osc_2task_controller,
    osc_3level_controller,
    osc_controller,
    osc_pose_controller,
)
from wbc.trajectory import Circle, Fixed

STACKS = {
    "impedance": impedance_controller,
    "osc": osc_controller,
    "osc-pose": osc_pose_controller,
    "osc-3level": osc_3level_controller,
    "osc-2task": osc_2task_controller,
}
TOL_NM = 1e-9
#: Agreement where both paths ran the solver, on the lab's runs [N·m] (module docstring).
SOLVER_TOL_NM = 1e-3


def pair(make, robot, reference, kp=1500.0, solver="proxsuite", **kwargs):
    return (
        make(robot, reference, kp, solver, **kwargs),
        make(robot, reference, kp, solver, compiled=False, **kwargs),
    )


def replay(compiled, reference, log):
    """Feed both controllers the states of ``log``.

    Returns the largest torque difference on the reference's closed-form
    steps and on its solver steps [N·m], and the number of each.
    """
    for c in (compiled, reference):
        c.reset()
        c.start(log.q[0], log.qd[0])
    worst = {"closed": 0.0, "solver": 0.0}
    steps = {"closed": 0, "solver": 0}
    for q, v, t in zip(log.q, log.qd, log.t, strict=True):
        a, b = compiled(q, v, t), reference(q, v, t)
        path = "closed" if reference.qp.info.closed_form else "solver"
        assert compiled.qp.info.closed_form == reference.qp.info.closed_form, f"t = {t}: the paths chose differently"
        steps[path] += 1
        worst[path] = max(worst[path], float(np.max(np.abs(a - b))))
        assert compiled.status.rung == reference.status.rung
    return worst, steps


@pytest.mark.slow
@pytest.mark.parametrize("stack", sorted(STACKS))
def test_runs_give_the_reference_torque(robot, stack):
    scenario = Scenario(reference=Circle(), duration=3.0)
    compiled, reference = pair(STACKS[stack], robot, scenario.reference, solver="daqp-native")
    assert compiled.compiled_step is not None
    assert reference.compiled_step is None
    log = run(robot, reference, scenario)
    worst, steps = replay(compiled, reference, log)
    assert worst["closed"] <= TOL_NM, f"{stack}: closed-form torques differ by {worst['closed']:.3e} N·m"
    assert worst["solver"] <= SOLVER_TOL_NM, f"{stack}: solver torques differ by {worst['solver']:.3e} N·m"
    assert steps["closed"] > 0.5 * len(log.t), f"{stack}: the closed form ran {steps['closed']} of {len(log.t)} steps"
    assert steps["solver"] > 0, f"{stack}: the start-up binds the torque-rate band: the solver must run there"
    assert compiled.compiled_step.steps == steps["closed"]
    assert compiled.compiled_step.declined == steps["solver"]


@pytest.mark.slow
def test_a_stiff_hard_push_gives_the_reference_torque_on_closed_form_steps(robot):
    scenario = Scenario(reference=Circle(), push=Push(force=(250.0, 0.0, 0.0)), duration=3.0)
    compiled, reference = pair(osc_controller, robot, scenario.reference, 6000.0)
    log = run(robot, reference, scenario)
    worst, steps = replay(compiled, reference, log)
    assert worst["closed"] <= TOL_NM
    assert steps["closed"] > 0 and steps["solver"] > 0.1 * len(log.t), steps


@pytest.mark.parametrize("stack", sorted(STACKS))
def test_random_states_give_the_reference_torque(robot, stack, rng):
    steps = {"closed": 0, "solver": 0}
    ee = robot.frame(robot.ee_frame)
    for k in range(24):
        # Calm states (near the home, slow, target a few cm away) often leave every limit inactive;
        # the anywhere-states of every fourth case seldom do.
        if k % 4 == 3:
            q, v = random_state(robot, rng, speed=0.3)
        else:
            q = robot.home + rng.uniform(-0.3, 0.3, robot.nv)
            v = rng.uniform(-0.1, 0.1, robot.nv) * robot.limits.v_max
        flange = robot.compute_state(q, np.zeros(robot.nv), (ee,)).frame(ee).position
        kp = float(rng.uniform(100.0, 3000.0))
        compiled, reference = pair(STACKS[stack], robot, Fixed(flange + rng.uniform(-0.03, 0.03, 3)), kp)
        if rng.uniform() < 0.3:  # a previous command: the torque-rate band is on
            previous = rng.uniform(-1.0, 1.0, robot.nv) * robot.limits.tau_max
            for c in (compiled, reference):
                c.start(q, v)
                for limit in c.limits:
                    limit.commanded(previous)
        t = float(rng.uniform(0.0, 5.0))
        a, b = compiled(q, v, t), reference(q, v, t)
        closed = reference.qp.info.closed_form
        steps["closed" if closed else "solver"] += 1
        assert compiled.qp.info.closed_form == closed
        tol = TOL_NM if closed else SOLVER_TOL_NM
        np.testing.assert_allclose(a, b, rtol=0, atol=tol * max(1.0, float(np.max(np.abs(b)))))
        np.testing.assert_allclose(compiled.task_force, reference.task_force, rtol=0, atol=1e-7)
        if closed:
            np.testing.assert_allclose(compiled.last_ddq, reference.last_ddq, rtol=1e-9, atol=1e-9)
            assert compiled.phase_us["solve"] == 0.0
    assert steps["closed"] > 0 and steps["solver"] > 0, steps


def test_a_gain_changed_between_steps_is_read_at_once(robot):
    ee = robot.frame(robot.ee_frame)
    q, v = robot.home, np.zeros(robot.nv)
    flange = robot.compute_state(q, v, (ee,)).frame(ee).position
    compiled, reference = pair(osc_controller, robot, Fixed(flange + [0.01, -0.01, 0.01]))
    for c in (compiled, reference):
        c(q, v, 0.0)
        c.reset()  # no torque-rate band for the second step: the new gains move the torque by more
        c.tasks[0].stiffness = np.array([300.0, 300.0, 300.0])
        c.tasks[1].stiffness = np.full(robot.nv, 3.0)
    a, b = compiled(q, v, 0.001), reference(q, v, 0.001)
    assert compiled.compiled_step.steps == 2
    np.testing.assert_allclose(a, b, rtol=0, atol=TOL_NM)
    np.testing.assert_allclose(compiled.task_force, reference.task_force, rtol=0, atol=1e-9)


def test_a_python_reference_and_a_new_reference_are_read_every_step(robot):
    """A callable without a compiled form is evaluated in Python at every step; a reference assigned later is seen."""
    ee = robot.frame(robot.ee_frame)
    q, v = robot.home, np.zeros(robot.nv)
    flange = robot.compute_state(q, v, (ee,)).frame(ee).position

    def drifting(t):  # a user's reference: no compiled form
        return flange + [0.02 * t, 0.0, 0.0], np.array([0.02, 0.0, 0.0]), np.zeros(3)

    compiled, reference = pair(osc_controller, robot, drifting)
    for k in range(40):
        t = 0.05 * k
        if k == 20:
            for c in (compiled, reference):
                c.tasks[0].reference = Circle(center=flange, radius=0.01)
        a, b = compiled(q, v, t), reference(q, v, t)
        assert compiled.last_path == "compiled" or reference.last_path != "kkt", compiled.last_path
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-6 * max(1.0, float(np.max(np.abs(b)))), err_msg=f"t = {t}")
        np.testing.assert_allclose(compiled.task_force, reference.task_force, rtol=0, atol=1e-7)
    assert compiled.compiled_step.steps > 0


@pytest.mark.parametrize("name", ["impedance", "osc", "osc-pose", "osc-3level", "osc-2task", "hybrid"])
def test_stepping_edits_no_task(robot, name):
    """A step writes no task parameter: else every compiled stack in the process would re-read its tasks each step."""
    from wbc.stacks import controller
    from wbc.tasks.task import Task

    c = controller(name, robot, Circle(), solver="daqp")
    q, v = robot.home, np.zeros(robot.nv)
    c.start(q, v)
    c(q, v, 0.0)  # the first evaluation may take the orientation target
    before = Task.edits
    for k in range(1, 6):
        c(q, v, 0.001 * k)
    assert Task.edits == before

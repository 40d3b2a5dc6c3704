"""The compiled step (wbc.compiled_step) gives the general path's torque, and declines whenever a limit is active.

(a) Runs: the lab's push scenario (start at the home, 0.21 m from the
    circle, so the torque-rate band and the wrist torques bind in the
    start-up) and a stiff, hard push, replayed step by step through a
    controller with the compiled step and one without. Where the general
    path took its closed form, the compiled step ran and gave the same
    torque to 1e-9 N·m; elsewhere both ran the solver, whose own answers agree
    to its tolerance only: two general controllers differ by up to ~1e-6 N·m
    on the lab's run (1e-4 N·m asked). At 6000 N/m and 250 N the lab's law
    does not settle under the band (README) and limits bind on most steps;
    there the QPs are nearly flat along the band, and a round-off difference
    in which steps took the closed form (hence in the solver's warm starts)
    can move a torque from one edge of its 2 N·m band to the other: measured
    between the two paths on 1 run in 6 (between two general controllers,
    up to 7e-5 N·m in 3 runs). That case asks the closed-form steps only.
(b) Random states, targets, gains and previous torques: the same.
(c) What it covers: the shipped impedance and OSC stacks; not the hybrid
    stack, orientation rows, three levels, a weighted posture, a foreign
    limit, joint limits without a torque rate, or compiled=False.
(d) A gain changed between steps is read at the next step.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import ContradictoryBounds, qp_controller, random_state

from wbc.limits import JointPositionLimit, JointVelocityLimit, TorqueLimit, default_limits
from wbc.apps.scenario import Push, Scenario, run
from wbc.stacks import hybrid_controller, impedance_controller, osc_controller
from wbc.tasks import ImpedanceTask, OSCTask, PostureTask
from wbc.trajectory import Circle, Fixed

STACKS = {"impedance": impedance_controller, "osc": osc_controller}
TOL_NM = 1e-9
#: Agreement of two controllers where both ran the solver (proxsuite, eps 1e-9), on the lab's run [N·m].
SOLVER_TOL_NM = 1e-4


def pair(make, robot, reference, kp=1500.0, **kwargs):
    return make(robot, reference, kp, **kwargs), make(robot, reference, kp, compiled=False, **kwargs)


def replay(robot, compiled, general, log):
    """Feed both controllers the states of ``log``.

    Returns the largest torque difference where the general path took its
    closed form, the largest elsewhere [N·m], and how many steps the general
    path took its closed form.
    """
    for c in (compiled, general):
        c.reset()
        c.start(log.q[0], log.qd[0])
    closed = solver = 0.0
    closed_steps = 0
    for q, v, t in zip(log.q, log.qd, log.t, strict=True):
        before = compiled.compiled_step.steps
        a, b = compiled(q, v, t), general(q, v, t)
        d = float(np.max(np.abs(a - b)))
        if general.qp.info.closed_form:
            closed_steps += 1
            assert compiled.compiled_step.steps == before + 1 or d <= TOL_NM, (
                f"t = {t}: the general path took its closed form, the compiled step declined"
            )
            closed = max(closed, d)
        else:
            solver = max(solver, d)
        assert compiled.status.rung == general.status.rung
    return closed, solver, closed_steps


@pytest.mark.parametrize("stack", sorted(STACKS))
@pytest.mark.parametrize(
    ("kp", "push"), [(1500.0, Push()), (6000.0, Push(force=(250.0, 0.0, 0.0)))], ids=["lab", "kp6000-250N"]
)
def test_runs_give_the_general_torque(robot, stack, kp, push):
    scenario = Scenario(push=push, duration=5.0)
    compiled, general = pair(STACKS[stack], robot, scenario.reference, kp)
    assert compiled.compiled_step is not None
    log = run(robot, general, scenario)
    closed, solver, closed_steps = replay(robot, compiled, general, log)
    assert closed <= TOL_NM, f"{stack}: compiled and closed-form torques differ by {closed:.3e} N·m"
    if kp == 1500.0:  # see (a) in the module docstring for the 6000 N/m case
        assert solver <= SOLVER_TOL_NM, f"{stack}: the two solver paths differ by {solver:.3e} N·m"
    step = compiled.compiled_step
    if kp == 1500.0:  # at 6000 N/m the lab's law does not settle under the band (README): limits bind
        assert step.steps > 0.5 * len(log.t), f"the compiled step ran {step.steps} of {len(log.t)} steps"
    assert abs(step.steps - closed_steps) <= 0.01 * len(log.t), (step.steps, closed_steps)
    assert step.declined > 0, "the start-up binds the torque-rate band: the compiled step must decline there"
    assert general.compiled_step is None


@pytest.mark.parametrize("stack", sorted(STACKS))
@pytest.mark.parametrize("seed", range(3))
def test_random_states_give_the_general_torque(robot, stack, seed):
    rng = np.random.default_rng(seed)
    taken = declined = 0
    ee = robot.frame(robot.ee_frame)
    for k in range(40):
        # Calm states (near the home, slow, target a few cm away) often leave every limit inactive;
        # the anywhere-states of every fourth case seldom do.
        if k % 4 == 3:
            q, v = random_state(robot, rng, speed=0.3)
        else:
            q = robot.home + rng.uniform(-0.3, 0.3, robot.nv)
            v = rng.uniform(-0.1, 0.1, robot.nv) * robot.limits.v_max
        flange = robot.compute_state(q, np.zeros(robot.nv), (ee,)).frame(ee).position
        kp = float(rng.uniform(100.0, 3000.0))
        reference = Fixed(flange + rng.uniform(-0.03, 0.03, 3))
        compiled, general = pair(STACKS[stack], robot, reference, kp)
        if rng.uniform() < 0.3:  # a previous command: the torque-rate band is on
            previous = rng.uniform(-1.0, 1.0, robot.nv) * robot.limits.tau_max
            for c in (compiled, general):
                c.start(q, v)
                for limit in c.limits:
                    limit.commanded(previous)
        t = float(rng.uniform(0.0, 5.0))
        before = compiled.compiled_step.steps
        a, b = compiled(q, v, t), general(q, v, t)
        np.testing.assert_allclose(a, b, rtol=0, atol=TOL_NM * max(1.0, float(np.max(np.abs(b)))))
        np.testing.assert_allclose(compiled.last_ddq, general.last_ddq, rtol=1e-9, atol=1e-9)
        if compiled.compiled_step.steps > before:
            taken += 1
            assert compiled.qp.info.closed_form
            assert compiled.phase_us["solve"] == 0.0
        else:
            declined += 1
    assert taken > 0
    assert declined > 0


def test_it_covers_the_shipped_stacks_and_nothing_else(robot):
    circle = Circle()
    assert impedance_controller(robot, circle).compiled_step is not None
    assert impedance_controller(robot, circle, posture_stiffness=0.0).compiled_step is not None
    assert osc_controller(robot, circle).compiled_step is not None
    assert osc_controller(robot, circle, torque_rate=None).compiled_step is None  # joint limits without a rate
    assert hybrid_controller(robot, circle).compiled_step is None
    assert impedance_controller(robot, circle, compiled=False).compiled_step is None

    def stack(tasks, limits=None):
        return qp_controller(robot, tasks, default_limits(robot) if limits is None else limits)

    def osc():
        return OSCTask(robot, 1500.0, reference=circle), 0

    assert stack([osc(), PostureTask(robot)]).compiled_step is not None
    assert stack([osc(), PostureTask(robot)], []).compiled_step is not None
    assert stack([OSCTask(robot, 1500.0, orientation_stiffness=50.0, reference=circle), PostureTask(robot)]).compiled_step is None
    assert stack([osc(), (PostureTask(robot), None, 2.0)]).compiled_step is None
    assert stack([osc(), PostureTask(robot), (PostureTask(robot), 2)]).compiled_step is None
    assert stack([osc(), (ImpedanceTask(robot, reference=circle), 0), PostureTask(robot)]).compiled_step is None
    assert stack([osc(), PostureTask(robot)], [TorqueLimit(robot), ContradictoryBounds()]).compiled_step is None
    assert stack([osc(), PostureTask(robot)], [JointPositionLimit(robot), JointVelocityLimit(robot)]).compiled_step is None
    assert stack([osc(), PostureTask(robot)], [TorqueLimit(robot), TorqueLimit(robot)]).compiled_step is None


def test_a_gain_changed_between_steps_is_read_at_once(robot):
    ee = robot.frame(robot.ee_frame)
    q, v = robot.home, np.zeros(robot.nv)
    flange = robot.compute_state(q, v, (ee,)).frame(ee).position
    compiled, general = pair(osc_controller, robot, Fixed(flange + [0.01, -0.01, 0.01]))
    for c in (compiled, general):
        c(q, v, 0.0)
        c.reset()  # no torque-rate band for the second step: the new gains move the torque by more
        c.tasks[0].stiffness = np.array([300.0, 300.0, 300.0])
        c.tasks[1].stiffness = np.full(robot.nv, 3.0)
    a, b = compiled(q, v, 0.001), general(q, v, 0.001)
    assert compiled.compiled_step.steps == 2
    np.testing.assert_allclose(a, b, rtol=0, atol=TOL_NM)
    np.testing.assert_allclose(compiled.task_force, general.task_force, rtol=0, atol=1e-9)


@pytest.mark.parametrize("stack", sorted(STACKS))
def test_a_declined_step_hands_the_general_solve_compute_states_state(robot, stack):
    """The declined step's own Pinocchio calls make the same RobotState compute_state would (no second run)."""
    rng = np.random.default_rng(3)
    compiled = STACKS[stack](robot, Fixed([0.3, 0.4, 0.3]), 4000.0)  # far and stiff: the torque limits bind
    q, v = random_state(robot, rng, speed=0.3)
    compiled(q, v, 0.0)
    assert compiled.compiled_step.declined == 1
    got = compiled.compiled_step.declined_state()
    want = robot.compute_state(q, v, compiled._frames, mass_matrix_inverse=True)
    for name in ("q", "v", "M", "M_inv", "h"):
        np.testing.assert_array_equal(getattr(got, name), getattr(want, name), err_msg=name)
    fid = compiled.tasks[0].frame_id
    for name in ("position", "rotation", "jacobian", "jacobian_dot_v", "velocity"):
        np.testing.assert_array_equal(getattr(got.frame(fid), name), getattr(want.frame(fid), name), err_msg=name)
    assert not got.M.flags.writeable

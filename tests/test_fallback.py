"""The brake rung of the fallback chain, the second opinion, and degraded lower levels.

QPController's policy (its docstring): if the first level cannot be solved,
the fallback chain runs (relaxed QP, J^T law, brake; tests/test_fallback_chain.py
tests each rung and the order). Here the chain is cut down to its last rung,
the brake, clip(h - D_safe v, +-tau_max): the step is counted in
``qp_failures``, and no exception reaches the caller; if a lower level fails,
the levels above are kept (``degraded_steps``). A failing solver is first
backed up by a second one (daqp by default). Random states follow each other
here, so the torque-rate band is off (``torque_rate=None``): it is tested in
tests/test_torque_rate.py.

Failures are forced three ways: limits that contradict each other (a custom
Limit with lb > ub; zero torque limits with the arm held still under
gravity), a back-end that returns garbage (NaN, or a point far outside the
limits), and a lower-level task whose objective is NaN. The expected brake
torque is computed here from MuJoCo's bias forces (an implementation
independent of the Pinocchio model the controller uses).
"""

from __future__ import annotations

import time

import numpy as np
import pinocchio as pin
import pytest
import qpsolvers
from helpers import ContradictoryBounds, NoAdmissibleTorque, mujoco_truth, qp_controller, random_state

import wbc.solvers.hierarchy
from wbc.limits import JointVelocityLimit, TorqueLimit, default_limits
from wbc.objective import Residual
from wbc.stacks import impedance_controller
from wbc.tasks import JointDampingTask, OSCTask, PostureTask, Task
from wbc.trajectory import Circle, Fixed

#: A brake damping unlike any default, so the test cannot pass on a constant the code holds.
SAFE_DAMPING = np.array([3.0, 4.0, 3.5, 2.5, 1.5, 1.0, 0.7])

#: Pinocchio (controller) and MuJoCo (here) bias forces agree to ~1e-10 N·m
#: (tests/test_models_agree.py).
BRAKE_TOLERANCE_NM = 1e-7


def expected_brake(robot, q, v, damping=SAFE_DAMPING, tau_max=None):
    """clip(h - D v, +-tau_max) with h from MuJoCo."""
    h = mujoco_truth(robot, q, v).bias
    tau_max = robot.limits.tau_max if tau_max is None else tau_max
    return np.clip(h - damping * v, -tau_max, tau_max)


def assert_brake(robot, controller, q, v, t, failures_before, tau_max=None):
    tau = controller(q, v, t)  # no exception
    assert np.all(np.isfinite(tau)), f"fallback torque not finite: {tau}"
    assert controller.qp_failures == failures_before + 1, (
        f"qp_failures {controller.qp_failures}, expected {failures_before + 1}"
    )
    assert controller.status.level == "brake", controller.status.describe()
    assert np.all(np.abs(tau) <= robot.limits.tau_max), "fallback torque over the limits"
    expected = expected_brake(robot, q, v, tau_max=tau_max)
    err = float(np.max(np.abs(tau - expected)))
    assert err <= BRAKE_TOLERANCE_NM, (
        f"fallback torque is not clip(h - D_safe v): max error {err:.3e} N·m\n{tau}\n{expected}"
    )
    return tau


def stack(robot, kind, limits, second_opinion="daqp", solver="proxsuite", chain=("brake",)):
    reference = Circle()
    if kind == "osc":
        return qp_controller(robot, [OSCTask(robot, 1500.0, reference=reference), PostureTask(robot)], limits,
                             solver=solver, safe_damping=SAFE_DAMPING, second_opinion=second_opinion,
                             fallback_chain=chain)
    return impedance_controller(robot, reference, solver=solver, limits=limits, safe_damping=SAFE_DAMPING,
                                second_opinion=second_opinion, fallback_chain=chain)


@pytest.mark.parametrize(
    ("kind", "solver", "second_opinion"),
    [("osc", "proxsuite", "daqp"), ("impedance", "proxsuite", None), ("osc", "quadprog", None),
     ("impedance", "daqp", "daqp"), ("osc", "osqp", "daqp")],
)
def test_contradictory_limit_gives_the_brake(robot, rng, kind, solver, second_opinion):
    controller = stack(robot, kind, [*default_limits(robot, torque_rate=None), ContradictoryBounds()], second_opinion, solver)
    # One step on the native path: an infeasible step costs it seconds (see the next test).
    for step in range(1 if solver == "proxsuite" else 3):
        q, v = random_state(robot, rng, speed=0.3)
        assert_brake(robot, controller, q, v, 0.001 * step, step)
    assert controller.degraded_steps == 0


@pytest.mark.parametrize("solver", ["proxsuite", "daqp"])
def test_joint_space_stack_gets_the_brake_when_no_torque_is_admissible(robot, rng, solver):
    """No Cartesian task, and a torque row that admits no torque: the whole chain runs, only the brake is left."""
    tasks = [(PostureTask(robot), 0), (JointDampingTask(robot), 1)]
    controller = qp_controller(robot, tasks, [*default_limits(robot, torque_rate=None), NoAdmissibleTorque()],
                              solver=solver, safe_damping=SAFE_DAMPING)
    for step in range(2):
        q, v = random_state(robot, rng, speed=0.3)
        assert_brake(robot, controller, q, v, 0.001 * step, step)


#: CPU time one control step may take when its QP is infeasible [s]: 250
#: periods of the 1 kHz loop, 1000x what a feasible step takes.
INFEASIBLE_STEP_BUDGET_S = 0.25


def test_an_infeasible_step_returns_in_bounded_time(robot, rng):
    """The brake must come in bounded time: the solver gives up on an infeasible QP quickly."""
    controller = stack(robot, "osc", [*default_limits(robot, torque_rate=None), ContradictoryBounds()])
    for step in range(4):
        q, v = random_state(robot, rng, speed=0.3)
        start = time.process_time()
        controller(q, v, 0.001 * step)
        spent = time.process_time() - start
        assert controller.qp_failures == step + 1
        assert spent <= INFEASIBLE_STEP_BUDGET_S, (
            f"infeasible step {step} took {spent:.2f} s CPU (budget {INFEASIBLE_STEP_BUDGET_S} s), "
            f"solver iterations {controller.qp.info.iterations}; q={q!r}, v={v!r}"
        )


def test_zero_torque_cannot_hold_the_arm_still(robot, rng):
    """tau_max = 0 and v_max = 0 at rest: q'' = 0 needs tau = g != 0. Infeasible: brake, within the declared 0."""
    limits = [TorqueLimit(robot, tau_max=0.0), JointVelocityLimit(robot, v_max=0.0)]
    controller = stack(robot, "osc", limits)
    for step in range(2):
        q, _ = random_state(robot, rng)
        v = np.zeros(robot.nv)
        tau = assert_brake(robot, controller, q, v, 0.0, step, tau_max=np.zeros(robot.nv))
        np.testing.assert_array_equal(tau, np.zeros(robot.nv), err_msg="the brake exceeds the declared limit")


def test_zero_torque_limit_alone_is_feasible_and_honoured(robot, rng):
    """Control check for the test above: tau_max = 0 alone is feasible (the arm falls), and tau = 0."""
    controller = stack(robot, "osc", [TorqueLimit(robot, tau_max=0.0)])
    q, v = random_state(robot, rng, speed=0.3)
    tau = controller(q, v, 0.0)
    assert controller.qp_failures == 0, controller.qp.info.message
    assert np.max(np.abs(tau)) < 1e-6, f"a zero torque limit must give zero torque, got {tau}"


# --- a back-end that returns garbage ---------------------------------------------------


def garbage_solver(kind, n):
    bad = np.full(n, np.nan) if kind == "nan" else np.full(n, 1e6)  # 1e6 rad/s²: far past the torque limits

    def solve(*args, **kwargs):
        return bad.copy(), 0

    return solve


def garbage_qpsolvers(kind):
    def solve_problem(problem, solver=None, **kwargs):
        solution = qpsolvers.Solution(problem)
        solution.found = True
        solution.x = np.full(problem.P.shape[0], np.nan if kind == "nan" else 1e6)
        return solution

    return solve_problem


@pytest.mark.parametrize("garbage", ["nan", "infeasible"])
@pytest.mark.parametrize("kind", ["osc", "impedance"])
def test_garbage_from_the_solver_gives_the_brake(robot, rng, monkeypatch, kind, garbage):
    """No second opinion: the garbage is detected and the robot gets the brake."""
    controller = stack(robot, kind, default_limits(robot, torque_rate=None), second_opinion=None)
    monkeypatch.setattr(controller.qp.backend, "solve", garbage_solver(garbage, robot.nv))
    for step in range(3):
        q, v = random_state(robot, rng, speed=0.3)
        assert_brake(robot, controller, q, v, 0.001 * step, step)


@pytest.mark.parametrize("garbage", ["nan", "infeasible"])
def test_garbage_from_every_solver_gives_the_brake(robot, rng, monkeypatch, garbage):
    """A qpsolvers back-end and its daqp second opinion both return garbage."""
    controller = stack(robot, "osc", default_limits(robot, torque_rate=None), second_opinion="daqp", solver="quadprog")
    monkeypatch.setattr(qpsolvers, "solve_problem", garbage_qpsolvers(garbage))
    for step in range(3):
        q, v = random_state(robot, rng, speed=0.3)
        assert_brake(robot, controller, q, v, 0.001 * step, step)


@pytest.mark.parametrize("garbage", ["nan", "infeasible"])
def test_second_opinion_replaces_garbage(robot, rng, monkeypatch, garbage):
    """With the default second opinion, the robot gets the QP's torque as if nothing had failed."""
    lim = robot.limits
    honest = stack(robot, "osc", default_limits(robot, torque_rate=None))
    broken = stack(robot, "osc", default_limits(robot, torque_rate=None))
    monkeypatch.setattr(broken.qp.backend, "solve", garbage_solver(garbage, robot.nv))
    for _ in range(3):
        q = rng.uniform(lim.q_lower + 0.3, lim.q_upper - 0.3)
        v = 0.1 * rng.uniform(-lim.v_max, lim.v_max)
        expected = honest(q, v, 0.5)
        tau = broken(q, v, 0.5)
        assert broken.qp_failures == 0 and broken.degraded_steps == 0, broken.qp.info.message
        # The level-by-level solve the second opinion runs keeps the optimum above
        # within a relative slack of 1e-9 (task accelerations up to ~1e3 m/s²).
        np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-5,
                                   err_msg="the second opinion must give the QP's own solution")


# --- a lower level fails --------------------------------------------------------------


class BrokenTask(Task):
    """A task whose target is NaN: its level's QP cannot be solved by any solver."""

    def compute_residual(self, state, t):
        n = state.v.shape[0]
        return Residual(np.eye(n), np.full(n, np.nan))


def flange_acceleration(robot, q, v, tau):
    model = robot.pin_model
    data = model.createData()
    ddq = pin.aba(model, data, q, v, tau)
    pin.forwardKinematics(model, data, q, v, ddq)
    pin.updateFramePlacements(model, data)
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    return pin.getFrameClassicalAcceleration(model, data, robot.frame(robot.ee_frame), world).linear.copy()


def lower_level_fails(robot, monkeypatch, how, reference):
    """OSC at level 0 over a level 1 that cannot be served, by ``how``.

    "nan-task": level 1 is a task with a NaN target (any solver fails on it);
    "native-garbage": the native back-end returns NaN for every QP but the
    first level's (its ``solve`` receives the level index first; the
    one-QP equality-first attempt, which includes level 1, is not level 0).
    """
    if how == "nan-task":
        lower, solver, second_opinion = (BrokenTask(), 1), "quadprog", "daqp"
    else:
        lower, solver, second_opinion = (PostureTask(robot), 1), "proxsuite", None
    controller = qp_controller(
        robot, [OSCTask(robot, 1500.0, reference=reference), lower], default_limits(robot, torque_rate=None),
        solver=solver, safe_damping=SAFE_DAMPING, second_opinion=second_opinion,
    )
    if how == "native-garbage":
        original = controller.qp.backend.solve

        def solve(level, *args, **kwargs):
            return original(level, *args, **kwargs) if level == 0 else (np.full(robot.nv, np.nan), 0)

        monkeypatch.setattr(controller.qp.backend, "solve", solve)
        # Every lower level goes to the (broken) solver: on these states the levels above mostly leave level 1
        # no feasible descent, which wbc.solvers.null_space.optimal_at_start proves without a solver call.
        monkeypatch.setattr(wbc.solvers.hierarchy, "optimal_at_start", lambda qp: False)
    return controller


@pytest.mark.parametrize("how", ["nan-task", "native-garbage"])
def test_failing_lower_level_keeps_the_upper_solution(robot, rng, monkeypatch, how):
    lim = robot.limits
    reference = Fixed((0.45, 0.1, 0.45))
    upper_only = qp_controller(robot, [OSCTask(robot, 1500.0, reference=reference)], default_limits(robot, torque_rate=None))
    degraded = lower_level_fails(robot, monkeypatch, how, reference)
    for step in range(3):
        q = rng.uniform(lim.q_lower + 0.3, lim.q_upper - 0.3)
        v = 0.2 * rng.uniform(-lim.v_max, lim.v_max)
        tau = degraded(q, v, 0.0)
        assert np.all(np.isfinite(tau)), tau
        assert degraded.qp_failures == 0, (
            f"a lower level must not trigger the brake: {degraded.qp.info.message}"
        )
        assert degraded.degraded_steps == step + 1, (
            f"degraded_steps {degraded.degraded_steps} after {step + 1} steps"
        )
        reference_tau = upper_only(q, v, 0.0)
        assert upper_only.qp_failures == 0
        # The first level's task is still served: the flange acceleration of the
        # stack without the broken level.
        acc = flange_acceleration(robot, q, v, tau)
        acc_upper = flange_acceleration(robot, q, v, reference_tau)
        scale = max(1.0, float(np.max(np.abs(acc_upper))))
        assert np.max(np.abs(acc - acc_upper)) <= 1e-6 * scale, (
            f"flange acceleration {acc} != the upper level's {acc_upper}"
        )
        np.testing.assert_allclose(tau, reference_tau, rtol=0, atol=1e-5,
                                   err_msg="the kept torque must be the upper level's own solution")
        assert not np.allclose(tau, expected_brake(robot, q, v), atol=1e-3), (
            "got the brake, not the upper level"
        )

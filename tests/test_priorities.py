"""Priorities and weights: what a lower level may and may not change.

The QP's q'' (``QPController.last_ddq``) is checked against the commanded
torque with Pinocchio's ABA wherever that torque is not clipped, and every
flange acceleration J q'' + J' q' is recomputed with Pinocchio alone.

* A PostureTask one level below an OSCTask leaves the flange acceleration
  exactly as without it, yet changes q'' and pulls toward the posture.
* Tasks in one level mix by weight: two OSC tasks on the flange with targets
  A and B act as one task toward (w_A A + w_B B) / (w_A + w_B); doubling a
  task's weight lowers its cost and raises the other's.
* A lower level whose QP is feasible is served: the solver must not report it
  failed (which drops the posture and counts a degraded step).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import qpsolvers
import strategies as S
from hypothesis import HealthCheck, assume, given, note, settings
from hypothesis import strategies as st

from helpers import qp_controller
from wbc.limits import default_limits
from wbc.qp_controller import QPController
from wbc.tasks import OSCTask, PostureTask
from wbc.trajectory import Fixed

HYPOTHESIS = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])

#: Agreement of flange accelerations between two QP solutions [m/s²], relative
#: to max(1, |a|): the native solver's KKT tolerance is 1e-9.
ACCELERATION_TOLERANCE = 1e-6


def accelerations(robot, q, v, tau):
    """Return ``(q'', flange acceleration)`` that ``tau`` produces, from Pinocchio alone."""
    model = robot.pin_model
    data = model.createData()
    ddq = pin.aba(model, data, q, v, tau).copy()
    return ddq, flange_acceleration(robot, q, v, ddq)


def flange_acceleration(robot, q, v, ddq):
    """J q'' + J' q' of the flange, from Pinocchio alone."""
    model = robot.pin_model
    data = model.createData()
    pin.forwardKinematics(model, data, q, v, ddq)
    pin.updateFramePlacements(model, data)
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    return pin.getFrameClassicalAcceleration(model, data, robot.frame(robot.ee_frame), world).linear.copy()


def solution(robot, controller, q, v, t=0.0):
    """Run one step; return the QP's ``(q'', flange acceleration)``.

    q'' is the QP's solution (``last_ddq``), before the controller's last-line
    clip to the motors' torque limits, which with ``limits=[]`` may act on
    the large torques of random states (the priority structure is a property
    of the QP, not of the clip). Without a clip it is what the torque does:
    checked against ABA.
    """
    tau = controller(q, v, t)
    assert controller.qp_failures == 0, controller.qp.info.message
    ddq = np.asarray(controller.last_ddq, dtype=float).copy()
    if np.all(np.abs(tau) < robot.limits.tau_max):
        ddq_tau, _ = accelerations(robot, q, v, tau)
        assert np.max(np.abs(ddq_tau - ddq)) <= 1e-6 * max(1.0, float(np.max(np.abs(ddq)))), (
            "the returned torque does not produce the QP's accelerations"
        )
    return ddq, flange_acceleration(robot, q, v, ddq)


def flange_position(robot, q):
    ee = robot.frame(robot.ee_frame)
    return robot.compute_state(q, np.zeros(robot.nv), (ee,)).frame(ee).position.copy()


def osc_alone(robot, reference, kp, limits):
    return qp_controller(robot, [(OSCTask(robot, kp, reference=reference), 0)], limits=limits)


def osc_with_posture(
    robot, reference, kp, posture, posture_kp, limits, priority=1, weights=(1.0, 1.0), solver="proxsuite"
):
    return qp_controller(
        robot,
        [
            (OSCTask(robot, kp, reference=reference), 0, weights[0]),
            (PostureTask(robot, target=posture, stiffness=posture_kp), priority, weights[1]),
        ],
        limits=limits,
        solver=solver,
    )


def assert_close_acc(a, b, what):
    scale = max(1.0, float(np.max(np.abs(b))))
    err = float(np.max(np.abs(a - b)))
    assert err <= ACCELERATION_TOLERANCE * scale, (
        f"{what}: flange accelerations differ by {err:.3e} m/s² "
        f"(> {ACCELERATION_TOLERANCE:.0e} x {scale:.3g})\n"
        f"{a}\n{b}"
    )


# --- strict priority ---------------------------------------------------------------


@HYPOTHESIS
@given(
    q=S.joint_positions(),
    v=S.joint_velocities(),
    reference=S.references(),
    t=S.times(),
    kp=S.stiffnesses(),
    posture=S.joint_positions(),
    posture_kp=st.floats(1.0, 50.0),
)
def test_posture_below_osc_leaves_the_flange_acceleration(robot, q, v, reference, t, kp, posture, posture_kp):
    alone = osc_alone(robot, reference, kp, limits=[])
    both = osc_with_posture(robot, reference, kp, posture, posture_kp, limits=[])
    ddq_alone, acc_alone = solution(robot, alone, q, v, t)
    ddq_both, acc_both = solution(robot, both, q, v, t)
    assert both.degraded_steps == 0, both.qp.info.message
    assert_close_acc(acc_both, acc_alone, "OSC with vs without a posture level below")

    # ... and the posture level did act, toward its target: its cost is lower.
    state = robot.compute_state(q, v, (), mass_matrix_inverse=True)
    posture_task = both.tasks[1]
    residual = posture_task.compute_residual(state, t)
    cost_alone, cost_both = residual.value(ddq_alone), residual.value(ddq_both)
    change = float(np.max(np.abs(ddq_both - ddq_alone)))
    note(f"posture cost {cost_alone:.6g} -> {cost_both:.6g}; |dq''| = {change:.3g}")
    assert change > 1e-6, "the posture level did not change q'' at all"
    assert cost_both < cost_alone, f"the posture cost did not decrease: {cost_alone:.6g} -> {cost_both:.6g}"


@HYPOTHESIS
@given(q=S.joint_positions(margin=0.3), offset=S.joint_offsets(0.5), posture_kp=st.floats(1.0, 20.0),
       kp=S.stiffnesses(500.0, 3000.0))
def test_posture_pulls_the_elbow_toward_the_posture(robot, q, offset, posture_kp, kp):
    """At rest with the flange on target (default limits on), the posture term alone moves the arm.

    Without the posture level q'' = 0 (nothing to do); with it q'' is the
    null-space part of M^-1 tau_0, and (q_d - q) . q'' = tau_0^T M^-1 N^T tau_0 / k >= 0.
    """
    assume(np.linalg.norm(offset) > 0.1)
    posture = q + offset
    v = np.zeros(robot.nv)
    reference = Fixed(flange_position(robot, q))
    alone = osc_alone(robot, reference, kp, default_limits(robot))
    both = osc_with_posture(robot, reference, kp, posture, posture_kp, default_limits(robot))
    ddq_alone, acc_alone = solution(robot, alone, q, v)
    ddq_both, acc_both = solution(robot, both, q, v)
    assert both.degraded_steps == 0, both.qp.info.message
    assert np.max(np.abs(ddq_alone)) < 1e-6, f"nothing to do, yet q'' = {ddq_alone}"
    assert_close_acc(acc_both, acc_alone, "flange at rest on target")
    error = posture - q
    delta = ddq_both - ddq_alone
    pull = float(error @ delta)
    note(f"(q_d - q) . dq'' = {pull:.4g}, |dq''| = {np.linalg.norm(delta):.3g}")
    assert pull > 0.0, f"the posture level moves away from the posture: (q_d - q) . dq'' = {pull:.3g}"


# --- weights within a level --------------------------------------------------------


def two_targets(robot, q, a, b, weights, kp):
    tasks = [
        (OSCTask(robot, kp, reference=Fixed(a)), 0, weights[0]),
        (OSCTask(robot, kp, reference=Fixed(b)), 0, weights[1]),
        (PostureTask(robot, target=q), 1),
    ]
    return qp_controller(robot, tasks, limits=[])


@HYPOTHESIS
@given(
    q=S.joint_positions(),
    v=S.joint_velocities(0.5),
    a=S.offsets(0.1),
    b=S.offsets(0.1),
    w=st.tuples(st.floats(0.1, 10.0), st.floats(0.1, 10.0)),
    kp=S.stiffnesses(100.0, 3000.0),
)
def test_same_level_tasks_mix_by_weight(robot, q, v, a, b, w, kp):
    x = flange_position(robot, q)
    A, B = x + a, x + b
    mixed = two_targets(robot, q, A, B, w, kp)
    single = qp_controller(
        robot,
        [(OSCTask(robot, kp, reference=Fixed((w[0] * A + w[1] * B) / (w[0] + w[1]))), 0),
         (PostureTask(robot, target=q), 1)],
        limits=[],
    )
    _, acc_mixed = solution(robot, mixed, q, v)
    _, acc_single = solution(robot, single, q, v)
    assert_close_acc(acc_mixed, acc_single, f"weights {w}: mix of two targets vs one at their weighted mean")

    # Doubling A's weight moves the flange acceleration toward A's task.
    heavier = two_targets(robot, q, A, B, (2.0 * w[0], w[1]), kp)
    _, acc_heavier = solution(robot, heavier, q, v)
    _, acc_a = solution(robot, two_targets(robot, q, A, A, (1.0, 1.0), kp), q, v)
    assume(np.linalg.norm(a - b) > 1e-3)
    assert np.linalg.norm(acc_heavier - acc_a) < np.linalg.norm(acc_mixed - acc_a), (
        "doubling task A's weight must bring the flange acceleration closer to task A's"
    )


@HYPOTHESIS
@given(
    q=S.joint_positions(),
    v=S.joint_velocities(0.5),
    reference=S.references(),
    posture=S.joint_positions(),
    w=st.floats(0.01, 10.0),
    kp=S.stiffnesses(),
)
def test_doubling_a_weight_trades_cost_toward_that_task(robot, q, v, reference, posture, w, kp):
    """OSC and posture in one level: doubling the OSC weight lowers its cost and raises the posture's."""
    state = robot.compute_state(q, v, (robot.frame(robot.ee_frame),), mass_matrix_inverse=True)
    costs = []
    for weights in ((1.0, w), (2.0, w)):
        controller = osc_with_posture(
            robot, reference, kp, posture, 20.0, limits=[], priority=0, weights=weights
        )
        ddq, _ = solution(robot, controller, q, v)
        osc_task, posture_task = controller.tasks
        costs.append((osc_task.compute_residual(state, 0.0).value(ddq),
                      posture_task.compute_residual(state, 0.0).value(ddq)))
    (osc1, post1), (osc2, post2) = costs
    note(f"osc cost {osc1:.6g} -> {osc2:.6g}, posture cost {post1:.6g} -> {post2:.6g}")
    assume(osc1 > 1e-9 * max(1.0, post1))  # the two tasks conflict (they almost always do)
    assert osc2 < osc1, f"doubling the OSC weight raised its cost: {osc1:.6g} -> {osc2:.6g}"
    assert post2 > post1, f"doubling the OSC weight lowered the posture cost: {post1:.6g} -> {post2:.6g}"


# --- a feasible lower level is served ----------------------------------------------

LOWER_LEVEL_SOLVERS = ["proxsuite", "daqp", "quadprog", "proxqp"]


@pytest.mark.parametrize("solver", LOWER_LEVEL_SOLVERS)
def test_lower_level_is_served_when_feasible(robot, rng, solver):
    """Far targets at high stiffness saturate the torque limits at level 0.

    The posture level is then solved with the level-0 task accelerations as
    equalities; the level-0 solution satisfies every one of its constraints,
    so its QP is feasible and must not be reported failed.
    """
    lim = robot.limits
    degraded = []
    for case in range(12):
        q = rng.uniform(lim.q_lower + 0.2, lim.q_upper - 0.2)
        v = 0.2 * rng.uniform(-lim.v_max, lim.v_max)
        target = rng.uniform(S.WORKSPACE_LOW, S.WORKSPACE_HIGH)
        controller = osc_with_posture(
            robot, Fixed(target), 5000.0, robot.home, 10.0, default_limits(robot), solver=solver
        )
        tau = controller(q, v, 0.0)
        if controller.qp_failures:
            continue  # level 0 itself infeasible: not this test's subject
        if controller.degraded_steps:
            kept, _ = accelerations(robot, q, v, tau)
            lower = controller.qp.last_problems[-1]
            violation = lower.violation(kept)
            daqp = qpsolvers.solve_problem(lower.problem(), solver="daqp")
            degraded.append(
                f"case {case}: {controller.qp.info.message}; the kept level-0 point violates that QP by "
                f"{violation:.1e}, daqp {'solves it' if daqp.found else 'fails too'}"
            )
    assert not degraded, (
        f"{solver}: {len(degraded)}/12 feasible lower levels reported failed:\n" + "\n".join(degraded)
    )

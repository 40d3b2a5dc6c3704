"""HybridForceTask: the closed-form hybrid law, the OSC task it reduces to, its force loop and its refusals.

(a) With no constraint, the QP [HybridForceTask at level 0, PostureTask at level 1] commands
    the closed-form hybrid torque of wbc.baselines.ClosedFormHybrid (Modern Robotics eq. 11.61
    for a redundant arm, projector built from Lambda) on random states, force-axis masks, task
    rotations, orientation targets, references, force targets, measured wrenches and gains,
    over three consecutive steps (so the force integral is exercised), to 1e-6 N·m: the torque of
    the QP's own solution (M q''* + h by RNEA, before the controller clips to the motors) against
    the unclipped closed form.
(b) With an all-False mask the task is the 6-D OSCTask: same residual, same metric, same torque.
(c) The projector: A Lambda^-1 P = 0, (I - P) A^T = A^T, P^2 = P; in the task's wrench the
    force axes carry exactly the force law, the motion part produces no acceleration along them.
(d) The force law: feed-forward, P, I with its clamp and restart, damping of the normal velocity.
(e) Bad input is refused with TaskDefinitionError (TargetNotSet for a missing measurement).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
import strategies as S
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from helpers import qp_controller
from wbc import TargetNotSet, TaskDefinitionError
from wbc.baselines import ClosedFormHybrid
from wbc.apps.wipe_scene import wipe_scene
from wbc.tasks import HybridForceTask, OSCTask, PostureTask
from wbc.tasks.hybrid_force_task import projector

TOLERANCE_NM = 1e-6


def qp_solution_torque(robot, controller, q, v):
    """M q''* + h of the controller's last QP solution (Pinocchio's RNEA) [N·m]."""
    model = robot.pin_model
    return pin.rnea(model, model.createData(), q, v, np.asarray(controller.last_ddq, dtype=float)).copy()
HYPOTHESIS = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])
DT = 0.001


@pytest.fixture(scope="module")
def scene():
    return wipe_scene()


@pytest.fixture(scope="module")
def tool(scene):
    return scene.robot


def rotations():
    """Uniformly spread rotation matrices (from unit quaternions)."""

    def build(u):
        q = u / np.linalg.norm(u) if np.linalg.norm(u) > 1e-6 else np.array([1.0, 0.0, 0.0, 0.0])
        w, x, y, z = q
        return np.array([
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ])

    return arrays(np.float64, 4, elements=st.floats(-1, 1, allow_nan=False)).map(build)


masks = arrays(np.bool_, 6)
wrenches = arrays(np.float64, 6, elements=st.floats(-30, 30, allow_nan=False))
positive_forces = arrays(np.float64, 6, elements=st.floats(0, 30, allow_nan=False))


@HYPOTHESIS
@given(
    q=S.joint_positions(margin=0.1),
    v=S.joint_velocities(0.5),
    reference=S.references(),
    t=S.times(),
    axes=masks,
    task_rotation=rotations(),
    orientation=rotations(),
    force=positive_forces,
    wrench=wrenches,
    kp=S.stiffnesses(100.0, 3000.0),
    kr=st.floats(10.0, 300.0),
    zeta=S.damping_ratios(),
    force_kp=st.floats(0.0, 2.0),
    force_ki=st.floats(0.0, 200.0),
    force_damping=st.floats(0.0, 500.0),
)
def test_qp_is_the_closed_form_hybrid_law(
    tool, q, v, reference, t, axes, task_rotation, orientation, force, wrench, kp, kr, zeta,
    force_kp, force_ki, force_damping,
):
    gains = {
        "stiffness": kp, "orientation_stiffness": kr, "damping_ratio": zeta, "force_kp": force_kp,
        "force_ki": force_ki, "force_damping": force_damping, "task_rotation": task_rotation,
    }
    task = HybridForceTask(tool, axes=axes, reference=reference, **gains)
    task.set_orientation_target(orientation)
    qp = qp_controller(tool, [task, (PostureTask(tool), 1)], limits=[])
    closed = ClosedFormHybrid(tool, reference, axes=axes, orientation_target=orientation, **gains)
    f_d = force[axes]
    task.set_force_target(f_d)
    closed.set_force_target(f_d)
    for k in range(3):  # three steps: the integral of the force error builds up alike
        measured = wrench * (1.0 + 0.1 * k)
        task.set_measured_wrench(measured)
        closed.set_measured_wrench(measured)
        qp(q, v, t + k * DT)
        # The QP's own solution, M q''* + h, before the controller's last-line clip to the motors.
        tau_qp = qp_solution_torque(tool, qp, q, v)
        tau_cf = closed(q, v, t + k * DT)
        assert qp.qp_failures == 0, qp.qp.info.message
        err = float(np.max(np.abs(tau_qp - tau_cf)))
        assert err <= TOLERANCE_NM, (
            f"step {k}: max |tau_qp - tau_closed_form| = {err:.3e} N·m, axes={axes.tolist()}\n"
            f"qp: {tau_qp}\nclosed form: {tau_cf}"
        )
    np.testing.assert_allclose(task.integral, closed.integral, rtol=0, atol=1e-12)


@HYPOTHESIS
@given(
    q=S.joint_positions(margin=0.1),
    v=S.joint_velocities(0.5),
    reference=S.references(),
    t=S.times(),
    orientation=rotations(),
    kp=arrays(np.float64, 3, elements=st.floats(100.0, 3000.0)),
    kr=arrays(np.float64, 3, elements=st.floats(10.0, 300.0)),
    zeta=S.damping_ratios(),
)
def test_all_false_mask_is_the_6d_osc_task(tool, q, v, reference, t, orientation, kp, kr, zeta):
    hybrid = HybridForceTask(
        tool, axes=[False] * 6, stiffness=kp, orientation_stiffness=kr, damping_ratio=zeta,
        reference=reference,
    )
    osc = OSCTask(tool, kp, damping_ratio=zeta, orientation_stiffness=kr, reference=reference)
    hybrid.set_orientation_target(orientation)
    osc.set_orientation_target(orientation)
    frame = tool.frame(tool.ee_frame)
    state = tool.compute_state(q, v, (frame,), mass_matrix_inverse=True)
    a, b = hybrid.compute_residual(state, t), osc.compute_residual(state, t)
    np.testing.assert_array_equal(a.A, b.A)
    scale = max(1.0, float(np.max(np.abs(b.b))))
    np.testing.assert_allclose(a.b, b.b, rtol=0, atol=1e-9 * scale, err_msg="residual target J qdd")
    np.testing.assert_allclose(a.metric, b.metric, rtol=1e-9, atol=1e-12, err_msg="metric Lambda")
    qp_h = qp_controller(tool, [hybrid, (PostureTask(tool), 1)], limits=[])
    qp_o = qp_controller(tool, [osc, (PostureTask(tool), 1)], limits=[])
    qp_h(q, v, t)
    qp_o(q, v, t)
    assert qp_h.qp_failures == qp_o.qp_failures == 0
    np.testing.assert_allclose(
        qp_solution_torque(tool, qp_h, q, v), qp_solution_torque(tool, qp_o, q, v), rtol=0, atol=TOLERANCE_NM
    )


def test_projector_properties(tool, rng):
    q = rng.uniform(tool.limits.q_lower + 0.1, tool.limits.q_upper - 0.1)
    frame = tool.frame(tool.ee_frame)
    state = tool.compute_state(q, np.zeros(7), (frame,), mass_matrix_inverse=True)
    J = state.frame(frame).jacobian
    Lambda = np.linalg.inv(J @ state.M_inv @ J.T)
    for axes in ([False, False, True, False, False, False], [True, False, True, False, True, False]):
        task = HybridForceTask(tool, axes=axes)
        A = task.A
        P = projector(Lambda, A)
        np.testing.assert_allclose(A @ np.linalg.solve(Lambda, P), 0.0, atol=1e-9)
        np.testing.assert_allclose((np.eye(6) - P) @ A.T, A.T, atol=1e-9)
        np.testing.assert_allclose(P @ P, P, atol=1e-9)
    np.testing.assert_array_equal(projector(Lambda, np.zeros((0, 6))), np.eye(6))


def test_force_axes_carry_the_force_law_and_nothing_else(tool, rng):
    """Free-space acceleration along the normal comes from f alone: G f, with G = A Lambda^-1 A^T."""
    q = rng.uniform(tool.limits.q_lower + 0.2, tool.limits.q_upper - 0.2)
    v = 0.3 * rng.uniform(-tool.limits.v_max, tool.limits.v_max)
    frame = tool.frame(tool.ee_frame)
    state = tool.compute_state(q, v, (frame,), mass_matrix_inverse=True)
    ee = state.frame(frame)
    task = HybridForceTask.on_surface(tool, force_ki=0.0)
    task.set_target(ee.position + [0.05, -0.03, 0.2])  # a large motion error, also along the normal
    task.set_force_target(12.0)
    task.set_measured_wrench([1.0, 2.0, -7.0, 0.1, 0.2, 0.3])
    residual = task.compute_residual(state, 0.0)
    acc = residual.b + ee.jacobian_dot_v  # the frame's acceleration if the task is met [m/s², rad/s²]
    J = ee.jacobian
    G = task.A @ J @ state.M_inv @ J.T @ task.A.T
    f = 12.0 + 0.5 * (12.0 - 7.0) - 200.0 * float((task.A @ ee.velocity)[0])
    np.testing.assert_allclose(task.force_command, [f], rtol=1e-12)
    np.testing.assert_allclose(task.A @ acc, G @ [f], rtol=1e-9, atol=1e-9)


def test_on_surface_presses_into_the_surface(tool):
    task = HybridForceTask.on_surface(tool, normal=(0.0, 0.0, 2.0))
    np.testing.assert_allclose(task.task_rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-15)
    np.testing.assert_allclose(task.A, [[0, 0, -1, 0, 0, 0]], atol=1e-15)
    assert task.axes.tolist() == [False, False, True, False, False, False]
    tilted = HybridForceTask.on_surface(tool, normal=(1.0, 0.0, 0.0))
    R = tilted.task_rotation
    np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    np.testing.assert_allclose(R[:, 2], [-1.0, 0.0, 0.0], atol=1e-15)


def test_integral_accumulates_clamps_and_restarts(tool):
    task = HybridForceTask.on_surface(
        tool, force_kp=0.0, force_ki=10.0, force_damping=0.0, integral_limit=2.0
    )
    frame = tool.frame(tool.ee_frame)
    state = tool.compute_state(tool.home, np.zeros(7), (frame,), mass_matrix_inverse=True)
    task.set_target(state.frame(frame).position)
    task.set_force_target(10.0)
    task.set_measured_wrench([0.0, 0.0, -9.0, 0.0, 0.0, 0.0])  # pressing 9 N: error 1 N
    task.compute_residual(state, 1.0)
    assert task.force_command[0] == pytest.approx(10.0)  # no time elapsed yet: feed-forward only
    task.compute_residual(state, 1.01)
    assert task.force_command[0] == pytest.approx(10.0 + 10.0 * 1.0 * 0.01)
    task.compute_residual(state, 1.01)  # same instant again: no double integration
    assert task.force_command[0] == pytest.approx(10.1)
    task.compute_residual(state, 2.0)
    assert task.force_command[0] == pytest.approx(12.0), "k_i * integral is clamped to integral_limit"
    task.set_axes(task.axes)
    assert task.integral.tolist() == [0.0]
    task.set_force_target(10.0)
    task.compute_residual(state, 3.0)
    assert task.force_command[0] == pytest.approx(10.0)


@pytest.mark.parametrize(
    ("force", "match"),
    [
        (float("nan"), "finite"),
        (-1.0, ">= 0"),
        ([1.0, 2.0], "shape"),
        ("ten", "numeric"),
        (float("inf"), "finite"),
    ],
)
def test_bad_force_targets_are_refused(tool, force, match):
    task = HybridForceTask.on_surface(tool)
    with pytest.raises(TaskDefinitionError, match=match):
        task.set_force_target(force)


def test_torque_targets_may_be_negative(tool):
    task = HybridForceTask(tool, axes=[False, False, True, False, False, True])
    task.set_force_target([5.0, -0.3])
    with pytest.raises(TaskDefinitionError, match="z"):
        task.set_force_target([-5.0, 0.3])


@pytest.mark.parametrize(
    ("wrench", "match"), [([0.0] * 5, "shape"), ([0, 0, float("nan"), 0, 0, 0], "finite"), (None, "shape")]
)
def test_bad_measured_wrenches_are_refused(tool, wrench, match):
    task = HybridForceTask.on_surface(tool)
    with pytest.raises(TaskDefinitionError, match=match):
        task.set_measured_wrench(wrench)


def test_missing_measurement_is_an_error(tool):
    task = HybridForceTask.on_surface(tool)
    frame = tool.frame(tool.ee_frame)
    state = tool.compute_state(tool.home, np.zeros(7), (frame,), mass_matrix_inverse=True)
    task.set_target(state.frame(frame).position)
    with pytest.raises(TargetNotSet, match="set_measured_wrench"):
        task.compute_residual(state, 0.0)
    motion_only = HybridForceTask(tool, axes=[False] * 6)
    motion_only.set_target(state.frame(frame).position)
    motion_only.compute_residual(state, 0.0)  # no force axis: no measurement needed


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"axes": [0, 0, 1, 0, 0, 0]}, "6 booleans"),
        ({"axes": [True] * 5}, "6 booleans"),
        ({"task_rotation": np.diag([1.0, 1.0, -1.0])}, "rotation"),
        ({"task_rotation": np.full((3, 3), np.nan)}, "finite"),
        ({"force_kp": -1.0}, "force_kp"),
        ({"force_ki": float("nan")}, "force_ki"),
        ({"force_damping": -5.0}, "force_damping"),
        ({"stiffness": [1.0, 2.0]}, "stiffness"),
        ({"integral_limit": -1.0}, "integral_limit"),
    ],
)
def test_bad_construction_is_refused(tool, kwargs, match):
    with pytest.raises(TaskDefinitionError, match=match):
        HybridForceTask(tool, **kwargs)


def test_on_surface_refuses_a_zero_normal(tool):
    with pytest.raises(TaskDefinitionError, match="normal"):
        HybridForceTask.on_surface(tool, normal=(0.0, 0.0, 0.0))

r"""The lab's J^T impedance law: its formula, its physics, and its input checks.

(a) The torque equals :math:`J_p^T [K_p (x_d - x) + K_d (\dot x_d - J_p \dot q)]
- K_q \dot q + h` recomputed here from MuJoCo's own quantities (``site_xpos``,
``mj_jacSite``, ``qfrc_bias``), with the lab's constants written out again.

(b) At rest under a constant external force :math:`f` on the flange point,
:math:`M \ddot q + h = \tau + J_p^T f` and the law give
:math:`J_p^T (K_p (x_d - x) + f) = 0`, and :math:`J_p^T` (7x3, rank 3) is
injective, so the flange settles at :math:`x = x_d + f / K_p`: a spring of
stiffness :math:`K_p`. The push is applied at the flange origin (body
``panda_link8``, offset 0), so it exerts no moment on the hand.

(c) Bad gains, frames and states are refused with the library's exceptions.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import mujoco_truth, random_state

from wbc import FrameNotFound, TaskDefinitionError
from wbc.baselines import JTImpedance
from wbc.robots import PANDA_JOINT_DAMPING
from wbc.apps.scenario import Push, Scenario, run
from wbc.trajectory import Circle, Fixed

#: The Day-6 lab's joint damping, written out independently of the library [N·m·s/rad].
LAB_KQ = np.array([5.0, 5.0, 5.0, 5.0, 2.0, 2.0, 2.0])


def lab_torque(robot, q, v, x_des, xd_des, kp, kd, kq):
    """The lab's law evaluated on MuJoCo's kinematics and bias forces."""
    mj = mujoco_truth(robot, q, v, site=robot.ee_frame)
    Jp = mj.jacobian[:3]
    F = kp * (x_des - mj.position) + kd * (xd_des - Jp @ v)
    return Jp.T @ F - kq * v + mj.bias, F


def test_lab_joint_damping_is_the_labs():
    np.testing.assert_array_equal(PANDA_JOINT_DAMPING, LAB_KQ)


@pytest.mark.parametrize("case", range(10))
def test_torque_is_the_labs_formula_with_default_gains(robot, rng, case):
    """Default gains: Kp = 1500 N/m, Kd = 2 sqrt(Kp) (the lab's rule), the lab's Kq."""
    reference = Circle()
    controller = JTImpedance(robot, reference)
    q, v = random_state(robot, rng, speed=0.5)
    t = float(rng.uniform(0.0, 8.0))
    x_des, xd_des, _ = reference(t)
    kp = 1500.0
    expected, F = lab_torque(robot, q, v, x_des, xd_des, kp, 2.0 * math.sqrt(kp), LAB_KQ)
    tau = controller(q, v, t)
    scale = max(1.0, np.max(np.abs(expected)))
    np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-8 * scale, err_msg=f"tau at q={q}, v={v}, t={t}")
    np.testing.assert_allclose(controller.task_force, F, rtol=0, atol=1e-8 * max(1.0, np.max(np.abs(F))),
                               err_msg="task_force must be the commanded Cartesian force")


@pytest.mark.parametrize("case", range(5))
def test_torque_is_the_labs_formula_with_explicit_gains(robot, rng, case):
    reference = Circle(center=(0.45, 0.05, 0.4), radius=0.05, frequency_hz=0.5)
    kp = rng.uniform(100.0, 3000.0, 3)
    kd = rng.uniform(0.0, 100.0, 3)
    kq = rng.uniform(0.0, 10.0, 7)
    controller = JTImpedance(robot, reference, stiffness=kp, damping=kd, joint_damping=kq)
    q, v = random_state(robot, rng, speed=0.5)
    t = float(rng.uniform(0.0, 4.0))
    x_des, xd_des, _ = reference(t)
    expected, _ = lab_torque(robot, q, v, x_des, xd_des, kp, kd, kq)
    tau = controller(q, v, t)
    scale = max(1.0, np.max(np.abs(expected)))
    np.testing.assert_allclose(tau, expected, rtol=0, atol=1e-8 * scale, err_msg=f"kp={kp}, kd={kd}, kq={kq}")


@pytest.mark.parametrize("case", range(5))
def test_null_space_posture_adds_a_torque_the_flange_does_not_feel(robot, rng, case):
    """posture_stiffness K_n adds N^T K_n (q_n - q): no flange acceleration (MuJoCo's M and J), not zero.

    So the lab's law with the null-space term tracks as the lab's law does,
    while the redundant joints are pulled toward q_n.
    """
    reference = Circle()
    kn = rng.uniform(1.0, 30.0, robot.nv)
    posture = robot.home + rng.uniform(-0.5, 0.5, robot.nv)
    q, v = random_state(robot, rng, speed=0.5)
    t = float(rng.uniform(0.0, 8.0))
    lab = JTImpedance(robot, reference)(q, v, t)
    extra = JTImpedance(robot, reference, posture=posture, posture_stiffness=kn)(q, v, t) - lab
    mj = mujoco_truth(robot, q, v, site=robot.ee_frame)
    Jp = mj.jacobian[:3]
    flange_acceleration = Jp @ np.linalg.solve(mj.M, extra)  # [m/s^2]
    tau0 = kn * (posture - q)
    assert np.linalg.norm(extra) > 0.1 * np.linalg.norm(tau0), "the null-space term is missing"
    np.testing.assert_allclose(flange_acceleration, 0.0, atol=1e-9 * max(1.0, np.linalg.norm(tau0)))
    # N^T is a projector: applying the term to its own output changes nothing.
    Lambda = np.linalg.inv(Jp @ np.linalg.solve(mj.M, Jp.T))
    N_T = np.eye(robot.nv) - Jp.T @ Lambda @ Jp @ np.linalg.inv(mj.M)
    np.testing.assert_allclose(extra, N_T @ tau0, atol=1e-8 * max(1.0, np.linalg.norm(tau0)))


# --- (b) physics ---------------------------------------------------------------

PUSH_START = 0.5  # [s] rest first: the law must hold the home pose still
DURATION = 3.0  # [s] the push then lasts 2.5 s; settling to 1 % takes < 1 s at these gains


@pytest.mark.slow
@pytest.mark.parametrize(
    ("kp", "force"),
    [
        (1500.0, (30.0, 0.0, 0.0)),
        (500.0, (30.0, 0.0, 0.0)),
        (1000.0, (0.0, 0.0, -30.0)),
    ],
    ids=["kp1500-x", "kp500-x", "kp1000-down"],
)
def test_constant_push_settles_at_f_over_kp(robot, ee_id, kp, force):
    force = np.array(force)
    x_home = robot.compute_state(robot.home, np.zeros(robot.nv), (ee_id,)).frame(ee_id).position.copy()
    reference = Fixed(x_home)
    push = Push(force=force, start=PUSH_START, duration=DURATION, body="panda_link8", offset=(0.0, 0.0, 0.0))
    log = run(robot, JTImpedance(robot, reference, stiffness=kp), Scenario(reference=reference, push=push, duration=DURATION))

    before = log.t < PUSH_START
    drift = np.max(np.linalg.norm(log.x[before] - x_home, axis=1))
    assert drift < 1e-6, f"with no push the flange must stay at home (gravity compensated); drifted {drift:.2e} m"

    speed = np.linalg.norm(log.xd[-1])
    assert speed < 1e-4, f"not settled: flange speed {speed:.2e} m/s at the end"
    assert np.max(np.abs(log.qd[-1])) < 1e-3, f"not settled: joint speeds {log.qd[-1]}"

    expected = np.linalg.norm(force) / kp  # a spring of stiffness Kp under force |F|
    direction = force / np.linalg.norm(force)
    displacement = log.x[-1] - x_home
    along = float(displacement @ direction)
    across = float(np.linalg.norm(displacement - along * direction))
    assert along == pytest.approx(expected, rel=0.01), (
        f"settled displacement {along * 1e3:.3f} mm along the push, F/Kp = {expected * 1e3:.3f} mm"
    )
    assert across < 0.01 * expected, f"displacement across the push {across * 1e3:.3f} mm"
    np.testing.assert_allclose(log.task_force[-1], -force, rtol=0, atol=0.01 * np.linalg.norm(force),
                               err_msg="at rest the commanded force must balance the push")


# --- (c) input checks -----------------------------------------------------------


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"stiffness": -1.0}, "stiffness"),
        ({"stiffness": [1500.0, -1.0, 1500.0]}, "stiffness"),
        ({"stiffness": float("nan")}, "stiffness"),
        ({"stiffness": float("inf")}, "stiffness"),
        ({"stiffness": [1500.0, 1500.0]}, "stiffness"),
        ({"stiffness": np.ones((3, 3))}, "stiffness"),
        ({"stiffness": "stiff"}, "stiffness"),
        ({"stiffness": True}, "stiffness"),
        ({"damping": -2.0}, "damping"),
        ({"damping": [1.0, float("nan"), 1.0]}, "damping"),
        ({"damping": [1.0, 1.0, 1.0, 1.0]}, "damping"),
        ({"joint_damping": -5.0}, "joint_damping"),
        ({"joint_damping": np.ones(6)}, "joint_damping"),
        ({"joint_damping": [5.0] * 6 + [float("inf")]}, "joint_damping"),
        ({"posture_stiffness": -1.0}, "posture_stiffness"),
        ({"posture_stiffness": [10.0] * 6}, "posture_stiffness"),
        ({"posture": [0.0] * 6}, "posture"),
        ({"posture": [0.0] * 6 + [float("nan")]}, "posture"),
    ],
)
def test_bad_gains_are_refused(robot, kwargs, name):
    with pytest.raises(TaskDefinitionError, match=name):
        JTImpedance(robot, Circle(), **kwargs)


def test_unknown_frame_lists_the_available_ones(robot):
    with pytest.raises(FrameNotFound, match="no_such_frame") as info:
        JTImpedance(robot, Circle(), frame="no_such_frame")
    message = str(info.value)
    for frame in ("attachment_site", "panda_link8", "panda_hand"):
        assert frame in message, f"{frame} missing from: {message}"
    assert info.value.available == robot.frame_names
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize(
    ("q", "v", "name"),
    [
        (np.zeros(6), np.zeros(7), "q"),
        (np.zeros(8), np.zeros(7), "q"),
        (np.zeros((7, 1)), np.zeros(7), "q"),
        (np.zeros(7), np.zeros(6), "v"),
        (np.array([0.0, np.nan, 0, -2.0, 0, 1.5, 0.8]), np.zeros(7), "q"),
        (np.array([0.0, np.inf, 0, -2.0, 0, 1.5, 0.8]), np.zeros(7), "q"),
        (np.zeros(7), np.full(7, np.nan), "v"),
        ([0.0] * 6, [0.0] * 7, "q"),
        ("home", np.zeros(7), "q"),
    ],
)
def test_bad_state_is_refused(robot, q, v, name):
    controller = JTImpedance(robot, Circle())
    with pytest.raises(TaskDefinitionError, match=rf"^{name} "):
        controller(q, v, 0.0)


def test_list_state_is_accepted(robot):
    controller = JTImpedance(robot, Circle())
    tau = controller(list(robot.home), [0.0] * 7, 0.0)
    np.testing.assert_allclose(tau, controller(robot.home, np.zeros(7), 0.0), rtol=0, atol=0)

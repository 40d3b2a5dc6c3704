"""The kinematic baseline (mink IK + joint PD with gravity compensation): it tracks and stays within limits.

Choice under test: :class:`wbc.baselines.MinkIKPD` clips its torque to the robot's limits
(``clip=True``, the default), so what it commands is what the motors apply.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from wbc.baselines import MinkIKPD
from wbc.baselines.mink_ik import matching_joint_stiffness
from wbc.exceptions import FrameNotFound, TaskDefinitionError
from wbc.apps.scenario import Push, Scenario, run
from wbc.trajectory import Fixed


@pytest.fixture(scope="module")
def fixed_target_run(robot):
    """Hold a target 8 cm from the home flange position for 1.5 s, no push."""
    state = robot.compute_state(robot.home, np.zeros(robot.nv), (robot.frame(robot.ee_frame),), mass_matrix=False)
    start = state.frame(robot.frame(robot.ee_frame)).position
    target = Fixed(start + np.array([0.08, 0.0, -0.03]))
    controller = MinkIKPD(robot, target, joint_stiffness=matching_joint_stiffness(robot, 1500.0))
    scenario = Scenario(reference=target, push=Push(force=(0.0, 0.0, 0.0)), duration=1.5)
    return controller, run(robot, controller, scenario)


def test_error_to_a_fixed_target_decreases(fixed_target_run):
    _, log = fixed_target_run
    err = log.error
    assert err[0] == pytest.approx(np.hypot(0.08, 0.03), rel=1e-6)
    assert err[-1] < 0.1 * err[0]
    # it keeps decreasing: each quarter of the run ends closer than the one before
    quarters = [err[i * len(err) // 4 : (i + 1) * len(err) // 4].mean() for i in range(4)]
    assert all(b < a for a, b in zip(quarters, quarters[1:]))


def test_torque_is_clipped_to_the_limits(fixed_target_run, robot):
    _, log = fixed_target_run
    assert np.all(np.abs(log.tau) <= robot.limits.tau_max + 1e-12)
    np.testing.assert_allclose(log.tau, log.tau_applied, atol=1e-9)


def test_torque_is_the_pd_law_plus_gravity(robot, rng):
    target = Fixed([0.45, 0.05, 0.45])
    kj = np.array([90.0, 80.0, 70.0, 60.0, 20.0, 15.0, 10.0])
    dj = np.array([9.0, 8.0, 7.0, 6.0, 2.0, 1.5, 1.0])
    controller = MinkIKPD(robot, target, joint_stiffness=kj, joint_damping=dj, clip=False)
    q = robot.home + rng.uniform(-0.05, 0.05, robot.nq)
    v = rng.uniform(-0.2, 0.2, robot.nv)
    tau = controller(q, v, 0.0)
    g = pin.computeGeneralizedGravity(robot.pin_model, robot.create_data(), q)
    expected = kj * (controller.q_ref - q) + dj * (controller.qd_ref - v) + g
    np.testing.assert_allclose(tau, expected, rtol=1e-12, atol=1e-12)
    # the IK's first step starts from the measured configuration, moved by one integrated velocity
    np.testing.assert_allclose(controller.q_ref, q + controller.qd_ref * controller.dt, atol=1e-12)
    assert np.all(np.abs(controller.qd_ref) <= robot.limits.v_max + 1e-9)


def test_matching_stiffness_gives_kp_along_the_direction(robot):
    fid = robot.frame(robot.ee_frame)
    Jp = robot.compute_state(robot.home, np.zeros(robot.nv), (fid,), mass_matrix=False).frame(fid).jacobian[:3]
    k = matching_joint_stiffness(robot, 1500.0)
    compliance = Jp @ Jp.T / k  # [m/N] for the joint spring k I
    assert 1.0 / compliance[0, 0] == pytest.approx(1500.0, rel=1e-12)


def test_bad_arguments_are_refused(robot):
    target = Fixed([0.4, 0.0, 0.5])
    with pytest.raises(TaskDefinitionError, match="joint_stiffness"):
        MinkIKPD(robot, target, joint_stiffness=-1.0)
    with pytest.raises(FrameNotFound):
        MinkIKPD(robot, target, frame="nope")
    with pytest.raises(TaskDefinitionError, match="direction"):
        matching_joint_stiffness(robot, 1500.0, direction=(0.0, 0.0, 0.0))

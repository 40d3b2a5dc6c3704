"""OrientationTask: the operational-space law on the rotational rows only, checked against an independent closed form."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from helpers import qp_controller, random_state

from wbc import TaskDefinitionError
from wbc.tasks import OrientationTask, OSCTask, PostureTask, critical_damping
from wbc.trajectory import Fixed

#: Task-space acceleration agreement [rad/s², m/s²]: the QP's null-space
#: regulariser (1e-6 relative) and the solver tolerance leave ~1e-8.
ACC_TOL = 1e-6


def frame_terms(robot, q, v, frame):
    """World-aligned Jacobian (6, nv), J̇v (6,), rotation, angular velocity, M^-1, straight from Pinocchio."""
    model, data = robot.pin_model, robot.pin_model.createData()
    fid = model.getFrameId(frame)
    pin.computeJointJacobians(model, data, q)
    pin.forwardKinematics(model, data, q, v, np.zeros(model.nv))
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    a = pin.getFrameClassicalAcceleration(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    Jdv = np.concatenate([a.linear, a.angular])
    M = pin.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    return J, Jdv, data.oMf[fid].rotation, (J @ v)[3:], np.linalg.inv(M)


@pytest.mark.parametrize("seed", range(5))
def test_angular_acceleration_is_the_closed_form(robot, seed):
    rng = np.random.default_rng(seed)
    q, v = random_state(robot, rng, speed=0.3)
    R_d = pin.exp3(rng.normal(scale=0.4, size=3))
    K = rng.uniform(20.0, 200.0, 3)
    task = OrientationTask(robot, K, target=R_d)
    controller = qp_controller(robot, [(task, 0), (PostureTask(robot), 1)], limits=[], compiled=False)
    controller(q, v, 0.0)
    J, Jdv, R, omega, M_inv = frame_terms(robot, q, v, robot.ee_frame)
    Jw = J[3:]
    Lambda = np.linalg.inv(Jw @ M_inv @ Jw.T)
    D = critical_damping(Lambda, K, 1.0)
    wanted = np.linalg.solve(Lambda, K * pin.log3(R_d @ R.T) - D @ omega)
    achieved = Jw @ controller.last_ddq + Jdv[3:]
    np.testing.assert_allclose(achieved, wanted, rtol=0, atol=ACC_TOL * max(1.0, np.abs(wanted).max()))


def test_position_task_beside_it_is_not_pulled(robot, rng):
    """A position OSC and an orientation task on one level: the position rows get exactly the position law."""
    q, v = random_state(robot, rng, speed=0.3)
    x_d = np.array([0.45, 0.05, 0.45])
    position = OSCTask(robot, 800.0, reference=Fixed(x_d))
    alone = qp_controller(robot, [(OSCTask(robot, 800.0, reference=Fixed(x_d)), 0), (PostureTask(robot), 1)],
                          limits=[], compiled=False)
    both = qp_controller(robot, [(position, 0), (OrientationTask(robot, 100.0, target=np.eye(3)), 0),
                                 (PostureTask(robot), 1)], limits=[], compiled=False)
    alone(q, v, 0.0)
    both(q, v, 0.0)
    J, Jdv, *_ = frame_terms(robot, q, v, robot.ee_frame)
    np.testing.assert_allclose(J[:3] @ both.last_ddq + Jdv[:3], J[:3] @ alone.last_ddq + Jdv[:3], atol=ACC_TOL)
    assert not np.allclose(both.last_ddq, alone.last_ddq, atol=1e-3), "the orientation task did nothing"


def test_refuses_a_moving_target_and_a_bad_rotation(robot):
    task = OrientationTask(robot)
    with pytest.raises(TaskDefinitionError, match="velocity and acceleration must be None"):
        task.set_target(np.eye(3), velocity=np.zeros(3))
    with pytest.raises(TaskDefinitionError, match="rotation"):
        task.set_target(np.ones((3, 3)))
    with pytest.raises(TaskDefinitionError, match=r"stiffness must be >= 0"):
        OrientationTask(robot, -1.0)


def test_a_push_run_holds_the_hand_down_and_logs_its_orientation(robot):
    """OSC to a point, the hand held pointing down, posture below: the log's R says where the hand pointed.

    The logged rotation is MuJoCo's (the site's ``xmat``); it is checked
    against Pinocchio's frame placement at the logged joints, so the log is
    the plant's truth and not the controller's belief.
    """
    from wbc import Stack
    from wbc.apps.scenario import Push, Scenario, run
    from wbc.qp_controller import QPController

    down = np.diag([1.0, -1.0, -1.0])
    stack = Stack(robot)
    stack.add(OSCTask(robot, stiffness=1500.0, reference=Fixed([0.45, 0.1, 0.45])), priority=0)
    stack.add(OrientationTask(robot, stiffness=150.0, target=down), priority=0)
    stack.add(PostureTask(robot, stiffness=10.0), priority=1)
    log = run(robot, QPController(stack), Scenario(push=Push(start=2.0, duration=0.5), duration=3.0))
    assert log.R is not None and log.R.shape == (len(log.t), 3, 3)
    data = robot.pin_model.createData()
    fid = robot.pin_model.getFrameId(robot.ee_frame)
    for k in (0, len(log.t) // 2, len(log.t) - 1):
        pin.framesForwardKinematics(robot.pin_model, data, log.q[k])
        # log.R[k] is after the step from log.q[k]: one 1 ms step of rotation apart at most.
        gap = np.linalg.norm(pin.log3(data.oMf[fid].rotation.T @ log.R[k]))
        assert gap < 0.01, f"step {k}: logged rotation and Pinocchio's differ by {gap:.3g} rad"
    # Hand down: the angle between the hand and the target, settled before the push (1.5-2 s) [rad].
    settled = (log.t > 1.5) & (log.t < 2.0)
    tilt = max(np.linalg.norm(pin.log3(down.T @ R)) for R in log.R[settled])
    assert tilt < 1e-3, f"the hand is {np.degrees(tilt):.3f} deg from pointing down before the push"

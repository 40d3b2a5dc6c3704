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

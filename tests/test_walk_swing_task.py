"""The swing-foot task (wbc.tasks.swing_foot_task) against finite differences and its closed form.

* Its point's Jacobian matches the finite difference of the point's position
  along ``pin.integrate``, and its drift the second difference along a
  constant tangent velocity (the free-flyer's constant body twist).
* Closed form: on the Go2 with the other three feet in contact and the task
  alone at level 0 (a posture and least forces below), the QP's solution gives
  the foot exactly :math:`\\ddot p_d + K(p_d - p) + D(\\dot p_d - \\dot p)`.
* Idle, its rows are zero; a trajectory's target is read at the step's time.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pinocchio as pin
import pytest

import wbc
from wbc.contacts import foot_contacts, lowest_point_of
from wbc.exceptions import FrameNotFound, TaskDefinitionError
from wbc.floating_state import FloatingState
from wbc.locomotion import SwingTrajectory
from wbc.robots.legged import stance


@cache
def go2():
    return wbc.go2()


def random_state(robot, rng):
    q = stance(robot).copy()
    q[:3] += rng.normal(0.0, 0.02, 3)
    q[3:7] = pin.Quaternion(pin.exp3(rng.normal(0.0, 0.1, 3))).coeffs()
    q[7:] = np.clip(q[7:] + rng.normal(0.0, 0.1, robot.na), robot.q_lower + 0.05, robot.q_upper - 0.05)
    return q, rng.normal(0.0, 0.5, robot.nv)


def task_and_state(rng, contacts=()):
    robot = go2()
    task = wbc.SwingFootTask(robot, "FL_foot", kp=300.0, offset=lowest_point_of(robot, "FL_foot"))
    q, v = random_state(robot, rng)
    return robot, task, q, v, FloatingState(robot, robot.pin_model.createData(), q, v, list(contacts))


def test_jacobian_matches_finite_differences(rng):
    robot, task, q, v, state = task_and_state(rng)
    _, _, J, _ = task.kinematics(state)
    h = 1e-6
    fd = np.zeros_like(J)
    for i in range(robot.nv):
        dq = np.zeros(robot.nv)
        dq[i] = h
        plus = FloatingState(robot, robot.pin_model.createData(), pin.integrate(robot.pin_model, q, dq), v, [])
        minus = FloatingState(robot, robot.pin_model.createData(), pin.integrate(robot.pin_model, q, -dq), v, [])
        fd[:, i] = (task.kinematics(plus)[0] - task.kinematics(minus)[0]) / (2 * h)
    assert np.max(np.abs(J - fd)) < 1e-6, np.max(np.abs(J - fd))


def test_drift_matches_the_second_difference(rng):
    robot, task, q, v, state = task_and_state(rng)
    p0, velocity, J, drift = task.kinematics(state)
    assert np.allclose(velocity, J @ v)
    h = 1e-4

    def at(s):
        qs = pin.integrate(robot.pin_model, q, v * s)
        return task.kinematics(FloatingState(robot, robot.pin_model.createData(), qs, v, []))[0]

    second = (at(h) - 2.0 * p0 + at(-h)) / h**2
    assert np.max(np.abs(drift - second)) < 1e-4 * (1.0 + np.max(np.abs(drift))), (drift, second)
    assert np.linalg.norm(drift) > 0.1  # non-vacuous: a real drift at this speed


def test_alone_at_level_zero_it_gives_the_commanded_acceleration(rng):
    robot = go2()
    stack = wbc.Stack(robot)
    offset = lowest_point_of(robot, "FL_foot")
    task = wbc.SwingFootTask(robot, "FL_foot", kp=[200.0, 300.0, 400.0], kd=[10.0, 20.0, 30.0],
                             offset=offset)
    stack.add(task, priority=0)
    stack.add(wbc.JointPostureTask(robot, kp=100.0), priority=1)
    stack.add(wbc.ContactForceTask(robot), priority=1, weight=1e-5)
    for contact in foot_contacts(robot, mu=0.6, min_normal_force=0.0):
        if contact.name != "FL_foot":
            stack.add_contact(contact)
    controller = wbc.QPController(stack, "daqp-native")
    q, v = stance(robot), 0.1 * rng.normal(size=robot.nv)
    state = FloatingState(robot, robot.pin_model.createData(), q, v, [])
    p, pd, _, _ = task.kinematics(state)
    p_d, v_d, a_d = p + np.array([0.02, -0.01, 0.05]), np.array([0.3, 0.0, 0.5]), np.array([1.0, -2.0, 3.0])
    task.set_target(p_d, v_d, a_d)
    controller.step(q, v, 0.0)
    ddq = controller.last_x[: robot.nv]
    _, _, J, drift = task.kinematics(state)
    wanted = a_d + task.kp * (p_d - p) + task.kd * (v_d - pd)
    assert np.allclose(J @ ddq + drift, wanted, atol=1e-7 * np.max(np.abs(wanted))), (J @ ddq + drift, wanted)
    # and not by chance: a different target gives a different acceleration
    task.set_target(p_d, v_d, -a_d)
    controller.step(q, v, 0.001)
    assert not np.allclose(J @ controller.last_x[: robot.nv] + drift, wanted, atol=0.1)


def test_idle_rows_are_zero_and_a_trajectory_is_read_at_the_step_time(rng):
    robot, task, q, v, state = task_and_state(rng)
    task.idle()
    r = task.compute_residual(state, 0.0)
    assert not task.active and not np.any(r.A) and not np.any(r.b)
    p = task.kinematics(state)[0]
    trajectory = SwingTrajectory.plan(p, p + np.array([0.1, 0.0, 0.0]), 1.0, 0.2, 0.06)
    task.follow(trajectory)
    r = task.compute_residual(state, 1.1)
    manual = wbc.SwingFootTask(robot, "FL_foot", kp=300.0, offset=task.offset)
    manual.set_target(*trajectory(1.1))
    expected = manual.compute_residual(state, 0.0)
    assert np.allclose(r.A, expected.A) and np.allclose(r.b, expected.b)
    assert not np.allclose(r.b, task.compute_residual(state, 1.0).b)


def test_errors():
    robot = go2()
    with pytest.raises(FrameNotFound):
        wbc.SwingFootTask(robot, "no_such_foot")
    with pytest.raises(TaskDefinitionError, match="kp must be >= 0"):
        wbc.SwingFootTask(robot, "FL_foot", kp=-1.0)
    task = wbc.SwingFootTask(robot, "FL_foot")
    with pytest.raises(TaskDefinitionError, match="trajectory"):
        task.follow(3.0)
    with pytest.raises(TaskDefinitionError, match="position"):
        task.set_target([0.0, 0.0])


def test_the_frame_tasks_name_an_unknown_frame_with_the_robot_s_frames():
    """The frame position, swing-foot and sole-orientation tasks resolve their frame once, through robot.frame."""
    from wbc.tasks.sole_orientation_task import SoleOrientationTask

    robot = wbc.g1()
    for make in (wbc.FramePositionTask, wbc.SwingFootTask, SoleOrientationTask):
        with pytest.raises(wbc.FrameNotFound, match="frame 'nope' not found.*available frames: universe"):
            make(robot, "nope")
        assert make(robot, "left_ankle_roll_link").frame_id == robot.frame("left_ankle_roll_link")

"""The centre of mass of a floating base against finite differences, and both paths on a turned robot.

* :class:`wbc.floating_state.FloatingState`'s CoM Jacobian is the world-axes
  derivative of Pinocchio's ``centerOfMass`` along each velocity direction
  (``pin.integrate``, central differences), on states with the base turned
  and tilted far from the standing pose: a Jacobian in the base's axes
  agrees with the world's only when the base is upright and unturned.
* The CoM velocity :math:`J_{com}\\nu` is the derivative of the CoM along
  the state's velocity.
* The compiled balance step and the numpy step give the same torque on the
  Go2 and the G1 turned by 1.2 rad about the vertical (each path builds its
  own CoM rows; they must agree in the world's axes).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from test_compiled_contact import compare_on_states, gentle_states, twins
from test_contact_qp import legged

from wbc.floating_state import FloatingState

EPS = 1e-6


def turned(robot, rng):
    """A state with the base turned and tilted anywhere, the joints near standing."""
    q = robot.standing.copy()
    q[3:7] = pin.Quaternion(pin.exp3(rng.normal(0.0, 1.0, 3))).coeffs()
    q[7:] += rng.normal(0.0, 0.1, robot.na)
    return q, rng.normal(0.0, 0.5, robot.nv)


def com_of(robot, q):
    data = robot.pin_model.createData()
    return pin.centerOfMass(robot.pin_model, data, q).copy()


@pytest.mark.parametrize("name", ["go2", "g1"])
def test_the_com_jacobian_is_the_world_derivative_of_the_com(name, rng):
    robot = legged(name)
    model = robot.pin_model
    for _ in range(3):
        q, v = turned(robot, rng)
        state = FloatingState(robot, model.createData(), q, v, ())
        J_fd = np.zeros((3, robot.nv))
        for i in range(robot.nv):
            e = np.zeros(robot.nv)
            e[i] = EPS
            J_fd[:, i] = (com_of(robot, pin.integrate(model, q, e)) - com_of(robot, pin.integrate(model, q, -e))) / (2 * EPS)
        np.testing.assert_allclose(state.com_jacobian, J_fd, rtol=0, atol=1e-7)
        np.testing.assert_allclose(state.com, com_of(robot, q), rtol=0, atol=1e-12)
        com_rate = (com_of(robot, pin.integrate(model, q, EPS * v)) - com_of(robot, pin.integrate(model, q, -EPS * v))) / (2 * EPS)
        np.testing.assert_allclose(state.com_velocity, com_rate, rtol=0, atol=1e-7)
        np.testing.assert_allclose(state.com_jacobian @ v, com_rate, rtol=0, atol=1e-7)


@pytest.mark.parametrize("name", ["go2", "g1"])
def test_turned_about_the_vertical_both_paths_build_the_same_com_rows(name, rng):
    robot = legged(name)
    compiled, reference = twins(robot)
    turn = pin.utils.rpyToMatrix(0.0, 0.0, 1.2)
    states = []
    for q, v in gentle_states(robot, rng, 12):
        q = q.copy()
        q[:3] = turn @ q[:3]
        q[3:7] = pin.Quaternion(turn @ pin.Quaternion(q[3:7]).toRotationMatrix()).coeffs()
        states.append((q, v))  # v is in the base's frame: it turns with it
    closed, solved = compare_on_states(compiled, reference, states)
    assert closed + solved == len(states) - 1

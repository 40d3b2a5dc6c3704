r"""The flange Jacobian and :math:`\dot J \dot q` are the derivatives of the flange pose.

Central differences with step ``EPS = 1e-5`` rad:

* truncation error ``EPS² / 6 · |∂³x|``: the arm is under 1.2 m long, so
  third derivatives of the flange position are O(1 m) and the error is
  ~2e-11; the rotation's central difference ``log3(R(q+ε) R(q-ε)ᵀ) / 2ε`` has
  an O(ε²) error too (the ε² terms cancel in the product);
* rounding error ``ε_mach · |x| / EPS`` ≈ 2e-16 / 1e-5 = 2e-11.

Observed errors are ~2e-11, so ``1e-8`` (m/rad or rad/rad) holds with a
margin of 500. For :math:`\dot J \dot q` the difference is taken along ``v``
itself, up to the velocity limits (≈ 2.6 rad/s), which scales the truncation
error by ``|v|³`` ≈ 20; the bound is ``1e-7`` relative to
``max(1, |J̇v|)`` (observed ~6e-10).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from helpers import assert_rel_close, random_state

EPS = 1e-5
TOL_J = 1e-8
TOL_JDOT_V = 1e-7
N_STATES = 10


def _frame(robot, fid, q, v=None):
    v = np.zeros(robot.nv) if v is None else v
    return robot.compute_state(q, v, (fid,), mass_matrix=False).frame(fid)


def _step(robot, q, dq):
    """Move on the configuration manifold (q + dq for the Panda's revolute joints)."""
    return pin.integrate(robot.pin_model, q, dq)


@pytest.mark.parametrize("case", range(N_STATES))
def test_jacobian_is_the_derivative_of_the_flange_pose(robot, ee_id, rng, case):
    q, _ = random_state(robot, rng)
    J = _frame(robot, ee_id, q).jacobian
    J_fd = np.zeros_like(J)
    for i in range(robot.nv):
        dq = np.zeros(robot.nv)
        dq[i] = EPS
        plus, minus = _frame(robot, ee_id, _step(robot, q, dq)), _frame(robot, ee_id, _step(robot, q, -dq))
        J_fd[:3, i] = (plus.position - minus.position) / (2 * EPS)
        J_fd[3:, i] = pin.log3(plus.rotation @ minus.rotation.T) / (2 * EPS)
    np.testing.assert_allclose(
        J[:3], J_fd[:3], rtol=0, atol=TOL_J,
        err_msg=f"linear rows vs central differences of the flange position, q={q}",
    )
    np.testing.assert_allclose(
        J[3:], J_fd[3:], rtol=0, atol=TOL_J,
        err_msg=f"angular rows vs central differences of the flange rotation (world frame), q={q}",
    )


@pytest.mark.parametrize("case", range(N_STATES))
def test_jacobian_dot_v_is_the_derivative_of_j_along_v(robot, ee_id, rng, case):
    q, v = random_state(robot, rng)
    frame = _frame(robot, ee_id, q, v)
    J_plus = _frame(robot, ee_id, _step(robot, q, EPS * v)).jacobian
    J_minus = _frame(robot, ee_id, _step(robot, q, -EPS * v)).jacobian
    jdot_v_fd = (J_plus - J_minus) / (2 * EPS) @ v
    assert_rel_close(frame.jacobian_dot_v, jdot_v_fd, TOL_JDOT_V, f"J̇v at q={q}, v={v}")
    assert np.max(np.abs(jdot_v_fd)) > 1e-3, "J̇v should not vanish at a random moving state"


def test_jacobian_dot_v_vanishes_at_rest(robot, ee_id, rng):
    q, _ = random_state(robot, rng)
    np.testing.assert_array_equal(_frame(robot, ee_id, q).jacobian_dot_v, np.zeros(6))


def test_state_is_read_only(robot, ee_id, rng):
    q, v = random_state(robot, rng)
    state = robot.compute_state(q, v, (ee_id,))
    frame = state.frame(ee_id)
    for name, array in [("q", state.q), ("M", state.M), ("h", state.h), ("J", frame.jacobian),
                        ("position", frame.position)]:
        with pytest.raises(ValueError, match="read-only"):
            array[0] = 1.0
        assert not array.flags.writeable, name
    with pytest.raises(KeyError, match="frames="):
        state.frame(ee_id + 1)


@pytest.mark.parametrize("base", [False, True])
def test_floating_posture_rows_are_the_rate_of_its_error(rng, base):
    r"""On a floating base, wbc.PostureTask's rows A (on x = (q̈, f)) are minus the derivative of its error.

    The error is :math:`e(q) = (q_d \ominus q)` on the rows it covers (Pinocchio's difference, the base's on
    SE(3) with ``base``); along a tangent velocity :math:`\nu` from the target, :math:`\dot e = -A_{\ddot q}\nu`
    (finite differences on the manifold, ``pin.integrate``), and A is zero on the contact forces.
    """
    from test_contact_qp import contact_qp, legged, near_stance

    import wbc
    from wbc.contacts import foot_contacts

    robot = legged("go2")
    model = robot.pin_model
    target, _ = near_stance(robot, rng)
    task = wbc.PostureTask(robot, target=target, kp=100.0, base=base)
    stack = wbc.Stack(robot, limits=[])
    stack.add(task, priority=0)
    controller = contact_qp(stack, foot_contacts(robot), compiled=False)
    for _ in range(5):
        nu = rng.normal(size=robot.nv)
        controller(target, nu, 0.0)
        state = controller.last_state
        residual = task.compute_residual(state, 0.0)
        A = residual.A
        assert A.shape == (robot.nv - (0 if base else 6), state.nx)
        np.testing.assert_array_equal(A[:, robot.nv :], 0.0)  # nothing on the forces
        moved = pin.integrate(model, target, EPS * nu)
        rate = (pin.difference(model, moved, target)[0 if base else 6 :] - 0.0) / EPS
        np.testing.assert_allclose(rate, -A[:, : robot.nv] @ nu, rtol=0, atol=TOL_J * 100 * max(1.0, np.abs(nu).max()))
        # and b = kp e - kd ν, here at the target (e = 0): the kd term alone
        np.testing.assert_allclose(residual.b, -task.kd * nu[0 if base else 6 :], rtol=0, atol=1e-12)

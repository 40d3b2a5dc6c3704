"""Pinocchio (control model) and MuJoCo (plant) describe the same robot.

On random states drawn within the joint ranges (and velocities within the
velocity limits), the mass matrix, the bias forces, the flange pose and the
flange Jacobian that :meth:`wbc.Robot.compute_state` returns must equal what
MuJoCo computes for its own model, to 1e-8 relative (observed: ~1e-15). Any
modelling mismatch (armature, a finger left mobile, an inertia re-balanced by
the URDF importer, a frame offset) shows up far above that tolerance.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import assert_rel_close, mujoco_truth, random_state

from wbc.robots import panda

REL = 1e-8
N_STATES = 20


@pytest.fixture(params=range(N_STATES), ids=lambda i: f"state{i}")
def pair(request, robot, rng):
    """One random state, with Pinocchio's and MuJoCo's quantities at it."""
    q, v = random_state(robot, rng)
    fid = robot.frame("attachment_site")
    state = robot.compute_state(q, v, (fid,))
    return q, v, state, state.frame(fid), mujoco_truth(robot, q, v, site="attachment_site")


def test_mass_matrix(pair):
    q, _, state, _, mj = pair
    assert state.M is not None
    assert_rel_close(state.M, mj.M, REL, f"M(q) Pinocchio vs mj_fullM at q={q}")
    np.testing.assert_array_equal(state.M, state.M.T, err_msg="M must be exactly symmetric")


def test_bias_forces(pair):
    q, v, state, _, mj = pair
    assert_rel_close(state.h, mj.bias, REL, f"h(q, v) vs qfrc_bias at q={q}, v={v}")


def test_flange_position(pair):
    q, _, _, frame, mj = pair
    assert_rel_close(frame.position, mj.position, REL, f"flange position at q={q}")


def test_flange_rotation(pair):
    q, _, _, frame, mj = pair
    assert_rel_close(frame.rotation, mj.rotation, REL, f"flange rotation at q={q}")
    np.testing.assert_allclose(
        frame.rotation @ frame.rotation.T, np.eye(3), rtol=0, atol=1e-12, err_msg="R is not orthonormal"
    )


def test_flange_jacobian(pair):
    q, v, _, frame, mj = pair
    assert frame.jacobian.shape == (6, 7)
    assert_rel_close(frame.jacobian, mj.jacobian, REL, f"6x7 flange Jacobian (linear rows first) at q={q}")
    assert_rel_close(frame.velocity, mj.jacobian @ v, REL, "flange velocity J v")


def test_gravity_alone_at_rest(robot, rng):
    """At v = 0 the bias is pure gravity, and it is not negligible (the comparison above is not vacuous)."""
    q, _ = random_state(robot, rng)
    v = np.zeros(robot.nv)
    h = robot.compute_state(q, v).h
    assert_rel_close(h, mujoco_truth(robot, q, v).bias, REL, "g(q) vs qfrc_bias at v = 0")
    assert np.max(np.abs(h)) > 1.0, f"gravity torque suspiciously small: {h}"


def test_comparison_detects_an_armature_mismatch(robot, rng):
    """A Pinocchio model with 0.1 kg·m² more armature differs from the plant by exactly 0.1 I."""
    q, v = random_state(robot, rng)
    heavier = panda(armature=0.2)
    M_heavy = heavier.compute_state(q, v).M
    np.testing.assert_allclose(
        M_heavy - mujoco_truth(robot, q, v).M, 0.1 * np.eye(robot.nv), rtol=0, atol=1e-10,
        err_msg="armature must enter M as a diagonal term",
    )


def test_joint_ranges_and_motors_agree(robot):
    """The plant's joint ranges and motor ranges are the limits the controller is told."""
    m = robot.mj_model
    for i, name in enumerate(robot.joint_names):
        joint = m.joint(name)
        assert bool(m.jnt_limited[joint.id]), f"{name} has no range in MuJoCo"
        np.testing.assert_allclose(
            joint.range, [robot.limits.q_lower[i], robot.limits.q_upper[i]], rtol=0, atol=1e-12,
            err_msg=f"{name} range",
        )
        np.testing.assert_allclose(
            m.actuator(name).ctrlrange, [-robot.limits.tau_max[i], robot.limits.tau_max[i]], rtol=0,
            atol=1e-12, err_msg=f"{name} motor range",
        )
        assert m.dof_armature[joint.dofadr[0]] == pytest.approx(robot.pin_model.armature[i], abs=0)


@pytest.mark.parametrize("case", range(5))
def test_push_joint_torque_is_j_transpose_f_at_the_hand_centre_of_mass(robot, rng, case):
    """MujocoSim.push_joint_torque against two other sources, on random states and forces.

    (1) What the plant feels: M (qacc with the push - qacc without) from one
    MuJoCo step's dynamics (the push goes through xfrc_applied, as in a run).
    (2) Pinocchio: J_p^T f with the hand frame's LOCAL_WORLD_ALIGNED Jacobian
    shifted to MuJoCo's centre of mass of the hand, J_p = J_v - [c - o]x J_w.
    """
    import mujoco
    import pinocchio as pin

    from wbc.apps.sim import MujocoSim

    q, _ = random_state(robot, rng)
    force = rng.uniform(-120.0, 120.0, 3)
    sim = MujocoSim(robot, q)
    sim.set_push(force, robot.push_body)
    sim.observe()
    tau_push = sim.push_joint_torque()
    m, d = sim.model, sim.data
    dof = [m.joint(n).dofadr[0] for n in robot.joint_names]
    qacc = []
    for push in (False, True):
        d.xfrc_applied[:] = 0.0
        if push:
            d.xfrc_applied[m.body(robot.push_body).id, :3] = force
        mujoco.mj_forward(m, d)
        qacc.append(d.qacc[dof].copy())
    M = np.zeros((m.nv, m.nv))
    mujoco.mj_fullM(m, d, M)
    felt = M[np.ix_(dof, dof)] @ (qacc[1] - qacc[0])
    assert_rel_close(tau_push, felt, 1e-7, "push torque vs M dqacc")
    model = robot.pin_model
    data = model.createData()
    fid = model.getFrameId(robot.push_body)
    pin.computeJointJacobians(model, data, q)
    pin.updateFramePlacements(model, data)
    J = pin.getFrameJacobian(model, data, fid, pin.LOCAL_WORLD_ALIGNED)
    arm = d.xipos[m.body(robot.push_body).id] - data.oMf[fid].translation
    J_point = J[:3] - pin.skew(arm) @ J[3:]
    assert_rel_close(tau_push, J_point.T @ force, 1e-8, "push torque vs Pinocchio J^T f")
    assert np.max(np.abs(tau_push)) > 1.0, "a push of up to 120 N loads some joint"

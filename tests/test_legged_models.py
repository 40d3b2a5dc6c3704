"""The floating-base robots (Go2, G1, Talos reduced and full): Pinocchio and MuJoCo agree once the base's conventions are mapped.

MuJoCo is the independent oracle: its mass matrix (``mj_fullM``), bias
(``qfrc_bias``), body poses and Jacobians (``mj_jacBody``) at MuJoCo's
coordinates of the same state, mapped through
:class:`wbc.robots.legged.FloatingBaseRobot`'s one mapping, against
Pinocchio's ``crba``, ``rnea``, frame placements and frame Jacobians.
"""

from __future__ import annotations

from functools import cache

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from helpers import floating_random_state

from wbc.exceptions import TaskDefinitionError
from wbc.robots.legged import g1, go2, talos

#: Relative agreement of the two models [-]: both evaluate the same rigid-body sums in double
#: precision; measured about 1e-15 on both robots.
REL = 1e-12
GRAVITY = 9.81


@cache
def legged(name):
    return {"go2": go2, "g1": g1, "talos": talos, "talos-full": lambda: talos(full=True)}[name]()


@pytest.fixture(params=["go2", "g1", "talos", "talos-full"])
def robot(request):
    return legged(request.param)


def mujoco_at(robot, q, v):
    m = robot.mj_model
    d = mujoco.MjData(m)
    d.qpos[:], d.qvel[:] = robot.to_mujoco(q, v)
    mujoco.mj_forward(m, d)
    return m, d


def rel(a, b):
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


def test_sizes_mass_and_motors(robot):
    expected = {"go2": (19, 18, 12, 16.085), "g1": (36, 35, 29, 33.341), "talos": (39, 38, 32, 90.272),
                "talos-full": (51, 50, 44, 93.336)}[robot.name]
    assert (robot.nq, robot.nv, robot.na) == expected[:3]
    assert robot.mass == pytest.approx(expected[3], abs=1e-3)  # example-robot-data's URDF inertias
    m = robot.mj_model
    assert float(np.sum(m.body_mass)) == pytest.approx(robot.mass, rel=1e-12)
    assert m.nu == robot.na
    assert m.jnt_type[0] == mujoco.mjtJoint.mjJNT_FREE
    for i, name in enumerate(robot.joint_names):
        np.testing.assert_array_equal(m.actuator(name).ctrlrange, [-robot.tau_max[i], robot.tau_max[i]])
        np.testing.assert_allclose(m.joint(name).range, [robot.q_lower[i], robot.q_upper[i]], rtol=0, atol=1e-12)
    assert np.all(robot.tau_max > 0.0)
    assert np.all(robot.v_max > 0.0)


def test_the_mapping_round_trips_and_normalises_nothing_silently(robot, rng):
    for _ in range(10):
        q, v = floating_random_state(robot, rng)
        qpos, qvel = robot.to_mujoco(q, v)
        assert qpos[3] == q[6]  # MuJoCo's quaternion is w first
        back_q, back_v = robot.from_mujoco(qpos, qvel)
        np.testing.assert_allclose(back_q, q, rtol=0, atol=1e-15)
        np.testing.assert_allclose(back_v, v, rtol=0, atol=1e-14)
    q = robot.standing.copy()
    q[3:7] *= 2.0
    with pytest.raises(TaskDefinitionError, match="unit norm"):
        robot.to_mujoco(q, np.zeros(robot.nv))
    with pytest.raises(TaskDefinitionError, match=rf"v must have shape \({robot.nv},\)"):
        robot.to_mujoco(robot.standing, np.zeros(3))


def test_mass_matrix_and_bias_agree(robot, rng):
    data = robot.pin_model.createData()
    worst_m = worst_h = 0.0
    for _ in range(10):
        q, v = floating_random_state(robot, rng)
        m, d = mujoco_at(robot, q, v)
        M_mj = np.zeros((m.nv, m.nv))
        mujoco.mj_fullM(m, d, M_mj)
        T = robot.velocity_map(q)
        M = pin.crba(robot.pin_model, data, q)
        M = np.triu(M) + np.triu(M, 1).T
        h = pin.rnea(robot.pin_model, data, q, v, np.zeros(robot.nv))
        worst_m = max(worst_m, rel(T.T @ M_mj @ T, M))
        worst_h = max(worst_h, rel(robot.bias_from_mujoco(q, v, M_mj, d.qfrc_bias), h))
    print(f"{robot.name}: M {worst_m:.1e}, h {worst_h:.1e} relative, worst of 10 states")  # shown with -s
    assert worst_m < REL, f"{robot.name}: mass matrices differ by {worst_m:.2e} relative"
    assert worst_h < REL, f"{robot.name}: biases differ by {worst_h:.2e} relative"


def test_gravity_on_the_base_is_the_weight(robot, rng):
    """At rest the base rows of h are the robot's weight and its moment, in the base frame (Newton-Euler)."""
    data = robot.pin_model.createData()
    for _ in range(5):
        q, _ = floating_random_state(robot, rng)
        h = pin.rnea(robot.pin_model, data, q, np.zeros(robot.nv), np.zeros(robot.nv))
        R = robot.base_rotation(q)
        com = pin.centerOfMass(robot.pin_model, data, q)
        weight = np.array([0.0, 0.0, robot.mass * GRAVITY])
        np.testing.assert_allclose(h[:3], R.T @ weight, rtol=1e-12, atol=1e-9)
        # The moment of gravity about the base origin, base frame: (c - p) x (-m g) reversed as a bias.
        moment = np.cross(com - q[:3], weight)
        np.testing.assert_allclose(h[3:6], R.T @ moment, rtol=1e-9, atol=1e-9)


def test_every_link_pose_and_the_feet_jacobians_agree(robot, rng):
    model, data = robot.pin_model, robot.pin_model.createData()
    for _ in range(5):
        q, v = floating_random_state(robot, rng)
        m, d = mujoco_at(robot, q, v)
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        for b in range(1, m.nbody):
            name = m.body(b).name
            frame = data.oMf[model.getFrameId(name, pin.BODY)]
            np.testing.assert_allclose(frame.translation, d.xpos[b], rtol=0, atol=1e-12, err_msg=name)
            np.testing.assert_allclose(frame.rotation, d.xmat[b].reshape(3, 3), rtol=0, atol=1e-12, err_msg=name)
        T = robot.velocity_map(q)
        for foot in robot.feet:
            jacp, jacr = np.zeros((3, m.nv)), np.zeros((3, m.nv))
            mujoco.mj_jacBody(m, d, jacp, jacr, m.body(foot).id)
            J = pin.getFrameJacobian(model, data, model.getFrameId(foot, pin.BODY), pin.LOCAL_WORLD_ALIGNED)
            assert rel(np.vstack([jacp, jacr]) @ T, J) < REL, foot
            # And the foot's velocity is one thing in both: MuJoCo's of its qvel, Pinocchio's of v.
            np.testing.assert_allclose(J @ v, np.vstack([jacp, jacr]) @ d.qvel, rtol=0, atol=1e-12)


def test_the_standing_pose_puts_the_feet_on_the_floor_and_only_them(robot):
    m, d = mujoco_at(robot, robot.standing, np.zeros(robot.nv))
    touching = {m.body(m.geom_bodyid[c.geom2]).name for c in d.contact[: d.ncon]}
    touching |= {m.body(m.geom_bodyid[c.geom1]).name for c in d.contact[: d.ncon]}
    assert touching - {"world"} == set(robot.feet), f"{robot.name}: {sorted(touching)} touch at the stance"
    depth = max(-c.dist for c in d.contact[: d.ncon])
    assert depth < 1e-3, f"{robot.name}: a foot is {depth * 1e3:.2f} mm into the floor at the stance"
    assert np.all(robot.standing[7:] >= robot.q_lower)
    assert np.all(robot.standing[7:] <= robot.q_upper)


def test_a_box_foot_stands_on_its_bottom_face():
    """Talos's feet: one collision box each (URDF: size 0.21 x 0.13 x 0.02 m, 0.1 m below the ankle); the sole is its bottom."""
    from wbc.contacts import SoleContact, foot_contacts

    robot = legged("talos")
    contacts = foot_contacts(robot)
    assert [c.frame for c in contacts] == list(robot.feet)
    for c in contacts:
        assert isinstance(c, SoleContact)
        assert (c.half_length, c.half_width) == pytest.approx((0.105, 0.065), abs=1e-12)
        np.testing.assert_allclose(c.offset, [0.0, 0.0, -0.11], atol=1e-12)

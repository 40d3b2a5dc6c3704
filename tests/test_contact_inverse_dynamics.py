"""The closed-form contact inverse dynamics on the Go2: the equations of motion, the contacts, Newton-Euler, a stance.

Independent checks: Pinocchio's articulated-body algorithm (``aba``, not the
CRBA/RNEA the law uses) recovers the law's acceleration from its torque and
forces; the contact wrenches equal the rate of centroidal momentum plus the
weight (Pinocchio's centroidal dynamics, a physical law the law never
writes); and in MuJoCo the robot stands on those forces, which match the
forces MuJoCo's own contact solver finds (``mj_contactForce``).
"""

from __future__ import annotations

from functools import cache

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from helpers import floating_random_state

from wbc.baselines import ContactInverseDynamics
from wbc.exceptions import FrameNotFound, TaskDefinitionError
from wbc.robots.legged import go2

GRAVITY = 9.81


@cache
def robot():
    return go2()


def test_the_torque_and_forces_give_back_the_acceleration_and_hold_the_feet(rng):
    r = robot()
    law = ContactInverseDynamics(r, kp=rng.uniform(50.0, 500.0, r.nv))
    model, data = r.pin_model, r.pin_model.createData()
    for _ in range(10):
        q, v = floating_random_state(r, rng, spread=0.3)
        tau = law(q, v, 0.0)
        pin.computeJointJacobians(model, data, q)
        pin.forwardKinematics(model, data, q, v, np.zeros(r.nv))
        pin.updateFramePlacements(model, data)
        Jc = np.vstack([pin.getFrameJacobian(model, data, model.getFrameId(f), pin.LOCAL_WORLD_ALIGNED)[:3]
                        for f in r.feet])
        generalized = np.concatenate([np.zeros(6), tau]) + Jc.T @ law.forces.ravel()
        a = pin.aba(model, data, q, v, generalized)
        scale = max(1.0, float(np.max(np.abs(a))))
        assert np.max(np.abs(a - law.acceleration)) < 1e-9 * scale
        # No foot accelerates: J_c a + Jdot_c v = 0.
        pin.forwardKinematics(model, data, q, v, a)
        for foot in r.feet:
            acc = pin.getFrameClassicalAcceleration(model, data, model.getFrameId(foot), pin.LOCAL_WORLD_ALIGNED)
            assert np.max(np.abs(acc.linear)) < 1e-9 * scale, foot


def test_the_contact_wrenches_are_the_rate_of_centroidal_momentum_plus_the_weight(rng):
    r = robot()
    law = ContactInverseDynamics(r)
    model, data = r.pin_model, r.pin_model.createData()
    for _ in range(10):
        q, v = floating_random_state(r, rng, spread=0.3)
        law(q, v, 0.0)
        dh = pin.computeCentroidalMomentumTimeVariation(model, data, q, v, law.acceleration)
        com = data.com[0]
        pin.framesForwardKinematics(model, data, q)
        points = np.array([data.oMf[model.getFrameId(f)].translation for f in r.feet])
        force = law.forces.sum(axis=0)
        moment = np.cross(points - com, law.forces).sum(axis=0)
        weight = np.array([0.0, 0.0, r.mass * GRAVITY])
        np.testing.assert_allclose(force, dh.linear + weight, rtol=1e-9, atol=1e-8)
        np.testing.assert_allclose(moment, dh.angular, rtol=1e-9, atol=1e-8)


def stand(law, seconds):
    """Run ``law`` on the Go2 in MuJoCo from its stance; return the base, feet and both forces per step."""
    r = law.robot
    m, d = r.mj_model, mujoco.MjData(r.mj_model)
    d.qpos[:], d.qvel[:] = r.to_mujoco(r.standing, np.zeros(r.nv))
    mujoco.mj_forward(m, d)
    feet = [m.body(f).id for f in r.feet]
    base, toes, ours, theirs, torques = [], [], [], [], []
    for _ in range(round(seconds / r.dt)):
        q, v = r.from_mujoco(d.qpos, d.qvel)
        tau = law(q, v, d.time)
        d.ctrl[:] = tau
        mujoco.mj_step(m, d)
        measured = np.zeros((len(feet), 3))
        for i, contact in enumerate(d.contact[: d.ncon]):
            wrench = np.zeros(6)
            mujoco.mj_contactForce(m, d, i, wrench)  # on geom2 from geom1, in the contact frame
            world = contact.frame.reshape(3, 3).T @ wrench[:3]
            b1, b2 = m.geom_bodyid[contact.geom1], m.geom_bodyid[contact.geom2]
            if b1 == 0:
                measured[feet.index(b2)] += world
            else:
                measured[feet.index(b1)] -= world
        base.append(d.qpos[:3].copy())
        toes.append(d.xpos[feet].copy())
        ours.append(law.forces.copy())
        theirs.append(measured)
        torques.append(tau)
    return tuple(np.array(x) for x in (base, toes, ours, theirs, torques))


@pytest.mark.slow
def test_the_go2_stands_on_the_forces_mujoco_finds():
    r = robot()
    base, toes, ours, theirs, torques = stand(ContactInverseDynamics(r), 5.0)
    drift = np.max(np.linalg.norm(base - base[0], axis=1))
    slip = np.max(np.linalg.norm(toes[:, :, :2] - toes[0, :, :2], axis=2))
    # Measured 1.41 mm: the stance settling into MuJoCo's soft floor (0.79 mm with the soft pyramidal friction
    # the plant had before; the contact QP's CoM feedback holds its base within 0.3 mm on the same plant).
    assert drift < 2e-3, f"base drift {drift * 1e3:.2f} mm over 5 s"
    assert slip < 3e-3, f"foot slip {slip * 1e3:.2f} mm"
    assert np.all(np.abs(torques) <= r.tau_max)
    late = slice(len(base) // 2, None)  # settled: the second half
    # MuJoCo holds the robot up: its normal forces sum to the weight.
    np.testing.assert_allclose(theirs[late, :, 2].sum(axis=1), r.mass * GRAVITY, rtol=1e-3)
    # The law's forces are the ones MuJoCo's contact solver finds, foot by foot, within 3 %
    # (measured 0.7-1.1 %: the law's forces balance its own planned acceleration, the plant's are at rest).
    assert np.all(ours[late, :, 2] > 0.0), "a foot would have to pull"
    np.testing.assert_allclose(ours[late, :, 2], theirs[late, :, 2], rtol=0.03)
    gap = np.max(np.abs(ours[late, :, 2] / theirs[late, :, 2] - 1.0), axis=0)
    print(f"drift {drift * 1e3:.2f} mm, slip {slip * 1e3:.2f} mm; MuJoCo's normal forces "  # shown with -s
          f"{np.round(theirs[-1, :, 2], 1).tolist()} N (sum {theirs[-1, :, 2].sum():.1f} N), the law's within "
          f"{np.round(100 * gap, 1).tolist()} % of them")
    friction = np.linalg.norm(ours[late, :, :2], axis=2) / ours[late, :, 2]
    assert np.max(friction) < 0.1, "the stance needs almost no friction"


def test_bad_input_is_named():
    r = robot()
    with pytest.raises(FrameNotFound, match="'toe'"):
        ContactInverseDynamics(r, contacts=["toe"])
    with pytest.raises(TaskDefinitionError, match="at least one frame"):
        ContactInverseDynamics(r, contacts=[])
    with pytest.raises(TaskDefinitionError, match="kp must be >= 0"):
        ContactInverseDynamics(r, kp=-1.0)
    law = ContactInverseDynamics(r)
    with pytest.raises(TaskDefinitionError, match=r"q must have shape \(19,\)"):
        law(np.zeros(18), np.zeros(r.nv), 0.0)
    with pytest.raises(TaskDefinitionError, match="v must be finite"):
        law(r.standing, np.full(r.nv, np.nan), 0.0)

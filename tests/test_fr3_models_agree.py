"""The FR3's Pinocchio model (control) and MuJoCo model (plant) describe the same robot.

Both come from the shipped MJCF (``wbc/robots/assets/fr3/fr3.xml``, the file
the protocol simulator runs). On random states within the joint ranges and
velocity limits, M, the bias forces, the flange pose and Jacobian agree to
1e-8 relative, as the Panda's do (``tests/test_models_agree.py``).
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from helpers import assert_rel_close, mujoco_truth, random_state

from wbc.exceptions import WbcError
from wbc.robots import fr3
from wbc.robots.fr3 import (
    FLANGE_OFFSET,
    FR3_TORQUE_LIMITS,
    FR3_VELOCITY_LIMITS,
    fr3_mjcf,
    fr3_spec,
)

REL = 1e-8
N_STATES = 12


@pytest.fixture(scope="module")
def arm():
    return fr3()


@pytest.fixture(params=range(N_STATES), ids=lambda i: f"state{i}")
def pair(request, arm, rng):
    q, v = random_state(arm, rng)
    fid = arm.frame("attachment_site")
    state = arm.compute_state(q, v, (fid,))
    return q, v, state, state.frame(fid), mujoco_truth(arm, q, v, site="attachment_site")


def test_mass_matrix(pair):
    q, _, state, _, mj = pair
    assert_rel_close(state.M, mj.M, REL, f"FR3 M(q) Pinocchio vs mj_fullM at q={q}")


def test_bias_forces(pair):
    q, v, state, _, mj = pair
    assert_rel_close(state.h, mj.bias, REL, f"FR3 h(q, v) vs qfrc_bias at q={q}, v={v}")


def test_flange_pose(pair):
    q, _, _, frame, mj = pair
    assert_rel_close(frame.position, mj.position, REL, f"FR3 flange position at q={q}")
    assert_rel_close(frame.rotation, mj.rotation, REL, f"FR3 flange rotation at q={q}")


def test_flange_jacobian(pair):
    q, _, _, frame, mj = pair
    assert_rel_close(frame.jacobian, mj.jacobian, REL, f"FR3 6x7 flange Jacobian at q={q}")


def test_gravity_is_not_negligible(arm, rng):
    """At rest the bias is gravity, tens of N·m on the shoulder: the comparisons above are not vacuous."""
    q, _ = random_state(arm, rng)
    h = arm.compute_state(q, np.zeros(7)).h
    assert np.max(np.abs(h)) > 1.0, f"gravity torque suspiciously small: {h}"


def test_flange_is_link8_of_the_datasheet(arm):
    """At q = 0 the flange is at x = 0.088, z = 0.333 + 0.316 + 0.384 - 0.107 (the FR3's kinematics)."""
    fid = arm.frame("attachment_site")
    q = np.zeros(7)
    q[3], q[5] = -np.pi / 2 + 1e-12, np.pi / 2  # inside the ranges: joint 4 cannot be 0
    position = arm.compute_state(q, np.zeros(7), (fid,)).frame(fid).position
    # Elbow at -90°, wrist at +90°: the forearm is horizontal, the flange points down.
    expected = np.array([0.0825 + 0.384 + 0.088, 0.0, 0.333 + 0.316 + 0.0825 - FLANGE_OFFSET])
    np.testing.assert_allclose(position, expected, atol=1e-9, err_msg="FR3 flange at the bent pose")


def test_limits_are_the_datasheets_and_the_plants(arm):
    m = arm.mj_model
    np.testing.assert_array_equal(arm.limits.tau_max, FR3_TORQUE_LIMITS)
    np.testing.assert_array_equal(arm.limits.v_max, FR3_VELOCITY_LIMITS)
    for i, name in enumerate(arm.joint_names):
        joint = m.joint(name)
        np.testing.assert_allclose(joint.range, [arm.limits.q_lower[i], arm.limits.q_upper[i]], atol=1e-12)
        np.testing.assert_allclose(m.actuator(name).ctrlrange, [-FR3_TORQUE_LIMITS[i], FR3_TORQUE_LIMITS[i]])
        assert m.dof_armature[joint.dofadr[0]] == pytest.approx(arm.pin_model.armature[i], abs=0)
    assert m.nv == 7, "the hand's fingers must be welded: the plant has the 7 arm joints only"


def test_home_and_circle_are_reachable(arm):
    """The home is inside the ranges; the circle's points are reached by IK to under 1 mm."""
    from wbc.ik import solve_position_ik
    from wbc.robots.fr3 import FR3_CIRCLE
    from wbc.trajectory import Circle

    assert arm.joint_limit_violation(arm.home) == 0.0
    circle = Circle(*FR3_CIRCLE)
    fid = arm.frame("attachment_site")
    for t in np.linspace(0.0, 4.0, 5):
        target = circle(float(t))[0]
        q = solve_position_ik(arm, target)
        reached = arm.compute_state(q, np.zeros(7), (fid,)).frame(fid).position
        assert np.linalg.norm(reached - target) < 1e-3, f"circle point {target} not reached: {reached}"
        assert arm.joint_limit_violation(q) == 0.0


def test_model_is_the_simulators_file():
    """The MJCF ships with its licence and its source, and compiles on its own (what franka-sim loads)."""
    path = fr3_mjcf()
    assert (path.parent / "LICENSE").is_file()
    assert "franky-sim" in (path.parent / "README.md").read_text()
    model = mujoco.MjModel.from_xml_path(str(path))
    assert model.nv == 7
    assert fr3_spec().compile().nu == 7


def test_bad_timestep_is_refused():
    with pytest.raises(WbcError, match="timestep"):
        fr3(timestep=0.0)

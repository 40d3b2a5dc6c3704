"""Every shipped robot passes the Panda's checks, and any URDF loads the same way.

(a) Pinocchio (control) against MuJoCo (plant), built from one URDF text: the
    mass matrix, the bias forces, the end-effector Jacobian and pose on random
    states within the joint ranges, to 1e-12 relative; joint ranges, motor
    ranges and armature equal.
(b) The QP impedance and OSC stacks (wbc.stacks) equal their closed-form laws
    (JTImpedance, ClosedFormOSC) where no limit binds, through the general QP
    path (``compiled=False``), by the KKT shortcut and by the QP solver.
(c) The push scenario with every controller: no torque over its limit, no
    joint past its range, no QP failure; the OSC stack tracks within 1 mm.
(d) Every task, limit, baseline and stack builds and steps on the 6-joint UR5
    with its defaults alone (no Panda 7-vector anywhere).
(e) The defaults a URDF does not state, against their formulas and a second source.
(f) The loader's handling of continuous, mimic and off-path joints, missing
    inertials and limits, meshes (package://, relative, DAE), and its errors.
"""

from __future__ import annotations

import logging
import math
from functools import cache

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from helpers import assert_rel_close, call_cli, mujoco_truth, qp_controller, random_state
from test_closed_form import NOT_BINDING_MARGIN, assert_same_torque, binding_limits, tolerance

from wbc.exceptions import FrameNotFound, NotWithinLimits, TaskDefinitionError, UnknownRobot, UrdfError
from wbc.robots import PANDA_JOINT_DAMPING, ROBOTS, by_name, from_urdf, prepare_urdf
from wbc.robots.arm_defaults import (
    arm_length,
    default_acceleration_limits,
    default_armature,
    default_circle,
    default_home,
    default_joint_damping,
    default_torque_rate,
)
from wbc.robots.meshes import example_robot_data_urdf, resolve_mesh
from wbc.robots.urdf import CONTINUOUS_RANGE
from wbc.trajectory import Fixed

REL = 1e-12
N_STATES = 10
SHIPPED = sorted(ROBOTS)
CONTROLLERS = ("jt", "impedance", "osc", "osc-closed-form")


@cache
def shipped(name):
    """A shipped robot, built once for the module (immutable)."""
    return ROBOTS[name]()


@pytest.fixture(params=SHIPPED)
def arm(request):
    return shipped(request.param)


# --- (a) the two models -------------------------------------------------------


@pytest.mark.parametrize("case", range(N_STATES))
def test_pinocchio_equals_mujoco(arm, rng, case):
    q, v = random_state(arm, rng)
    fid = arm.frame(arm.ee_frame)
    state = arm.compute_state(q, v, (fid,))
    frame = state.frame(fid)
    mj = mujoco_truth(arm, q, v)
    where = f"{arm.name} at q={q}, v={v}"
    assert_rel_close(state.M, mj.M, REL, f"M(q), {where}")
    assert_rel_close(state.h, mj.bias, REL, f"h(q, v) vs qfrc_bias, {where}")
    assert_rel_close(frame.jacobian, mj.jacobian, REL, f"6 x n_v end-effector Jacobian, {where}")
    assert_rel_close(frame.position, mj.position, REL, f"end-effector position, {where}")
    assert_rel_close(frame.rotation, mj.rotation, REL, f"end-effector rotation, {where}")
    assert np.max(np.abs(state.h)) > 1.0, f"{arm.name}: gravity torque suspiciously small: {state.h}"


def test_joint_and_motor_ranges_and_armature_agree(arm):
    m = arm.mj_model
    assert m.nu == arm.nv == len(arm.joint_names)
    for i, name in enumerate(arm.joint_names):
        joint = m.joint(name)
        assert bool(m.jnt_limited[joint.id]), f"{arm.name}: {name} has no range in MuJoCo"
        np.testing.assert_array_equal(joint.range, [arm.limits.q_lower[i], arm.limits.q_upper[i]])
        np.testing.assert_array_equal(m.actuator(name).ctrlrange, [-arm.limits.tau_max[i], arm.limits.tau_max[i]])
        assert m.dof_armature[joint.dofadr[0]] == arm.pin_model.armature[i] > 0.0
        assert m.dof_damping[joint.dofadr[0]] == 0.0
        assert m.dof_frictionloss[joint.dofadr[0]] == 0.0
    for sensor in ("flange_force", "flange_torque"):
        assert m.sensor(sensor).objid[0] == m.site(arm.ee_frame).id
    assert m.camera("front") is not None
    assert m.geom("floor").type[0] == mujoco.mjtGeom.mjGEOM_PLANE


def test_shipped_robots_state_the_issue_numbers():
    np.testing.assert_array_equal(shipped("ur5").limits.tau_max, [150.0, 150.0, 150.0, 28.0, 28.0, 28.0])
    np.testing.assert_array_equal(shipped("xarm7").limits.tau_max, [50.0, 50.0, 30.0, 30.0, 30.0, 20.0, 20.0])
    assert shipped("panda").circle.center.tolist() == [0.4, 0.0, 0.5]  # the lab's
    np.testing.assert_array_equal(shipped("panda").joint_damping, PANDA_JOINT_DAMPING)
    assert shipped("panda").dropped == () == shipped("ur5").dropped
    assert len(shipped("xarm7").dropped) == 7  # the URDF's joint damping and friction, one line per joint
    assert all("dynamics" in line for line in shipped("xarm7").dropped)


@pytest.mark.parametrize("name", SHIPPED)
def test_the_circle_is_reachable_from_the_home(name, rng):
    """Inverse kinematics (mink, on the MuJoCo model) puts the flange on 12 points of the robot's circle."""
    from wbc.ik import solve_position_ik

    robot = shipped(name)
    fid = robot.frame(robot.ee_frame)
    for t in np.linspace(0.0, 4.0, 12, endpoint=False):
        target = robot.circle(t)[0]
        q = solve_position_ik(robot, target, q_init=robot.home)
        assert robot.joint_limit_violation(q) == 0.0
        reached = robot.compute_state(q, np.zeros(robot.nv), (fid,)).frame(fid).position
        assert np.linalg.norm(reached - target) < 1e-4, f"{name}: {target} not reached ({reached})"


# --- (b) the stacks are their closed forms --------------------------------------------------------


def calm_case(robot, rng):
    """A state near the home, slow, with a target 1 cm away: no limit binds (asserted)."""
    lim = robot.limits
    q = np.clip(robot.home + rng.uniform(-0.15, 0.15, robot.nv), lim.q_lower, lim.q_upper)
    v = rng.uniform(-0.1, 0.1, robot.nv)
    fid = robot.frame(robot.ee_frame)
    flange = robot.compute_state(q, v, (fid,)).frame(fid).position
    return q, v, Fixed(flange + rng.uniform(-0.01, 0.01, 3)), float(rng.uniform(0.0, 5.0))


@pytest.mark.parametrize("path", ["kkt", "solver"])
@pytest.mark.parametrize("stack", ["impedance", "osc"])
@pytest.mark.parametrize("case", range(3))
def test_stacks_are_their_closed_forms(arm, rng, stack, path, case):
    from wbc.baselines import ClosedFormOSC, JTImpedance
    from wbc.stacks import POSTURE_STIFFNESS, impedance_controller, osc_controller

    q, v, reference, t = calm_case(arm, rng)
    kp = float(rng.uniform(500.0, 2000.0))
    if stack == "impedance":
        qp = impedance_controller(arm, reference, kp, compiled=False)
        closed = JTImpedance(arm, reference, stiffness=kp, posture_stiffness=POSTURE_STIFFNESS)
    else:
        qp = osc_controller(arm, reference, kp, compiled=False)
        closed = ClosedFormOSC(arm, reference, stiffness=kp, posture_stiffness=POSTURE_STIFFNESS)
    qp.qp.closed_form_first = path == "kkt"
    touched = binding_limits(arm, qp.limits, q, v, closed(q, v, t), qp.dt, NOT_BINDING_MARGIN)
    assert not touched, f"{arm.name}: the calm case binds {touched}"
    assert_same_torque(
        qp, closed, q, v, t, tolerance(path if path == "kkt" else qp.solver), f"{arm.name} {stack} stack ({path})",
        "closed_form" if path == "kkt" else "solver",
    )
    # The general QP path ran, not the compiled kernel: a problem was built and solved.
    assert qp.compiled_step is None
    assert len(qp.qp.last_problems) >= 1
    assert qp.qp.info.closed_form is (path == "kkt")
    if path == "solver":
        assert sum(qp.qp.info.iterations) > 0, f"the solver did not iterate: {qp.qp.info}"


# --- (c) the push scenario --------------------------------------------------------------------------


@cache
def push_metrics(name, controller):
    from wbc import stacks
    from wbc.apps.scenario import Scenario, run

    robot = shipped(name)
    ctrl = stacks.controller(controller, robot, robot.circle, stiffness=1500.0)
    return run(robot, ctrl, Scenario(reference=robot.circle)).metrics()


@pytest.mark.parametrize("controller", CONTROLLERS)
@pytest.mark.parametrize("name", ["ur5", "xarm7"])
def test_push_scenario_runs_every_controller(name, controller):
    m = push_metrics(name, controller)
    robot = shipped(name)
    assert m["tau_limit_nm"] == robot.limits.tau_max.tolist()
    assert m["tau_over_limit_steps"] == 0
    assert all(a <= b for a, b in zip(m["max_abs_tau_nm"], m["tau_limit_nm"], strict=True))
    assert m["joint_limit_violation_rad"] == 0.0
    assert m["qp_failures"] == 0
    assert m["fallbacks"] == {"relaxed": 0, "jt": 0, "brake": 0}
    assert m["steps"] == 8000
    # The push moved the flange about the spring's F/Kp = 20 mm, and it came back.
    assert 0.01 < m["peak_disp_m"] < 0.04
    assert m["final_err_m"] < 0.01
    if controller in ("osc", "osc-closed-form"):
        assert m["mean_err_m"] < 1e-3, f"{name} {controller}: mean tracking error {m['mean_err_m']:.2e} m"


def test_the_live_viewer_session_runs_the_xarm7():
    """What ``wbc push --robot xarm7 --viewer`` steps (without the window): every controller, pushed."""
    from wbc.apps import viewer
    from wbc.apps.scenario import Push

    robot = shipped("xarm7")
    session = viewer.LiveSession(robot, "osc", 1500.0, robot.circle, Push(start=0.1, duration=0.1))
    for _ in CONTROLLERS:
        session.advance(150)
        assert np.all(np.isfinite(session.sim.data.qpos))
        session.key(viewer.KEY_PAGE_UP)
        session.apply_keys()
    fid = robot.frame(robot.ee_frame)
    x = robot.compute_state(session.sim.data.qpos[: robot.nq], np.zeros(robot.nv), (fid,)).frame(fid).position
    assert np.linalg.norm(x - robot.circle(session.time)[0]) < 0.05


def test_the_jt_law_is_not_the_osc_law_on_the_ur5():
    """The J^T law lags the circle (no feed-forward): the runs above measure different laws."""
    assert push_metrics("ur5", "jt")["mean_err_m"] > 10.0 * push_metrics("ur5", "osc")["mean_err_m"]


# --- (d) defaults only on a 6-joint arm --------------------------------------------------------------


def test_every_task_limit_baseline_and_stack_builds_on_the_ur5_with_defaults():
    from wbc.baselines import ClosedFormHybrid, ClosedFormOSC, JTImpedance
    from wbc.baselines.mink_ik import MinkIKPD
    from wbc.limits import JointPositionLimit, JointVelocityLimit, TorqueLimit, default_limits
    from wbc.stacks import hybrid_controller, impedance_controller, osc_controller
    from wbc.tasks import HybridForceTask, ImpedanceTask, JointDampingTask, OSCTask, PostureTask

    robot = shipped("ur5")
    circle = robot.circle
    nv = robot.nv
    assert nv == 6
    tasks = [
        ImpedanceTask(robot, reference=circle), OSCTask(robot, reference=circle), JointDampingTask(robot),
        PostureTask(robot), HybridForceTask(robot, reference=circle),
    ]
    tasks[-1].set_measured_wrench(np.zeros(6))
    limits = [TorqueLimit(robot), JointPositionLimit(robot), JointVelocityLimit(robot), *default_limits(robot)]
    fid = robot.frame(robot.ee_frame)
    state = robot.compute_state(robot.home, np.zeros(nv), (fid,), mass_matrix_inverse=True)
    for task in tasks:
        residual = task.compute_residual(state, 0.0)
        assert residual.A.shape[1] == nv, type(task).__name__
    for limit in limits:
        limit.compute_qp_inequalities(state, robot.dt)
    controllers = [
        JTImpedance(robot, circle), ClosedFormOSC(robot, circle), ClosedFormHybrid(robot, circle),
        MinkIKPD(robot, circle), impedance_controller(robot, circle), osc_controller(robot, circle),
        hybrid_controller(robot, circle), qp_controller(robot, [OSCTask(robot, reference=circle), PostureTask(robot)]),
    ]
    for controller in controllers:
        controller.reset()
        tau = controller(robot.home, np.zeros(nv), 0.0)
        assert tau.shape == (nv,), controller.name
        assert np.all(np.isfinite(tau)), controller.name
        assert np.all(np.abs(tau) <= robot.limits.tau_max + 1e-9), controller.name


# --- (e) the computed defaults ------------------------------------------------------------------------


def test_defaults_give_the_pandas_figures_at_the_pandas_limits():
    tau = shipped("panda").limits.tau_max
    np.testing.assert_allclose(default_joint_damping(tau), PANDA_JOINT_DAMPING, rtol=1e-12)
    np.testing.assert_allclose(default_armature(tau), [0.1] * 4 + [0.1 * 12 / 87] * 3, rtol=1e-12)
    assert default_torque_rate(tau) == pytest.approx(1000.0, rel=1e-12)
    # Half the torque: (1/2)^p of the damping, p = ln(2/5) / ln(12/87).
    p = math.log(0.4) / math.log(12.0 / 87.0)
    assert default_joint_damping(np.array([43.5]))[0] == pytest.approx(5.0 * 0.5**p, rel=1e-12)
    assert default_joint_damping(np.array([43.5]))[0] / 5.0 == pytest.approx(0.73, abs=0.005)  # the docstring's


def test_the_acceleration_rule_on_the_panda_is_the_datasheets_order():
    """The figures default_acceleration_limits' docstring quotes, within 3x of Franka's datasheet."""
    from wbc.robots import PANDA_ACCELERATION_LIMITS

    robot = shipped("panda")
    rule = default_acceleration_limits(robot.pin_model, robot.limits)
    np.testing.assert_allclose(rule, [11.6, 4.2, 17.9, 28.2, 29.3, 29.4, 56.1], atol=0.05)
    ratio = rule / PANDA_ACCELERATION_LIMITS
    assert np.all(ratio > 1 / 3)
    assert np.all(ratio < 3)


def pendulum_urdf(tmp_path, *, joint="revolute", limit='effort="20" velocity="3" lower="-3.1" upper="3.1"',
                  inertial=True, extra="", mesh=None):
    """A turntable (``turn``, about z) carrying a pendulum (``swing``, about y): a 2 kg bob 0.5 m out.

    ``joint``, ``limit``, ``inertial`` and ``mesh`` change the swing joint and the bob's link.
    """
    inertial_xml = (
        '<inertial><origin xyz="0.5 0 0"/><mass value="2.0"/>'
        '<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>'
        if inertial else ""
    )
    collision = f'<collision><geometry><mesh filename="{mesh}"/></geometry></collision>' if mesh else ""
    small = '<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/>'
    text = f"""<robot name="pendulum">
  <link name="base"><inertial><mass value="1"/>{small}</inertial></link>
  <joint name="turn" type="revolute"><parent link="base"/><child link="yoke"/><origin xyz="0 0 0.5"/>
    <axis xyz="0 0 1"/><limit effort="20" velocity="3" lower="-3.1" upper="3.1"/></joint>
  <link name="yoke"><inertial><mass value="0.5"/>{small}</inertial></link>
  <joint name="swing" type="{joint}"><parent link="yoke"/><child link="bob"/><origin xyz="0 0 0.5"/>
    <axis xyz="0 1 0"/><limit {limit}/></joint>
  <link name="bob">{inertial_xml}{collision}</link>
  <joint name="tip_joint" type="fixed"><parent link="bob"/><child link="tip"/><origin xyz="0.5 0 0"/></joint>
  <link name="tip"/>
  {extra}
</robot>"""
    path = tmp_path / "pendulum.urdf"
    path.write_text(text)
    return path


def pendulum_dynamics(q, armature):
    """The pendulum's M and gravity torque by hand [kg·m², N·m].

    The bob is 0.5 m out along the swing's x at angle q_2 below the horizontal (a
    rotation about +y lowers +x): yaw inertia m (l cos q_2)^2 plus the isotropic
    0.001 kg·m² of the yoke and the bob, pitch inertia m l^2 + 0.001, no coupling
    (the two axes stay orthogonal, the inertias are isotropic); gravity loads the
    swing only, -m g l cos q_2 to hold it.
    """
    m, length, g = 2.0, 0.5, 9.81
    M = np.diag([m * (length * math.cos(q[1])) ** 2 + 0.002, m * length**2 + 0.001]) + np.diag(armature)
    return M, np.array([0.0, -m * g * length * math.cos(q[1])])


def test_acceleration_limit_of_a_pendulum_is_the_analytic_one(tmp_path):
    r"""a_i = (tau_i - max |g_i|) / (2 max M_ii): max M_11 at q_2 = 0, max |g_2| = m g l at the horizontal."""
    robot = from_urdf(pendulum_urdf(tmp_path), "tip", home=[0.0, 0.5])
    armature = robot.pin_model.armature
    np.testing.assert_allclose(armature, [0.1 * 20.0 / 87.0] * 2, rtol=1e-12)
    M, _ = pendulum_dynamics([0.0, 0.0], armature)
    gravity = 2.0 * 9.81 * 0.5
    expected = 0.5 * np.array([20.0 / M[0, 0], (20.0 - gravity) / M[1, 1]])
    # 256 samples of [-3.1, 3.1]^2 come within a few 1e-3 rad of q_2 = 0, where M_11 and |g_2| peak.
    np.testing.assert_allclose(robot.acceleration_limits, expected, rtol=1e-3)
    np.testing.assert_array_equal(default_acceleration_limits(robot.pin_model, robot.limits), robot.acceleration_limits)


def test_default_home_is_well_conditioned_inside_the_ranges_and_off_the_floor():
    """The UR5's range middles are its stretched, singular zero; the computed home is not."""
    robot = shipped("ur5")
    model, lim = robot.pin_model, robot.limits
    home = default_home(model, robot.ee_frame, lim)
    np.testing.assert_array_equal(home, default_home(model, robot.ee_frame, lim))  # deterministic
    span = lim.q_upper - lim.q_lower
    assert np.all(home >= lim.q_lower + 0.05 * span - 1e-12)
    assert np.all(home <= lim.q_upper - 0.05 * span + 1e-12)
    data = model.createData()
    fid = model.getFrameId(robot.ee_frame, pin.FrameType.BODY)

    def smallest_singular_value(q):
        J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
        return np.linalg.svd(J, compute_uv=False)[-1]

    assert smallest_singular_value(0.5 * (lim.q_lower + lim.q_upper)) < 1e-9
    assert smallest_singular_value(home) > 0.05
    pin.framesForwardKinematics(model, data, home)
    heights = [data.oMi[j].translation[2] for j in range(3, model.njoints)] + [data.oMf[fid].translation[2]]
    assert min(heights) >= 0.1 * arm_length(model, robot.ee_frame) - 1e-3


def test_default_circle_passes_through_the_home_flange():
    robot = shipped("xarm7")
    circle = default_circle(robot.pin_model, robot.ee_frame, robot.home)
    fid = robot.frame(robot.ee_frame)
    p = robot.compute_state(robot.home, np.zeros(robot.nv), (fid,)).frame(fid).position
    assert circle.radius == pytest.approx(min(0.10, 0.3 * np.hypot(p[0], p[1])))
    assert circle.center[2] == pytest.approx(p[2])
    assert np.hypot(*(p[:2] - circle.center[:2])) == pytest.approx(circle.radius)
    assert np.hypot(*circle.center[:2]) == pytest.approx(np.hypot(*p[:2]) - circle.radius)


# --- (f) the loader -----------------------------------------------------------------------------------


def test_a_pendulum_loads_and_both_models_agree_with_the_hand_computation(tmp_path, rng):
    robot = from_urdf(pendulum_urdf(tmp_path), "tip", home=[0.0, 0.3])
    assert robot.joint_names == ("turn", "swing")
    assert robot.nq == robot.nv == 2
    assert robot.push_body == "tip"
    for _ in range(5):
        q, _ = random_state(robot, rng)
        v = np.zeros(2)
        state = robot.compute_state(q, v, (robot.frame("tip"),))
        mj = mujoco_truth(robot, q, v)
        M, g = pendulum_dynamics(q, robot.pin_model.armature)
        assert_rel_close(state.M, mj.M, REL, "pendulum M, Pinocchio vs MuJoCo")
        assert_rel_close(state.h, mj.bias, REL, "pendulum g, Pinocchio vs MuJoCo")
        assert_rel_close(state.M, M, REL, "pendulum M, Pinocchio vs by hand")
        assert_rel_close(state.h, g, REL, "pendulum g, Pinocchio vs by hand")


def test_a_continuous_joint_gets_a_range(tmp_path, caplog):
    with caplog.at_level(logging.WARNING, logger="wbc.robots.urdf"):
        robot = from_urdf(pendulum_urdf(tmp_path, joint="continuous", limit='effort="20" velocity="3"'), "tip")
    assert robot.nq == robot.nv == 2  # one angle a joint, not Pinocchio's (cos, sin)
    assert (robot.limits.q_lower[1], robot.limits.q_upper[1]) == CONTINUOUS_RANGE
    assert "continuous joint 'swing'" in caplog.text
    _, _, report = prepare_urdf(pendulum_urdf(tmp_path, joint="continuous", limit='effort="20" velocity="3"'), "tip")
    assert report.continuous_joints == {"swing": CONTINUOUS_RANGE}


def test_kinova_continuous_joints_keep_their_stated_range_and_its_dae_meshes_are_listed(caplog):
    path = example_robot_data_urdf("kinova_description/robots/kinova.urdf")
    _, joints, report = prepare_urdf(path, "j2s6s200_end_effector")
    assert len(joints) == 6
    assert set(report.continuous_joints) == {"j2s6s200_joint_1", "j2s6s200_joint_4", "j2s6s200_joint_6"}
    assert all(r == (-6.28318530718, 6.28318530718) for r in report.continuous_joints.values())
    with caplog.at_level(logging.WARNING, logger="wbc.robots.urdf"):
        robot = from_urdf(path, "j2s6s200_end_effector")
    assert robot.mj_model.nmesh == 0
    assert sum("collision mesh" in line and ".dae" in line for line in robot.dropped) == 11
    assert "left out of the plant" in caplog.text
    assert "base.dae" in caplog.text


def test_an_off_path_joint_is_fixed_with_its_mass_kept():
    """The Z1's gripper joint is off the path to ``gripperStator``: fixed, its link's mass welded on."""
    path = example_robot_data_urdf("z1_description/urdf/z1.urdf")
    _, joints, report = prepare_urdf(path, "gripperStator")
    assert "jointGripper" not in joints
    assert report.fixed_joints == {"jointGripper": 0.0}
    robot = from_urdf(path, "gripperStator", fixed_joints={"jointGripper": -0.5})
    mass = sum(robot.pin_model.inertias[i].mass for i in range(robot.pin_model.njoints))
    import xml.etree.ElementTree as ET

    urdf_mass = sum(float(m.get("value")) for m in ET.parse(path).getroot().iter("mass"))
    assert mass == pytest.approx(urdf_mass, rel=1e-12)
    assert float(np.sum(robot.mj_model.body_mass)) == pytest.approx(urdf_mass, rel=1e-12)
    with pytest.raises(UrdfError, match="joint1") as error:
        from_urdf(path, "gripperStator", fixed_joints={"joint1": 0.0})
    assert error.value.joint == "joint1"


def test_a_mimic_joint_on_the_path_is_refused(tmp_path):
    extra = ('<joint name="other" type="revolute"><parent link="yoke"/><child link="arm2"/>'
             '<axis xyz="0 0 1"/><limit effort="1" velocity="1" lower="-1" upper="1"/></joint>'
             '<link name="arm2"><inertial><mass value="0.1"/>'
             '<inertia ixx="1e-4" ixy="0" ixz="0" iyy="1e-4" iyz="0" izz="1e-4"/></inertial></link>')
    path = pendulum_urdf(tmp_path, extra=extra)
    text = path.read_text().replace('<axis xyz="0 1 0"/>', '<axis xyz="0 1 0"/><mimic joint="other"/>')
    path.write_text(text)
    with pytest.raises(UrdfError, match="joint 'swing' mimics joint 'other'") as error:
        from_urdf(path, "tip")
    assert error.value.joint == "swing"
    # The same mimic joint off the path (the end effector on the other branch) is fixed, not refused.
    _, joints, report = prepare_urdf(path, "arm2")
    assert joints == ("turn", "other")
    assert report.fixed_joints == {"swing": 0.0}


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"inertial": False}, "joint 'swing' moves link 'bob', which has no <inertial> mass"),
        ({"joint": "floating"}, "joint 'swing' is floating"),
        ({"limit": 'velocity="3" lower="-1" upper="1"'}, "joint 'swing' has no positive effort limit"),
        ({"limit": 'effort="0" velocity="3" lower="-1" upper="1"'}, "joint 'swing' has no positive effort limit"),
        ({"limit": 'effort="3" lower="-1" upper="1"'}, "joint 'swing' has no positive velocity limit"),
        ({"limit": 'effort="3" velocity="3"'}, "joint 'swing' is revolute without a range"),
    ],
)
def test_refused_joints_are_named(tmp_path, change, match):
    with pytest.raises(UrdfError, match=match) as error:
        from_urdf(pendulum_urdf(tmp_path, **change), "tip")
    assert error.value.joint == "swing"
    assert isinstance(error.value, ValueError)


def write_stl(path):
    """A binary STL tetrahedron, 10 cm edges (MuJoCo reads binary STL only)."""
    import struct

    p = [(0, 0, 0), (0.1, 0, 0), (0, 0.1, 0), (0, 0, 0.1)]
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    data = b"\0" * 80 + struct.pack("<I", len(faces))
    for face in faces:
        data += struct.pack("<3f", 0.0, 0.0, 0.0) + b"".join(struct.pack("<3f", *p[i]) for i in face) + b"\0\0"
    path.write_bytes(data)


def test_meshes_resolve_through_relative_and_package_paths(tmp_path):
    (tmp_path / "mypkg" / "meshes").mkdir(parents=True)
    write_stl(tmp_path / "mypkg" / "meshes" / "bob.stl")
    relative = from_urdf(pendulum_urdf(tmp_path, mesh="mypkg/meshes/bob.stl"), "tip", home=[0.0, 0.0])
    assert relative.mj_model.nmesh == 1
    assert relative.dropped == ()
    package = from_urdf(pendulum_urdf(tmp_path, mesh="package://mypkg/meshes/bob.stl"), "tip", home=[0.0, 0.0])
    assert package.mj_model.nmesh == 1
    assert resolve_mesh("package://mypkg/meshes/bob.stl", tmp_path / "x.urdf", []) is None
    assert resolve_mesh("package://mypkg/meshes/bob.stl", tmp_path / "x.urdf", [tmp_path]) == (
        tmp_path / "mypkg" / "meshes" / "bob.stl").resolve()
    # example-robot-data's own package:// paths: the UR5's seven collision STLs.
    assert shipped("ur5").mj_model.nmesh == 7
    with pytest.raises(UrdfError, match=r"link 'bob': mesh 'package://nowhere/bob\.stl' not found"):
        from_urdf(pendulum_urdf(tmp_path, mesh="package://nowhere/bob.stl"), "tip")


def test_a_dae_mesh_is_dropped_and_said(tmp_path, caplog):
    (tmp_path / "bob.dae").write_text("<COLLADA/>")
    with caplog.at_level(logging.WARNING, logger="wbc.robots.urdf"):
        robot = from_urdf(pendulum_urdf(tmp_path, mesh="bob.dae"), "tip", home=[0.0, 0.0])
    assert robot.dropped == ("link bob: collision mesh bob.dae (MuJoCo reads STL and OBJ)",)
    assert robot.mj_model.nmesh == 0
    assert "bob.dae" in caplog.text


def test_loader_errors_name_what_is_wrong(tmp_path):
    path = pendulum_urdf(tmp_path)
    with pytest.raises(FrameNotFound, match=r"'hand' not found.*available frames: base, yoke, bob, tip"):
        from_urdf(path, "hand")
    (tmp_path / "bad.urdf").write_text("<robot><link name='a'></robot>")
    with pytest.raises(UrdfError, match="cannot read the URDF"):
        from_urdf(tmp_path / "bad.urdf", "a")
    (tmp_path / "sdf.urdf").write_text("<sdf/>")
    with pytest.raises(UrdfError, match="not a URDF"):
        from_urdf(tmp_path / "sdf.urdf", "a")
    with pytest.raises(UrdfError, match=r"0 movable joint\(s\) between the root link and 'base' \(none\)"):
        from_urdf(path, "base")
    with pytest.raises(UrdfError, match=r"1 movable joint\(s\) between the root link and 'yoke' \(turn\)"):
        from_urdf(path, "yoke")
    with pytest.raises(TaskDefinitionError, match="home must have shape"):
        from_urdf(path, "tip", home=[0.0, 0.0, 0.0])
    with pytest.raises(TaskDefinitionError, match="dt"):
        from_urdf(path, "tip", dt=0.0)
    with pytest.raises(NotWithinLimits, match=r"joint 'swing' value 3\.5 is outside its limits"):
        from_urdf(path, "tip", home=[0.0, 3.5])
    for name in ("armature", "joint_damping"):
        with pytest.raises(TaskDefinitionError, match=f"{name} must be"):
            from_urdf(path, "tip", home=[0.0, 0.0], **{name: -1.0})
    for name in ("acceleration_limits", "torque_rate"):
        with pytest.raises(TaskDefinitionError, match=f"{name} must be"):
            from_urdf(path, "tip", home=[0.0, 0.0], **{name: 0.0})
    given = from_urdf(path, "tip", home=[0.0, 0.0], armature=0.01, joint_damping=[1.0, 2.0],
                      acceleration_limits=7.0, torque_rate=[100.0, 200.0], dt=0.002)
    np.testing.assert_array_equal(given.pin_model.armature, [0.01, 0.01])
    np.testing.assert_array_equal(given.mj_model.dof_armature, [0.01, 0.01])
    np.testing.assert_array_equal(given.joint_damping, [1.0, 2.0])
    np.testing.assert_array_equal(given.acceleration_limits, [7.0, 7.0])
    np.testing.assert_array_equal(given.torque_rate_limit, [100.0, 200.0])
    assert given.dt == given.mj_model.opt.timestep == 0.002


def test_by_name(tmp_path):
    assert by_name("ur5").name == "ur5"
    assert by_name("xarm7").nv == 7
    assert by_name("panda").nv == 7
    with pytest.raises(UnknownRobot, match="unknown robot 'kuka'; available: panda, ur5, xarm7, or the path"):
        by_name("kuka")
    with pytest.raises(UrdfError, match="no URDF file"):
        by_name(str(tmp_path / "none.urdf"))
    path = pendulum_urdf(tmp_path)
    with pytest.raises(UrdfError, match="give the end-effector link; its links: base, yoke, bob, tip"):
        by_name(str(path))
    assert by_name(str(path), "tip").joint_names == ("turn", "swing")
    with pytest.raises(TaskDefinitionError, match="controlled at 'tool0'"):
        by_name("ur5", "wrist_3_link")
    assert by_name("ur5", "tool0").ee_frame == "tool0"


# --- the command line ----------------------------------------------------------------------------------


def test_cli_push_on_a_urdf(tmp_path, capsys):
    import json

    code, out, _ = call_cli(["push", "--robot", str(pendulum_urdf(tmp_path)), "--ee-frame", "tip",
                             "--duration", "0.2", "--json"], capsys)
    assert code == 0
    assert json.loads(out)["tau_limit_nm"] == [20.0, 20.0]


@pytest.mark.parametrize("command", ["push", "soak", "sweep", "bench"])
def test_cli_refuses_an_unknown_robot_or_frame(tmp_path, capsys, command):
    code, out, err = call_cli([command, "--robot", "kuka"], capsys)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1
    assert "unknown robot 'kuka'; available: panda, ur5, xarm7" in err
    code, _, err = call_cli([command, "--robot", str(pendulum_urdf(tmp_path)), "--ee-frame", "hand"], capsys)
    assert code == 2
    assert err.count("\n") == 1
    assert "'hand' not found" in err
    assert "base, yoke, bob, tip" in err


@pytest.mark.parametrize("command", ["push", "sweep", "bench"])
def test_an_arm_command_refuses_a_legged_robot_in_one_line(capsys, command):
    """wbc.robots.by_name knows the Go2 and the G1 now; the arm's commands refuse them up front, naming where they run.

    (``wbc soak`` drives both kinds: ``--robot go2|g1`` is the legged soak, tests/test_legged_soak.py.)
    """
    code, out, err = call_cli([command, "--robot", "go2"], capsys)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1, err
    assert "--robot go2 is a legged robot; this command drives an arm (panda, ur5, xarm7 or a URDF file)" in err

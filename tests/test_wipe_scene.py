"""The wiping scene: both models carry the tool, the sensor reads the contact, the contact is as documented.

(a) Pinocchio and MuJoCo agree on the scene with the tool (mass matrix, bias, tool-tip pose and
    Jacobian) on random states to 1e-8 relative, as tests/test_models_agree.py checks the bare
    Panda; the tool's 0.105 kg is in both, and the payload the sensor carries (hand, fingers,
    tool) has MuJoCo's subtree mass and centre of mass.
(b) The flange sensor, with the payload removed (WipeScene.contact_wrench), reads zero when
    nothing touches and agrees with the sum of MuJoCo's pad-table contact forces
    (mj_contactForce, rotated to the world) while the tool touches down, presses and slides:
    within 1 % of the contact force (measured: ~1e-5). Without removing the payload's
    inertial wrench (gravity only) the error is the payload's m a, reported as such.
(c) The contact is what the module docstring says: pad stiffness, friction ratio, friction
    against the slip, only the pad touching; bad scene parameters are refused.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from helpers import assert_rel_close, mujoco_truth, qp_controller, random_state

from wbc import TaskDefinitionError
from wbc.ik import solve_position_ik
from wbc.limits import default_limits
from wbc.apps.wipe_scene import TOOL_TIP, wipe_scene
from wbc.robots import panda
from wbc.apps.wipe_scene import PAD_GEOM, TABLE_GEOM, ContactParameters, WipeTool
from wbc.apps.sim import MujocoSim
from wbc.tasks import HybridForceTask, PostureTask

REL = 1e-8
N_STATES = 10
PRESS_N = 15.0  # force of the press-and-slide run [N]


@pytest.fixture(scope="module")
def scene():
    return wipe_scene()


@pytest.fixture(params=range(N_STATES), ids=lambda i: f"state{i}")
def pair(request, scene, rng):
    robot = scene.robot
    q, v = random_state(robot, rng)
    fid = robot.frame(TOOL_TIP)
    state = robot.compute_state(q, v, (fid,))
    return state, state.frame(fid), mujoco_truth(robot, q, v, site=TOOL_TIP)


def test_models_agree_with_the_tool(pair):
    state, frame, mj = pair
    assert_rel_close(state.M, mj.M, REL, "M(q) with the tool")
    assert_rel_close(state.h, mj.bias, REL, "h(q, v) with the tool")
    assert_rel_close(frame.position, mj.position, REL, "tool-tip position")
    assert_rel_close(frame.rotation, mj.rotation, REL, "tool-tip rotation")
    assert_rel_close(frame.jacobian, mj.jacobian, REL, "tool-tip Jacobian")


def test_the_tool_is_in_both_models(scene, rng):
    robot, tool = scene.robot, scene.tool
    bare = panda()
    import pinocchio as pin

    extra = sum(robot.pin_model.inertias[i].mass for i in range(robot.pin_model.njoints))
    extra -= sum(bare.pin_model.inertias[i].mass for i in range(bare.pin_model.njoints))
    assert extra == pytest.approx(tool.mass, abs=1e-12)
    assert tool.mass == pytest.approx(0.105)
    m = robot.mj_model
    body = m.body("wipe_tool")
    assert m.body_mass[body.id] == pytest.approx(tool.mass, abs=1e-12)
    # The difference from the bare arm is not negligible: the tool changes M by more than 1e-3.
    q, v = random_state(robot, rng)
    assert np.max(np.abs(robot.compute_state(q, v).M - bare.compute_state(q, v).M)) > 1e-3
    # The payload the sensor carries is MuJoCo's subtree of the flange.
    link8 = m.body("panda_link8").id
    assert scene.payload.mass == pytest.approx(m.body_subtreemass[link8], abs=1e-12)
    d = mujoco.MjData(m)
    d.qpos[:] = q
    mujoco.mj_forward(m, d)
    site = m.site("attachment_site").id
    com = d.site_xpos[site] + d.site_xmat[site].reshape(3, 3) @ scene.payload.lever
    np.testing.assert_allclose(com, d.subtree_com[link8], rtol=0, atol=1e-12)
    assert isinstance(scene.payload, pin.Inertia)
    np.testing.assert_allclose(scene.tip_in_sensor.translation, [0, 0, tool.tip], atol=1e-15)


def test_sensor_reads_zero_contact_at_rest(scene):
    robot = scene.robot
    sim = MujocoSim(robot)
    for _ in range(20):  # gravity compensation: the arm stays at rest
        q, v = sim.observe()
        sim.step(robot.compute_state(q, v).h)
    raw = sim.flange_wrench()
    weight = scene.payload.mass * 9.81
    assert np.linalg.norm(raw[:3]) == pytest.approx(weight, rel=1e-6), "raw: the payload's weight"
    wrench = scene.contact_wrench(raw, q, v)
    np.testing.assert_allclose(wrench, 0.0, atol=1e-9)


def press_and_slide(scene, duration=1.2, press=PRESS_N, speed=0.1):
    """Touch down 0.5 mm below the start (a small impact), press, then slide along +y.

    The hybrid task runs with its own force target from the first step; the in-plane reference
    stays put for 0.4 s, then moves at ``speed``. Returns per-step arrays.
    """
    robot = scene.robot
    start = scene.circle_center + [0.1, 0.0, 0.0005]
    q0 = solve_position_ik(robot, start)
    task = HybridForceTask.on_surface(robot)
    posture = PostureTask(robot, target=q0)
    controller = qp_controller(robot, [(task, 0), (posture, 1)], default_limits(robot))
    sim = MujocoSim(robot, q0)
    tip = robot.mj_model.site(TOOL_TIP).id
    dt = sim.timestep
    rows = {"truth": [], "estimate": [], "gravity_only": [], "contacts": [], "others": [], "tip": [], "v": []}
    prev = None
    measured = np.zeros(6)
    for k in range(int(duration / dt)):
        t = k * dt
        q, v = sim.observe()
        if prev is not None:
            q_p, v_p, reading = prev
            measured = scene.contact_wrench(reading, q_p, v_p, (v - v_p) / dt)
            rows["estimate"].append(measured)
            rows["gravity_only"].append(scene.contact_wrench(reading, q_p, np.zeros(7)))
        y = start[1] + speed * max(0.0, t - 0.4)
        task.set_target([start[0], y, start[2]], [0.0, speed if t > 0.4 else 0.0, 0.0])
        task.set_force_target(press)
        task.set_measured_wrench(measured)
        sim.step(controller(q, v, t))
        contact, n = sim.contact_wrench(PAD_GEOM, sim.data.site_xpos[tip])
        geoms = sim.data.contact.geom
        rows["truth"].append(-contact)
        rows["contacts"].append(n)
        rows["others"].append(int(np.sum(~np.isin(geoms, [robot.mj_model.geom(PAD_GEOM).id,
                                                           robot.mj_model.geom(TABLE_GEOM).id]).all(axis=1))))
        rows["tip"].append(sim.data.site_xpos[tip].copy())
        rows["v"].append(sim.ee_velocity())
        prev = (q, v, sim.flange_wrench())
    assert controller.qp_failures == 0
    out = {k: np.array(val) for k, val in rows.items()}
    out["truth"] = out["truth"][:-1]  # the last reading has no estimate yet
    for key in ("contacts", "others", "tip", "v"):
        out[key] = out[key][:-1]
    return out


@pytest.fixture(scope="module")
def pressed(scene):
    return press_and_slide(scene)


def test_sensor_agrees_with_the_contact_forces(pressed):
    truth, estimate = pressed["truth"], pressed["estimate"]
    touching = np.linalg.norm(truth[:, :3], axis=1) > 1.0
    assert touching.sum() > 900, "the pad should touch for most of the 1.2 s"
    err = np.linalg.norm(estimate[touching, :3] - truth[touching, :3], axis=1)
    size = np.linalg.norm(truth[touching, :3], axis=1)
    assert np.max(err / size) < 0.01, f"sensor vs mj_contactForce: worst {np.max(err / size):.2e} relative"
    torque_err = np.max(np.abs(estimate[touching, 3:] - truth[touching, 3:]))
    assert torque_err < 0.01, f"torque about the tip differs by {torque_err:.3g} N·m"
    # Not vacuous: gravity-only compensation leaves the payload's inertial force m a (a touch-down
    # decelerates the arm hard), and the raw reading is off by the payload's 8.5 N weight.
    coarse = np.linalg.norm(pressed["gravity_only"][touching, :3] - truth[touching, :3], axis=1)
    assert np.max(coarse) > 10 * np.max(err)


def test_press_force_is_held(pressed):
    fn = -pressed["truth"][:, 2]
    settled = slice(300, 400)  # pressing at rest, 0.3 s to 0.4 s
    assert np.mean(fn[settled]) == pytest.approx(PRESS_N, rel=0.01)
    assert np.all(pressed["contacts"][200:] == 1), "one pad-table contact from touch-down on"
    assert np.all(pressed["others"] == 0), "nothing but the pad may touch anything"


def test_pad_stiffness_and_friction_are_as_documented(scene, pressed):
    tip, truth = pressed["tip"], pressed["truth"]
    fn = -truth[:, 2]
    settled = slice(300, 400)
    penetration = scene.table_height - np.mean(tip[settled, 2])
    stiffness = np.mean(fn[settled]) / penetration
    assert 3e4 < stiffness < 1.2e5, f"pad stiffness {stiffness:.3g} N/m (documented: ~61 kN/m)"
    sliding = slice(900, None)  # 0.5 s after the slide started
    ft = truth[sliding, :2]
    ratio = np.linalg.norm(ft, axis=1) / fn[sliding]
    np.testing.assert_allclose(ratio, scene.contact.friction, rtol=0.01, err_msg="|f_t| / f_n while sliding")
    v = pressed["v"][sliding, :2]
    cos = np.sum(ft * v, axis=1) / np.linalg.norm(ft, axis=1) / np.linalg.norm(v, axis=1)
    angle = np.degrees(np.arccos(np.clip(cos, -1.0, 1.0)))
    assert np.max(angle) < 5.0, f"friction on the table should follow the slip; worst {np.max(angle):.2f} deg"


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"friction": -0.1}, "friction"),
        ({"solref": (0.0, 1.0)}, "solref"),
        ({"solimp": (0.9, 0.5, 0.001, 0.5, 2.0)}, "solimp"),
        ({"condim": 2}, "condim"),
        ({"solreffriction": (float("nan"), 1.0)}, "solreffriction"),
    ],
)
def test_bad_contact_parameters_are_refused(kwargs, match):
    with pytest.raises(TaskDefinitionError, match=match):
        ContactParameters(**kwargs)


def test_bad_scene_parameters_are_refused():
    with pytest.raises(TaskDefinitionError, match="table_height"):
        wipe_scene(table_height=float("nan"))
    with pytest.raises(TaskDefinitionError, match="table_height"):
        wipe_scene(table_height=2.0)
    with pytest.raises(TaskDefinitionError, match="pad_radius"):
        WipeTool(pad_radius=-0.01)
    bad = np.zeros(5)
    with pytest.raises(TaskDefinitionError, match="sensor"):
        wipe_scene().contact_wrench(bad, np.zeros(7), np.zeros(7))

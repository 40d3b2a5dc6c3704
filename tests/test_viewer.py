"""``--viewer``: a clear refusal without a display; the pacing, keys and mouse push it runs on."""

from __future__ import annotations

import threading
import time

import mujoco
import numpy as np
import pytest
from helpers import call_cli

from wbc import stacks
from wbc.apps import live_log, viewer
from wbc.apps.scenario import Push
from wbc.exceptions import TaskDefinitionError
from wbc.trajectory import Circle


def test_no_display_exits_2_with_one_line(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    code, out, err = call_cli(["push", "--viewer"], capsys)
    assert code == 2 and out == ""
    assert err.strip().splitlines() == [
        "wbc push: error: the live viewer needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set; "
        "render offscreen instead with --video FILE.mp4"
    ]


def test_a_display_that_is_not_there(monkeypatch):
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    monkeypatch.setenv("DISPLAY", ":97")  # no X server answers there
    with pytest.raises(viewer.NoDisplay, match=r"could not open a window on :97 \(GLFW failed to start\)"):
        viewer.check_display()


def test_viewer_refuses_log_and_video(capsys):
    code, _, err = call_cli(["push", "--viewer", "--json"], capsys)
    assert code == 2 and "--viewer runs live" in err
    code, _, err = call_cli(["push", "--viewer", "--video", "x.gif"], capsys)
    assert code == 2 and "not allowed with argument" in err


@pytest.mark.parametrize("name", ["impedance", "osc", "jt", "osc-closed-form"])
def test_the_kp_key_sets_the_controller_in_place_to_the_torque_of_one_built_at_that_kp(robot, name):
    """Up: the same controller (and a QP stack's same task) in the loop, its stiffness (and a fixed damping,
    2 sqrt(K)) set, and the step's torque the one a controller built at the new Kp gives on the same state."""
    live = viewer.LiveSession(robot, name, 1000.0, Circle(), Push(start=10.0))
    live.advance(30)
    controller = live.controller
    task = controller.cartesian_task if stacks.entry(name).qp else None
    live.key(viewer.KEY_UP)
    assert live.apply_keys() == ["Kp = 1414 N/m"]
    kp = 1000.0 * np.sqrt(2.0)
    assert live.controller is controller, "not rebuilt"
    built = stacks.controller(name, robot, Circle(), stiffness=kp, solver="proxsuite" if task else None)
    if task is not None:
        assert controller.cartesian_task is task
        assert task.stiffness == pytest.approx([kp] * 3)
        assert task.damping is None or task.damping == pytest.approx(built.cartesian_task.damping)
    q, v = live.sim.observe()
    t = live.time
    for c in (controller, built):  # the same previous command (the torque-rate limit), no warm start
        c.reset()
        c.start(q, v)
    assert controller.step(q, v, t).tau == pytest.approx(built.step(q, v, t).tau, rel=1e-6, abs=1e-6)


class FakeClock:
    def __init__(self):
        self.now = 100.0

    def __call__(self):
        return self.now


def test_pacer_keeps_simulated_time_with_the_wall_clock():
    clock = FakeClock()
    pacer = viewer.Pacer(0.001, clock=clock)
    assert pacer.steps_due(0.0) == 0
    clock.now += 1 / 60
    assert pacer.steps_due(0.0) == 16  # 16.7 ms of wall time: 16 whole steps
    assert pacer.steps_due(0.016) == 0
    clock.now += 0.05
    assert pacer.steps_due(0.016) == 50
    # Half speed: half the steps.
    slow = viewer.Pacer(0.001, speed=0.5, clock=clock)
    clock.now += 0.04
    assert slow.steps_due(0.0) == 20


def test_pacer_lets_a_slow_simulation_go():
    clock = FakeClock()
    pacer = viewer.Pacer(0.001, max_lag=0.1, clock=clock)
    clock.now += 2.0  # the simulation stalled for 2 s
    assert pacer.steps_due(0.0) == 100  # it catches up 0.1 s, not 2 s
    assert pacer.dropped == pytest.approx(1.9)
    assert pacer.steps_due(0.1) == 0
    assert pacer.real_time_factor(0.1) == pytest.approx(0.05)
    with pytest.raises(viewer.WbcError, match="Pacer needs dt, speed and max_lag > 0"):
        viewer.Pacer(0.0)


@pytest.fixture
def session(robot):
    push = Push(force=(30.0, 0.0, 0.0), start=10.0, duration=0.5)
    return viewer.LiveSession(robot, "jt", 1000.0, Circle(), push)


def test_keys_change_kp_controller_and_push(session):
    session.key(viewer.KEY_UP)
    assert session.apply_keys() == ["Kp = 1414 N/m"]
    assert session.controller.gains.stiffness == pytest.approx([1000 * np.sqrt(2)] * 3)
    for _ in range(40):
        session.key(viewer.KEY_UP)
    session.apply_keys()
    assert session.kp == viewer.KP_RANGE[1]
    session.key(viewer.KEY_PAGE_UP)
    assert session.apply_keys() == ["controller impedance"]
    assert session.controller.name == "impedance"
    session.key(viewer.KEY_PAGE_DOWN)
    session.key(viewer.KEY_PAGE_DOWN)
    assert session.apply_keys() == ["controller jt", "controller osc-closed-form"]
    session.advance(5)
    session.key(viewer.KEY_ENTER)
    assert session.apply_keys() == ["push 30 N for 0.5 s"]
    assert session.push_active(session.time)
    session.key(65)  # 'A': the viewer's own key, not ours
    assert session.apply_keys() == []


def test_the_mouse_pushes_the_hand(robot, session):
    """The viewer's perturbation (a wrench in xfrc_applied) reaches the plant; the spring yields to it."""
    free = viewer.LiveSession(robot, "jt", 1000.0, Circle(), session.push)
    free.advance(1500)
    xfrc = np.zeros_like(session.sim.data.xfrc_applied)
    hand = robot.mj_model.body(robot.push_body).id
    xfrc[hand, :3] = (0.0, 0.0, -40.0)  # pull the hand down, 40 N
    session.advance(1500, xfrc)
    assert session.mouse_force == pytest.approx([0.0, 0.0, -40.0])
    sag = free.sim.ee_position()[2] - session.sim.ee_position()[2]
    assert 0.02 < sag < 0.08, f"40 N on a 1000 N/m spring: {1e3 * sag:.1f} mm down (F/Kp = 40 mm)"


def test_draw_adds_circle_trail_and_arrow(robot, session):
    scene = mujoco.MjvScene(robot.mj_model, maxgeom=1000)
    session.advance(300)
    session.draw(scene)
    kinds = [scene.geoms[i].type for i in range(scene.ngeom)]
    assert kinds.count(mujoco.mjtGeom.mjGEOM_LINE) > 72  # the circle's 72 pieces and a trail
    assert mujoco.mjtGeom.mjGEOM_ARROW not in kinds
    session.key(viewer.KEY_ENTER)
    session.apply_keys()
    session.draw(scene)
    assert [scene.geoms[i].type for i in range(scene.ngeom)].count(mujoco.mjtGeom.mjGEOM_ARROW) == 1
    overlay = session.overlay(1.0)
    assert "controller\nKp" in overlay[0] and "jt\n1000 N/m" in overlay[1] and "30 N" in overlay[1]


def test_the_live_log_streams_a_csv_and_records_kp_and_the_mouse(robot, tmp_path):
    path = tmp_path / "live.csv"
    log = viewer.LiveLog(robot.nq, path)
    live = viewer.LiveSession(robot, "jt", 1000.0, Circle(), Push(force=(30.0, 0.0, 0.0), start=0.01, duration=0.5),
                              log=log)
    live.advance(20)
    rows = path.read_text().splitlines()  # written as it runs, before close
    assert rows[0].split(",") == list(log.names)
    assert len(rows) == 21
    live.key(viewer.KEY_UP)
    live.apply_keys()
    xfrc = np.zeros_like(live.sim.data.xfrc_applied)
    xfrc[robot.mj_model.body("panda_leftfinger").id, :3] = (0.0, 0.0, -10.0)  # the mouse holds a finger
    live.advance(10, xfrc)
    log.close()
    columns = log.columns()
    assert len(log) == 30
    assert list(columns) == list(log.names)
    assert np.allclose(columns["t"], np.arange(30) * live.sim.timestep)
    assert np.all(columns["kp"][:20] == 1000.0)
    assert np.allclose(columns["kp"][20:], 1000.0 * np.sqrt(2.0))
    assert np.all(columns["controller"] == "jt")
    assert np.all(columns["mouse_force_z"][:20] == 0.0)
    assert np.all(columns["mouse_force_z"][20:] == -10.0)
    assert np.all(columns["push_force_x"][:10] == 0.0)
    assert np.all(columns["push_force_x"][10:] == 30.0)
    x = np.column_stack([columns[a] for a in "xyz"])
    x_des = np.column_stack([columns[f"{a}_des"] for a in "xyz"])
    assert np.allclose(columns["error"], np.linalg.norm(x - x_des, axis=1))
    assert np.allclose(x[-1], live.sim.ee_position())
    assert np.allclose(x_des[5], Circle()(5 * live.sim.timestep)[0])
    text = np.genfromtxt(path, delimiter=",", names=True, dtype=None, encoding="utf-8")
    assert len(text) == 30
    assert np.allclose(text["kp"], columns["kp"])
    assert np.allclose(text["q3"], columns["q3"])


def test_the_live_log_as_npz_and_a_bad_path(robot, tmp_path):
    log = viewer.LiveLog(robot.nq, tmp_path / "live.npz")
    live = viewer.LiveSession(robot, "jt", 1000.0, Circle(), Push(start=10.0), log=log)
    live.advance(5)
    assert not (tmp_path / "live.npz").exists()
    log.close({"dt": live.sim.timestep})
    saved = np.load(tmp_path / "live.npz")
    assert np.allclose(saved["t"], log.columns()["t"])
    assert list(saved["controller"]) == ["jt"] * 5
    with pytest.raises(TaskDefinitionError, match=r"log path must end in .npz or .csv, got '.*live.txt'"):
        viewer.LiveLog(robot.nq, tmp_path / "live.txt")


def test_set_view_points_the_camera_as_the_video_does():
    from wbc.apps.video import View

    camera = mujoco.MjvCamera()
    viewer.set_view(camera, View(lookat=(0.1, 0.2, 0.3), distance=2.0, azimuth=30.0, elevation=-20.0))
    assert camera.type == mujoco.mjtCamera.mjCAMERA_FREE
    assert np.allclose(camera.lookat, [0.1, 0.2, 0.3])
    assert (camera.distance, camera.azimuth, camera.elevation) == (2.0, 30.0, -20.0)


class FakeHandle:
    """MuJoCo's ``set_texts`` as it behaves: it returns once the render thread took the text before."""

    def __init__(self):
        self.rendered = []
        self.pending = None
        self.frame = threading.Event()

    def set_texts(self, texts):
        while self.pending is not None:
            self.frame.wait(5.0)
            self.frame.clear()
        self.pending = texts

    def render(self):
        if self.pending is not None:
            self.rendered.append(self.pending)
            self.pending = None
        self.frame.set()


def test_the_overlay_is_handed_over_off_the_loop():
    handle = FakeHandle()
    feed = viewer.OverlayFeed(handle)
    feed.show("a")
    for _ in range(200):  # the first hand-over does not wait
        if handle.pending == "a":
            break
        time.sleep(0.005)
    feed.show("b")  # no frame rendered since "a": the feed's thread waits, not this one
    feed.show("c")
    assert handle.rendered == []
    assert not feed.wait_rendered("d", timeout=0.05)  # nothing renders: it says so, after the timeout
    renderer = threading.Thread(target=lambda: [handle.render() or time.sleep(0.01) for _ in range(50)])
    renderer.start()
    assert feed.wait_rendered("e", timeout=5.0)
    renderer.join()
    feed.close()
    assert handle.rendered[0] == "a"
    assert handle.rendered[-1] == "e"


def test_the_up_key_cannot_raise_kp_past_what_the_sampled_loop_holds(robot, monkeypatch):
    """The check of ``wbc push --kp`` follows the Up key: a raise past the bound is refused, Kp kept, and said."""
    from wbc.apps.checks import stiffness_report

    monkeypatch.setattr(viewer, "KP_RANGE", (50.0, 1e9))  # the Panda's bound lies far above the keys' own range
    live = viewer.LiveSession(robot, "jt", 1000.0, Circle(), Push(start=10.0))
    live.advance(5)
    bound = stiffness_report(robot, live.sim.observe()[0], 1.0, "jt")["kp_max"]
    for _ in range(40):
        live.key(viewer.KEY_UP)
    changes = live.apply_keys()
    assert live.kp <= bound < live.kp * np.sqrt(2.0), "raised up to the bound, not past it"
    assert live.controller.gains.stiffness == pytest.approx([live.kp] * 3)
    refused = [line for line in changes if "refused" in line]
    assert refused and len(refused) == len(changes) - sum("Kp = " in line for line in changes)
    assert f"holds at most {bound:.4g} N/m here" in refused[0]
    assert f"Kp stays {live.kp:.4g} N/m (start with --force to allow it)" in refused[0]
    labels, values = live.overlay(1.0)
    assert labels.endswith("\nnote") and values.endswith(f"Kp {live.kp * np.sqrt(2.0):.4g} N/m refused")
    live.key(viewer.KEY_DOWN)  # lowering is always allowed
    assert live.apply_keys() == [f"Kp = {live.kp:.0f} N/m"]
    live.advance(5)
    assert np.all(np.isfinite(live.sim.observe()[0]))


def test_with_force_the_up_key_goes_past_the_bound_and_says_so(robot, monkeypatch):
    from wbc.apps.checks import stiffness_report

    monkeypatch.setattr(viewer, "KP_RANGE", (50.0, 1e9))
    live = viewer.LiveSession(robot, "jt", 1000.0, Circle(), Push(start=10.0), force=True)
    bound = stiffness_report(robot, live.sim.observe()[0], 1.0, "jt")["kp_max"]
    for _ in range(40):
        live.key(viewer.KEY_UP)
    changes = live.apply_keys()
    assert live.kp > bound
    assert any("forced (--force)" in line for line in changes)
    assert not any("refused" in line for line in changes)
    assert "forced (--force)" in live.overlay(1.0)[1]


def test_a_long_live_log_keeps_one_chunk_in_memory_and_writes_the_same_file(robot, tmp_path, monkeypatch):
    monkeypatch.setattr(live_log, "LIVE_CHUNK_STEPS", 16)
    log = viewer.LiveLog(robot.nq, tmp_path / "live.npz")
    live = viewer.LiveSession(robot, "jt", 1000.0, Circle(), Push(start=0.05, duration=0.02), log=log)
    live.advance(40)
    live.key(viewer.KEY_PAGE_UP)
    live.apply_keys()
    live.advance(35)
    assert len(log) == 75
    assert all(len(buffer) == 16 for buffer in log.store.buffers.values()), "memory: one chunk, whatever the length"
    assert log.store.spilled >= 64
    columns = log.columns()
    log.close({"dt": live.sim.timestep})
    with np.load(tmp_path / "live.npz") as saved:
        for name in log.names:
            np.testing.assert_array_equal(saved[name], columns[name], err_msg=name)
    assert list(columns["controller"]) == ["jt"] * 40 + ["impedance"] * 35
    np.testing.assert_allclose(columns["t"], np.arange(75) * live.sim.timestep)
    assert np.all(columns["push_force_x"][50:70] == 30.0) and np.all(columns["push_force_x"][:50] == 0.0)

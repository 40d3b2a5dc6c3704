"""``--viewer``: a clear refusal without a display; the pacing, keys and mouse push it runs on."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest
from helpers import call_cli

from wbc.apps import viewer
from wbc.apps.scenario import Push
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

"""``wbc balance`` and its scenarios: the Go2 and the G1 stand on the contact QP in MuJoCo and take pushes.

The figures are MuJoCo's (the plant's base, feet and contact forces from
``mj_contactForce``) next to the QP's plan; the criteria are issue 15's.
"""

from __future__ import annotations

import csv
import json

import mujoco
import numpy as np
import pytest

import wbc
from wbc.apps.balance import MIN_NORMAL_FORCE, RECOVERED_M, Scenario, lip_force_bound, run
from wbc.apps.cli import main
from wbc.contacts import sole_of

KEYS = [
    "robot", "fell", "max_base_disp_m", "com_err_rms_m", "com_recovery_s", "max_foot_slip_m", "min_normal_force_n",
    "max_friction_ratio", "max_abs_tau_nm", "tau_limit_nm", "joint_limit_violation_rad", "qp_failures", "steps_taken",
    "step_us_p50", "step_us_p99", "qp_mujoco_normal_gap_rms_n", "qp_mujoco_normal_gap_quiet_max_n",
    "qp_mujoco_cop_gap_quiet_max_m", "support_lost_at_s",
]


def held(figures):
    """Every constraint of the QP held on every step."""
    assert figures["qp_failures"] == 0
    assert figures["max_friction_ratio"] <= 1.0 + 1e-6
    assert figures["min_normal_force_n"] >= MIN_NORMAL_FORCE * (1.0 - 1e-6)
    assert figures["max_abs_tau_nm"] <= figures["tau_limit_nm"]


@pytest.mark.parametrize(
    ("argv", "option"),
    [
        (["--push-force", "10", "--push-direction", "0", "0", "0"], "--push-direction"),
        (["--task", "reach"], "--task"),
        (["--log", "forces.txt"], "--log"),
        (["--figure", "forces.txt"], "--figure"),
        (["--figure", "forces.png", "--sweep", "out"], "--figure"),
        (["--robot", "go3"], "--robot"),
        (["--push-body", "tail"], "--push-body"),
        (["--duration", "-1"], "--duration"),
        (["--push-force", "10", "--push-start", "9", "--duration", "2"], "--push-start"),
        (["--video", "run.avi"], "video"),
        (["--video", "/proc/run.gif"], "--video"),
    ],
)
def test_bad_input_is_one_line_naming_the_option(argv, option, capsys):
    try:
        code = main(["balance", *argv])
    except SystemExit as stop:  # argparse's own refusals exit
        code = stop.code
    assert code == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert option in err


def test_a_short_run_reports_the_keys_and_logs_both_forces(tmp_path, capsys):
    log = tmp_path / "forces.csv"
    assert main(["balance", "--robot", "go2", "--duration", "0.2", "--json", "--log", str(log)]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert list(figures) == KEYS
    assert figures["robot"] == "go2"
    assert figures["fell"] is False
    held(figures)
    with log.open() as stream:
        rows = list(csv.DictReader(stream))
    assert len(rows) == 200
    for foot in ("FL_foot", "FR_foot", "RL_foot", "RR_foot"):
        qp = np.array([float(r[f"{foot}_qp_fz_n"]) for r in rows])
        mj = np.array([float(r[f"{foot}_mujoco_fz_n"]) for r in rows])
        assert np.all(qp >= MIN_NORMAL_FORCE - 1e-6)
        assert np.all(mj > 0.0)


#: How close the QP's normal force of each foot is to MuJoCo's on the quiet steps: 3 % of the foot's share of the weight.
QUIET_NORMAL_TOLERANCE = 0.03
#: How close the soles' centres of pressure are on the quiet steps [m].
QUIET_COP_TOLERANCE_M = 0.002


@pytest.mark.parametrize("robot", ["go2", "g1"])
def test_the_force_figure_is_written_and_the_normal_forces_agree_on_quiet_steps(robot, tmp_path, capsys):
    """``--figure``: the PNG is written; on the quiet steps (after the landing) the QP's and MuJoCo's agree.

    The agreement is read from the CSV log (the same steps), foot by foot, and the JSON's figure is its maximum.
    """
    from PIL import Image

    from wbc.apps.balance import QUIET_SETTLE_S

    figure, log = tmp_path / "out" / "forces.png", tmp_path / "forces.csv"
    argv = ["balance", "--robot", robot, "--duration", "0.3", "--json", "--figure", str(figure), "--log", str(log)]
    assert main(argv) == 0
    figures = json.loads(capsys.readouterr().out)
    with Image.open(figure) as image:
        assert image.format == "PNG"
        assert image.size[0] > 800
        assert image.size[1] > 400
    model = wbc.go2() if robot == "go2" else wbc.g1()
    share = model.mass * 9.81 / len(model.feet)
    with log.open() as stream:
        rows = [r for r in csv.DictReader(stream) if float(r["t_s"]) >= QUIET_SETTLE_S]
    assert len(rows) == 200
    worst = 0.0
    for foot in model.feet:
        qp = np.array([float(r[f"{foot}_qp_fz_n"]) for r in rows])
        mj = np.array([float(r[f"{foot}_mujoco_fz_n"]) for r in rows])
        worst = max(worst, float(np.max(np.abs(qp - mj))))
    print(f"{robot}: quiet normal forces within {worst:.3f} N ({100 * worst / share:.2f} % of a foot's share)")
    assert worst <= QUIET_NORMAL_TOLERANCE * share
    assert figures["qp_mujoco_normal_gap_quiet_max_n"] == pytest.approx(worst, abs=1e-3)  # the CSV's 6 digits
    assert figures["qp_mujoco_normal_gap_rms_n"] > 0.0
    if robot == "g1":
        assert figures["qp_mujoco_cop_gap_quiet_max_m"] <= QUIET_COP_TOLERANCE_M
    else:
        assert figures["qp_mujoco_cop_gap_quiet_max_m"] is None  # point feet


@pytest.mark.slow
def test_the_go2_stands_still_for_five_seconds_on_forces_mujoco_agrees_with():
    figures, log = run(Scenario(robot="go2", duration=5.0))
    print(json.dumps(figures))  # shown with -s: the figures docs/balance.md quotes
    assert figures["fell"] is False
    assert figures["max_base_disp_m"] < 1e-3
    assert figures["max_foot_slip_m"] < 3e-3
    held(figures)
    qp, mj = np.array(log.qp_forces), np.array(log.mj_forces)
    late = slice(len(qp) // 2, None)
    np.testing.assert_allclose(mj[late, :, 2].sum(axis=1), log.controller.robot.mass * 9.81, rtol=2e-3)
    gap = np.max(np.abs(qp[late, :, 2] / mj[late, :, 2] - 1.0))
    print(f"QP normal forces within {100 * gap:.2f} % of MuJoCo's, foot by foot, over the last 2.5 s")
    assert gap < 0.03


@pytest.mark.slow
@pytest.mark.parametrize(("force", "duration"), [(150.0, 0.1), (100.0, 0.2)], ids=["150N-0.1s", "100N-0.2s"])
@pytest.mark.parametrize("direction", [(0.0, 1.0, 0.0), (1.0, 0.0, 0.0)], ids=["lateral", "frontal"])
def test_the_go2_takes_the_issues_pushes_on_its_base(direction, force, duration):
    """150 N for 0.1 s and 100 N for 0.2 s, lateral and frontal: it stands, slips under 2 cm, recovers in 1 s."""
    figures, log = run(Scenario(robot="go2", duration=2.5, push_force=force, push_duration=duration,
                                push_direction=direction, push_start=1.0))
    print(json.dumps(figures))
    assert figures["fell"] is False
    assert figures["max_foot_slip_m"] < 0.02
    assert figures["com_recovery_s"] is not None
    assert figures["com_recovery_s"] < 1.0
    assert log.com_err[-1] < RECOVERED_M
    held(figures)


def test_the_lip_bound_of_a_push_of_some_duration_is_where_the_pendulum_is_caught_at_the_edge():
    """The closed form against the pendulum integrated: pushed by the bound, its capture point ends at the edge."""
    mass, omega, h = 16.0, 5.7, 0.16
    bound = (mass * omega * h, omega, h)
    for duration in (0.02, 0.1, 0.2, 0.5):
        force = lip_force_bound(bound, duration)
        c, dc, steps = 0.0, 0.0, 20000
        dt = duration / steps
        for _ in range(steps):  # semi-implicit Euler of c'' = omega^2 (c - h) + F / M, the CoP at the edge
            dc += dt * (omega**2 * (c - h) + force / mass)
            c += dt * dc
        assert c + dc / omega == pytest.approx(h, rel=2e-3)
    assert lip_force_bound(bound, 1e-4) * 1e-4 == pytest.approx(bound[0], rel=1e-3)  # an impulse: M omega h
    assert lip_force_bound(bound, 10.0) == pytest.approx(mass * omega**2 * h, rel=1e-6)  # static: M g h / z


@pytest.mark.slow
def test_the_g1_in_double_support_takes_a_100_newton_push_on_the_pelvis():
    figures, _ = run(Scenario(robot="g1", duration=2.5, push_force=100.0, push_duration=0.1,
                              push_direction=(0.0, 1.0, 0.0), push_start=1.0))
    print(json.dumps(figures))
    assert figures["fell"] is False
    assert figures["com_recovery_s"] is not None
    assert figures["com_recovery_s"] < 1.0
    held(figures)


@pytest.mark.slow
def test_the_g1_reaches_0_2_m_ahead_with_a_hand_while_it_stands():
    figures, log = run(Scenario(robot="g1", duration=2.5, task="reach"))
    print(json.dumps(figures), f"hand error at the end {log.hand_err[-1] * 1e3:.3f} mm")
    assert figures["fell"] is False
    held(figures)
    assert log.hand_err[-1] < 0.01
    # The centre of mass stays inside the support polygon: the rectangle spanning both soles.
    robot = wbc.g1()
    feet = np.array(log.feet[0])
    offset, half_length, half_width = sole_of(robot, robot.feet[0])
    centres = feet[:, :2] + offset[:2]  # the feet stand unrotated (yaw 0)
    com = np.array(log.com)
    assert np.all(com[:, 0] > centres[:, 0].max() - half_length)
    assert np.all(com[:, 0] < centres[:, 0].min() + half_length)
    assert np.all(com[:, 1] > centres[:, 1].min() - half_width)
    assert np.all(com[:, 1] < centres[:, 1].max() + half_width)


def test_the_sweep_writes_its_rows_and_figure_next_to_the_lip_bound(tmp_path, capsys):
    out = tmp_path / "sweep"
    argv = ["balance", "--robot", "go2", "--duration", "0.3", "--push-start", "0.1", "--sweep", str(out),
            "--sweep-forces", "50", "--sweep-durations", "0.05", "0.1", "--json"]
    assert main(argv) == 0
    report = json.loads(capsys.readouterr().out)
    # M omega h, with omega = sqrt(g / z_com) and h the CoM's distance to the feet's edge along the push (+y),
    # the feet where MuJoCo puts their lowest points in the stance.
    robot = wbc.go2()
    m, d = robot.mj_model, mujoco.MjData(robot.mj_model)
    d.qpos[:], d.qvel[:] = robot.to_mujoco(robot.standing, np.zeros(robot.nv))
    mujoco.mj_forward(m, d)
    com = d.subtree_com[1]
    lowest_y = []
    for foot in robot.feet:
        g = next(g for g in range(m.ngeom) if m.geom_bodyid[g] == m.body(foot).id)
        start, count = m.mesh_vertadr[m.geom_dataid[g]], m.mesh_vertnum[m.geom_dataid[g]]
        world = m.mesh_vert[start : start + count] @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
        lowest_y.append(world[np.argmin(world[:, 2]), 1])
    bound = robot.mass * np.sqrt(9.81 / com[2]) * (max(lowest_y) - com[1])
    assert report["lip_impulse_bound_ns"] == pytest.approx(bound, rel=1e-6)
    assert [(r["push_force_n"], r["push_duration_s"]) for r in report["rows"]] == [(50.0, 0.05), (50.0, 0.1)]
    assert all(r["fell"] is False for r in report["rows"])
    with (out / "sweep.csv").open() as stream:
        assert len(list(csv.DictReader(stream))) == 2
    assert (out / "sweep.png").stat().st_size > 0


def test_a_run_renders_to_a_video_with_the_push_drawn(tmp_path, capsys):
    """``--video``: one frame per 1/fps of simulated time; while the push acts an arrow is drawn at the base.

    The same run with and without the push: their frames at the push's start (the robot has not moved
    yet) differ where the arrow is, and only there.
    """
    from PIL import Image

    def frame(force: str, index: int) -> np.ndarray:
        path = tmp_path / f"go2-{force}.gif"
        argv = ["balance", "--robot", "go2", "--duration", "0.15", "--push-force", force, "--push-start", "0.1",
                "--push-duration", "0.05", "--video", str(path), "--video-fps", "20"]
        assert main(argv) == 0
        with Image.open(path) as gif:
            assert gif.n_frames == 3  # t = 0, 0.05, 0.10 s
            gif.seek(index)
            return np.asarray(gif.convert("RGB")).astype(int)

    scene = slice(0, 400)  # above the caption, which names the push
    quiet, pushed = frame("0", 2)[scene], frame("150", 2)[scene]
    assert "video written" in capsys.readouterr().out
    changed = np.any(np.abs(pushed - quiet) > 30, axis=2)
    assert changed.sum() > 300, "no arrow in the pushed frame"
    np.testing.assert_array_equal(frame("0", 0)[scene], frame("150", 0)[scene])  # before the push: the same scene

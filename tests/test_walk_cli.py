"""``wbc walk``: bad input refused up front (one line, exit 2), and one short trot in MuJoCo (slow)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from wbc.apps.cli import main
from wbc.apps.walk import MAX_VX, Scenario, read_commands, run

KEYS = {
    "robot", "gait", "fell", "distance_m", "mean_speed_mps", "speed_err_rms_mps", "yaw_rate_err_rms",
    "max_stance_slip_m", "min_normal_force_n", "max_friction_ratio", "max_abs_tau_nm", "tau_limit_nm",
    "joint_limit_violation_rad", "swing_err_rms_m", "early_touchdowns", "late_touchdowns", "qp_failures",
    "step_us_p50", "step_us_p99", "max_tau_step_nm", "max_tau_step_ratio", "max_tau_step_t_s", "gait_switches_s",
    "touchdown_offset_ms", "support_lost_at_s",
}


@pytest.mark.parametrize(("argv", "needle"), [
    (["--gait", "gallop"], "--gait"),
    (["--speed", str(MAX_VX + 0.1), "0"], "envelope"),
    (["--yaw-rate", "5"], "envelope"),
    (["--figure", "out.txt"], "--figure"),
    (["--log", "out.csv"], "--log"),
    (["--push-force", "10", "--push-direction", "0", "0", "0"], "--push-direction"),
])
def test_bad_input_is_refused_in_one_line(capsys, argv, needle):
    assert main(["walk", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err


def test_a_bad_command_file_is_refused(tmp_path, capsys):
    path = tmp_path / "command.csv"
    path.write_text("time,vx,vy,yaw_rate,gait\n0,0.3,0,0,trot\n1,0.3,0,0,gallop\n")
    assert main(["walk", "--command", str(path)]) == 2
    assert "gallop" in capsys.readouterr().err
    path.write_text("time,vx,vy,yaw_rate,gait\n1,0.2,0,0,trot\n0,1.5,0,0,trot\n")
    assert read_commands(str(path))[0][:2] == (0.0, 1.5)  # in time order
    assert main(["walk", "--command", str(path)]) == 2
    assert "envelope" in capsys.readouterr().err


@pytest.mark.slow
def test_the_go2_trots_at_half_a_metre_per_second(tmp_path):
    figures, log = run(Scenario(gait="trot", speed=(0.5, 0.0), duration=4.0), figure=str(tmp_path / "gait.png"))
    assert set(figures) == KEYS
    assert figures["fell"] is False
    assert figures["support_lost_at_s"] is None
    assert abs(figures["mean_speed_mps"][0] - 0.5) <= 0.05, figures
    assert abs(figures["mean_speed_mps"][1]) <= 0.05, figures
    assert figures["qp_failures"] == 0
    assert figures["max_friction_ratio"] <= 1.0 + 1e-9
    assert figures["max_abs_tau_nm"] <= figures["tau_limit_nm"] + 1e-9
    assert (tmp_path / "gait.png").stat().st_size > 10_000
    json.dumps(figures)
    # The QP's stance forces against MuJoCo's (mj_contactForce), on feet in full stance for 10 steps or more.
    qp, mj = np.array(log.qp_forces)[:, :, 2], np.array(log.mj_forces)[:, :, 2]
    states, scales, t = np.array(log.states), np.array(log.scales), np.array(log.t)
    stance = (states == "stance") & (scales >= 1.0)
    full = stance.copy()
    for k in range(1, 11):
        full[k:] &= stance[:-k]
    err = (qp - mj)[full & (t[:, None] > 0.1)]
    assert err.size > 5000
    assert np.sqrt(np.mean(err**2)) < 2.0, "the QP's stance forces are MuJoCo's to 2 N rms (measured 0.96)"
    # Switching is honest: the QP's normal force on a foot never steps by more than 20 N (an eighth of the
    # Go2's weight) in one 1 ms step, through lift-offs and touchdowns (measured 15 N; the ramps bound the
    # force from above, so a foot can unload faster than its bound falls).
    jump = np.abs(np.diff(np.nan_to_num(qp, nan=0.0), axis=0))
    assert jump.max() <= 20.0, jump.max()


@pytest.mark.slow
def test_the_go2_paces_on_its_short_cycle():
    """The pace (0.24 s cycle, duty 0.6) at 0.25 m/s: it walks on one side's feet at a time (measured 10 s)."""
    figures, log = run(Scenario(gait="pace", speed=(0.25, 0.0), duration=3.0))
    assert figures["fell"] is False and figures["qp_failures"] == 0
    assert abs(figures["mean_speed_mps"][0] - 0.25) <= 0.025, figures
    states = np.array(log.states)
    swinging = states != "stance"
    lateral = (swinging[:, 0] & swinging[:, 2]) | (swinging[:, 1] & swinging[:, 3])  # FL+RL or FR+RR off
    assert lateral.mean() > 0.3  # non-vacuous: it did stand on one side's two feet

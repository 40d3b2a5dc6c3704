"""``wbc walk --robot g1``: bad input refused in one line, and the G1 walking in MuJoCo (slow)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from wbc.apps.biped_walk import BipedScenario, run
from wbc.apps.cli import main

#: The Go2's ``wbc walk --json`` keys (tests/test_walk_cli.py).
KEYS = {
    "robot", "gait", "fell", "distance_m", "mean_speed_mps", "speed_err_rms_mps", "yaw_rate_err_rms",
    "max_stance_slip_m", "min_normal_force_n", "max_friction_ratio", "max_abs_tau_nm", "tau_limit_nm",
    "joint_limit_violation_rad", "swing_err_rms_m", "early_touchdowns", "late_touchdowns", "qp_failures",
    "step_us_p50", "step_us_p99",
}


@pytest.mark.parametrize(("argv", "needle"), [
    (["--gait", "trot"], "--gait"),
    (["--yaw-rate", "0.9"], "--yaw-rate"),
    (["--command", "profile.csv"], "profile.csv"),
    (["--footsteps", "/nonexistent/steps.csv"], "steps.csv"),
])
def test_bad_g1_input_is_refused_in_one_line(capsys, argv, needle):
    assert main(["walk", "--robot", "g1", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err


def test_footsteps_are_the_bipeds(capsys):
    assert main(["walk", "--footsteps", "steps.csv"]) == 2
    assert "--robot g1" in capsys.readouterr().err


@pytest.mark.slow
def test_the_g1_walks_at_three_tenths_of_a_metre_per_second(tmp_path):
    figures, _, _ = run(BipedScenario(speed=(0.3, 0.0), duration=5.0), figure=str(tmp_path / "walk.png"))
    assert KEYS | {"steps_taken", "max_cop_outside_m"} <= set(figures)
    assert figures["fell"] is False
    assert abs(figures["mean_speed_mps"][0] - 0.3) <= 0.05, figures
    assert abs(figures["mean_speed_mps"][1]) <= 0.05, figures
    assert figures["steps_taken"] >= 6
    assert figures["max_cop_outside_m"] <= 0.005
    assert figures["max_stance_slip_m"] < 0.01
    assert figures["qp_failures"] == 0
    assert (tmp_path / "walk.png").stat().st_size > 10_000
    json.dumps(figures)


@pytest.mark.slow
def test_the_g1_walks_the_shipped_footstep_file_through_a_quarter_turn():
    figures, _, biped = run(BipedScenario(footsteps="examples/g1_turn_90.csv", duration=8.0))
    assert figures["fell"] is False
    assert figures["steps_taken"] == 10
    assert abs(figures["final_yaw_rad"] - math.pi / 2) < 0.1, figures["final_yaw_rad"]
    assert figures["max_cop_outside_m"] <= 0.005
    assert figures["max_stance_slip_m"] < 0.01
    assert figures["qp_failures"] == 0


@pytest.mark.slow
def test_a_push_in_mid_walk_is_stepped_out_of_and_the_walk_resumes():
    figures, _, biped = run(BipedScenario(speed=(0.3, 0.0), duration=10.0, push_force=40.0, push_start=4.0,
                                          push_duration=0.2, push_direction=(1.0, 0.0, 0.0)))
    assert figures["fell"] is False
    assert figures["adjusted_steps"] + figures["resumes"] >= 1  # it stepped differently from its plan
    assert figures["steps_taken"] >= 12
    assert figures["qp_failures"] == 0
    t = np.array(biped.t)
    com = np.array(biped.dcm)
    late = t >= 8.0  # walking again at the command after the pause
    speed = (com[late][-1, 0] - com[late][0, 0]) / (t[late][-1] - t[late][0])
    assert abs(speed - 0.3) < 0.1, speed


@pytest.mark.slow
@pytest.mark.parametrize(("sign", "start"), [(1.0, 4.0), (1.0, 4.15), (-1.0, 4.0)])
def test_a_lateral_push_in_mid_walk_is_stepped_out_of_and_the_walk_resumes(sign, start):
    # to the left while the right foot swings (4.0, 4.15 s): towards the stance foot, the swing cannot catch it
    # without crossing, so it steps in and the left foot's step out catches it (BipedWalker._catch); both fell
    # before it (issue 30). To the right at 4.0 s the swing itself catches it (it did before too).
    figures, _, biped = run(BipedScenario(speed=(0.3, 0.0), duration=10.0, push_force=40.0, push_start=start,
                                          push_duration=0.2, push_direction=(0.0, sign, 0.0)))
    assert figures["fell"] is False
    assert figures["qp_failures"] == 0
    assert figures["steps_taken"] >= 12
    assert figures["max_stance_slip_m"] < 0.01
    t = np.array(biped.t)
    dcm = np.array(biped.dcm)
    late = t >= 8.0  # walking the command again
    speed = (dcm[late][-1, 0] - dcm[late][0, 0]) / (t[late][-1] - t[late][0])
    assert abs(speed - 0.3) < 0.1, speed

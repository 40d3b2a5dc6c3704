"""``wbc balance --robot g1 --step-recovery``: bad input refused in one line; the G1 steps out of a push (slow)."""

from __future__ import annotations

import pytest

from wbc.apps.balance import Scenario
from wbc.apps.balance import run as run_balance
from wbc.apps.cli import main
from wbc.apps.step_recovery import largest_survived, run_stepping


@pytest.mark.parametrize(("argv", "needle"), [
    (["--robot", "go2", "--sweep", "out"], "--sweep"),
    (["--robot", "g1", "--task", "reach"], "--task"),
    (["--robot", "g1", "--figure", "f.png"], "--figure"),
])
def test_bad_step_recovery_input_is_refused_in_one_line(capsys, argv, needle):
    assert main(["balance", "--step-recovery", *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err


def test_the_largest_survived_impulse_per_direction_and_mode():
    rows = [{"direction": "forward", "stepping": s, "impulse_ns": i, "fell": f}
            for s, i, f in ((False, 10.0, False), (False, 15.0, True), (True, 15.0, False), (True, 20.0, False))]
    assert largest_survived(rows, "forward", False) == 10.0
    assert largest_survived(rows, "forward", True) == 20.0
    assert largest_survived(rows, "lateral", True) == 0.0


@pytest.mark.slow
def test_standing_without_the_option_takes_no_step_and_reports_it():
    figures, _ = run_balance(Scenario(robot="g1", duration=1.0))
    assert figures["steps_taken"] == 0 and figures["fell"] is False


@pytest.mark.slow
def test_the_g1_steps_out_of_a_frontal_push_it_falls_from_standing():
    scenario = Scenario(robot="g1", duration=3.0, push_force=200.0, push_direction=(1.0, 0.0, 0.0), push_duration=0.1)
    figures, _ = run_stepping(scenario)
    assert figures["fell"] is False
    assert figures["steps_taken"] >= 1 and figures["recovery_steps"][0][0] in ("left", "right")
    assert figures["recovery_steps"][0][1] > 0.2  # forward, well past the toes
    assert figures["final_com_speed_mps"] < 0.05  # at rest again in its new stance
    assert figures["qp_failures"] == 0


@pytest.mark.slow
def test_the_go2_trots_out_of_a_lateral_push():
    from wbc.apps.go2_step_recovery import run_go2_stepping

    scenario = Scenario(robot="go2", duration=3.0, push_force=200.0, push_direction=(0.0, 1.0, 0.0), push_duration=0.1)
    figures, _ = run_go2_stepping(scenario)
    assert figures["fell"] is False
    assert figures["recovery_trots"] == 1 and figures["steps_taken"] >= 4
    assert figures["qp_failures"] == 0
    assert figures["min_base_height_m"] > 0.7 * 0.335  # the trunk sinks while braking, by less than 30 % (0.195 m on 0.55)


@pytest.mark.slow
@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_the_g1_steps_out_of_a_lateral_push_it_falls_from_standing(sign):
    # 200 N x 0.1 s sideways (1.1x the lateral LIP bound): the far foot steps in, the near foot out (2 steps)
    scenario = Scenario(robot="g1", duration=3.0, push_force=200.0, push_direction=(0.0, sign, 0.0), push_duration=0.1)
    figures, _ = run_stepping(scenario)
    assert figures["fell"] is False
    assert figures["steps_taken"] >= 2
    inward, out = figures["recovery_steps"][:2]
    assert inward[0] == ("right" if sign > 0 else "left") and sign * inward[2] > 0.0  # the far foot in, past the middle
    assert out[0] == ("left" if sign > 0 else "right") and sign * out[2] > 0.4  # the near foot out, wide
    assert figures["qp_failures"] == 0
    assert figures["max_foot_slip_m"] < 0.01
    assert figures["joint_limit_violation_rad"] < 0.05  # the arms at their stops while the upper body rolls

"""What ``wbc run`` and the bridge compute without a robot: the lead-in reference, the loop's figures, the CLI's refusals."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from helpers import call_cli

from wbc.apps.hardware import franka as bridge
from wbc.apps.hardware.motion import LEAD_IN_MIN, LEAD_IN_SPEED, LeadInCircle
from wbc.apps.hardware.simulator import SETUP_COMMAND, FrankaSim
from wbc.exceptions import WbcError
from wbc.trajectory import Circle

CIRCLE = Circle((0.4, 0.0, 0.5), 0.1, 0.25)


@pytest.fixture
def lead_in():
    return LeadInCircle.from_start(CIRCLE, (0.55, 0.05, 0.62), ramp=1.0)


def test_lead_in_starts_at_rest_and_reaches_the_circle(lead_in):
    x, xd, _ = lead_in(0.0)
    np.testing.assert_allclose(x, [0.55, 0.05, 0.62])
    np.testing.assert_allclose(xd, 0.0, atol=1e-15)
    x, xd, _ = lead_in(lead_in.lead_in)
    np.testing.assert_allclose(x, CIRCLE(0.0)[0], atol=1e-12)
    np.testing.assert_allclose(xd, 0.0, atol=1e-12)


def test_lead_in_peak_speed_is_the_set_one(lead_in):
    """Minimum jerk peaks at 1.875 d / T, at mid-way; T is chosen so that this is LEAD_IN_SPEED."""
    speeds = [np.linalg.norm(lead_in(t)[1]) for t in np.linspace(0.0, lead_in.lead_in, 401)]
    assert max(speeds) == pytest.approx(LEAD_IN_SPEED, rel=1e-4)
    short = LeadInCircle.from_start(CIRCLE, CIRCLE(0.0)[0] + [0.001, 0.0, 0.0])
    assert short.lead_in == LEAD_IN_MIN


@pytest.mark.parametrize("t", [0.3, 1.7, 2.9, 3.4, 4.2, 6.0, 9.1])
def test_velocity_and_acceleration_are_the_derivatives(lead_in, t):
    h = 1e-6
    x_plus, xd_plus, _ = lead_in(t + h)
    x_minus, xd_minus, _ = lead_in(t - h)
    _, xd, xdd = lead_in(t)
    np.testing.assert_allclose((x_plus - x_minus) / (2 * h), xd, atol=1e-7, err_msg=f"xd at t={t}")
    np.testing.assert_allclose((xd_plus - xd_minus) / (2 * h), xdd, atol=1e-5, err_msg=f"xdd at t={t}")


def test_reference_is_continuous_and_reaches_the_circles_rate(lead_in):
    """No jump at the end of the lead-in or of the ramp; after the ramp the speed is r ω on the circle."""
    eps = 1e-9
    for t in (lead_in.lead_in, lead_in.circle_start):
        before, after = lead_in(t - eps), lead_in(t + eps)
        np.testing.assert_allclose(before[0], after[0], atol=1e-8)
        np.testing.assert_allclose(before[1], after[1], atol=1e-7)
    x, xd, _ = lead_in(lead_in.circle_start + 2.0)
    assert np.linalg.norm(xd) == pytest.approx(0.1 * 2 * np.pi * 0.25)
    assert np.linalg.norm(x - CIRCLE.center) == pytest.approx(0.1)


def test_lead_in_refuses_bad_input():
    with pytest.raises(WbcError, match="lead_in"):
        LeadInCircle(CIRCLE, np.zeros(3), lead_in=0.0)
    with pytest.raises(WbcError, match="start"):
        LeadInCircle(CIRCLE, np.zeros(2), lead_in=1.0)


def _run(missed, error=None, robot_errors=(), kind=None):
    from wbc.apps.scenario import Push, RunLog

    n = len(missed)
    t = np.cumsum(np.asarray(missed) + 1) * bridge.CYCLE
    t -= t[0]
    zeros3 = np.zeros((n, 3))
    log = RunLog(
        controller="osc", t=t, q=np.zeros((n, 7)), qd=np.zeros((n, 7)), tau=np.zeros((n, 7)),
        tau_applied=np.zeros((n, 7)), x=zeros3, xd=zeros3, x_des=zeros3, xd_des=zeros3, task_force=zeros3,
        push_force=zeros3, sensor_wrench=np.zeros((n, 6)), compute_us=np.ones(n), tau_limit=np.ones(7),
        q_lower=-np.ones(7), q_upper=np.ones(7), push=Push((0.0, 0.0, 0.0), 1.0, 0.0),
    )
    period = np.concatenate([[0.0], np.diff(t)])
    return bridge.HardwareRun(
        log=log, period_s=period, missed=np.asarray(missed), tau_sent=np.zeros((n, 7)),
        tau_measured=np.zeros((n, 7)), success_rate=np.ones(n), rate_clamped=np.zeros(n, dtype=bool),
        wall_s=n * 0.0012, error=error, error_kind=kind, robot_errors=list(robot_errors),
    )


def test_loop_figures_count_missed_cycles_and_the_longest_run():
    metrics = _run([0, 0, 2, 1, 0, 3, 0, 0]).metrics()
    assert metrics["missed_cycles"] == 6
    assert metrics["max_consecutive_missed"] == 3
    assert metrics["robot_rate_hz"] == pytest.approx(7 / ((6 + 7) * bridge.CYCLE))
    assert metrics["loop_rate_hz"] == pytest.approx(1 / 0.0012)
    assert metrics["communication_aborts"] == 0
    assert metrics["reflexes"] == 0


def test_loop_figures_name_the_robots_reflex():
    text = 'libfranka: Move command aborted: motion aborted by reflex! ["communication_constraints_violation"]'
    metrics = _run([0, 0, 25], text, ["communication_constraints_violation"], "reflex").metrics()
    assert metrics["communication_aborts"] == 1
    assert metrics["torque_discontinuity_reflexes"] == 0
    assert metrics["reflexes"] == 1
    assert metrics["robot_error"] == text


def test_run_refuses_a_bad_duration():
    with pytest.raises(WbcError, match="duration"):
        bridge.run(None, None, None, -1.0, None)


def test_missing_pylibfranka_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "pylibfranka", None)
    with pytest.raises(WbcError, match=r"wbc\[franka\]"):
        bridge.connect("127.0.0.2")


def test_missing_simulator_venv_names_the_setup_command(tmp_path, monkeypatch):
    monkeypatch.delenv("FRANKA_SIM_PYTHON", raising=False)
    from wbc.apps.hardware import simulator

    monkeypatch.setattr(simulator, "SIM_VENV", tmp_path / "nowhere")
    monkeypatch.setattr(simulator, "simulator_python", lambda venv=tmp_path / "nowhere": None)
    with pytest.raises(WbcError, match=r"pip install franka-sim==1\.1\.7"):
        FrankaSim("127.0.0.2")
    assert "franka-sim==1.1.7" in SETUP_COMMAND


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["run", "--mujoco", "--controller", "osc", "--check"], "--check"),
        (["run", "--host", "127.0.0.2", "--controller", "osc", "--q0", "0", "0", "0", "-1", "0", "1", "0"], "--q0"),
        (["run", "--host", "127.0.0.2"], "--controller is required"),
        (["run", "--mujoco", "--controller", "osc", "--log", "run.txt"], ".npz or .csv"),
        (["run", "--mujoco", "--controller", "osc", "--q0", "0", "0", "0", "0", "0", "0", "0"], "joint ranges"),
        (["run", "--controller", "osc"], "--host"),
    ],
)
def test_cli_refusals_are_one_line(capsys, argv, message):
    code, out, err = call_cli(argv, capsys)
    assert code == 2
    assert out == ""
    assert message in err, err
    assert err.count("\n") == 1, err


@pytest.mark.slow
def test_cli_mujoco_run_reports_the_circle(capsys):
    code, out, err = call_cli(["run", "--mujoco", "--controller", "osc", "--duration", "7", "--json"], capsys)
    assert code == 0, err
    metrics = json.loads(out)
    assert metrics["controller"] == "osc"
    assert metrics["steps"] == 7000
    assert "peak_disp_m" not in metrics, "push-only keys are left out"
    assert 0.0 < metrics["mean_err_m"] < 0.01
    assert metrics["error_window_s"][0] == pytest.approx(metrics["circle_start_s"] + 1.0)


def test_a_solver_through_qpsolvers_warns_once_before_a_run(capsys):
    """The qpsolvers back-ends are not real-time: `wbc run` says so once, on stderr, before anything moves."""
    code, _, err = call_cli(["run", "--mujoco", "--controller", "osc", "--solver", "osqp", "--duration", "0.2",
                             "--json"], capsys)
    assert code == 0, err
    assert err.count("is not real-time") == 1, err
    assert "'osqp' is not real-time (OSQP's ADMM" in err
    code, _, err = call_cli(["run", "--mujoco", "--controller", "osc", "--duration", "0.2", "--json"], capsys)
    assert code == 0, err
    assert "not real-time" not in err


def test_cycle_rows_double_past_the_planned_cycles_and_keep_every_one():
    from wbc.apps.hardware.log import CycleRows

    rows = CycleRows(2, 2)
    for cycle in range(5):
        k = rows.next()
        rows.arrays["t"][k] = cycle
        rows.arrays["q"][k] = (cycle, 2 * cycle)
    assert rows.n == 5 and len(rows.arrays["t"]) == 8, "2 planned, doubled twice"
    np.testing.assert_array_equal(rows.get("t"), np.arange(5.0))
    np.testing.assert_array_equal(rows.get("q"), np.column_stack([np.arange(5.0), 2 * np.arange(5.0)]))

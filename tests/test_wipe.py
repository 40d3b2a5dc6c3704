"""The wipe scenario in MuJoCo: what hybrid force/motion control must show, against impedance pressing.

Five runs of the default scenario (touch down, ramp, two laps of the lab's circle, r = 0.10 m at
0.25 Hz, lift off), each simulated once per session and shared by the tests, the CLI tests and
the example's test:

* hybrid at 10 N and at 20 N: normal-force RMSE under 10 % of the target (from 1 s after the
  target is reached to the end of the laps), peak force under twice the target over the whole run
  (touch-down included), in-plane path error under 5 mm rms over the laps, never out of contact
  during the laps, the flange sensor within 1 % of MuJoCo's contact forces, torque limits held,
  no QP failure, nothing but the pad touching anything;
* impedance pressing at 10 N on the exact table, and both controllers on a table 2 mm lower than
  the controllers believe: impedance pressing holds the force worse than the hybrid task,
  by a factor stated in the assertions (measured: 4.4 x on the exact table, the pad's compliance
  it does not know of; 60 x with the 2 mm error, which the hybrid task does not see).

Then ``wbc wipe`` (its JSON keys, its log, its one-line refusals) and ``examples/hybrid_wipe.py``.
"""

from __future__ import annotations

import contextlib
import importlib.util
import io
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from helpers import call_cli
from matplotlib.image import imread

from wbc import TaskDefinitionError
from wbc.apps import wipe
from wbc.robots import PANDA_TORQUE_RATE

pytestmark = pytest.mark.slow

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
_RUN = wipe.run_wipe
_LOGS: dict[wipe.WipeScenario, wipe.WipeLog] = {}


def cached_run(scenario=None, scene=None, progress=None, hooks=()):
    """``wbc.apps.wipe.run_wipe`` with every default-scene run simulated once per session.

    The command's hooks (its Ctrl-C stop, which never fires here) are left out of a cached run.
    """
    scenario = scenario or wipe.WipeScenario()
    if scene is not None:
        return _RUN(scenario, scene, progress, hooks)
    if scenario not in _LOGS:
        _LOGS[scenario] = _RUN(scenario)
    return _LOGS[scenario]


def log_of(**kwargs) -> wipe.WipeLog:
    return cached_run(wipe.WipeScenario(**kwargs))


@pytest.fixture
def cached(monkeypatch):
    monkeypatch.setattr(wipe, "run_wipe", cached_run)


# --- what hybrid control must show ----------------------------------------------------------


#: Measured (``wbc wipe --force F --json``; the ramp's RMSE from the log): force RMSE over the
#: laps, in-plane path error rms, force RMSE during the 0.5 s ramp to the target [N, m, N].
HYBRID_MEASURED = {
    10.0: {"force_rmse_n": 0.05244, "path_err_rms_m": 0.001954, "ramp_rmse_n": 0.07084},
    20.0: {"force_rmse_n": 0.10472, "path_err_rms_m": 0.003910, "ramp_rmse_n": 0.07901},
}
#: 20 % around each: the runs are deterministic (two runs agree to the printed digits), and the
#: figures are small differences of large forces, which another CPU's round-off could move by a
#: few per cent. The ramp is where the force error is largest and where the proportional term
#: acts (along the laps the target is constant and the integral holds it): flipping that term's
#: sign moves the ramp's RMSE by +53 % and the laps' by 0.2 %.
HYBRID_BAND = 0.20


def ramp_rmse(log) -> float:
    """Normal-force RMSE from the contact to the end of the force ramp [N]."""
    error = -log.contact_wrench[:, 2] - log.force_target
    ramp = (log.t >= log.events["ramp"]) & (log.t < log.events["dwell"])
    return float(np.sqrt(np.mean(error[ramp] ** 2)))


@pytest.mark.parametrize("force", [10.0, 20.0])
def test_hybrid_holds_the_force_and_the_path(force):
    log = log_of(force=force)
    m = log.metrics()
    assert m["force_target_n"] == force
    figures = {"force_rmse_n": m["force_rmse_n"], "path_err_rms_m": m["path_err_rms_m"], "ramp_rmse_n": ramp_rmse(log)}
    for key, expected in HYBRID_MEASURED[force].items():
        assert figures[key] == pytest.approx(expected, rel=HYBRID_BAND), (
            f"{key} = {figures[key]:.5g} at {force:g} N, measured {expected:.5g}"
        )
    # The touch-down and the ramp overshoot the target by 1.9 % (10 N) and 1.6 % (20 N).
    assert m["force_max_n"] < 1.05 * force, f"peak {m['force_max_n']:.2f} N (t = {m['force_max_t_s']:.3f} s)"
    assert m["contact_lost_s"] == 0.0
    assert m["contact_lost_pressing_s"] == 0.0, "no loss of contact from the touch-down to the unload"
    assert m["laps"] == 2
    lw = m["laps_window_s"]
    assert lw[1] - lw[0] == pytest.approx(8.0, abs=2e-3), "two laps at 0.25 Hz"


@pytest.mark.parametrize(
    "kwargs",
    [
        {"force": 10.0}, {"force": 20.0}, {"force": 10.0, "controller": "impedance"},
        {"force": 10.0, "controller": "impedance", "surface_error": 0.002},
        {"force": 10.0, "surface_error": 0.002},
    ],
    ids=["hybrid10", "hybrid20", "impedance10", "impedance10-off", "hybrid10-off"],
)
def test_limits_sensor_and_contacts(kwargs):
    log = log_of(**kwargs)
    m = log.metrics()
    assert m["qp_failures"] == 0
    assert m["tau_over_limit_steps"] == 0
    assert np.all(np.abs(log.tau) <= log.tau_limit + 1e-9), "commanded torques within the limits"
    assert np.all(np.abs(log.tau_applied) <= log.tau_limit + 1e-9)
    # The Panda's torque-rate limit holds through the touch-down and the whole run.
    rate = np.abs(np.diff(log.tau, axis=0)) / np.diff(log.t)[:, None]
    assert rate.max() <= PANDA_TORQUE_RATE * (1 + 1e-9), (
        f"torque rate {rate.max():.1f} N·m/s at t = {log.t[1 + np.argmax(rate.max(axis=1))]:.3f} s"
    )
    assert m["other_contacts_steps"] == 0, "only the pad may touch the table (or anything)"
    assert m["sensor_rel_err"] < 0.01, f"sensor vs mj_contactForce: {m['sensor_rel_err']:.2e}"
    # The phases ran in order, the lift-off ended in the air.
    names = [wipe.PHASES[i] for i in np.unique(log.phase)]
    assert names == list(wipe.PHASES)
    assert log.contacts[-1] == 0 and log.tip[-1, 2] > log.table_height + 0.01


def test_touch_down_is_gentle():
    for force in (10.0, 20.0):
        log = log_of(force=force)
        first = log.window(log.events["ramp"], log.events["ramp"] + 0.2)
        assert np.max(log.normal_force[first]) < force, "the touch-down impact stays below the target"


def test_impedance_pressing_holds_the_force_worse():
    hybrid = log_of(force=10.0).metrics()["force_rmse_n"]
    impedance = log_of(force=10.0, controller="impedance").metrics()["force_rmse_n"]
    # Exact table: the spring's depth F/K ignores the pad's 0.16 mm of compliance (K x 0.16 mm = 0.25 N).
    assert impedance > 2.0 * hybrid, f"exact table: impedance {impedance:.3f} N vs hybrid {hybrid:.3f} N"
    hybrid_off = log_of(force=10.0, surface_error=0.002).metrics()
    impedance_off = log_of(force=10.0, controller="impedance", surface_error=0.002).metrics()
    # 2 mm too shallow: the spring presses K x 2 mm = 3 N less; the hybrid task measures the force.
    assert impedance_off["force_rmse_n"] > 0.2 * 10.0
    assert impedance_off["force_mean_n"] == pytest.approx(10.0 - 1500.0 * 0.002, abs=0.5)
    assert impedance_off["force_rmse_n"] > 20.0 * hybrid_off["force_rmse_n"]
    assert hybrid_off["force_rmse_n"] == pytest.approx(hybrid, rel=0.1), "the hybrid task ignores the error"


def test_scenario_refuses_bad_input():
    bad = ((-1.0, "> 0"), (float("nan"), "finite"), (0.0, "> 0"), (0.5, r"\(1, 50\]"), (80.0, "50"))
    for force, match in bad:
        with pytest.raises(TaskDefinitionError, match=match):
            wipe.WipeScenario(force=force)
    with pytest.raises(TaskDefinitionError, match="controller"):
        wipe.WipeScenario(controller="pid")
    with pytest.raises(TaskDefinitionError, match="laps"):
        wipe.WipeScenario(laps=0)
    with pytest.raises(TaskDefinitionError, match="surface_error"):
        wipe.WipeScenario(surface_error=0.1)


# --- wbc wipe -------------------------------------------------------------------------------

REQUIRED_KEYS = {
    "force_target_n", "force_rmse_n", "force_max_n", "path_err_rms_m", "contact_lost_s",
    "max_abs_tau_nm", "tau_limit_nm", "tau_over_limit_steps", "qp_failures", "controller",
}


def test_cli_json_and_log(cached, capsys, tmp_path):
    path = tmp_path / "wipe.npz"
    code, out, err = call_cli(["wipe", "--json", "--log", str(path)], capsys)
    assert code == 0, err
    report = json.loads(out)
    assert set(report) >= REQUIRED_KEYS, f"missing {sorted(REQUIRED_KEYS - set(report))}"
    expected = log_of(force=10.0).metrics()
    for key in ("force_rmse_n", "force_max_n", "path_err_rms_m", "contact_lost_s"):
        assert report[key] == pytest.approx(expected[key], rel=1e-12)
    assert report["controller"] == "hybrid" and report["force_target_n"] == 10.0
    with np.load(path) as data:
        n = len(data["t"])
        assert data["contact_wrench"].shape == (n, 6) and data["tau"].shape == (n, 7)
        meta = json.loads(str(data["meta"]))
        assert meta["scenario"]["force"] == 10.0 and meta["metrics"]["force_rmse_n"] == report["force_rmse_n"]


def test_cli_summary_for_impedance(cached, capsys):
    code, out, err = call_cli(["wipe", "--controller", "impedance"], capsys)
    assert code == 0, err
    assert "impedance wipe at 10 N" in out and "normal force RMSE" in out and "QP failures" in out


@pytest.mark.parametrize(
    ("argv", "fragment"),
    [
        (["--force", "-5"], "must be > 0"),
        (["--force", "nan"], "must be finite"),
        (["--force", "0.5"], "force must lie in"),
        (["--force", "abc"], "not a number"),
        (["--laps", "0"], "must be >= 1"),
        (["--controller", "pid"], "invalid choice"),
        (["--log", "run.txt"], ".npz"),
        (["--surface-error", "0.5"], "surface_error"),
    ],
)
def test_cli_refuses_bad_input_in_one_line(capsys, argv, fragment):
    code, out, err = call_cli(["wipe", *argv], capsys)
    assert code == 2
    assert out == ""
    assert fragment in err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err


def test_cli_refusal_has_no_traceback_as_a_process():
    result = subprocess.run(
        [sys.executable, "-m", "wbc.apps.cli", "wipe", "--force", "-10"],
        capture_output=True, text=True, check=False,
    )
    assert result.returncode == 2
    assert "Traceback" not in result.stderr and "--force" in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1


def test_cli_constants_match_the_scenario():
    from wbc.apps.cli import wipe as cli_wipe

    assert cli_wipe.CONTROLLERS == wipe.CONTROLLERS
    assert cli_wipe.MAX_FORCE == wipe.MAX_FORCE


# --- examples/hybrid_wipe.py ----------------------------------------------------------------


def test_example_writes_the_figure_and_the_numbers(cached, tmp_path):
    spec = importlib.util.spec_from_file_location("hybrid_wipe", EXAMPLES / "hybrid_wipe.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert module.main(["--headless", "--out-dir", str(tmp_path)]) == 0
    out = buffer.getvalue()
    image = imread(tmp_path / "hybrid_wipe.png")
    assert image.shape[0] > 500 and image.shape[1] > 800
    assert "impedance pressing's force RMSE is" in out
    rmse = log_of(force=10.0).metrics()["force_rmse_n"]
    assert f"{rmse:.3f}" in out

"""The ``wbc push`` command line: its JSON report, its log file, and its refusals.

Runs are 4.5 s of simulated time so that the default push window (3 s to 4 s)
lies inside. Timing figures are only checked to be finite and positive.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest
from helpers import call_cli

DURATION = "4.5"
N_STEPS = 4500  # 4.5 s at the default 1 ms step

NUMBER_KEYS = (
    "kp", "peak_disp_m", "peak_force_n", "mean_err_m", "joint_limit_violation_rad",
    "step_us_p50", "step_us_p99", "qp_failures",
)
TORQUE_KEYS = ("max_abs_tau_nm", "tau_limit_nm")
REQUIRED_KEYS = {"controller", *NUMBER_KEYS, *TORQUE_KEYS}

LOG_ARRAYS = {
    "t": (N_STEPS,), "q": (N_STEPS, 7), "qd": (N_STEPS, 7), "tau": (N_STEPS, 7), "x": (N_STEPS, 3),
    "x_des": (N_STEPS, 3), "task_force": (N_STEPS, 3), "sensor_wrench": (N_STEPS, 6),
    "compute_us": (N_STEPS,),
}


def check_report(report, kp=1500.0):
    missing = REQUIRED_KEYS - set(report)
    assert not missing, f"--json report lacks {sorted(missing)}; has {sorted(report)}"
    assert report["controller"] == "jt"
    assert report["kp"] == pytest.approx(kp, rel=1e-12)
    for key in NUMBER_KEYS:
        value = report[key]
        assert isinstance(value, (int, float)) and not isinstance(value, bool), f"{key} = {value!r}"
        assert math.isfinite(value), f"{key} = {value} is not finite"
    for key in TORQUE_KEYS:
        values = report[key]
        assert isinstance(values, list) and len(values) == 7, f"{key} = {values!r}"
        assert all(math.isfinite(x) and x >= 0.0 for x in values), f"{key} = {values}"
    assert report["tau_limit_nm"] == pytest.approx([87.0] * 4 + [12.0] * 3)
    assert report["peak_disp_m"] > 0.0, "the push window lies inside the run: the flange must move"
    assert report["peak_force_n"] > 0.0
    assert report["mean_err_m"] >= 0.0
    assert report["joint_limit_violation_rad"] >= 0.0
    assert report["qp_failures"] == 0, "the J^T law has no QP"
    assert report["step_us_p50"] > 0.0
    assert report["step_us_p99"] > 0.0


@pytest.mark.slow
def test_json_report_and_log_in_process(capsys, tmp_path):
    path = tmp_path / "logs" / "out.npz"
    code, out, err = call_cli(["push", "--duration", DURATION, "--json", "--log", str(path)], capsys)
    assert code == 0, err
    assert "Traceback" not in err
    lines = out.strip().splitlines()
    assert len(lines) == 1, f"--json must print exactly one line, got:\n{out}"
    report = json.loads(lines[0])
    assert isinstance(report, dict)
    check_report(report)

    assert path.is_file(), "--log must write the file (creating its folder)"
    with np.load(path) as log:
        for name, shape in LOG_ARRAYS.items():
            assert name in log.files, f"{name} missing from the log; has {log.files}"
            assert log[name].shape == shape, f"{name}: shape {log[name].shape}, expected {shape}"
            assert np.all(np.isfinite(log[name])), f"{name} has non-finite entries"
        np.testing.assert_allclose(log["t"], np.arange(N_STEPS) * 1e-3, rtol=0, atol=1e-12, err_msg="t")
        assert np.all(log["compute_us"] > 0.0)
        np.testing.assert_allclose(
            np.max(np.abs(log["tau"]), axis=0), report["max_abs_tau_nm"], rtol=1e-12,
            err_msg="the log and the report disagree",
        )


@pytest.mark.slow
def test_text_summary(capsys):
    code, out, err = call_cli(["push", "--duration", DURATION, "--kp", "800"], capsys)
    assert code == 0, err
    assert "jt at Kp = 800 N/m" in out
    assert "peak displacement" in out
    assert "Traceback" not in err


@pytest.mark.parametrize("command", ["push", "bench", "run", "soak", "sweep", "wipe"])
def test_stiffness_is_the_option_and_kp_its_older_name(command):
    """One gain vocabulary (docs/gains.md): the Cartesian stiffness in N/m is --stiffness; --kp still parses to it."""
    from wbc.apps.cli import build_parser

    parser = build_parser()
    value = "700:900:3" if command == "sweep" else "700"
    head = [command, "--mujoco"] if command == "run" else [command]
    new = vars(parser.parse_args([*head, "--stiffness", value]))
    old = vars(parser.parse_args([*head, "--kp", value]))
    assert new == old
    parsed = new["stiffness" if command == "wipe" else "kp"]
    assert parsed == (value if command == "sweep" else 700.0)


@pytest.mark.slow
def test_json_report_via_subprocess(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "wbc.apps.cli", "push", "--duration", DURATION, "--kp", "1000", "--json"],
        capture_output=True, text=True, cwd=tmp_path, timeout=120, check=False,
    )
    assert proc.returncode == 0, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stdout.strip().splitlines()
    assert len(lines) == 1, f"--json must print exactly one line, got:\n{proc.stdout}"
    check_report(json.loads(lines[0]), kp=1000.0)


BAD_INPUTS = [
    (["--kp", "nan"], "--kp"),
    (["--kp", "inf"], "--kp"),
    (["--kp", "-5"], "--kp"),
    (["--kp", "0"], "--kp"),
    (["--kp", "stiff"], "--kp"),
    (["--duration", "0"], "--duration"),
    (["--duration", "-1"], "--duration"),
    (["--push-duration", "-1"], "--push-duration"),
    (["--push-start", "nan"], "--push-start"),
    (["--push-force", "inf"], "--push-force"),
    (["--controller", "foo"], "--controller"),
    (["--center", "1", "2"], "--center"),
    (["--center", "1", "2", "nan"], "--center"),
    (["--radius", "-0.1"], "--radius"),
    (["--frequency", "nan"], "--frequency"),
    (["--log", "out.txt"], "--log"),
    (["--push-direction", "0", "0", "0"], "--push-direction"),
]


@pytest.mark.parametrize(("args", "option"), BAD_INPUTS, ids=[" ".join(a) for a, _ in BAD_INPUTS])
def test_bad_input_is_refused_in_one_line(capsys, tmp_path, monkeypatch, args, option):
    monkeypatch.chdir(tmp_path)
    code, out, err = call_cli(["push", "--duration", DURATION, *args], capsys)
    assert code not in (0, None), f"{args} accepted"
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got:\n{err}"
    assert option in lines[0], f"the error does not name {option}: {lines[0]}"
    assert out == "", f"nothing should be printed on stdout: {out}"
    assert list(tmp_path.iterdir()) == [], "a refused run must not write files"


def test_bad_input_via_subprocess(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "wbc.apps.cli", "push", "--kp", "nan"],
        capture_output=True, text=True, cwd=tmp_path, timeout=120, check=False,
    )
    assert proc.returncode != 0
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "--kp" in lines[0], proc.stderr
    assert proc.stdout == ""


def test_missing_subcommand_is_refused(capsys):
    code, _, err = call_cli([], capsys)
    assert code not in (0, None)
    assert "Traceback" not in err
    assert len(err.strip().splitlines()) == 1, err

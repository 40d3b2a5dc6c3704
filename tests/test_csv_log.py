"""``--log FILE.csv``: one row per step, named columns, the log's own numbers."""

from __future__ import annotations

import csv

import numpy as np
import pytest

from wbc.baselines import JTImpedance
from wbc.apps.cli import main
from wbc.exceptions import TaskDefinitionError
from wbc.apps.scenario import Push, Scenario, run
from wbc.trajectory import Circle


@pytest.fixture(scope="module")
def log(robot):
    push = Push(force=(0.0, 20.0, 0.0), start=0.3, duration=0.2)
    return run(robot, JTImpedance(robot, Circle(), stiffness=1000.0), Scenario(push=push, duration=0.8))


def read(path):
    with path.open(newline="") as stream:
        rows = list(csv.reader(stream))
    header, body = rows[0], np.array(rows[1:], dtype=float)
    return header, {name: body[:, i] for i, name in enumerate(header)}


def test_csv_columns_hold_the_log(log, tmp_path):
    path = log.save(tmp_path / "sub" / "run.csv")
    header, columns = read(path)
    expected = ["t", *(f"q{j}" for j in range(7)), *(f"qd{j}" for j in range(7)), *(f"tau{j}" for j in range(7)),
                *(f"tau_applied{j}" for j in range(7)), "x", "y", "z", "vx", "vy", "vz", "x_des", "y_des", "z_des",
                "vx_des", "vy_des", "vz_des", "error", "task_force_x", "task_force_y", "task_force_z",
                "push_force_x", "push_force_y", "push_force_z", "sensor_force_x", "sensor_force_y",
                "sensor_force_z", "sensor_torque_x", "sensor_torque_y", "sensor_torque_z", "compute_us"]
    assert header == expected
    assert len(columns["t"]) == len(log.t) == 800
    np.testing.assert_allclose(columns["t"], log.t, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(columns["q3"], log.q[:, 3], rtol=1e-9)
    np.testing.assert_allclose(columns["tau1"], log.tau[:, 1], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(np.c_[columns["x"], columns["y"], columns["z"]], log.x, rtol=1e-9)
    np.testing.assert_allclose(columns["sensor_torque_z"], log.sensor_wrench[:, 5], rtol=1e-9, atol=1e-12)
    # error is |x - x_d| of the written columns, and the push is on exactly in its window
    x = np.c_[columns["x"], columns["y"], columns["z"]]
    x_des = np.c_[columns["x_des"], columns["y_des"], columns["z_des"]]
    np.testing.assert_allclose(columns["error"], np.linalg.norm(x - x_des, axis=1), rtol=1e-8, atol=1e-12)
    on = (log.t >= 0.3) & (log.t < 0.5)
    np.testing.assert_array_equal(columns["push_force_y"], np.where(on, 20.0, 0.0))
    assert np.all(columns["push_force_x"] == 0.0)


def test_save_refuses_other_extensions(log, tmp_path):
    with pytest.raises(TaskDefinitionError, match=r"log path must end in \.npz or \.csv, got '.*run\.txt'"):
        log.save(tmp_path / "run.txt")


def test_cli_writes_a_csv_log(capsys, tmp_path):
    path = tmp_path / "run.csv"
    code = main(["push", "--duration", "0.5", "--push-start", "0.2", "--push-duration", "0.1", "--log", str(path)])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert f"log written to {path}" in out
    header, columns = read(path)
    assert len(columns["t"]) == 500 and header[0] == "t" and "push_force_x" in header
    t, push = columns["t"], columns["push_force_x"]
    inside, outside = (t > 0.2 + 1e-9) & (t < 0.3 - 1e-9), (t < 0.2 - 1e-9) | (t > 0.3 + 1e-9)
    assert np.all(push[inside] == 30.0) and np.all(push[outside] == 0.0)  # the ends: as float's k * dt falls


def test_cli_refuses_another_log_extension(capsys, tmp_path):
    try:
        code = main(["push", "--log", str(tmp_path / "run.txt")])
    except SystemExit as exit_:
        code = exit_.code
    out, err = capsys.readouterr()
    assert code == 2 and out == ""
    assert err.strip().splitlines() == [f"wbc push: error: --log must name a .npz or .csv file, got '{tmp_path}/run.txt'"]

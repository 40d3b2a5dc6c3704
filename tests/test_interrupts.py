"""Ctrl-C and a closed pipe on a real ``wbc push`` process: no traceback, the run's log kept.

The SIGINT tests start an hour-long run, wait for its first progress line on
stderr (the loop has started), interrupt it, and read the log it wrote.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
from pathlib import Path

import numpy as np
import pytest
from helpers import close_pipes

import wbc
from wbc.apps.cli._common import INTERRUPTED

WBC = [sys.executable, "-m", "wbc.apps.cli"]
#: The child imports the wbc these tests import, whatever the working folder.
ENV = {**os.environ, "PYTHONPATH": os.pathsep.join(
    [str(Path(wbc.__file__).resolve().parents[1]), *filter(None, [os.environ.get("PYTHONPATH")])])}


def _interrupt_after_progress(argv, cwd, lines=2):
    proc = subprocess.Popen([*WBC, *argv], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=ENV)
    seen = []
    watchdog = threading.Timer(300.0, proc.kill)  # a run that never reports progress must not hang the suite
    watchdog.start()
    try:
        while len(seen) < lines:  # the first line comes at the first step, the next a few seconds later
            line = proc.stderr.readline()
            assert line, f"the run ended before reporting progress: {proc.wait()} {''.join(seen)}"
            seen.append(line)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        watchdog.cancel()
        close_pipes(proc)
    return proc.returncode, out, "".join(seen) + err


@pytest.mark.slow
def test_ctrl_c_stops_at_the_next_step_prints_the_summary_and_keeps_the_log(tmp_path):
    code, out, err = _interrupt_after_progress(["push", "--duration", "3600", "--log", "run.npz"], tmp_path)
    assert code == INTERRUPTED, err
    assert "Traceback" not in err
    assert "KeyboardInterrupt" not in err
    assert "interrupted at t = " in out, out
    assert "log written to run.npz" in out
    with np.load(tmp_path / "run.npz") as log:
        t = log["t"]
        meta = json.loads(str(log["meta"]))
        assert t.size > 1000, "the run had started: the log keeps its steps"
        np.testing.assert_allclose(np.diff(t), 1e-3, rtol=1e-9, err_msg="every step up to the stop, none skipped")
        for name in ("q", "tau", "x"):
            assert log[name].shape[0] == t.size
            assert np.all(np.isfinite(log[name]))
    assert meta["stopped_at_s"] == pytest.approx(t.size * 1e-3)
    assert meta["metrics"]["steps"] == t.size
    assert f"interrupted at t = {meta['stopped_at_s']:g} s of 3600 s" in out


@pytest.mark.slow
def test_ctrl_c_with_json_and_a_csv_log(tmp_path):
    code, out, err = _interrupt_after_progress(
        ["push", "--duration", "3600", "--json", "--log", "run.csv"], tmp_path)
    assert code == INTERRUPTED, err
    assert "Traceback" not in err
    lines = out.strip().splitlines()
    assert len(lines) == 1, out
    report = json.loads(lines[0])
    rows = np.loadtxt(tmp_path / "run.csv", delimiter=",", skiprows=1)
    assert rows.shape[0] == report["steps"]
    assert report["interrupted_at_s"] == pytest.approx(report["steps"] * report["dt_s"])
    assert report["peak_disp_m"] > 0.0, "the run passed the push at 3 s before the interrupt"


def test_a_closed_stdout_ends_quietly(tmp_path):
    proc = subprocess.Popen([*WBC, "push", "--duration", "0.02"], cwd=tmp_path, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env=ENV)
    proc.stdout.close()  # the reader left before the summary
    with proc.stderr:
        err = proc.stderr.read()
    proc.wait(timeout=120)
    assert "Traceback" not in err
    assert "BrokenPipe" not in err
    assert err == "", err
    assert proc.returncode == 141


def test_head_of_the_summary_in_a_shell_pipeline(tmp_path):
    command = " ".join([*WBC, "push", "--duration", "0.02"]) + " | head -1"
    proc = subprocess.run(["bash", "-o", "pipefail", "-c", command], cwd=tmp_path, capture_output=True,
                          text=True, timeout=120, check=False, env=ENV)
    assert proc.stdout.startswith("jt at Kp = 1500 N/m"), proc.stdout
    assert len(proc.stdout.splitlines()) == 1
    assert "Traceback" not in proc.stderr
    assert proc.stderr == "", proc.stderr


@pytest.mark.slow
def test_ctrl_c_stops_a_soak_and_keeps_its_log(tmp_path):
    code, out, err = _interrupt_after_progress(["soak", "--duration", "600", "--json", "--log", "soak.npz"],
                                               tmp_path)
    assert code == INTERRUPTED, err
    assert "Traceback" not in err
    report = json.loads(out.strip().splitlines()[-1])
    with np.load(tmp_path / "soak.npz") as log:
        assert log["t"].size == report["steps"] > 0
        np.testing.assert_allclose(np.diff(log["t"]), report["dt_s"], rtol=1e-9)
    assert report["interrupted_at_s"] == pytest.approx(report["steps"] * report["dt_s"])


def _interrupt_when(argv, cwd, seen_enough):
    """Start ``wbc argv``, read stderr until ``seen_enough(lines)``, send SIGINT, return (code, out, err)."""
    proc = subprocess.Popen([*WBC, *argv], cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=ENV)
    seen = []
    watchdog = threading.Timer(300.0, proc.kill)
    watchdog.start()
    try:
        while not seen_enough(seen):
            line = proc.stderr.readline()
            assert line, f"the command ended before it was interrupted: {proc.wait()} {''.join(seen)}"
            seen.append(line)
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=120)
    finally:
        watchdog.cancel()
        close_pipes(proc)
    return proc.returncode, out, "".join(seen) + err


SWEEP = ["sweep", "--kp", "200:2000:12", "--push-start", "1.5", "--push-duration", "0.5", "--out", "out"]


@pytest.mark.slow
@pytest.mark.parametrize("workers", ["1", "2"])
def test_ctrl_c_stops_a_sweep_at_the_next_point_and_keeps_what_ran(tmp_path, workers):
    code, out, err = _interrupt_when([*SWEEP, "--workers", workers], tmp_path,
                                     lambda lines: any(" points, " in line for line in lines))
    assert code == INTERRUPTED, err
    assert "Traceback" not in err
    assert "KeyboardInterrupt" not in err
    first = out.splitlines()[0]
    done = int(first.split()[0])
    assert 1 <= done < 12, first
    assert f"{done} points of 12, interrupted, 0 failed; wrote out/sweep.csv and out/sweep.png" == first
    assert f"wbc sweep: interrupted after {done} of 12 points" in err
    rows = (tmp_path / "out" / "sweep.csv").read_text().strip().splitlines()
    assert len(rows) == 1 + done, "a row per point that ran, and only those"
    assert (tmp_path / "out" / "sweep.png").stat().st_size > 0
    assert len(out.strip().splitlines()) == 2 + done, "the summary table of what ran"


@pytest.mark.slow
def test_ctrl_c_stops_a_wipe_and_prints_what_ran(tmp_path):
    code, out, err = _interrupt_when(["wipe", "--laps", "20", "--json", "--log", "wipe.npz"], tmp_path,
                                     lambda lines: len(lines) >= 2)
    assert code == INTERRUPTED, err
    assert "Traceback" not in err
    report = json.loads(out)
    assert report["steps"] > 0
    assert report["interrupted_at_s"] == pytest.approx(report["steps"] * 1e-3)
    assert f"wbc wipe: interrupted at t = {report['interrupted_at_s']:g} s in the {report['phase_reached']} phase" \
        in err
    with np.load(tmp_path / "wipe.npz") as log:
        assert log["t"].size == report["steps"]
        np.testing.assert_allclose(np.diff(log["t"]), 1e-3, rtol=1e-9)


@pytest.mark.slow
def test_ctrl_c_stops_a_bench_after_the_run_under_way_and_prints_its_table(tmp_path):
    argv = ["bench", "--stacks", "jt", "impedance", "osc", "--solvers", "proxsuite", "--steps", "3000", "--out", "b"]
    code, out, err = _interrupt_when(argv, tmp_path, lambda lines: any("wbc bench [" in line for line in lines))
    assert code == INTERRUPTED, err
    assert "Traceback" not in err
    line = next(line for line in err.splitlines() if line.startswith("wbc bench: interrupted after "))
    done, planned = int(line.split()[4]), int(line.split()[6])
    assert 1 <= done < planned, line
    assert f"Interrupted (Ctrl-C) after {done} of {planned} runs" in out
    table = [row for row in out.splitlines() if row.startswith("| ") and not row.startswith("| stack")
             and not row.startswith("| ---")]
    assert len(table) == done, out
    saved = json.loads((tmp_path / "b" / "bench.json").read_text())
    assert saved["interrupted"] == {"runs_done": done, "runs_planned": planned}
    assert len(saved["rows"]) == done

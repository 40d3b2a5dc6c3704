"""A reference or callback that fails mid-run, in the soak, the wipe and the live viewer.

As in ``wbc push`` (``tests/test_preflight.py``): the run stops cleanly at the
failing step (``RunAborted``: the time and the cause), its log keeps every step
before it, and the command prints one line on stderr, the figures of what ran,
and exits 1; a reference that returns NaN is refused by the QP and the
fallback chain gives the torque, or, for a closed-form law in the viewer, the
session stops with the time.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import call_cli

from wbc import stacks
from wbc.apps import soak, viewer, wipe
from wbc.apps.scenario import Push, RunAborted
from wbc.trajectory import Circle

AT = 0.05  # [s]


class _Failing:
    """A reference that is ``base`` until ``at`` [s], then raises, or returns NaN."""

    def __init__(self, base, at=AT, nan=False):
        self.base, self.at, self.nan = base, at, nan

    def __call__(self, t):
        if t >= self.at - 1e-12:
            if self.nan:
                return np.full(3, np.nan), np.zeros(3), np.zeros(3)
            msg = "the planner lost its map"
            raise RuntimeError(msg)
        return self.base(t)


def _fail_from(cls, monkeypatch, at=AT):
    """Make ``cls.__call__`` (a reference class the command builds) raise from ``at`` [s]."""
    original = cls.__call__

    def failing(self, t):
        if t >= at - 1e-12:
            msg = "the planner lost its map"
            raise RuntimeError(msg)
        return original(self, t)

    monkeypatch.setattr(cls, "__call__", failing)


def _one_line(err):
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err
    return lines[0]


# --- the soak ---------------------------------------------------------------------


def test_a_soak_reference_that_raises_stops_the_run_and_keeps_its_steps(robot):
    schedule = soak.SoakSchedule(0.2)
    reference = _Failing(schedule.reference(robot.circle))
    controller = stacks.controller("impedance", robot, reference)
    with pytest.raises(RunAborted, match=r"raised at t = 0\.05 s .*RuntimeError: the planner lost its map") as info:
        soak.run_soak(robot, controller, schedule, reference.base)
    log = info.value.log
    assert isinstance(log, soak.SoakLog)
    assert info.value.t == pytest.approx(AT)
    assert len(log.t) == round(AT / robot.dt), "every step before the failing one"
    assert np.all(np.isfinite(log.tau))
    assert "at t = 0.05 s" in log.meta["error"]
    assert log.metrics()["steps"] == len(log.t)


def test_a_soak_reference_that_returns_nan_falls_back_and_runs_on(robot):
    schedule = soak.SoakSchedule(0.08)
    reference = _Failing(schedule.reference(robot.circle), nan=True)
    controller = stacks.controller("impedance", robot, reference)
    log = soak.run_soak(robot, controller, schedule, reference.base)
    assert len(log.t) == 80
    assert np.all(np.isfinite(log.tau))
    assert sum(log.fallbacks.values()) >= 30, "every step from the NaN on is the fallback chain's"
    assert log.metrics()["nan_steps"] == 0


def test_wbc_soak_reports_a_failing_reference_in_one_line_and_writes_the_log(capsys, tmp_path, monkeypatch):
    _fail_from(soak.JumpingReference, monkeypatch)
    path = tmp_path / "soak.npz"
    code, out, err = call_cli(["soak", "--duration", "0.2", "--log", str(path)], capsys)
    assert code == 1
    line = _one_line(err)
    assert line.startswith("wbc soak: error: the controller 'impedance' raised at t = 0.05 s (step 50)")
    assert "RuntimeError: the planner lost its map" in line
    assert "stopped by an error at t = 0.05 s" in out
    assert "log written to" in out
    with np.load(path) as saved:
        assert saved["t"].size == 50
        assert "at t = 0.05 s" in json.loads(str(saved["meta"]))["error"]


def test_wbc_soak_json_says_the_error(capsys, monkeypatch):
    _fail_from(soak.JumpingReference, monkeypatch)
    code, out, err = call_cli(["soak", "--duration", "0.2", "--json"], capsys)
    assert code == 1
    report = json.loads(out)
    assert report["steps"] == 50
    assert "raised at t = 0.05 s" in report["error"]
    assert _one_line(err).startswith("wbc soak: error:")


# --- the wipe ---------------------------------------------------------------------


def test_a_wipe_progress_callback_that_raises_stops_the_run_and_keeps_its_steps():
    def progress(phase, t):
        if phase == "approach":
            msg = "the operator's display is gone"
            raise OSError(msg)

    with pytest.raises(RunAborted, match=r"raised at t = .* s .*OSError: the operator's display is gone") as info:
        wipe.run_wipe(wipe.WipeScenario(laps=1), progress=progress)
    log = info.value.log
    assert isinstance(log, wipe.WipeLog)
    assert len(log.t) == round(info.value.t / float(log.t[1] - log.t[0])), "every step before the failing one"
    assert info.value.t > 0.0
    metrics = log.metrics()
    assert metrics["steps"] == len(log.t)
    assert metrics["t_contact_s"] is None, "no contact yet: the figure says so"
    assert metrics["error"].startswith(f"at t = {info.value.t:.6g} s: OSError")


def test_wbc_wipe_reports_a_failing_reference_in_one_line_and_writes_the_log(capsys, tmp_path, monkeypatch):
    _fail_from(wipe._Target, monkeypatch)
    path = tmp_path / "wipe.npz"
    code, out, err = call_cli(["wipe", "--laps", "1", "--log", str(path)], capsys)
    assert code == 1
    line = _one_line(err)
    assert line.startswith("wbc wipe: error: the controller 'hybrid' raised at t = 0.05 s (step 50)")
    assert "stopped by an error at t = 0.05 s in the settle phase (50 steps)" in out
    with np.load(path) as saved:
        assert saved["t"].size == 50
        meta = json.loads(str(saved["meta"]))
        assert meta["metrics"]["error"].startswith("at t = 0.05 s: RuntimeError")


# --- the live viewer --------------------------------------------------------------


def test_the_viewer_session_stops_on_a_reference_that_raises_and_logs_the_steps_before(robot, tmp_path):
    log = viewer.LiveLog(robot.nq, tmp_path / "live.csv")
    session = viewer.LiveSession(robot, "impedance", 1000.0, _Failing(Circle()), Push(start=10.0), log=log)
    session.advance(20)
    with pytest.raises(RunAborted, match=r"'impedance' raised at t = 0\.05 s \(step 50\): RuntimeError"):
        session.advance(100)
    assert len(log) == 50, "every step before the failing one"
    assert session.error.startswith("at t = 0.05 s: RuntimeError")
    with pytest.raises(RunAborted):
        session.advance(10)  # the session stays stopped
    assert len(log) == 50
    log.close()
    assert len((tmp_path / "live.csv").read_text().splitlines()) == 51


def test_the_viewer_session_stops_on_a_nan_torque_of_a_closed_form_law(robot):
    session = viewer.LiveSession(robot, "jt", 1000.0, _Failing(Circle(), nan=True), Push(start=10.0))
    with pytest.raises(RunAborted, match=r"'jt' raised at t = 0\.05 s .*not finite"):
        session.advance(100)
    assert session.time == pytest.approx(AT), "the NaN torque never reached the plant"
    assert np.all(np.isfinite(session.sim.observe()[0]))


def test_the_viewer_session_falls_back_on_a_nan_reference_with_a_qp_stack(robot):
    session = viewer.LiveSession(robot, "impedance", 1000.0, _Failing(Circle(), nan=True), Push(start=10.0))
    session.advance(80)
    assert session.error is None
    assert session.time == pytest.approx(0.08)
    assert sum(session.controller.fallbacks.values()) >= 30

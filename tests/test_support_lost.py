"""A floating base that loses its support says so once, when and why (``support_lost_at_s``), and logs no NaN force."""

from __future__ import annotations

import json

import numpy as np
import pytest

from wbc.apps.balance import Scenario, run
from wbc.apps.cli._common import json_safe
from wbc.apps.runner import support_lost
from wbc.controller import StepResult
from wbc.status import Rung


def _lines(text: str) -> list[str]:
    return [line for line in text.splitlines() if line.startswith("support lost")]


def test_a_go2_with_a_foot_switched_off_says_once_when_and_why_its_support_was_lost(capsys):
    """FL_foot's contact off, the CoM left over the four feet: the QP cannot hold the base and falls to the brake."""
    figures, log = run(Scenario(robot="go2", duration=1.2, contacts_off=("FL_foot",)))
    err = capsys.readouterr().err
    lost = figures["support_lost_at_s"]
    assert lost is not None and 0.5 < lost < 1.2
    lines = _lines(err)
    assert len(lines) == 1, err
    assert f"t = {lost:.4f} s" in lines[0] and "brake" in lines[0] and "found no solution" in lines[0]
    # The first brake step is the one named, and every force the log holds is a number.
    t = np.array(log.t)
    assert np.isclose(t[np.argmax(t >= lost - 1e-9)], lost)
    for forces in (log.qp_forces, np.array(log.qp_wrenches)[:, :, :3], log.mj_forces):  # a point foot has no moment
        assert np.all(np.isfinite(np.array(forces)))
    # The foot switched off carries none; the figures stay JSON.
    assert np.all(np.array(log.qp_forces)[:, 0] == 0.0)
    json.dumps(json_safe(figures), allow_nan=False)


def test_a_normal_balance_run_keeps_its_support(capsys):
    """``wbc balance --json``: ``support_lost_at_s`` is null and nothing is said."""
    from wbc.apps.cli import main

    assert main(["balance", "--robot", "go2", "--duration", "0.3", "--json"]) == 0
    out, err = capsys.readouterr()
    assert json.loads(out)["support_lost_at_s"] is None
    assert not _lines(err)


@pytest.mark.parametrize(
    ("rung", "fz", "seen"),
    [(Rung.QP, 10.0, None), (Rung.RELAXED, -1e-12, None), (Rung.RELAXED, -3.0, "negative normal force at A -3.0 N"),
     (Rung.BRAKE, 5.0, "the controller fell to the brake"),
     (Rung.BRAKE, -275.0, "held normal forces negative: A -275.0 N")],
)
def test_support_is_lost_on_the_brake_or_a_pulling_contact(rung, fz, seen):
    """The rule: the brake, or a normal force below -1e-6 N (a relaxed QP's rounding zero is not a pull)."""
    result = StepResult(np.zeros(12), None, rung, rung.value, reason="why",
                        forces={"A": np.array([0.0, 0.0, fz]), "B": np.array([0.0, 0.0, 40.0])})
    lost = support_lost(0.25, result)
    if seen is None:
        assert lost is None
    else:
        assert lost["t_s"] == 0.25 and seen in lost["why"] and lost["reason"] == "why" and lost["rung"] == rung.value


def test_a_driver_that_gives_its_controllers_result_is_watched_as_a_controller(capsys):
    """A walker's driver returns its QP's :class:`wbc.StepResult`: its brake is counted and loses the support once."""
    import wbc
    from wbc.apps.runner import Runner

    robot = wbc.go2()

    class Driver:
        def reset(self, *state):
            """Nothing to forget or start from (also its ``start(q, v)``)."""

        start = reset

        def __call__(self, q, v, t):
            rung = Rung.BRAKE if t > 1.5e-3 else Rung.QP
            return StepResult(np.zeros(robot.nv - 6), None, rung, rung.value, reason="no solution",
                              forces={"FL_foot": np.array([0.0, 0.0, 30.0])})

    runner = Runner(robot, Driver())
    runner.run(4)
    assert runner.fallbacks["brake"] == 2 and runner.support_lost_at == pytest.approx(2 * runner.dt)
    assert runner.support_lost["why"] == "the controller fell to the brake"
    assert len(_lines(capsys.readouterr().err)) == 1

"""The shipped command profile (``examples/go2_command_profile.csv``): gait and speed switches while moving (slow)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from wbc.apps.walk import Scenario, read_commands, run

PROFILE = Path(__file__).resolve().parent.parent / "examples" / "go2_command_profile.csv"


def test_the_profile_file_reads_as_its_rows():
    rows = read_commands(str(PROFILE))
    assert [r[4] for r in rows] == ["stand", "trot", "trot", "trot", "walk", "stand"]
    assert rows[2][1:4] == (0.3, 0.0, 1.0)  # the turn
    assert rows[3][1:4] == (0.0, 0.3, 0.0)  # sideways


@pytest.mark.slow
def test_the_go2_follows_the_command_profile_without_a_fall_or_a_torque_spike():
    rows = read_commands(str(PROFILE))
    figures, log = run(Scenario(commands=rows, duration=13.0))
    assert figures["fell"] is False
    assert figures["qp_failures"] == 0
    assert figures["max_abs_tau_nm"] <= figures["tau_limit_nm"] + 1e-9
    # The largest one-step torque change against each joint's limit, recomputed from the log (measured 0.167).
    tau, limit = np.array(log.tau), log.driver.walker.robot.tau_max
    share = np.abs(np.diff(tau, axis=0)) / limit
    assert share.max() == pytest.approx(figures["max_tau_step_ratio"])
    assert share.max() < 0.2, figures["max_tau_step_t_s"]
    # The gaits switched while moving, each at a cycle boundary of the gait before: stand -> trot -> walk -> stand.
    t = np.array(log.t)
    segments = log.driver.walker.schedule.segments
    for (start, before), (switch, _) in zip(segments, segments[1:], strict=False):
        cycles = (switch - start) / before.period
        assert abs(cycles - round(cycles)) < 1e-9, (switch, before.name)
    changes = [(s, g.name) for (_, b), (s, g) in zip(segments, segments[1:], strict=False) if g.name != b.name]
    assert [name for _, name in changes] == ["trot", "walk", "stand"]
    assert [s for s, _ in changes] == pytest.approx(figures["gait_switches_s"])
    switches = figures["gait_switches_s"]
    moving = np.linalg.norm(np.array(log.velocity)[:, :2], axis=1)
    k = np.searchsorted(t, switches[1])
    assert moving[k] > 0.1  # the trot -> walk switch happened at speed
    # Each segment's command tracked within 10 % (or 0.03 m/s, 0.1 rad/s) after a second to settle.
    velocity, commanded = np.array(log.velocity), np.array(log.commanded)
    for (t0, *_), (t1, *_) in zip(rows[1:], [*rows[2:], (13.0,)], strict=True):
        steady = (t >= t0 + 1.0) & (t < t1)
        mean, wanted = velocity[steady].mean(axis=0), commanded[steady].mean(axis=0)
        assert np.all(np.abs(mean - wanted) <= np.maximum(0.1 * np.abs(wanted), [0.03, 0.03, 0.1])), (t0, mean, wanted)

"""The soak: its random schedule, its recovery measure, and short runs of both stacks.

The recovery measure is checked on synthetic error curves whose answer is
known in closed form. The short runs (10 s of simulated time, one per stack,
through the command line) check the report's content: its keys, no NaN, no
torque over its limit, the torque rate within the stacks' limit, the push
count of the schedule, and the per-push records of the log.
"""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from wbc import TaskDefinitionError
from wbc.apps.cli import main
from wbc.apps.scenario import Push
from wbc.apps.soak import (
    BASELINE_WINDOW_S,
    FORCE_RANGE_N,
    GAP_RANGE_S,
    HOLD_S,
    JUMP_RADIUS_M,
    JUMP_SETTLE_S,
    PUSH_DURATION_RANGE_S,
    RECOVERY_TOLERANCE_M,
    RECOVERY_WINDOW_S,
    SETTLE_S,
    JumpingReference,
    SoakLog,
    SoakSchedule,
    TargetJump,
    push_load,
    push_recovery,
    random_schedule,
)
from wbc.trajectory import Circle

DT = 0.001
NAN = float("nan")

#: The public keys of ``wbc soak --json`` (the issue's interface).
PUBLIC_KEYS = {
    "pushes", "max_tau_over_limit_nm", "max_joint_over_range_rad", "nan_steps", "fallbacks",
    "recovered_within_2s", "max_tau_rate_nm_s",
}
EXTRA_KEYS = {
    "controller", "seed", "duration_s", "kp", "step_us_p50", "target_jumps", "recovery_pushes", "posture_stiffness",
    "overloading_pushes", "max_joint_over_range_within_capacity_rad",
}


# --- the recovery measure on synthetic errors --------------------------------------


def synthetic(push: Push, baseline: float, peak: float, tau: float, t_end: float = 12.0):
    """Error ``baseline`` before the push, ``peak`` during it, then ``baseline + (peak - baseline) e^{-s/tau}``."""
    t = np.arange(0.0, t_end, DT)
    e = np.full_like(t, baseline)
    e[(t >= push.start) & (t < push.end)] = peak
    after = t >= push.end
    e[after] = baseline + (peak - baseline) * np.exp(-(t[after] - push.end) / tau)
    return t, e


def crossing(baseline: float, peak: float, tau: float) -> float:
    """Closed-form time after the push's end at which the decay enters the 5 mm band."""
    return tau * math.log((peak - baseline) / RECOVERY_TOLERANCE_M)


@pytest.mark.parametrize(("peak", "tau"), [(0.030, 0.1), (0.080, 0.3), (0.040, 0.9)])
def test_recovery_time_of_an_exponential_decay(peak, tau):
    push = Push([40.0, 0.0, 0.0], 3.0, 0.5)
    t, e = synthetic(push, 0.002, peak, tau)
    record = push_recovery(t, e, push)
    expected = crossing(0.002, peak, tau)
    assert record.baseline_err == pytest.approx(0.002, abs=1e-15)
    assert record.peak_err == pytest.approx(peak, abs=1e-15)
    assert record.recovery == pytest.approx(expected, abs=1.5 * DT)
    assert record.recovered is (expected <= RECOVERY_WINDOW_S)
    assert record.counted, "a 40 N push with no jump counts"


def test_a_decay_slower_than_two_seconds_is_not_recovered():
    push = Push([0.0, 30.0, 0.0], 3.0, 0.5)
    t, e = synthetic(push, 0.001, 0.05, 1.0)  # crosses at 1.0 * ln(49/5) = 2.28 s
    assert crossing(0.001, 0.05, 1.0) > RECOVERY_WINDOW_S
    record = push_recovery(t, e, push)
    assert record.recovery is None
    assert not record.recovered
    assert record.counted, "a push that did not recover still counts (against the fraction)"


def test_the_baseline_is_the_error_just_before_the_push():
    push = Push([0.0, 0.0, 20.0], 4.0, 0.3)
    t, e = synthetic(push, 0.003, 0.02, 0.2)
    e[t < push.start - BASELINE_WINDOW_S] = 0.050  # earlier, much worse tracking: not the baseline
    record = push_recovery(t, e, push)
    assert record.baseline_err == pytest.approx(0.003, abs=1e-15)
    assert record.recovery == pytest.approx(crossing(0.003, 0.02, 0.2), abs=1.5 * DT)


def test_passing_through_the_band_is_not_coming_back():
    """An error that dips into the band for less than the hold time and leaves again is not back."""
    push = Push([50.0, 0.0, 0.0], 3.0, 0.5)
    t = np.arange(0.0, 10.0, DT)
    e = np.full_like(t, 0.001)
    window = (t >= push.start) & (t < push.end + 1.2)
    e[window] = 0.03
    dip = (t >= push.end + 0.3) & (t < push.end + 0.3 + HOLD_S / 2)
    e[dip] = 0.001
    record = push_recovery(t, e, push)
    assert record.recovery == pytest.approx(1.2, abs=1.5 * DT), "recovery is when it came back for good"
    e[t >= push.end + 1.2] = 0.0061  # settles 6 mm above: 1 mm outside the band, never back
    assert push_recovery(t, e, push).recovery is None


def test_recovery_at_the_edge_of_the_window():
    push = Push([50.0, 0.0, 0.0], 3.0, 0.5)
    t = np.arange(0.0, 10.0, DT)
    for back_at, recovered in ((RECOVERY_WINDOW_S - 0.01, True), (RECOVERY_WINDOW_S + 0.01, False)):
        e = np.where((t >= push.start) & (t < push.end + back_at), 0.05, 0.0)
        record = push_recovery(t, e, push)
        assert record.recovered is recovered, f"back {back_at} s after the push"


def test_pushes_of_60_n_and_more_do_not_count_and_jumps_exclude():
    t = np.arange(0.0, 10.0, DT)
    e = np.zeros_like(t)
    assert not push_recovery(t, e, Push([60.0, 0.0, 0.0], 3.0, 0.5)).counted
    assert push_recovery(t, e, Push([0.0, 59.9, 0.0], 3.0, 0.5)).counted
    push = Push([30.0, 0.0, 0.0], 3.0, 0.5)
    for when, excluded in ((push.start - BASELINE_WINDOW_S - 0.01, False), (push.start - 0.1, True),
                           (push.end + 1.0, True), (push.end + RECOVERY_WINDOW_S + HOLD_S + 0.01, False)):
        record = push_recovery(t, e, push, [TargetJump(when, [0.01, 0.0, 0.0])])
        assert (record.excluded is not None) is excluded, f"jump at {when} s"
        assert record.counted is not excluded
    cut = push_recovery(t[t < 4.0], e[t < 4.0], push)
    assert cut.excluded == "window outside the run"
    assert not cut.counted


def test_nan_error_never_counts_as_back():
    push = Push([30.0, 0.0, 0.0], 3.0, 0.5)
    t = np.arange(0.0, 10.0, DT)
    e = np.where(t >= push.start, NAN, 0.0)
    assert push_recovery(t, e, push).recovery is None


# --- the schedule ---------------------------------------------------------------------


@pytest.mark.parametrize("seed", [0, 1, 7, 123])
def test_random_schedule_keeps_its_rules(seed):
    duration = 120.0
    schedule = random_schedule(duration, seed)
    assert schedule.describe() == random_schedule(duration, seed).describe(), "same seed, same schedule"
    pushes, jumps = schedule.pushes, schedule.jumps
    assert len(pushes) >= 15, "two minutes hold many pushes"
    assert pushes[0].start >= SETTLE_S + GAP_RANGE_S[0]
    for p in pushes:
        assert FORCE_RANGE_N[0] <= np.linalg.norm(p.force) <= FORCE_RANGE_N[1]
        assert PUSH_DURATION_RANGE_S[0] <= p.duration <= PUSH_DURATION_RANGE_S[1]
        assert p.end + RECOVERY_WINDOW_S + HOLD_S <= duration, "every recovery window fits in the run"
    for a, b in itertools.pairwise(pushes):
        assert b.start - a.end >= RECOVERY_WINDOW_S + HOLD_S + GAP_RANGE_S[0] - 1e-12
    for j in jumps:
        assert np.linalg.norm(j.offset) <= JUMP_RADIUS_M + 1e-12, "the target stays near the lab's circle"
        for p in pushes:
            inside = p.start - BASELINE_WINDOW_S - JUMP_SETTLE_S < j.time < p.end + RECOVERY_WINDOW_S + HOLD_S
            assert not inside, f"jump at {j.time:.3f} s inside the window of the push at {p.start:.3f} s"
    magnitudes = np.array([np.linalg.norm(p.force) for p in pushes])
    assert magnitudes.min() < 60.0 < magnitudes.max(), "both kinds of push occur"
    directions = np.array([p.force / np.linalg.norm(p.force) for p in pushes])
    assert np.linalg.norm(directions.mean(axis=0)) < 0.6, "directions spread over the sphere"
    assert len(jumps) >= 3


def test_schedules_differ_by_seed():
    a, b = random_schedule(60.0, 0), random_schedule(60.0, 1)
    assert a.pushes[0].start != b.pushes[0].start


def test_schedule_refusals():
    with pytest.raises(TaskDefinitionError, match=r"^seed must be a non-negative integer, got -1"):
        random_schedule(10.0, -1)
    with pytest.raises(TaskDefinitionError, match=r"^seed must be a non-negative integer, got 1.5"):
        random_schedule(10.0, 1.5)
    with pytest.raises(TaskDefinitionError, match=r"^duration must be > 0, got 0"):
        random_schedule(0.0, 0)
    with pytest.raises(TaskDefinitionError, match=r"^pushes must not overlap"):
        SoakSchedule(10.0, (Push(start=1.0, duration=1.0), Push(start=1.5, duration=1.0)))
    with pytest.raises(TaskDefinitionError, match=r"^push start must be within the run .*got 12 s"):
        SoakSchedule(10.0, (Push(start=12.0),))
    with pytest.raises(TaskDefinitionError, match=r"^jump offset must be finite, got \[nan"):
        TargetJump(1.0, [NAN, 0.0, 0.0])
    with pytest.raises(TaskDefinitionError, match=r"^base must be a reference"):
        JumpingReference([0.4, 0.0, 0.5])


def test_jumping_reference_adds_the_offset_in_force():
    base = Circle()
    ref = JumpingReference(base, [TargetJump(2.0, [0.0, 0.0, 0.03]), TargetJump(1.0, [0.01, 0.0, 0.0])])
    for t, offset in ((0.5, [0.0, 0.0, 0.0]), (1.0, [0.01, 0.0, 0.0]), (1.7, [0.01, 0.0, 0.0]),
                      (2.0, [0.0, 0.0, 0.03]), (9.0, [0.0, 0.0, 0.03])):
        x, xd, xdd = ref(t)
        bx, bxd, bxdd = base(t)
        np.testing.assert_allclose(x, bx + offset, rtol=0, atol=1e-15, err_msg=f"t = {t}")
        np.testing.assert_array_equal(xd, bxd)
        np.testing.assert_array_equal(xdd, bxdd)


# --- short soaks of both stacks -----------------------------------------------------

SHORT = 10.0


@pytest.fixture(scope="module", params=[("impedance", 1), ("osc", 0)], ids=["impedance", "osc"])
def short_soak(request, tmp_path_factory):
    """``wbc soak --json --log`` for 10 s; seed 1 has two pushes under 60 N, seed 0 a jump and two above."""
    controller, seed = request.param
    path = tmp_path_factory.mktemp("soak") / "soak.npz"
    argv = ["soak", "--controller", controller, "--duration", str(SHORT), "--seed", str(seed),
            "--json", "--log", str(path)]
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv)
    assert code == 0
    lines = out.getvalue().strip().splitlines()
    assert len(lines) == 1, f"--json must print one line, got {out.getvalue()!r}"
    return controller, seed, json.loads(lines[0]), np.load(path, allow_pickle=False)


def test_short_soak_report(short_soak):
    controller, seed, report, _ = short_soak
    missing = (PUBLIC_KEYS | EXTRA_KEYS) - set(report)
    assert not missing, f"missing keys {sorted(missing)}"
    assert report["controller"] == controller
    assert report["seed"] == seed
    assert report["duration_s"] == SHORT
    assert report["kp"] == 1500.0
    schedule = random_schedule(SHORT, seed)
    assert report["pushes"] == len(schedule.pushes) >= 1
    assert report["target_jumps"] == len(schedule.jumps)
    assert report["nan_steps"] == 0
    assert report["max_tau_over_limit_nm"] == 0.0
    assert 0.0 <= report["max_joint_over_range_rad"] <= 1e-3
    assert set(report["fallbacks"]) >= {"relaxed", "jt", "brake"}
    assert all(isinstance(n, int) and n >= 0 for n in report["fallbacks"].values())
    under = sum(np.linalg.norm(p.force) < 60.0 for p in schedule.pushes)
    assert report["recovery_pushes"] == under
    if under:
        assert 0.0 <= report["recovered_within_2s"] <= 1.0
    else:
        assert report["recovered_within_2s"] is None
    assert report["step_us_p50"] > 0.0


def test_short_soak_torque_rate_within_the_limit(short_soak):
    """The stacks carry the Panda's 1000 N·m/s torque-rate limit; the commanded torque never jumps more."""
    _, _, report, _ = short_soak
    assert report["tau_rate_limit_nm_s"] == pytest.approx(1000.0)
    assert report["max_tau_rate_nm_s"] <= report["tau_rate_limit_nm_s"] * (1.0 + 1e-6)


def test_short_soak_log_matches_the_report(short_soak):
    _, seed, report, log = short_soak
    meta = json.loads(str(log["meta"]))
    assert meta["metrics"] == report
    records = meta["push_records"]
    assert len(records) == report["pushes"]
    assert meta["schedule"] == json.loads(json.dumps(random_schedule(SHORT, seed).describe()))
    n = round(SHORT / DT)
    assert log["t"].shape == (n,)
    assert log["tau"].shape == (n, 7)
    assert log["error"].shape == (n,)
    tau = log["tau"]
    rate = np.max(np.abs(np.diff(tau, axis=0))) / DT
    assert rate == pytest.approx(report["max_tau_rate_nm_s"], rel=1e-12), "the rate is read from the torques"
    counted = [r for r in records if r["counted"]]
    if counted:
        assert report["recovered_within_2s"] == sum(r["recovered_within_2s"] for r in counted) / len(counted)
    for r in records:  # each record's recovery and load follow from the logged error and load
        push = Push(r["force_n"], r["start_s"], r["duration_s"])
        again = push_recovery(log["t"], log["error"], push, load=log["load"])
        assert again.recovery == r["recovery_s"]
        assert again.load == r["load"]
        assert r["peak_err_m"] > r["baseline_err_m"], "a push moves the hand"
        # 10-120 N at the hand takes a visible share of some motor, and is zero outside the pushes
        assert 0.05 < r["load"] < 5.0
        assert r["overloads"] == (r["load"] > 1.0)
    pushing = np.zeros(n, dtype=bool)
    for r in records:
        pushing |= (log["t"] >= r["start_s"]) & (log["t"] < r["start_s"] + r["duration_s"])
    assert np.all(log["load"][~pushing] == 0.0)
    assert report["overloading_pushes"] == sum(r["overloads"] for r in records)
    assert report["max_joint_over_range_within_capacity_rad"] <= report["max_joint_over_range_rad"]


def hand_made_log(q, loads, pushes):
    """A SoakLog of a 1-joint robot at 1 kHz with given positions, push loads and pushes."""
    t = np.arange(q.shape[0]) * DT
    return SoakLog(
        controller="test", schedule=SoakSchedule(float(t[-1] + DT), tuple(pushes)), t=t, q=q[:, None],
        tau=np.zeros((t.size, 1)), error=np.zeros(t.size), level=np.full(t.size, "qp"),
        compute_us=np.ones(t.size), tau_limit=np.ones(1), q_lower=np.array([-1.0]), q_upper=np.array([1.0]),
        dt=DT, fallbacks={}, load=loads,
    )


def test_joint_excursions_in_the_window_of_an_overloading_push_are_reported_apart():
    """Past the range by 30 mrad after a push of load 1.2, by 2 mrad after one of load 0.5."""
    n = 12000
    heavy, light = Push([100.0, 0.0, 0.0], 1.0, 0.5), Push([50.0, 0.0, 0.0], 5.0, 0.5)
    q = np.zeros(n)
    loads = np.zeros(n)
    loads[1000:1500] = np.linspace(0.8, 1.2, 500)
    loads[5000:5500] = 0.5
    q[1800] = 1.030  # 0.3 s after the heavy push: within its recovery window
    q[5600] = -1.002  # after the light one
    m = hand_made_log(q, loads, [heavy, light]).metrics()
    assert m["max_joint_over_range_rad"] == pytest.approx(0.030)
    assert m["overloading_pushes"] == 1
    assert m["max_joint_over_range_within_capacity_rad"] == pytest.approx(0.002)
    records = hand_made_log(q, loads, [heavy, light]).push_records()
    assert [r.load for r in records] == [pytest.approx(1.2), 0.5]
    assert [r.overloads for r in records] == [True, False]


def test_push_load_is_the_largest_share_of_a_torque_limit():
    assert push_load(np.array([6.0, -30.0, 1.0]), np.array([12.0, 87.0, 12.0])) == pytest.approx(0.5)
    assert push_load(np.array([0.0, -90.0, 13.0]), np.array([12.0, 87.0, 12.0])) == pytest.approx(13.0 / 12.0)


@pytest.mark.parametrize(("argv", "message"), [
    (["--seed", "-1"], "argument --seed: must be >= 0, got -1"),
    (["--seed", "1.5"], "argument --seed: not an integer: '1.5'"),
    (["--duration", "0"], "argument --duration: must be > 0, got 0"),
    (["--kp", "nan"], "argument --stiffness/--kp: must be finite, got 'nan'"),
    (["--controller", "jt"], "argument --controller: invalid choice: 'jt'"),
    (["--log", "soak.txt"], "--log must name a .npz file, got 'soak.txt'"),
    (["--solver", "gurobo"], "QP solver 'gurobo' is not available"),
    (["--posture-stiffness", "-1"], "argument --posture-stiffness: must be >= 0, got -1"),
])
def test_cli_refusals_are_one_line(capsys, argv, message):
    try:
        code = main(["soak", *argv])
    except SystemExit as exit_:
        code = exit_.code
    out, err = capsys.readouterr()
    assert code == 2
    assert out == ""
    assert message in err
    assert len(err.strip().splitlines()) == 1, err


@pytest.mark.slow
def test_the_null_space_posture_stops_the_drift_of_the_labs_law(robot):
    """30 s of seed 2: the lab's law (posture 0) lets the redundant joints wander; the stack's posture does not.

    Measured: the lab's law ends with joint 5 1.75 rad from the home (it
    reaches an end later in the 120 s soak), the stack within 0.16 rad on
    every joint. Both track the same flange target.
    """
    from wbc.apps.soak import soak

    final = {}
    for k in (0.0, 10.0):
        log = soak(robot, "impedance", 30.0, 2, posture_stiffness=k)
        assert log.metrics()["posture_stiffness"] == k
        final[k] = np.abs(log.q[-1] - robot.home)
    assert np.max(final[0.0]) > 1.0, f"the lab's law did not drift: {final[0.0]}"
    assert np.max(final[10.0]) < 0.3, f"the posture did not hold the null space: {final[10.0]}"

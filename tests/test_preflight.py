"""Checks before the first step (``wbc.apps.checks``): outputs, push window, reach, memory, gains.

Every refusal is one line on stderr naming the option, exit 2, nothing on
stdout and no file written; the bounds they use are checked against the
robots' kinematics and against real runs.
"""

from __future__ import annotations

import numpy as np
import pytest
from helpers import call_cli, random_state

from wbc.apps import checks
from wbc.exceptions import WbcError
from wbc.robots import by_name
from wbc.trajectory import Circle

REFUSED = [
    (["--kp", "1e9"], "--kp"),
    (["--center", "2", "0", "0.5"], "--center"),
    (["--center", "2", "0", "0.5", "--start", "ik"], "--center"),
    (["--radius", "1.5"], "--radius"),
    (["--push-start", "100"], "--push-start"),
    (["--push-start", "8"], "--push-start"),
    (["--duration", "1e6"], "--duration"),
    (["--log", "/proc/run.npz"], "--log"),
    (["--log", "FILE/run.csv"], "--log"),
    (["--log", "FOLDER"], "--log"),
    (["--video", "/proc/run.gif"], "--video"),
    (["--video", "FILE/deeper/run.gif"], "--video"),
]


@pytest.mark.parametrize(("args", "option"), REFUSED, ids=[" ".join(a) for a, _ in REFUSED])
def test_refused_before_the_first_step_in_one_line(capsys, tmp_path, monkeypatch, args, option):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "FILE").write_text("a file, not a folder")
    (tmp_path / "FOLDER").mkdir()
    before = sorted(tmp_path.rglob("*"))
    code, out, err = call_cli(["push", *args], capsys)
    assert code == 2, f"{args}: exit {code}, stderr {err}"
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"expected one line on stderr, got:\n{err}"
    assert option in lines[0], f"the error does not name {option}: {lines[0]}"
    assert out == ""
    assert sorted(tmp_path.rglob("*")) == before, "a refused run must not write files"


def test_out_of_reach_runs_with_force_and_says_so(capsys):
    code, out, err = call_cli(["push", "--center", "2", "0", "0.5", "--duration", "0.05", "--force"], capsys)
    assert code == 0, err
    assert "forced past a check (--force): reach" in out


def test_short_run_without_push_start_runs_and_says_there_was_no_push(capsys):
    code, out, err = call_cli(["push", "--duration", "0.05"], capsys)
    assert code == 0, err
    assert "n/a (the run ends before the push)" in out
    code, out, err = call_cli(["push", "--duration", "0.05", "--json"], capsys)
    import json

    report = json.loads(out)
    assert report["peak_disp_m"] is None
    assert "run ends at 0.05 s" in report["peak_disp_m_note"]
    assert report["warnings"] == []


def test_negative_push_is_printed_as_the_signed_vector(capsys):
    code, out, err = call_cli(["push", "--duration", "0.05", "--push-force", "-30"], capsys)
    assert code == 0, err
    assert "30 N along -x push" in out
    code, out, err = call_cli(
        ["push", "--duration", "0.05", "--push-force", "50", "--push-direction", "0", "-3", "4"], capsys
    )
    assert "50 N along (0, -0.6, 0.8) push" in out


def test_describe_force():
    from wbc.apps.cli._common import describe_force

    assert describe_force([0.0, 0.0, -12.5]) == "12.5 N along -z"
    assert describe_force([0.0, 7.0, 0.0]) == "7 N along +y"
    assert describe_force([0.0, 0.0, 0.0]) == "0 N"


# --- outputs ---------------------------------------------------------------------


def test_check_output_creates_nothing(tmp_path):
    checks.check_output("--log", tmp_path / "a" / "b" / "run.npz")
    checks.check_output_folder("--out", tmp_path / "c" / "d")
    assert list(tmp_path.iterdir()) == [], "the probe must leave nothing behind"


def test_an_output_into_a_missing_folder_makes_it_and_says_so(tmp_path, capsys):
    """The README refuses an output that cannot be written; one into a folder that does not exist yet is
    written, the folder made, and that is said once on stderr when it is made (not at the check)."""
    checks.check_output("--video", tmp_path / "new" / "run.mp4")
    assert capsys.readouterr().err == "", "the check makes nothing and says nothing"
    checks.make_folder(tmp_path / "new" / "deeper")
    err = capsys.readouterr().err
    assert err == f"wbc: made the folder {str(tmp_path / 'new' / 'deeper')!r} for the output\n"
    assert (tmp_path / "new" / "deeper").is_dir()
    checks.make_folder(tmp_path / "new")
    assert capsys.readouterr().err == "", "an existing folder is not mentioned"


def test_check_output_refuses_a_file_as_a_folder(tmp_path):
    (tmp_path / "f").write_text("")
    with pytest.raises(WbcError, match=r"^--log .*is a file, not a folder"):
        checks.check_output("--log", tmp_path / "f" / "x" / "run.npz")
    with pytest.raises(WbcError, match=r"^--out .*is a file, not a folder"):
        checks.check_output_folder("--out", tmp_path / "f")


# --- reach -----------------------------------------------------------------------


@pytest.mark.parametrize("name", ["panda", "ur5", "xarm7"])
def test_reach_bound_holds_in_every_sampled_configuration(name, rng):
    robot = by_name(name, None)
    shoulder, reach = checks.reach_bound(robot)
    fid = robot.frame(robot.ee_frame)
    distances = []
    for _ in range(500):
        q, _ = random_state(robot, rng)
        state = robot.compute_state(q, np.zeros(robot.nv), (fid,), mass_matrix=False)
        distances.append(np.linalg.norm(state.frame(fid).position - shoulder))
    assert max(distances) <= reach, f"{name}: the end effector went {max(distances):.4f} m out, bound {reach:.4f} m"
    # Not a vacuous bound: some sampled pose gets within a third of it.
    assert max(distances) > reach * 2 / 3, f"{name}: the bound {reach:.3f} m is loose, max seen {max(distances):.3f} m"


@pytest.mark.slow
def test_reach_bound_of_a_pendulum_is_its_length(tmp_path):
    from test_robots import pendulum_urdf

    from wbc.robots import from_urdf

    robot = from_urdf(pendulum_urdf(tmp_path), "tip")
    shoulder, reach = checks.reach_bound(robot)
    # The turntable's axis carries the swing joint 0.5 m up; the tip is 0.5 m from the swing joint.
    np.testing.assert_allclose(shoulder, [0.0, 0.0, 0.5], atol=1e-12)
    assert reach == pytest.approx(1.0, abs=1e-12)


def test_farthest_point_of_a_circle_matches_sampling():
    shoulder = np.array([0.0, 0.1, 0.3])
    circle = Circle([0.4, -0.2, 0.5], 0.15, 0.25)
    point, distance = checks.farthest_point(circle, shoulder, 8.0)
    samples = np.array([circle(t)[0] for t in np.linspace(0.0, 4.0, 4001)])
    assert distance == pytest.approx(np.max(np.linalg.norm(samples - shoulder, axis=1)), abs=1e-6)
    assert np.linalg.norm(point - shoulder) == pytest.approx(distance)


# --- memory ----------------------------------------------------------------------


def test_log_memory_estimate_and_refusal():
    per_step = checks.log_bytes_per_step(7)
    assert per_step == 8 * (1 + 4 * 7 + 18 + 6 + 1)
    estimate = checks.check_log_memory(1000, per_step, available=10**12)
    assert estimate >= 1000 * per_step
    with pytest.raises(WbcError, match=r"^--duration: 1,000,000 steps would keep about .* GiB"):
        checks.check_log_memory(10**6, per_step, available=estimate)


# --- what the summaries say ------------------------------------------------------


def _soak_log(pushes, duration=6.0):
    from wbc.apps.scenario import Push
    from wbc.apps.soak import SoakLog, SoakSchedule

    schedule = SoakSchedule(duration, tuple(Push(f, s, 0.2) for f, s in pushes))
    t = np.arange(0.0, duration, 1e-3)
    n = t.size
    return SoakLog(
        controller="impedance", schedule=schedule, t=t, q=np.zeros((n, 7)), tau=np.zeros((n, 7)),
        error=np.full(n, 1e-3), level=np.array(["qp"] * n), compute_us=np.ones(n), tau_limit=np.ones(7),
        q_lower=-np.ones(7), q_upper=np.ones(7), dt=1e-3, fallbacks={"relaxed": 0, "jt": 0, "brake": 0},
    )


def test_soak_metric_without_a_sample_says_why():
    metrics = _soak_log([([90.0, 0.0, 0.0], 1.0)]).metrics()
    assert metrics["recovered_within_2s"] is None
    assert "no push under 60 N" in metrics["recovered_within_2s_note"]
    assert "1 pushes" in metrics["recovered_within_2s_note"]
    assert metrics["max_recovery_s"] is None
    assert "max_recovery_s_note" in metrics
    assert metrics["tau_rate_limit_nm_s_note"] == "the stack has no torque-rate limit"

    metrics = _soak_log([]).metrics()
    assert "no push in the run" in metrics["recovered_within_2s_note"]

    metrics = _soak_log([([30.0, 0.0, 0.0], 5.5)]).metrics()  # its recovery window passes the end
    assert metrics["recovered_within_2s"] is None
    assert "excluded: window outside the run" in metrics["recovered_within_2s_note"]

    metrics = _soak_log([([30.0, 0.0, 0.0], 1.0)]).metrics()
    assert metrics["recovered_within_2s"] == 1.0
    assert "recovered_within_2s_note" not in metrics, "a figure with samples needs no note"


def test_sweep_output_paths_keep_an_earlier_sweep(tmp_path):
    from wbc.apps.cli.sweep import output_paths

    assert output_paths(tmp_path) == (tmp_path / "sweep.csv", tmp_path / "sweep.png")
    (tmp_path / "sweep.png").write_text("earlier")
    assert output_paths(tmp_path) == (tmp_path / "sweep-2.csv", tmp_path / "sweep-2.png")
    (tmp_path / "sweep-2.csv").write_text("earlier")
    assert output_paths(tmp_path) == (tmp_path / "sweep-3.csv", tmp_path / "sweep-3.png")
    assert output_paths(tmp_path, overwrite=True) == (tmp_path / "sweep.csv", tmp_path / "sweep.png")


@pytest.mark.slow
def test_sweep_into_an_earlier_sweeps_folder_keeps_it(capsys, tmp_path):
    argv = ["sweep", "--kp", "1500", "--push-start", "0.05", "--push-duration", "0.05", "--workers", "1",
            "--out", str(tmp_path)]
    code, out, err = call_cli(argv, capsys)
    assert code == 0, err
    first = (tmp_path / "sweep.csv").read_bytes()
    code, out, err = call_cli(argv, capsys)
    assert code == 0, err
    assert (tmp_path / "sweep.csv").read_bytes() == first, "the earlier sweep's table must be kept"
    assert (tmp_path / "sweep-2.csv").is_file()
    assert (tmp_path / "sweep-2.png").is_file()
    assert "sweep-2.csv" in out, "the summary must say which files it wrote"


def test_sweep_out_that_is_a_file_is_refused(capsys, tmp_path):
    (tmp_path / "f").write_text("")
    code, out, err = call_cli(["sweep", "--kp", "1500", "--out", str(tmp_path / "f")], capsys)
    assert code == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1
    assert "--out" in err


# --- the stiffness the sampled loop holds -----------------------------------------


def _hold(robot, name, kp, duration=0.4):
    """Hold a fixed point from rest on it (IK start), with no push: only the loop's own growth moves the arm."""
    from wbc import stacks
    from wbc.apps.scenario import Push, Scenario, run
    from wbc.ik import solve_position_ik

    target = Circle(robot.circle.center, 0.0, 0.25)
    q0 = solve_position_ik(robot, target(0.0)[0])
    controller = stacks.controller(name, robot, target, stiffness=kp)
    return q0, run(robot, controller, Scenario(reference=target, push=Push(np.zeros(3), 0.0, 0.0),
                                               duration=duration, q0=q0))


@pytest.mark.parametrize("name", ["jt", "osc-closed-form"])
def test_stiffness_bound_separates_stable_from_diverging_runs(robot, name):
    from wbc.ik import solve_position_ik

    q0 = solve_position_ik(robot, robot.circle.center)
    mass = checks.lightest_task_mass(robot, q0)
    bound = checks.stiffness_bound(mass, robot.dt, unit_mass_damping=not name.startswith("osc"))
    _, under = _hold(robot, name, 0.9 * bound)
    _, over = _hold(robot, name, 1.2 * bound)
    limit = robot.limits.tau_max
    # Just under the bound the arm holds the point: the torque stays what holding it takes.
    assert np.all(np.max(np.abs(under.tau), axis=0) <= limit), "stable run saturated a motor"
    assert under.error[-100:].max() <= under.error[0] + 1e-6, "the stable run's error grew"
    # Just over it the sampled loop's two-step oscillation grows until the motors clip it.
    assert np.any(np.max(np.abs(over.tau), axis=0) > limit), "the run over the bound never saturated"
    assert over.error[-100:].max() > 10 * under.error[-100:].max() + 1e-6
    step_flips = np.mean(np.sign(np.diff(over.tau[-100:, 0])[1:]) != np.sign(np.diff(over.tau[-100:, 0])[:-1]))
    assert step_flips > 0.8, "the instability is the period-two mode (z = -1) the bound predicts"


def test_stiffness_bound_closed_form_against_the_eigenvalues():
    h, mass = 1e-3, 3.0
    for unit in (True, False):
        bound = checks.stiffness_bound(mass, h, unit_mass_damping=unit)
        for frac, stable in ((0.99, True), (1.01, False)):
            k = frac * bound
            d = 2.0 * np.sqrt(k) * (1.0 if unit else np.sqrt(mass))
            a2, b = k * h * h / mass, d * h / mass
            A = np.array([[1 - a2, h * (1 - b)], [-a2 / h, 1 - b]])
            assert (np.max(np.abs(np.linalg.eigvals(A))) < 1.0) == stable, (unit, frac)


def test_too_stiff_is_refused_with_the_bound_unless_forced(capsys, robot):
    report = checks.check_stiffness(robot, None, 1500.0, "jt")
    kp = 1.1 * report["kp_max"]
    code, out, err = call_cli(["push", "--kp", f"{kp:.6g}", "--duration", "0.02"], capsys)
    assert code == 2
    assert out == ""
    assert f"{report['kp_unstable']:.4g} N/m" in err
    assert f"{report['kp_max']:.4g} N/m" in err
    assert err.startswith("wbc push: error: --kp")
    code, out, err = call_cli(["push", "--kp", f"{kp:.6g}", "--duration", "0.02", "--force"], capsys)
    assert code == 0, err
    assert "forced past a check (--force): stiffness: --kp" in out


# --- a reference that fails mid-run ------------------------------------------------


class _Failing:
    """The lab's circle until ``at`` [s], then it raises, or returns NaN."""

    def __init__(self, at, nan=False):
        self.circle, self.at, self.nan = Circle(), at, nan

    def __call__(self, t):
        if t >= self.at:
            if self.nan:
                return np.full(3, np.nan), np.zeros(3), np.zeros(3)
            msg = "the planner lost its map"
            raise RuntimeError(msg)
        return self.circle(t)


@pytest.mark.parametrize("name", ["jt", "impedance"])
def test_a_reference_that_raises_mid_run_keeps_the_log_and_says_when(robot, name):
    from wbc import stacks
    from wbc.apps.scenario import RunAborted, Scenario, run

    reference = _Failing(0.05)
    controller = stacks.controller(name, robot, reference)
    with pytest.raises(RunAborted, match=r"raised at t = 0\.05 s .*RuntimeError: the planner lost its map") as info:
        run(robot, controller, Scenario(reference=reference.circle, duration=0.2))
    log = info.value.log
    assert info.value.t == pytest.approx(0.05)
    assert len(log.t) == round(0.05 / robot.dt), "every step before the failing one is kept"
    np.testing.assert_allclose(np.diff(log.t), robot.dt)
    assert np.all(np.isfinite(log.tau))
    assert "at t = 0.05 s" in log.meta["error"]


def test_a_reference_that_returns_nan_mid_run_falls_back_to_a_finite_torque(robot):
    from wbc import stacks
    from wbc.apps.scenario import Scenario, run

    reference = _Failing(0.05, nan=True)
    controller = stacks.controller("impedance", robot, reference)
    log = run(robot, controller, Scenario(reference=reference.circle, duration=0.06))
    assert len(log.t) == 60, "the run goes on"
    assert np.all(np.isfinite(log.tau)), "the fallback chain gives a finite torque"
    assert np.all(np.abs(log.tau) <= log.tau_limit * (1 + 1e-9))
    assert sum(log.fallbacks.values()) >= 10, "every step from the NaN on was the fallback chain's"
    assert log.first_fallback["t_s"] == pytest.approx(0.05)


def test_soak_refuses_a_duration_whose_log_would_not_fit(capsys, tmp_path):
    code, out, err = call_cli(["soak", "--duration", "1e9", "--log", str(tmp_path / "s.npz")], capsys)
    assert code == 2
    assert out == ""
    assert err.startswith("wbc soak: error: --duration:")
    assert "GiB" in err
    assert list(tmp_path.iterdir()) == []

"""The legged soak (``wbc soak --robot go2|g1``): its schedule, that each check fires, a fall counted, seeds reproducible."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

import wbc
from wbc.apps import legged_soak as ls
from wbc.apps.cli import main
from wbc.controller import StepResult
from wbc.robots.legged import stance
from wbc.status import Rung

#: The JSON keys the issue names, all present in every legged soak's JSON.
KEYS = ("nan_steps", "max_tau_over_limit_nm", "max_joint_over_range_rad", "fallbacks", "pushes",
        "max_friction_ratio", "min_normal_force_n", "qp_failures", "falls", "falls_within_envelope",
        "largest_push_survived_ns", "first_failure")


def test_draws_are_the_seeds_and_within_their_stated_ranges() -> None:
    a, b, c = (ls.SoakDraws("go2", "trot", seed) for seed in (4, 4, 5))
    pa = [a.push(0.0) for _ in range(50)]
    pb = [b.push(0.0) for _ in range(50)]
    pc = [c.push(0.0) for _ in range(50)]
    assert all(x.start == y.start and np.array_equal(x.force, y.force) for x, y in zip(pa, pb, strict=True))
    assert any(x.start != y.start for x, y in zip(pa, pc, strict=True))
    low, high = ls.FORCE_RANGE_N["go2"]
    for p in pa:
        magnitude = float(np.linalg.norm(p.force))
        assert low <= magnitude <= high
        assert p.force[2] == 0.0
        assert ls.GAP_RANGE_S[0] <= p.start <= ls.GAP_RANGE_S[1]
        assert ls.PUSH_DURATION_RANGE_S[0] <= p.duration <= ls.PUSH_DURATION_RANGE_S[1]
        assert p.within_envelope == (magnitude * p.duration <= ls.ENVELOPE_NS[("go2", "trot")])
        assert p.body in ls.PUSH_BODIES["go2"]
    from wbc.apps.walk import MAX_VX, MAX_VY, MAX_YAW_RATE

    for _ in range(50):
        command, hold = a.command()
        assert abs(command[0]) <= MAX_VX and abs(command[1]) <= MAX_VY and abs(command[2]) <= MAX_YAW_RATE
        assert ls.COMMAND_HOLD_RANGE_S[0] <= hold <= ls.COMMAND_HOLD_RANGE_S[1]
    ranges = a.ranges()
    assert ranges["force_n"] == [low, high] and ranges["envelope_ns"] == ls.ENVELOPE_NS[("go2", "trot")]


def test_fallen_by_height_and_by_tilt() -> None:
    robot = wbc.go2()
    q = stance(robot)
    h = float(q[2])
    assert not ls.fallen(robot, q, h)
    low = q.copy()
    low[2] = 0.49 * h
    assert ls.fallen(robot, low, h)
    tilted = q.copy()
    angle = math.radians(ls.FALL_TILT_DEG + 1.0)  # about x, Pinocchio's quaternion (x, y, z, w)
    tilted[3:7] = [math.sin(angle / 2), 0.0, 0.0, math.cos(angle / 2)]
    assert ls.fallen(robot, tilted, h)
    tilted[3:7] = [math.sin(math.radians(ls.FALL_TILT_DEG - 1.0) / 2), 0.0, 0.0,
                   math.cos(math.radians(ls.FALL_TILT_DEG - 1.0) / 2)]
    assert not ls.fallen(robot, tilted, h)


class _Contact:
    def __init__(self, name: str) -> None:
        self.name = name


class _Runner:
    """What :meth:`SoakChecks.after` reads of the runner: the step's result; it may stop the run."""

    def __init__(self, result: StepResult) -> None:
        self.result, self.stopped = result, False

    def stop(self) -> None:
        self.stopped = True


def _checked(tau_scale: float = 0.0, force: tuple[float, float, float] = (0.0, 0.0, 40.0), rung: Rung = Rung.QP,
             q_change: dict[int, float] | None = None, nan: bool = False) -> tuple[ls.SoakChecks, _Runner]:
    """One step through the checks with the given torque (a share of the limit), force, rung and state."""
    robot = wbc.go2()
    q = stance(robot)
    for i, value in (q_change or {}).items():
        q[i] = value
    contacts = [_Contact(f) for f in robot.feet]
    segment = ls.Segment(driver=None, hooks=[], contacts=contacts)
    checks = ls.SoakChecks(robot, ls.SoakDraws("go2", "stand", 0), 10, float(stance(robot)[2]))
    checks.begin(0.0, segment, np.zeros(3), math.inf)
    tau = tau_scale * robot.tau_max
    if nan:
        tau[0] = math.nan
    result = StepResult(tau, None, rung, "test", forces={c.name: np.array(force) for c in contacts})
    runner = _Runner(result)
    checks.after(runner, 0, 0.0, q, np.zeros(robot.nv), tau, 1.0)  # type: ignore[arg-type]
    return checks, runner


def test_a_clean_step_fails_no_check() -> None:
    checks, runner = _checked(tau_scale=0.5, force=(10.0, 0.0, 40.0))
    assert checks.first_failure is None and checks.nan_steps == 0 and not runner.stopped
    assert checks.friction[0] == pytest.approx(10.0 / (ls.MU * 40.0))
    assert checks.normal[0] == 40.0


@pytest.mark.parametrize(("kwargs", "check"), [
    ({"nan": True}, "nan"),
    ({"tau_scale": 1.01}, "torque_limit"),
    ({"force": (0.6 * 40.0 * 1.01, 0.0, 40.0)}, "friction"),
    ({"force": (0.0, 0.0, ls.MIN_NORMAL_FORCE - 0.01)}, "normal_force"),
    ({"rung": Rung.RELAXED}, "qp_failure"),
    ({"q_change": {7 + 1: 10.0}}, "joint_limit"),
    ({"q_change": {2: 0.05}}, "fall"),
])
def test_each_check_fires(kwargs: dict, check: str) -> None:
    checks, runner = _checked(**kwargs)
    assert checks.first_failure is not None
    assert checks.first_failure["check"] == check
    if check == "nan":
        assert checks.nan_steps == 1
    if check == "qp_failure":
        assert checks.qp_failures == 1 and checks.fallbacks["relaxed"] == 1
    if check == "fall":
        assert runner.stopped and len(checks.falls) == 1 and checks.falls[0]["within_envelope"]


def test_bad_settings_are_refused() -> None:
    with pytest.raises(wbc.TaskDefinitionError, match="gait for the g1 must be one of stand, walk"):
        ls.legged_soak("g1", "trot", 1.0)
    with pytest.raises(wbc.TaskDefinitionError, match="robot must be one of go2, g1"):
        ls.legged_soak("panda", "stand", 1.0)
    with pytest.raises(wbc.TaskDefinitionError, match="duration must be"):
        ls.legged_soak("go2", "stand", -1.0)
    with pytest.raises(wbc.TaskDefinitionError, match="force_range"):
        ls.legged_soak("go2", "stand", 1.0, force_range=(50.0, 10.0))


def test_cli_refuses_before_running(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["soak", "--robot", "g1", "--gait", "trot", "--duration", "1"]) == 2
    assert "--gait for the g1 must be one of stand, walk" in capsys.readouterr().err
    assert main(["soak", "--robot", "panda", "--gait", "trot", "--duration", "1"]) == 2
    assert "--gait is the legged soak's" in capsys.readouterr().err
    assert main(["soak", "--robot", "go2", "--figure", "x.txt", "--duration", "1"]) == 2
    assert "--figure must name a .png or .svg or .pdf file" in capsys.readouterr().err


@pytest.mark.slow
def test_a_push_far_beyond_the_envelope_counts_a_fall_and_the_soak_goes_on(
        tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    log, figure = tmp_path / "soak.npz", tmp_path / "soak.png"
    code = main(["soak", "--robot", "go2", "--gait", "stand", "--duration", "6", "--seed", "0",
                 "--force-range", "400", "500", "--json", "--log", str(log), "--figure", str(figure)])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    for key in KEYS:
        assert key in out
    assert out["falls"] >= 1 and out["falls_within_envelope"] == 0
    assert out["first_failure"] is not None and out["first_failure"]["push"]["within_envelope"] is False
    assert out["largest_push_survived_ns"] is None
    assert out["simulated_s"] == pytest.approx(6.0)  # reset after the fall, run to the end
    assert out["nan_steps"] == 0
    data = np.load(log)
    assert data["t"].size == 6000 and data["reset_t"].size == out["falls"]
    assert figure.stat().st_size > 10_000


@pytest.mark.slow
def test_trot_soak_is_its_seed_and_checks_hold(capsys: pytest.CaptureFixture[str]) -> None:
    runs = []
    for seed in (2, 2):
        log = ls.legged_soak("go2", "trot", 4.0, seed)
        runs.append(log.metrics())
    a, b = runs
    assert a == b
    assert a["pushes"] >= 1 and a["push_list"][0]["start_s"] >= ls.SETTLE_S
    assert a["nan_steps"] == 0 and a["max_tau_over_limit_nm"] == 0.0
    assert a["max_friction_ratio"] <= 1.0 + ls.FRICTION_TOL
    assert a["min_normal_force_n"] >= ls.MIN_NORMAL_FORCE - ls.NORMAL_TOL_N
    other = ls.legged_soak("go2", "trot", 3.0, 3).metrics()
    assert other["push_list"][0]["start_s"] != a["push_list"][0]["start_s"]


@pytest.mark.parametrize("rung", [Rung.JT, Rung.BRAKE])
def test_a_step_without_a_qp_is_not_read_as_the_qps_forces(rung: Rung) -> None:
    # A brake step's forces are rigid contacts' under its torque (a falling robot's pull on the floor): the
    # friction and normal-force checks read the QP's forces only; the step counts as its rung.
    checks, _ = _checked(force=(100.0, 0.0, -50.0), rung=rung)
    assert math.isnan(checks.friction[0]) and math.isnan(checks.normal[0])
    assert checks.first_failure["check"] == "qp_failure"
    assert checks.fallbacks[rung.value] == 1


def test_a_relaxed_step_is_still_read() -> None:
    checks, _ = _checked(force=(0.6 * 40.0 * 1.01, 0.0, 40.0), rung=Rung.RELAXED)
    assert checks.friction[0] > 1.0


class _Sim:
    def set_push(self, force: np.ndarray, body: str) -> None:
        pass


class _PushRunner(_Runner):
    def __init__(self, result: StepResult) -> None:
        super().__init__(result)
        self.sim, self.push_active = _Sim(), False


class _FarDraws(ls.SoakDraws):
    """The Go2's standing draws, every push drawn far in the future (the test places its own)."""

    def push(self, earliest: float) -> ls.SoakPush:
        return ls.SoakPush(1000.0, 0.1, np.array([1.0, 0.0, 0.0]), "base", True)


class _WalkingSegment(ls.Segment):
    """A segment whose walker's DCM error is scripted: ``error(t)`` [m]."""

    def __init__(self, contacts: list, error) -> None:
        super().__init__(driver=None, hooks=[], contacts=contacts)
        self.error, self.now = error, 0.0

    def dcm_error(self) -> float | None:
        return self.error(self.now)


@pytest.mark.parametrize(("settles_at", "fall_is_the_pushs"), [(1.5, False), (None, True)])
def test_a_fall_after_the_recovery_window_is_the_pushs_while_the_walker_has_not_settled(
        settles_at: float | None, fall_is_the_pushs: bool) -> None:
    """A 20 N·s push (beyond the 8 N·s envelope) at 1.0-1.1 s, a fall at 3.4 s, 2.3 s after its end.

    With the DCM back within :data:`SETTLED_DCM_M` of its plan from 1.5 s the push is survived at 3.1 s
    (its end plus :data:`RECOVERY_S`) and the fall is of no push, within the envelope. With the DCM still
    off its plan the push is not yet survived: the fall is the push's, beyond the envelope (the G1's falls
    2.0-2.65 s after pushes of 9-16 N·s, docs/legged_soak.md).
    """
    robot = wbc.go2()
    q = stance(robot)
    contacts = [_Contact(f) for f in robot.feet]
    off = 2.0 * ls.SETTLED_DCM_M
    segment = _WalkingSegment(contacts, lambda t: off if t >= 1.0 and (settles_at is None or t < settles_at) else 0.0)
    checks = ls.SoakChecks(robot, _FarDraws("go2", "stand", 0), 400, float(stance(robot)[2]))
    checks.begin(0.0, segment, np.zeros(3), math.inf)
    push = ls.SoakPush(1.0, 0.1, np.array([200.0, 0.0, 0.0]), "base", False)
    checks.pushes.insert(0, push)
    tau = np.zeros(robot.na)
    runner = _PushRunner(StepResult(tau, None, Rung.QP, "test", forces={c.name: np.array([0.0, 0.0, 40.0]) for c in contacts}))
    for k in range(341):
        t = 0.01 * k
        segment.now = t
        if k == 340:
            q[2] = 0.05  # fallen
        checks.before(runner, k, t, q, np.zeros(robot.nv))  # type: ignore[arg-type]
        checks.after(runner, k, t, q, np.zeros(robot.nv), tau, 1.0)  # type: ignore[arg-type]
    assert len(checks.falls) == 1
    fall = checks.falls[0]
    assert fall["since_push_end_s"] == pytest.approx(2.3)
    assert (fall["push"] is push) is fall_is_the_pushs
    assert fall["within_envelope"] is not fall_is_the_pushs
    assert push.outcome == ("fell" if fall_is_the_pushs else "survived")

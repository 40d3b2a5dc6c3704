"""The robot bridge against the FR3's protocol simulator (``franka-sim``, its own venv, one loopback address).

Each test gets a fresh simulator (``franka_sim`` fixture: ``FR3_MJCF`` = the
shipped model, communication and motion-limit reflexes on, started from the
simulator's own interpreter and stopped by its pid). Without the simulator's
environment the tests fail in CI (``$CI`` set) and are skipped elsewhere, with
the command that makes it.

The stacks must trace the circle as they do in wbc's own MuJoCo FR3 (same
model, same plan, same start), with zero communication aborts and zero
torque-discontinuity reflexes and a complete log (a test one of whose runs the
robot stopped for what the shared machine did, not the bridge, is made again,
up to three attempts: see ``retried_after_machine_stops``); a stall, a torque jump and
a lost connection must come back as the robot's own errors, with nothing sent
after them (a spy on the libfranka connection sees every command).
"""

from __future__ import annotations

import functools
import os

import numpy as np
import pytest
from helpers import call_cli

from wbc.apps.hardware import franka as bridge
from wbc.apps.hardware.motion import LeadInCircle, circle_metrics
from wbc.apps.hardware.simulator import SETUP_COMMAND, FrankaSim, free_loopback_address, simulator_python
from wbc.controller import Controller
from wbc.exceptions import WbcError
from wbc.robots import fr3
from wbc.robots.fr3 import FR3_CIRCLE
from wbc.trajectory import Circle

pytestmark = [pytest.mark.slow, pytest.mark.realtime]

#: Run time of the tracking runs [s]: lead-in (~2.6 s), rate ramp (1 s), settling (1 s), then the circle.
TRACK_SECONDS = 6.5


def _unavailable(reason: str) -> None:
    message = f"{reason}; make the simulator's environment with: {SETUP_COMMAND}"
    if os.environ.get("CI"):
        pytest.fail(message)
    pytest.skip(message)


@pytest.fixture(scope="module")
def arm():
    return fr3()


@pytest.fixture
def franka_sim(tmp_path):
    """A fresh franka-sim on a free loopback address, port 1337; stopped by its pid."""
    if simulator_python() is None:
        _unavailable("the franka-sim environment (.venv-franka-sim) is missing")
    try:
        bridge.franka_module()
    except WbcError as error:
        _unavailable(str(error))
    sim = FrankaSim(log_path=tmp_path / "franka-sim.log").start()
    try:
        yield sim
    finally:
        pid = sim.pid
        sim.stop()
        assert pid is not None
        with pytest.raises(ProcessLookupError):
            os.kill(pid, 0)


class Spy:
    """The libfranka connection with every command and every raised error recorded, in order.

    ``jump`` = (cycle, joint, N·m) adds a torque step to one command (a fault below
    the bridge); ``on_cycle`` = (cycle, action) calls ``action()`` before that read.
    """

    def __init__(self, connection, jump=None, on_cycle=None):
        self.connection = connection
        self.events: list[str] = []
        self.policies: list[tuple[int, int]] = []  # the loop thread's (policy, priority) at each read
        self.jump = jump
        self.on_cycle = on_cycle

    def __getattr__(self, name):
        return getattr(self.connection, name)

    def start_torque_control(self):
        return _SpyActive(self, self.connection.start_torque_control())

    def writes_after_error(self) -> int:
        if "error" not in self.events:
            return 0
        return self.events[self.events.index("error"):].count("write")


class _SpyActive:
    def __init__(self, spy, active):
        self.spy, self.active, self.reads = spy, active, 0

    def readOnce(self):
        if self.spy.on_cycle is not None and self.reads == self.spy.on_cycle[0]:
            self.spy.on_cycle[1]()
        self.reads += 1
        self.spy.policies.append((os.sched_getscheduler(0), os.sched_getparam(0).sched_priority))
        return self._call(self.active.readOnce)

    def writeOnce(self, command):
        self.spy.events.append("write")
        jump = self.spy.jump
        if jump is not None and self.reads == jump[0]:
            tau = list(command.tau_J)
            tau[jump[1]] += jump[2]
            finished = command.motion_finished
            command = bridge.franka_module().Torques(tau)
            command.motion_finished = finished
        return self._call(self.active.writeOnce, command)

    def _call(self, method, *args):
        try:
            return method(*args)
        except Exception:
            self.spy.events.append("error")
            raise


class Stalling(Controller):
    """A controller that stops answering for ``stall`` seconds at ``at`` (a stuck computer)."""

    def __init__(self, inner, at, stall):
        super().__init__(inner.robot)
        self.inner, self.at, self.stall, self.done = inner, at, stall, False
        self.name = inner.name

    def reset(self):
        super().reset()
        self.inner.reset()

    def start(self, q, v):
        self.inner.start(q, v)
        self.done = False

    def compute(self, q, v, t):
        if t >= self.at and not self.done:
            import time

            self.done = True
            time.sleep(self.stall)
        return self.inner(q, v, t)


def _last_cycles(result, count=30):
    """The loop's figures and its last cycles (robot time, compute time, cycles missed, the robot's success rate)."""
    log = result.log
    compute = log.columns()["compute_us"]
    rows = [f"t {t:.3f} s  compute {c:6.0f} us  missed {m}  success rate {s:.2f}"
            for t, c, m, s in zip(log.t[-count:], compute[-count:], result.missed[-count:],
                                  result.success_rate[-count:], strict=True)]
    return f"loop: {result.metrics()}\ncompute p50 {np.median(compute):.0f} us, max {compute.max():.0f} us\n" + "\n".join(rows)


def _plan(arm, connection):
    status = bridge.check("sim", arm, connection)
    return status, LeadInCircle.from_start(Circle(*FR3_CIRCLE), status["flange_m"])


def _controller(name, arm, reference):
    from wbc import stacks

    return stacks.controller(name, arm, reference, stiffness=1500.0)


def _mujoco_error(arm, name, q0, reference, duration):
    from wbc.apps.scenario import Push, Scenario, run

    log = run(arm, _controller(name, arm, reference), Scenario(
        reference=reference, push=Push((0.0, 0.0, 0.0), duration, 0.0), duration=duration, q0=q0))
    return circle_metrics(log, reference)["mean_err_m"]


#: Attempts a test makes when the machine, not the bridge, made the robot stop one of its runs (below).
ATTEMPTS = 3

#: CPU time the hypervisor took from this machine during a run that excuses a lost-communication
#: abort [ms]: the robot waits 20 cycles.
STOLEN_MS = 20.0


def _stolen_ms() -> float | None:
    """CPU time the hypervisor has taken from this machine's cores since boot (``/proc/stat``'s steal) [ms]."""
    try:
        with open("/proc/stat") as stat:
            fields = stat.readline().split()
        return int(fields[8]) * 1000.0 / os.sysconf("SC_CLK_TCK")
    except (OSError, IndexError, ValueError):
        return None


def _stopped_by_the_machine(result, stolen_ms) -> bool:
    """Whether the robot stopped the run for what the machine did, not for what the bridge sent.

    Lost communication while the hypervisor took at least :data:`STOLEN_MS` of CPU from the
    machine during the run, or while the bridge answered every state it got within the cycle
    (no cycle missed on its side, every step's compute under 1 ms: the loss was in the delivery,
    seen once in CI at a 1-minute load of 1.7 with less steal than that, the loop at 990 Hz and
    its slowest step 0.77 ms); or a torque discontinuity although every command the bridge sent was
    within one clamp step of the one before: the robot then booked commands late or lost some
    and differenced the ones it got over one cycle (seen at a motion's start: 1498.5 N·m/s, three
    of the bridge's 0.4995 N·m steps).
    """
    if result.robot_errors == [bridge.COMMUNICATION_ABORT]:
        stolen = stolen_ms is not None and stolen_ms >= STOLEN_MS
        compute = result.log.columns()["compute_us"]
        answered = result.metrics()["missed_cycles"] == 0 and compute.size > 0 and compute.max() < 1e6 * bridge.CYCLE
        return stolen or answered
    smooth = result.metrics()["max_sent_tau_step_nm"] <= bridge.BRIDGE_TORQUE_RATE * bridge.CYCLE + 1e-5
    return result.robot_errors == [bridge.TORQUE_DISCONTINUITY] and smooth


#: Every ``bridge.run`` of the running test, with the CPU time stolen during it [ms] (``_recorded_runs``).
RUNS: list[tuple[bridge.HardwareRun, float | None]] = []


@pytest.fixture(autouse=True)
def _recorded_runs(monkeypatch):
    """Record every run of the bridge (the tests' own and ``wbc run``'s), with ``/proc/stat``'s steal around it."""
    RUNS.clear()
    run = bridge.run

    def recorded(*args, **kwargs):
        before = _stolen_ms()
        result = run(*args, **kwargs)
        after = _stolen_ms()
        RUNS.append((result, None if before is None or after is None else after - before))
        return result

    monkeypatch.setattr(bridge, "run", recorded)


def retried_after_machine_stops(test):
    """Run ``test`` again, on a simulator started afresh, when it failed and one of its runs was stopped by the machine.

    The shared 2-core machine is a virtual one, and its hypervisor now and then takes its CPUs
    away for longer than the robot waits: ``/proc/stat``'s steal time grew by 1.7 s during one
    10 s run that the robot aborted for lost communication, and compiled steps of about 100 us
    were timed at 1-5 ms. The robot then stops the motion, as it must
    (:func:`_stopped_by_the_machine`), whatever the test was about. Such a test is printed (its
    runs' last cycles, the CPU time stolen) and made again, up to :data:`ATTEMPTS` times; a failure
    with no such stop, or in every attempt, fails it.
    """

    @functools.wraps(test)
    def wrapper(*args, **kwargs):
        franka_sim = kwargs["franka_sim"]
        attempt = 1
        while True:
            RUNS.clear()
            try:
                return test(*args, **kwargs)
            except AssertionError:
                stops = [(run, stolen) for run, stolen in RUNS
                         if run.error is not None and _stopped_by_the_machine(run, stolen)]
                if not stops or attempt == ATTEMPTS:
                    raise
                for run, stolen in stops:
                    print(f"attempt {attempt}: {run.error}; CPU time stolen during it: {stolen} ms\n"
                          f"{_last_cycles(run)}")
            franka_sim.stop()
            franka_sim.start()
            attempt += 1

    return wrapper


def _run_on_a_fresh_robot(franka_sim, arm, name, seconds):
    """``name`` on the idle simulated robot for ``seconds``: ``(spy, status, reference, run)``."""
    spy = Spy(bridge.connect(franka_sim.host))
    status, reference = _plan(arm, spy)
    assert status["robot_mode"] == "Idle"
    assert status["current_errors"] == []
    return spy, status, reference, bridge.run(arm, _controller(name, arm, reference), reference, seconds, spy)


@pytest.mark.parametrize("name", ["osc", "impedance"])
@retried_after_machine_stops
def test_stack_tracks_the_circle_on_the_simulated_robot(franka_sim, arm, name, tmp_path):
    spy, status, reference, result = _run_on_a_fresh_robot(franka_sim, arm, name, TRACK_SECONDS)
    loop = result.metrics()
    assert result.error is None, f"{name}: the robot stopped the run: {result.error}\n{_last_cycles(result)}"
    assert loop["communication_aborts"] == 0, loop
    assert loop["torque_discontinuity_reflexes"] == 0, loop
    # The robot echoes tau_J_d in float32: the step is 0.999 N·m to its rounding.
    assert loop["max_sent_tau_step_nm"] <= bridge.BRIDGE_TORQUE_RATE * bridge.CYCLE + 1e-5

    # The log is complete: every robot millisecond is a row or a cycle the robot reports missed
    # (the machine is shared: a few may be), and nothing logged is undefined.
    log = result.log
    n = len(log.t)
    assert TRACK_SECONDS - bridge.CYCLE / 2 <= log.t[-1] <= TRACK_SECONDS + (1 + result.missed.max()) * bridge.CYCLE
    assert n + result.missed.sum() == round(log.t[-1] / bridge.CYCLE) + 1, f"{n} rows, {result.missed.sum()} missed"
    dt = np.diff(log.t)
    np.testing.assert_allclose(dt, result.period_s[1:], atol=1e-9, err_msg="t must follow the robot's clock")
    np.testing.assert_allclose(dt, (result.missed[1:] + 1) * bridge.CYCLE, atol=1e-9)
    for key, array in log.columns().items():
        assert array.shape == (n,), key
        assert np.all(np.isfinite(array)), f"{key} has NaN or inf"
    assert spy.events.count("write") == n, "one command per cycle"
    saved = np.load(result.save(tmp_path / "run.npz"))
    assert {"t", "q", "tau", "tau_sent", "period_s", "missed", "tau_measured"} <= set(saved.files)

    # Tracking: comparable to the same stack in wbc's own MuJoCo FR3 from the same start.
    on_robot = circle_metrics(log, reference)["mean_err_m"]
    in_mujoco = _mujoco_error(arm, name, np.array(status["q"]), reference, TRACK_SECONDS)
    both = f"{name}: {on_robot * 1e3:.2f} mm on the robot, {in_mujoco * 1e3:.2f} mm in MuJoCo"
    # Not bounded below: the simulated robot's runs vary with its timing (2.0-3.1 mm for osc
    # on the shared machine, against 3.9-4.1 mm in MuJoCo); the bridge must not make it worse.
    assert 0.0 < on_robot < 2.0 * in_mujoco, both
    assert on_robot < 0.02, f"{name}: {on_robot * 1e3:.1f} mm off the circle"


@pytest.mark.parametrize("name", ["jt", "osc-closed-form"])
@retried_after_machine_stops
def test_closed_form_laws_run_and_leave_gravity_to_the_robot(franka_sim, arm, name):
    """The closed forms (no torque band of their own) run without a reflex; the torque sent is theirs less gravity."""
    *_, result = _run_on_a_fresh_robot(franka_sim, arm, name, 1.0)
    assert result.error is None, result.error
    assert result.metrics()["torque_discontinuity_reflexes"] == 0
    log = result.log
    gravity = log.tau_applied - result.tau_sent
    for k in (0, len(log.t) // 2, len(log.t) - 1):
        expected = arm.compute_state(log.q[k], np.zeros(7)).h
        np.testing.assert_allclose(gravity[k], expected, atol=1e-9, err_msg="sent = applied - g(q)")
    assert np.max(np.abs(gravity[0])) > 10.0


@retried_after_machine_stops
def test_only_the_motion_runs_real_time_and_the_simulator_never(franka_sim, arm):
    """libfranka raises the connecting thread to SCHED_FIFO and leaves it there: the bridge keeps that to the loop.

    A simulator started from a real-time thread inherits its policy, and one running flat out at
    SCHED_FIFO trips the kernel's real-time throttling, which stalls the client's loop with it
    (the communication aborts seen on the shared machine).
    """
    before = (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority)
    assert before[0] != os.SCHED_FIFO, "the test thread must start without real-time priority"
    spy = Spy(bridge.connect(franka_sim.host))
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before, "connect gives it back"
    assert os.sched_getscheduler(franka_sim.pid) == os.SCHED_OTHER, "the simulator runs at normal priority"
    _, reference = _plan(arm, spy)
    result = bridge.run(arm, _controller("osc", arm, reference), reference, 0.3, spy)
    assert result.error is None, result.error
    highest = os.sched_get_priority_max(os.SCHED_FIFO)
    assert set(spy.policies) == {(os.SCHED_FIFO, highest)}, "every cycle of the loop at libfranka's priority"
    assert result.realtime_priority == highest == result.metrics()["realtime_priority"]
    assert (os.sched_getscheduler(0), os.sched_getparam(0).sched_priority) == before, "and given back after it"
    with FrankaSim(log_path=None) as second:  # started after a connection and a run
        assert os.sched_getscheduler(second.pid) == os.SCHED_OTHER


@retried_after_machine_stops
def test_a_stall_is_the_robots_communication_error(franka_sim, arm):
    spy = Spy(bridge.connect(franka_sim.host))
    _, reference = _plan(arm, spy)
    controller = Stalling(_controller("osc", arm, reference), at=0.5, stall=0.1)
    result = bridge.run(arm, controller, reference, 3.0, spy)
    assert result.error_kind == "reflex", result.error
    assert bridge.COMMUNICATION_ABORT in result.error, result.error
    assert bridge.COMMUNICATION_ABORT in result.robot_errors
    assert result.metrics()["communication_aborts"] == 1
    assert spy.writes_after_error() == 0, spy.events[-5:]
    assert result.log.t[-1] < 1.0, "the run stopped at the stall"


@retried_after_machine_stops
def test_a_torque_jump_is_the_robots_discontinuity_reflex_and_recovery_runs_when_asked(franka_sim, arm):
    spy = Spy(bridge.connect(franka_sim.host), jump=(300, 0, 5.0))
    _, reference = _plan(arm, spy)
    result = bridge.run(arm, _controller("osc", arm, reference), reference, 3.0, spy, recover=True)
    assert result.error_kind == "reflex", result.error
    assert bridge.TORQUE_DISCONTINUITY in result.error
    assert result.metrics()["torque_discontinuity_reflexes"] == 1
    assert spy.writes_after_error() == 0, spy.events[-5:]
    assert result.recovered
    after = bridge.check(franka_sim.host, arm, spy)
    assert after["current_errors"] == [], after
    assert after["robot_mode"] == "Idle"


@retried_after_machine_stops
def test_without_recover_the_robot_keeps_its_error(franka_sim, arm):
    spy = Spy(bridge.connect(franka_sim.host), jump=(100, 3, -5.0))
    _, reference = _plan(arm, spy)
    result = bridge.run(arm, _controller("impedance", arm, reference), reference, 2.0, spy)
    assert not result.recovered
    assert bridge.TORQUE_DISCONTINUITY in result.robot_errors
    assert bridge.check(franka_sim.host, arm, spy)["robot_mode"] == "Reflex"


@retried_after_machine_stops
def test_a_lost_connection_is_the_robots_network_error(franka_sim, arm):
    spy = Spy(bridge.connect(franka_sim.host))
    _, reference = _plan(arm, spy)
    spy.on_cycle = (200, franka_sim.kill)
    result = bridge.run(arm, _controller("osc", arm, reference), reference, 3.0, spy)
    assert result.error_kind == "network", result.error
    assert "UDP" in result.error or "Net" in result.error, result.error
    assert result.error, "the robot's error text is kept"
    assert spy.writes_after_error() == 0, spy.events[-5:]
    assert len(result.log.t) <= 201


@retried_after_machine_stops
def test_cli_check_reports_the_robot_and_moves_nothing(franka_sim, capsys):
    import json

    code, out, err = call_cli(["run", "--host", franka_sim.host, "--check", "--json"], capsys)
    assert code == 0, err
    status = json.loads(out)
    assert status["robot_mode"] == "Idle"
    assert status["current_errors"] == []
    assert status["gravity_reported"] is False
    code, out, err = call_cli(["run", "--host", franka_sim.host, "--controller", "osc"], capsys)
    assert code == 2
    assert out == ""
    assert err.count("\n") == 1, err
    assert "--yes" in err, err
    code, out, _ = call_cli(["run", "--host", franka_sim.host, "--check", "--json"], capsys)
    assert json.loads(out)["q"] == pytest.approx(status["q"], abs=1e-6), "nothing moved"


@retried_after_machine_stops
def test_cli_run_reports_the_push_keys_and_the_loop(franka_sim, capsys, tmp_path):
    import json

    log = tmp_path / "run.csv"
    code, out, err = call_cli([
        "run", "--host", franka_sim.host, "--controller", "osc", "--duration", "1.5", "--yes", "--json",
        "--log", str(log)], capsys)
    assert code == 0, err
    metrics = json.loads(out)
    for key in ("mean_err_m", "step_us_p99", "max_tau_rate_nm_s", "qp_failures", "steps", "loop_rate_hz",
                "missed_cycles", "communication_aborts", "torque_discontinuity_reflexes", "robot_error",
                "realtime_priority"):
        assert key in metrics, key
    assert metrics["steps"] + metrics["missed_cycles"] >= 1501
    assert metrics["loop_rate_hz"] > 0
    header = log.read_text().splitlines()[0].split(",")
    assert {"t", "q0", "tau_sent0", "period_s", "missed"} <= set(header)


def test_cli_unreachable_robot_is_one_line(capsys):
    try:
        bridge.franka_module()
    except WbcError as error:
        _unavailable(str(error))
    code, _, err = call_cli(["run", "--host", free_loopback_address(), "--check"], capsys)
    assert code == 2
    assert err.startswith("wbc run: error: cannot connect to 127.0.0."), err
    assert err.count("\n") == 1, err
    assert "Traceback" not in err


def test_simulator_binds_loopback_only():
    with pytest.raises(WbcError, match="loopback"):
        FrankaSim("0.0.0.0", python=simulator_python() or "python")


class Failing(Stalling):
    """A controller that raises at ``at`` (a bug, a NaN state)."""

    def compute(self, q, v, t):
        if t >= self.at:
            msg = "the controller's own failure"
            raise FloatingPointError(msg)
        return self.inner(q, v, t)


@retried_after_machine_stops
def test_a_controller_failure_ends_the_motion_cleanly(franka_sim, arm):
    """The bridge finishes the motion (the robot is left idle, without errors) and reports the failure."""
    spy = Spy(bridge.connect(franka_sim.host))
    _, reference = _plan(arm, spy)
    controller = Failing(_controller("osc", arm, reference), at=0.3, stall=0.0)
    result = bridge.run(arm, controller, reference, 2.0, spy)
    assert result.error_kind == "controller"
    assert "the controller's own failure" in result.error
    # It ended on the first step at or after 0.3 s. The robot may have missed cycles just before it
    # (the shared machine): the step before it is then further back, by the cycles it reports missed.
    t = result.log.t
    assert t[-2] < 0.3 <= t[-1], t[-3:]
    assert t[-1] - t[-2] == pytest.approx((1 + result.missed[-1]) * bridge.CYCLE, abs=1e-9)
    assert "error" not in spy.events, "the robot saw a clean end, not an abort"
    after = bridge.check(franka_sim.host, arm, spy)
    assert after["robot_mode"] == "Idle", after
    assert after["current_errors"] == [], after


@retried_after_machine_stops
def test_the_bridge_stops_a_joint_before_the_robots_velocity_limit(franka_sim, arm):
    """With velocity limits of 0.02 rad/s the lead-in passes 95 % of one: the bridge ends the motion itself."""
    import dataclasses

    from wbc.robot import JointLimits

    limits = arm.limits
    slow = dataclasses.replace(arm, limits=JointLimits(limits.q_lower, limits.q_upper, np.full(7, 0.02), limits.tau_max))
    spy = Spy(bridge.connect(franka_sim.host))
    _, reference = _plan(slow, spy)
    result = bridge.run(slow, _controller("osc", arm, reference), reference, 3.0, spy)
    assert result.error_kind == "guard", result.error
    assert "velocity limit" in result.error
    assert len(result.log.t) > 3, "the arm moved before the guard"
    v_last = np.abs(result.log.qd[-1])
    assert np.any(v_last > bridge.VELOCITY_GUARD * 0.02)
    assert np.all(np.abs(result.log.qd[:-1]) <= bridge.VELOCITY_GUARD * 0.02), "stopped at the first excess"
    assert "error" not in spy.events
    assert bridge.check(franka_sim.host, arm, spy)["robot_mode"] == "Idle"


@retried_after_machine_stops
def test_ctrl_c_ends_the_motion_cleanly(franka_sim, arm):
    """SIGINT mid-run: the bridge finishes the motion (no abort), the robot is left idle, SIGINT's handler is back."""
    import signal

    spy = Spy(bridge.connect(franka_sim.host))
    _, reference = _plan(arm, spy)
    spy.on_cycle = (200, lambda: os.kill(os.getpid(), signal.SIGINT))
    before = signal.getsignal(signal.SIGINT)
    result = bridge.run(arm, _controller("osc", arm, reference), reference, 3.0, spy)
    assert result.error_kind == "interrupted", result.error
    assert len(result.log.t) < 400
    assert "error" not in spy.events
    assert signal.getsignal(signal.SIGINT) is before
    assert bridge.check(franka_sim.host, arm, spy)["robot_mode"] == "Idle"


def test_the_loop_runs_without_the_cyclic_collector_and_gives_it_back(monkeypatch):
    """A collection stalls the interpreter for milliseconds in a big process: the motion runs with it off, after one."""
    import gc

    import wbc
    from wbc.apps.hardware import franka

    seen = []

    def loop(*args, **kwargs):
        seen.append(gc.isenabled())
        return None, None

    class Active:
        def readOnce(self):
            return object(), 0.001

    class Connection:
        def read_once(self):
            return object()

        def start_torque_control(self):
            return Active()

    monkeypatch.setattr(franka, "franka_module", lambda: type("F", (), {})())
    monkeypatch.setattr(franka, "_franka_errors", lambda module: (RuntimeError,))
    monkeypatch.setattr(franka, "warm_up", lambda controller, state: None)
    monkeypatch.setattr(franka, "_loop", loop)
    monkeypatch.setattr(franka, "assemble", lambda *args: type("Run", (), {})())
    assert gc.isenabled()
    franka.run(wbc.fr3(), object(), object(), 0.01, Connection())
    assert seen == [False]
    assert gc.isenabled()

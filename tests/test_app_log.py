"""The applications' one log (:class:`wbc.apps.log.Log`) and one scenario (:class:`wbc.apps.scenario.Scenario`)."""

from __future__ import annotations

import csv
import math
from types import SimpleNamespace

import numpy as np
import pytest

from wbc.apps import balance, biped_walk, walk, wipe
from wbc.apps.log import Columns, LeggedColumns, Log
from wbc.apps.scenario import Push, Scenario, directed_push
from wbc.exceptions import TaskDefinitionError


class Counter(Columns):
    """A column set of two columns: the step index and a (2, 2) block of it."""

    names = ("k", "block")

    def before(self, log, runner, k, t, q, v):
        log.append("k", k)

    def after(self, log, runner, k, t, q, v, tau, compute_us):
        log.append("block", np.full((2, 2), float(k)))


def test_log_columns_append_array_and_attributes():
    log = Log(Counter(), owner="me")
    assert log.names == ("k", "block") and len(log) == 0 and log.k == [] and log.owner == "me"
    for k in range(3):
        log.before(None, k, 0.0, None, None)
        log.after(None, k, 0.0, None, None, None, 0.0)
    assert len(log) == 3 and "block" in log and "t" not in log
    assert log.array("block").shape == (3, 2, 2)
    first = log.array("k")
    assert log.array("k") is first  # made once
    log.append("k", 3)
    np.testing.assert_array_equal(log.array("k"), [0, 1, 2, 3])  # made again after a new value
    log.append("extra", 1.5)  # a new column is declared on its first value
    assert log.names[-1] == "extra" and log.column("extra") == [1.5]


@pytest.mark.parametrize(("make", "message"), [
    (lambda: Log(Counter(), Counter()), "log column 'k' is declared twice"),
    (lambda: Log(Counter(), k=1), "log context 'k' is taken"),
    (lambda: Log(save=1), "log context 'save' is taken"),
    (lambda: Log().column("nope"), "the log has no column 'nope'; columns: none"),
    (lambda: Log(Counter()).save("log.txt"), r"log path must end in .npz or .csv, got 'log.txt'"),
])
def test_log_errors(make, message):
    with pytest.raises(TaskDefinitionError, match=message):
        make()


def test_log_unknown_attribute_is_an_attribute_error():
    with pytest.raises(AttributeError, match="no attribute or column 'nope'"):
        _ = Log(Counter()).nope


def test_log_saves_npz_and_csv(tmp_path):
    log = Log()
    for k in range(4):
        log.append("t", 0.001 * k)
        log.append("f", np.array([[k, 2 * k], [3 * k, 4 * k]], dtype=float))
        log.append("state", ["stance", "swing"][k % 2])
    npz = np.load(log.save(tmp_path / "log.npz", {"time": "t", "f": "f"}))
    assert npz.files == ["time", "f"]
    np.testing.assert_array_equal(npz["f"][3], [[3, 6], [9, 12]])
    with log.save(tmp_path / "sub" / "log.csv").open() as stream:
        rows = list(csv.reader(stream))
    assert rows[0] == ["t", "f_0_0", "f_0_1", "f_1_0", "f_1_1", "state"]
    assert rows[3] == ["0.002", "2", "4", "6", "8", "stance"]
    assert len(rows) == 5


def test_legged_columns_read_the_controller_and_the_plant():
    """Tilt against the closed form, forces by contact order, an inactive contact's fill, no state NaN."""
    angle = math.radians(30.0)
    R = np.array([[1.0, 0.0, 0.0], [0.0, math.cos(angle), -math.sin(angle)], [0.0, math.sin(angle), math.cos(angle)]])
    contacts = [SimpleNamespace(name=n, active=a) for n, a in (("a", True), ("b", False), ("c", True))]
    controller = SimpleNamespace(contacts=contacts, forces={"a": np.array([1.0, 2.0, 3.0]), "c": np.arange(6.0)},
                                 last_state=None)
    mj = np.ones((3, 3))
    runner = SimpleNamespace(robot=SimpleNamespace(base_rotation=lambda q: R), sim=SimpleNamespace(foot_forces=lambda: mj),
                             result=SimpleNamespace(rung=SimpleNamespace(value="qp")))
    q = np.arange(10.0)
    tau = np.full(3, 7.0)
    for inactive, expected in ((0.0, 0.0), (math.nan, math.nan)):
        log = Log(LeggedColumns(controller, inactive=inactive))  # type: ignore[arg-type]
        log.after(runner, 0, 0.25, q, np.zeros(9), tau, 12.5)
        tau[0] = -1.0  # the log keeps its own copy
        assert log.t == [0.25] and log.step_us == [12.5] and log.rung == ["qp"]
        assert log.tilt[0] == pytest.approx(30.0, abs=1e-12)
        np.testing.assert_array_equal(log.base[0], [0.0, 1.0, 2.0])
        np.testing.assert_array_equal(log.joints[0], q[7:])
        assert np.all(np.isnan(log.com[0]))
        forces = log.array("qp_forces")[0]
        np.testing.assert_array_equal(forces[[0, 2]], [[1.0, 2.0, 3.0], [0.0, 1.0, 2.0]])
        np.testing.assert_array_equal(forces[1], np.full(3, expected))
        assert log.tau[0][0] == 7.0
        tau[0] = 7.0


def test_legacy_constructors_build_the_one_scenario():
    s = balance.Scenario(robot="g1", duration=2.0, push_force=60.0, push_direction=(0.0, 2.0, 0.0), push_start=0.5,
                         task="reach", contacts_off=["left_foot"])
    assert type(s) is Scenario and isinstance(s.settings, balance.BalanceSettings)
    np.testing.assert_array_equal(s.push.force, [0.0, 60.0, 0.0])  # the magnitude along the normalised direction
    assert (s.push_force, s.push_start, s.push_duration, s.push_body) == (60.0, 0.5, 0.1, None)
    assert s.task == "reach" and s.contacts_off == ("left_foot",) and s.robot == "g1" and s.pushed
    w = walk.Scenario(gait="pace", speed=(0.25, 0), duration=3.0, commands=[(1.0, 0.1, 0.0, 0.0, "trot")])
    assert (w.gait, w.speed, w.yaw_rate, w.commands) == ("pace", (0.25, 0.0), 0.0, ((1.0, 0.1, 0.0, 0.0, "trot"),))
    assert w.robot == "go2" and not w.pushed and w.push.start == 2.0
    b = biped_walk.BipedScenario(speed=(0.3, 0.0), footsteps="steps.csv")
    assert (b.robot, b.duration, b.footsteps) == ("g1", 20.0, "steps.csv")
    arm = Scenario()
    assert arm.push_force == 30.0 and arm.settings is None
    with pytest.raises(AttributeError, match="no attribute 'gait'"):
        _ = arm.gait


@pytest.mark.parametrize(("make", "message"), [
    (lambda: balance.Scenario(push_force=10.0, push_direction=(0.0, 0.0, 0.0)), "push_direction must be a non-zero vector"),
    (lambda: balance.Scenario(push_force=-1.0), "push_force must be >= 0, got -1"),
    (lambda: balance.Scenario(task="dance"), r"task must be one of \[None, 'reach', 'momentum'\], got 'dance'"),
    (lambda: balance.Scenario(contacts_off=(3,)), r"contacts_off must be contact names \(strings\), got \(3,\)"),
    (lambda: walk.Scenario(gait="gallop"), "gait must be one of .*got 'gallop'"),
    (lambda: walk.Scenario(speed=(0.1,)), "speed must have shape"),
    (lambda: walk.Scenario(commands=((0.0, 0.1, 0.0, 0.0, "fly"),)), "a command row is .*got"),
    (lambda: biped_walk.BipedScenario(yaw_rate=math.nan), "yaw_rate must be finite"),
    (lambda: Scenario(robot=""), "robot must be a robot's name"),
    (lambda: Scenario(settings={"gait": "trot"}), "settings must be an application's settings"),
    (lambda: directed_push(1.0, (1.0, 0.0), 0.0, 1.0), "push_direction must have shape"),
    (lambda: balance.run(walk.Scenario()), "wbc balance runs a Scenario whose settings are a BalanceSettings, "
                                          "got WalkSettings"),
    (lambda: walk.run(Scenario(push=Push(force=(0.0, 0.0, 0.0)))), "wbc walk runs a Scenario whose settings are a "
                                                                  "WalkSettings, got NoneType"),
    (lambda: wipe.run_wipe(balance.Scenario()), "wbc wipe runs a Scenario whose settings are a WipeScenario"),
])
def test_scenario_errors(make, message):
    with pytest.raises(TaskDefinitionError, match=message):
        make()


class Ramp(Columns):
    """Two array columns written in place: the step index and a (2,) row of it; an int column of its square."""

    names = ("k", "row", "square")
    shapes = {"k": (), "row": (2,), "square": ()}  # noqa: RUF012 - a test's own set
    dtypes = {"square": np.int64}  # noqa: RUF012

    def after(self, log, runner, k, t, q, v, tau, compute_us):
        a, i = log.rows.arrays, log.rows.row
        a["k"][i] = k
        a["row"][i] = (k, -k)
        a["square"][i] = k * k


def _fill(log, steps):
    log.start(None)
    for k in range(steps):
        log.after(None, k, 0.0, None, None, None, 0.0)
    return log


@pytest.mark.parametrize(("capacity", "chunk", "streams"), [
    (10, 16, False),  # sized for the run up front
    (None, None, False),  # unknown length: grown by doubling, never streamed
    (None, 8, True),  # unknown length: moved to a store past its chunk
    (100, 8, True),  # longer than its chunk: streamed from the first step
])
def test_array_columns_hold_every_step_sized_grown_or_streamed(capacity, chunk, streams, tmp_path):
    steps = 10 if capacity == 10 else 100
    log = _fill(Log(Ramp(), capacity=capacity, chunk=chunk, folder=tmp_path), steps)
    assert len(log) == steps and (log.stream is not None) == streams
    np.testing.assert_array_equal(log.k, np.arange(steps))
    np.testing.assert_array_equal(log.array("row"), np.column_stack([np.arange(steps), -np.arange(steps)]))
    assert log.square.dtype == np.int64
    np.testing.assert_array_equal(log.square, np.arange(steps) ** 2)
    if streams:
        assert all(len(buffer) == 8 for buffer in log.stream.buffers.values()), "memory: one chunk"
        assert isinstance(log.k, np.memmap) and len(log.stream) == steps
    elif capacity is None:
        assert len(log.rows.arrays["k"]) == 128, "grown by doubling from Rows.START (64)"


def test_array_columns_adopted_and_their_errors():
    log = Log()
    log.adopt({"t": np.arange(3.0), "x": np.ones((3, 2))})
    assert len(log) == 3 and log.names == ("t", "x") and log.x.shape == (3, 2)
    with pytest.raises(TaskDefinitionError, match="log column 'x' is an array column"):
        log.append("x", 1.0)
    with pytest.raises(TaskDefinitionError, match="log column 't' is declared twice"):
        log.adopt({"t": np.zeros(3)})
    with pytest.raises(TaskDefinitionError, match=r"log columns of different lengths: \[2, 3\]"):
        Log().adopt({"a": np.zeros(3), "b": np.zeros(2)})
    filled = _fill(Log(Ramp(), capacity=4), 2)
    with pytest.raises(TaskDefinitionError, match="log column 'late' is declared after the log's first step"):
        filled.declare("late", ())


@pytest.mark.parametrize("chunk", [None, 8])
def test_array_rows_extended_in_blocks_are_the_rows_written_one_by_one(chunk, tmp_path):
    from wbc.apps.stream import Rows

    rows = Rows(chunk=chunk, folder=tmp_path)
    rows.declare("k", ())
    rows.declare("kk", (2,))
    for start, stop in ((0, 5), (5, 6), (6, 29), (29, 100)):
        k = np.arange(start, stop, dtype=float)
        rows.extend({"k": k, "kk": np.column_stack([k, k * k])})
    assert len(rows) == 100 and (rows.store is not None) == (chunk is not None)
    np.testing.assert_array_equal(rows.column("k"), np.arange(100.0))
    np.testing.assert_array_equal(rows.column("kk")[:, 1], np.arange(100.0) ** 2)
    blocks = [c["k"] for c in rows.chunks(("k",))]
    np.testing.assert_array_equal(np.concatenate(blocks), np.arange(100.0))

"""``wbc bench`` and :mod:`wbc.apps.bench`: the benchmark runs and reports every field.

Runs are a few dozen steps. Timing values are never asserted on (machines are
shared and noisy): only that they are there, finite and consistent.
"""

from __future__ import annotations

import json
import math

import pytest
from helpers import call_cli
from matplotlib.image import imread

from wbc.apps.bench import (
    CLOSED_FORM,
    PHASES,
    ROW_KEYS,
    STACKS,
    UnknownStack,
    configurations,
    run_benchmark,
    warm_start_settings,
)
from wbc.exceptions import SolverNotAvailable, WbcError
from wbc.solve import available_solvers

STEPS, WARMUP = 40, 5


@pytest.fixture(scope="module")
def result():
    """Every stack on every available solver, a few steps each."""
    return run_benchmark(steps=STEPS, warmup=WARMUP)


def finite_number(value) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def check_report(report: dict) -> None:
    assert set(report) == {"machine", "versions", "rows"}
    machine = report["machine"]
    assert isinstance(machine["cpu"], str) and machine["cpu"]
    assert isinstance(machine["cores"], int) and machine["cores"] >= 1
    assert isinstance(machine["os"], str) and machine["os"]
    for lib in ("numpy", "pinocchio", "mujoco", "proxsuite", "qpsolvers", "osqp", "daqp", "quadprog", "python"):
        assert isinstance(report["versions"][lib], str), lib
    rows = report["rows"]
    assert rows
    jt_rows = [r for r in rows if r["stack"] == "jt"]
    assert len(jt_rows) == 1
    assert jt_rows[0]["ratio_to_jt"] == 1.0
    for row in rows:
        assert tuple(row) == ROW_KEYS
        assert isinstance(row["stack"], str) and row["stack"] in STACKS
        assert isinstance(row["solver"], str)
        assert isinstance(row["warm_start"], bool)
        for key in ("p50_us", "p99_us", "max_us", "mean_err_m", "ratio_to_jt"):
            assert finite_number(row[key]) and row[key] > 0, (row["stack"], row["solver"], key, row[key])
        assert row["p50_us"] <= row["p99_us"] <= row["max_us"]
        assert finite_number(row["deadline_miss_1khz"]) and 0.0 <= row["deadline_miss_1khz"] <= 1.0
        phases = row["phase_p50_us"]
        assert tuple(phases) == PHASES
        for phase in PHASES:
            assert finite_number(phases[phase]) and phases[phase] >= 0, (row["solver"], phase)
        assert row["iterations_p50"] is None or (finite_number(row["iterations_p50"]) and row["iterations_p50"] >= 0)
        assert isinstance(row["failures"], int) and 0 <= row["failures"] <= STEPS
        if row["solver"] == CLOSED_FORM:
            assert phases["solve"] == 0.0
            assert row["failures"] == 0
        # the native back-ends and the closed forms are held to 1 ms; the qpsolvers ones are measured, exempt
        assert row["realtime"] is (row["solver"] in (CLOSED_FORM, "proxsuite", "daqp-native")), row["solver"]


def test_every_stack_solver_and_warm_start_reports_every_field(result):
    report = result.to_json()
    check_report(report)
    json.dumps(report, allow_nan=False)
    seen = {(r["stack"], r["solver"], r["warm_start"]) for r in report["rows"]}
    assert ("jt", CLOSED_FORM, False) in seen
    assert ("osc-closed-form", CLOSED_FORM, False) in seen
    for stack in ("impedance", "osc", "hybrid"):
        for solver in available_solvers():
            for warm in warm_start_settings(solver):
                assert (stack, solver, warm) in seen
    # the native path warm-starts; qpsolvers back-ends that take a warm start run both ways
    assert warm_start_settings("proxsuite") == (True,)
    assert warm_start_settings("proxqp") == (False, True)
    assert warm_start_settings("quadprog") == (False,)


def test_the_qpsolvers_rows_are_marked_not_real_time_in_the_table(result):
    """The decision on the qpsolvers rows: measured, reported, marked "(not real-time)" with the reason."""
    table = result.to_markdown()
    assert "| osqp (not real-time) |" in table
    assert "| proxsuite (not real-time)" not in table and "| daqp-native (not real-time)" not in table
    assert "OSQP's ADMM at wbc's accuracy (eps 1e-7)" in table


def test_rows_time_only_the_steps_after_the_warm_up(result):
    for row in result.rows:
        assert row.total_us.shape == (STEPS - WARMUP,)
        assert row.brake.shape == (STEPS,)
        for phase in PHASES:
            assert row.phase_us[phase].shape == (STEPS - WARMUP,)


def test_markdown_table_has_one_line_per_row(result):
    text = result.to_markdown("wbc bench")
    table = [line for line in text.splitlines() if line.startswith("| `")]
    assert len(table) == len(result.rows)
    assert result.machine["cpu"] in text


def test_unknown_names_are_refused_with_the_available_ones():
    with pytest.raises(SolverNotAvailable, match="available solvers: proxsuite"):
        configurations(["osc"], ["foo"])
    with pytest.raises(UnknownStack, match="available stacks: jt"):
        configurations(["nope"], None)
    with pytest.raises(WbcError, match="steps must exceed warmup"):
        run_benchmark(steps=10, warmup=10)


def test_jt_always_runs_as_the_reference():
    configs = configurations(["osc"], ["proxsuite"])
    assert [(c.stack, c.solver) for c in configs] == [("jt", CLOSED_FORM), ("osc", "proxsuite")]


def test_cli_refuses_an_unknown_solver_in_one_line(capsys):
    code, out, err = call_cli(["bench", "--solvers", "foo", "--steps", "20"], capsys)
    assert code != 0
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1
    assert "'foo'" in lines[0]
    for name in available_solvers():
        assert name in lines[0]


def test_cli_json_is_one_object_in_the_issue_shape(capsys):
    argv = ["bench", "--stacks", "osc", "--solvers", "proxsuite,daqp", "--steps", "30", "--warmup", "5", "--json"]
    code, out, err = call_cli(argv, capsys)
    assert code == 0, err
    report = json.loads(out)
    check_report(report)
    assert [(r["stack"], r["solver"], r["warm_start"]) for r in report["rows"]] == [
        ("jt", CLOSED_FORM, False), ("osc", "proxsuite", True), ("osc", "daqp", False), ("osc", "daqp", True),
    ]
    assert "wbc bench [" in err  # the progress bar, on stderr


def test_cli_out_writes_the_table_the_json_and_the_chart(tmp_path, capsys):
    out_dir = tmp_path / "bench"
    argv = ["bench", "--stacks", "impedance", "--solvers", "proxsuite", "--steps", "30", "--warmup", "5",
            "--out", str(out_dir), "--no-progress"]
    code, out, err = call_cli(argv, capsys)
    assert code == 0, err
    assert "| `impedance` | proxsuite | warm |" in out
    check_report(json.loads((out_dir / "bench.json").read_text()))
    assert "| `jt` | closed-form |" in (out_dir / "bench.md").read_text()
    image = imread(out_dir / "bench.png")
    assert image.ndim == 3 and image.shape[0] > 300 and image.shape[1] > 500


def test_a_spent_budget_stops_the_row_and_counts_the_steps_not_run():
    result = run_benchmark(stacks=["osc"], solvers=["proxsuite"], steps=30, warmup=5, budget_s=1e-9)
    report = result.to_json()
    for row, summary in zip(result.rows, report["rows"]):
        assert row.unrun == 29  # the first step spends the budget
        assert summary["failures"] >= 29
        assert summary["mean_err_m"] is None  # no physical result from a stopped run
        assert math.isfinite(summary["p50_us"])
    assert "not run: budget spent" in result.to_markdown()


def test_a_floating_base_row_reports_the_qp_size_and_the_closed_form_ratio():
    """``go2-stand``: the contact QP on the Go2's four feet, timed with the closed-form contact inverse dynamics."""
    from wbc.apps import bench_legged

    row = bench_legged.run_row("go2-stand", duration=0.2)
    assert set(row) == set(bench_legged.ROW_KEYS)
    # x = (qdd (18), f (4 x 3)); 6 base rows + 12 contact rows; torque, joint-position and friction rows.
    assert (row["variables"], row["equalities"]) == (30, 18)
    assert row["inequalities"] > 0
    assert row["qp_failures"] == 0 and not row["fell"]
    assert row["steps"] == 200 and row["p50_us"] > 0.0 and row["closed_form_p50_us"] > 0.0
    assert row["ratio_to_closed_form"] == pytest.approx(row["p50_us"] / row["closed_form_p50_us"])
    assert sum(row["path_share"].values()) == pytest.approx(1.0)
    assert "| `go2-stand` | daqp-native | 30 / 18 |" in bench_legged.to_markdown([row]).replace(
        f" / {row['inequalities']} ", " ")


def test_the_momentum_row_runs_its_tasks_on_the_compiled_step():
    """``g1-momentum``: level 1 damps the angular momentum and holds the base's posture, compiled; its twin numpy."""
    from wbc.apps import bench_legged

    row = bench_legged.run_row("g1-momentum", duration=0.1)
    assert row["qp_failures"] == 0 and not row["fell"]
    # The first step sets the targets and anchors on the numpy path; every other is the kernel's.
    assert row["path_share"].get("kkt", 0.0) <= 1.5 / row["steps"]
    assert sum(share for path, share in row["path_share"].items() if path.startswith("compiled-")) > 0.98
    twin = bench_legged.run_row("g1-momentum-numpy", duration=0.06)
    assert set(twin["path_share"]) <= {"kkt", "equality-first", "levels"}


def test_the_trot_row_times_the_walkers_controller_through_contact_switches_on_the_compiled_step():
    """``go2-trot``: the ``wbc walk`` trot at 0.5 m/s, lift-offs and touchdowns included, every step compiled."""
    from wbc.apps import bench_legged

    row = bench_legged.run_row("go2-trot", duration=0.9)  # the stand (0.5 s), then the trot's first strides
    assert set(row) == set(bench_legged.ROW_KEYS) | set(bench_legged.TROT_KEYS)
    assert row["qp_failures"] == 0 and not row["fell"]
    assert row["steps"] == 900 and sum(row["path_share"].values()) == pytest.approx(1.0)
    assert all(path.startswith("compiled-") for path in row["path_share"]), row["path_share"]
    assert row["walker_p50_us"] >= row["p50_us"] > 0.0
    assert "| `go2-trot` | daqp-native |" in bench_legged.to_markdown([row])


def test_the_trot_entry_gives_the_walkers_controller():
    import wbc
    from wbc.walker import Walker

    controller = wbc.stacks.controller("go2-trot")
    assert type(controller) is wbc.QPController and controller.compiled_reason == ""
    assert isinstance(controller.walker, Walker) and controller.walker.controller is controller
    assert "go2-trot" in wbc.stacks.names(floating=True)


def test_an_unknown_floating_base_row_is_refused():
    from wbc.apps import bench_legged
    from wbc.exceptions import TaskDefinitionError

    with pytest.raises(TaskDefinitionError, match="go3-stand"):
        bench_legged.check_stacks(["go3-stand"])


def test_every_row_times_the_jt_law_on_its_own_states():
    """The same-states ratio: the J^T law timed in each row's loop, so a drift of the machine between rows cancels."""
    result = run_benchmark(stacks=["osc"], solvers=["daqp"], steps=300, warmup=50)
    rows = {r["stack"]: r for r in result.summaries()}
    for name, row in rows.items():
        jt = row["jt_same_states_p50_us"]
        assert finite_number(jt) and jt > 0, name
        assert row["ratio_to_jt_same_states"] == pytest.approx(row["p50_us"] / jt)
    assert "ratio to jt, same states" in result.to_markdown()


def test_the_g1_walk_row_times_the_walkers_controller_through_sole_switches_on_the_compiled_step():
    """``g1-walk``: ``wbc walk --robot g1`` at 0.3 m/s, the first sole ramped off and swung, every step compiled."""
    from wbc.apps import bench_legged

    row = bench_legged.run_row("g1-walk", duration=1.6)  # the stand (1 s), double support, the first swing
    assert set(row) == set(bench_legged.ROW_KEYS) | set(bench_legged.TROT_KEYS)
    assert row["qp_failures"] == 0 and not row["fell"]
    assert row["steps"] == 1600 and sum(row["path_share"].values()) == pytest.approx(1.0)
    assert all(path.startswith("compiled-") for path in row["path_share"]), row["path_share"]
    assert row["walker_p50_us"] >= row["p50_us"] > 0.0
    assert "| `g1-walk` | daqp-native |" in bench_legged.to_markdown([row])


def test_the_g1_walk_entry_gives_the_biped_walkers_controller():
    import wbc
    from wbc.biped_walker import BipedWalker

    controller = wbc.stacks.controller("g1-walk")
    assert type(controller) is wbc.QPController and controller.compiled_reason == ""
    assert isinstance(controller.walker, BipedWalker) and controller.walker.controller is controller
    assert controller.robot.name == "g1" and "g1-walk" in wbc.stacks.names(floating=True)

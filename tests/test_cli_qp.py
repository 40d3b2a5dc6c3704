"""``wbc push`` with the QP controllers: report, torque limits, joint ranges, refusals.

The QP runs are the slow part of the suite (a 4.5 s run is 4500 QP steps), so
each distinct command line runs once per session (``report`` below) and the
tests read its JSON. 4.5 s of simulated time puts the default push window
(3 s to 4 s) inside the run.
"""

from __future__ import annotations

import contextlib
import ctypes
import io
import json
import math

import pytest

from wbc.apps.cli import main
from wbc.solve import available_solvers

DURATION = "4.5"

_reports: dict[tuple[str, ...], dict] = {}


def report(*argv: str) -> dict:
    """``wbc push --json --duration 4.5 ARGV``, run in-process once: its JSON report.

    A --duration in ARGV overrides the 4.5 s (the last one wins).
    """
    key = tuple(argv)
    if key not in _reports:
        out, err = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(["push", "--json", "--duration", DURATION, *argv])
        assert code == 0, f"wbc push {' '.join(argv)} exited {code}: {err.getvalue()}"
        lines = out.getvalue().splitlines()
        assert len(lines) == 1, f"--json must print one line, got {len(lines)}: {out.getvalue()[:500]}"
        _reports[key] = json.loads(lines[0])
    return _reports[key]


def finite_numbers(value):
    """Every number in a (nested) JSON value."""
    if isinstance(value, bool) or value is None or isinstance(value, str):
        return []
    if isinstance(value, (int, float)):
        return [value]
    if isinstance(value, list):
        return [x for item in value for x in finite_numbers(item)]
    if isinstance(value, dict):
        return [x for item in value.values() for x in finite_numbers(item)]
    return []


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["impedance", "osc"])
def test_qp_report_has_the_jt_keys_and_finite_values(controller):
    jt = report("--controller", "jt")
    qp = report("--controller", controller)
    assert set(qp) == set(jt), (
        f"{controller} report keys differ from jt's: missing {sorted(set(jt) - set(qp))}, "
        f"extra {sorted(set(qp) - set(jt))}"
    )
    assert qp["controller"] == controller
    assert qp["solver"] == "proxsuite"
    for key, value in qp.items():
        if finite_numbers(jt[key]):  # jt reports a number there: the QP controller must too
            numbers = finite_numbers(value)
            assert numbers, f"{controller}: {key} = {value!r} (jt: {jt[key]!r})"
            assert all(math.isfinite(x) for x in numbers), f"{controller}: {key} = {value!r} not finite"
    assert qp["peak_disp_m"] > 0.0, "the push lies inside the run: the flange must move"
    assert len(qp["max_abs_tau_nm"]) == len(qp["tau_limit_nm"]) == 7


@pytest.mark.slow
@pytest.mark.parametrize("controller", ["impedance", "osc"])
def test_stiff_hard_push_saturates_but_never_exceeds_the_torque_limits(controller):
    # A 0.3 s push at 1 s (not 1 s at 3 s): the torques saturate at its onset
    # all the same, and a shorter push is fewer of the QP's infeasible steps,
    # which currently cost the native solver up to seconds each.
    result = report("--controller", controller, "--kp", "6000", "--push-force", "250",
                    "--push-start", "1", "--push-duration", "0.3", "--duration", "1.5")
    peak, limit = result["max_abs_tau_nm"], result["tau_limit_nm"]
    over = [(i, p, lim) for i, (p, lim) in enumerate(zip(peak, limit)) if p > lim + 1e-9]
    assert not over, f"{controller}: commanded torque over the limit (joint, peak, limit): {over}"
    assert result["tau_over_limit_steps"] == 0
    ratio = max(p / lim for p, lim in zip(peak, limit))
    assert ratio >= 0.95, f"not a test of saturation: the largest |tau| / limit is {ratio:.2f}"


@pytest.mark.slow
def test_out_of_reach_circle_keeps_the_joints_in_range():
    # 1.2 s: the arm reaches out within the first second (the circle starts at
    # x = 1 m) and the reference is still out of reach at the end (from about
    # 1.5 s on, the circle's near side, x ~ 0.8 m, is within reach).
    result = report("--controller", "osc", "--center", "0.9", "0", "0.5", "--duration", "1.2", "--force")
    assert result["joint_limit_violation_rad"] < 1e-3, (
        f"a joint left its range by {result['joint_limit_violation_rad']:.4g} rad"
    )
    assert result["final_err_m"] > 0.02, (
        f"the reference must be out of reach at the end (else no limit is tested): "
        f"final error {result['final_err_m']:.3f} m"
    )


@pytest.mark.parametrize("controller", ["impedance", "osc"])
def test_unknown_solver_is_refused_in_one_line(capsys, controller):
    try:
        code = main(["push", "--controller", controller, "--solver", "foo", "--json", "--duration", "0.01"])
    except SystemExit as exit_:
        code = exit_.code
    out, err = capsys.readouterr()
    assert code == 2, f"exit code {code}"
    assert out == "", f"nothing on stdout when refused, got {out!r}"
    lines = err.strip().splitlines()
    assert len(lines) == 1, f"one line on stderr, got {len(lines)}:\n{err}"
    assert "foo" in lines[0]
    for name in available_solvers():
        assert name in lines[0], f"{name} missing from: {lines[0]}"


@pytest.mark.parametrize("solver", available_solvers())
@pytest.mark.filterwarnings("ignore::qpsolvers.warnings.SparseConversionWarning")
@pytest.mark.filterwarnings("ignore::DeprecationWarning:osqp")
@pytest.mark.filterwarnings("ignore::PendingDeprecationWarning:osqp")
@pytest.mark.filterwarnings("ignore:OSQP exited with status:UserWarning")
def test_json_output_is_one_object_whatever_the_solver(capfd, solver):
    """Scripts parse ``--json`` stdout: a back-end must not print there (file descriptor 1).

    0.3 s at the default gains from home: the start saturates the torques (a
    limit binds), then the arm heads for the circle (none does). C libraries
    print through their own buffers: flush them before reading.
    """
    code = main(["push", "--controller", "impedance", "--solver", solver, "--json", "--duration", "0.3"])
    ctypes.CDLL(None).fflush(None)
    out, err = capfd.readouterr()
    assert code == 0, f"--solver {solver}: exit {code}\nstderr (end): {err[-1500:]}"
    lines = out.splitlines()
    assert len(lines) == 1, f"--solver {solver}: {len(lines)} lines on stdout, first: {lines[:3]}"
    result = json.loads(lines[0])
    assert result["solver"] == solver


@pytest.mark.parametrize(("argv", "expected"), [
    ([], 10.0), (["--posture-stiffness", "0"], 0.0), (["--posture-stiffness", "2.5"], 2.5),
])
def test_push_reports_the_stacks_posture_stiffness(capsys, argv, expected):
    """--posture-stiffness reaches the impedance stack (0: the lab's law, a JointDampingTask at level 1)."""
    import json

    from helpers import call_cli

    code, out, err = call_cli(["push", "--controller", "impedance", "--duration", "0.2", "--json", *argv], capsys)
    assert code == 0, err
    assert json.loads(out)["posture_stiffness"] == expected
    code, _, err = call_cli(["push", "--controller", "impedance", "--posture-stiffness", "-1"], capsys)
    assert code == 2
    assert "argument --posture-stiffness: must be >= 0, got -1" in err
    code, _, err = call_cli(["push", "--controller", "jt", "--posture-stiffness", "5", "--duration", "0.1"], capsys)
    assert code != 0
    assert "--posture-stiffness sets the QP stacks' posture (impedance, osc), not jt's" in err

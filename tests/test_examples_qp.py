"""The QP examples end to end: compose_stack.py and the Day-6 side quest (OSC vs the J^T law)."""

from __future__ import annotations

import contextlib
import importlib.util
import io
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"
DURATION = 4.5  # s: the push (3 s to 4 s) and half a second after it; the runs are causal, so every
# number up to 4.5 s is the one of the examples' 8 s runs.
KPS = (1500, 200)
CONTROLLERS = ("jt", "osc-closed-form", "osc")
NUM = r"(-?\d+(?:\.\d+)?(?:e[+-]\d+)?)"


def load(name: str):
    spec = importlib.util.spec_from_file_location(name, EXAMPLES / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module


def run_main(module, argv: list[str]) -> str:
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert module.main(argv) == 0
    return buffer.getvalue()


@pytest.fixture(scope="module")
def side_quest(tmp_path_factory):
    """Run the side quest once, headless, into a temporary folder; return (out_dir, stdout)."""
    out_dir = tmp_path_factory.mktemp("side_quest") / "figs"
    stdout = run_main(
        load("day6_side_quest_osc"), ["--headless", "--out-dir", str(out_dir), "--duration", str(DURATION)]
    )
    return out_dir, stdout


@pytest.fixture(scope="module")
def table(side_quest) -> dict[tuple[int, str], dict[str, float]]:
    """The printed table: {(kp, controller): {column: value}}."""
    _, stdout = side_quest
    columns = (
        "mean_err_mm", "peak_disp_mm", "peak_force_n", "max_tau_nm", "tau_ratio", "over_steps", "p50_us"
    )
    rows = {}
    for match in re.finditer(
        r"^\s+(\d+)  (jt|osc-closed-form|osc)\s+" + r"\s+".join([NUM] * len(columns)) + r"$",
        stdout,
        re.MULTILINE,
    ):
        rows[int(match.group(1)), match.group(2)] = dict(
            zip(columns, map(float, match.groups()[2:]), strict=True)
        )
    return rows


def comparison(stdout: str, kp: int) -> dict[str, float]:
    """The QP-vs-closed-form line for ``kp``."""
    match = re.search(
        rf"^  Kp = {kp} N/m: max \|tau_qp - tau_cf\| = {NUM} N·m \(whole run\), {NUM} N·m \(t >= 1 s\); "
        rf"max \|x_qp - x_cf\| = {NUM} m \(whole run\), {NUM} m \(t >= 1 s\); "
        rf"(?:torque limits bind until t = {NUM} s|no torque limit binds); "
        rf"max \|q_qp - q_cf\| at t = 1 s: {NUM} rad$",
        stdout,
        re.MULTILINE,
    )
    assert match, f"no QP-vs-closed-form line for Kp = {kp} in:\n{stdout}"
    values = [float(g) if g is not None else None for g in match.groups()]
    return dict(zip(("dtau", "dtau_late", "dx", "dx_late", "binds_until", "dq_1s"), values, strict=True))


@pytest.mark.slow
def test_side_quest_prints_one_row_per_controller_and_stiffness(side_quest, table):
    _, stdout = side_quest
    assert set(table) == {(kp, name) for kp in KPS for name in CONTROLLERS}, stdout
    assert "Claim: OSC's mean error" in stdout
    assert "DOES NOT HOLD" not in stdout


@pytest.mark.slow
def test_side_quest_writes_a_figure_that_is_not_blank(side_quest):
    out_dir, stdout = side_quest
    path = out_dir / "day6_side_quest_osc.png"
    assert f"Wrote {path}" in stdout
    assert path.stat().st_size > 50_000
    rgb = imread(path)[..., :3]
    assert rgb.shape[0] >= 800
    assert rgb.shape[1] >= 1000
    not_white = np.any(rgb < 0.95, axis=-1).mean()
    assert 0.03 < not_white < 0.9, f"{not_white:.1%} of the pixels are not white"
    for name, colour in (
        ("J^T law (blue)", (0.122, 0.467, 0.706)),
        ("closed-form OSC (orange)", (1.0, 0.498, 0.055)),
    ):
        hits = np.all(np.abs(rgb - np.array(colour)) < 0.06, axis=-1).sum()
        assert hits > 2000, f"the {name} curves are missing"


@pytest.mark.slow
@pytest.mark.parametrize("kp", KPS)
def test_osc_tracks_at_under_half_the_jt_error(table, kp):
    # Same stiffness, same scenario: OSC adds the circle's acceleration as feed-forward and renders
    # the task in its own inertia (Lambda), so only a start-up tail is left; the J^T law lags the
    # moving target against its joint damping. Measured (1 s to the push): 6.15 mm vs 0.018 mm at
    # 1500 N/m (ratio 0.003), 32.4 mm vs 1.39 mm at 200 N/m (ratio 0.04: the start-up transient
    # from the home, 0.21 m away, has not quite died out at 1 s with the slower compliant loop).
    jt = table[kp, "jt"]["mean_err_mm"]
    for name in ("osc-closed-form", "osc"):
        assert table[kp, name]["mean_err_mm"] < 0.5 * jt, (kp, name, table[kp, name], jt)


#: Peak displacement in the push over F/Kp, measured (``python examples/day6_side_quest_osc.py
#: --headless``): at 1500 N/m the J^T law 21.1 mm and both OSCs 22.2 mm for F/Kp = 20 mm; at
#: 200 N/m the J^T law 112.5 mm (its large projected joint damping keeps it from settling within
#: the 1 s push) and both OSCs 157.9 mm for 150 mm.
PEAK_OVER_STATIC = {
    (1500, "jt"): 1.055, (1500, "osc-closed-form"): 1.110, (1500, "osc"): 1.110,
    (200, "jt"): 0.750, (200, "osc-closed-form"): 1.053, (200, "osc"): 1.053,
}
#: 3 %: the runs are deterministic (the printed 0.1 mm is 0.5 % of the smallest peak); the laws
#: differ by 5 % at 1500 N/m and by 40 % at 200 N/m, and the overshoot past F/Kp (5-11 %) is the
#: damping's doing, which a lost or halved damping term changes by more than 3 %.
PEAK_BAND = 0.03


@pytest.mark.slow
@pytest.mark.parametrize("kp", KPS)
def test_both_laws_resist_the_push_with_the_same_static_stiffness(table, kp):
    # The push acts for 1 s; every law renders a spring of Kp at the flange, so the peak deflection
    # is near F/Kp = 30 N / Kp, past it by what the damping lets overshoot.
    static_mm = 30.0 / kp * 1000
    for name in CONTROLLERS:
        ratio = table[kp, name]["peak_disp_mm"] / static_mm
        expected = PEAK_OVER_STATIC[kp, name]
        assert ratio == pytest.approx(expected, rel=PEAK_BAND), f"{name} at {kp} N/m: peak / (F/Kp) = {ratio:.3f}"


@pytest.mark.slow
def test_the_qp_keeps_the_torque_limits_the_closed_form_leaves_to_the_motors(table):
    for kp in KPS:
        assert table[kp, "osc"]["tau_ratio"] <= 1.0 + 1e-2  # printed to 2 decimals
        assert table[kp, "osc"]["over_steps"] == 0
    # At 1500 N/m the start-up from the home asks for more than the motors have.
    assert table[1500, "osc-closed-form"]["tau_ratio"] > 1.0
    assert table[1500, "osc-closed-form"]["over_steps"] > 0


@pytest.mark.slow
def test_qp_osc_is_the_closed_form_law_where_no_limit_binds(side_quest, table):
    # Kp = 200 N/m: no torque limit binds at any step, so the QP solves exactly Khatib's law (the
    # null-space regulariser does not bias the tasks) and the only difference is the solver's
    # tolerance (proxsuite eps_abs 1e-9 on the accelerations). Measured over the 4.5 s run:
    # max |tau_qp - tau_cf| = 3.5e-9 N·m, max |x_qp - x_cf| = 3.0e-11 m. Tolerances 1e-5 N·m and
    # 1e-7 m: ~3000 x what is measured (room for a looser solver tolerance, a 1e-6 rad/s^2 residual
    # is ~1e-6 N·m through M), and far below any change of the law itself (dropping the
    # feed-forward Lambda xdd_d alone, ~8 kg x 0.25 m/s^2 at the flange, is ~1 N·m).
    _, stdout = side_quest
    c = comparison(stdout, 200)
    assert c["binds_until"] is None
    assert c["dtau"] < 1e-5
    assert c["dx"] < 1e-7
    assert table[200, "osc"]["mean_err_mm"] == pytest.approx(
        table[200, "osc-closed-form"]["mean_err_mm"], rel=1e-3
    )


@pytest.mark.slow
def test_qp_osc_reconverges_to_the_closed_form_after_the_saturated_start(side_quest, table):
    # Kp = 1500 N/m: the home is 0.21 m from the circle and 1500 N/m x 0.21 m asks for more torque
    # than the motors have, until t = 0.071 s (measured). There the two differ by design: the
    # closed form commands up to 111 N·m and the motors clip it, the QP picks the best torques
    # within the limits (measured difference up to 96 N·m). The runs then start from different
    # states: the flange, driven by the same critically damped task law (~13 rad/s), rejoins
    # within a second (measured 4.3 mm apart at most, 1.4e-6 m after 1 s: tolerance 1e-2 m and
    # 1e-5 m), while the arm's null-space posture, pulled by the weak posture spring
    # (10 N·m/rad), is still 0.053 rad apart at 1 s; 10 N·m/rad x 0.053 rad ~ 0.5 N·m is the
    # torque difference measured after 1 s (0.47 N·m): bound it by twice the posture spring on
    # the printed posture gap.
    _, stdout = side_quest
    c = comparison(stdout, 1500)
    assert c["binds_until"] is not None
    assert c["binds_until"] < 0.2  # the limits bind in the start-up only
    assert c["dx"] < 1e-2
    assert c["dx_late"] < 1e-5
    assert c["dtau_late"] < 2.0 * 10.0 * c["dq_1s"]
    assert c["dq_1s"] < 0.2
    assert table[1500, "osc"]["mean_err_mm"] == pytest.approx(
        table[1500, "osc-closed-form"]["mean_err_mm"], abs=0.002
    )


@pytest.fixture(scope="module")
def composed() -> str:
    return run_main(load("compose_stack"), ["--headless", "--duration", str(DURATION)])


def metric(stdout: str, label: str) -> list[float]:
    match = re.search(rf"^  {re.escape(label)}\s+(.*)$", stdout, re.MULTILINE)
    assert match, f"no line {label!r} in:\n{stdout}"
    return [float(v) for v in re.findall(r"-?\d+(?:\.\d+)?", match.group(1))]


@pytest.mark.slow
def test_compose_stack_runs_the_push_and_prints_its_metrics(composed):
    assert composed.startswith("my-osc (solver proxsuite) at Kp = 1500 N/m, 30 N push from 3 s for 1 s:")
    mean_err = metric(composed, "mean tracking error, 1 s to push")[0]
    peak, static = metric(composed, "peak displacement in the push")
    torques = metric(composed, "peak |tau| / limit")
    failures, _degraded = metric(composed, "QP failures / degraded steps")
    assert mean_err < 1.0  # mm; an OSC stack (measured 0.018 mm), against 6.2 mm for the J^T law
    assert static == pytest.approx(20.0)
    assert 0.8 * static < peak < 1.3 * static  # measured 22.2 mm
    assert all(a <= b for a, b in zip(torques[0::2], torques[1::2], strict=True))
    assert failures == 0


def test_compose_stack_rejects_an_unknown_solver(capsys):
    with pytest.raises(SystemExit) as exit_info:
        load("compose_stack").main(["--solver", "no-such-solver"])
    assert exit_info.value.code == 2
    assert "--solver" in capsys.readouterr().err

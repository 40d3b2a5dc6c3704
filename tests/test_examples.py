"""The Day-6 example end to end: console lines, figures, metrics rows, and its physics."""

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

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "day6_impedance.py"
DURATION = 4.5  # s: the push (3 s to 4 s) and half a second after it; the runs are causal, so the
# numbers up to 4.5 s are those of the lab's 8 s runs.
FIGURES = ("day6_circle_tracking.png", "day6_force_vs_disp.png")


def load_example():
    spec = importlib.util.spec_from_file_location("day6_impedance", EXAMPLE)
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up while the class is built
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def example():
    return load_example()


@pytest.fixture(scope="module")
def ran(example, tmp_path_factory):
    """Run the example once, headless, into a temporary folder; return (out_dir, csv, stdout)."""
    tmp = tmp_path_factory.mktemp("day6")
    out_dir, csv = tmp / "figs", tmp / "metrics" / "metrics.csv"
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        code = example.main(
            ["--headless", "--out-dir", str(out_dir), "--metrics-csv", str(csv), "--duration", str(DURATION)]
        )
    assert code == 0
    return out_dir, csv, buffer.getvalue()


def lab_numbers(stdout: str) -> dict[str, tuple[float, float]]:
    """The lab's two result lines, parsed: {'stiff': (disp_m, force_n), 'compliant': ...}."""
    found = {}
    for name in ("Stiff", "Compliant"):
        pad = " " * (len("Compliant") - len(name))
        match = re.search(
            rf"^{name}:{pad} peak disp (\d+\.\d{{3}}) m, peak \|F\| (\d+\.\d) N$", stdout, re.MULTILINE
        )
        assert match, f"no lab-format line for {name} in:\n{stdout}"
        found[name.lower()] = (float(match.group(1)), float(match.group(2)))
    return found


def analysis_row(stdout: str, label: str) -> tuple[float, float]:
    """(stiff, compliant) of one row of the printed spring-damper table."""
    match = re.search(rf"^  {re.escape(label)}\s+(-?\d+\.\d+)\s+(-?\d+\.\d+)", stdout, re.MULTILINE)
    assert match, f"no analysis row {label!r} in:\n{stdout}"
    return float(match.group(1)), float(match.group(2))


@pytest.mark.slow
def test_prints_the_labs_lines_in_the_labs_format(ran):
    out_dir, _, stdout = ran
    lines = stdout.splitlines()
    assert lines[0] == "Run 1: STIFF (Kp = 1500 N/m)"
    assert lines[1] == "Run 2: COMPLIANT (Kp = 200 N/m)"
    assert lines[2] == ""
    assert re.fullmatch(r"Stiff:     peak disp 0\.\d{3} m, peak \|F\| \d+\.\d N", lines[3])
    assert re.fullmatch(r"Compliant: peak disp 0\.\d{3} m, peak \|F\| \d+\.\d N", lines[4])
    for name in FIGURES:
        assert f"Wrote {out_dir / name}" in lines
    assert "measured/lab" in stdout  # the comparison table is printed beside the lab's claims


@pytest.mark.slow
def test_writes_both_figures_and_they_are_not_blank(ran):
    out_dir, _, _ = ran
    for name in FIGURES:
        path = out_dir / name
        assert path.stat().st_size > 30_000, f"{name} is suspiciously small"
        image = imread(path)
        assert image.shape[0] >= 400
        assert image.shape[1] >= 800
        rgb = image[..., :3]
        not_white = np.any(rgb < 0.95, axis=-1).mean()
        assert 0.03 < not_white < 0.9, f"{name}: {not_white:.1%} of the pixels are not white"
        blue = np.all(np.abs(rgb - np.array([0.122, 0.467, 0.706])) < 0.06, axis=-1).sum()
        assert blue > 500, f"{name}: the measured data (blue) is missing"
    circles = imread(out_dir / FIGURES[0])[..., :3]
    red = (circles[..., 0] > 0.85) & (circles[..., 1] < 0.15) & (circles[..., 2] < 0.15)
    assert red.sum() > 500, "the push window (red) is not drawn on the xy plots"


@pytest.mark.slow
def test_appends_the_labs_metrics_rows(ran):
    _, csv, stdout = ran
    rows = [line.split(",") for line in csv.read_text().splitlines()]
    assert len(rows) == 2
    printed = lab_numbers(stdout)
    steps = round(DURATION / 0.001)
    for fields, key, name, variant, tag in (
        (rows[0], "stiff", "day6_imped_stiff", "impedance_stiff", "kp1500"),
        (rows[1], "compliant", "day6_imped_comp", "impedance_compliant", "kp200"),
    ):
        assert len(fields) == 13, fields
        assert fields[0] == name
        assert re.fullmatch(r"\d{4}-\d{2}-\d{2}", fields[1])
        assert fields[2] == "6"
        assert fields[3] == variant
        assert re.fullmatch(r"[0-9a-f]{4,40}|nogit", fields[4])
        assert fields[5:8] == ["0", "Panda", "impedance"]
        assert fields[8] == str(steps)
        assert fields[9:11] == ["1", "peak_disp_m"]
        assert float(fields[11]) == pytest.approx(printed[key][0], abs=1e-9)
        assert fields[12] == tag


@pytest.mark.slow
def test_push_response_is_the_spring_damper_the_law_renders(ran):
    _, _, stdout = ran
    printed = lab_numbers(stdout)
    # Stiffness orders the displacement: the compliant arm yields more.
    assert printed["stiff"][0] < printed["compliant"][0]
    metric = analysis_row(stdout, "measured peak |x - x_des| in the push (lab metric)")
    induced = analysis_row(stdout, "measured push-induced peak (push - no-push run)")
    static = analysis_row(stdout, "static F/Kp")
    lab_rule = analysis_row(stdout, "1-DOF m x'' + Kd x' + Kp x = F: peak in the push")
    with_joint_damping = analysis_row(stdout, "1-DOF with Kd + D_q: peak in the push")
    mass = analysis_row(stdout, "effective mass 1/(u^T J M^-1 J^T u)")
    assert induced[0] < induced[1]
    assert static == pytest.approx((30.0 / 1500.0, 30.0 / 200.0), abs=1e-4)
    # The flange is not the 1 kg the lab's Kd = 2 sqrt(Kp) assumes: 8.58 kg (stiff) and 7.25 kg
    # (compliant) measured, from Pinocchio's M(q) at the push start. That state is where the
    # MuJoCo run has the arm at 3 s, reached to round-off (the figure is printed to 0.01 kg);
    # 2 % still tells the two states apart (they differ by 17 %), and a run that reaches the push
    # elsewhere (a dropped gravity or damping term) moves the mass with the arm's posture.
    assert mass == pytest.approx((8.58, 7.25), rel=0.02), f"effective masses {mass} kg"
    # The lab's metrics of the same runs (measured 0.0211 m and 0.1125 m peak, 6.2 mm and
    # 32.4 mm mean tracking error): 5 % on the push response (the 1-DOF model's own spread over
    # the push is -9 % to +3 %, so a change of the law's damping shows), 20 % on the tracking
    # error (see tests/test_scenarios.py).
    assert metric == pytest.approx((0.0211, 0.1125), rel=0.05), f"lab metric {metric} m"
    tracking = analysis_row(stdout, "mean tracking error 1 s to push (mean_err_m)")
    assert tracking == pytest.approx((0.0062, 0.0324), rel=0.20), f"mean tracking error {tracking} m"
    # The compliant push-induced displacement (MuJoCo, push run minus no-push run) against the
    # 1-DOF spring-damper m x'' + (Kd + D_q) x' + Kp x = F with the flange's effective mass and
    # the law's whole damping: Kd plus the joint damping K_q projected to the flange (Pinocchio,
    # frozen at the push start). Measured ratio: 0.99. Band: during the push the arm moves
    # ~13 cm, m_x grows 7.2 -> 10.6 kg and the projected K_q 73 -> 98 N s/m; re-running the
    # 1-DOF model at those extremes moves its peak by -8.7 % to +1.4 %, so [0.90, 1.05] holds the
    # model's own spread with a few % to spare (the push also acts 3 cm off the flange, at the
    # hand's centre of mass). It still fails for the damping left out (Kd only: +46 %), for half
    # of K_q (+14 %) or for the lab's 1 kg with Kd only (F/Kp = 0.150 m, +13 %). It cannot tell
    # the mass apart once the damping is right: at zeta ~ 1.3 the response is damping-dominated
    # (1 kg with Kd + D_q gives -2 %); the mass only enters through the damping ratio.
    ratio = induced[1] / with_joint_damping[1]
    assert 0.90 <= ratio <= 1.05, f"compliant push-induced peak / 1-DOF prediction = {ratio:.3f}"
    # Stiff (zeta ~ 0.70): measured 1.07, model spread over the push -1 % to +3 %; looser band.
    assert 0.85 <= induced[0] / with_joint_damping[0] <= 1.2
    # The lab's damping alone (zeta ~ 0.37) predicts an overshoot past F/Kp that the arm does not
    # show: measured / prediction is 0.68, so the joint damping is not negligible here.
    assert lab_rule[1] > static[1]
    assert induced[1] / lab_rule[1] < 0.8
    # The lab metric |x - x_des| is the push-induced motion plus the tracking lag that exists
    # without the push (it points against the push here, so it makes the metric smaller).
    assert metric[1] < induced[1]


def test_rejects_a_duration_that_ends_before_the_push(example, capsys):
    with pytest.raises(SystemExit) as exit_info:
        example.main(["--duration", "2"])
    assert exit_info.value.code == 2
    assert "--duration" in capsys.readouterr().err


def test_any_robot_example_loads_a_urdf_wbc_does_not_ship_and_runs_the_push():
    """examples/any_robot.py, headless: example-robot-data's Unitree Z1 with a hand-made OSC stack."""
    spec = importlib.util.spec_from_file_location("any_robot", EXAMPLE.parent / "any_robot.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert module.main(["--headless", "--steps", str(int(DURATION * 1000))]) == 0
    out = buffer.getvalue()
    assert out.startswith("z1_description: 6 joints joint1, joint2, joint3, joint4, joint5, joint6\n")
    assert "jointGripper" not in out.splitlines()[0]  # the gripper is fixed, not actuated
    error_mm = float(re.search(r"mean tracking error, 1 s to push\s+(\d+\.\d+) mm", out).group(1))
    assert error_mm < 1.0
    peak_mm = float(re.search(r"peak displacement in the push\s+(\d+\.\d+) mm", out).group(1))
    assert 10.0 < peak_mm < 40.0  # about the spring's F/Kp = 20 mm
    assert re.search(r"joint range exceeded by\s+0\.0000 rad", out)
    assert re.search(r"QP failures\s+0$", out, re.MULTILINE)
    for peak, limit in re.findall(r"(\d+\.\d)/(\d+)", re.search(r"peak \|tau\| / limit (.*) N·m", out).group(1)):
        assert float(peak) <= float(limit)


def test_refuses_an_output_it_cannot_write_before_running(example, capsys, tmp_path):
    (tmp_path / "a file").write_text("")
    for argv, option in ((["--out-dir", str(tmp_path / "a file")], "--out-dir"),
                         (["--metrics-csv", str(tmp_path / "a file" / "m.csv")], "--metrics-csv")):
        with pytest.raises(SystemExit) as exit_info:
            example.main(argv)
        assert exit_info.value.code == 2
        out, err = capsys.readouterr()
        assert option in err
        assert out == "", "refused before the first run"


def test_go2_trot_example_trots_on_the_compiled_step():
    """examples/go2_trot.py, headless and short: the stand, then the trot's first strides, every step compiled."""
    spec = importlib.util.spec_from_file_location("go2_trot", EXAMPLE.parent / "go2_trot.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    buffer = io.StringIO()
    with contextlib.redirect_stdout(buffer):
        assert module.main(["--headless", "--steps", "800"]) == 0
    out = buffer.getvalue()
    assert out.startswith("go2 trot at 0.5 m/s for 800 steps: moved ")
    assert float(re.search(r"moved (-?\d+\.\d+) m forward", out).group(1)) > 0.0
    assert re.search(r"compiled steps 800; QP failures 0$", out, re.MULTILINE)
    assert len((EXAMPLE.parent / "go2_trot.py").read_text().splitlines()) <= 60

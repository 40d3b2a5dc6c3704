"""``wbc sweep``: ranges and grids, the static spring law it measures, failures reported, Ray = local."""

from __future__ import annotations

import csv
import io
import json
import sys

import numpy as np
import pytest
from helpers import call_cli
from matplotlib.image import imread

from wbc.apps.sweep import (
    COLUMNS,
    TIMING,
    Progress,
    SweepError,
    SweepPoint,
    grid,
    parse_range,
    read_csv,
    run_sweep,
    summary,
)

# -- ranges and grids ------------------------------------------------------------------------------

@pytest.mark.parametrize(
    ("text", "expected"),
    [("1500", [1500.0]), ("100:300:3", [100.0, 200.0, 300.0]), ("100:10000:3:log", [100.0, 1000.0, 10000.0]),
     (" 5:5:1 ", [5.0]), ("3:1:3", [3.0, 2.0, 1.0])],
)
def test_parse_range(text, expected):
    assert parse_range("--kp", text) == pytest.approx(expected, rel=1e-12)


@pytest.mark.parametrize(
    ("text", "message"),
    [("abc", "must be a number or START:STOP:POINTS"), ("1:2", "must be a number or START:STOP:POINTS"),
     ("1:2:3:4:5", "must be a number or START:STOP:POINTS"), ("nan", "must be a number"),
     ("1:2:0", "POINTS must be a whole number >= 1"), ("1:2:2.5", "POINTS must be a whole number"),
     ("100:3000:1", "one point from 100 to 3000 is ambiguous"), ("0:10:3:log", "needs START and STOP > 0"),
     ("1:2:3:cubic", "must be a number or START:STOP:POINTS")],
)
def test_parse_range_refuses(text, message):
    with pytest.raises(SweepError, match=message):
        parse_range("--kp", text)


def test_parse_range_minimum():
    with pytest.raises(SweepError, match=r"--kp values must be > 0, got -5 \(from '-5:5:3'\)"):
        parse_range("--kp", "-5:5:3", minimum=0.0, strict=True)
    with pytest.raises(SweepError, match="must be > 0, got 0"):
        parse_range("--kp", "0", minimum=0.0, strict=True)
    assert parse_range("--damping-ratio", "0", minimum=0.0) == [0.0]


def test_grid_is_the_product_kp_fastest():
    points = grid([100.0, 200.0], damping_ratio=[0.5, 1.0], controller=["jt", "osc"])
    assert len(points) == 8
    assert [p.kp for p in points[:2]] == [100.0, 200.0]
    assert {(p.controller, p.damping_ratio) for p in points} == {
        (c, z) for c in ("jt", "osc") for z in (0.5, 1.0)
    }


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [({"kp": []}, "kp axis has no points"), ({"kp": [-1.0]}, "kp must be finite and > 0, got -1"),
     ({"kp": [1.0], "damping_ratio": [-0.1]}, "damping_ratio must be finite and >= 0"),
     ({"kp": [1.0], "push_duration": [0.0]}, "push_duration must be finite and > 0"),
     ({"kp": [1.0], "controller": ["pid"]}, "unknown controller 'pid'"),
     ({"kp": [1.0], "push_at": "elbow"}, "push_at must be one of com, flange")],
)
def test_grid_refuses(kwargs, message):
    with pytest.raises(SweepError, match=message):
        grid(**kwargs)


@pytest.mark.parametrize(
    ("argv", "message"),
    [(["--kp", "-5"], "--kp values must be > 0"), (["--kp", "1:2:0"], "POINTS must be a whole number"),
     (["--kp", "1500", "--push-duration", "0"], "--push-duration values must be > 0"),
     (["--kp", "1500", "--address", "auto"], "--address is for --backend ray"),
     (["--kp", "x:y:z"], "must be a number or START:STOP:POINTS")],
)
def test_cli_bad_input_exits_2_with_one_line(argv, message, capsys, tmp_path):
    code, out, err = call_cli(["sweep", *argv, "--out", str(tmp_path)], capsys)
    assert code == 2
    assert out == ""
    assert len(err.strip().splitlines()) == 1, err
    assert message in err
    assert not (tmp_path / "sweep.csv").exists()


def test_progress_lines_when_not_a_terminal():
    stream = io.StringIO()
    progress = Progress(20, stream)
    for i in range(20):
        progress.update({"error": "boom" if i == 3 else ""})
    lines = stream.getvalue().splitlines()
    assert len(lines) == 11, lines  # the first point, then one line per tenth
    assert "20/20 points, 1 failed" in lines[-1]


# -- what the sweep measures -----------------------------------------------------------------------

@pytest.mark.slow
def test_static_displacement_approaches_the_spring_law(capsys, tmp_path):
    """A 4 s push at the flange, the point the law controls: the flange has settled at F/Kp.

    The closed-form OSC's closed loop is Λ ë + D ė + K e = F, so it settles at F/K exactly; the J^T
    law's is only approximately a spring (inertia and joint damping couple in).
    """
    code, out, err = call_cli(
        ["sweep", "--kp", "500:2000:2:log", "--push-duration", "4", "--push-start", "2",
         "--push-at", "flange", "--controller", "jt", "osc-closed-form", "--workers", "2",
         "--out", str(tmp_path), "--json"], capsys,
    )
    assert code == 0, err
    report = json.loads(out)
    assert report["points"] == 4 and report["failed"] == 0
    assert "4/4 points, 0 failed" in err  # the progress bar, on stderr
    rows = {(r["controller"], r["kp"]): r for r in report["rows"]}
    assert set(rows) == {(c, k) for c in ("jt", "osc-closed-form") for k in (500.0, 2000.0)}
    for (controller, kp), row in rows.items():
        assert row["error"] == ""
        assert row["static_pred_m"] == pytest.approx(30.0 / kp, rel=1e-12)
        ratio = row["static_disp_m"] / row["static_pred_m"]
        tolerance = 0.002 if controller == "osc-closed-form" else 0.02
        assert abs(ratio - 1.0) < tolerance, f"{controller} Kp = {kp}: static / (F/Kp) = {ratio:.4f}"
    for controller in ("jt", "osc-closed-form"):  # a stiffer spring yields less and tracks better
        soft, stiff = rows[(controller, 500.0)], rows[(controller, 2000.0)]
        assert stiff["push_peak_disp_m"] < soft["push_peak_disp_m"]
        assert stiff["mean_err_m"] < soft["mean_err_m"]
    # The CSV holds the same rows, and the figure is a real image.
    with (tmp_path / "sweep.csv").open() as stream:
        assert next(csv.reader(stream)) == list(COLUMNS)
    on_disk = read_csv(tmp_path / "sweep.csv")
    assert len(on_disk) == 4
    for row, written in zip(report["rows"], on_disk):
        assert written["static_disp_m"] == pytest.approx(row["static_disp_m"], rel=1e-12)
    image = imread(tmp_path / "sweep.png")
    assert image.shape[0] > 300 and image.shape[1] > 900
    assert image[..., :3].std() > 0.05  # not a blank canvas


@pytest.mark.slow
def test_a_short_push_has_not_reached_the_spring_law():
    """After 0.3 s the J^T law's flange is still on its way: the sweep does not report F/Kp by fiat."""
    rows = run_sweep(grid([1000.0], push_duration=[0.3], push_start=2.0, push_at="flange"), workers=1)
    assert rows[0]["error"] == ""
    assert rows[0]["static_disp_m"] < 0.9 * rows[0]["static_pred_m"]


@pytest.mark.slow
def test_a_failed_point_is_a_row_not_a_gap(capsys, tmp_path):
    """ζ = 12 is fine for the J^T law (K_d = 24 √Kp) and refused by OSC (ζ <= 10): one row each."""
    code, out, err = call_cli(
        ["sweep", "--kp", "1000", "--damping-ratio", "12", "--controller", "jt", "osc-closed-form",
         "--push-start", "0.5", "--push-duration", "0.2", "--workers", "1", "--out", str(tmp_path)], capsys,
    )
    assert code == 1
    assert "1 of 2 points failed" in err and "damping_ratio" in err
    rows = read_csv(tmp_path / "sweep.csv")
    assert [r["controller"] for r in rows] == ["jt", "osc-closed-form"]
    assert rows[0]["error"] == "" and rows[0]["static_disp_m"] > 0.0
    assert "damping_ratio" in rows[1]["error"] and rows[1]["static_disp_m"] is None
    assert "failed: TaskDefinitionError" in out
    assert summary([{"error": ""}, {"error": "x"}]) == {"points": 2, "failed": 1, "first_error": "x"}


def test_ray_missing_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError
    with pytest.raises(SweepError, match=r"needs Ray, which is not installed: pip install 'wbc\[ray\]'"):
        run_sweep([SweepPoint(kp=1000.0)], backend="ray")


def test_unknown_backend_and_workers():
    with pytest.raises(SweepError, match="unknown sweep backend 'dask'"):
        run_sweep([SweepPoint()], backend="dask")
    with pytest.raises(SweepError, match="workers must be >= 1"):
        run_sweep([SweepPoint()], workers=0)


@pytest.fixture
def local_ray():
    # CI installs the extra (.ci/run: pip install -e ".[test,video,ray]"); without it, say what is missing.
    ray = pytest.importorskip("ray", reason="needs the ray extra: pip install -e '.[ray]'")
    ray.init(num_cpus=2, include_dashboard=False, logging_level="ERROR")
    yield ray
    ray.shutdown()


@pytest.mark.slow
def test_ray_backend_gives_the_local_results(local_ray):
    points = grid([700.0, 1400.0], push_duration=[0.5], push_start=1.0, controller=["jt"])
    on_ray = run_sweep(points, backend="ray")
    local = run_sweep(points, backend="local", workers=2)
    assert local_ray.is_initialized(), "a Ray instance started by the caller is left running"
    assert len(on_ray) == len(local) == 2
    for a, b in zip(on_ray, local):
        assert a["error"] == b["error"] == ""
        for key in COLUMNS:
            if key in TIMING:
                continue
            if isinstance(a[key], float):
                assert np.isclose(a[key], b[key], rtol=0.0, atol=0.0, equal_nan=True), key
            else:
                assert a[key] == b[key], key

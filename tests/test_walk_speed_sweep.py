"""benchmarks/walk_speed_sweep.py: what counts as a speed held and held clean, and one short sweep (slow)."""

from __future__ import annotations

import importlib.util
import json
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "walk_speed_sweep.py"


def sweep():
    spec = importlib.util.spec_from_file_location("walk_speed_sweep", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


FIGURES = {"fell": False, "mean_speed_mps": [1.0, 0.0], "qp_failures": 0, "max_stance_slip_m": 0.002,
           "max_abs_tau_nm": 12.0, "tau_limit_nm": 23.7}


@pytest.mark.parametrize(("change", "held", "clean"), [
    ({}, True, True),
    ({"fell": True}, False, False),
    ({"mean_speed_mps": [0.89, 0.0]}, False, False),  # more than 10 % slow
    ({"mean_speed_mps": [1.09, 0.0]}, True, True),
    ({"qp_failures": 2}, True, False),
    ({"max_stance_slip_m": 0.011}, True, False),
    ({"mean_speed_mps": [1.0, 0.2]}, True, False),
    ({"max_abs_tau_nm": 24.0}, True, False),
])
def test_held_and_clean(change, held, clean):
    assert sweep().judge(1.0, {**FIGURES, **change}) == (held, clean)


@pytest.mark.slow
def test_a_one_speed_sweep_writes_its_runs(tmp_path, capsys):
    module = sweep()
    module.HOLD_S = 1.0  # a short hold: the run's mechanics, not the figure
    out = tmp_path / "sweep.json"
    assert module.main(["--speeds", "0.5", "--out", str(out)]) == 0
    record = json.loads(out.read_text())
    assert record["top_held_mps"] == 0.5 and record["top_clean_mps"] == 0.5
    assert record["runs"][0]["figures"]["fell"] is False
    assert "top speed held for 1 s: 0.5 m/s" in capsys.readouterr().out

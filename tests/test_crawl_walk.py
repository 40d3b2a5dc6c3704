"""The Go2's crawl in MuJoCo keeps its measured CoM inside the triangle of its three feet down (slow)."""

from __future__ import annotations

import importlib.util
from pathlib import Path

import pytest

from wbc.apps.walk import Scenario, run

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "walk_crawl_support.py"


def support():
    spec = importlib.util.spec_from_file_location("walk_crawl_support", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.mark.slow
def test_the_crawl_keeps_its_com_over_its_support_triangle():
    figures, log = run(Scenario(gait="walk", speed=(0.2, 0.0), duration=7.0))
    assert figures["fell"] is False
    assert figures["qp_failures"] == 0
    assert abs(figures["mean_speed_mps"][0] - 0.2) <= 0.02, figures
    margins = support().margins_of(log.array("t"), log.array("com"), log.array("points"), log.array("states"))
    assert margins.size > 1000  # the three-foot steps of five seconds of crawling
    assert margins.min() > 0.0, f"the CoM left its triangle by {-margins.min():.4f} m"

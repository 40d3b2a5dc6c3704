"""``wbc compile``: every kernel into numba's cache ahead of the first run, one process per part."""

from __future__ import annotations

import json
import sys

import numpy as np
import pytest
from helpers import call_cli

from wbc import stacks
from wbc.apps import warm
from wbc.exceptions import WbcError
from wbc.robots import panda
from wbc.trajectory import Fixed


def test_a_part_reports_its_kernels_and_a_second_run_compiles_none(capsys):
    """After one run every kernel the part calls is in the cache: the next compiles nothing."""
    code, out, err = call_cli(["compile", "--parts", "legged", "--jobs", "1", "--json"], capsys)
    assert code == 0, err
    first = json.loads(out)["parts"]["legged"]
    assert first["compiled"] + first["loaded"] >= 3, first  # the contact step and the numpy path's kernels
    code, out, err = call_cli(["compile", "--parts", "legged", "--jobs", "1", "--json"], capsys)
    assert code == 0, err
    second = json.loads(out)["parts"]["legged"]
    assert second["compiled"] == 0, second
    assert second["loaded"] == first["compiled"] + first["loaded"]
    assert second["seconds"] > 0


def test_the_summary_names_each_part(capsys):
    code, out, _ = call_cli(["compile", "--parts", "reference", "reference"], capsys)
    assert code == 0
    lines = out.strip().splitlines()
    assert lines[0] == "wbc compile: reference, 2 at a time"
    assert len(lines) == 2
    assert lines[1].split()[0] == "reference"
    assert "from the cache" in lines[1]


@pytest.mark.parametrize(("argv", "option"), [(["--jobs", "0"], "--jobs"), (["--parts", "hand"], "--parts")])
def test_bad_input_is_one_line_naming_the_option(capsys, argv, option):
    code, out, err = call_cli(["compile", *argv], capsys)
    assert code == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert option in lines[-1]
    assert "Traceback" not in err


def test_compile_kernels_refuses_bad_parts_and_names_a_failed_process(monkeypatch):
    with pytest.raises(WbcError, match=r"unknown part.*'hand'.*arm, legged, reference"):
        warm.compile_kernels(["hand"])
    with pytest.raises(WbcError, match="jobs must be an integer of at least 1"):
        warm.compile_kernels(["arm"], jobs=0)
    monkeypatch.setattr(sys, "executable", "false")
    with pytest.raises(WbcError, match="compiling the 'arm' kernels failed"):
        warm.compile_kernels(["arm"])


def test_the_module_refuses_an_unknown_part(capsys):
    assert warm.main(["hand"]) == 2
    assert "usage: python -m wbc.apps.warm {arm,legged,reference}" in capsys.readouterr().err


class _Paths:
    """A controller that records the path of each of its steps."""

    def __init__(self, controller):
        self.controller, self.qp, self.paths = controller, controller.qp, []

    def reset(self):
        self.controller.reset()

    def start(self, q, v):
        self.controller.start(q, v)

    def __call__(self, q, v, t):
        tau = self.controller(q, v, t)
        self.paths.append(self.controller.last_path)
        return tau


def test_take_every_path_solves_each_way_and_leaves_the_controller_as_it_found_it(robot):
    q, v = robot.home, np.zeros(robot.nv)
    ee = robot.frame(robot.ee_frame)
    here = Fixed(robot.compute_state(q, v, (ee,)).frame(ee).position.copy())  # at rest there: no limit binds
    controller = stacks.controller("osc", robot, here)
    recorder = _Paths(controller)
    warm.take_every_path(recorder, q, v, 2, robot.dt)
    assert recorder.paths == ["compiled"] * 2 + ["equality-first"] * warm.STEPS + ["levels"] * warm.STEPS
    assert (controller.qp.closed_form_first, controller.qp.equality_first) == (True, True)
    fresh = stacks.controller("osc", panda(), here)
    fresh.start(q, v)
    np.testing.assert_allclose(controller(q, v, 0.0), fresh(q, v, 0.0), atol=1e-9)

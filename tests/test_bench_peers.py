"""benchmarks/bench_peers.py without PlaCo: it names the extra to install and exits, running nothing."""

import importlib.util
import sys
from pathlib import Path

import pytest

SCRIPT = Path(__file__).resolve().parent.parent / "benchmarks" / "bench_peers.py"


def _load():
    spec = importlib.util.spec_from_file_location("bench_peers", SCRIPT)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_missing_placo_names_the_extra(monkeypatch, capsys, tmp_path):
    bench_peers = _load()
    monkeypatch.setitem(sys.modules, "placo", None)  # import placo raises ImportError
    assert bench_peers.main(["--steps", "10", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert "wbc[peers]" in err
    assert "placo>=0.10" in err
    assert not list(tmp_path.iterdir())  # nothing recorded, timed or written


def test_the_extra_is_declared():
    import tomllib

    extras = tomllib.loads((SCRIPT.parent.parent / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    assert extras["peers"] == ["placo>=0.10"]


def test_missing_placo_go2_problem_runs_nothing(monkeypatch, capsys, tmp_path):
    bench_peers = _load()
    monkeypatch.setitem(sys.modules, "placo", None)
    assert bench_peers.main(["--problem", "go2-stand", "--steps", "10", "--out", str(tmp_path)]) == 2
    assert "wbc[peers]" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize("name", ["go2-stand", "g1-stand"])
def test_legged_urdf_adds_one_massless_frame_per_contact(name):
    """PlaCo's robot has wbc's joints and inertias, plus a frame at each wbc contact (a foot's point, a sole's centre)."""
    import numpy as np
    import pinocchio as pin

    from wbc import stacks
    from wbc.robots import legged
    from wbc.robots.meshes import example_robot_data_urdf

    _load()
    import peers_legged

    problem = peers_legged.LEGGED[name]
    robot = getattr(legged, problem.robot)()
    contacts = stacks.controller(problem.stack, robot).contacts
    text = peers_legged.urdf_text(example_robot_data_urdf(problem.urdf), contacts)
    model = pin.buildModelFromXML(text, pin.JointModelFreeFlyer())
    assert list(model.names) == list(robot.pin_model.names)
    q = legged.stance(robot)
    assert np.allclose(pin.crba(model, model.createData(), q), pin.crba(robot.pin_model, robot.pin_model.createData(), q))
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    ref = robot.pin_model.createData()
    pin.framesForwardKinematics(robot.pin_model, ref, q)
    for c in contacts:
        c.bind(robot.pin_model)
        expected, _ = c.point(robot.pin_model, ref)
        assert np.allclose(data.oMf[model.getFrameId(f"{c.name}_contact")].translation, expected, atol=1e-12)


def test_the_shuffled_order_gives_each_controller_every_predecessor():
    """Each step calls every controller once; shuffled, each follows each other about as often, rotating, not."""
    from collections import Counter

    _load()
    import peers_timing

    names = ["placo", "osc", "osc-numpy", "jt"]

    def predecessors(order):
        orders = peers_timing.call_orders(names, 4000, order)
        assert all(sorted(step) == sorted(names) for step in orders)
        calls = [name for step in orders for name in step]
        return Counter((a, b) for a, b in zip(calls, calls[1:]) if a != b)

    shuffled = predecessors("shuffled")
    assert len(shuffled) == len(names) * (len(names) - 1)
    assert max(shuffled.values()) < 1.3 * min(shuffled.values())
    rotating = predecessors("rotating")  # the bias the shuffle removes: some pairs never, some three times as often
    assert len(rotating) < len(names) * (len(names) - 1)
    assert max(rotating.values()) > 2.0 * min(rotating.values())

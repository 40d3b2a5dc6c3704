"""benchmarks/bench_peers.py without PlaCo: it names the extra to install and exits, running nothing."""

import importlib.util
import sys
from pathlib import Path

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

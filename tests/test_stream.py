"""A long run's log streamed to disk (``wbc.apps.stream``): bounded memory, the same figures and files.

A run longer than the recorder's chunk keeps one chunk per array in memory and
appends full chunks to files; its figures and its ``.npz``/``.csv`` files are
those of the same steps held in memory. The chunk is made small here so a
short run streams.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from helpers import call_cli

from wbc import stacks
from wbc.apps import checks, stream
from wbc.apps.scenario import LOGGED, Push, RunLog, Scenario, run
from wbc.exceptions import WbcError


def _held_in_memory(log: RunLog) -> RunLog:
    """The same log with every array read into memory and no stream."""
    arrays = {name: np.array(getattr(log, name)) for name in (*LOGGED, "R")}
    return RunLog(log.controller, log.push, log.tau_limit, log.q_lower, log.q_upper, qp_failures=log.qp_failures,
                  meta=log.meta, fallbacks=log.fallbacks, first_fallback=log.first_fallback, **arrays)


def _run(robot, duration, chunk=None, **kwargs):
    controller = stacks.controller("jt", robot, robot.circle)
    push = Push(start=1.05, duration=0.15)  # a mean error from 1 s to 1.05 s, a peak in the push
    return run(robot, controller, Scenario(reference=robot.circle, push=push, duration=duration), chunk=chunk,
               **kwargs)


@pytest.fixture(scope="module")
def streamed(robot):
    return _run(robot, 1.3, chunk=200)


def test_a_run_longer_than_its_chunk_streams_with_a_fixed_buffer(robot, streamed):
    store = streamed.stream
    assert store is not None
    assert len(streamed.t) == len(store) == 1300
    assert store.flushes == 7, "six full chunks of 200 steps and the last 100"
    assert all(buffer.shape[0] == 200 for buffer in store.buffers.values()), "memory: one chunk, whatever the length"
    assert isinstance(streamed.q, np.memmap)
    np.testing.assert_allclose(np.diff(streamed.t), robot.dt)
    assert _run(robot, 0.1).stream is None, "a run within its chunk is held in memory, as before"


def test_the_streamed_log_has_the_figures_and_files_of_the_same_steps_in_memory(streamed, tmp_path):
    held = _held_in_memory(streamed)
    assert streamed.metrics() == held.metrics()
    for log, name in ((streamed, "streamed"), (held, "held")):
        log.save(tmp_path / f"{name}.npz")
        log.save(tmp_path / f"{name}.csv")
    assert (tmp_path / "streamed.csv").read_text() == (tmp_path / "held.csv").read_text()
    with np.load(tmp_path / "streamed.npz") as a, np.load(tmp_path / "held.npz") as b:
        assert sorted(a.files) == sorted(b.files)
        for key in a.files:
            np.testing.assert_array_equal(a[key], b[key], err_msg=key)
        assert json.loads(str(a["meta"]))["metrics"]["steps"] == 1300


def test_the_spill_folder_goes_with_the_store(robot, tmp_path):
    log = _run(robot, 0.5, chunk=100, folder=tmp_path)
    folder = log.stream.folder
    assert folder.parent == tmp_path and any(folder.iterdir())
    log.stream.close()
    assert not folder.exists()


def test_a_run_stopped_before_its_first_step_streams_nothing(robot):
    store = stream.ColumnStore({"t": (), "q": (7,)}, chunk=10)
    assert len(store) == 0
    assert store.column("q").shape == (0, 7)
    assert list(store.chunks()) == []
    store.close()


@pytest.mark.parametrize("q", [0.0, 1.0, 50.0, 99.0, 99.9, 100.0])
def test_percentile_matches_numpy_exactly_in_bounded_memory(monkeypatch, rng, q):
    monkeypatch.setattr(stream, "SELECT_IN_MEMORY", 500)  # force the histogram passes
    values = np.concatenate([rng.exponential(50.0, 40_001), np.full(3000, 42.0)])  # ties, a long tail

    def chunks():
        return (values[i : i + 7_777] for i in range(0, values.size, 7_777))

    assert stream.percentile(chunks, values.size, q) == np.percentile(values, q)


def test_a_streamed_run_needs_the_disk_it_would_fill(tmp_path):
    with pytest.raises(WbcError, match=r"^--duration: 1,000,000,000,000 steps would write about .* GiB"):
        checks.check_log_disk(10**12, checks.stream_bytes_per_step(7), tmp_path / "run.npz")
    assert checks.check_log_disk(1000, checks.stream_bytes_per_step(7)) == 1000 * (8 * (1 + 28 + 18 + 6 + 1) + 72)


def test_a_video_of_a_streamed_run_is_refused_with_the_estimate(capsys, tmp_path):
    code, out, err = call_cli(["push", "--duration", "3600", "--video", str(tmp_path / "run.mp4")], capsys)
    assert code == 2
    assert out == ""
    assert err.startswith("wbc push: error: --video: a 3600 s run renders 90,000 frames")
    assert len(err.strip().splitlines()) == 1
    assert list(tmp_path.iterdir()) == []


@pytest.mark.slow
def test_wbc_push_streams_a_run_longer_than_a_chunk_and_cleans_up(tmp_path):
    """A 66 s run (66,000 steps, one more chunk than memory holds) through the command, its spill folder gone."""
    import os
    import subprocess
    import sys
    from pathlib import Path

    import wbc

    spill = tmp_path / "tmp"
    spill.mkdir()
    env = {**os.environ, "TMPDIR": str(spill),
           "PYTHONPATH": os.pathsep.join([str(Path(wbc.__file__).resolve().parents[1]),
                                          *filter(None, [os.environ.get("PYTHONPATH")])])}
    proc = subprocess.run([sys.executable, "-m", "wbc.apps.cli", "push", "--duration", "66", "--json", "--log",
                           "run.npz"], cwd=tmp_path, env=env, capture_output=True, text=True, timeout=900,
                          check=False)
    assert proc.returncode == 0, proc.stderr
    report = json.loads(proc.stdout)
    assert report["steps"] == 66_000
    assert "wbc push: writing run.npz (66,000 steps)" in proc.stderr
    with np.load(tmp_path / "run.npz") as saved:
        assert saved["t"].shape == (66_000,) and saved["q"].shape == (66_000, 7)
        np.testing.assert_allclose(np.diff(saved["t"]), 1e-3, rtol=1e-9)
        assert json.loads(str(saved["meta"]))["metrics"]["peak_disp_m"] == report["peak_disp_m"]
    assert list(spill.iterdir()) == [], "the streamed columns are removed at the end"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.npz", "tmp"], "no partial file left"

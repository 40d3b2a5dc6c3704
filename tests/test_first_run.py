"""The first run: the kernels as Python while another process fills numba's cache, then the compiled kernels."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from wbc.exceptions import WbcError
from wbc.kernels import background, interpreted, linalg, memory
from wbc.kernels.linalg import mm
from wbc.kernels.projection import null_projector

SRC = str(Path(__file__).resolve().parents[1] / "src")


@pytest.fixture
def python_kernels():
    """The kernels' names bound to their dispatchers again after the test (the twins never outlive it)."""
    yield
    interpreted.use_compiled()
    assert not interpreted.active()


def _child_env(cache: Path | None = None) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = SRC + os.pathsep + env.get("PYTHONPATH", "")
    env.pop("WBC_FIRST_RUN", None)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    return env


def test_a_twin_computes_what_its_kernel_computes(rng):
    """The Python twin of a kernel (and of the kernels it calls) gives the compiled kernel's numbers."""
    A = rng.standard_normal((3, 7))
    B = rng.standard_normal((7, 4))
    np.testing.assert_allclose(interpreted.twin(mm)(A, B), mm(A, B), rtol=0, atol=1e-13)
    np.testing.assert_allclose(interpreted.twin(null_projector)(A, 1e-9), null_projector(A, 1e-9), rtol=0,
                               atol=1e-12)
    # and a rank-deficient one, through the same branch as the kernel
    D = np.vstack([A, A[0]])
    np.testing.assert_allclose(interpreted.twin(null_projector)(D, 1e-9), null_projector(D, 1e-9), rtol=0,
                               atol=1e-12)
    assert interpreted.twin(mm).py_func is mm.py_func


def test_the_address_views_are_the_arrays_themselves(rng):
    """The twins of :mod:`wbc.kernels.memory` view the memory at an address, in C and in Fortran order."""
    a = rng.standard_normal((3, 4))
    f = np.asfortranarray(rng.standard_normal((3, 4)))
    i = np.arange(6, dtype=np.int64)
    np.testing.assert_array_equal(interpreted.twin(memory.floats)(memory.address(a), (3, 4)), a)
    np.testing.assert_array_equal(interpreted.twin(memory.floats_f)(memory.address(f), (3, 4)), f)
    view = interpreted.twin(memory.ints)(memory.address(i), (2, 3))
    view[1, 2] = 99
    assert i[5] == 99


def test_twin_of_something_else_is_a_clear_error():
    with pytest.raises(WbcError, match="is not a compiled kernel of wbc.kernels"):
        interpreted.twin(len)


def test_the_switch_binds_every_kernel_name_to_its_twin_and_back(python_kernels):
    """``module.kernel`` and a name imported from a kernel module both call the twin, then the dispatcher again."""
    from wbc.solvers import hierarchy

    kernel = linalg.mm
    imported = hierarchy.null_projector
    assert imported is null_projector
    interpreted.use_python()
    assert linalg.mm is interpreted.twin(kernel)
    assert hierarchy.null_projector is interpreted.twin(null_projector)
    interpreted.use_compiled()
    assert linalg.mm is kernel
    assert hierarchy.null_projector is null_projector


def _osc_run(states=None, steps=200):
    """``osc`` on the Panda from its home: the states of a run integrated with Pinocchio's ABA, or ``states`` replayed."""
    import pinocchio as pin

    from wbc import stacks
    from wbc.robots import panda
    from wbc.trajectory import Circle

    robot = panda()
    controller = stacks.controller("osc", robot, Circle())
    q, v = robot.home.copy(), np.zeros(robot.nv)
    controller.start(q, v)
    data = robot.pin_model.createData()
    seen, taus, paths = [], [], []
    for k in range(steps):
        if states is not None:
            q, v = states[k]
        seen.append((q.copy(), v.copy()))
        taus.append(controller(q, v, k * robot.dt).copy())
        paths.append(controller.last_path)
        v = v + pin.aba(robot.pin_model, data, q, v, taus[-1]) * robot.dt
        q = pin.integrate(robot.pin_model, q, v * robot.dt)
    return seen, np.array(taus), paths


def _balance_run(states):
    from wbc.apps.balance import balance_controller, load

    go2 = load("go2")
    controller = balance_controller(go2)
    controller.start(*states[0])
    taus = [controller(q, v, k * go2.dt).copy() for k, (q, v) in enumerate(states)]
    return np.array(taus), dict(controller.steps_by_path)


def test_the_python_kernels_give_the_compiled_torques(python_kernels, rng):
    """The ``osc`` stack (solver steps while the torque-rate band binds, then closed-form ones) and the Go2's
    contact QP: the same torques on the same states.

    Each controller runs twice on the same states, on the compiled kernels
    and with every kernel's name bound to its twin: every step takes the same
    path, and the torques agree to 1e-9 (relative; 1e-9 N·m near zero) where
    the kernels alone make them, to 1e-8 relative (1e-8 N·m near zero) where
    proxsuite solves (its iterations stop at ``eps_abs`` 1e-9, so inputs equal
    to the last bits can stop them apart: 1.6e-9 relative, 1.15e-8 N·m on a
    12 N·m torque, in one clean clone's run).
    """
    from wbc.apps.balance import load, stance

    go2 = load("go2")
    q0 = stance(go2)
    legged = []
    for k in range(4):
        q = q0.copy()
        q[7:] += 0.02 * rng.standard_normal(go2.nv - 6)
        v = 0.05 * rng.standard_normal(go2.nv)
        v[1] = 0.3 * (k % 2)
        legged.append((q, v))
    states, arm_c, arm_paths_c = _osc_run()
    legged_c, legged_paths_c = _balance_run(legged)
    from wbc.kernels import assembly, contact

    steps = (assembly.assemble_step, contact.contact_step)
    interpreted.use_python()
    assert (assembly.assemble_step, contact.contact_step) == tuple(interpreted.twin(k) for k in steps)
    _, arm_p, arm_paths_p = _osc_run(states)
    legged_p, legged_paths_p = _balance_run(legged)
    interpreted.use_compiled()
    assert (assembly.assemble_step, contact.contact_step) == steps
    assert arm_paths_p == arm_paths_c
    closed = np.array([path == "compiled" for path in arm_paths_c])
    assert 0 < closed.sum() < len(closed)  # both of the arm's paths ran
    np.testing.assert_allclose(arm_p[closed], arm_c[closed], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(arm_p[~closed], arm_c[~closed], rtol=1e-8, atol=1e-8)
    assert legged_paths_p == legged_paths_c
    np.testing.assert_allclose(legged_p, legged_c, rtol=1e-9, atol=1e-9)


_NOTHING_COMPILES = textwrap.dedent("""
    import json
    import numpy as np
    from wbc.kernels import interpreted
    interpreted.use_python()
    from wbc import stacks
    from wbc.apps.balance import balance_controller, load, stance
    from wbc.apps.warm import arm_states, take_every_path
    from wbc.robots import panda
    from wbc.trajectory import Circle

    robot = panda()
    controller = stacks.controller("osc", robot, Circle())
    for q, v in arm_states(robot):
        take_every_path(controller, q, v, 3, robot.dt)
    go2 = load("go2")
    q = stance(go2)
    pushed = np.zeros(go2.nv)
    pushed[1] = 0.3
    legged = balance_controller(go2)
    for v in (np.zeros(go2.nv), pushed):
        take_every_path(legged, q, v, 2, go2.dt)
    print(json.dumps({"loaded": [k.py_func.__module__ + "." + k.py_func.__name__ for k in interpreted.kernels()
                                 if k.signatures], "kernels": len(interpreted.kernels())}))
""")


def test_a_run_on_the_python_kernels_compiles_nothing(tmp_path):
    """A fresh process with the twins serving takes ``osc`` and the Go2's balance down every path: no kernel compiles.

    Every call from Python reaches a twin, none a dispatcher (none has a
    compiled or loaded specialisation after), on an empty cache.
    """
    done = subprocess.run([sys.executable, "-c", _NOTHING_COMPILES], capture_output=True, text=True,
                          env=_child_env(tmp_path), check=False, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["kernels"] > 100
    assert out["loaded"] == []
    assert "compiling" not in done.stderr


_SWITCH = textwrap.dedent("""
    import json, sys
    import numpy as np
    from wbc.kernels import background, interpreted, linalg

    kernel = linalg.mm
    go = sys.argv[1]  # the compile waits for this file: the twin is seen serving first
    argv = [sys.executable, "-c", "import os, time, numpy as np; from wbc.kernels.linalg import mm\\n"
            f"while not os.path.exists({go!r}): time.sleep(0.01)\\nmm(np.eye(2), np.ones((2, 2)))"]
    job = background.BackgroundCompile(argv, "the test's kernel", 1)
    A, B = np.arange(6.0).reshape(2, 3), np.arange(12.0).reshape(3, 4)
    before = {"twin": linalg.mm is interpreted.twin(kernel), "out": linalg.mm(A, B).tolist(),
              "signatures": len(kernel.signatures)}
    open(go, "w").close()
    ready = job.wait(300)
    after = {"dispatcher": linalg.mm is kernel, "out": linalg.mm(np.eye(2), np.ones((2, 2))).tolist(),
             "hits": sum(kernel.stats.cache_hits.values()), "misses": sum(kernel.stats.cache_misses.values())}
    print(json.dumps({"ready": ready, "failure": job.failure, "before": before, "after": after,
                      "active": interpreted.active()}))
""")


def test_the_kernels_switch_to_the_cache_the_background_process_filled(tmp_path):
    """On an empty cache: the twin serves while another process compiles ``mm``; after, ``mm`` loads from the cache."""
    cache = tmp_path / "cache"
    done = subprocess.run([sys.executable, "-c", _SWITCH, str(tmp_path / "go")], capture_output=True, text=True,
                          env=_child_env(cache), check=False, timeout=600)
    assert done.returncode == 0, done.stderr[-2000:]
    out = json.loads(done.stdout.strip().splitlines()[-1])
    assert out["ready"], out["failure"]
    assert out["before"] == {"twin": True, "out": (np.arange(6.0).reshape(2, 3) @ np.arange(12.0).reshape(3, 4))
                             .tolist(), "signatures": 0}
    assert out["after"] == {"dispatcher": True, "out": [[1.0, 1.0], [1.0, 1.0]], "hits": 1, "misses": 0}
    assert not out["active"]
    assert "in a background process" in done.stderr


def test_a_failed_background_compile_leaves_the_kernels_as_python_and_says_so(python_kernels, capsys):
    """A compile process that fails: one line on stderr, the kernels stay Python (the run goes on)."""
    job = background.BackgroundCompile([sys.executable, "-c", "import sys; sys.exit('no compiler here')"],
                                       "the test's kernels", 1, quiet=True)
    assert not job.wait(60)
    assert job.failure == "exit 1: no compiler here"
    assert interpreted.active()
    assert linalg.mm is interpreted.twin(mm)
    err = capsys.readouterr().err.strip().splitlines()
    assert err == ["wbc: compiling the test's kernels in the background failed (exit 1: no compiler here); "
                   "the steps go on as Python"]


def test_a_background_compile_that_ends_well_binds_the_dispatchers_again(python_kernels, capsys):
    job = background.BackgroundCompile([sys.executable, "-c", "pass"], "the test's kernels", 1)
    assert job.wait(60)
    assert not interpreted.active()
    assert linalg.mm is mm
    assert "in a background process" in capsys.readouterr().err


def test_the_python_steps_wait_while_the_compile_lacks_a_core(python_kernels):
    """A compile getting no CPU (here: one that sleeps) makes a Python kernel call wait; one with a core does not."""
    import time

    job = background.BackgroundCompile([sys.executable, "-c", "import time; time.sleep(20)"], "the test's kernels", 1,
                                       quiet=True)
    try:
        time.sleep(background.CHECK_S + 0.05)
        start = time.perf_counter()
        job.pace()  # what a step's kernel twin calls first: the compile's share is about 0, so it waits
        assert time.perf_counter() - start >= 0.9 * background.WAIT_S
        assert job.waited_s >= 0.9 * background.WAIT_S
    finally:
        job.stop()
    assert not job.ready


def test_the_python_steps_do_not_wait_while_the_compile_has_a_core(python_kernels, monkeypatch):
    import time

    monkeypatch.setattr(background, "cpu_seconds", lambda pid: time.perf_counter())  # a whole core, always
    job = background.BackgroundCompile([sys.executable, "-c", "import time; time.sleep(20)"], "the test's kernels", 1,
                                       quiet=True)
    try:
        for _ in range(3):
            time.sleep(background.CHECK_S + 0.05)
            job.pace()
        assert job.waited_s == 0.0
    finally:
        job.stop()


def test_a_short_run_of_cheap_python_steps_does_not_wait_for_the_compile(python_kernels):
    """The compile short of a core, but the run's few steps left as Python cost less than the compile: no wait."""
    import time

    job = background.BackgroundCompile([sys.executable, "-c", "import time; time.sleep(20)"], "the test's kernels", 60,
                                       quiet=True, steps=3)
    try:
        for _ in range(3):
            time.sleep(background.CHECK_S + 0.05)
            job.pace()  # a step's kernel calls it (assemble_step's twin, contact_step's)
        assert job.waited_s == 0.0
    finally:
        job.stop()


def test_the_step_kernels_twins_call_the_pacer_once_a_step_and_the_others_do_not(python_kernels, rng):
    from wbc.kernels import assembly, contact

    calls = []
    interpreted.pace_with(lambda: calls.append(1))
    try:
        for kernel in (assembly.assemble_step, contact.contact_step):
            with pytest.raises(TypeError):  # no arguments: the twin fails after the pacer ran
                interpreted.twin(kernel)()
        interpreted.twin(mm)(rng.standard_normal((2, 2)), rng.standard_normal((2, 2)))
    finally:
        interpreted.pace_with(None)
    assert calls == [1, 1]


def test_cpu_seconds_reads_a_process_and_says_none_for_none():
    assert background.cpu_seconds(os.getpid()) > 0
    assert background.cpu_seconds(2**22 + 12345) is None  # above Linux's largest pid


def test_an_empty_command_is_a_clear_error():
    with pytest.raises(WbcError, match="argv must name"):
        background.BackgroundCompile([], "nothing", 1)


def test_a_process_that_compiled_kernels_already_starts_no_background_compile(rng):
    """A test session or a second command in one process: its kernels are in memory, so it compiles in place."""
    from wbc.apps import warm

    mm(rng.standard_normal((2, 2)), rng.standard_normal((2, 2)))
    assert interpreted.any_compiled()
    assert warm.first_run("balance", "go2") is None
    assert not interpreted.active()
    with pytest.raises(WbcError, match="unknown command 'wipe'"):
        warm.first_run("wipe")


def test_one_compile_per_cache_and_command_across_processes(python_kernels):
    """While one process compiles a command into a cache, another finds it and starts none; after, none is found."""
    argv = [sys.executable, "-c", "import time; time.sleep(30)"]
    assert not background.another_compiles(argv)
    job = background.BackgroundCompile(argv, "the test's kernels", 1, quiet=True)
    try:
        assert background.another_compiles(argv)
        assert background.current() is job
    finally:
        job.stop()
    assert job.failure == "stopped"
    assert not background.another_compiles(argv)
    assert background.current() is None


def test_the_cli_starts_the_first_run_of_push_balance_and_walk_only(monkeypatch):
    """``wbc push`` on a QP stack, ``wbc balance`` and ``wbc walk`` (whose ``--command`` is a file) ask for it."""
    from wbc.apps import warm
    from wbc.apps.cli import build_parser, kernels

    calls = []
    monkeypatch.setattr(warm, "first_run", lambda *a, duration: calls.append((*a, duration)))
    monkeypatch.delenv("WBC_FIRST_RUN", raising=False)
    for argv in (["walk"], ["walk", "--robot", "g1"], ["balance", "--robot", "go2"], ["push", "--controller", "osc"],
                 ["push"], ["compile"]):
        kernels.first_run(build_parser().parse_args(argv))
    assert calls == [("balance", "go2", 10.0), ("balance", "g1", 10.0), ("balance", "go2", 5.0),
                     ("push", "osc", "proxsuite", 8.0)]
    monkeypatch.setenv("WBC_FIRST_RUN", "wait")
    kernels.first_run(build_parser().parse_args(["walk"]))
    assert len(calls) == 4

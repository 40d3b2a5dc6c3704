"""Compile ``wbc``'s kernels into numba's on-disk cache before the first run (``wbc compile``).

The kernels compile at their first call (``@njit(cache=True)``): the first
process after an install pays a minute or two, every later one loads them in
about a second. :func:`compile_kernels` pays it up front, by taking every path
of the shipped controllers on a few states, in three parts: ``arm``, the
registry's QP stacks on the Panda's compiled step (each of the solver's paths,
native proxsuite and DAQP); ``reference``, the same on the numpy reference path
and the closed-form laws; ``legged``, the balance stacks of the Go2 and the G1
(compiled contact step and its numpy twin). The parts run in their own
processes, side by side (``jobs``): numba compiles on one core.

:func:`take_every_path` is also what the FR3 bridge runs before its 1 kHz loop,
so no kernel loads on the loop's first binding step.

:func:`first_run` is the other way, for a command run on a cold cache
(``wbc push``, ``wbc balance``, ``wbc walk``): ``python -m wbc.apps.warm push
NAME SOLVER`` (or ``balance ROBOT``) compiles the one stack the command runs
in a background process while the run steps with the kernels as Python
(:mod:`wbc.kernels.background`, :mod:`wbc.kernels.interpreted`).
"""

from __future__ import annotations

import subprocess
import sys
import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from wbc.exceptions import WbcError

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.controller import Controller
    from wbc.kernels.background import BackgroundCompile
    from wbc.robot import Robot

#: The parts :func:`compile_kernels` runs, each in its own process (the longest first).
PARTS = ("arm", "legged", "reference")

#: Steps each controller takes per path.
STEPS = 3


def take_every_path(controller: Controller, q: np.ndarray, v: np.ndarray, steps: int, dt: float) -> None:
    """Run ``controller`` ``steps`` times on ``(q, v)``, then :data:`STEPS` times down each of its solver's other paths.

    A QP controller (one with a hierarchical ``qp``) also solves with the
    equality-first QP, then level by level, ``STEPS`` times each, so the
    kernels of a step a limit binds are loaded too. It is reset and started on
    ``(q, v)`` before and after.
    """
    controller.reset()
    controller.start(q, v)
    for k in range(steps):
        controller(q, v, k * dt)
    qp = getattr(controller, "qp", None)
    if qp is not None and hasattr(qp, "closed_form_first") and hasattr(qp, "equality_first"):
        saved = (qp.closed_form_first, qp.equality_first)
        try:
            for closed_form_first, equality_first in ((False, True), (False, False)):
                qp.closed_form_first, qp.equality_first = closed_form_first, equality_first
                for k in range(STEPS):
                    controller(q, v, k * dt)
        finally:
            qp.closed_form_first, qp.equality_first = saved
        controller.reset()
        controller.start(q, v)


def arm_states(robot: Robot) -> list[tuple[np.ndarray, np.ndarray]]:
    """The home at rest, and the elbow moving at 1 rad/s toward its limit 0.02 rad from it (the limits bind)."""
    home = robot.home.copy()
    near = home.copy()
    near[3] = robot.limits.q_lower[3] + 0.02
    moving = np.zeros(robot.nv)
    moving[3] = -1.0
    return [(home, np.zeros(robot.nv)), (near, moving)]


def _warm_panda(compiled: bool) -> None:
    """Every registered stack on the Panda with both native solvers; the QP stacks on the compiled step or not."""
    from wbc import stacks
    from wbc.robots import panda
    from wbc.solvers.registry import NATIVE_DAQP, NATIVE_PROXSUITE
    from wbc.trajectory import Circle

    robot = panda()
    states = arm_states(robot)
    for name in stacks.names(floating=False):
        if stacks.entry(name).qp:
            variants = [{"solver": s, "compiled": compiled} for s in (NATIVE_PROXSUITE, NATIVE_DAQP)]
        else:
            variants = [] if compiled else [{}]
        for options in variants:
            controller = stacks.controller(name, robot, Circle(), **options)
            for q, v in states:
                take_every_path(controller, q, v, STEPS, robot.dt)


def warm_arm() -> None:
    """The registry's QP stacks on the Panda's compiled step."""
    _warm_panda(compiled=True)


def warm_reference() -> None:
    """The registry's QP stacks on the numpy reference path, and its closed-form laws, on the Panda."""
    _warm_panda(compiled=False)


def warm_legged() -> None:
    """The balance stacks of the Go2 and the G1 (default, momentum, the G1's reach), compiled and numpy."""
    from wbc.apps.balance import balance_controller, load, stance

    for robot_name, extras in (("go2", ({},)), ("g1", ({}, {"reach": True}))):
        robot = load(robot_name)
        q = stance(robot)
        v = np.zeros(robot.nv)
        pushed = v.copy()
        pushed[1] = 0.3
        for options in (*extras, {"momentum": True}):
            compiled = balance_controller(robot, **options)
            numpy_path = balance_controller(robot, **options, compiled=False)
            for controller in (compiled, numpy_path):
                for state_v in (v, pushed):
                    take_every_path(controller, q, state_v, STEPS, robot.dt)


_WARM = {"arm": warm_arm, "legged": warm_legged, "reference": warm_reference}


def warm_push(name: str, solver: str) -> None:
    """The one stack ``wbc push --controller NAME --solver SOLVER`` runs, on the Panda's compiled step: each of its paths."""
    from wbc import stacks
    from wbc.robots import panda
    from wbc.trajectory import Circle

    robot = panda()
    controller = stacks.controller(name, robot, Circle(), solver=solver)
    for q, v in arm_states(robot):
        take_every_path(controller, q, v, STEPS, robot.dt)


def warm_balance(robot_name: str) -> None:
    """The default balance stack of one robot (what ``wbc balance`` and ``wbc walk`` run), compiled: each of its paths."""
    from wbc.apps.balance import balance_controller, load, stance

    robot = load(robot_name)
    q = stance(robot)
    v = np.zeros(robot.nv)
    pushed = v.copy()
    pushed[1] = 0.3
    controller = balance_controller(robot)
    for state_v in (v, pushed):
        take_every_path(controller, q, state_v, STEPS, robot.dt)


#: The commands whose first run :func:`first_run` compiles in the background: name -> its warm-up (on its arguments).
_COMMANDS = {"push": warm_push, "balance": warm_balance}

#: About how much CPU each command's background compile takes [s]: the arm's compile in the run took 58 s of CPU,
#: the background one of the balance stack 74 s (``benchmarks/first_run.py``, on the shared 2-core machine).
FIRST_RUN_COMPILE_S = {"push": 60, "balance": 75}


def first_run(command: str, *arguments: str, duration: float | None = None) -> BackgroundCompile | None:
    """Compile what ``wbc COMMAND`` uses in a background process when numba's cache lacks it; the run steps meanwhile.

    ``duration`` is the run's simulated time [s], if known: with the robot's
    control period it gives the run's length in steps, by which the Python
    steps are paced (:meth:`~wbc.kernels.background.BackgroundCompile.pace`).

    Returns ``None`` when the cache holds the command's kernels (nothing to
    do), when this process has compiled or loaded kernels already, or when
    another process compiles the same into the same cache; else the running
    :class:`~wbc.kernels.background.BackgroundCompile`: until it ends, the
    kernels run as Python (:mod:`wbc.kernels.interpreted`).

    Raises:
        WbcError: An unknown command.
    """
    from wbc.kernels import background, cached_on_disk, interpreted
    from wbc.kernels.assembly import assemble_step
    from wbc.kernels.contact import contact_step
    from wbc.kernels.levels import start_is_optimal

    if command not in _COMMANDS:
        msg = f"unknown command {command!r}; the commands are {', '.join(_COMMANDS)}"
        raise WbcError(msg)
    if command == "push":
        markers, what = (assemble_step, start_is_optimal), "the arm's kernels"
    else:
        markers, what = (contact_step, start_is_optimal), "the contact kernels"
    running = background.current()
    if running is not None:
        return running
    # A process that has compiled or loaded kernels already pays its compiles in place (a test session, a
    # second command in one process); one whose kernels are cached has nothing to wait for.
    if interpreted.any_compiled() or all(cached_on_disk(kernel) for kernel in markers):
        return None
    argv = [sys.executable, "-m", "wbc.apps.warm", command, *arguments]
    if background.another_compiles(argv):
        return None  # one compile per cache and command: this run compiles in place, as before
    steps = None
    if duration is not None:
        from wbc.apps.balance import load
        from wbc.robots import panda

        robot = panda() if command == "push" else load(arguments[0])
        steps = max(1, round(duration / robot.dt))
    return background.BackgroundCompile(argv, what, FIRST_RUN_COMPILE_S[command], steps=steps)


@dataclass
class Compiled:
    """One part of :func:`compile_kernels`.

    Attributes:
        part: Its name.
        seconds: Its process's wall time [s].
        compiled: Kernel signatures numba compiled in it (0: all came from the cache).
        loaded: Kernel signatures it loaded from the cache.
    """

    part: str
    seconds: float
    compiled: int
    loaded: int


def _cache_counts() -> tuple[int, int]:
    """Signatures compiled and loaded from the cache, over every numba kernel of ``wbc`` this process imported."""
    from numba.core.registry import CPUDispatcher

    compiled = loaded = 0
    for name, module in list(sys.modules.items()):
        if not (name == "wbc" or name.startswith("wbc.")):
            continue
        for value in vars(module).values():
            if isinstance(value, CPUDispatcher) and value.__module__ == name:
                compiled += sum(value.stats.cache_misses.values())
                loaded += sum(value.stats.cache_hits.values())
    return compiled, loaded


def compile_kernels(parts: Sequence[str] = PARTS, jobs: int = 2) -> list[Compiled]:
    """Run each part in its own Python process, ``jobs`` at a time; return them in the order given.

    Raises:
        WbcError: An unknown part, ``jobs`` < 1, or a part's process failed (its stderr's tail).
    """
    unknown = [p for p in parts if p not in _WARM]
    if unknown:
        msg = f"unknown part(s) {', '.join(map(repr, unknown))}; the parts are {', '.join(PARTS)}"
        raise WbcError(msg)
    if not (isinstance(jobs, int) and jobs >= 1):
        msg = f"jobs must be an integer of at least 1, got {jobs!r}"
        raise WbcError(msg)
    pending = list(parts)
    running: list[tuple[str, float, subprocess.Popen[str]]] = []
    done: dict[str, Compiled] = {}
    try:
        while pending or running:
            while pending and len(running) < jobs:
                part = pending.pop(0)
                process = subprocess.Popen([sys.executable, "-m", "wbc.apps.warm", part], stdout=subprocess.PIPE,
                                           stderr=subprocess.PIPE, text=True)
                running.append((part, time.perf_counter(), process))
            finished = [r for r in running if r[2].poll() is not None]
            if not finished:
                time.sleep(0.05)
                continue
            for entry in finished:
                running.remove(entry)
                part, start, process = entry
                stdout, stderr = process.communicate()
                seconds = time.perf_counter() - start
                if process.returncode != 0:
                    tail = "\n".join(stderr.strip().splitlines()[-5:])
                    msg = f"compiling the {part!r} kernels failed (exit {process.returncode}):\n{tail}"
                    raise WbcError(msg)
                compiled, loaded = (int(n) for n in stdout.split()[-2:])
                done[part] = Compiled(part, seconds, compiled, loaded)
    finally:
        for _, _, process in running:
            process.kill()
            process.wait()
    return [done[p] for p in parts]


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m wbc.apps.warm PART``: take every path of one part's controllers; print the signatures compiled and loaded."""
    args = list(sys.argv[1:] if argv is None else argv)
    if args and args[0] in _COMMANDS:
        _COMMANDS[args[0]](*args[1:])
        print(*_cache_counts())
        return 0
    if len(args) != 1 or args[0] not in _WARM:
        print(f"usage: python -m wbc.apps.warm {{{','.join(PARTS)}}}", file=sys.stderr)
        return 2
    _WARM[args[0]]()
    print(*_cache_counts())
    return 0


if __name__ == "__main__":
    sys.exit(main())

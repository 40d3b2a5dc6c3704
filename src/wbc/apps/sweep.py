r"""Stiffness sweeps: the push scenario over a grid of gains and pushes, in parallel.

A sweep runs :func:`wbc.apps.scenario.run` once per point of a grid (controller,
stiffness, damping ratio, push force, push length) and measures what the
push did. Each point runs twice, with the push and without it (its *twin*);
the difference of the two flange paths is the displacement the push caused,
free of the tracking lag both runs share:

.. math::

    \Delta x(t) = x_{push}(t) - x_{free}(t) \quad [m], \qquad
    d_{static} = \operatorname{mean}_{t \in [t_1 - 0.25\,s,\ t_1)} \Delta x(t) \cdot \hat F \quad [m]

with :math:`t_1` the end of the push and :math:`\hat F` its direction. A
spring of stiffness :math:`K_p` [N/m] settles at :math:`|F| / K_p`, the
static prediction the sweep's figure draws beside the measured curve.

Points run in local processes (:class:`concurrent.futures.ProcessPoolExecutor`)
or on a Ray cluster. A point that fails is a row with its ``error`` filled in,
never a missing row.
"""

from __future__ import annotations

import csv
import functools
import itertools
import logging
import math
import multiprocessing
import os
import signal
import sys
import time
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

import numpy as np

from wbc.apps.checks import make_folder
from wbc.exceptions import WbcError

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from wbc.robot import Robot

logger = logging.getLogger(__name__)

#: Length of the end of the push over which the static displacement is averaged [s].
SETTLE_WINDOW_S = 0.25

#: Columns of the sweep's CSV, in order: the point's parameters, then what was measured.
PARAMETERS = (
    "controller", "kp", "damping_ratio", "push_force", "push_duration", "push_start", "push_at", "solver",
    "robot", "ee_frame",
)
MEASURES = (
    "static_pred_m", "static_disp_m", "push_peak_disp_m", "peak_disp_m", "peak_force_n",
    "peak_sensor_force_n", "mean_err_m", "tau_over_limit_steps", "qp_failures", "step_us_p50",
    "wall_s", "error",
)
COLUMNS = PARAMETERS + MEASURES
#: Measures that depend on the machine's load, not on the physics (left out of comparisons).
TIMING = ("step_us_p50", "wall_s")


class SweepError(WbcError, ValueError):
    """A sweep was asked for with bad input: a range, a grid or a backend."""


@dataclass(frozen=True)
class SweepPoint:
    r"""One point of a sweep grid.

    Attributes:
        controller: Command-line controller name (``jt``, ``impedance``, ``osc``, ``osc-closed-form``).
        kp: Task stiffness [N/m], > 0.
        damping_ratio: Damping ratio :math:`\zeta` (1 is the lab's; see
            the registry, :func:`wbc.stacks.controller`), >= 0.
        push_force: Push along +x on the hand [N] (negative pushes along -x).
        push_duration: Length of the push [s], > 0.
        push_start: Start of the push [s], >= 0; the run ends when the push does.
        push_at: Where the push acts on the hand: ``com``, its centre of mass
            (the lab's), or ``flange``, the controlled point (the hand's frame
            origin, ``attachment_site``).
        solver: QP solver, for ``impedance`` and ``osc``.
        robot: ``panda``, ``ur5``, ``xarm7`` or a URDF path
            (:func:`wbc.robots.by_name`); the run traces its circle.
        ee_frame: The end-effector link of a URDF path, else ``None``.
    """

    controller: str = "jt"
    kp: float = 1500.0
    damping_ratio: float = 1.0
    push_force: float = 30.0
    push_duration: float = 1.0
    push_start: float = 3.0
    push_at: str = "com"
    solver: str = "proxsuite"
    robot: str = "panda"
    ee_frame: str | None = None


#: Where a push can act (:attr:`SweepPoint.push_at`).
PUSH_POINTS = ("com", "flange")


def parse_range(name: str, text: str, minimum: float | None = None, strict: bool = False) -> list[float]:
    """Parse ``START:STOP:POINTS[:log]`` (evenly spaced, ends included) or a single number.

    ``:log`` spaces the points geometrically (``START`` and ``STOP`` > 0).

    Args:
        name: Option name, for messages (``--kp``).
        text: What the user wrote.
        minimum: Lowest value allowed, or ``None``.
        strict: Whether ``minimum`` itself is refused.

    Returns:
        The values, in order.

    Raises:
        SweepError: Not a number nor a range, fewer than one point, one point
            with ``START != STOP``, or a value out of range.
    """
    fields = text.strip().split(":")
    spacing = "linear"
    if len(fields) == 4 and fields[3].strip().lower() in ("log", "lin", "linear"):
        spacing = "log" if fields[3].strip().lower() == "log" else "linear"
        fields = fields[:3]
    try:
        numbers = [float(f) for f in fields]
    except ValueError:
        numbers = []
    if len(fields) not in (1, 3) or len(numbers) != len(fields) or not all(map(math.isfinite, numbers)):
        msg = f"{name} must be a number or START:STOP:POINTS[:log], got {text!r}"
        raise SweepError(msg)
    if len(numbers) == 1:
        values = numbers
    else:
        start, stop, count = numbers
        if count != int(count) or count < 1:
            msg = f"{name}: POINTS must be a whole number >= 1, got {fields[2]!r} in {text!r}"
            raise SweepError(msg)
        if int(count) == 1 and start != stop:
            msg = f"{name}: one point from {start:g} to {stop:g} is ambiguous; give a single number"
            raise SweepError(msg)
        if spacing == "log":
            if start <= 0.0 or stop <= 0.0:
                msg = f"{name}: a :log range needs START and STOP > 0, got {text!r}"
                raise SweepError(msg)
            values = np.geomspace(start, stop, int(count)).tolist()
        else:
            values = np.linspace(start, stop, int(count)).tolist()
    if minimum is not None:
        bad = [v for v in values if v < minimum or (strict and v == minimum)]
        if bad:
            relation = ">" if strict else ">="
            msg = f"{name} values must be {relation} {minimum:g}, got {bad[0]:g} (from {text!r})"
            raise SweepError(msg)
    return values


def grid(
    kp: Sequence[float],
    damping_ratio: Sequence[float] = (1.0,),
    push_force: Sequence[float] = (30.0,),
    push_duration: Sequence[float] = (1.0,),
    controller: Sequence[str] = ("jt",),
    push_start: float = 3.0,
    push_at: str = "com",
    solver: str = "proxsuite",
    robot: str = "panda",
    ee_frame: str | None = None,
) -> list[SweepPoint]:
    """Return every combination of the axes, Kp varying fastest.

    Raises:
        SweepError: An empty axis, a Kp <= 0, a negative damping ratio, a push
            length <= 0, a negative push start, an unknown controller or push point.
    """
    from wbc import stacks

    axes = {"kp": kp, "damping_ratio": damping_ratio, "push_force": push_force,
            "push_duration": push_duration, "controller": controller}
    for key, values in axes.items():
        if len(values) == 0:
            msg = f"the sweep's {key} axis has no points"
            raise SweepError(msg)
    checks = (("kp", kp, lambda v: v > 0.0, "> 0"), ("damping_ratio", damping_ratio, lambda v: v >= 0.0, ">= 0"),
              ("push_duration", push_duration, lambda v: v > 0.0, "> 0"))
    for key, values, ok, relation in checks:
        for v in values:
            if not (math.isfinite(v) and ok(v)):
                msg = f"{key} must be finite and {relation}, got {v!r}"
                raise SweepError(msg)
    if not all(math.isfinite(f) for f in push_force):
        msg = f"push_force must be finite, got {list(push_force)!r}"
        raise SweepError(msg)
    if not (math.isfinite(push_start) and push_start >= 0.0):
        msg = f"push_start must be finite and >= 0, got {push_start!r}"
        raise SweepError(msg)
    if push_at not in PUSH_POINTS:
        msg = f"push_at must be one of {', '.join(PUSH_POINTS)}, got {push_at!r}"
        raise SweepError(msg)
    for name in controller:
        if name not in stacks.names("push"):
            msg = f"unknown controller {name!r}; available: {', '.join(stacks.names('push'))}"
            raise SweepError(msg)
    return [
        SweepPoint(c, float(k), float(z), float(f), float(d), float(push_start), push_at, solver, robot, ee_frame)
        for c, z, f, d, k in itertools.product(controller, damping_ratio, push_force, push_duration, kp)
    ]


@functools.lru_cache(maxsize=2)
def _robot(name: str, ee_frame: str | None) -> Robot:
    """The point's robot, built once per process (workers reuse it across points)."""
    from wbc.robots import by_name

    return by_name(name, ee_frame)


def measure(point: SweepPoint) -> dict[str, Any]:
    """Run one point (pushed and twin runs) and return its measures.

    Raises:
        WbcError: The controller refuses the point's gains, or the simulation
            diverged (a non-finite flange position).
    """
    from wbc import stacks
    from wbc.apps.scenario import Push, Scenario, run
    robot = _robot(point.robot, point.ee_frame)
    reference = robot.circle
    force = np.array([point.push_force, 0.0, 0.0])
    duration = point.push_start + point.push_duration
    logs = []
    for f in (force, np.zeros(3)):
        qp = stacks.entry(point.controller).qp
        controller = stacks.controller(point.controller, robot, reference, stiffness=point.kp,
                                       damping_ratio=point.damping_ratio, solver=point.solver if qp else None)
        offset = np.zeros(3) if point.push_at == "flange" else None
        push = Push(f, point.push_start, point.push_duration, offset=offset)
        logs.append(run(robot, controller, Scenario(reference=reference, push=push, duration=duration)))
    pushed, free = logs
    if not (np.all(np.isfinite(pushed.x)) and np.all(np.isfinite(free.x))):
        msg = f"the simulation diverged (non-finite flange position) at Kp = {point.kp:g} N/m"
        raise WbcError(msg)
    metrics = pushed.metrics()
    window = pushed.window(point.push_start, duration)
    delta = pushed.x - free.x
    settle = pushed.window(max(point.push_start, duration - SETTLE_WINDOW_S), duration)
    direction = np.sign(point.push_force) * np.array([1.0, 0.0, 0.0])
    return {
        "static_pred_m": abs(point.push_force) / point.kp,
        "static_disp_m": float(np.mean(delta[settle] @ direction)) if settle.any() else float("nan"),
        "push_peak_disp_m": float(np.max(np.linalg.norm(delta[window], axis=1))) if window.any() else float("nan"),
        "peak_disp_m": metrics["peak_disp_m"],
        "peak_force_n": metrics["peak_force_n"],
        "peak_sensor_force_n": metrics["peak_sensor_force_n"],
        "mean_err_m": metrics["mean_err_m"],
        "tau_over_limit_steps": metrics["tau_over_limit_steps"],
        "qp_failures": metrics["qp_failures"] + free.qp_failures,
        "step_us_p50": metrics["step_us_p50"],
    }


def run_point(point: SweepPoint) -> dict[str, Any]:
    """Measure one point; return its CSV row. Never raises: a failure fills ``error``.

    A sweep reports every point, so any exception (the library's or not) is
    caught here, logged and written into the row.
    """
    start = time.perf_counter()
    row: dict[str, Any] = {**asdict(point), **dict.fromkeys(MEASURES)}
    try:
        row.update(measure(point))
        row["error"] = ""
    except Exception as error:  # reported in the row, not hidden
        logger.info("sweep point %s failed", point, exc_info=True)
        row["error"] = f"{type(error).__name__}: {error}"
    row["wall_s"] = time.perf_counter() - start
    return row


def failed_row(point: SweepPoint, error: BaseException) -> dict[str, Any]:
    """The row of a point whose worker died before it could report."""
    return {**asdict(point), **dict.fromkeys(MEASURES), "error": f"{type(error).__name__}: {error}"}


class Progress:
    """A progress bar on a text stream (stderr), redrawn in place on a terminal.

    Elsewhere (a log file, CI) it prints a line at every tenth of the way.
    """

    def __init__(self, total: int, stream: TextIO | None = None, width: int = 30) -> None:
        self.total = total
        self.stream = stream if stream is not None else sys.stderr
        self.width = width
        self.done = 0
        self.failed = 0
        self._start = time.perf_counter()
        self._tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self._last_tenth = -1

    def update(self, row: dict[str, Any]) -> None:
        """Count one finished point."""
        self.done += 1
        self.failed += bool(row.get("error"))
        tenth = (10 * self.done) // max(self.total, 1)
        if self._tty or tenth > self._last_tenth or self.done == self.total:
            self._last_tenth = tenth
            self._draw()

    def _draw(self) -> None:
        filled = (self.width * self.done) // max(self.total, 1)
        elapsed = time.perf_counter() - self._start
        text = (f"sweep [{'#' * filled}{'.' * (self.width - filled)}] {self.done}/{self.total} points, "
                f"{self.failed} failed, {elapsed:.0f} s")
        if self._tty:
            end = "\n" if self.done == self.total else ""
            self.stream.write(f"\r{text}{end}")
        else:
            self.stream.write(text + "\n")
        self.stream.flush()


def run_sweep(
    points: Sequence[SweepPoint],
    backend: str = "local",
    workers: int | None = None,
    address: str | None = None,
    on_row: Callable[[dict[str, Any]], None] | None = None,
    stop: Callable[[], bool] | None = None,
) -> list[dict[str, Any]]:
    """Run every point; return the rows in the order of ``points``.

    Once ``stop()`` returns true (Ctrl-C), no further point starts: the
    points under way finish and the rows of the points run are returned, in
    the order of ``points`` (the others have none).

    Args:
        points: The grid (:func:`grid`).
        backend: ``local`` (processes on this machine; one worker runs in this
            process) or ``ray`` (a Ray cluster; a local one if ``address`` is
            ``None`` and Ray is not yet initialised).
        workers: Local processes, or the CPUs of a local Ray instance;
            default the machine's CPU count.
        address: Ray cluster address (``auto``, ``ray://host:10001``); Ray backend only.
        on_row: Called with each row as it finishes (a progress bar).
        stop: Asked before each point starts; ``None`` never stops.

    Raises:
        SweepError: Unknown backend, ``workers`` < 1, an address without Ray,
            Ray not installed or its cluster unreachable.
    """
    if backend not in ("local", "ray"):
        msg = f"unknown sweep backend {backend!r}; available: local, ray"
        raise SweepError(msg)
    if workers is not None and workers < 1:
        msg = f"workers must be >= 1, got {workers}"
        raise SweepError(msg)
    if address is not None and backend != "ray":
        msg = "an address is for the ray backend (--backend ray)"
        raise SweepError(msg)
    rows: list[dict[str, Any] | None] = [None] * len(points)

    def done(i: int, row: dict[str, Any]) -> None:
        rows[i] = row
        if on_row is not None:
            on_row(row)

    stopped = stop if stop is not None else (lambda: False)
    if backend == "ray":
        _run_ray(points, workers, address, done, stopped)
    else:
        _run_local(points, workers or os.cpu_count() or 1, done, stopped)
    return [row for row in rows if row is not None]


def _ignore_sigint() -> None:
    """A worker's start: Ctrl-C is the parent's to handle (it lets the points under way finish)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _run_local(points: Sequence[SweepPoint], workers: int, done: Callable[[int, dict[str, Any]], None],
               stop: Callable[[], bool]) -> None:
    if workers == 1 or len(points) == 1:
        for i, point in enumerate(points):
            if stop():
                return
            done(i, run_point(point))
        return
    # Spawned workers: forking a process that already runs threads (BLAS, numba) may deadlock.
    # A point is handed to a worker only when one is free, so after a stop none starts.
    context = multiprocessing.get_context("spawn")
    width = min(workers, len(points))
    with ProcessPoolExecutor(max_workers=width, mp_context=context, initializer=_ignore_sigint) as pool:
        waiting = iter(enumerate(points))
        running: dict[Future[dict[str, Any]], int] = {}

        def submit() -> None:
            for i, point in itertools.islice(waiting, width - len(running)):
                running[pool.submit(run_point, point)] = i

        submit()
        while running:
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for future in finished:
                i = running.pop(future)
                try:
                    row = future.result()
                except Exception as error:  # noqa: BLE001 - a dead worker: report its point
                    row = failed_row(points[i], error)
                done(i, row)
            if not stop():
                submit()


def _run_ray(
    points: Sequence[SweepPoint], workers: int | None, address: str | None,
    done: Callable[[int, dict[str, Any]], None], stop: Callable[[], bool],
) -> None:
    try:
        import ray
    except ImportError:
        msg = "the ray backend needs Ray, which is not installed: pip install 'wbc[ray]'"
        raise SweepError(msg) from None
    started = False
    if not ray.is_initialized():
        try:
            ray.init(address=address, num_cpus=workers if address is None else None,
                     include_dashboard=False, logging_level=logging.WARNING)
        except (ConnectionError, RuntimeError, ValueError) as error:
            msg = f"could not start or reach a Ray cluster (address {address!r}): {error}"
            raise SweepError(msg) from error
        started = True
    try:
        remote = ray.remote(num_cpus=1)(run_point)
        refs = {remote.remote(point): i for i, point in enumerate(points)}
        pending = list(refs)
        while pending:
            finished, pending = ray.wait(pending, num_returns=1, timeout=1.0)  # the timeout lets a stop be seen
            for ref in finished:
                i = refs[ref]
                try:
                    row = ray.get(ref)
                except Exception as error:  # noqa: BLE001 - a dead worker or node: report its point
                    row = failed_row(points[i], error)
                done(i, row)
            if stop():  # the points not yet run are cancelled (Ray interrupts those under way)
                for ref in pending:
                    ray.cancel(ref)
                return
    finally:
        if started:
            ray.shutdown()


def summary(rows: Sequence[dict[str, Any]]) -> dict[str, Any]:
    """Counts of the sweep: points, failed, and the first failure's message."""
    failed = [row for row in rows if row.get("error")]
    return {"points": len(rows), "failed": len(failed), "first_error": failed[0]["error"] if failed else None}


def write_csv(rows: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """Write the rows with the columns :data:`COLUMNS`; empty cells for missing values."""
    path = Path(path)
    make_folder(path.parent)
    with path.open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=COLUMNS, extrasaction="ignore")
        writer.writeheader()
        for row in rows:
            writer.writerow({k: ("" if row.get(k) is None else row[k]) for k in COLUMNS})
    return path


def read_csv(path: str | Path) -> list[dict[str, Any]]:
    """Read a sweep CSV back: numbers as floats, empty cells as ``None``."""
    out = []
    with Path(path).open(newline="") as stream:
        for raw in csv.DictReader(stream):
            row: dict[str, Any] = {}
            for key, text in raw.items():
                if key in ("controller", "push_at", "solver", "error", "robot", "ee_frame"):
                    row[key] = text
                else:
                    row[key] = float(text) if text != "" else None
            out.append(row)
    return out


def _curves(rows: Sequence[dict[str, Any]]) -> dict[tuple[Any, ...], list[dict[str, Any]]]:
    """Group the successful rows by everything but Kp, each group sorted by Kp."""
    groups: dict[tuple[Any, ...], list[dict[str, Any]]] = {}
    for row in rows:
        if row.get("error"):
            continue
        key = (row["controller"], row["damping_ratio"], row["push_force"], row["push_duration"], row["push_at"])
        groups.setdefault(key, []).append(row)
    return {k: sorted(v, key=lambda r: r["kp"]) for k, v in groups.items()}


def plot(rows: Sequence[dict[str, Any]], path: str | Path) -> Path:
    """Draw the sweep: displacement, force and tracking error against Kp; save to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    groups = _curves(rows)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    ax_disp, ax_force, ax_err = axes
    several = {
        "controller": len({k[0] for k in groups}) > 1, "zeta": len({k[1] for k in groups}) > 1,
        "F": len({k[2] for k in groups}) > 1, "T": len({k[3] for k in groups}) > 1,
        "at": len({k[4] for k in groups}) > 1,
    }
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for n, (key, group) in enumerate(groups.items()):
        controller, zeta, force, length, at = key
        parts = [controller] if several["controller"] or not any(several.values()) else []
        parts += [f"ζ = {zeta:g}"] * several["zeta"] + [f"F = {force:g} N"] * several["F"]
        parts += [f"{length:g} s push"] * several["T"] + [f"at the {at}"] * several["at"]
        label = ", ".join(parts)
        color = colors[n % len(colors)]
        kp = np.array([r["kp"] for r in group])

        def col(name: str, group: list[dict[str, Any]] = group) -> np.ndarray:
            return np.array([np.nan if r[name] is None else r[name] for r in group], dtype=float)

        ax_disp.plot(kp, 1e3 * col("push_peak_disp_m"), "o-", color=color, ms=3.5,
                     label=f"{label}: peak in the push")
        ax_disp.plot(kp, 1e3 * col("static_disp_m"), "s--", color=color, ms=3.5, mfc="none",
                     label=f"{label}: static (last {SETTLE_WINDOW_S:g} s of the push)")
        ax_force.plot(kp, col("peak_force_n"), "o-", color=color, ms=3.5, label=f"{label}: peak commanded |F|")
        ax_err.plot(kp, 1e3 * col("mean_err_m"), "o-", color=color, ms=3.5, label=label)
    forces = sorted({abs(k[2]) for k in groups})
    for force in forces:
        kp_all = np.array(sorted({r["kp"] for g in groups.values() for r in g}))
        ax_disp.plot(kp_all, 1e3 * force / kp_all, "k:", lw=1.5, label=f"static spring |F|/Kp, {force:g} N")
        ax_force.axhline(force, color="k", ls=":", lw=1.5, label=f"push |F| = {force:g} N")
    ax_disp.set(xscale="log", yscale="log", xlabel="Kp [N/m]", ylabel="displacement the push caused [mm]",
                title="Displacement: measured vs the spring's |F|/Kp")
    ax_force.set(xscale="log", xlabel="Kp [N/m]", ylabel="peak commanded |F| in the push [N]",
                 title="Force the controller commands vs the push")
    ax_err.set(xscale="log", yscale="log", xlabel="Kp [N/m]", ylabel="mean tracking error [mm]",
               title="Tracking error before the push (1 s to push start)")
    for ax in axes:
        drawn = [np.asarray(line.get_ydata(), dtype=float) for line in ax.get_lines()]
        if not any(np.any(np.isfinite(y) & (y > 0.0)) for y in drawn):
            ax.set_yscale("linear")  # a log axis needs a positive value to scale to
        ax.xaxis.set_major_locator(matplotlib.ticker.LogLocator(subs=(1.0, 2.0, 5.0)))
        ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
        ax.yaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
        ax.grid(True, which="both", alpha=0.3)
        if ax.get_lines():
            ax.legend(fontsize=7)
    n_failed = sum(bool(r.get("error")) for r in rows)
    pushes = sorted({(abs(r["push_force"]), r["push_duration"], r["push_start"], r["push_at"]) for r in rows})
    scenario = "; ".join(f"{f:g} N along x at the hand's {'centre of mass' if at == 'com' else 'flange'}, "
                         f"{t0:g} s to {t0 + d:g} s" for f, d, t0, at in pushes[:2]) + ("; ..." if len(pushes) > 2 else "")
    fig.suptitle(f"Push sweep on the lab's circle, {len(rows)} points ({scenario})"
                 + (f", {n_failed} failed (not drawn)" if n_failed else ""))
    fig.tight_layout()
    path = Path(path)
    make_folder(path.parent)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

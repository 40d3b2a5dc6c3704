"""The push scenario: trace a reference, get pushed, log everything, measure."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc.apps.checks import make_folder
from wbc._io import save_npz
from wbc._validation import reference as validated_reference
from wbc._validation import scalar, vector
from wbc.apps.runner import Hook, Runner
from wbc.apps.stream import CHUNK_STEPS, ColumnStore, percentile, write_csv, write_npz
from wbc.exceptions import TaskDefinitionError, WbcError

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.controller import Controller
    from wbc.robot import Robot
    from wbc.trajectory import Reference


class RunAborted(WbcError):
    """The controller raised mid-run (a reference or a user callback that failed).

    :func:`run`, :func:`wbc.apps.soak.run_soak`, :func:`wbc.apps.wipe.run_wipe`
    and the live viewer (:class:`wbc.apps.viewer.LiveSession`) raise it.

    Attributes:
        t: Time of the step that failed [s].
        cause: What the controller (or the callback) raised.
        log: The run's log up to that step (a :class:`RunLog`, a
            :class:`wbc.apps.soak.SoakLog`, a :class:`wbc.apps.wipe.WipeLog`
            or a :class:`wbc.apps.viewer.LiveLog`), every step before it kept.
    """

    def __init__(self, t: float, cause: Exception, log: Any, controller: str | None = None,
                 steps: int | None = None) -> None:
        self.t, self.cause, self.log = t, cause, log
        name = log.controller if controller is None else controller
        steps = len(log.t) if steps is None else steps
        super().__init__(
            f"the controller {name!r} raised at t = {t:.6g} s (step {steps}): "
            f"{type(cause).__name__}: {cause}; the log keeps the {steps} steps before it"
        )


@dataclass(frozen=True)
class Push:
    """A constant external force on a body during a time window.

    Attributes:
        force: Force in world coordinates, shape ``(3,)`` [N]; the lab's is
            30 N along +x.
        start: Start time [s], >= 0.
        duration: Length of the window [s], >= 0.
        body: MuJoCo body it acts on; ``None`` for the robot's ``push_body``
            (the Panda's hand, as in the lab).
        offset: Point of application in the body frame, shape ``(3,)`` [m];
            ``None`` for the body's centre of mass (the lab's choice).
    """

    force: np.ndarray = (30.0, 0.0, 0.0)  # type: ignore[assignment]
    start: float = 3.0
    duration: float = 1.0
    body: str | None = None
    offset: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", vector("push force", self.force, 3))
        object.__setattr__(self, "start", scalar("push start", self.start, minimum=0.0))
        object.__setattr__(self, "duration", scalar("push duration", self.duration, minimum=0.0))
        if self.offset is not None:
            object.__setattr__(self, "offset", vector("push offset", self.offset, 3))
        if self.body is not None and (not isinstance(self.body, str) or not self.body):
            msg = f"push body must be a MuJoCo body name (a non-empty string) or None, got {self.body!r}"
            raise TaskDefinitionError(msg)

    @property
    def end(self) -> float:
        """End of the window [s]."""
        return self.start + self.duration

    def active(self, t: float, step: float = 0.0) -> bool:
        """Whether the push acts at time ``t`` (window ``[start, end)``).

        ``step``: the control step [s]. The ends are then compared half a step off, so the window holds
        ``duration / step`` steps from the one at ``start`` even when ``start`` and ``t`` are sums of
        steps that differ from ``duration`` by a rounding error (a push started at a key press's time).
        """
        half = 0.5 * step
        return self.start - half <= t < self.end - half


@dataclass(frozen=True)
class Scenario:
    """Everything a run needs besides the robot and the controller.

    Attributes:
        reference: End-effector reference the run is scored against;
            ``None`` for the controller's own (:attr:`wbc.Controller.reference`:
            its first Cartesian task's target, or a closed-form law's reference).
        push: Perturbation; default the lab's 30 N, 1 s push at t = 3 s.
        duration: Simulated time [s], > 0.
        q0: Start configuration [rad]; ``None`` for the robot's home (the lab's).
    """

    reference: Reference | None = None
    push: Push = field(default_factory=Push)
    duration: float = 8.0
    q0: np.ndarray | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "duration", scalar("duration", self.duration, minimum=0.0, strict_minimum=True))
        validated_reference("reference", self.reference, optional=True)
        if not isinstance(self.push, Push):
            msg = f"push must be a wbc.apps.scenario.Push, got {self.push!r}"
            raise TaskDefinitionError(msg)
        if self.q0 is not None:
            object.__setattr__(self, "q0", vector("q0", self.q0))


@dataclass
class RunLog:
    """Every step of one run, one row per control step.

    Attributes:
        controller: Controller name.
        t: Time, shape ``(T,)`` [s].
        q: Joint positions, ``(T, n_v)`` [rad].
        qd: Joint velocities, ``(T, n_v)`` [rad/s].
        tau: Commanded torques, ``(T, n_v)`` [N·m].
        tau_applied: Torques the motors applied after clipping, ``(T, n_v)`` [N·m].
        x: End-effector position (MuJoCo site), ``(T, 3)`` [m].
        R: End-effector orientation (the site's rotation matrix, world frame), ``(T, 3, 3)``;
            ``None`` in a log that has none.
        xd: End-effector velocity, ``(T, 3)`` [m/s].
        x_des: Reference position, ``(T, 3)`` [m].
        xd_des: Reference velocity, ``(T, 3)`` [m/s].
        task_force: Commanded Cartesian force, ``(T, 3)``, world frame [N].
        push_force: External force applied, ``(T, 3)``, world frame [N].
        sensor_wrench: Flange force/torque sensor, ``(T, 6)``, site frame [N, N·m].
        compute_us: Controller compute time per step, ``(T,)`` [µs].
        tau_limit: Torque limits, ``(n_v,)`` [N·m].
        q_lower, q_upper: Joint ranges, ``(n_v,)`` [rad].
        push: The perturbation of the run.
        qp_failures: Steps on which the QP failed and the fallback acted.
        meta: Free-form description of the run (gains, solver, ...).
        stream: For a run longer than :data:`wbc.apps.stream.CHUNK_STEPS` steps, the
            :class:`wbc.apps.stream.ColumnStore` its steps were streamed to: the
            arrays are then read-only memory maps of its files, and
            :meth:`metrics` and :meth:`save` read them a chunk at a time, so
            the log of any duration is summarised and written in bounded
            memory. ``None`` for a log held in memory.
    """

    controller: str
    t: np.ndarray
    q: np.ndarray
    qd: np.ndarray
    tau: np.ndarray
    tau_applied: np.ndarray
    x: np.ndarray
    xd: np.ndarray
    x_des: np.ndarray
    xd_des: np.ndarray
    task_force: np.ndarray
    push_force: np.ndarray
    sensor_wrench: np.ndarray
    compute_us: np.ndarray
    tau_limit: np.ndarray
    q_lower: np.ndarray
    q_upper: np.ndarray
    push: Push
    qp_failures: int = 0
    meta: dict[str, Any] = field(default_factory=dict)
    #: Steps on which each fallback rung acted (``relaxed``, ``jt``, ``brake``).
    fallbacks: dict[str, int] = field(default_factory=dict)
    #: Status of the first fallback step (:meth:`wbc.status.ControlStatus.as_dict`), or ``None``.
    first_fallback: dict[str, Any] | None = None
    R: np.ndarray | None = None
    stream: ColumnStore | None = field(default=None, repr=False, compare=False)

    @property
    def error(self) -> np.ndarray:
        """Tracking error norm :math:`|x - x_d|`, shape ``(T,)`` [m]."""
        return np.linalg.norm(self.x - self.x_des, axis=1)

    def window(self, start: float, end: float) -> np.ndarray:
        """Boolean mask of the steps with ``start <= t < end``."""
        return (self.t >= start) & (self.t < end)

    def metrics(self) -> dict[str, Any]:
        """Return the run's figures of merit (the keys of ``wbc push --json``).

        ``peak_disp_m`` and ``peak_force_n`` are taken over the push window,
        ``mean_err_m`` from t = 1 s to the push start (the first second is the
        start-up transient), torques are the commanded ones. A streamed log
        (:attr:`stream`) is read a chunk at a time, to the same figures.
        """
        if len(self.t) == 0:
            msg = "the run has no steps: duration shorter than one control period"
            raise TaskDefinitionError(msg)
        if self.stream is not None:
            return self._figures(self._streamed_measures())
        err = self.error
        push = self.window(self.push.start, self.push.end)
        before = self.window(min(1.0, self.push.start), self.push.start)
        force = np.linalg.norm(self.task_force, axis=1)
        over = np.maximum(self.q - self.q_upper, self.q_lower - self.q)

        def peak(values: np.ndarray, mask: np.ndarray) -> float:
            picked = values[mask]
            return float(np.nanmax(picked)) if picked.size and not np.all(np.isnan(picked)) else float("nan")

        return self._figures({
            "peak_disp_m": peak(err, push),
            "peak_force_n": peak(force, push),
            "mean_err_m": float(np.mean(err[before])) if before.any() else float("nan"),
            "max_abs_tau_nm": np.max(np.abs(self.tau), axis=0).tolist(),
            "joint_limit_violation_rad": float(max(0.0, np.max(over))),
            "step_us_p50": float(np.percentile(self.compute_us, 50)),
            "step_us_p99": float(np.percentile(self.compute_us, 99)),
            "max_tau_rate_nm_s": (
                float(np.max(np.abs(np.diff(self.tau, axis=0)) / np.diff(self.t)[:, None]))
                if len(self.t) > 1 else 0.0
            ),
            "peak_sensor_force_n": peak(np.linalg.norm(self.sensor_wrench[:, :3], axis=1), push),
            "tau_over_limit_steps": int(np.sum(np.any(np.abs(self.tau) > self.tau_limit + 1e-9, axis=1))),
            "final_err_m": float(err[-1]),
        })

    def _figures(self, measured: dict[str, Any]) -> dict[str, Any]:
        """The figures of merit in their order: ``measured`` (from the steps) and the run's description."""
        kp = self.meta.get("kp")
        kp_min = float(np.min(kp)) if kp is not None else None
        push_norm = float(np.linalg.norm(self.push.force))
        m = measured
        return {
            "controller": self.controller,
            "kp": kp,
            "posture_stiffness": self.meta.get("posture_stiffness"),
            "solver": self.meta.get("solver"),
            "peak_disp_m": m["peak_disp_m"],
            "peak_force_n": m["peak_force_n"],
            "mean_err_m": m["mean_err_m"],
            "max_abs_tau_nm": m["max_abs_tau_nm"],
            "tau_limit_nm": self.tau_limit.tolist(),
            "joint_limit_violation_rad": m["joint_limit_violation_rad"],
            "step_us_p50": m["step_us_p50"],
            "step_us_p99": m["step_us_p99"],
            "qp_failures": int(self.qp_failures),
            "fallbacks": dict(self.fallbacks),
            "first_fallback": self.first_fallback,
            "max_tau_rate_nm_s": m["max_tau_rate_nm_s"],
            "push_force_n": self.push.force.tolist(),
            "push_start_s": self.push.start,
            "push_duration_s": self.push.duration,
            "static_disp_pred_m": push_norm / kp_min if kp_min else None,
            "peak_sensor_force_n": m["peak_sensor_force_n"],
            "tau_over_limit_steps": m["tau_over_limit_steps"],
            "final_err_m": m["final_err_m"],
            "steps": len(self.t),
            "dt_s": float(self.meta.get("dt", float("nan"))),
        }

    def _streamed_measures(self) -> dict[str, Any]:
        """The measured figures of :meth:`metrics` from a streamed log, one chunk of steps at a time."""
        assert self.stream is not None
        store = self.stream
        names = ("t", "q", "tau", "x", "x_des", "task_force", "sensor_wrench")
        peaks = {"peak_disp_m": -np.inf, "peak_force_n": -np.inf, "peak_sensor_force_n": -np.inf}
        err_sum, err_count, over_limit = 0.0, 0, 0
        tau_max = np.zeros(self.tau_limit.shape)
        violation = rate = -np.inf
        last_t = last_tau = None
        final_err = float("nan")
        for c in store.chunks(names):
            t = c["t"]
            err = np.linalg.norm(c["x"] - c["x_des"], axis=1)
            push = (t >= self.push.start) & (t < self.push.end)
            before = (t >= min(1.0, self.push.start)) & (t < self.push.start)
            for key, values in (("peak_disp_m", err), ("peak_force_n", np.linalg.norm(c["task_force"], axis=1)),
                                ("peak_sensor_force_n", np.linalg.norm(c["sensor_wrench"][:, :3], axis=1))):
                picked = values[push]
                if picked.size and not np.all(np.isnan(picked)):
                    peaks[key] = max(peaks[key], float(np.nanmax(picked)))
            err_sum += float(np.sum(err[before]))
            err_count += int(np.count_nonzero(before))
            tau = c["tau"]
            tau_max = np.maximum(tau_max, np.max(np.abs(tau), axis=0))  # NaN propagates, as np.max's
            over = np.maximum(c["q"] - self.q_upper, self.q_lower - c["q"])
            violation = np.max([violation, np.max(over)])
            if last_t is not None:
                t, tau = np.concatenate([[last_t], t]), np.vstack([last_tau, tau])
            if len(t) > 1:
                rate = np.max([rate, np.max(np.abs(np.diff(tau, axis=0)) / np.diff(t)[:, None])])
            over_limit += int(np.sum(np.any(np.abs(c["tau"]) > self.tau_limit + 1e-9, axis=1)))
            last_t, last_tau = t[-1], tau[-1]
            final_err = float(err[-1])
        n = len(store)

        def compute_us() -> Any:
            return (c["compute_us"] for c in store.chunks(("compute_us",)))

        return {
            **{key: value if math.isfinite(value) else float("nan") for key, value in peaks.items()},
            "mean_err_m": err_sum / err_count if err_count else float("nan"),
            "max_abs_tau_nm": tau_max.tolist(),
            "joint_limit_violation_rad": float(max(0.0, violation)),
            "step_us_p50": percentile(compute_us, n, 50),
            "step_us_p99": percentile(compute_us, n, 99),
            "max_tau_rate_nm_s": float(rate) if n > 1 else 0.0,
            "tau_over_limit_steps": over_limit,
            "final_err_m": final_err,
        }

    def save(self, path: str | Path) -> Path:
        """Write the log as ``.npz`` (arrays by name, metadata and metrics as JSON under ``meta``) or ``.csv``.

        A ``.csv`` file has one row per step and the columns of :meth:`columns`.
        A streamed log (:attr:`stream`) is written a chunk of steps at a time,
        to the same file.

        Raises:
            TaskDefinitionError: The path ends in neither ``.npz`` nor ``.csv``.
        """
        if Path(path).suffix not in (".npz", ".csv"):
            msg = f"log path must end in .npz or .csv, got {str(path)!r}"
            raise TaskDefinitionError(msg)
        path = Path(path)
        if path.suffix == ".csv":
            if self.stream is not None:
                blocks = (np.column_stack(list(columns_of(chunk).values())) for chunk in self.stream.chunks())
                return write_csv(path, list(columns_of(self._head())), blocks)
            columns = self.columns()
            make_folder(path.parent)
            np.savetxt(path, np.column_stack(list(columns.values())), delimiter=",", fmt="%.10g",
                       header=",".join(columns), comments="")
            return path
        names = [*LOGGED, *(("R",) if self.R is not None else ())]
        fixed = {k: getattr(self, k) for k in ("tau_limit", "q_lower", "q_upper")}
        meta = {"controller": self.controller, **self.meta, "metrics": self.metrics()}
        if self.stream is not None:
            store = self.stream
            chunks = {name: (lambda name=name: (c[name] for c in store.chunks((name,)))) for name in names}
            shapes = {name: (len(store), *store.shapes[name]) for name in names}
            return write_npz(path, chunks, shapes, fixed, meta)
        arrays = {k: getattr(self, k) for k in LOGGED}
        arrays.update(fixed)
        if self.R is not None:
            arrays["R"] = self.R
        return save_npz(path, arrays, meta)

    def _head(self) -> dict[str, np.ndarray]:
        """The first step of each logged array (its column names and shapes)."""
        return {k: np.asarray(getattr(self, k)[:1]) for k in LOGGED}

    def columns(self) -> dict[str, np.ndarray]:
        """Every step's values as named columns of shape ``(T,)``, the ``.csv`` log's, in order.

        ``t`` [s]; ``q0..`` [rad], ``qd0..`` [rad/s], ``tau0..`` (commanded) and
        ``tau_applied0..`` [N·m] per joint; the flange ``x, y, z`` [m] and
        ``vx, vy, vz`` [m/s], the target ``x_des, y_des, z_des`` [m] and
        ``vx_des..`` [m/s]; ``error`` = :math:`|x - x_d|` [m]; the commanded
        ``task_force_x..`` [N], the ``push_force_x..`` applied [N], the flange
        sensor's ``sensor_force_x..`` [N] and ``sensor_torque_x..`` [N·m]
        (site frame); ``compute_us`` [µs].
        """
        return columns_of({k: getattr(self, k) for k in LOGGED})


#: The per-step arrays of a :class:`RunLog`, in the order its ``.npz`` file holds them (``R`` last, if any).
LOGGED = ("t", "q", "qd", "tau", "tau_applied", "x", "xd", "x_des", "xd_des",
          "task_force", "push_force", "sensor_wrench", "compute_us")


def columns_of(a: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The ``.csv`` columns (:meth:`RunLog.columns`) of the logged arrays ``a`` (:data:`LOGGED`), in order."""
    out: dict[str, np.ndarray] = {"t": a["t"]}
    for name in ("q", "qd", "tau", "tau_applied"):
        array = a[name]
        out.update({f"{name}{j}": array[:, j] for j in range(array.shape[1])})
    xyz = ("x", "y", "z")
    out.update({c: a["x"][:, i] for i, c in enumerate(xyz)})
    out.update({f"v{c}": a["xd"][:, i] for i, c in enumerate(xyz)})
    out.update({f"{c}_des": a["x_des"][:, i] for i, c in enumerate(xyz)})
    out.update({f"v{c}_des": a["xd_des"][:, i] for i, c in enumerate(xyz)})
    out["error"] = np.linalg.norm(a["x"] - a["x_des"], axis=1)
    for name, array in (("task_force", a["task_force"]), ("push_force", a["push_force"]),
                        ("sensor_force", a["sensor_wrench"][:, :3]), ("sensor_torque", a["sensor_wrench"][:, 3:])):
        out.update({f"{name}_{c}": array[:, i] for i, c in enumerate(xyz)})
    out["compute_us"] = a["compute_us"]
    return out


class PushHook(Hook):
    """Arms a :class:`Push` on the plant and lets it act in its window."""

    def __init__(self, push: Push) -> None:
        self.push = push

    def start(self, runner: Runner) -> None:
        """Set the push's force, body and point on the plant."""
        push = self.push
        runner.sim.set_push(push.force, push.body or runner.robot.push_body, push.offset)

    def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Let the push act if ``t`` is in its window."""
        if self.push.active(t, runner.dt):
            runner.push_active = True


class RunRecorder(Hook):
    """Records every step of a push run into the arrays of a :class:`RunLog`.

    A run of at most ``chunk`` steps is held in memory, its arrays sized for
    the whole run. A longer one is streamed: the recorder keeps ``chunk``
    steps per array (:attr:`store`, a :class:`wbc.apps.stream.ColumnStore`)
    and appends each full chunk to files in ``folder`` (default the system's
    temporary folder), so its memory does not grow with the run.

    Args:
        robot: The robot.
        reference: The reference logged as ``x_des``, ``xd_des``.
        steps: Steps the run will take at most.
        chunk: Steps kept in memory (default :data:`wbc.apps.stream.CHUNK_STEPS`).
        folder: Where a streamed run's files go.
    """

    def __init__(self, robot: Robot, reference: Reference, steps: int, chunk: int | None = None,
                 folder: str | Path | None = None) -> None:
        nv = robot.nv
        chunk = CHUNK_STEPS if chunk is None else int(chunk)
        self.reference = reference
        shapes = {
            "t": (), "q": (nv,), "qd": (nv,), "tau": (nv,), "tau_applied": (nv,), "x": (3,), "R": (3, 3),
            "xd": (3,), "x_des": (3,), "xd_des": (3,), "task_force": (3,), "push_force": (3,),
            "sensor_wrench": (6,), "compute_us": (),
        }
        self.store: ColumnStore | None = None
        if steps > chunk:
            self.store = ColumnStore(shapes, chunk, folder)
            self.arrays = self.store.buffers
        else:
            self.arrays = {name: np.zeros((steps, *shape)) for name, shape in shapes.items()}

    def after(
        self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, compute_us: float
    ) -> None:
        """Store step ``k``."""
        log, sim, store = self.arrays, runner.sim, self.store
        i = k if store is None else store.filled
        x_des, xd_des, _ = self.reference(t)
        log["t"][i] = t
        log["q"][i] = q
        log["qd"][i] = v
        log["tau"][i] = tau
        log["tau_applied"][i] = sim.applied_torque()
        log["x"][i] = sim.ee_position()
        log["R"][i] = sim.ee_rotation()
        log["xd"][i] = sim.ee_velocity()
        log["x_des"][i] = x_des
        log["xd_des"][i] = xd_des
        log["task_force"][i] = runner.controller.task_force
        log["push_force"][i] = sim.push_force if runner.push_active else 0.0
        log["sensor_wrench"][i] = sim.flange_wrench()
        log["compute_us"][i] = compute_us
        if store is not None:
            store.advance()

    def logged(self, taken: int) -> dict[str, np.ndarray]:
        """The arrays of the ``taken`` steps run (a streamed run's: memory maps of its files)."""
        if self.store is None:
            n = len(self.arrays["t"])
            return self.arrays if taken == n else {name: array[:taken] for name, array in self.arrays.items()}
        self.store.flush()
        return {name: self.store.column(name) for name in self.store.shapes}


def run(
    robot: Robot,
    controller: Controller,
    scenario: Scenario | None = None,
    hooks: Sequence[Hook] = (),
    chunk: int | None = None,
    folder: str | Path | None = None,
) -> RunLog:
    """Run a controller through a scenario in MuJoCo and log every step.

    The loop is :class:`wbc.apps.runner.Runner`'s: MuJoCo computes the state
    at time t, the controller returns torques from ``(q, v, t)`` (timed), the
    push is applied if active (:class:`PushHook`), and MuJoCo integrates one
    period with the motors clipping the torques (:class:`RunRecorder` logs it).

    Args:
        robot: The robot (its ``mj_model`` is the plant).
        controller: The controller; it is reset first.
        scenario: What to run; default the lab's push (the controller's own
            reference, 30 N along +x from 3 s for 1 s, 8 s).
        hooks: More parts of the loop, called first each step (a
            :class:`wbc.apps.runner.StopRequest` ends the run early: the log
            then holds the steps taken, ``meta["stopped_at_s"]`` says when).
        chunk: Steps a run keeps in memory (default
            :data:`wbc.apps.stream.CHUNK_STEPS`, 65.5 s at 1 kHz); a longer run
            streams its log to files (:class:`RunRecorder`, :attr:`RunLog.stream`).
        folder: Where a streamed run's files go (default the system's temporary folder).

    Returns:
        The log of every step taken.

    Raises:
        TaskDefinitionError: No reference in the scenario and none in the controller.
        RunAborted: The controller raised mid-run (a failing reference or
            callback); the exception's ``log`` keeps every step before it.
    """
    scenario = scenario or Scenario()
    reference = scenario.reference or controller.reference
    if reference is None:
        msg = (
            f"the scenario has no reference and the controller {controller.name!r} tracks none "
            "(no Cartesian task): give Scenario(reference=...)"
        )
        raise TaskDefinitionError(msg)
    push = scenario.push
    runner = Runner(robot, controller, q0=scenario.q0, catch_errors=True)
    n = runner.steps_for(scenario.duration)
    recorder = RunRecorder(robot, reference, n, chunk, folder)
    runner.hooks = [*hooks, PushHook(push), recorder]
    runner.run(n)
    lim = robot.limits
    taken = runner.k
    arrays = recorder.logged(taken)
    meta: dict[str, Any] = {**controller.describe(), "dt": runner.dt}
    if runner.stopped:
        meta["stopped_at_s"] = taken * runner.dt
    log = RunLog(
        controller=controller.name, **arrays, tau_limit=lim.tau_max.copy(),
        q_lower=lim.q_lower.copy(), q_upper=lim.q_upper.copy(), push=push,
        qp_failures=controller.qp_failures, meta=meta,
        fallbacks=dict(runner.fallbacks), first_fallback=runner.first_fallback, stream=recorder.store,
    )
    if runner.error is not None:
        t_error, cause = runner.error
        log.meta["error"] = f"at t = {t_error:.6g} s: {type(cause).__name__}: {cause}"
        raise RunAborted(t_error, cause, log) from cause
    return log


def fallback_report(controller: Controller) -> dict[str, Any]:
    """Return ``fallbacks`` (steps per rung) and ``first_fallback`` (the first one's status) of a controller's steps.

    For a controller run outside the simulation loop (the robot bridge, :mod:`wbc.apps.hardware`); the
    loop counts them from its steps' results (:attr:`wbc.apps.runner.Runner.fallbacks`).
    """
    counts = getattr(controller, "fallbacks", None)
    firsts = getattr(controller, "first_fallbacks", None) or {}
    first = min(firsts.values(), key=lambda status: status.t) if firsts else None
    return {
        "fallbacks": dict(counts) if counts is not None else {"relaxed": 0, "jt": 0, "brake": 0},
        "first_fallback": None if first is None else first.as_dict(),
    }

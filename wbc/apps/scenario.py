"""The push scenario: trace a reference, get pushed, log everything, measure."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._io import save_npz
from wbc._validation import reference as validated_reference
from wbc._validation import scalar, vector
from wbc.exceptions import TaskDefinitionError, WbcError
from wbc.apps.runner import Hook, Runner

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.controller import Controller
    from wbc.robot import Robot
    from wbc.trajectory import Reference


class RunAborted(WbcError):
    """The controller raised mid-run (a reference or a user callback that failed).

    Attributes:
        t: Time of the step that failed [s].
        cause: What the controller raised.
        log: The run's log up to that step (:class:`RunLog`), every step before it kept.
    """

    def __init__(self, t: float, cause: Exception, log: RunLog) -> None:
        self.t, self.cause, self.log = t, cause, log
        super().__init__(
            f"the controller {log.controller!r} raised at t = {t:.6g} s (step {len(log.t)}): "
            f"{type(cause).__name__}: {cause}; the log keeps the {len(log.t)} steps before it"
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

    def active(self, t: float) -> bool:
        """Whether the push acts at time ``t`` (window ``[start, end)``)."""
        return self.start <= t < self.end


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
        start-up transient), torques are the commanded ones.
        """
        err = self.error
        push = self.window(self.push.start, self.push.end)
        before = self.window(min(1.0, self.push.start), self.push.start)
        force = np.linalg.norm(self.task_force, axis=1)
        over = np.maximum(self.q - self.q_upper, self.q_lower - self.q)
        push_norm = float(np.linalg.norm(self.push.force))

        def peak(values: np.ndarray, mask: np.ndarray) -> float:
            picked = values[mask]
            return float(np.nanmax(picked)) if picked.size and not np.all(np.isnan(picked)) else float("nan")

        kp = self.meta.get("kp")
        kp_min = float(np.min(kp)) if kp is not None else None
        if len(self.t) == 0:
            msg = "the run has no steps: duration shorter than one control period"
            raise TaskDefinitionError(msg)
        return {
            "controller": self.controller,
            "kp": kp,
            "posture_stiffness": self.meta.get("posture_stiffness"),
            "solver": self.meta.get("solver"),
            "peak_disp_m": peak(err, push),
            "peak_force_n": peak(force, push),
            "mean_err_m": float(np.mean(err[before])) if before.any() else float("nan"),
            "max_abs_tau_nm": np.max(np.abs(self.tau), axis=0).tolist(),
            "tau_limit_nm": self.tau_limit.tolist(),
            "joint_limit_violation_rad": float(max(0.0, np.max(over))),
            "step_us_p50": float(np.percentile(self.compute_us, 50)),
            "step_us_p99": float(np.percentile(self.compute_us, 99)),
            "qp_failures": int(self.qp_failures),
            "fallbacks": dict(self.fallbacks),
            "first_fallback": self.first_fallback,
            "max_tau_rate_nm_s": (
                float(np.max(np.abs(np.diff(self.tau, axis=0)) / np.diff(self.t)[:, None]))
                if len(self.t) > 1 else 0.0
            ),
            "push_force_n": self.push.force.tolist(),
            "push_start_s": self.push.start,
            "push_duration_s": self.push.duration,
            "static_disp_pred_m": push_norm / kp_min if kp_min else None,
            "peak_sensor_force_n": peak(np.linalg.norm(self.sensor_wrench[:, :3], axis=1), push),
            "tau_over_limit_steps": int(np.sum(np.any(np.abs(self.tau) > self.tau_limit + 1e-9, axis=1))),
            "final_err_m": float(err[-1]),
            "steps": len(self.t),
            "dt_s": float(self.meta.get("dt", float("nan"))),
        }

    def save(self, path: str | Path) -> Path:
        """Write the log as ``.npz`` (arrays by name, metadata and metrics as JSON under ``meta``) or ``.csv``.

        A ``.csv`` file has one row per step and the columns of :meth:`columns`.

        Raises:
            TaskDefinitionError: The path ends in neither ``.npz`` nor ``.csv``.
        """
        if Path(path).suffix not in (".npz", ".csv"):
            msg = f"log path must end in .npz or .csv, got {str(path)!r}"
            raise TaskDefinitionError(msg)
        if Path(path).suffix == ".csv":
            columns = self.columns()
            path = Path(path)
            path.parent.mkdir(parents=True, exist_ok=True)
            np.savetxt(path, np.column_stack(list(columns.values())), delimiter=",", fmt="%.10g",
                       header=",".join(columns), comments="")
            return path
        arrays = {
            k: getattr(self, k)
            for k in ("t", "q", "qd", "tau", "tau_applied", "x", "xd", "x_des", "xd_des",
                      "task_force", "push_force", "sensor_wrench", "compute_us",
                      "tau_limit", "q_lower", "q_upper")
        }
        if self.R is not None:
            arrays["R"] = self.R
        return save_npz(path, arrays, {"controller": self.controller, **self.meta, "metrics": self.metrics()})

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
        out: dict[str, np.ndarray] = {"t": self.t}
        for name, array in (("q", self.q), ("qd", self.qd), ("tau", self.tau), ("tau_applied", self.tau_applied)):
            out.update({f"{name}{j}": array[:, j] for j in range(array.shape[1])})
        xyz = ("x", "y", "z")
        out.update({a: self.x[:, i] for i, a in enumerate(xyz)})
        out.update({f"v{a}": self.xd[:, i] for i, a in enumerate(xyz)})
        out.update({f"{a}_des": self.x_des[:, i] for i, a in enumerate(xyz)})
        out.update({f"v{a}_des": self.xd_des[:, i] for i, a in enumerate(xyz)})
        out["error"] = self.error
        for name, array in (("task_force", self.task_force), ("push_force", self.push_force),
                            ("sensor_force", self.sensor_wrench[:, :3]), ("sensor_torque", self.sensor_wrench[:, 3:])):
            out.update({f"{name}_{a}": array[:, i] for i, a in enumerate(xyz)})
        out["compute_us"] = self.compute_us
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
        if self.push.active(t):
            runner.push_active = True


class RunRecorder(Hook):
    """Records every step of a push run into the arrays of a :class:`RunLog`."""

    def __init__(self, robot: Robot, reference: Reference, steps: int) -> None:
        nv, n = robot.nv, steps
        self.reference = reference
        self.arrays = {
            "t": np.zeros(n), "q": np.zeros((n, nv)), "qd": np.zeros((n, nv)),
            "tau": np.zeros((n, nv)), "tau_applied": np.zeros((n, nv)),
            "x": np.zeros((n, 3)), "R": np.zeros((n, 3, 3)), "xd": np.zeros((n, 3)), "x_des": np.zeros((n, 3)),
            "xd_des": np.zeros((n, 3)), "task_force": np.zeros((n, 3)), "push_force": np.zeros((n, 3)),
            "sensor_wrench": np.zeros((n, 6)), "compute_us": np.zeros(n),
        }

    def after(
        self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, compute_us: float
    ) -> None:
        """Store step ``k``."""
        log, sim = self.arrays, runner.sim
        x_des, xd_des, _ = self.reference(t)
        log["t"][k] = t
        log["q"][k] = q
        log["qd"][k] = v
        log["tau"][k] = tau
        log["tau_applied"][k] = sim.applied_torque()
        log["x"][k] = sim.ee_position()
        log["R"][k] = sim.ee_rotation()
        log["xd"][k] = sim.ee_velocity()
        log["x_des"][k] = x_des
        log["xd_des"][k] = xd_des
        log["task_force"][k] = runner.controller.task_force
        if runner.push_active:
            log["push_force"][k] = sim.push_force
        log["sensor_wrench"][k] = sim.flange_wrench()
        log["compute_us"][k] = compute_us


def run(
    robot: Robot, controller: Controller, scenario: Scenario | None = None, hooks: Sequence[Hook] = ()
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
    recorder = RunRecorder(robot, reference, n)
    runner.hooks = [*hooks, PushHook(push), recorder]
    runner.run(n)
    lim = robot.limits
    taken = runner.k
    arrays = recorder.arrays if taken == n else {name: array[:taken] for name, array in recorder.arrays.items()}
    meta: dict[str, Any] = {**describe(controller), "dt": runner.dt}
    if runner.stopped:
        meta["stopped_at_s"] = taken * runner.dt
    log = RunLog(
        controller=controller.name, **arrays, tau_limit=lim.tau_max.copy(),
        q_lower=lim.q_lower.copy(), q_upper=lim.q_upper.copy(), push=push,
        qp_failures=controller.qp_failures, meta=meta,
        **fallback_report(controller),
    )
    if runner.error is not None:
        t_error, cause = runner.error
        log.meta["error"] = f"at t = {t_error:.6g} s: {type(cause).__name__}: {cause}"
        raise RunAborted(t_error, cause, log) from cause
    return log


def fallback_report(controller: Controller) -> dict[str, Any]:
    """Return ``fallbacks`` (steps per rung) and ``first_fallback`` (the first one's status) of a run."""
    counts = getattr(controller, "fallbacks", None)
    firsts = getattr(controller, "first_fallbacks", None) or {}
    first = min(firsts.values(), key=lambda status: status.t) if firsts else None
    return {
        "fallbacks": dict(counts) if counts is not None else {"relaxed": 0, "jt": 0, "brake": 0},
        "first_fallback": None if first is None else first.as_dict(),
    }


def describe(controller: Controller) -> dict[str, Any]:
    """Return the controller's parameters worth recording in a log."""
    meta: dict[str, Any] = {"controller": controller.name}
    gains = getattr(controller, "gains", None)
    if gains is not None:
        kp = gains.stiffness
        meta["kp"] = float(kp[0]) if np.all(kp == kp[0]) else kp.tolist()
        meta["kd"] = gains.damping.tolist()
    task = getattr(controller, "cartesian_task", None) or controller
    ratio = getattr(task, "damping_ratio", None)
    if ratio is not None and getattr(task, "damping", None) is None:
        # An OSC task damped by its ratio: D = 2 zeta sqrt(K Lambda(q)) in task space, which no fixed kd states.
        meta["kd"] = None
        meta["damping_ratio"] = float(ratio)
    for key in ("solver",):
        if hasattr(controller, key):
            meta[key] = getattr(controller, key)
    from wbc.tasks import PostureTask

    tasks = getattr(controller, "tasks", None)
    posture = getattr(controller, "posture_stiffness", None)
    if tasks is not None:
        postures = [task.stiffness for task in tasks if isinstance(task, PostureTask)]
        posture = postures[0] if postures else np.zeros(1)
    if posture is not None:
        meta["posture_stiffness"] = float(posture[0]) if np.all(posture == posture[0]) else posture.tolist()
    return meta

"""The robot bridge: any ``wbc`` controller on a Franka Research 3, through libfranka (``pylibfranka``).

Each millisecond the bridge reads the robot's state (``readOnce``), runs the
controller on ``(q, dq, t)`` with ``t`` the robot's own clock, and sends the
torque less gravity (``writeOnce``): the robot compensates gravity itself.
Before sending it applies the robot's limits on its own side: the torque is
clipped to the datasheet's, its change per cycle to the torque-rate limit
(the robot's ``controller_torque_discontinuity`` reflex; against the
command the robot reports it recorded, ``tau_J_d``), and a joint past its
range or faster than 95 % of its velocity limit ends the motion. Every cycle
is logged as a simulation run is (:class:`wbc.apps.scenario.RunLog`), plus
what only a robot has: the period it reports, the cycles it missed, the torque
sent and the torque it measured.

On any error of the robot (a reflex, a lost connection) the loop stops at
once: nothing is sent after it, the robot's own error text is kept, and the
robot's error recovery runs only if asked (``recover=True``).
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc.apps.scenario import Push, RunLog, describe, fallback_report
from wbc.exceptions import WbcError

if TYPE_CHECKING:
    from wbc.controller import Controller
    from wbc.robot import Robot
    from wbc.trajectory import Reference

logger = logging.getLogger(__name__)

#: The FCI's control period [s].
CYCLE = 0.001

#: Torque-rate limit the bridge keeps to [N·m/s]: the robot's 1000 less libfranka's ``kLimitEps`` margin.
BRIDGE_TORQUE_RATE = 999.0

#: Share of the velocity limit at which the bridge ends the motion itself.
VELOCITY_GUARD = 0.95

#: The robot's errors that are reflexes to a command (counted as ``reflexes``).
COMMUNICATION_ABORT = "communication_constraints_violation"
TORQUE_DISCONTINUITY = "controller_torque_discontinuity"

INSTALL_HINT = 'pylibfranka is not installed: pip install "wbc[franka]"'


class RobotError(WbcError):
    """The robot stopped the motion (a reflex) or the connection to it was lost.

    Attributes:
        text: The robot's (libfranka's) own error text.
        kind: ``"reflex"`` (the robot aborted the motion), ``"network"`` (the
            connection was lost) or ``"command"`` (a command was refused).
    """

    def __init__(self, text: str, kind: str) -> None:
        super().__init__(text)
        self.text = text
        self.kind = kind


def franka_module() -> Any:
    """Import and return ``pylibfranka``.

    Raises:
        WbcError: It is not installed (with the command that installs it).
    """
    try:
        import pylibfranka
    except ImportError:
        raise WbcError(INSTALL_HINT) from None
    return pylibfranka


def connect(host: str) -> Any:
    """Connect to the robot at ``host`` (FCI port 1337), without a real-time kernel (``RealtimeConfig.kIgnore``).

    Raises:
        RobotError: No robot answers at ``host`` (libfranka's text).
        WbcError: pylibfranka is not installed, or ``host`` is not a non-empty string.
    """
    if not isinstance(host, str) or not host.strip():
        msg = f"host must be a robot's address, got {host!r}"
        raise WbcError(msg)
    franka = franka_module()
    try:
        return franka.Robot(host, franka.RealtimeConfig.kIgnore)
    except _franka_errors(franka) as error:
        raise RobotError(f"cannot connect to {host}: {error}", "network") from None


def _franka_errors(franka: Any) -> tuple[type[BaseException], ...]:
    """libfranka's exceptions; RuntimeError too, which pylibfranka raises bare ("Net Exception") on a dead link."""
    named = (
        "FrankaException", "ControlException", "NetworkException", "CommandException",
        "RealtimeException", "InvalidOperationException",
    )
    return (*(getattr(franka, name) for name in named if hasattr(franka, name)), RuntimeError)


def _error_kind(franka: Any, error: BaseException) -> str:
    if isinstance(error, franka.NetworkException) or "net" in str(error).lower().split(" ")[:1]:
        return "network"
    if isinstance(error, franka.ControlException):
        return "reflex"
    return "command"


def error_names(errors: Any) -> list[str]:
    """The names of the errors set in a libfranka ``Errors`` value (``current_errors``, ``last_motion_errors``)."""
    return [name for name in dir(errors) if not name.startswith("_") and getattr(errors, name) is True]


def robot_status(state: Any) -> dict[str, Any]:
    """What a robot state says about the robot: mode, errors, joints, gravity, command success rate."""
    gravity = [float(a) for a in state.O_ddP_O]
    return {
        "robot_mode": state.robot_mode.name,
        "current_errors": error_names(state.current_errors),
        "last_motion_errors": error_names(state.last_motion_errors),
        "q": [float(a) for a in state.q],
        "dq": [float(a) for a in state.dq],
        "tau_J": [float(a) for a in state.tau_J],
        "gravity_m_s2": gravity,
        "gravity_reported": bool(np.linalg.norm(gravity) > 1.0),
        "control_command_success_rate": float(state.control_command_success_rate),
    }


def check(host: str, robot: Robot | None = None, connection: Any = None) -> dict[str, Any]:
    """Connect, read one state, report the robot's mode and errors; move nothing.

    Args:
        host: The robot's address.
        robot: The robot model, to report the flange position and whether
            the joints are inside the model's ranges; ``None`` for neither.
        connection: An open connection (from :func:`connect`), or ``None`` to open one.

    Raises:
        RobotError: The robot cannot be reached or read.
    """
    franka = franka_module()
    connection = connect(host) if connection is None else connection
    try:
        state = connection.read_once()
    except _franka_errors(franka) as error:
        raise RobotError(f"cannot read the state of {host}: {error}", _error_kind(franka, error)) from None
    status = {"host": host, **robot_status(state)}
    if robot is not None:
        q = np.array(status["q"])
        fid = robot.frame(robot.ee_frame)
        status["flange_m"] = robot.compute_state(q, np.zeros(robot.nv), (fid,)).frame(fid).position.tolist()
        status["joint_limit_violation_rad"] = robot.joint_limit_violation(q)
    return status


@dataclass
class HardwareRun:
    """One run on a robot: the simulation runs' log plus what only a robot reports.

    Attributes:
        log: Every cycle as a simulation run logs it (``x``, ``xd``: the
            flange by Pinocchio from the measured joints; ``tau``: the
            controller's torque with gravity; ``tau_applied``: what the bridge
            sent plus gravity; ``sensor_wrench``: the robot's estimated
            external wrench ``O_F_ext_hat_K``, base frame).
        period_s: Robot time since the previous cycle, ``(T,)`` [s]; 1 ms but for missed cycles.
        missed: Cycles the robot missed before each one, ``(T,)``.
        tau_sent: The torque sent, gravity excluded, ``(T, n_v)`` [N·m].
        tau_measured: The joint torque the robot measured (``tau_J``), ``(T, n_v)`` [N·m].
        success_rate: The robot's ``control_command_success_rate`` at each cycle, ``(T,)``.
        rate_clamped: Whether the bridge's torque-rate clamp changed the command, ``(T,)``.
        wall_s: Wall-clock time of the loop [s].
        error: The robot's error (its own text), or ``None``.
        error_kind: ``"reflex"``, ``"network"``, ``"command"``, ``"guard"`` (the
            bridge ended the motion) or ``"controller"`` (the controller raised), or ``None``.
        robot_errors: Names of the robot's errors after the run (``last_motion_errors``).
        recovered: Whether the robot's error recovery ran and succeeded.
    """

    log: RunLog
    period_s: np.ndarray
    missed: np.ndarray
    tau_sent: np.ndarray
    tau_measured: np.ndarray
    success_rate: np.ndarray
    rate_clamped: np.ndarray
    wall_s: float
    error: str | None = None
    error_kind: str | None = None
    robot_errors: list[str] = field(default_factory=list)
    recovered: bool = False

    def metrics(self) -> dict[str, Any]:
        """The loop's figures: rate, missed cycles, aborts and reflexes, the robot's errors."""
        n = len(self.log.t)
        names = set(self.robot_errors)
        text = self.error or ""
        aborts = int(COMMUNICATION_ABORT in names or COMMUNICATION_ABORT in text)
        discontinuity = int(TORQUE_DISCONTINUITY in names or TORQUE_DISCONTINUITY in text)
        streak = best = 0
        for m in self.missed:
            streak = streak + int(m) if m > 0 else 0
            best = max(best, streak)
        robot_time = float(np.sum(self.period_s[1:])) if n > 1 else 0.0
        sent_rate = np.abs(np.diff(self.tau_sent, axis=0)).max() / CYCLE if n > 1 else 0.0
        return {
            "loop_rate_hz": n / self.wall_s if self.wall_s > 0 else float("nan"),
            "robot_rate_hz": (n - 1) / robot_time if robot_time > 0 else float("nan"),
            "cycles": n,
            "wall_time_s": self.wall_s,
            "missed_cycles": int(np.sum(self.missed)),
            "max_consecutive_missed": int(best),
            "communication_aborts": aborts,
            "torque_discontinuity_reflexes": discontinuity,
            "reflexes": int(self.error_kind == "reflex"),
            "robot_error": self.error,
            "robot_error_kind": self.error_kind,
            "robot_errors": sorted(names),
            "recovered": self.recovered,
            "rate_clamped_cycles": int(np.sum(self.rate_clamped)),
            "max_sent_tau_step_nm": float(sent_rate * CYCLE),
            "min_success_rate": float(np.min(self.success_rate[1:])) if n > 1 else float("nan"),
        }

    def save(self, path: str) -> Any:
        """Write the log as the simulation runs do (:meth:`RunLog.save`), plus the robot's arrays.

        ``.npz``: the RunLog arrays and ``period_s``, ``missed``, ``tau_sent``,
        ``tau_measured``, ``success_rate``, ``rate_clamped``; the metadata under
        ``meta`` holds the loop's metrics under ``hardware``. ``.csv``: the
        RunLog columns then ``period_s, missed, tau_sent0.., tau_measured0..,
        success_rate, rate_clamped``.
        """
        from pathlib import Path

        from wbc._io import save_npz

        path = Path(path)
        self.log.meta["hardware"] = self.metrics()
        extra = {
            "period_s": self.period_s, "missed": self.missed, "tau_sent": self.tau_sent,
            "tau_measured": self.tau_measured, "success_rate": self.success_rate,
            "rate_clamped": self.rate_clamped.astype(float),
        }
        if path.suffix == ".csv":
            columns = self.log.columns()
            for name, array in extra.items():
                if array.ndim == 2:
                    columns.update({f"{name}{j}": array[:, j] for j in range(array.shape[1])})
                else:
                    columns[name] = array
            path.parent.mkdir(parents=True, exist_ok=True)
            np.savetxt(path, np.column_stack(list(columns.values())), delimiter=",", fmt="%.10g",
                       header=",".join(columns), comments="")
            return path
        if path.suffix != ".npz":
            msg = f"log path must end in .npz or .csv, got {str(path)!r}"
            raise WbcError(msg)
        arrays = {k: getattr(self.log, k) for k in (
            "t", "q", "qd", "tau", "tau_applied", "x", "xd", "x_des", "xd_des", "task_force",
            "push_force", "sensor_wrench", "compute_us", "tau_limit", "q_lower", "q_upper")}
        meta = {"controller": self.log.controller, **self.log.meta, "metrics": self.log.metrics()}
        return save_npz(path, {**arrays, **extra}, meta)


class _Rows:
    """Preallocated per-cycle arrays, grown by doubling (a robot run may end early or late)."""

    def __init__(self, nv: int, capacity: int) -> None:
        self.n = 0
        shapes = {
            "t": (), "q": (nv,), "qd": (nv,), "tau": (nv,), "sent": (nv,), "g": (nv,), "measured": (nv,),
            "task_force": (3,), "wrench": (6,), "compute_us": (), "period": (), "missed": (),
            "success": (), "clamped": (),
        }
        self.arrays = {k: np.zeros((capacity, *s)) for k, s in shapes.items()}

    def next(self) -> int:
        if self.n == len(self.arrays["t"]):
            self.arrays = {k: np.concatenate([a, np.zeros_like(a)]) for k, a in self.arrays.items()}
        self.n += 1
        return self.n - 1

    def get(self, key: str) -> np.ndarray:
        return self.arrays[key][: self.n].copy()


#: Controller steps run before the motion starts: compilation and first-call costs stay out of the 1 ms loop.
WARM_UP_STEPS = 20


def warm_up(controller: Controller, state: Any) -> None:
    """Run the controller :data:`WARM_UP_STEPS` times on a state (its kernels compile, its solver allocates); send nothing."""
    q, v = np.array(state.q), np.array(state.dq)
    controller.reset()
    controller.start(q, v)
    for k in range(WARM_UP_STEPS):
        controller(q, v, k * CYCLE)


def run(
    robot: Robot,
    controller: Controller,
    reference: Reference,
    duration: float,
    connection: Any,
    recover: bool = False,
    torque_rate: float = BRIDGE_TORQUE_RATE,
) -> HardwareRun:
    """Run ``controller`` on the robot for ``duration`` seconds of robot time and log every cycle.

    Args:
        robot: The robot's model (:func:`wbc.robots.fr3`): its limits, its
            gravity (the torque sent excludes it), its flange for the log.
        controller: Any ``wbc`` controller built for ``robot``; reset first.
        reference: The flange reference the controller follows (logged).
        duration: Robot time to run [s], > 0.
        connection: An open connection (:func:`connect`).
        recover: Run the robot's automatic error recovery after an error.
        torque_rate: The bridge's torque-rate clamp on the sent torque [N·m/s].

    Returns:
        The run. On a robot error the run ends early; the error is in
        :attr:`HardwareRun.error`, and :attr:`HardwareRun.robot_errors` names it.
    """
    if not (isinstance(duration, (int, float)) and np.isfinite(duration) and duration > 0):
        msg = f"duration must be a positive number of seconds, got {duration!r}"
        raise WbcError(msg)
    franka = franka_module()
    errors = _franka_errors(franka)
    nv = robot.nv
    lim = robot.limits
    step_max = torque_rate * CYCLE
    model, data = robot.pin_model, robot.create_data()
    rows = _Rows(nv, int(duration / CYCLE) + 64)
    error: str | None = None
    kind: str | None = None
    clock = time.perf_counter_ns
    active = None
    wall_start = time.perf_counter()
    try:
        warm_up(controller, connection.read_once())
        active = connection.start_torque_control()
        state, period = active.readOnce()
    except errors as exc:
        error, kind = str(exc), _error_kind(franka, exc)
    if error is None:
        t0 = state.time.to_sec()
        q0, v0 = np.array(state.q), np.array(state.dq)
        controller.reset()
        controller.start(q0, v0)
        first = True
        while True:
            q, v = np.array(state.q), np.array(state.dq)
            t = state.time.to_sec() - t0
            k = rows.next()
            r = rows.arrays
            start = clock()
            try:
                tau = controller(q, v, t)
            except Exception as exc:  # the controller failed: end the motion, report it
                error, kind = f"controller failed at t = {t:.3f} s: {exc}", "controller"
                tau = None
            elapsed = clock() - start
            g = pin.computeGeneralizedGravity(model, data, q)
            # The rate is limited against the command the robot last recorded (tau_J_d, as
            # franka_hardware's limitRate does), not the bridge's own: a command the robot
            # lost must not let the next one jump twice as far.
            recorded = np.array(state.tau_J_d)
            if tau is None:
                sent = recorded
            else:
                wanted = np.minimum(np.maximum(tau, -lim.tau_max), lim.tau_max) - g
                sent = recorded + np.clip(wanted - recorded, -step_max, step_max)
                r["clamped"][k] = float(np.any(np.abs(sent - wanted) > 1e-12))
            over_speed = np.abs(v) > VELOCITY_GUARD * lim.v_max
            out_of_range = (q < lim.q_lower) | (q > lim.q_upper)
            if error is None and (over_speed.any() or out_of_range.any()):
                joint = int(np.argmax(over_speed | out_of_range))
                error = (
                    f"joint {joint + 1} at q = {q[joint]:.3f} rad, dq = {v[joint]:.3f} rad/s: past its range "
                    f"or {VELOCITY_GUARD:.0%} of its velocity limit; the bridge ended the motion"
                )
                kind = "guard"
            finished = error is not None or t >= duration - CYCLE / 2
            r["t"][k], r["q"][k], r["qd"][k] = t, q, v
            r["tau"][k] = np.nan if tau is None else tau
            r["sent"][k], r["g"][k], r["measured"][k] = sent, g, state.tau_J
            r["task_force"][k] = controller.task_force
            r["wrench"][k] = state.O_F_ext_hat_K
            r["compute_us"][k] = elapsed * 1e-3
            r["period"][k] = period.to_sec()
            r["missed"][k] = 0 if first else max(0, round(period.to_sec() / CYCLE) - 1)
            r["success"][k] = state.control_command_success_rate
            first = False
            command = franka.Torques(sent.tolist())
            command.motion_finished = finished
            try:
                active.writeOnce(command)
                if finished:
                    break
                state, period = active.readOnce()
            except errors as exc:
                error, kind = str(exc), _error_kind(franka, exc)
                break
    wall = time.perf_counter() - wall_start
    robot_errors: list[str] = []
    recovered = False
    if kind in ("reflex", "network", "command"):
        logger.warning("robot error: %s", error)
        try:
            after = connection.read_once()
            robot_errors = error_names(after.last_motion_errors) or error_names(after.current_errors)
        except errors as exc:
            logger.warning("cannot read the robot's state after the error: %s", exc)
        if recover:
            try:
                connection.automatic_error_recovery()
                recovered = True
            except errors as exc:
                logger.warning("the robot's error recovery failed: %s", exc)
    return _result(robot, controller, reference, duration, rows, wall, error, kind, robot_errors, recovered)


def _result(
    robot: Robot, controller: Controller, reference: Reference, duration: float, rows: _Rows, wall: float,
    error: str | None, kind: str | None, robot_errors: list[str], recovered: bool,
) -> HardwareRun:
    """Assemble the run: the flange by Pinocchio and the reference at every logged cycle."""
    t, q, v = rows.get("t"), rows.get("q"), rows.get("qd")
    n = len(t)
    model, data = robot.pin_model, robot.create_data()
    fid = robot.frame(robot.ee_frame)
    x, xd, x_des, xd_des = (np.zeros((n, 3)) for _ in range(4))
    for k in range(n):
        pin.forwardKinematics(model, data, q[k], v[k])
        x[k] = pin.updateFramePlacement(model, data, fid).translation
        xd[k] = pin.getFrameVelocity(model, data, fid, pin.LOCAL_WORLD_ALIGNED).linear
        x_des[k], xd_des[k], _ = reference(float(t[k]))
    sent, g = rows.get("sent"), rows.get("g")
    lim = robot.limits
    log = RunLog(
        controller=controller.name, t=t, q=q, qd=v, tau=rows.get("tau"), tau_applied=sent + g, x=x, xd=xd,
        x_des=x_des, xd_des=xd_des, task_force=rows.get("task_force"), push_force=np.zeros((n, 3)),
        sensor_wrench=rows.get("wrench"), compute_us=rows.get("compute_us"), tau_limit=lim.tau_max.copy(),
        q_lower=lim.q_lower.copy(), q_upper=lim.q_upper.copy(),
        push=Push(force=(0.0, 0.0, 0.0), start=duration, duration=0.0),
        qp_failures=controller.qp_failures, meta={**describe(controller), "dt": CYCLE, "robot": robot.name},
        **fallback_report(controller),
    )
    return HardwareRun(
        log=log, period_s=rows.get("period"), missed=rows.get("missed").astype(int), tau_sent=sent,
        tau_measured=rows.get("measured"), success_rate=rows.get("success"),
        rate_clamped=rows.get("clamped").astype(bool), wall_s=wall, error=error, error_kind=kind,
        robot_errors=robot_errors, recovered=recovered,
    )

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

import contextlib
import gc
import logging
import os
import signal
import threading
import time
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc.apps.hardware.log import (
    COMMUNICATION_ABORT,
    CYCLE,
    TORQUE_DISCONTINUITY,
    CycleRows,
    HardwareRun,
    assemble,
)
from wbc.apps.warm import take_every_path
from wbc.exceptions import WbcError

if TYPE_CHECKING:
    from collections.abc import Iterator

    from wbc.controller import Controller
    from wbc.robot import Robot
    from wbc.trajectory import Reference

__all__ = [
    "BRIDGE_TORQUE_RATE", "COMMUNICATION_ABORT", "CYCLE", "TORQUE_DISCONTINUITY", "VELOCITY_GUARD", "HardwareRun",
    "RobotError", "check", "connect", "error_names", "franka_module", "realtime_priority", "robot_status", "run",
    "warm_up",
]

logger = logging.getLogger(__name__)

#: Torque-rate limit the bridge keeps to [N·m/s]: half the robot's 1000 less libfranka's ``kLimitEps``
#: margin. A ramp held at the full 999 N·m/s aborts on the first command the robot books one cycle
#: late (it then differences two steps over one cycle: 1998 N·m/s, seen against franka-sim on a
#: loaded 2-core machine at the start of a motion); at half the rate a doubled step stays within it.
BRIDGE_TORQUE_RATE = 499.5

#: Share of the velocity limit at which the bridge ends the motion itself.
VELOCITY_GUARD = 0.95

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

    libfranka raises the calling thread to the highest ``SCHED_FIFO`` priority
    as it connects, when the process may, and leaves it there. The bridge
    gives the thread its scheduling back at once and takes real-time priority
    only for the motion (:func:`run`). Otherwise everything the caller does
    afterwards would run real-time: a CPU-bound computation, and every process
    it starts (they inherit the policy). One such process running flat out, a
    simulator for instance, trips the kernel's real-time throttling, which then
    stops every real-time thread for up to 50 ms, the 1 kHz loop with it.

    Raises:
        RobotError: No robot answers at ``host`` (libfranka's text).
        WbcError: pylibfranka is not installed, or ``host`` is not a non-empty string.
    """
    if not isinstance(host, str) or not host.strip():
        msg = f"host must be a robot's address, got {host!r}"
        raise WbcError(msg)
    franka = franka_module()
    try:
        with _scheduling_kept():
            return franka.Robot(host, franka.RealtimeConfig.kIgnore)
    except _franka_errors(franka) as error:
        msg = f"cannot connect to {host}: {error}"
        raise RobotError(msg, "network") from None


@contextlib.contextmanager
def _scheduling_kept() -> Iterator[None]:
    """Give the calling thread back the scheduling policy and priority it had on entry."""
    if not hasattr(os, "sched_getscheduler"):  # not Linux: nothing to keep
        yield
        return
    policy, param = os.sched_getscheduler(0), os.sched_getparam(0)
    try:
        yield
    finally:
        with contextlib.suppress(OSError):
            os.sched_setscheduler(0, policy, param)


@contextlib.contextmanager
def realtime_priority() -> Iterator[int]:
    """Run the block at the highest ``SCHED_FIFO`` priority the process may take, as libfranka's control loop does.

    Yields the priority taken: 1-99, or 0 where the process may not (no
    privilege, no ``RLIMIT_RTPRIO``, not Linux); the block then runs at the
    thread's own. The thread's scheduling is given back afterwards.
    """
    with _scheduling_kept():
        priority = 0
        if hasattr(os, "sched_setscheduler"):
            highest = os.sched_get_priority_max(os.SCHED_FIFO)
            try:
                os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(highest))
                priority = highest
            except OSError:
                logger.warning("no real-time priority for the 1 kHz loop (SCHED_FIFO refused): it runs at the thread's own")
        yield priority


def _franka_errors(franka: Any) -> tuple[type[BaseException], ...]:
    """The exceptions of libfranka, and RuntimeError, which pylibfranka raises bare ("Net Exception") on a dead link."""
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
        msg = f"cannot read the state of {host}: {error}"
        raise RobotError(msg, _error_kind(franka, error)) from None
    status = {"host": host, **robot_status(state)}
    if robot is not None:
        q = np.array(status["q"])
        fid = robot.frame(robot.ee_frame)
        status["flange_m"] = robot.compute_state(q, np.zeros(robot.nv), (fid,)).frame(fid).position.tolist()
        status["joint_limit_violation_rad"] = robot.joint_limit_violation(q)
    return status


#: Controller steps run before the motion starts: compilation and first-call costs stay out of the 1 ms loop.
WARM_UP_STEPS = 20


def warm_up(controller: Controller, state: Any) -> None:
    """Run the controller :data:`WARM_UP_STEPS` times on a state (its kernels compile, its solver allocates); send nothing.

    A QP controller also takes each of its solver's paths a few times (the
    equality-first QP, then level by level: :func:`wbc.apps.warm.take_every_path`),
    so the kernels of a step a limit binds are loaded here, not on the first
    such step of the 1 kHz loop (the start-up, where the torque-rate band
    binds). It is reset afterwards.
    """
    take_every_path(controller, np.array(state.q), np.array(state.dq), WARM_UP_STEPS, CYCLE)


@contextlib.contextmanager
def _interruptible() -> Any:
    """While inside, Ctrl+C (SIGINT) sets ``flag["set"]`` instead of raising: the loop ends the motion itself."""
    flag = {"set": False}
    if threading.current_thread() is not threading.main_thread():
        yield flag
        return

    def handler(*_: object) -> None:
        flag["set"] = True

    previous = signal.signal(signal.SIGINT, handler)
    try:
        yield flag
    finally:
        signal.signal(signal.SIGINT, previous)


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

    The loop (from the start of torque control to its end) runs at the
    highest real-time priority the process may take (:func:`realtime_priority`,
    reported in the run's metrics); the warm-up and the log's assembly do not.

    Returns:
        The run. On a robot error the run ends early; the error is in
        :attr:`HardwareRun.error`, and :attr:`HardwareRun.robot_errors` names it.
    """
    if not (isinstance(duration, (int, float)) and np.isfinite(duration) and duration > 0):
        msg = f"duration must be a positive number of seconds, got {duration!r}"
        raise WbcError(msg)
    franka = franka_module()
    errors = _franka_errors(franka)
    rows = CycleRows(robot.nv, int(duration / CYCLE) + 64)
    error: str | None = None
    kind: str | None = None
    active: Any = None
    # Python's cyclic garbage collector stops the interpreter while it walks every tracked object:
    # in a process holding many (a long session, a test suite) one collection takes milliseconds,
    # and the robot aborts after 20 missed cycles. Collect once before the motion, and keep the
    # collector off until it ends (the loop's arrays are freed by reference counting).
    # The motion runs at real-time priority (and only the motion: see connect).
    collecting = gc.isenabled()
    priority = 0
    try:
        try:
            warm_up(controller, connection.read_once())
            gc.collect()
            gc.disable()
        except errors as exc:
            error, kind = str(exc), _error_kind(franka, exc)
        with realtime_priority() as priority, _interruptible() as interrupted:
            if error is None:
                try:
                    active = connection.start_torque_control()
                    state, period = active.readOnce()
                except errors as exc:
                    error, kind = str(exc), _error_kind(franka, exc)
            wall_start = time.perf_counter()  # the loop's: warm-up and start-up are not cycles
            if error is None:
                error, kind = _loop(
                    robot, controller, duration, franka, active, state, period, rows, torque_rate, interrupted
                )
            wall = time.perf_counter() - wall_start
    finally:
        if collecting:
            gc.enable()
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
    result = assemble(robot, controller, reference, duration, rows, wall, error, kind, robot_errors, recovered)
    result.realtime_priority = priority
    return result


def _loop(
    robot: Robot, controller: Controller, duration: float, franka: Any, active: Any, state: Any, period: Any,
    rows: CycleRows, torque_rate: float, interrupted: dict[str, bool],
) -> tuple[str | None, str | None]:
    """The 1 ms loop of :func:`run`, from the first state of the motion; return ``(error, kind)``."""
    errors = _franka_errors(franka)
    lim = robot.limits
    step_max = torque_rate * CYCLE
    model, data = robot.pin_model, robot.create_data()
    clock = time.perf_counter_ns
    error: str | None = None
    kind: str | None = None
    t0 = state.time.to_sec()
    q0, v0 = np.array(state.q), np.array(state.dq)
    controller.reset()
    controller.start(q0, v0)
    first = True
    last_sent: np.ndarray | None = None
    while True:
        q, v = np.array(state.q), np.array(state.dq)
        t = state.time.to_sec() - t0
        k = rows.next()
        r = rows.arrays
        start = clock()
        try:
            tau = controller(q, v, t)
        except Exception as exc:  # noqa: BLE001 - whatever the controller raises, the motion must end cleanly
            error, kind = f"controller failed at t = {t:.3f} s: {exc}", "controller"
            tau = None
        elapsed = clock() - start
        g = pin.computeGeneralizedGravity(model, data, q)
        # The rate is limited against the command the robot last recorded (tau_J_d, as
        # franka_hardware's limitRate does): a command the robot lost must not let the next
        # one jump twice as far. And against the bridge's own last command too: a state the
        # robot published before it recorded that command (a starved machine; the simulator
        # shows it at the motion's start) carries the one before, and a step from that alone
        # can be two steps from what the robot holds (1998 N·m/s, seen).
        recorded = np.array(state.tau_J_d)
        own = recorded if last_sent is None else last_sent
        lower = np.maximum(recorded, own) - step_max
        upper = np.minimum(recorded, own) + step_max
        apart = lower > upper  # the two references over two steps apart: keep the bridge's own stream
        lower = np.where(apart, own - step_max, lower)
        upper = np.where(apart, own + step_max, upper)
        if tau is None:
            sent = np.clip(recorded, lower, upper)
        else:
            wanted = np.minimum(np.maximum(tau, -lim.tau_max), lim.tau_max) - g
            sent = np.clip(wanted, lower, upper)
            r["clamped"][k] = float(np.any(np.abs(sent - wanted) > 1e-12))
        last_sent = sent
        over_speed = np.abs(v) > VELOCITY_GUARD * lim.v_max
        out_of_range = (q < lim.q_lower) | (q > lim.q_upper)
        if error is None and (over_speed.any() or out_of_range.any()):
            joint = int(np.argmax(over_speed | out_of_range))
            error = (
                f"joint {joint + 1} at q = {q[joint]:.3f} rad, dq = {v[joint]:.3f} rad/s: past its range "
                f"or {VELOCITY_GUARD:.0%} of its velocity limit; the bridge ended the motion"
            )
            kind = "guard"
        if error is None and interrupted["set"]:
            error, kind = f"interrupted (Ctrl+C) at t = {t:.3f} s; the bridge ended the motion", "interrupted"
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
    return error, kind

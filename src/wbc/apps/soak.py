r"""The soak: the lab's circle for minutes, under random pushes and random target jumps.

A soak runs one controller through a long random schedule and measures what
the robot was handed: NaN torques, torques over their limits, torque rates,
joints past their ranges, the fallback levels that acted, and how well the
tracking came back after each push.

**The schedule** (:func:`random_schedule`, reproducible from its seed).
After a settling time of :data:`SETTLE_S` (the start-up transient), it
repeats, until the next push would not fit in the run:

1. a quiet gap drawn in :data:`GAP_RANGE_S` (this makes the push start
   random; the last :data:`BASELINE_WINDOW_S` of it give the error level
   "just before the push");
2. a push: direction uniform on the sphere, magnitude uniform in
   :data:`FORCE_RANGE_N`, length uniform in :data:`PUSH_DURATION_RANGE_S`,
   on the robot's ``push_body`` (the Panda's hand) at its centre of mass,
   as in :func:`wbc.apps.scenario.run`;
3. the recovery window: :data:`RECOVERY_WINDOW_S` plus :data:`HOLD_S`
   after the push's end, in which nothing else happens;
4. with probability :data:`JUMP_PROBABILITY`, a target jump at a time drawn
   in the first :data:`JUMP_DELAY_MAX_S` after the recovery window, followed
   by :data:`JUMP_SETTLE_S` in which nothing else happens. A jump moves the
   circle's centre, at once, to a new offset drawn uniformly in a ball of
   radius :data:`JUMP_RADIUS_M` around the nominal centre: offsets do not
   accumulate, so the target always stays within ``JUMP_RADIUS_M`` of the
   lab's circle (reachable), and one jump moves it by at most twice that.

So no jump falls in a push's baseline or recovery window, and pushes never
overlap. :func:`push_recovery` still checks it (a schedule built by hand may
do otherwise): a push whose window holds a jump is excluded from the
recovery fraction and reported as excluded.

**Recovery** (:func:`push_recovery`). With :math:`e(t) = |x - x_d|` the
tracking error at the flange [m] and :math:`\bar e` its mean over the
:data:`BASELINE_WINDOW_S` before the push, the recovery time is the first
instant :math:`t \ge t_{end}` from which :math:`e \le \bar e +` 5 mm
(:data:`RECOVERY_TOLERANCE_M`) holds for :data:`HOLD_S` (so an error that
only crosses the band on its way past does not count), minus the push's end.
A push is recovered within 2 s if that time is at most
:data:`RECOVERY_WINDOW_S`. ``recovered_within_2s`` is the fraction of the
pushes under :data:`RECOVERY_FORCE_BELOW_N` (and not excluded) that were.
"""

from __future__ import annotations

import bisect
import math
from typing import TYPE_CHECKING

import numpy as np

from wbc import stacks
from wbc._validation import scalar
from wbc.apps.runner import Hook, Runner
from wbc.apps.scenario import RunAborted
from wbc.apps.soak_log import PushRecord, SoakLog, push_load, push_recovery  # noqa: F401 - re-exported
from wbc.apps.soak_schedule import (  # noqa: F401 - re-exported: the schedule is part of wbc.apps.soak
    BASELINE_WINDOW_S,
    FALLBACK_LEVELS,
    FORCE_RANGE_N,
    GAP_RANGE_S,
    HOLD_S,
    JUMP_DELAY_MAX_S,
    JUMP_PROBABILITY,
    JUMP_RADIUS_M,
    JUMP_SETTLE_S,
    PUSH_DURATION_RANGE_S,
    RECOVERY_FORCE_BELOW_N,
    RECOVERY_TOLERANCE_M,
    RECOVERY_WINDOW_S,
    SETTLE_S,
    JumpingReference,
    SoakSchedule,
    TargetJump,
    random_schedule,
)
from wbc.exceptions import TaskDefinitionError

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.qp_controller import QPController
    from wbc.robot import Robot
    from wbc.trajectory import Reference


def torque_rate_limit(controller: QPController) -> float | None:
    """The tightest torque-rate limit of the controller [N·m/s], or ``None``."""
    rate = controller.torque_rate
    return None if rate is None else float(np.min(rate))


class _SoakRecorder(Hook):
    """The soak's part of the loop: the schedule's pushes, the last finite torque held, the log."""

    def __init__(self, robot: Robot, schedule: SoakSchedule, reference: Reference, steps: int) -> None:
        nv, n = robot.nv, steps
        self.robot, self.reference = robot, reference
        self.t, self.q, self.tau = np.zeros(n), np.zeros((n, nv)), np.zeros((n, nv))
        self.err, self.compute_us, self.load = np.zeros(n), np.zeros(n), np.zeros(n)
        self.levels = np.empty(n, dtype=object)
        self.pushes = list(schedule.pushes)
        self.starts = [p.start for p in self.pushes]
        self.current = -1  # index of the push set on the plant
        self.safe = np.zeros(nv)

    def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Arm the push of the schedule in force at ``t``, if any, and measure its load."""
        i = bisect.bisect_right(self.starts, t) - 1
        if i >= 0 and self.pushes[i].active(t):
            push = self.pushes[i]
            if i != self.current:
                runner.sim.set_push(push.force, push.body or self.robot.push_body, push.offset)
                self.current = i
            runner.push_active = True
            self.load[k] = push_load(runner.sim.push_joint_torque(), self.robot.limits.tau_max)

    def command(self, runner: Runner, k: int, t: float, tau: np.ndarray) -> np.ndarray:
        """Send the torque if finite, else the last finite one."""
        tau = np.asarray(tau, dtype=float)
        if np.all(np.isfinite(tau)):
            self.safe = tau
        return self.safe

    def after(
        self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray, compute_us: float
    ) -> None:
        """Log step ``k``: the commanded torque, the rung, the tracking error after the step."""
        self.compute_us[k] = compute_us
        self.levels[k] = runner.result.rung.value  # type: ignore[union-attr] - the step's result is set
        self.tau[k] = tau
        self.t[k] = t
        self.q[k] = q
        self.err[k] = math.dist(runner.sim.ee_position(), self.reference(t)[0])


def run_soak(
    robot: Robot,
    controller: QPController,
    schedule: SoakSchedule,
    reference: Reference,
    q0: np.ndarray | None = None,
    hooks: Sequence[Hook] = (),
) -> SoakLog:
    """Run a controller through a soak schedule in MuJoCo.

    Each step as in :func:`wbc.apps.scenario.run`: MuJoCo computes the state, the
    controller returns torques from ``(q, v, t)`` (timed), the push in force
    (if any) acts on the robot's ``push_body``, MuJoCo integrates one period.
    A step whose torque is not finite is counted and the plant gets the
    previous step's torque instead.

    Args:
        robot: The robot.
        controller: The QP controller; it must track ``reference`` (build it
            with ``schedule.reference(...)``). It is reset first, then started
            from the initial state (the torque-rate band starts at the torque
            that holds the arm).
        schedule: The events.
        reference: The reference the tracking error is measured against.
        q0: Start configuration [rad]; default the robot's home.
        hooks: More parts of the loop, called first (a
            :class:`wbc.apps.runner.StopRequest` ends the soak early: the log
            holds the steps taken and ``meta["stopped_at_s"]`` says when).

    Returns:
        The log.

    Raises:
        RunAborted: The controller raised mid-run (a reference or a callback
            that failed): the run stopped there, the exception's ``log`` keeps
            every step before it and says when (``meta["error"]``). A
            reference that returns NaN does not stop the soak: the QP refuses
            it, the fallback chain gives the torque (and a torque that is not
            finite is counted and replaced by the last finite one).
    """
    runner = Runner(robot, controller, q0=q0, catch_errors=True)
    dt = runner.dt
    n = runner.steps_for(schedule.duration)
    recorder = _SoakRecorder(robot, schedule, reference, n)
    runner.hooks = [*hooks, recorder]
    runner.run(n)
    k = runner.k
    t_log, q_log, tau_log, err = recorder.t[:k], recorder.q[:k], recorder.tau[:k], recorder.err[:k]
    compute_us, load, levels = recorder.compute_us[:k], recorder.load[:k], recorder.levels[:k]
    meta = controller.describe()
    if runner.stopped:
        meta["stopped_at_s"] = k * dt
    fallbacks = {key: int(runner.fallbacks[key]) for key in FALLBACK_LEVELS}
    lim = robot.limits
    log = SoakLog(
        controller=controller.name, schedule=schedule, t=t_log, q=q_log, tau=tau_log, error=err,
        level=levels.astype(str), compute_us=compute_us, tau_limit=lim.tau_max.copy(),
        q_lower=lim.q_lower.copy(), q_upper=lim.q_upper.copy(), dt=dt, fallbacks=fallbacks,
        tau_rate_limit=torque_rate_limit(controller), meta=meta, load=load,
    )
    if runner.error is not None:
        t_error, cause = runner.error
        log.meta["error"] = f"at t = {t_error:.6g} s: {type(cause).__name__}: {cause}"
        raise RunAborted(t_error, cause, log) from cause
    return log


#: Controllers :func:`soak` builds, by registry name (:data:`wbc.stacks.REGISTRY`).
SOAK_CONTROLLERS = stacks.names("soak")


def soak(
    robot: Robot,
    controller: str = "impedance",
    duration: float = 120.0,
    seed: int = 0,
    kp: float = 1500.0,
    solver: str | None = None,
    start: str = "ik",
    posture_stiffness: float | None = None,
    hooks: Sequence[Hook] = (),
) -> SoakLog:
    """Draw a schedule, build a stack on the lab's circle with its jumps, and run the soak.

    Args:
        robot: The robot.
        controller: ``"impedance"`` or ``"osc"`` (:mod:`wbc.stacks`).
        duration: Simulated time [s], > 0.
        seed: Seed of the schedule, >= 0.
        kp: Task stiffness [N/m], > 0.
        solver: QP solver; default the stacks' (native proxsuite).
        start: ``"ik"`` to start on the circle (inverse kinematics) or
            ``"home"`` for the robot's home (0.21 m from the circle's start).
        posture_stiffness: The stack's null-space posture stiffness
            [N·m/rad], >= 0; ``None`` for the stacks' default
            (:data:`wbc.stacks.POSTURE_STIFFNESS`). 0 makes the impedance stack
            the lab's law exactly.
        hooks: More parts of the loop (:func:`run_soak`).

    Raises:
        TaskDefinitionError: An unknown controller or start, or a bad number.
    """
    if controller not in SOAK_CONTROLLERS:
        msg = f"controller must be one of {', '.join(SOAK_CONTROLLERS)}, got {controller!r}"
        raise TaskDefinitionError(msg)
    if start not in ("ik", "home"):
        msg = f"start must be 'ik' or 'home', got {start!r}"
        raise TaskDefinitionError(msg)
    kp = scalar("kp", kp, minimum=0.0, strict_minimum=True)
    schedule = random_schedule(duration, seed)
    reference = schedule.reference(robot.circle)
    if posture_stiffness is not None:
        posture_stiffness = scalar("posture_stiffness", posture_stiffness, minimum=0.0)
    ctrl = stacks.controller(
        controller, robot, reference, stiffness=kp, solver=solver, posture_stiffness=posture_stiffness
    )
    q0 = None
    if start == "ik":
        from wbc.ik import solve_position_ik

        q0 = solve_position_ik(robot, reference(0.0)[0])
    return run_soak(robot, ctrl, schedule, reference, q0, hooks)

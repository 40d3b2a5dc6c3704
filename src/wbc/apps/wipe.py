r"""The wipe scenario: press a tool on a table and trace the lab's circle with a set normal force.

A run, in the scene of :func:`wbc.apps.wipe_scene` (all heights relative to
the table top the controller *believes* in, ``table_height +
surface_error``):

1. **settle** (0.1 s) at the start: the tool tip ``start_height`` above the
   circle's start point (centre + (r, 0, 0)), pointing down, at rest (the
   joint configuration comes from inverse kinematics);
2. **approach**: a minimum-jerk descent to ``guard_height`` above the
   surface in ``approach_time``;
3. **guarded**: descent at ``guard_speed`` until the measured normal force
   reaches ``contact_threshold``: that instant is the contact, :math:`t_c`;
4. **ramp**: the normal force target rises from the measured force to
   ``force`` along a minimum-jerk profile in ``ramp_time``; the force has
   reached its target at :math:`t_f = t_c +` ``ramp_time``;
5. **dwell** (``dwell_time``), then **run-in** (``run_in_time``: the speed
   along the circle rises smoothly to :math:`2\pi r f`), **laps** (``laps``
   full laps of the lab's circle, radius 0.10 m at 0.25 Hz, at constant
   speed), **run-out** (the speed falls back to zero);
6. **unload** (``unload_time``: the force target falls to the contact
   threshold), **lift** (the tool rises ``lift_height`` in ``lift_time``); the
   run ends when the lift does.

Controllers (both QPs with the default limits and a posture task one level
below, same motion gains):

* ``hybrid``: :class:`wbc.tasks.HybridForceTask` on the table's normal. It is
  motion-controlled along the normal until the contact, force-controlled
  from the contact to the end of the unload, then motion-controlled again
  for the lift.
* ``impedance``: impedance pressing, the common workaround: a 6-D
  :class:`wbc.tasks.OSCTask` (operational-space impedance: spring-damper of
  stiffness :math:`K` rendered with the arm's inertia, feed-forward, SO(3)
  orientation) whose target is pushed below the surface by
  :math:`F / K_z`, so that the spring presses with :math:`F` if the table is
  where the controller believes it. The ramp moves the target from the
  contact to that depth; the force sensor is only used to detect the contact
  (so both runs share the same timeline).

The measured wrench is the flange sensor reading of the previous step (the
sensor is read after MuJoCo's step, the controller runs before the next
one), turned by :meth:`wbc.apps.wipe_scene.WipeScene.contact_wrench` into the wrench
the tool exerts on the table, with the payload's acceleration from the
finite difference of the joint velocities. Figures of merit
(:meth:`WipeLog.metrics`) use what MuJoCo reports: the normal force is the
sum of the pad-table contact forces (``mj_contactForce``).
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc.exceptions import NoSolutionFound, WbcError
from wbc import stacks
from wbc.apps.wipe_scene import PAD_GEOM, WipeScene, wipe_scene
from wbc.apps.runner import Hook, Runner
from wbc.apps.scenario import RunAborted, Scenario
from wbc.apps.wipe_scenario import (  # noqa: F401 - re-exported: the scenario is part of wbc.apps.wipe
    CONTROLLERS,
    MAX_FORCE,
    PHASES,
    SETTLE_S,
    STACK_OF,
    WipeLog,
    WipeScenario,
)
from wbc.tasks import HybridForceTask

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

_ALL_MOTION = (False,) * 6
#: How far below the believed surface the guarded descent may go [m].
_GUARD_DEPTH = 0.03


def _smooth(u: float) -> tuple[float, float, float]:
    """Minimum-jerk step s(u) on [0, 1] and its first two derivatives."""
    u = min(max(u, 0.0), 1.0)
    return (
        u**3 * (10.0 - 15.0 * u + 6.0 * u * u),
        30.0 * u * u * (1.0 - u) ** 2,
        60.0 * u * (1.0 - u) * (1.0 - 2.0 * u),
    )


def _smooth_integral(u: float) -> float:
    """Integral of the minimum-jerk step from 0 to u (0.5 at u = 1)."""
    u = min(max(u, 0.0), 1.0)
    return u**4 * (2.5 - 3.0 * u + u * u)


class _Target:
    """The task's reference for the current step, set once per step by the runner."""

    def __init__(self) -> None:
        self.value = (np.zeros(3), np.zeros(3), np.zeros(3))

    def set(self, xy: np.ndarray, vxy: np.ndarray, axy: np.ndarray, z: tuple[float, float, float]) -> None:
        self.value = (
            np.array([xy[0], xy[1], z[0]]), np.array([vxy[0], vxy[1], z[1]]), np.array([axy[0], axy[1], z[2]])
        )

    def __call__(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.value


class _Plan:
    """The scenario's timeline: references and force target at each step, contact-triggered."""

    def __init__(self, sc: WipeScenario, centre: np.ndarray, surface: float, t_settle: float) -> None:
        self.sc = sc
        self.centre = centre
        self.surface = surface  # believed table height [m]
        self.start_xy = centre[:2] + np.array([sc.radius, 0.0])
        self.z0 = surface + sc.start_height
        self.t_approach = t_settle
        self.t_guarded = t_settle + sc.approach_time
        self.events = {"settle": 0.0, "approach": self.t_approach, "guarded": self.t_guarded}
        self.t_contact: float | None = None
        self.f0 = 0.0
        self.z_contact = 0.0
        self.z_lift = 0.0

    def contact(self, t: float, force: float, z_ref: float) -> None:
        sc = self.sc
        self.t_contact = t
        self.f0 = force
        self.z_contact = z_ref
        names = ("ramp", "dwell", "run_in", "laps", "run_out", "unload", "lift", "end")
        lengths = (sc.ramp_time, sc.dwell_time, sc.run_in_time, sc.laps_time, sc.run_in_time,
                   sc.unload_time, sc.lift_time)
        start = t
        self.events["ramp"] = start
        for name, length in zip(names[1:], lengths):
            start += length
            self.events[name] = start

    def phase(self, t: float) -> str:
        if self.t_contact is None:
            return "settle" if t < self.t_approach else "approach" if t < self.t_guarded else "guarded"
        for name in reversed(PHASES):
            if t >= self.events[name]:
                return name
        return "settle"  # pragma: no cover - t >= 0 is always past the settle

    def circle(self, t: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """In-plane position, velocity, acceleration of the reference (shape (2,) each)."""
        sc, ev = self.sc, self.events
        w, T = sc.omega, sc.run_in_time
        if self.t_contact is None or t < ev["run_in"]:
            theta, rate, acc = 0.0, 0.0, 0.0
        elif t < ev["laps"]:
            u = (t - ev["run_in"]) / T
            s, ds, _ = _smooth(u)
            theta, rate, acc = w * T * _smooth_integral(u), w * s, w * ds / T
        elif t < ev["run_out"]:
            theta, rate, acc = 0.5 * w * T + w * (t - ev["laps"]), w, 0.0
        else:
            u = (t - ev["run_out"]) / T
            s, ds, _ = _smooth(u)
            theta = 0.5 * w * T + w * sc.laps_time + w * T * (min(u, 1.0) - _smooth_integral(u))
            rate, acc = (w * (1.0 - s), -w * ds / T) if u < 1.0 else (0.0, 0.0)
        r = sc.radius
        c, s_ = math.cos(theta), math.sin(theta)
        p = self.centre[:2] + r * np.array([c, s_])
        v = r * rate * np.array([-s_, c])
        a = r * acc * np.array([-s_, c]) - r * rate * rate * np.array([c, s_])
        return p, v, a

    def approach_z(self, t: float) -> tuple[float, float, float]:
        sc = self.sc
        if t < self.t_approach:
            return self.z0, 0.0, 0.0
        if t < self.t_guarded:
            u = (t - self.t_approach) / sc.approach_time
            s, ds, dds = _smooth(u)
            drop = sc.start_height - sc.guard_height
            T = sc.approach_time
            return self.z0 - drop * s, -drop * ds / T, -drop * dds / (T * T)
        # Guarded descent: speed up to guard_speed over 0.1 s, then constant.
        tau, ramp = t - self.t_guarded, 0.1
        v = sc.guard_speed
        z1 = self.surface + sc.guard_height
        if tau < ramp:
            return z1 - 0.5 * v * tau * tau / ramp, -v * tau / ramp, -v / ramp
        return z1 - v * (tau - 0.5 * ramp), -v, 0.0

    def force_target(self, t: float) -> float:
        sc, ev = self.sc, self.events
        if self.t_contact is None:
            return 0.0
        if t < ev["dwell"]:
            return self.f0 + (sc.force - self.f0) * _smooth((t - ev["ramp"]) / sc.ramp_time)[0]
        if t < ev["unload"]:
            return sc.force
        if t < ev["lift"]:
            end = sc.contact_threshold
            return sc.force + (end - sc.force) * _smooth((t - ev["unload"]) / sc.unload_time)[0]
        return 0.0

    def press_z(self, t: float) -> tuple[float, float, float]:
        """Impedance pressing: the spring's target height during the contact phases."""
        sc, ev = self.sc, self.events
        depth = self.surface - sc.force / sc.stiffness
        if t < ev["dwell"]:
            T = sc.ramp_time
            s, ds, dds = _smooth((t - ev["ramp"]) / T)
            span = depth - self.z_contact
            return self.z_contact + span * s, span * ds / T, span * dds / (T * T)
        if t < ev["unload"]:
            return depth, 0.0, 0.0
        T = sc.unload_time
        s, ds, dds = _smooth((t - ev["unload"]) / T)
        end = self.surface - sc.contact_threshold / sc.stiffness
        span = end - depth
        return depth + span * s, span * ds / T, span * dds / (T * T)

    def lift_z(self, t: float) -> tuple[float, float, float]:
        sc = self.sc
        T = sc.lift_time
        s, ds, dds = _smooth((t - self.events["lift"]) / T)
        h = sc.lift_height
        return self.z_lift + h * s, h * ds / T, h * dds / (T * T)


def start_configuration(scene: WipeScene, position: np.ndarray) -> np.ndarray:
    """Joint positions that put the tool tip at ``position``, pointing down as at the home [rad].

    Raises:
        NoSolutionFound: Out of reach.
    """
    from wbc.ik import solve_position_ik

    return solve_position_ik(scene.robot, position)


def run_wipe(
    scenario: WipeScenario | Scenario | None = None,
    scene: WipeScene | None = None,
    progress: Callable[[str, float], None] | None = None,
    hooks: Sequence[Hook] = (),
) -> WipeLog:
    """Run the wipe scenario in MuJoCo and log every step.

    Args:
        scenario: What to run: a :class:`WipeScenario`, or a :class:`wbc.apps.scenario.Scenario` with
            one as its ``settings`` (the run's length follows from the wipe's phases); default
            :class:`WipeScenario` (hybrid, 10 N, two laps).
        scene: The scene; default :func:`wbc.apps.wipe_scene`.
        progress: Called with ``(phase, t)`` at each phase start, or ``None``.
        hooks: More parts of the loop, called first each step (a
            :class:`wbc.apps.runner.StopRequest` ends the run early: the log
            then holds the steps taken, :attr:`WipeLog.stopped_at` says when).

    Returns:
        The log of every step.

    Raises:
        WbcError: No contact was found within 3 cm below the believed surface.
        NoSolutionFound: The start pose is out of reach.
        RunAborted: The controller or ``progress`` raised mid-run: the run
            stopped there, the exception's ``log`` (a :class:`WipeLog` with
            :attr:`WipeLog.error`) keeps every step before it.
    """
    sc = scenario or WipeScenario()
    if isinstance(sc, Scenario):  # the one scenario, the wipe's settings in it
        sc = sc.settings_of(WipeScenario, "wbc wipe")
    scene = scene or wipe_scene()
    robot = scene.robot
    dt = float(robot.dt)
    surface = scene.table_height + sc.surface_error
    plan = _Plan(sc, np.array([0.4, 0.0, surface]), surface, SETTLE_S)
    start = np.array([*plan.start_xy, plan.z0])
    q0 = start_configuration(scene, start)

    target = _Target()
    options: dict[str, Any] = {"orientation_stiffness": sc.orientation_stiffness, "posture_target": q0}
    if sc.controller == "hybrid":
        options.update(force_kp=sc.force_kp, force_ki=sc.force_ki, force_damping=sc.force_damping)
    controller = stacks.controller(
        STACK_OF[sc.controller], robot, target, stiffness=sc.stiffness, solver=sc.solver,
        posture_stiffness=stacks.POSTURE_STIFFNESS, name=sc.controller, **options,
    )
    task = controller.tasks[0]
    surface_axes = (False, False, True, False, False, False)
    if isinstance(task, HybridForceTask):
        task.set_axes(_ALL_MOTION)
    runner = Runner(robot, controller, q0=q0, catch_errors=True)
    model = robot.mj_model
    pad, table = model.geom(PAD_GEOM).id, model.geom("table_top").id
    tip_site = model.site(robot.ee_frame).id
    tip_frame = scene.tip_frame

    n_max = int(round((SETTLE_S + sc.approach_time + 20.0 + sc.ramp_time + sc.dwell_time + 2 * sc.run_in_time
                       + sc.laps_time + sc.unload_time + sc.lift_time) / dt)) + 1
    nv = robot.nv
    log: dict[str, np.ndarray] = {
        "t": np.zeros(n_max), "phase": np.zeros(n_max, dtype=np.int8), "q": np.zeros((n_max, nv)),
        "v": np.zeros((n_max, nv)), "tau": np.zeros((n_max, nv)), "tau_applied": np.zeros((n_max, nv)),
        "tip": np.zeros((n_max, 3)), "tip_des": np.zeros((n_max, 3)), "force_target": np.zeros(n_max),
        "contact_wrench": np.zeros((n_max, 6)), "measured_wrench": np.full((n_max, 6), np.nan),
        "sensor": np.zeros((n_max, 6)), "contacts": np.zeros(n_max, dtype=np.int16),
        "other_contacts": np.zeros(n_max, dtype=np.int16), "compute_us": np.zeros(n_max),
    }

    class WipeLoop(Hook):
        """The wipe's part of each step: the measured wrench, the plan's phase and target, the log."""

        measured = np.zeros(6)
        previous: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        phase_prev = ""
        phase = ""
        tip_des = np.zeros(3)
        f_target = 0.0

        def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
            if self.previous is not None:
                q_p, v_p, sensor_p = self.previous
                self.measured = scene.contact_wrench(sensor_p, q_p, v_p, (v - v_p) / dt, validate=False)
                log["measured_wrench"][k - 1] = self.measured
            pressing = -self.measured[2]
            phase = plan.phase(t)
            if phase in ("approach", "guarded") and pressing >= sc.contact_threshold:
                z_ref = plan.approach_z(t)[0]
                plan.contact(t, pressing, z_ref)
                phase = plan.phase(t)
                if isinstance(task, HybridForceTask):
                    task.set_axes(surface_axes)
            if phase == "guarded" and plan.approach_z(t)[0] < surface - _GUARD_DEPTH:
                msg = (
                    f"no contact found: the guarded descent reached {_GUARD_DEPTH * 100:g} cm below the "
                    f"believed table top ({surface:.4f} m) without {sc.contact_threshold:g} N of measured force"
                )
                raise WbcError(msg)
            if plan.t_contact is not None and t >= plan.events["end"]:
                runner.stop()
                return
            if phase == "lift" and self.phase_prev != "lift":
                state = robot.compute_state(q, v, (tip_frame,), mass_matrix=False, validate=False)
                plan.z_lift = float(state.frame(tip_frame).position[2])
                if isinstance(task, HybridForceTask):
                    task.set_axes(_ALL_MOTION)
            if phase != self.phase_prev and progress is not None:
                try:
                    progress(phase, t)
                except Exception as error:  # a user callback that failed ends the run here, its steps kept
                    runner.fail(t, error)
                    return
            self.phase_prev = self.phase = phase

            xy, vxy, axy = plan.circle(t)
            if phase in ("settle", "approach", "guarded"):
                z = plan.approach_z(t)
            elif phase == "lift":
                z = plan.lift_z(t)
            elif isinstance(task, HybridForceTask):
                z = (surface, 0.0, 0.0)
            else:
                z = plan.press_z(t)
            target.set(xy, vxy, axy, z)
            self.tip_des = np.array([*xy, z[0]])
            self.f_target = plan.force_target(t)
            if isinstance(task, HybridForceTask):
                if task.n_force:
                    task.set_force_target(self.f_target)
                task.set_measured_wrench(self.measured)

        def after(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
                  compute_us: float) -> None:
            sim = runner.sim
            contact, n_pad = sim.contact_wrench(PAD_GEOM, sim.data.site_xpos[tip_site])
            geoms = sim.data.contact.geom
            pair = np.isin(geoms, (pad, table)).all(axis=1) & (geoms[:, 0] != geoms[:, 1])
            log["t"][k] = t
            log["phase"][k] = PHASES.index(self.phase)
            log["q"][k] = q
            log["v"][k] = v
            log["tau"][k] = tau
            log["tau_applied"][k] = sim.applied_torque()
            log["tip"][k] = sim.data.site_xpos[tip_site]
            log["tip_des"][k] = self.tip_des
            log["force_target"][k] = self.f_target
            log["contact_wrench"][k] = -contact
            log["sensor"][k] = sim.flange_wrench()
            log["contacts"][k] = n_pad
            log["other_contacts"][k] = int(np.sum(~pair))
            log["compute_us"][k] = compute_us
            self.previous = (q, v, log["sensor"][k].copy())

    runner.hooks = [*hooks, WipeLoop()]
    runner.run(n_max)
    n = runner.k
    finished = plan.t_contact is not None and runner.t >= plan.events["end"]
    if runner.stopped and runner.error is None and not finished:  # a hook stopped it (Ctrl-C): what ran
        trimmed = {name: array[:n] for name, array in log.items()}
        return WipeLog(
            scenario=sc, **trimmed, tau_limit=robot.limits.tau_max.copy(), events=dict(plan.events),
            qp_failures=controller.qp_failures, degraded_steps=controller.degraded_steps,
            table_height=scene.table_height, stopped_at=n * dt,
        )
    if runner.error is not None:
        t_error, cause = runner.error
        trimmed = {name: array[:n] for name, array in log.items()}
        aborted = WipeLog(
            scenario=sc, **trimmed, tau_limit=robot.limits.tau_max.copy(), events=dict(plan.events),
            qp_failures=controller.qp_failures, degraded_steps=controller.degraded_steps,
            table_height=scene.table_height, error=f"at t = {t_error:.6g} s: {type(cause).__name__}: {cause}",
        )
        raise RunAborted(t_error, cause, aborted, controller=sc.controller, steps=n) from cause
    if not runner.stopped:  # pragma: no cover - the guarded descent ends in contact or in the no-contact error
        msg = "the wipe run did not finish within its step budget"
        raise NoSolutionFound(msg)
    trimmed = {name: array[:n] for name, array in log.items()}
    return WipeLog(
        scenario=sc, **trimmed, tau_limit=robot.limits.tau_max.copy(), events=dict(plan.events),
        qp_failures=controller.qp_failures, degraded_steps=controller.degraded_steps,
        table_height=scene.table_height,
    )

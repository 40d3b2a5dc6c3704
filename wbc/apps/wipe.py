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
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._io import save_npz
from wbc._validation import scalar
from wbc.exceptions import NoSolutionFound, TaskDefinitionError, WbcError
from wbc import stacks
from wbc.apps.wipe_scene import PAD_GEOM, WipeScene, wipe_scene
from wbc.apps.runner import Hook, Runner
from wbc.apps.scenario import RunAborted
from wbc.solvers.registry import NATIVE_PROXSUITE, check_solver
from wbc.tasks import HybridForceTask

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

#: The scenario's controllers, by their ``wbc wipe --controller`` name, and the
#: registry stack each runs (:data:`wbc.stacks.REGISTRY`): ``impedance``
#: presses by impedance with the 6-D OSC pose stack, its target lying
#: force/stiffness below the surface.
STACK_OF = {"hybrid": "hybrid", "impedance": "osc-pose"}

#: Controllers the scenario can run.
CONTROLLERS = tuple(STACK_OF)

#: Phase names, in order; :attr:`WipeLog.phase` stores their indices.
PHASES = ("settle", "approach", "guarded", "ramp", "dwell", "run_in", "laps", "run_out", "unload", "lift")

#: Largest force target accepted [N]: beyond a few tens of N the wrist's
#: 12 N·m motors saturate with this tool.
MAX_FORCE = 50.0

_SETTLE = 0.1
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


@dataclass(frozen=True)
class WipeScenario:
    """Everything a wipe run needs besides the scene.

    Attributes:
        force: Normal force to press with [N], in (``contact_threshold``, 50].
        controller: ``"hybrid"`` or ``"impedance"``.
        laps: Full laps at constant speed, >= 1.
        radius: Circle radius [m].
        frequency_hz: Laps per second at constant speed [Hz].
        stiffness: Motion stiffness of the position axes, and the normal
            stiffness :math:`K_z` of impedance pressing [N/m].
        orientation_stiffness: Rotational stiffness [N·m/rad].
        force_kp: Proportional gain of the hybrid force loop [1].
        force_ki: Integral gain of the hybrid force loop [1/s].
        force_damping: Damping along the normal in force control [N·s/m].
        start_height: Start height of the tool tip above the surface [m].
        approach_time: Duration of the minimum-jerk approach [s].
        guard_height: Height above the surface where the guarded descent starts [m].
        guard_speed: Speed of the guarded descent [m/s].
        contact_threshold: Measured normal force that marks the contact [N].
        ramp_time: Force ramp duration [s].
        dwell_time: Pressing at rest before the circle [s].
        run_in_time: Duration of the speed-up along the circle (and of the slow-down) [s].
        unload_time: Duration of the force ramp down [s].
        lift_height: How far the tool rises at the end [m].
        lift_time: Duration of the lift [s].
        surface_error: Height the controller believes the table top is at,
            minus the true height [m]; 0 for a perfectly known table.
        solver: QP solver name.
    """

    force: float = 10.0
    controller: str = "hybrid"
    laps: int = 2
    radius: float = 0.10
    frequency_hz: float = 0.25
    stiffness: float = 1500.0
    orientation_stiffness: float = 150.0
    force_kp: float = 0.5
    force_ki: float = 50.0
    force_damping: float = 200.0
    start_height: float = 0.02
    approach_time: float = 0.6
    guard_height: float = 0.003
    guard_speed: float = 0.005
    contact_threshold: float = 1.0
    ramp_time: float = 0.5
    dwell_time: float = 0.5
    run_in_time: float = 1.0
    unload_time: float = 0.3
    lift_height: float = 0.02
    lift_time: float = 0.5
    surface_error: float = 0.0
    solver: str = NATIVE_PROXSUITE

    def __post_init__(self) -> None:
        positive = (
            "radius", "frequency_hz", "stiffness", "orientation_stiffness", "start_height", "approach_time",
            "guard_speed", "contact_threshold", "ramp_time", "run_in_time", "unload_time", "lift_time",
        )
        for name in positive:
            value = scalar(name, getattr(self, name), minimum=0.0, strict_minimum=True)
            object.__setattr__(self, name, value)
        for name in ("force_kp", "force_ki", "force_damping", "guard_height", "dwell_time", "lift_height"):
            object.__setattr__(self, name, scalar(name, getattr(self, name), minimum=0.0))
        force = scalar("force", self.force)
        if force <= 0.0:
            msg = f"force must be > 0 N (the normal force the tool presses with), got {force:g} N"
            raise TaskDefinitionError(msg)
        if force <= self.contact_threshold or force > MAX_FORCE:
            msg = (
                f"force must lie in ({self.contact_threshold:g}, {MAX_FORCE:g}] N "
                "(above the contact threshold, "
                f"within what the wrist motors can hold), got {force:g} N"
            )
            raise TaskDefinitionError(msg)
        object.__setattr__(self, "force", force)
        if self.controller not in CONTROLLERS:
            msg = f"controller must be one of {', '.join(CONTROLLERS)}, got {self.controller!r}"
            raise TaskDefinitionError(msg)
        if isinstance(self.laps, bool) or not isinstance(self.laps, int) or self.laps < 1:
            msg = f"laps must be an integer >= 1, got {self.laps!r}"
            raise TaskDefinitionError(msg)
        object.__setattr__(self, "surface_error", scalar("surface_error", self.surface_error, minimum=-0.02,
                                                          maximum=0.02))
        if self.guard_height >= self.start_height:
            msg = (
                f"guard_height ({self.guard_height:g} m) must be below "
                f"start_height ({self.start_height:g} m)"
            )
            raise TaskDefinitionError(msg)
        check_solver(self.solver)

    @property
    def omega(self) -> float:
        """Angular rate along the circle at constant speed [rad/s]."""
        return 2.0 * math.pi * self.frequency_hz

    @property
    def laps_time(self) -> float:
        """Duration of the constant-speed laps [s]."""
        return self.laps / self.frequency_hz

    @property
    def nominal_duration(self) -> float:
        """Length of the run if the contact comes at the end of the approach [s] (a progress report's total)."""
        return (_SETTLE + self.approach_time + self.ramp_time + self.dwell_time + 2 * self.run_in_time
                + self.laps_time + self.unload_time + self.lift_time)


@dataclass
class WipeLog:
    """Every step of one wipe run, one row per control step.

    Wrenches are ``(force, torque)`` the tool exerts on the table, world frame,
    torque about the tool tip [N, N·m]; the normal force is their
    :math:`-z` component (pressing down is positive).

    Attributes:
        scenario: The run's scenario.
        t: Time, shape ``(T,)`` [s].
        phase: Phase index per step (into :data:`PHASES`), ``(T,)``.
        q: Joint positions, ``(T, n_v)`` [rad].
        v: Joint velocities, ``(T, n_v)`` [rad/s].
        tau: Commanded torques, ``(T, n_v)`` [N·m].
        tau_applied: Torques the motors applied, ``(T, n_v)`` [N·m].
        tip: Tool-tip position (MuJoCo site, after the step), ``(T, 3)`` [m].
        tip_des: Tool-tip reference, ``(T, 3)`` [m] (z: the impedance's
            pressing target, the believed surface for the hybrid's force phases).
        force_target: Normal force target, ``(T,)`` [N] (0 before the contact).
        contact_wrench: Sum of MuJoCo's pad-table contact forces, ``(T, 6)``.
        measured_wrench: The flange sensor's estimate of the same wrench
            (payload removed), ``(T, 6)``; row k is the reading at step k,
            which the controller uses at step k + 1 (the last row is NaN).
        sensor: Raw flange sensor reading, sensor frame, ``(T, 6)`` [N, N·m].
        contacts: Number of pad-table contacts, ``(T,)``.
        other_contacts: Number of contacts not between the pad and the table, ``(T,)``.
        compute_us: Controller compute time per step, ``(T,)`` [µs].
        tau_limit: Torque limits, ``(n_v,)`` [N·m].
        events: Times of the phase starts, by name [s].
        qp_failures: Steps on which the QP failed and the brake acted.
        degraded_steps: Steps on which a lower level failed.
        table_height: True height of the table top [m].
        error: Why the run stopped early (the time and the exception of a
            failing callback or controller, :class:`wbc.apps.scenario.RunAborted`),
            or ``None`` for a run that went to its end.
        stopped_at: When a hook stopped the run before its end (Ctrl-C) [s],
            or ``None``.
    """

    scenario: WipeScenario
    t: np.ndarray
    phase: np.ndarray
    q: np.ndarray
    v: np.ndarray
    tau: np.ndarray
    tau_applied: np.ndarray
    tip: np.ndarray
    tip_des: np.ndarray
    force_target: np.ndarray
    contact_wrench: np.ndarray
    measured_wrench: np.ndarray
    sensor: np.ndarray
    contacts: np.ndarray
    other_contacts: np.ndarray
    compute_us: np.ndarray
    tau_limit: np.ndarray
    events: dict[str, float] = field(default_factory=dict)
    qp_failures: int = 0
    degraded_steps: int = 0
    table_height: float = float("nan")
    error: str | None = None
    stopped_at: float | None = None

    @property
    def normal_force(self) -> np.ndarray:
        """Normal force the tool presses on the table with, from MuJoCo's contacts, ``(T,)`` [N]."""
        return -self.contact_wrench[:, 2]

    @property
    def measured_normal_force(self) -> np.ndarray:
        """Normal force from the flange sensor, ``(T,)`` [N]."""
        return -self.measured_wrench[:, 2]

    @property
    def in_contact(self) -> np.ndarray:
        """Whether the pad touches the table with a positive normal force, ``(T,)``."""
        return (self.contacts > 0) & (self.normal_force > 0.0)

    def window(self, start: float, end: float) -> np.ndarray:
        """Boolean mask of the steps with ``start <= t < end``."""
        return (self.t >= start) & (self.t < end)

    @property
    def force_window(self) -> tuple[float, float]:
        """``(start, end)`` of the force-error window, from 1 s after the target is reached [s]."""
        return self.events["dwell"] + 1.0, self.events["run_out"]

    @property
    def laps_window(self) -> tuple[float, float]:
        """``(start, end)`` of the constant-speed laps [s]."""
        return self.events["laps"], self.events["run_out"]

    def metrics(self) -> dict[str, Any]:
        """Return the run's figures of merit (the keys of ``wbc wipe --json``).

        * ``force_rmse_n``: RMS of (normal force - target) over
          :attr:`force_window`; ``force_mean_n``, ``force_std_n`` and
          ``force_max_err_n`` over the same window.
        * ``force_max_n``: largest normal force over the whole run (the
          touch-down included), at ``force_max_t_s``.
        * ``path_err_rms_m``, ``path_err_max_m``: in-plane distance of the
          tool tip from the circle over the laps.
        * ``contact_lost_s``: time without pad-table contact during the laps;
          ``contact_lost_pressing_s`` from the contact to the unload.
        * ``sensor_err_n``: largest difference between the sensor's force
          and MuJoCo's summed contact force while in contact, and
          ``sensor_rel_err`` the same relative to the contact force.
        * torques: commanded peaks against the limits.

        A run stopped by an error (:attr:`error`) or cut short (:attr:`stopped_at`)
        has the figures of the steps it ran that need no phase it did not
        reach: ``error`` or ``interrupted_at_s``, ``steps``, ``duration_s``,
        the phase reached, the largest normal force, the contact time
        (``None`` without contact), torques, QP failures and timing.
        """
        sc = self.scenario
        if self.error is not None or self.stopped_at is not None:
            return self._partial_metrics()
        fw = self.window(*self.force_window)
        lw = self.window(*self.laps_window)
        fn = self.normal_force
        err = fn[fw] - sc.force
        path = np.linalg.norm(self.tip[lw, :2] - self.tip_des[lw, :2], axis=1)
        dt = float(self.t[1] - self.t[0]) if len(self.t) > 1 else float("nan")
        pressing = self.window(self.events["ramp"], self.events["unload"])
        contact = self.in_contact
        valid = contact & np.all(np.isfinite(self.measured_wrench), axis=1)
        diff = np.linalg.norm(self.measured_wrench[valid, :3] - self.contact_wrench[valid, :3], axis=1)
        size = np.linalg.norm(self.contact_wrench[valid, :3], axis=1)
        peak = int(np.argmax(fn))
        over = np.abs(self.tau) > self.tau_limit + 1e-9
        return {
            "controller": sc.controller,
            "force_target_n": sc.force,
            "force_rmse_n": float(np.sqrt(np.mean(err**2))),
            "force_mean_n": float(np.mean(fn[fw])),
            "force_std_n": float(np.std(fn[fw])),
            "force_max_err_n": float(np.max(np.abs(err))),
            "force_max_n": float(fn[peak]),
            "force_max_t_s": float(self.t[peak]),
            "path_err_rms_m": float(np.sqrt(np.mean(path**2))),
            "path_err_max_m": float(np.max(path)),
            "contact_lost_s": float(np.sum(~contact[lw]) * dt),
            "contact_lost_pressing_s": float(np.sum(~contact[pressing]) * dt),
            "sensor_err_n": float(np.max(diff)) if diff.size else float("nan"),
            "sensor_rel_err": float(np.max(diff / size)) if diff.size else float("nan"),
            "other_contacts_steps": int(np.sum(self.other_contacts > 0)),
            "max_abs_tau_nm": np.max(np.abs(self.tau), axis=0).tolist(),
            "tau_limit_nm": self.tau_limit.tolist(),
            "tau_over_limit_steps": int(np.sum(np.any(over, axis=1))),
            "qp_failures": int(self.qp_failures),
            "degraded_steps": int(self.degraded_steps),
            "laps": sc.laps,
            "radius_m": sc.radius,
            "frequency_hz": sc.frequency_hz,
            "surface_error_m": sc.surface_error,
            "t_contact_s": self.events["ramp"],
            "t_force_reached_s": self.events["dwell"],
            "force_window_s": list(self.force_window),
            "laps_window_s": list(self.laps_window),
            "duration_s": float(self.t[-1] + dt),
            "steps": len(self.t),
            "step_us_p50": float(np.percentile(self.compute_us, 50)),
            "step_us_p99": float(np.percentile(self.compute_us, 99)),
        }

    def _partial_metrics(self) -> dict[str, Any]:
        """The figures of a run stopped by an error (:meth:`metrics`)."""
        sc = self.scenario
        n = len(self.t)
        fn = self.normal_force
        peak = int(np.argmax(fn)) if n else 0
        dt = float(self.t[1] - self.t[0]) if n > 1 else float("nan")
        return {
            "controller": sc.controller,
            "force_target_n": sc.force,
            **({"error": self.error} if self.error is not None else {"interrupted_at_s": self.stopped_at}),
            "phase_reached": PHASES[int(self.phase[-1])] if n else None,
            "force_max_n": float(fn[peak]) if n else float("nan"),
            "force_max_t_s": float(self.t[peak]) if n else float("nan"),
            "max_abs_tau_nm": np.max(np.abs(self.tau), axis=0).tolist() if n else None,
            "tau_limit_nm": self.tau_limit.tolist(),
            "tau_over_limit_steps": int(np.sum(np.any(np.abs(self.tau) > self.tau_limit + 1e-9, axis=1))),
            "qp_failures": int(self.qp_failures),
            "degraded_steps": int(self.degraded_steps),
            "laps": sc.laps,
            "radius_m": sc.radius,
            "frequency_hz": sc.frequency_hz,
            "surface_error_m": sc.surface_error,
            "t_contact_s": self.events.get("ramp"),
            "t_force_reached_s": self.events.get("dwell"),
            "duration_s": float(self.t[-1] + dt) if n > 1 else float(n * dt),
            "steps": n,
            "step_us_p50": float(np.percentile(self.compute_us, 50)) if n else float("nan"),
            "step_us_p99": float(np.percentile(self.compute_us, 99)) if n else float("nan"),
        }

    _ARRAYS = (
        "t", "phase", "q", "v", "tau", "tau_applied", "tip", "tip_des", "force_target", "contact_wrench",
        "measured_wrench", "sensor", "contacts", "other_contacts", "compute_us", "tau_limit",
    )

    def save(self, path: str | Path) -> Path:
        """Write the log as ``.npz``: arrays by name, scenario, events and metrics as JSON (``meta``).

        Raises:
            TaskDefinitionError: The path does not end in ``.npz``.
        """
        meta = {
            "scenario": asdict(self.scenario), "events": self.events, "table_height": self.table_height,
            "phases": list(PHASES), "metrics": self.metrics(),
        }
        return save_npz(path, {name: getattr(self, name) for name in self._ARRAYS}, meta)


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
    scenario: WipeScenario | None = None,
    scene: WipeScene | None = None,
    progress: Callable[[str, float], None] | None = None,
    hooks: Sequence[Hook] = (),
) -> WipeLog:
    """Run the wipe scenario in MuJoCo and log every step.

    Args:
        scenario: What to run; default :class:`WipeScenario` (hybrid, 10 N, two laps).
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
    scene = scene or wipe_scene()
    robot = scene.robot
    dt = float(robot.dt)
    surface = scene.table_height + sc.surface_error
    plan = _Plan(sc, np.array([0.4, 0.0, surface]), surface, _SETTLE)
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

    n_max = int(round((_SETTLE + sc.approach_time + 20.0 + sc.ramp_time + sc.dwell_time + 2 * sc.run_in_time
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

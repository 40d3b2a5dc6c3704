"""What a wipe run is (:class:`WipeScenario`) and what it records (:class:`WipeLog`).

The log holds every step's state, forces and phase, and gives the run's figures of merit.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from wbc._io import save_npz
from wbc._validation import scalar
from wbc.apps.log import Log
from wbc.exceptions import TaskDefinitionError
from wbc.solvers.registry import NATIVE_PROXSUITE, check_solver

#: The scenario's controllers, by their ``wbc wipe --controller`` name, and the
#: registry stack each runs (:data:`wbc.stacks.REGISTRY`): ``impedance``
#: presses by impedance with the 6-D OSC pose stack, its target lying
#: force/stiffness below the surface.
STACK_OF = {"hybrid": "hybrid", "impedance": "osc-pose"}

#: Controllers the scenario can run.
CONTROLLERS = tuple(STACK_OF)

#: Largest force target accepted [N]: beyond a few tens of N the wrist's
#: 12 N·m motors saturate with this tool.
MAX_FORCE = 50.0

#: The still time before the approach starts [s].
SETTLE_S = 0.1
#: Phase names, in order; :attr:`WipeLog.phase` stores their indices.
PHASES = ("settle", "approach", "guarded", "ramp", "dwell", "run_in", "laps", "run_out", "unload", "lift")


@dataclass(frozen=True)
class WipeScenario:
    """Everything a wipe run needs besides the scene: the wipe's settings.

    :func:`wbc.apps.wipe.run_wipe` takes it alone or as the ``settings`` of a
    :class:`wbc.apps.scenario.Scenario` (the run's length follows from its phases).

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
        return (SETTLE_S + self.approach_time + self.ramp_time + self.dwell_time + 2 * self.run_in_time
                + self.laps_time + self.unload_time + self.lift_time)


#: The per-step arrays of a :class:`WipeLog`, in the order its ``.npz`` file holds them.
WIPE_LOGGED = ("t", "phase", "q", "v", "tau", "tau_applied", "tip", "tip_des", "force_target", "contact_wrench",
               "measured_wrench", "sensor", "contacts", "other_contacts", "compute_us")


class WipeLog(Log):
    """Every step of one wipe run, one row per control step: a :class:`wbc.apps.log.Log` of array columns.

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

    Raises:
        TaskDefinitionError: Arrays that are not the logged ones (:data:`WIPE_LOGGED`), or of different lengths.
    """

    def __init__(self, scenario: WipeScenario, tau_limit: np.ndarray, events: dict[str, float] | None = None,
                 qp_failures: int = 0, degraded_steps: int = 0, table_height: float = float("nan"),
                 error: str | None = None, stopped_at: float | None = None, **arrays: np.ndarray) -> None:
        super().__init__()
        if set(arrays) != set(WIPE_LOGGED):
            msg = f"a WipeLog holds the arrays {', '.join(WIPE_LOGGED)}; got {', '.join(sorted(arrays))}"
            raise TaskDefinitionError(msg)
        self.adopt({name: arrays[name] for name in WIPE_LOGGED})
        self.scenario, self.tau_limit, self.events = scenario, tau_limit, {} if events is None else events
        self.qp_failures, self.degraded_steps, self.table_height = qp_failures, degraded_steps, table_height
        self.error, self.stopped_at = error, stopped_at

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

    _ARRAYS = (*WIPE_LOGGED, "tau_limit")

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



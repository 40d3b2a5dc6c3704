"""A run on a robot, cycle by cycle: the simulation runs' log (:class:`~wbc.apps.scenario.RunLog`) plus the robot's own records."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc.apps.checks import make_folder
from wbc._io import save_npz
from wbc.apps.scenario import Push, RunLog, fallback_report
from wbc.apps.stream import Rows
from wbc.exceptions import WbcError

if TYPE_CHECKING:
    from wbc.controller import Controller
    from wbc.robot import Robot
    from wbc.trajectory import Reference

#: The FCI's control period [s].
CYCLE = 0.001

#: The robot's error names the run's figures count.
COMMUNICATION_ABORT = "communication_constraints_violation"
TORQUE_DISCONTINUITY = "controller_torque_discontinuity"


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
            bridge ended the motion), ``"interrupted"`` (Ctrl+C: the bridge ended
            the motion) or ``"controller"`` (the controller raised), or ``None``.
        robot_errors: Names of the robot's errors after the run (``last_motion_errors``).
        recovered: Whether the robot's error recovery ran and succeeded.
        realtime_priority: The loop's ``SCHED_FIFO`` priority, 1-99; 0 if it ran
            without real-time priority (the process may not take it).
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
    realtime_priority: int = 0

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
            "realtime_priority": int(self.realtime_priority),
        }

    def save(self, path: str | Path) -> Path:
        """Write the log as the simulation runs do (:meth:`RunLog.save`), plus the robot's arrays.

        ``.npz``: the RunLog arrays and ``period_s``, ``missed``, ``tau_sent``,
        ``tau_measured``, ``success_rate``, ``rate_clamped``; the metadata under
        ``meta`` holds the loop's metrics under ``hardware``. ``.csv``: the
        RunLog columns then ``period_s, missed, tau_sent0.., tau_measured0..,
        success_rate, rate_clamped``.
        """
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
            make_folder(path.parent)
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


class CycleRows:
    """The per-cycle arrays of a robot run: a log's rows (:class:`wbc.apps.stream.Rows`), grown by doubling.

    A robot run may end early or late, so its rows are sized for the planned
    cycles and doubled when full; they are never streamed (a robot run is
    minutes long).
    """

    def __init__(self, nv: int, capacity: int) -> None:
        shapes = {
            "t": (), "q": (nv,), "qd": (nv,), "tau": (nv,), "sent": (nv,), "g": (nv,), "measured": (nv,),
            "task_force": (3,), "wrench": (6,), "compute_us": (), "period": (), "missed": (),
            "success": (), "clamped": (),
        }
        self.rows = Rows(capacity, chunk=None)
        for name, shape in shapes.items():
            self.rows.declare(name, shape)
        self.n = 0

    @property
    def arrays(self) -> dict[str, np.ndarray]:
        """The array of each column; row :meth:`next`'s index is the cycle being written."""
        return self.rows.arrays

    def next(self) -> int:
        """Return the index of a new row (the arrays doubled when full)."""
        if self.n:
            self.rows.advance()
        self.n += 1
        return self.rows.row

    def get(self, key: str) -> np.ndarray:
        """Return a copy of the filled rows of one array."""
        return self.rows.arrays[key][: self.n].copy()


def assemble(
    robot: Robot, controller: Controller, reference: Reference, duration: float, rows: CycleRows, wall: float,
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
        push=Push(force=np.zeros(3), start=duration, duration=0.0),
        qp_failures=controller.qp_failures, meta={**controller.describe(), "dt": CYCLE, "robot": robot.name},
        **fallback_report(controller),
    )
    return HardwareRun(
        log=log, period_s=rows.get("period"), missed=rows.get("missed").astype(int), tau_sent=sent,
        tau_measured=rows.get("measured"), success_rate=rows.get("success"),
        rate_clamped=rows.get("clamped").astype(bool), wall_s=wall, error=error, error_kind=kind,
        robot_errors=robot_errors, recovered=recovered,
    )

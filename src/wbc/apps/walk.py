"""The Go2 walks on command in MuJoCo (``wbc walk``): the library's :class:`wbc.walker.Walker` on the plant.

The plant is :class:`wbc.apps.balance.LeggedSim`, stepped by the one loop
(:class:`wbc.apps.runner.Runner`). Hooks: the velocity command (constant or
from a CSV), the push (:class:`wbc.apps.balance.Push`), the feet's
measurements (each foot's normal force from MuJoCo's contacts,
``mj_contactForce``, and its contact point's height and vertical velocity, of
the step just taken, handed to the walker at the next step), and the log.
"""

from __future__ import annotations

import csv
import itertools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np

from wbc._validation import scalar, vector
from wbc.apps.balance import LeggedSim, load
from wbc.apps.faults import Faults
from wbc.apps.log import Columns, LeggedColumns, Log
from wbc.apps.runner import Hook, Runner
from wbc.apps.scenario import PushHook, directed_push
from wbc.apps.scenario import Scenario as AppScenario
from wbc.balance_stack import MU
from wbc.exceptions import TaskDefinitionError
from wbc.locomotion import ContactState, Gait
from wbc.walker import Walker

if TYPE_CHECKING:
    from wbc.controller import StepResult
    from wbc.robot import Robot
    from wbc.walker import WalkStep

#: The gaits ``wbc walk`` knows, with their period [s] and duty [-].
GAITS = {
    "stand": lambda: Gait.stand(period=0.1),  # (its cycle only sets where a switch to a gait may begin)
    "trot": lambda: Gait.trot(0.4, 0.55),
    "walk": lambda: Gait.walk(1.4, 0.87),  # a four-foot phase between swings for the CoM to sway in
    # The pace on a short cycle with four feet down 10 % of it twice a cycle: on one side's two feet the body
    # tips about their line (nothing on a line makes a moment about it); at 0.4 s and duty 0.55 it fell at its
    # first swing, at 0.24 s and 0.6 it walks (docs/walking.md).
    "pace": lambda: Gait.pace(0.24, 0.6),
    # The bound walks on the walker's planned pitch and surge (wbc.locomotion.plan_bound_pitch); with a level
    # trunk it fell at 0.69 s (docs/walking.md).
    "bound": lambda: Gait.bound(0.4, 0.55),
}
#: When the gait starts [s] (the robot stands before, its weight settling on MuJoCo's floor).
GAIT_START_S = 0.5
#: Speeds from this long after the gait starts count as steady [s] (the first strides accelerate).
SETTLE_S = 1.5
#: The envelope ``wbc walk`` accepts: |vx|, |vy| [m/s] and |yaw rate| [rad/s]. |vx|: the top trotting speed held
#: 10 s with no QP failure, torques in their limits and slip under 1 cm (``benchmarks/walk_speed_sweep.py``).
MAX_VX, MAX_VY, MAX_YAW_RATE = 1.1, 0.4, 1.5


@dataclass(frozen=True)
class WalkSettings:
    """The Go2's walk's own part of a :class:`wbc.apps.scenario.Scenario`.

    Attributes:
        gait: The gait (a name of :data:`GAITS`).
        speed: The heading frame's velocity command ``(vx, vy)`` [m/s].
        yaw_rate: The yaw-rate command [rad/s].
        commands: A command profile, rows ``(t [s], vx, vy [m/s], yaw rate [rad/s], gait)``
            applied from their times on (:func:`read_commands`); empty for the constant command.
    """

    gait: str = "trot"
    speed: tuple[float, float] = (0.0, 0.0)
    yaw_rate: float = 0.0
    commands: tuple[tuple[float, float, float, float, str], ...] = ()
    faults: Faults | None = None

    def __post_init__(self) -> None:
        if self.gait not in GAITS:
            msg = f"gait must be one of {list(GAITS)}, got {self.gait!r}"
            raise TaskDefinitionError(msg)
        object.__setattr__(self, "speed", tuple(float(x) for x in vector("speed", self.speed, 2)))
        object.__setattr__(self, "yaw_rate", scalar("yaw_rate", self.yaw_rate))
        rows = tuple(tuple(row) for row in self.commands)
        for row in rows:
            if (len(row) != 5 or row[4] not in GAITS
                    or not all(isinstance(x, (int, float)) and math.isfinite(x) for x in row[:4])):
                msg = f"a command row is (t, vx, vy, yaw_rate, gait of {list(GAITS)}) with finite numbers, got {row!r}"
                raise TaskDefinitionError(msg)
        object.__setattr__(self, "commands", rows)


def walk_scenario(robot: str = "go2", gait: str = "trot", speed: tuple[float, float] = (0.0, 0.0),
                  yaw_rate: float = 0.0, duration: float = 10.0, push_force: float = 0.0, push_start: float = 2.0,
                  push_duration: float = 0.1, push_direction: tuple[float, float, float] = (0.0, 1.0, 0.0),
                  commands: tuple[tuple[float, float, float, float, str], ...] = (),
                  faults: Faults | None = None) -> AppScenario:
    """One walking run's :class:`wbc.apps.scenario.Scenario` from the ``wbc walk`` options.

    The push is ``push_force`` [N] along ``push_direction`` (normalised) on the base from
    ``push_start`` for ``push_duration`` [s]; ``faults`` the plant's (:class:`wbc.apps.faults.Faults`,
    ``None`` for none); the rest is its :class:`WalkSettings`.

    Raises:
        TaskDefinitionError: A bad setting (an unknown gait, a negative force, ...).
    """
    push = directed_push(push_force, push_direction, push_start, push_duration)
    return AppScenario(push=push, duration=duration, robot=robot, faults=faults,
                       settings=WalkSettings(gait=gait, speed=speed, yaw_rate=yaw_rate, commands=commands))


#: The old name of :func:`walk_scenario` (``wbc.apps.walk.Scenario(gait=..., speed=...)``).
Scenario = walk_scenario


def read_commands(path: str) -> tuple[tuple[float, float, float, float, str], ...]:
    """Rows ``time, vx, vy, yaw_rate, gait`` of a CSV (``#`` comments and a header row allowed), in time order.

    Raises:
        TaskDefinitionError: A row that is not 5 fields, a number that is not finite, an unknown gait.
    """
    rows: list[tuple[float, float, float, float, str]] = []
    header = True  # a header row may come first, after any comments
    with open(path, newline="", encoding="utf-8") as stream:
        for n, row in enumerate(csv.reader(stream), start=1):
            if not row or row[0].strip().startswith("#"):
                continue
            first, header = header, False
            if first and row[0].strip() == "time":
                continue
            if len(row) != 5:
                msg = f"{path}:{n}: a command row is time, vx, vy, yaw_rate, gait; got {row}"
                raise TaskDefinitionError(msg)
            try:
                numbers = [float(x) for x in row[:4]]
            except ValueError as error:
                msg = f"{path}:{n}: {error}"
                raise TaskDefinitionError(msg) from None
            gait = row[4].strip()
            if not all(math.isfinite(x) for x in numbers) or gait not in GAITS:
                msg = f"{path}:{n}: finite numbers and a gait of {list(GAITS)} expected, got {row}"
                raise TaskDefinitionError(msg)
            rows.append((*numbers, gait))
    return tuple(sorted(rows, key=lambda r: r[0]))


class Measurements(Hook):
    """Each foot's normal force [N], contact point height [m] and vertical velocity [m/s], from MuJoCo."""

    def __init__(self, robot: Robot, offsets: list[np.ndarray]) -> None:
        self.offsets = offsets
        model = robot.mj_model
        self.bodies = [model.body(f).id for f in robot.feet]
        n = len(self.bodies)
        self.normal, self.height, self.vertical = np.zeros(n), np.zeros(n), np.zeros(n)

    def measure(self, sim: LeggedSim, forces: bool) -> None:
        """Read the plant (after a step: its contact forces are that step's)."""
        d = sim.data
        if forces:
            self.normal = sim.foot_forces()[:, 2].copy()
        velocity = np.zeros(6)
        for i, body in enumerate(self.bodies):
            R = d.xmat[body].reshape(3, 3)
            self.height[i] = float((d.xpos[body] + R @ self.offsets[i])[2])
            mujoco.mj_objectVelocity(sim.model, d, mujoco.mjtObj.mjOBJ_BODY, body, velocity, 0)
            self.vertical[i] = float(velocity[5])

    def start(self, runner: Runner) -> None:
        """The first step's heights (no contact force yet)."""
        self.measure(runner.sim, forces=False)

    def after(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
              compute_us: float) -> None:
        """Read the step just taken."""
        self.measure(runner.sim, forces=True)


def simulate(robot: Robot, driver: Any, hooks: list[Hook], duration: float, video: str | None,
             fps: float, q0: np.ndarray | None = None, faults: Faults | None = None) -> tuple[Runner, Any]:
    """Run ``driver`` with ``hooks`` in MuJoCo for ``duration`` [s]; with ``video``, the frames kept at ``fps`` too.

    ``q0``: the plant's start configuration (``None``: the robot's stance). With ``faults`` the driver, the
    hooks and the plant are those of :meth:`wbc.apps.faults.Faults.apply`.
    """
    frames = None
    if video is not None:
        from wbc.apps.balance import Frames

        frames = Frames(fps)
        hooks = [*hooks, frames]
    sim: Any = LeggedSim(robot, q0)
    if faults is not None:
        driver, hooks, sim = faults.apply(robot, driver, hooks, q0)
    runner = Runner(robot, driver, hooks, sim=sim)
    runner.run(runner.steps_for(duration))
    return runner, frames


def run_figures(summary: dict[str, Any], runner: Runner, scenario: AppScenario) -> dict[str, Any]:
    """``summary`` with what every walking run adds: when the support was lost, and the faults' report."""
    summary["support_lost_at_s"] = runner.support_lost_at
    if scenario.faults is not None:
        summary.update(scenario.faults.report(runner.hooks))
    return summary


class WalkerDriver:
    """The runner's controller: the walker with the measurements of the last step."""

    def __init__(self, walker: Walker, measurements: Measurements) -> None:
        self.walker, self.measurements = walker, measurements
        self.last: WalkStep | None = None

    def reset(self) -> None:
        """Reset the QP controller."""
        self.walker.controller.reset()

    def start(self, q: np.ndarray, v: np.ndarray) -> None:
        """Start the QP controller."""
        self.walker.controller.start(q, v)

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> StepResult:
        """The walker's step at ``(q, v, t)``: its controller's :class:`wbc.StepResult` (the torque, the rung, the forces)."""
        m = self.measurements
        self.last = self.walker.step(q, v, t, m.normal, m.height, m.vertical)
        return self.last.result


class Commands(Hook):
    """The velocity command and gait over time: constant, or the CSV's rows from their times on."""

    def __init__(self, walker: Walker, scenario: AppScenario) -> None:
        self.walker, self.rows, self.next = walker, list(scenario.commands), 0
        self.gait = scenario.gait
        walker.set_command(scenario.speed[0], scenario.speed[1], scenario.yaw_rate)

    def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Apply the rows that came due."""
        while self.next < len(self.rows) and self.rows[self.next][0] <= t + 1e-12:
            _, vx, vy, wz, gait = self.rows[self.next]
            self.walker.set_command(vx, vy, wz)
            if gait != self.gait:
                self.walker.request(GAITS[gait](), t)
                self.gait = gait
            self.next += 1


class WalkColumns(Columns):
    """A walk's own columns beside :class:`wbc.apps.log.LeggedColumns`, from the walker's step.

    ``velocity``, ``commanded``: the base's heading-frame ``vx, vy`` [m/s] and yaw rate [rad/s],
    measured and commanded (zero while the gait stands); ``com_target`` [m]; ``points``,
    ``swing_targets``: each foot's contact point and swing target ``(n_feet, 3)`` [m]; ``states``:
    each foot's :class:`wbc.locomotion.ContactState` value; ``scales``: each contact's force scale [-];
    ``planned``: each foot's scheduled stance.
    """

    names = ("velocity", "commanded", "com_target", "points", "swing_targets", "states", "scales", "planned")

    def __init__(self, driver: WalkerDriver) -> None:
        self.driver = driver

    def after(self, log: Log, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
              compute_us: float) -> None:
        """Record the walker's step."""
        walk: WalkStep = self.driver.last  # type: ignore[assignment]  # (the driver's step ran before the plant's)
        walker = self.driver.walker
        R = runner.robot.base_rotation(q)
        yaw = math.atan2(R[1, 0], R[0, 0])
        c, s = math.cos(yaw), math.sin(yaw)
        world = R @ v[:3]
        log.append("velocity", np.array([c * world[0] + s * world[1], -s * world[0] + c * world[1], (R @ v[3:6])[2]]))
        log.append("commanded", walker.command.copy() if walker.schedule.gait(t).duty < 1.0 else np.zeros(3))
        log.append("com_target", walk.com_target)
        log.append("points", walk.swing_positions)
        log.append("swing_targets", walk.swing_targets)
        log.append("states", [s.value for s in walk.events.state])
        log.append("scales", np.asarray(walk.events.force_scale).copy())
        log.append("planned", walker.schedule.stance(t))


class WalkLog(Log):
    """A walk's :class:`wbc.apps.log.Log`: the common legged columns and :class:`WalkColumns`; ``driver`` kept."""

    def __init__(self, driver: WalkerDriver, *more: Columns) -> None:
        super().__init__(LeggedColumns(driver.walker.controller), WalkColumns(driver), *more, driver=driver)


#: The columns of ``wbc walk --log`` (``.npz``), in order.
SAVED = ("t", "base", "velocity", "commanded", "tilt", "com", "com_target", "points", "swing_targets", "states",
         "scales", "planned", "qp_forces", "mj_forces", "tau", "joints", "step_us", "rung")


def run(scenario: AppScenario, log: str | None = None, figure: str | None = None,
        video: str | None = None) -> tuple[dict[str, Any], WalkLog]:
    """Run ``scenario`` (settings :class:`WalkSettings`); return the figures (the ``wbc walk --json`` keys) and the log.

    Raises:
        TaskDefinitionError: A bad setting (unknown robot, another application's scenario).
    """
    settings = scenario.settings_of(WalkSettings, "wbc walk")
    robot = load(scenario.robot or "go2")
    walker = Walker(robot, GAITS[settings.gait](), start=GAIT_START_S)
    measurements = Measurements(robot, [c.offset for c in walker.contacts])
    driver = WalkerDriver(walker, measurements)
    figures = WalkLog(driver)
    push = PushHook(scenario.push)
    hooks: list[Hook] = [Commands(walker, scenario), push, measurements, figures]
    runner, frames = simulate(robot, driver, hooks, scenario.duration, video, 25.0, scenario.q0, scenario.faults)
    summary = run_figures(summarise(robot, walker, figures), runner, scenario)
    if log is not None:
        figures.save(log, SAVED)
    if figure is not None:
        write_gait_figure(robot, figures, summary, figure)
    if frames is not None and video is not None:
        from wbc.apps.balance import render_balance_video

        what = "command profile" if scenario.commands else scenario.gait
        render_balance_video(robot, frames, push, video, f"{robot.name} {what}, contact QP")
    return summary, figures


def summarise(robot: Robot, walker: Walker, log: WalkLog) -> dict[str, Any]:
    """The run's figures (the ``wbc walk --json`` keys); speeds over the steady steps (:data:`SETTLE_S`).

    ``max_tau_step_nm`` is the largest change of one joint's torque in one control step [N·m],
    ``max_tau_step_ratio`` the same as a share of that joint's limit (the largest share over the joints) and
    ``max_tau_step_t_s`` when; ``touchdown_offset_ms`` the measured touchdowns' times less the scheduled ones,
    mean, least and largest [ms] (early and late count only beyond :data:`wbc.walker.TOUCHDOWN_TOLERANCE_S`);
    ``gait_switches_s`` the times the schedule's gaits start after the first (each a
    cycle boundary of the gait before).
    """
    t, base, vel, cmd = log.array("t"), log.array("base"), log.array("velocity"), log.array("commanded")
    states, qp, scales = log.array("states"), log.array("qp_forces"), log.array("scales")
    tau, joints = log.array("tau"), log.array("joints")
    points, targets = log.array("points"), log.array("swing_targets")
    fell = bool(np.any(base[:, 2] < 0.5 * base[0, 2]) or np.any(log.array("tilt") > 60.0))
    steady = t >= GAIT_START_S + SETTLE_S
    if not steady.any():
        steady = np.ones_like(t, dtype=bool)
    err = vel[steady, :2] - cmd[steady, :2]
    stance = states == ContactState.STANCE.value
    full = stance & (scales >= 1.0)
    slip = stance_slip(points, stance)
    normal = qp[:, :, 2]
    ratio = friction_ratios(qp)
    swing_err = np.linalg.norm(targets - points, axis=2)
    worst = np.unravel_index(int(np.argmax(np.abs(tau) / robot.tau_max)), tau.shape)
    change = np.abs(np.diff(tau, axis=0)) / robot.tau_max if len(tau) > 1 else np.zeros((1, tau.shape[1]))
    jump = np.unravel_index(int(np.argmax(change)), change.shape)
    violation = np.maximum(joints - robot.q_upper, robot.q_lower - joints)
    us = log.array("step_us")
    events = walker.detector.latest if t.size else None
    measured = np.array([x for foot in events.touchdown_offsets for x in foot]) if events is not None else np.zeros(0)
    measured = 1000.0 * measured[np.isfinite(measured)]
    offsets = ([float(np.mean(measured)), float(np.min(measured)), float(np.max(measured))] if measured.size
               else [0.0, 0.0, 0.0])
    return {
        "robot": robot.name,
        "gait": walker.schedule.gait(float(t[-1])).name if t.size else "",
        "fell": fell,
        "distance_m": float(np.linalg.norm(base[-1, :2] - base[0, :2])),
        "mean_speed_mps": [float(x) for x in np.mean(vel[steady, :2], axis=0)],
        "speed_err_rms_mps": float(np.sqrt(np.mean(np.sum(err**2, axis=1)))),
        "yaw_rate_err_rms": float(np.sqrt(np.mean((vel[steady, 2] - cmd[steady, 2]) ** 2))),
        "max_stance_slip_m": slip,
        "min_normal_force_n": float(np.nanmin(np.where(full, normal, np.nan))) if full.any() else None,
        "max_friction_ratio": float(np.nanmax(ratio)) if np.isfinite(ratio).any() else 0.0,
        "max_abs_tau_nm": float(np.abs(tau[worst])),
        "tau_limit_nm": float(robot.tau_max[worst[1]]),
        "max_tau_step_nm": float(change[jump] * robot.tau_max[jump[1]]),
        "max_tau_step_ratio": float(change[jump]),
        "max_tau_step_t_s": float(t[jump[0] + 1]) if len(t) > 1 else 0.0,
        "gait_switches_s": gait_switches(walker),
        "joint_limit_violation_rad": float(max(0.0, np.max(violation))),
        "swing_err_rms_m": float(np.sqrt(np.nanmean(swing_err**2))) if np.isfinite(swing_err).any() else 0.0,
        "early_touchdowns": int(np.sum(events.early_touchdowns)) if events is not None else 0,
        "late_touchdowns": int(np.sum(events.late_touchdowns)) if events is not None else 0,
        "touchdown_offset_ms": offsets,
        "qp_failures": int(walker.controller.qp_failures),
        "step_us_p50": float(np.percentile(us, 50)),
        "step_us_p99": float(np.percentile(us, 99)),
    }


def stance_slip(points: np.ndarray, stance: np.ndarray) -> float:
    """The largest horizontal distance a foot's contact point moves within one stance [m].

    ``points``: each step's contact points ``(T, n_feet, 3)`` [m]; ``stance``: ``(T, n_feet)``, whether each foot
    is in the stance measured (a stance starts where the foot's run of ``True`` does).
    """
    slip = 0.0
    for i in range(points.shape[1]):
        start = None
        for k in range(len(points)):
            if stance[k, i]:
                start = points[k, i, :2] if start is None else start
                slip = max(slip, float(np.linalg.norm(points[k, i, :2] - start)))
            else:
                start = None
    return slip


def friction_ratios(qp: np.ndarray) -> np.ndarray:
    r"""Each step's and contact's :math:`|f_t| / (\mu f_n)` of the QP's forces ``(T, n, 3)`` [N] (1: the cone's edge).

    NaN where the normal force is 0.5 N or less (a foot barely loaded, or none).
    """
    normal = qp[:, :, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.linalg.norm(qp[:, :, :2], axis=2) / (MU * normal)
    return np.where(normal > 0.5, ratio, np.nan)


def gait_switches(walker: Walker) -> list[float]:
    """The times the walker's schedule changes gait [s] (a stand after a stand of another cycle is no change)."""
    segments = walker.schedule.segments
    return [float(start) for (_, before), (start, gait) in itertools.pairwise(segments)
            if gait != before and not (gait.duty >= 1.0 and before.duty >= 1.0)]


def write_gait_figure(robot: Robot, log: WalkLog, summary: dict[str, Any], path: str) -> str:
    """The gait diagram: per foot the planned stance against the measured one (touchdowns marked), the speed below."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t, states, planned = log.array("t"), log.array("states"), log.array("planned")
    vel, cmd = log.array("velocity"), log.array("commanded")
    feet = robot.feet
    fig, (ax, bx, cx) = plt.subplots(3, 1, figsize=(11, 7.5), sharex=True, gridspec_kw={"height_ratios": [2, 1.2, 1]})
    dt = float(t[1] - t[0]) if t.size > 1 else 1e-3

    def bars(mask: np.ndarray) -> list[tuple[float, float]]:
        edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
        return [(float(t[a]), float(t[b - 1] - t[a] + dt)) for a, b in zip(edges[::2], edges[1::2], strict=True)]

    for i, foot in enumerate(feet):
        y = len(feet) - 1 - i
        ax.broken_barh(bars(planned[:, i]), (y + 0.05, 0.4), color="tab:gray", alpha=0.5,
                       label="planned stance (schedule)" if i == 0 else None)
        measured = np.isin(states[:, i], (ContactState.STANCE.value, ContactState.LIFTING.value))
        ax.broken_barh(bars(measured), (y - 0.45, 0.4), color="tab:blue",
                       label="measured stance (contact in the QP)" if i == 0 else None)
        landed = np.flatnonzero(np.diff(measured.astype(int)) == 1) + 1
        ax.plot(t[landed], np.full(landed.size, y - 0.25), "k|", ms=10,
                label="measured touchdown" if i == 0 else None)
    ax.set_yticks(range(len(feet)), list(reversed(feet)))
    ax.set_ylabel("foot")
    ax.legend(loc="upper right", fontsize=8, ncol=3)
    ax.set_title(f"{robot.name}: gait diagram, planned against measured; fell {summary['fell']}, "
                 f"mean speed {summary['mean_speed_mps'][0]:.3f}, {summary['mean_speed_mps'][1]:.3f} m/s")
    bx.plot(t, vel[:, 0], color="tab:blue", lw=0.8, label="vx (heading frame)")
    bx.plot(t, vel[:, 1], color="tab:orange", lw=0.8, label="vy (heading frame)")
    bx.plot(t, cmd[:, 0], "b--", lw=1.2, label="vx command")
    bx.plot(t, cmd[:, 1], "--", color="tab:red", lw=1.2, label="vy command")
    bx.set_ylabel("base speed [m/s]")
    bx.legend(loc="upper right", fontsize=8, ncol=4)
    bx.grid(True, alpha=0.3)
    cx.plot(t, vel[:, 2], color="tab:green", lw=0.8, label="yaw rate")
    cx.plot(t, cmd[:, 2], "g--", lw=1.2, label="yaw rate command")
    cx.set_ylabel("yaw rate [rad/s]")
    cx.set_xlabel("t [s]")
    cx.legend(loc="upper right", fontsize=8, ncol=2)
    cx.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

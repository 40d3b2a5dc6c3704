"""The G1 walks in MuJoCo (``wbc walk --robot g1``): the library's :class:`wbc.biped_walker.BipedWalker` on the plant.

The plant, the loop, the feet's measurements and the log are the Go2's
(:mod:`wbc.apps.walk`); this module adds the biped's figures: the measured
centre of pressure of each stance sole (from MuJoCo's contact forces on
that foot, ``mj_contactForce``) against the sole, the DCM against its plan,
and a figure of footprints, CoM, DCM and CoP seen from above and in time.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import scalar, vector
from wbc.apps.balance import load
from wbc.apps.faults import Faults
from wbc.apps.g1_recovery import recovery_policy
from wbc.apps.log import Columns, Log
from wbc.apps.runner import Hook, Runner
from wbc.apps.scenario import PushHook, directed_push
from wbc.apps.scenario import Scenario as AppScenario
from wbc.apps.walk import Measurements, WalkerDriver, WalkLog, run_figures, simulate, summarise
from wbc.biped_walker import BipedWalker
from wbc.exceptions import TaskDefinitionError
from wbc.locomotion import ContactState, StepLimits
from wbc.locomotion.footstep_csv import footsteps_from_csv

if TYPE_CHECKING:
    from wbc.robot import Robot

#: Step timing of the G1's walk: touchdown to touchdown and double support [s]; the first lift-off [s].
STEP_S, DOUBLE_SUPPORT_S, START_S = 0.6, 0.2, 1.0
#: The largest yaw rate ``wbc walk --robot g1`` accepts [rad/s]: a step's yaw limit (0.3 rad) per step.
MAX_YAW_RATE_G1 = 0.5


@dataclass(frozen=True)
class BipedSettings:
    """The G1's walk's own part of a :class:`wbc.apps.scenario.Scenario`.

    Attributes:
        speed: The heading frame's velocity command ``(vx, vy)`` [m/s].
        yaw_rate: The yaw-rate command [rad/s].
        footsteps: A footstep CSV (:func:`wbc.locomotion.footstep_csv.footsteps_from_csv`) walked
            instead of the command, or ``None``.
    """

    speed: tuple[float, float] = (0.0, 0.0)
    yaw_rate: float = 0.0
    footsteps: str | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "speed", tuple(float(x) for x in vector("speed", self.speed, 2)))
        object.__setattr__(self, "yaw_rate", scalar("yaw_rate", self.yaw_rate))
        if self.footsteps is not None and (not isinstance(self.footsteps, str) or not self.footsteps):
            msg = f"footsteps must be a footstep CSV's path or None, got {self.footsteps!r}"
            raise TaskDefinitionError(msg)


def biped_scenario(speed: tuple[float, float] = (0.0, 0.0), yaw_rate: float = 0.0, duration: float = 20.0,
                   footsteps: str | None = None, push_force: float = 0.0, push_start: float = 2.0,
                   push_duration: float = 0.1,
                   push_direction: tuple[float, float, float] = (0.0, 1.0, 0.0),
                   faults: Faults | None = None) -> AppScenario:
    """One G1 walking run's :class:`wbc.apps.scenario.Scenario`: a velocity command (heading frame) or a
    footstep CSV (:class:`BipedSettings`), a push of ``push_force`` [N] along ``push_direction`` on the pelvis,
    the plant's ``faults`` (:class:`wbc.apps.faults.Faults`, ``None`` for none).

    Raises:
        TaskDefinitionError: A bad setting (a negative force, a zero direction for a push, ...).
    """
    push = directed_push(push_force, push_direction, push_start, push_duration)
    return AppScenario(push=push, duration=duration, robot="g1", faults=faults,
                       settings=BipedSettings(speed=speed, yaw_rate=yaw_rate, footsteps=footsteps))


#: The old name of :func:`biped_scenario`.
BipedScenario = biped_scenario


class BipedColumns(Columns):
    """The biped's own columns: the DCM and CoP (planned, commanded, measured per sole), from the walker's step.

    ``dcm``, ``dcm_ref``: the measured DCM and its plan [m]; ``cop_ref``, ``cop_cmd``: the CoP's plan and
    the DCM feedback's command [m]; ``cop``: each sole's measured CoP, world ``(x, y)`` (NaN unloaded) [m],
    from MuJoCo's wrenches of the step just taken about each sole's centre; ``outside``: how far each
    sole's CoP is outside it [m]; ``fz``: each sole's normal force [N]; ``yaw``: the pelvis's yaw, unwrapped [rad].
    """

    names = ("dcm", "dcm_ref", "cop_ref", "cop_cmd", "cop", "outside", "fz", "yaw")

    def __init__(self, driver: WalkerDriver) -> None:
        self.driver = driver

    def after(self, log: Log, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
              compute_us: float) -> None:
        """Record the step."""
        walk = self.driver.last
        walker: BipedWalker = self.driver.walker  # type: ignore[assignment]
        sim = runner.sim
        d = sim.data
        centres, yaws = [], []
        for c in walker.contacts:
            body = sim.model.body(c.frame).id
            R = d.xmat[body].reshape(3, 3)
            centres.append(d.xpos[body] + R @ c.offset)
            yaws.append(math.atan2(R[1, 0], R[0, 0]))
        wrench = sim.foot_wrenches(np.array(centres))
        cop, outside = np.full((2, 2), np.nan), np.full(2, np.nan)
        for i, c in enumerate(walker.contacts):
            f, m = wrench[i, :3], wrench[i, 3:]
            if f[2] > 20.0:
                cop[i] = centres[i][:2] + np.array([-m[1], m[0]]) / f[2]
                cy, sy = math.cos(yaws[i]), math.sin(yaws[i])
                dx, dy = cop[i] - centres[i][:2]
                local = np.array([cy * dx + sy * dy, -sy * dx + cy * dy])
                out = np.maximum(np.abs(local) - np.array([c.half_length, c.half_width]), 0.0)
                outside[i] = float(np.hypot(*out))
        log.append("dcm", walk.dcm)  # type: ignore[union-attr]
        log.append("dcm_ref", walk.dcm_ref)  # type: ignore[union-attr]
        log.append("cop_ref", walk.cop_ref)  # type: ignore[union-attr]
        log.append("cop_cmd", walk.cop_cmd)  # type: ignore[union-attr]
        log.append("cop", cop)
        log.append("outside", outside)
        log.append("fz", wrench[:, 2].copy())
        R = runner.robot.base_rotation(q)
        yaw = math.atan2(R[1, 0], R[0, 0])
        yaws_logged = log.column("yaw")
        log.append("yaw", yaw if not yaws_logged
                   else yaws_logged[-1] + (yaw - yaws_logged[-1] + math.pi) % (2 * math.pi) - math.pi)


class BipedLog(WalkLog):
    """The G1 walk's :class:`wbc.apps.log.Log`: the walk's columns (:class:`wbc.apps.walk.WalkLog`) and :class:`BipedColumns`."""

    def __init__(self, driver: WalkerDriver) -> None:
        super().__init__(driver, BipedColumns(driver))


#: The columns of ``wbc walk --robot g1 --log`` (``.npz``): file key -> column.
SAVED = {**{name: name for name in ("t", "base", "velocity", "commanded", "tilt", "com", "com_target", "points",
                                    "swing_targets", "states", "scales", "qp_forces", "mj_forces", "tau", "step_us")},
         **{f"biped_{name}": name for name in BipedColumns.names}}


def make_walker(robot: Robot, scenario: AppScenario, solver: str | None = None, compiled: bool = True) -> BipedWalker:
    """The walker of ``scenario``: footsteps from its CSV (in the starting stance's frame) or its command.

    ``solver``: the QP back-end (default the walker's); ``compiled=False``: the controller on its reference
    numpy path (the bench's ``g1-walk-numpy``).
    """
    options: dict[str, Any] = {"compiled": compiled} | ({} if solver is None else {"solver": solver})
    # steps beyond the run's end: it ends walking (a plan that stopped inside the run would slow the mean speed)
    n_steps = max(2, math.ceil((scenario.duration - START_S) / STEP_S) + 2)
    walker = BipedWalker(robot, (scenario.speed[0], scenario.speed[1], scenario.yaw_rate), n_steps=n_steps,
                         step_duration=STEP_S, double_support=DOUBLE_SUPPORT_S, start=START_S, **options)
    if scenario.footsteps is None:
        walker.adjust_limits = adjust_limits(walker)
        walker.recovery = recovery_policy(walker)  # a step in pushed from its swing: the other foot's catch
        return walker
    left, right = walker.start_soles
    origin = np.array([(left[0] + right[0]) / 2, (left[1] + right[1]) / 2, 0.0])
    steps = footsteps_from_csv(scenario.footsteps, step_duration=STEP_S, double_support=DOUBLE_SUPPORT_S,
                               limits=walker.limits, origin=origin, t0=START_S - DOUBLE_SUPPORT_S)
    return BipedWalker(robot, footsteps=steps, step_duration=STEP_S, double_support=DOUBLE_SUPPORT_S, start=START_S,
                       adjust_limits=adjust_limits(walker), **options)


def adjust_limits(walker: BipedWalker) -> StepLimits:
    """How far a pushed walking step may be re-aimed: the stance's separation, 0.4 m ahead or back, 0.15 m wider."""
    w = walker.limits.foot_separation
    return StepLimits(foot_separation=w, max_step_length=0.4, max_lateral_step=0.15, max_yaw_step=walker.limits.max_yaw_step,
                      min_gap=walker.limits.min_gap)


def run(scenario: AppScenario, log: str | None = None, figure: str | None = None,
        video: str | None = None) -> tuple[dict[str, Any], BipedLog, BipedLog]:
    """Run ``scenario`` on the G1; return the figures (the Go2's ``wbc walk --json`` keys and the biped's) and the log.

    The log holds the walk's columns and the biped's (:class:`BipedColumns`); it is returned twice,
    second and third, where the walk's and the biped's logs were.

    Raises:
        TaskDefinitionError: A bad footstep file, another application's scenario.
    """
    scenario.settings_of(BipedSettings, "wbc walk --robot g1")
    robot = load("g1")
    walker = make_walker(robot, scenario)
    measurements = Measurements(robot, [c.offset for c in walker.contacts])
    driver = WalkerDriver(walker, measurements)  # type: ignore[arg-type]
    figures = BipedLog(driver)
    push = PushHook(scenario.push)
    hooks: list[Hook] = [push, measurements, figures]
    runner, frames = simulate(robot, driver, hooks, scenario.duration, video, 25.0, scenario.q0,
                              scenario.faults)
    summary = run_figures(summarise_biped(robot, walker, figures, figures), runner, scenario)
    if log is not None:
        figures.save(log, SAVED)
    if figure is not None:
        write_biped_figure(walker, figures, figures, summary, figure)
    if frames is not None and video is not None:
        from wbc.apps.balance import render_balance_video

        render_balance_video(robot, frames, push, video, "g1 walk, contact QP")
    return summary, figures, figures


def summarise_biped(robot: Robot, walker: BipedWalker, log: WalkLog, biped: WalkLog) -> dict[str, Any]:
    """The Go2's keys (:func:`wbc.apps.walk.summarise`) and ``steps_taken``, ``max_cop_outside_m``, ``dcm_err_rms_m``,
    ``mean_yaw_rate`` (the pelvis's, over the walking steps after the first two) [rad/s], ``final_yaw_rad``,
    ``adjusted_steps`` (swings re-aimed by a DCM error over 2 cm) and ``resumes`` (pauses on both soles after one)."""
    summary = summarise(robot, walker, log)  # type: ignore[arg-type]
    summary["gait"] = "walk"
    states = log.array("states")
    swing = np.isin(states, (ContactState.SWING.value, ContactState.DESCENDING.value))
    stance = states == ContactState.STANCE.value
    single = np.zeros_like(stance)
    single[:, 0], single[:, 1] = stance[:, 0] & swing[:, 1], stance[:, 1] & swing[:, 0]
    outside = biped.array("outside")
    worst = np.where(single, outside, np.nan)
    summary["steps_taken"] = int(walker.steps_taken)
    summary["adjusted_steps"] = int(walker.adjusted_steps)
    summary["resumes"] = int(walker.resumes)
    summary["max_cop_outside_m"] = float(np.nanmax(worst)) if np.isfinite(worst).any() else 0.0
    t, vel = log.array("t"), log.array("velocity")
    walking = np.array([walker.schedule.gait(float(x)).duty < 1.0 for x in t]) & (t >= START_S + 2 * STEP_S)
    summary["final_yaw_rad"] = float(biped.yaw[-1]) if biped.yaw else 0.0
    summary["mean_yaw_rate"] = float(np.mean(vel[walking, 2])) if walking.any() else 0.0
    err = biped.array("dcm") - biped.array("dcm_ref")
    summary["dcm_err_rms_m"] = float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
    summary["dcm_err_max_m"] = float(np.max(np.linalg.norm(err, axis=1)))
    return summary


def write_biped_figure(walker: BipedWalker, log: WalkLog, biped: WalkLog, summary: dict[str, Any], path: str) -> str:
    """Footprints, CoM, DCM and CoP from above; x and y of the DCM and CoP against their plan in time."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    t, com = biped.array("t"), log.array("com")
    dcm, dcm_ref = biped.array("dcm"), biped.array("dcm_ref")
    cop_ref, cop_cmd, cop = biped.array("cop_ref"), biped.array("cop_cmd"), biped.array("cop")
    fz = biped.array("fz")
    with np.errstate(invalid="ignore"):
        total = np.nansum(np.where(np.isfinite(cop), cop * fz[:, :, None], 0.0), axis=1) / np.sum(
            np.where(np.isfinite(cop[:, :, 0]), fz, 0.0), axis=1)[:, None]
    fig = plt.figure(figsize=(12, 9))
    grid = fig.add_gridspec(3, 1, height_ratios=[1.4, 1, 1])
    top = fig.add_subplot(grid[0])
    contacts = walker.contacts
    for i, c in enumerate(contacts):
        for s in [walker.start_soles[i], *[np.array([s.x, s.y, s.yaw]) for s in walker.steps if s.side.value == ("left", "right")[i]]]:
            cy, sy = math.cos(s[2]), math.sin(s[2])
            corners = np.array([(a * c.half_length, b * c.half_width) for a, b in ((1, 1), (-1, 1), (-1, -1), (1, -1))])
            xy = s[:2] + corners @ np.array([[cy, sy], [-sy, cy]])
            top.add_patch(Polygon(xy, closed=True, fill=False, color=("tab:blue", "tab:red")[i], lw=0.8))
    top.plot(com[:, 0], com[:, 1], color="k", lw=1.0, label="CoM (measured)")
    top.plot(dcm_ref[:, 0], dcm_ref[:, 1], "--", color="tab:green", lw=1.0, label="DCM plan")
    top.plot(dcm[:, 0], dcm[:, 1], color="tab:green", lw=0.8, label="DCM (measured)")
    top.plot(cop_ref[:, 0], cop_ref[:, 1], ":", color="tab:purple", lw=1.0, label="CoP plan")
    top.plot(total[:, 0], total[:, 1], ".", color="tab:orange", ms=1.0, label="CoP (MuJoCo)")
    if np.ptp(com[:, 0]) < 2.0:  # a long walk is drawn with its own y scale (else it is a thin strip)
        top.set_aspect("equal")
    top.set_xlabel("x [m]")
    top.set_ylabel("y [m]")
    top.legend(loc="upper left", fontsize=8, ncol=5)
    top.set_title(f"G1 walk from above (soles: left blue, right red): fell {summary['fell']}, "
                  f"mean speed {summary['mean_speed_mps'][0]:.3f} m/s, {summary['steps_taken']} steps, "
                  f"CoP outside the stance sole at most {1000 * summary['max_cop_outside_m']:.1f} mm")
    for row, axis in ((1, 0), (2, 1)):
        ax = fig.add_subplot(grid[row])
        name = "xy"[axis]
        ax.plot(t, dcm_ref[:, axis], "--", color="tab:green", lw=1.0, label=f"DCM {name} plan")
        ax.plot(t, dcm[:, axis], color="tab:green", lw=0.8, label=f"DCM {name}")
        ax.plot(t, com[:, axis], color="k", lw=0.8, label=f"CoM {name}")
        ax.plot(t, cop_ref[:, axis], ":", color="tab:purple", lw=1.0, label=f"CoP {name} plan")
        ax.plot(t, cop_cmd[:, axis], color="tab:purple", lw=0.6, alpha=0.6, label=f"CoP {name} commanded")
        ax.plot(t, total[:, axis], color="tab:orange", lw=0.6, label=f"CoP {name} (MuJoCo)")
        ax.set_ylabel(f"{name} [m]")
        ax.grid(True, alpha=0.3)
        ax.legend(loc="upper left", fontsize=7, ncol=6)
    ax.set_xlabel("t [s]")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path

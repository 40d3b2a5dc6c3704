"""``wbc balance --robot g1 --step-recovery``: the G1 stands on the biped walker and steps when pushed past its soles.

The robot stands with :class:`wbc.biped_walker.BipedWalker` and no footsteps
(its DCM feedback, both soles 6-D contacts) and a
:class:`~wbc.locomotion.step_recovery.StepRecoveryPolicy`: when the measured
capture point leaves the soles, the foot on its side shifts its weight off,
swings to the predicted capture point (clipped to reach, no crossing), and
the other foot closes beside it. The plant, the push and the feet's
measurements are :mod:`wbc.apps.walk`'s. The sweep finds, per push direction,
the largest push survived with and without stepping, against the LIP's
no-step bound.
"""

from __future__ import annotations

import csv
import os
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc.apps.balance import directed_push, lip_impulse_bound, load
from wbc.apps.runner import Hook, Runner
from wbc.apps.walk import Measurements, WalkerDriver, simulate
from wbc.balance_stack import MU
from wbc.biped_walker import COP_MARGIN_M, BipedWalker
from wbc.exceptions import TaskDefinitionError
from wbc.locomotion import ContactState, StepLimits
from wbc.locomotion.step_recovery import StepRecoveryPolicy

if TYPE_CHECKING:
    from wbc.apps.balance import Scenario
    from wbc.robot import Robot

#: The recovery step's reach in the stance sole's frame: forward/back [m], and how much wider than the stance [m].
RECOVERY_STEP_LENGTH_M, RECOVERY_WIDENING_M = 0.45, 0.2
#: The weight's shift off the stepping sole and its swing [s]; the capture point's margin inside the soles [m].
SHIFT_S, SWING_S, MARGIN_M, OFFSET_M = 0.05, 0.25, 0.0, 0.03
#: How much lower the CoM is held once stepping [m].
CROUCH_M = 0.06
#: A recovery step this soon after the last one's touchdown is the other foot's [s] (see StepRecoveryPolicy).
ALTERNATE_S = 1.0


def recovery_walker(robot: Robot) -> BipedWalker:
    """The standing G1 with step recovery (no footsteps until the capture point leaves the soles)."""
    walker = BipedWalker(robot, footsteps=())
    c = walker.contacts[0]
    w = walker.limits.foot_separation
    limits = StepLimits(foot_separation=w, max_step_length=RECOVERY_STEP_LENGTH_M, max_lateral_step=RECOVERY_WIDENING_M,
                        max_yaw_step=0.0, min_gap=walker.limits.min_gap)
    m = COP_MARGIN_M  # the soles as the DCM feedback's CoP clip sees them
    walker.recovery = StepRecoveryPolicy(walker.omega, limits, c.half_length - m, c.half_width - m, margin=MARGIN_M,
                                         shift_time=SHIFT_S, swing_time=SWING_S, offset=OFFSET_M,
                                         landing_time=walker.ramp_time, crouch=CROUCH_M,
                                         alternate_within=ALTERNATE_S)
    return walker


@dataclass
class StepLog(Hook):
    """Per step: base, tilt, CoM and its target, each sole's point and state, the QP's and MuJoCo's forces."""

    driver: WalkerDriver
    t: list[float] = field(default_factory=list)
    base: list[np.ndarray] = field(default_factory=list)
    tilt: list[float] = field(default_factory=list)
    com: list[np.ndarray] = field(default_factory=list)
    com_target: list[np.ndarray] = field(default_factory=list)
    dcm: list[np.ndarray] = field(default_factory=list)
    points: list[np.ndarray] = field(default_factory=list)
    states: list[list[str]] = field(default_factory=list)
    scales: list[np.ndarray] = field(default_factory=list)
    qp_forces: list[np.ndarray] = field(default_factory=list)
    mj_forces: list[np.ndarray] = field(default_factory=list)
    tau: list[np.ndarray] = field(default_factory=list)
    joints: list[np.ndarray] = field(default_factory=list)
    step_us: list[float] = field(default_factory=list)

    def after(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
              compute_us: float) -> None:
        """Record the step."""
        walk = self.driver.last
        if walk is None:
            return
        walker = self.driver.walker
        R = runner.robot.base_rotation(q)
        self.t.append(t)
        self.base.append(q[:3].copy())
        self.tilt.append(float(np.degrees(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))))
        state = walker.controller.last_state
        self.com.append(state.com.copy() if state is not None else np.full(3, np.nan))
        self.com_target.append(walk.com_target)
        self.dcm.append(walk.dcm)  # type: ignore[attr-defined]
        self.points.append(walk.swing_positions)
        self.states.append([s.value for s in walk.events.state])
        self.scales.append(np.asarray(walk.events.force_scale).copy())
        forces = np.full((len(walker.contacts), 3), np.nan)
        for i, contact in enumerate(walker.contacts):
            if contact.name in walk.result.forces:
                forces[i] = walk.result.forces[contact.name][:3]
        self.qp_forces.append(forces)
        self.mj_forces.append(runner.sim.foot_forces())
        self.tau.append(tau.copy())
        self.joints.append(q[7:].copy())
        self.step_us.append(compute_us)


def run_stepping(scenario: Scenario, log: str | None = None, video: str | None = None,
                 fps: float = 25.0) -> tuple[dict[str, Any], StepLog]:
    """Run a ``wbc balance --step-recovery`` scenario; return the figures (the balance keys, ``steps_taken``) and log.

    Raises:
        TaskDefinitionError: Not the G1, or a push body or task this mode does not take.
    """
    if scenario.robot != "g1":
        msg = f"step recovery here is the G1's (a biped's step), got robot {scenario.robot!r}"
        raise TaskDefinitionError(msg)
    if scenario.task is not None:
        msg = f"step recovery stands on the biped walker's stack: no --task, got {scenario.task!r}"
        raise TaskDefinitionError(msg)
    robot = load(scenario.robot)
    walker = recovery_walker(robot)
    measurements = Measurements(robot, [c.offset for c in walker.contacts])
    driver = WalkerDriver(walker, measurements)  # type: ignore[arg-type]
    figures = StepLog(driver)
    push = directed_push(scenario.push_force, scenario.push_direction, scenario.push_body or robot.base_frame, scenario.push_start,
                          scenario.push_duration)
    hooks: list[Hook] = [push, measurements, figures]
    runner, frames = simulate(robot, driver, hooks, scenario.duration, video, fps)
    summary = summarise_stepping(robot, walker, figures)
    if log is not None:
        np.savez_compressed(log, **{name: np.array(getattr(figures, name)) for name in (
            "t", "base", "tilt", "com", "com_target", "dcm", "points", "states", "scales", "qp_forces", "mj_forces",
            "tau", "joints", "step_us")})
    if frames is not None and video is not None:
        from wbc.apps.balance import render_balance_video

        text = f"{scenario.push_force:g} N for {scenario.push_duration:g} s" if scenario.push_force > 0.0 else "no push"
        render_balance_video(robot, frames, push, video, f"g1, contact QP, step recovery, {text}")
    return summary, figures


def summarise_stepping(robot: Robot, walker: BipedWalker, log: StepLog) -> dict[str, Any]:
    """The ``wbc balance --json`` keys of a stepping run (slip over each sole's stance), ``steps_taken``,
    ``recovery_steps`` (side, x, y of each), ``final_com_speed_mps`` (the CoM's mean horizontal speed over the last 0.1 s)."""
    t, base = np.array(log.t), np.array(log.base)
    states, scales = np.array(log.states), np.array(log.scales)
    points, qp, mj = np.array(log.points), np.array(log.qp_forces), np.array(log.mj_forces)
    tau, joints = np.array(log.tau), np.array(log.joints)
    com_err = np.linalg.norm(np.array(log.com) - np.array(log.com_target), axis=1)
    fell = bool(np.any(base[:, 2] < 0.5 * base[0, 2]) or np.any(np.array(log.tilt) > 60.0))
    full = (states == ContactState.STANCE.value) & (scales >= 1.0)
    slip = 0.0
    for i in range(points.shape[1]):
        start = None
        for k in range(len(t)):
            if full[k, i]:
                start = points[k, i, :2] if start is None else start
                slip = max(slip, float(np.linalg.norm(points[k, i, :2] - start)))
            else:
                start = None
    normal = qp[:, :, 2]
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = np.linalg.norm(qp[:, :, :2], axis=2) / (MU * normal)
    ratio = np.where(normal > 0.5, ratio, np.nan)
    worst = np.unravel_index(int(np.argmax(np.abs(tau) / robot.tau_max)), tau.shape)
    violation = np.maximum(joints - robot.q_upper, robot.q_lower - joints)
    us = np.array(log.step_us)
    out = np.flatnonzero(com_err > 0.005)
    recovery = 0.0 if not out.size else (None if out[-1] == len(t) - 1 else float(t[out[-1] + 1]))
    gap = np.where(full, qp[:, :, 2] - mj[:, :, 2], np.nan)
    com = np.array(log.com)
    tail = t >= t[-1] - 0.1  # the last 0.1 s: at rest in its stance again?
    final_speed = float(np.linalg.norm(com[tail][-1, :2] - com[tail][0, :2]) / max(np.ptp(t[tail]), 1e-9))
    return {
        "robot": robot.name,
        "fell": fell,
        "steps_taken": int(walker.steps_taken),
        "recovery_steps": [[s.side.value, s.x, s.y] for s in walker.recovery_steps],
        "max_base_disp_m": float(np.max(np.linalg.norm(base - base[0], axis=1))),
        "final_com_speed_mps": final_speed,
        "com_err_rms_m": float(np.sqrt(np.nanmean(com_err**2))),
        "com_recovery_s": recovery,
        "max_foot_slip_m": slip,
        "min_normal_force_n": float(np.nanmin(np.where(full, normal, np.nan))) if full.any() else None,
        "max_friction_ratio": float(np.nanmax(ratio)) if np.isfinite(ratio).any() else 0.0,
        "max_abs_tau_nm": float(np.abs(tau[worst])),
        "tau_limit_nm": float(robot.tau_max[worst[1]]),
        "joint_limit_violation_rad": float(max(0.0, np.max(violation))),
        "qp_failures": int(walker.controller.qp_failures),
        "step_us_p50": float(np.percentile(us, 50)),
        "step_us_p99": float(np.percentile(us, 99)),
        "qp_mujoco_normal_gap_rms_n": float(np.sqrt(np.nanmean(gap**2))) if np.isfinite(gap).any() else None,
    }


#: The sweep's push directions (world), by name: frontal, backward, lateral.
SWEEP_DIRECTIONS = {"forward": (1.0, 0.0, 0.0), "backward": (-1.0, 0.0, 0.0), "lateral": (0.0, 1.0, 0.0)}


def sweep_stepping(forces: list[float], durations: list[float], run_s: float, push_start: float,
                   directions: dict[str, tuple[float, float, float]] | None = None) -> list[dict[str, Any]]:
    """Per direction, duration and mode (standing as today, stepping) the pushes in rising force, up to the first fall.

    Each row: direction, mode, push force [N], duration [s], impulse [N·s], fell, steps_taken.
    """
    from wbc.apps.balance import Scenario, run

    rows: list[dict[str, Any]] = []
    for name, direction in (directions or SWEEP_DIRECTIONS).items():
        for stepping in (False, True):
            for duration in durations:
                for force in sorted(forces):
                    scenario = Scenario(robot="g1", duration=run_s, push_force=force, push_duration=duration,
                                        push_direction=direction, push_start=push_start)
                    figures = run_stepping(scenario)[0] if stepping else run(scenario)[0]
                    rows.append({"direction": name, "stepping": stepping, "push_force_n": force,
                                 "push_duration_s": duration, "impulse_ns": force * duration, "fell": figures["fell"],
                                 "steps_taken": figures["steps_taken"]})
                    if figures["fell"]:
                        break
    return rows


def largest_survived(rows: list[dict[str, Any]], direction: str, stepping: bool) -> float:
    """The largest impulse survived [N·s] in ``direction`` with or without stepping (0 if none)."""
    return max((r["impulse_ns"] for r in rows if r["direction"] == direction and r["stepping"] is stepping
                and not r["fell"]), default=0.0)


def write_stepping_sweep(rows: list[dict[str, Any]], folder: str,
                         directions: dict[str, tuple[float, float, float]] | None = None) -> tuple[str, str]:
    """``sweep.csv`` and ``sweep.png``: per direction the largest impulse survived with and without a step, the LIP bound."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    directions = directions or SWEEP_DIRECTIONS
    os.makedirs(folder, exist_ok=True)
    csv_path, png_path = os.path.join(folder, "sweep.csv"), os.path.join(folder, "sweep.png")
    with open(csv_path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    robot = load("g1")
    names = [n for n in directions if any(r["direction"] == n for r in rows)]
    bounds = [lip_impulse_bound(robot, np.array(directions[n]))[0] for n in names]
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(7.0, 4.6))
    standing = [largest_survived(rows, n, False) for n in names]
    stepping = [largest_survived(rows, n, True) for n in names]
    ax.bar(x - 0.2, standing, 0.4, color="C0", label="survived standing (no step, the balance stack)")
    ax.bar(x + 0.2, stepping, 0.4, color="C2", label="survived with --step-recovery")
    ax.hlines(bounds, x - 0.45, x + 0.45, colors="k", linestyles="--", zorder=3, label="LIP no-step bound M ω h")
    for i, (a, b, lip) in enumerate(zip(standing, stepping, bounds, strict=True)):
        ax.annotate(f"{a / lip:.2f}x", (i - 0.2, a), ha="center", va="bottom", fontsize=8)
        ax.annotate(f"{b / lip:.2f}x", (i + 0.2, b), ha="center", va="bottom", fontsize=8)
    tested = sorted({(r["push_force_n"], r["push_duration_s"]) for r in rows})
    ax.set_xticks(x, names)
    ax.set_xlabel("push direction on the pelvis")
    ax.set_ylabel("largest impulse survived, force x duration [N·s]")
    ax.set_title(f"G1: pushes survived with and without a recovery step\n(forces {min(f for f, _ in tested):g}-"
                 f"{max(f for f, _ in tested):g} N, durations {', '.join(f'{d:g}' for d in sorted({d for _, d in tested}))} s; "
                 "labels: ratio to the LIP bound)", fontsize=10)
    ax.set_ylim(0.0, 1.35 * max([*standing, *stepping, *bounds]))
    ax.legend(fontsize=8, loc="upper left")
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)
    return csv_path, png_path

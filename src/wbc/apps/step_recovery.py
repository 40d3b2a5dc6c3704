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
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc.apps.balance import BalanceSettings, lip_impulse_bound, load
from wbc.apps.biped_walk import BipedColumns
from wbc.apps.g1_recovery import (ALTERNATE_S, CMP_WIDTH_M, CROUCH_M, HOLD_WIDTH_M, LATERAL_GAP_M,  # noqa: F401
                                  LATERAL_SWING_S, MARGIN_M, OFFSET_M, RECOVERY_STEP_LENGTH_M, RECOVERY_WIDENING_M,
                                  SHIFT_S, SWING_S, recovery_policy)
from wbc.apps.runner import Hook
from wbc.apps.scenario import PushHook
from wbc.apps.walk import Measurements, WalkerDriver, WalkLog, friction_ratios, simulate, stance_slip
from wbc.biped_walker import BipedWalker
from wbc.exceptions import TaskDefinitionError
from wbc.locomotion import ContactState

if TYPE_CHECKING:
    from wbc.apps.scenario import Scenario
    from wbc.robot import Robot

def recovery_walker(robot: Robot) -> BipedWalker:
    """The standing G1 with step recovery (no footsteps until the capture point leaves the soles)."""
    walker = BipedWalker(robot, footsteps=())
    walker.recovery = recovery_policy(walker, RECOVERY_WIDENING_M, SWING_S)  # (this module's: the probe sets them)
    return walker


class StepLog(WalkLog):
    """A stepping run's :class:`wbc.apps.log.Log`: the walk's columns (:class:`wbc.apps.walk.WalkLog`) and the DCM's.

    Per step: base, tilt, CoM and its target, the measured DCM, each sole's point and state, the QP's and
    MuJoCo's forces (the biped's columns, :class:`wbc.apps.biped_walk.BipedColumns`).
    """

    def __init__(self, driver: WalkerDriver) -> None:
        super().__init__(driver, BipedColumns(driver))


#: The columns of a stepping run's ``.npz`` log, in order.
SAVED = ("t", "base", "tilt", "com", "com_target", "dcm", "points", "states", "scales", "qp_forces", "mj_forces",
         "tau", "joints", "step_us")


def run_stepping(scenario: Scenario, log: str | None = None, video: str | None = None,
                 fps: float = 25.0) -> tuple[dict[str, Any], StepLog]:
    """Run a ``wbc balance --step-recovery`` scenario; return the figures (the balance keys, ``steps_taken``) and log.

    Raises:
        TaskDefinitionError: Not the G1, or a push body or task this mode does not take.
    """
    if scenario.robot != "g1":
        msg = f"step recovery here is the G1's (a biped's step), got robot {scenario.robot!r}"
        raise TaskDefinitionError(msg)
    settings = scenario.settings_of(BalanceSettings, "wbc balance --step-recovery")
    if settings.task is not None:
        msg = f"step recovery stands on the biped walker's stack: no --task, got {settings.task!r}"
        raise TaskDefinitionError(msg)
    robot = load(scenario.robot)
    walker = recovery_walker(robot)
    measurements = Measurements(robot, [c.offset for c in walker.contacts])
    driver = WalkerDriver(walker, measurements)  # type: ignore[arg-type]
    figures = StepLog(driver)
    push = PushHook(scenario.push)
    hooks: list[Hook] = [push, measurements, figures]
    runner, frames = simulate(robot, driver, hooks, scenario.duration, video, fps, scenario.q0)
    summary = summarise_stepping(robot, walker, figures)
    if log is not None:
        figures.save(log, SAVED)
    if frames is not None and video is not None:
        from wbc.apps.balance import render_balance_video

        text = f"{scenario.push_force:g} N for {scenario.push_duration:g} s" if scenario.push_force > 0.0 else "no push"
        render_balance_video(robot, frames, push, video, f"g1, contact QP, step recovery, {text}")
    return summary, figures


def summarise_stepping(robot: Robot, walker: BipedWalker, log: StepLog) -> dict[str, Any]:
    """The ``wbc balance --json`` keys of a stepping run (slip over each sole's stance), ``steps_taken``,
    ``recovery_steps`` (side, x, y of each), ``final_com_speed_mps`` (the CoM's mean horizontal speed over the last 0.1 s)."""
    t, base, states, scales = log.array("t"), log.array("base"), log.array("states"), log.array("scales")
    points, qp, mj = log.array("points"), log.array("qp_forces"), log.array("mj_forces")
    tau, joints = log.array("tau"), log.array("joints")
    com_err = np.linalg.norm(log.array("com") - log.array("com_target"), axis=1)
    fell = bool(np.any(base[:, 2] < 0.5 * base[0, 2]) or np.any(log.array("tilt") > 60.0))
    full = (states == ContactState.STANCE.value) & (scales >= 1.0)
    slip = stance_slip(points, full)
    normal = qp[:, :, 2]
    ratio = friction_ratios(qp)
    worst = np.unravel_index(int(np.argmax(np.abs(tau) / robot.tau_max)), tau.shape)
    violation = np.maximum(joints - robot.q_upper, robot.q_lower - joints)
    us = log.array("step_us")
    out = np.flatnonzero(com_err > 0.005)
    recovery = 0.0 if not out.size else (None if out[-1] == len(t) - 1 else float(t[out[-1] + 1]))
    gap = np.where(full, qp[:, :, 2] - mj[:, :, 2], np.nan)
    com = log.array("com")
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
    from wbc.apps.balance import balance_scenario, run

    rows: list[dict[str, Any]] = []
    for name, direction in (directions or SWEEP_DIRECTIONS).items():
        for stepping in (False, True):
            for duration in durations:
                for force in sorted(forces):
                    scenario = balance_scenario(robot="g1", duration=run_s, push_force=force, push_duration=duration,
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

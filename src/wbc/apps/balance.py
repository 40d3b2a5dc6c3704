"""Balance scenarios for the floating-base robots: stand, take a push, report the figures (``wbc balance``).

The controller is the library's :class:`wbc.QPController` on the stack
:func:`wbc.balance_stack.balance_controller` builds (the registry's legged
entries); the plant is the robot's MuJoCo model (:class:`wbc.apps.sim.MujocoSim`,
the same plant as the arm's), stepped by the one simulation loop
(:class:`wbc.apps.runner.Runner`) with two hooks: the push
(:class:`wbc.apps.scenario.PushHook`), and the figures
(:class:`wbc.apps.balance_scenario.BalanceLog`). The pictures are in
:mod:`wbc.apps.balance_plots`, the sweep's bounds and figure in
:mod:`wbc.apps.balance_sweep`.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

import wbc
from wbc.apps.balance_plots import (  # noqa: F401 - re-exported
    VIDEO_ARROW_M_PER_N,
    Frames,
    render_balance_video,
    write_force_figure,
)
from wbc.apps.balance_scenario import (  # noqa: F401 - re-exported: the scenario is part of wbc.apps.balance
    QUIET_AFTER_PUSH_S,
    QUIET_SETTLE_S,
    BalanceColumns,
    BalanceLog,
    BalanceSettings,
    Scenario,
    balance_scenario,
    force_agreement,
    quiet_steps,
)
from wbc.apps.balance_sweep import SLID_M, lip_force_bound, lip_impulse_bound, write_sweep  # noqa: F401
from wbc.apps.runner import Hook, Runner
from wbc.apps.scenario import Push as PushSpec
from wbc.apps.scenario import PushHook
from wbc.apps.scenario import Scenario as AppScenario
from wbc.apps.scenario import directed_push as push_along
from wbc.apps.sim import MujocoSim
from wbc.balance_stack import (  # noqa: F401 - the balance stack's constants, re-exported for old imports
    COM_INTEGRAL,
    COM_STIFFNESS,
    CONTACT_KD,
    CONTACT_KP,
    G1_HAND,
    MIN_NORMAL_FORCE,
    MOMENTUM_DAMPING,
    MU,
    SOLVER,
    balance_controller,
)
from wbc.exceptions import TaskDefinitionError
from wbc.qp_controller import QPController
from wbc.robots.legged import G1_KNEE, stance  # noqa: F401 - re-exported for old imports
from wbc.tasks.com_task import CoMTask
from wbc.tasks.frame_position_task import FramePositionTask

if TYPE_CHECKING:
    from wbc.robot import Robot

#: The robots ``wbc balance`` knows.
ROBOTS = ("go2", "g1")

#: Back within this distance of its target, the centre of mass has recovered [m].
RECOVERED_M = 0.005

#: How far ahead the G1's hand reaches in the reach scenario [m].
REACH_AHEAD_M = 0.2

#: The legged robots' plant: the one MuJoCo plant (the old name, for old imports).
LeggedSim = MujocoSim


def load(name: str) -> Robot:
    """The robot ``name`` (``go2`` or ``g1``).

    Raises:
        TaskDefinitionError: Another name.
    """
    if name not in ROBOTS:
        msg = f"robot must be one of {list(ROBOTS)}, got {name!r}"
        raise TaskDefinitionError(msg)
    return wbc.go2() if name == "go2" else wbc.g1()


def legged_push(force: np.ndarray, body: str, start: float, duration: float) -> PushHook:
    """The push hook of a constant world-frame ``force`` [N] on ``body`` from ``start`` for ``duration`` [s]."""
    return PushHook(PushSpec(force=force, start=start, duration=duration, body=body))


def directed_push(magnitude: float, direction: Any, body: str, start: float, duration: float) -> PushHook:
    """The push hook of :func:`wbc.apps.scenario.directed_push`: ``magnitude`` [N] along ``direction`` (normalised)."""
    return PushHook(push_along(magnitude, direction, start, duration, body))


#: The old name of :func:`legged_push` (the walking scenarios and the peers' benchmark use it).
Push = legged_push


def run(scenario: AppScenario, log: str | None = None, video: str | None = None,
        fps: float = 25.0, figure: str | None = None) -> tuple[dict[str, Any], BalanceLog]:
    """Run ``scenario``; return the figures (the ``wbc balance --json`` keys) and the log.

    With ``video`` (``.mp4`` or ``.gif``) the run is rendered offscreen afterwards, ``fps``
    frames per second of simulated time. With ``figure`` (``.png``, ``.svg`` or ``.pdf``) the
    QP's and MuJoCo's foot forces are plotted against time (:func:`write_force_figure`).

    Raises:
        TaskDefinitionError: A bad setting (unknown robot or body, a zero push direction, ...).
    """
    settings = scenario.settings_of(BalanceSettings, "wbc balance")
    robot = load(scenario.robot)
    controller = balance_controller(robot, reach=settings.task == "reach", solver=settings.solver,
                                    momentum=settings.task == "momentum")
    for name in settings.contacts_off:
        controller.set_contact_active(name, False)
    tasks = list(controller.stack.tasks)
    com_task = next(t for t in tasks if isinstance(t, CoMTask))
    hand_task = next((t for t in tasks if isinstance(t, FramePositionTask)), None)
    sim = MujocoSim(robot, scenario.q0)
    figures = BalanceLog(controller, com_task, hand_task)
    push = PushHook(scenario.push)
    hooks: list[Hook] = [push, figures]
    if hand_task is not None:
        hooks.insert(0, Reach(hand_task))
    frames = Frames(fps) if video is not None else None
    if frames is not None:
        hooks.append(frames)
    driver: Any = controller
    if scenario.faults is not None:
        driver, hooks, sim = scenario.faults.apply(robot, controller, hooks, scenario.q0)
    runner = Runner(robot, driver, hooks, sim=sim)
    runner.run(runner.steps_for(scenario.duration))
    if log is not None:
        figures.write_csv(log, robot.feet)
    if figure is not None:
        write_force_figure(robot, figures, scenario, figure)
    if frames is not None:
        push_text = (f"{scenario.push_force:g} N for {scenario.push_duration:g} s" if scenario.push_force > 0.0
                     else "no push")
        render_balance_video(robot, frames, push, video, f"{robot.name}, contact QP, {push_text}")  # type: ignore[arg-type]
    summary = summarise(robot, controller, figures, scenario, support_lost_at=runner.support_lost_at)
    if scenario.faults is not None:
        summary.update(scenario.faults.report(runner.hooks))
    return summary, figures


class Reach(Hook):
    """Move the hand's target :data:`REACH_AHEAD_M` ahead of where it starts, smoothly over the first second."""

    def __init__(self, task: FramePositionTask) -> None:
        self.task = task
        self.start_position: np.ndarray | None = None

    def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Set the target of this step."""
        if self.start_position is None:
            model = runner.robot.pin_model
            data = model.createData()
            pin.framesForwardKinematics(model, data, q)
            self.start_position = data.oMf[self.task.frame_id].translation.copy()
        s = min(t / 1.0, 1.0)
        blend = s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)  # minimum jerk
        self.task.set_target(self.start_position + blend * np.array([REACH_AHEAD_M, 0.0, 0.0]))


def summarise(robot: Robot, controller: QPController, log: BalanceLog,
              scenario: AppScenario, support_lost_at: float | None = None) -> dict[str, Any]:
    """The run's figures (the ``wbc balance --json`` keys); ``support_lost_at``: the runner's [s]."""
    base, feet, qp, tau = log.array("base"), log.array("feet"), log.array("qp_forces"), log.array("tau")
    joints, t, com_err = log.array("joints"), log.array("t"), log.array("com_err")
    normal = qp[:, :, 2]
    tangential = np.linalg.norm(qp[:, :, :2], axis=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = tangential / (MU * normal)
    worst = np.unravel_index(int(np.argmax(np.abs(tau) / robot.tau_max)), tau.shape)
    fell = bool(np.any(base[:, 2] < 0.5 * base[0, 2]) or np.any(log.array("tilt") > 60.0))
    push_end = scenario.push.end if scenario.push_force > 0.0 else 0.0
    after = t >= push_end
    out = np.flatnonzero(after & ~(com_err <= RECOVERED_M))
    if not out.size:
        recovery: float | None = 0.0
    elif out[-1] == len(t) - 1:
        recovery = None  # not back at the end of the run
    else:
        recovery = float(t[out[-1] + 1] - push_end)
    violation = np.maximum(joints - robot.q_upper, robot.q_lower - joints)
    us = log.array("step_us")
    return {
        "robot": robot.name,
        "fell": fell,
        "max_base_disp_m": float(np.max(np.linalg.norm(base - base[0], axis=1))),
        "com_err_rms_m": float(np.sqrt(np.nanmean(com_err**2))),
        "com_recovery_s": recovery,
        "max_foot_slip_m": float(np.max(np.linalg.norm(feet[:, :, :2] - feet[0, :, :2], axis=2))),
        "min_normal_force_n": float(np.nanmin(normal)),
        "max_friction_ratio": float(np.nanmax(ratio)),
        "max_abs_tau_nm": float(np.abs(tau[worst])),
        "tau_limit_nm": float(robot.tau_max[worst[1]]),
        "joint_limit_violation_rad": float(max(0.0, np.max(violation))),
        "qp_failures": int(controller.qp_failures),
        "steps_taken": 0,
        "step_us_p50": float(np.percentile(us, 50)),
        "step_us_p99": float(np.percentile(us, 99)),
        **force_agreement(log, scenario),
        "support_lost_at_s": support_lost_at,
    }


def sweep(robot_name: str, direction: tuple[float, float, float], forces: list[float], durations: list[float],
          run_s: float = 2.5, push_start: float = 1.0) -> list[dict[str, Any]]:
    """One run per push force and duration; each row the push, the impulse and the run's figures."""
    rows = []
    for duration in durations:
        for force in forces:
            figures, _ = run(balance_scenario(robot=robot_name, duration=run_s, push_force=force, push_duration=duration,
                                      push_direction=direction, push_start=push_start))
            rows.append({"push_force_n": force, "push_duration_s": duration, "impulse_ns": force * duration,
                         **figures})
    return rows


"""Balance scenarios for the floating-base robots: stand, take a push, report the figures (``wbc balance``).

The controller is the library's :class:`wbc.QPController` on the stack
:func:`wbc.balance_stack.balance_controller` builds (the registry's legged entries); the plant is the robot's
MuJoCo model (:class:`LeggedSim`), stepped by the one simulation loop
(:class:`wbc.apps.runner.Runner`) with two hooks: the push, and the
figures (:class:`BalanceLog`).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
import pinocchio as pin

import wbc
from wbc._validation import vector
from wbc.apps.runner import Hook, Runner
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
from wbc.contacts import foot_contacts
from wbc.exceptions import TaskDefinitionError
from wbc.qp_controller import QPController
from wbc.robots.legged import G1_KNEE, stance  # noqa: F401 - re-exported for old imports
from wbc.tasks.com_task import CoMTask
from wbc.tasks.frame_position_task import FramePositionTask

if TYPE_CHECKING:
    from wbc.robot import Robot

#: The robots ``wbc balance`` knows.
ROBOTS = ("go2", "g1")

#: A foot that moved this far in a run slid, in the sweep's figure [m] (the issue's bound on a push's slip).
SLID_M = 0.02

#: Back within this distance of its target, the centre of mass has recovered [m].
RECOVERED_M = 0.005

#: The steps the QP's and MuJoCo's foot forces are compared on (the quiet steps): from
#: :data:`QUIET_SETTLE_S` on (the first steps land the robot on MuJoCo's soft floor) and out of the
#: push and the :data:`QUIET_AFTER_PUSH_S` after it [s].
QUIET_SETTLE_S = 0.1
QUIET_AFTER_PUSH_S = 0.5

#: How far ahead the G1's hand reaches in the reach scenario [m].
REACH_AHEAD_M = 0.2


def load(name: str) -> Robot:
    """The robot ``name`` (``go2`` or ``g1``).

    Raises:
        TaskDefinitionError: Another name.
    """
    if name not in ROBOTS:
        msg = f"robot must be one of {list(ROBOTS)}, got {name!r}"
        raise TaskDefinitionError(msg)
    return wbc.go2() if name == "go2" else wbc.g1()


class LeggedSim:
    """The MuJoCo plant of a floating-base robot, in Pinocchio's coordinates, with a push on one body.

    Args:
        robot: The robot.
        q0: Start configuration (Pinocchio's); default :func:`stance`.
    """

    def __init__(self, robot: Robot, q0: np.ndarray | None = None) -> None:
        self.robot = robot
        self.model = robot.mj_model
        self.data = mujoco.MjData(self.model)
        self._push_body = -1
        self._push_force = np.zeros(3)
        self._feet = [self.model.body(f).id for f in robot.feet]
        self.reset(stance(robot) if q0 is None else q0)

    @property
    def timestep(self) -> float:
        """Simulation step [s]."""
        return float(self.model.opt.timestep)

    def reset(self, q0: np.ndarray) -> None:
        """Back to ``q0`` at rest, time 0."""
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[:], self.data.qvel[:] = self.robot.to_mujoco(q0, np.zeros(self.robot.nv))
        mujoco.mj_forward(self.model, self.data)

    def observe(self) -> tuple[np.ndarray, np.ndarray]:
        """Positions and velocities computed (``mj_step1``); Pinocchio's ``(q, v)``."""
        mujoco.mj_step1(self.model, self.data)
        return self.robot.from_mujoco(self.data.qpos, self.data.qvel)

    def set_push(self, force: Any, body: str) -> None:
        """Push ``body`` with a world-frame ``force`` [N] at its centre of mass while asked.

        Raises:
            TaskDefinitionError: Unknown body (the message lists the bodies).
        """
        names = [self.model.body(i).name for i in range(1, self.model.nbody)]
        if body not in names:
            msg = f"body {body!r} not in the robot; bodies: {', '.join(names)}"
            raise TaskDefinitionError(msg)
        self._push_body = self.model.body(body).id
        self._push_force = vector("force", force, 3)

    def step(self, tau: np.ndarray, push: bool = False, xfrc: np.ndarray | None = None) -> None:
        """Apply the torques (the motors clip them) and the push if asked; finish the step (``mj_step2``)."""
        d = self.data
        d.ctrl[:] = tau
        d.xfrc_applied[:] = 0.0 if xfrc is None else xfrc
        if push and self._push_body >= 0:
            d.xfrc_applied[self._push_body, :3] += self._push_force
        mujoco.mj_step2(self.model, d)

    def foot_positions(self) -> np.ndarray:
        """The feet's positions (their links' origins) in the world, ``(n_feet, 3)`` [m]."""
        return self.data.xpos[self._feet].copy()

    def foot_forces(self) -> np.ndarray:
        """The floor's force on each foot, world axes, of the step just taken (``mj_contactForce``), ``(n_feet, 3)`` [N]."""
        return self.foot_wrenches(self.foot_positions())[:, :3]

    def foot_wrenches(self, points: np.ndarray) -> np.ndarray:
        """The floor's wrench on each foot about ``points`` (``(n_feet, 3)``, world) of the step just taken, ``(n_feet, 6)``.

        Force then moment, world axes [N, N·m]: every contact's force (``mj_contactForce``) and its
        moment about the foot's point, so a sole's centre of pressure can be compared with the QP's.
        """
        m, d = self.model, self.data
        out = np.zeros((len(self._feet), 6))
        wrench = np.zeros(6)
        for i in range(d.ncon):
            contact = d.contact[i]
            mujoco.mj_contactForce(m, d, i, wrench)  # on geom2 from geom1, in the contact frame
            world = contact.frame.reshape(3, 3).T @ wrench[:3]
            b1, b2 = m.geom_bodyid[contact.geom1], m.geom_bodyid[contact.geom2]
            if b1 == 0 and b2 in self._feet:
                foot, f = self._feet.index(b2), world
            elif b2 == 0 and b1 in self._feet:
                foot, f = self._feet.index(b1), -world
            else:
                continue
            out[foot, :3] += f
            out[foot, 3:] += np.cross(contact.pos - points[foot], f)
        return out


class Push(Hook):
    """A constant force on one body from ``start`` for ``duration`` seconds."""

    def __init__(self, force: np.ndarray, body: str, start: float, duration: float) -> None:
        self.force, self.body, self.start_s, self.duration = force, body, start, duration

    def start(self, runner: Runner) -> None:
        """Set the push on the plant."""
        runner.sim.set_push(self.force, self.body)

    def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Arm the push inside its window."""
        runner.push_active = self.duration > 0.0 and self.start_s <= t < self.start_s + self.duration - 1e-12


@dataclass
class BalanceLog(Hook):
    """The run's figures, step by step: the base, the centre of mass, the feet, both sides' forces, timing."""

    controller: QPController
    com_task: CoMTask
    hand_task: FramePositionTask | None = None
    t: list[float] = field(default_factory=list)
    base: list[np.ndarray] = field(default_factory=list)
    tilt: list[float] = field(default_factory=list)
    com_err: list[float] = field(default_factory=list)
    com: list[np.ndarray] = field(default_factory=list)
    feet: list[np.ndarray] = field(default_factory=list)
    qp_forces: list[np.ndarray] = field(default_factory=list)
    mj_forces: list[np.ndarray] = field(default_factory=list)
    tau: list[np.ndarray] = field(default_factory=list)
    joints: list[np.ndarray] = field(default_factory=list)
    step_us: list[float] = field(default_factory=list)
    hand_err: list[float] = field(default_factory=list)
    #: Each foot's wrench, world axes, about its contact point (a sole's centre) [N, N·m]: the QP's
    #: (a point contact's moment NaN) and MuJoCo's, on the same steps.
    qp_wrenches: list[np.ndarray] = field(default_factory=list)
    mj_wrenches: list[np.ndarray] = field(default_factory=list)
    #: Each sole's centre of pressure in its frame ``(n_feet, 2)`` [m] (NaN for a point foot): the QP's and MuJoCo's.
    qp_cop: list[np.ndarray] = field(default_factory=list)
    mj_cop: list[np.ndarray] = field(default_factory=list)

    def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Record the feet where they are at this step."""
        self.feet.append(runner.sim.foot_positions())

    def after(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
              compute_us: float) -> None:
        """Record the step."""
        c = self.controller
        state = c.last_state
        self.t.append(t)
        self.base.append(q[:3].copy())
        R = runner.robot.base_rotation(q)
        self.tilt.append(float(np.degrees(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))))
        target = self.com_task.target
        self.com.append(state.com.copy() if state is not None else np.full(3, np.nan))
        self.com_err.append(float(np.linalg.norm(state.com - target)) if state is not None and target is not None
                            else math.nan)
        forces = np.full((len(c.contacts), 3), np.nan)
        for i, contact in enumerate(c.contacts):
            if contact.name in c.forces:
                forces[i] = c.forces[contact.name][:3]
        self.qp_forces.append(forces)
        self.mj_forces.append(runner.sim.foot_forces())
        self._record_wrenches(runner, state)
        self.tau.append(tau.copy())
        self.joints.append(q[7:].copy())
        self.step_us.append(compute_us)
        if self.hand_task is not None and state is not None and self.hand_task.target is not None:
            self.hand_err.append(float(np.linalg.norm(self.hand_task.position(state) - self.hand_task.target)))

    def _record_wrenches(self, runner: Runner, state: Any) -> None:
        """Both sides' wrenches about each contact's point, and the soles' centres of pressure."""
        c = self.controller
        n = len(c.contacts)
        qp, cop_qp, cop_mj = np.full((n, 6), np.nan), np.full((n, 2), np.nan), np.full((n, 2), np.nan)
        points = np.full((n, 3), np.nan)
        if state is not None:
            for i, contact in enumerate(c.contacts):
                points[i] = contact.point(state.model, state.data)[0]
        mj = runner.sim.foot_wrenches(np.nan_to_num(points))
        for i, contact in enumerate(c.contacts):
            f = c.forces.get(contact.name)
            if f is not None:
                qp[i, : f.shape[0]] = f
            if contact.size == 6:
                if f is not None:
                    cop_qp[i] = contact.centre_of_pressure(f)  # type: ignore[attr-defined]
                cop_mj[i] = contact.centre_of_pressure(mj[i])  # type: ignore[attr-defined]
        self.qp_wrenches.append(qp)
        self.mj_wrenches.append(mj)
        self.qp_cop.append(cop_qp)
        self.mj_cop.append(cop_mj)

    def write_csv(self, path: str, feet: tuple[str, ...]) -> None:
        """The QP's and MuJoCo's forces per foot on the same steps, with the base and the CoM error."""
        with open(path, "w", newline="", encoding="utf-8") as stream:
            writer = csv.writer(stream)
            header = ["t_s", "base_x_m", "base_y_m", "base_z_m", "com_err_m"]
            for foot in feet:
                header += [f"{foot}_qp_f{a}_n" for a in "xyz"] + [f"{foot}_mujoco_f{a}_n" for a in "xyz"]
            writer.writerow(header)
            for k, t in enumerate(self.t):
                row = [f"{t:.4f}", *(f"{x:.6g}" for x in self.base[k]), f"{self.com_err[k]:.6g}"]
                for i in range(len(feet)):
                    row += [f"{x:.6g}" for x in self.qp_forces[k][i]] + [f"{x:.6g}" for x in self.mj_forces[k][i]]
                writer.writerow(row)


@dataclass(frozen=True)
class Scenario:
    """One balance run's settings."""

    robot: str = "go2"
    duration: float = 5.0
    push_force: float = 0.0
    push_direction: tuple[float, float, float] = (0.0, 1.0, 0.0)
    push_start: float = 1.0
    push_duration: float = 0.1
    push_body: str | None = None
    task: str | None = None
    solver: str = SOLVER


#: Length of the video's push arrow per newton [m/N] (a 150 N push: 0.45 m).
VIDEO_ARROW_M_PER_N = 0.003


class Frames(Hook):
    """The plant's configuration at the video's frame times, and whether the push acts then."""

    def __init__(self, fps: float) -> None:
        self.fps = fps
        self.qpos: list[np.ndarray] = []
        self.t: list[float] = []
        self.pushing: list[bool] = []

    def after(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
              compute_us: float) -> None:
        """Keep the configuration when a frame falls in this step."""
        if len(self.t) <= (t + 1e-9) * self.fps:
            self.qpos.append(runner.sim.data.qpos.copy())
            self.t.append(t)
            self.pushing.append(bool(runner.push_active))


def render_balance_video(robot: Robot, frames: Frames, push: Push, path: str, caption: str,
                         width: int = 640, height: int = 480) -> int:
    """Replay the recorded frames offscreen (the camera follows the base, a red arrow while pushed); return the count.

    Raises:
        VideoError: Bad file type or size.
        RenderingUnavailable: No OpenGL context.
    """
    from wbc.apps.video import PUSH_RGBA, FrameRenderer, View, write_video

    model = robot.mj_model
    data = mujoco.MjData(model)
    height_m = float(frames.qpos[0][2]) if frames.qpos else 0.3
    view = View(lookat=(0.0, 0.0, 0.6 * height_m), distance=4.0 * height_m + 0.6, azimuth=135.0, elevation=-15.0)
    body = model.body(push.body).id
    force = np.asarray(push.force, dtype=float)

    def images() -> Any:
        with FrameRenderer(model, width, height, view) as renderer:
            for qpos, t, pushing in zip(frames.qpos, frames.t, frames.pushing, strict=True):
                data.qpos[:] = qpos
                mujoco.mj_kinematics(model, data)
                renderer.camera.lookat[:] = (qpos[0], qpos[1], 0.6 * height_m)
                renderer.update(data)
                if pushing and np.linalg.norm(force) > 0.0:
                    tip = data.xpos[body].copy()
                    renderer.add_segment(mujoco.mjtGeom.mjGEOM_ARROW, 0.015, tip - VIDEO_ARROW_M_PER_N * force, tip,
                                         PUSH_RGBA)
                yield renderer.render((caption, f"t = {t:.2f} s"))

    return write_video(path, images(), frames.fps)


def run(scenario: Scenario, log: str | None = None, video: str | None = None,
        fps: float = 25.0, figure: str | None = None) -> tuple[dict[str, Any], BalanceLog]:
    """Run ``scenario``; return the figures (the ``wbc balance --json`` keys) and the log.

    With ``video`` (``.mp4`` or ``.gif``) the run is rendered offscreen afterwards, ``fps``
    frames per second of simulated time. With ``figure`` (``.png``, ``.svg`` or ``.pdf``) the
    QP's and MuJoCo's foot forces are plotted against time (:func:`write_force_figure`).

    Raises:
        TaskDefinitionError: A bad setting (unknown robot or body, a zero push direction, ...).
    """
    robot = load(scenario.robot)
    controller = balance_controller(robot, reach=scenario.task == "reach", solver=scenario.solver,
                                    momentum=scenario.task == "momentum")
    tasks = list(controller.stack.tasks)
    com_task = next(t for t in tasks if isinstance(t, CoMTask))
    hand_task = next((t for t in tasks if isinstance(t, FramePositionTask)), None)
    direction = vector("push_direction", scenario.push_direction, 3)
    if scenario.push_force > 0.0 and not np.linalg.norm(direction) > 0.0:
        msg = "push_direction must be a non-zero vector"
        raise TaskDefinitionError(msg)
    unit = direction / np.linalg.norm(direction) if np.linalg.norm(direction) > 0.0 else direction
    body = scenario.push_body or robot.base_frame
    sim = LeggedSim(robot)
    figures = BalanceLog(controller, com_task, hand_task)
    push = Push(scenario.push_force * unit, body, scenario.push_start, scenario.push_duration)
    hooks: list[Hook] = [push, figures]
    if hand_task is not None:
        hooks.insert(0, Reach(hand_task))
    frames = Frames(fps) if video is not None else None
    if frames is not None:
        hooks.append(frames)
    runner = Runner(robot, controller, hooks, sim=sim)  # type: ignore[arg-type]
    runner.run(runner.steps_for(scenario.duration))
    if log is not None:
        figures.write_csv(log, robot.feet)
    if figure is not None:
        write_force_figure(robot, figures, scenario, figure)
    if frames is not None:
        push_text = (f"{scenario.push_force:g} N for {scenario.push_duration:g} s" if scenario.push_force > 0.0
                     else "no push")
        render_balance_video(robot, frames, push, video, f"{robot.name}, contact QP, {push_text}")  # type: ignore[arg-type]
    return summarise(robot, controller, figures, scenario), figures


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
              scenario: Scenario) -> dict[str, Any]:
    """The run's figures (the ``wbc balance --json`` keys)."""
    base = np.array(log.base)
    feet = np.array(log.feet)
    qp = np.array(log.qp_forces)
    tau = np.array(log.tau)
    joints = np.array(log.joints)
    t = np.array(log.t)
    com_err = np.array(log.com_err)
    normal = qp[:, :, 2]
    tangential = np.linalg.norm(qp[:, :, :2], axis=2)
    with np.errstate(invalid="ignore", divide="ignore"):
        ratio = tangential / (MU * normal)
    worst = np.unravel_index(int(np.argmax(np.abs(tau) / robot.tau_max)), tau.shape)
    fell = bool(np.any(base[:, 2] < 0.5 * base[0, 2]) or np.any(np.array(log.tilt) > 60.0))
    push_end = scenario.push_start + scenario.push_duration if scenario.push_force > 0.0 else 0.0
    after = t >= push_end
    out = np.flatnonzero(after & ~(com_err <= RECOVERED_M))
    if not out.size:
        recovery: float | None = 0.0
    elif out[-1] == len(t) - 1:
        recovery = None  # not back at the end of the run
    else:
        recovery = float(t[out[-1] + 1] - push_end)
    violation = np.maximum(joints - robot.q_upper, robot.q_lower - joints)
    us = np.array(log.step_us)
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
    }


def quiet_steps(t: np.ndarray, scenario: Scenario) -> np.ndarray:
    """Which steps are quiet (:data:`QUIET_SETTLE_S`, :data:`QUIET_AFTER_PUSH_S`): a boolean per step."""
    quiet = t >= QUIET_SETTLE_S
    if scenario.push_force > 0.0 and scenario.push_duration > 0.0:
        end = scenario.push_start + scenario.push_duration + QUIET_AFTER_PUSH_S
        quiet &= (t < scenario.push_start) | (t >= end)
    return quiet


def force_agreement(log: BalanceLog, scenario: Scenario) -> dict[str, float | None]:
    """The QP's foot forces against MuJoCo's on the same steps (``wbc balance --json``'s ``qp_mujoco_*`` keys).

    ``qp_mujoco_normal_gap_rms_n``: the rms over every step and foot of the difference of the
    normal forces [N]; ``qp_mujoco_normal_gap_quiet_max_n``: its largest on the quiet steps
    (:func:`quiet_steps`; ``None`` if none); ``qp_mujoco_cop_gap_quiet_max_m``: the largest
    distance between the soles' centres of pressure on the quiet steps (``None`` for point feet).
    """
    t = np.array(log.t)
    qp, mj = np.array(log.qp_wrenches), np.array(log.mj_wrenches)
    if not t.size:
        return {"qp_mujoco_normal_gap_rms_n": None, "qp_mujoco_normal_gap_quiet_max_n": None,
                "qp_mujoco_cop_gap_quiet_max_m": None}
    gap = np.abs(qp[:, :, 2] - mj[:, :, 2])
    quiet = quiet_steps(t, scenario)
    cop = np.linalg.norm(np.array(log.qp_cop) - np.array(log.mj_cop), axis=2)
    soles = ~np.all(np.isnan(cop), axis=0)
    return {
        "qp_mujoco_normal_gap_rms_n": float(np.sqrt(np.nanmean(gap**2))),
        "qp_mujoco_normal_gap_quiet_max_n": float(np.nanmax(gap[quiet])) if quiet.any() else None,
        "qp_mujoco_cop_gap_quiet_max_m": (float(np.nanmax(cop[quiet][:, soles])) if quiet.any() and soles.any()
                                          else None),
    }


def write_force_figure(robot: Robot, log: BalanceLog, scenario: Scenario, path: str) -> str:
    r"""Plot, per foot, the QP's and MuJoCo's normal and tangential forces against time; write ``path``.

    One column per foot. Rows: the normal force [N]; the tangential force [N] with the QP's cone
    edge :math:`\mu f_n`; for a sole, its centre of pressure along the sole and across it [mm]
    (in the sole's frame). The push's window is shaded. MuJoCo's forces are ``mj_contactForce``'s
    on the step the QP's torque was applied.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    contacts = log.controller.contacts
    t = np.array(log.t)
    qp, mj = np.array(log.qp_wrenches), np.array(log.mj_wrenches)
    qp_cop, mj_cop = np.array(log.qp_cop) * 1e3, np.array(log.mj_cop) * 1e3
    soles = any(c.size == 6 for c in contacts)
    rows = 4 if soles else 2
    n = len(contacts)
    fig, axes = plt.subplots(rows, n, figsize=(max(3.4 * n + 1.0, 9.0), 2.1 * rows + 1.4), sharex=True, squeeze=False)
    qp_style = {"color": "tab:blue", "lw": 2.6, "alpha": 0.55, "label": "contact QP (planned)"}
    mj_style = {"color": "black", "lw": 0.9, "ls": "--", "label": "MuJoCo (mj_contactForce)"}
    push_end = scenario.push_start + scenario.push_duration
    pushed = scenario.push_force > 0.0 and scenario.push_duration > 0.0
    for i, contact in enumerate(contacts):
        mu = contact.mu
        series = [
            (qp[:, i, 2], mj[:, i, 2], "normal force [N]"),
            (np.linalg.norm(qp[:, i, :2], axis=1), np.linalg.norm(mj[:, i, :2], axis=1), "tangential force [N]"),
        ]
        if soles:
            series += [(qp_cop[:, i, 0], mj_cop[:, i, 0], "CoP along the sole [mm]"),
                       (qp_cop[:, i, 1], mj_cop[:, i, 1], "CoP across the sole [mm]")]
        for r, (a, b, label) in enumerate(series):
            ax = axes[r][i]
            if pushed:
                ax.axvspan(scenario.push_start, push_end, color="tab:red", alpha=0.15, lw=0,
                           label=f"push {scenario.push_force:g} N, {scenario.push_duration:g} s")
            ax.plot(t, a, **qp_style)
            ax.plot(t, b, **mj_style)
            if r == 1:
                ax.plot(t, mu * qp[:, i, 2], color="tab:gray", lw=0.8, ls=":", label=f"QP's cone edge μ f_n (μ {mu:g})")
            if r >= 2 and contact.size == 6:
                half = contact.half_length if r == 2 else contact.half_width  # type: ignore[attr-defined]
                ax.axhline(1e3 * half, color="tab:gray", lw=0.8, ls="-.", label="the QP's sole edges")
                ax.axhline(-1e3 * half, color="tab:gray", lw=0.8, ls="-.")
            ax.grid(True, alpha=0.3)
            if i == 0:
                ax.set_ylabel(label)
        axes[0][i].set_title(contact.name, fontsize=10)
        axes[-1][i].set_xlabel("t [s]")
    # The axes' scales from the quiet and pushed steps, not the landing's first steps.
    settled = t >= min(QUIET_SETTLE_S, t[-1]) if t.size else t
    for r in range(rows):
        values = np.concatenate([np.asarray(line.get_ydata(), dtype=float)[settled] for ax in axes[r]
                                 for line in ax.get_lines() if len(line.get_ydata()) == len(t)]
                                + [np.asarray(line.get_ydata(), dtype=float) for ax in axes[r]
                                   for line in ax.get_lines() if len(line.get_ydata()) != len(t)])
        values = values[np.isfinite(values)]
        if values.size:
            lo, hi = float(values.min()), float(values.max())
            pad = 0.08 * max(hi - lo, 1e-3)
            for ax in axes[r]:
                ax.set_ylim(lo - pad, hi + pad)
    handles, labels = axes[1][0].get_legend_handles_labels()
    if soles:
        h2, l2 = axes[2][0].get_legend_handles_labels()
        handles, labels = handles + [h for h, x in zip(h2, l2, strict=True) if x not in labels], \
            labels + [x for x in l2 if x not in labels]
    fig.legend(handles, labels, loc="lower center", ncol=3 if soles else len(labels), fontsize=8, frameon=False)
    push_text = (f"a {scenario.push_force:g} N push for {scenario.push_duration:g} s at {scenario.push_start:g} s"
                 if pushed else "no push")
    agreement = force_agreement(log, scenario)
    quiet = agreement["qp_mujoco_normal_gap_quiet_max_n"]
    fig.suptitle(f"{robot.name}: the contact QP's planned foot forces against MuJoCo's on the same steps, "
                 f"{push_text}\n(axes scaled after the first {QUIET_SETTLE_S:g} s, the landing"
                 + (f"; quiet steps: normal forces within {quiet:.2f} N)" if quiet is not None else ")"),
                 fontsize=10)
    fig.tight_layout(rect=(0.0, 0.05 if soles else 0.06, 1.0, 1.0))
    import os

    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def lip_impulse_bound(robot: Robot, direction: np.ndarray) -> tuple[float, float, float]:
    r"""The no-step bound of a linear inverted pendulum on the robot's support: ``(M omega h, omega, h)``.

    A push of impulse :math:`p` gives the centre of mass the velocity
    :math:`p / M`; with no step it can be stopped only while its capture point
    :math:`\dot c / \omega` stays inside the support, so :math:`p \le M \omega h`,
    :math:`\omega = \sqrt{g / z_{com}}` and :math:`h` the distance from the
    centre of mass to the support's edge along the push (the feet's contact
    points, or the soles' rectangles, in the stance).
    """
    model = robot.pin_model
    data = model.createData()
    q = stance(robot)
    com = pin.centerOfMass(model, data, q)
    pin.framesForwardKinematics(model, data, q)
    unit = np.asarray(direction, dtype=float) / np.linalg.norm(direction)
    reach = []
    for contact in foot_contacts(robot):
        contact.bind(model)
        p, R = contact.point(model, data)
        if contact.size == 6:
            X, Y = contact.half_length, contact.half_width  # type: ignore[attr-defined]
            corners = [p + R @ np.array([sx * X, sy * Y, 0.0]) for sx in (1.0, -1.0) for sy in (1.0, -1.0)]
        else:
            corners = [p]
        reach += [float((c - com)[:2] @ unit[:2]) for c in corners]
    h = max(reach)
    omega = math.sqrt(9.81 / com[2])
    return robot.mass * omega * h, omega, h


def lip_force_bound(bound: tuple[float, float, float], duration: float) -> float:
    r"""The largest constant push of ``duration`` [s] a linear inverted pendulum survives without a step [N].

    ``bound`` is :func:`lip_impulse_bound`'s ``(M omega h, omega, h)``. With
    the centre of pressure at the support's edge :math:`h` from the start,
    the capture point :math:`\xi = c + \dot c/\omega` of the pendulum pushed
    by :math:`F` obeys :math:`\dot\xi = \omega(\xi - h) + F/(M\omega)`; from
    :math:`\xi(0) = 0` it stays inside (:math:`\xi(T) \le h`) while

    .. math:: F \le M\omega^2 h\, \frac{e^{\omega T}}{e^{\omega T} - 1}.

    A short push tends to the impulse bound :math:`F T \le M\omega h`, a long
    one to the static :math:`F \le M g h / z_{com}`.
    """
    impulse, omega, _ = bound
    growth = math.exp(omega * duration)
    return impulse * omega * growth / (growth - 1.0)


def sweep(robot_name: str, direction: tuple[float, float, float], forces: list[float], durations: list[float],
          run_s: float = 2.5, push_start: float = 1.0) -> list[dict[str, Any]]:
    """One run per push force and duration; each row the push, the impulse and the run's figures."""
    rows = []
    for duration in durations:
        for force in forces:
            figures, _ = run(Scenario(robot=robot_name, duration=run_s, push_force=force, push_duration=duration,
                                      push_direction=direction, push_start=push_start))
            rows.append({"push_force_n": force, "push_duration_s": duration, "impulse_ns": force * duration,
                         **figures})
    return rows


def write_sweep(rows: list[dict[str, Any]], bound: tuple[float, float, float], folder: str) -> tuple[str, str]:
    """Write ``sweep.csv`` and ``sweep.png`` (survived and fell against the LIP bound) into ``folder``."""
    import os

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    os.makedirs(folder, exist_ok=True)
    csv_path, png_path = os.path.join(folder, "sweep.csv"), os.path.join(folder, "sweep.png")
    with open(csv_path, "w", newline="", encoding="utf-8") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    kinds = (
        ("stood", "o", "C0", lambda r: not r["fell"] and r["max_foot_slip_m"] < SLID_M),
        (f"stood, a foot slid {SLID_M * 100:g} cm or more", "s", "C2",
         lambda r: not r["fell"] and not r["max_foot_slip_m"] < SLID_M),
        ("fell", "x", "C1", lambda r: r["fell"]),
    )
    for label, marker, colour, kind in kinds:
        pts = [(r["push_duration_s"], r["push_force_n"]) for r in rows if kind(r)]
        if pts:
            ax.scatter(*zip(*pts, strict=True), marker=marker, color=colour, label=label, zorder=3)
    impulse, _, h = bound
    d = np.linspace(min(r["push_duration_s"] for r in rows) * 0.8, max(r["push_duration_s"] for r in rows) * 1.2, 50)
    ax.plot(d, impulse / d, "k--", label=f"LIP no-step bound, as an impulse: M ω h = {impulse:.1f} N·s (h {h * 100:.1f} cm)")
    ax.plot(d, [lip_force_bound(bound, T) for T in d], "k:",
            label="LIP no-step bound for a push of that duration (capture point at the edge)")
    ax.set_xlabel("push duration [s]")
    ax.set_ylabel("push force [N]")
    ax.set_title(f"{rows[0]['robot']}: pushes survived without a step, against the LIP bounds")
    ax.set_ylim(0.0, 1.5 * max(r["push_force_n"] for r in rows))  # room for the legend above the points
    ax.legend(fontsize=8, loc="upper right")
    fig.tight_layout()
    fig.savefig(png_path, dpi=110)
    plt.close(fig)
    return csv_path, png_path

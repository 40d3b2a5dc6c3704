"""What a balance run is (:class:`Scenario`) and records (:class:`BalanceLog`).

:func:`force_agreement` compares the QP's foot forces with MuJoCo's on the same steps.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from wbc.apps.faults import Faults
from wbc.apps.runner import Hook, Runner
from wbc.balance_stack import SOLVER
from wbc.qp_controller import QPController
from wbc.tasks.com_task import CoMTask
from wbc.tasks.frame_position_task import FramePositionTask

#: The steps the QP's and MuJoCo's foot forces are compared on (the quiet steps): from
#: :data:`QUIET_SETTLE_S` on (the first steps land the robot on MuJoCo's soft floor) and out of the
#: push and the :data:`QUIET_AFTER_PUSH_S` after it [s].
QUIET_SETTLE_S = 0.1
QUIET_AFTER_PUSH_S = 0.5


@dataclass(frozen=True)
class Scenario:
    """One balance run's settings.

    ``contacts_off`` names contacts switched off before the run
    (:meth:`wbc.QPController.set_contact_active`), the centre of mass left
    where it is: the run shows what the controller does when support is lost.
    ``faults``: the plant's faults and model error (:class:`wbc.apps.faults.Faults`), ``None`` for none.
    """

    robot: str = "go2"
    duration: float = 5.0
    push_force: float = 0.0
    push_direction: tuple[float, float, float] = (0.0, 1.0, 0.0)
    push_start: float = 1.0
    push_duration: float = 0.1
    push_body: str | None = None
    task: str | None = None
    solver: str = SOLVER
    contacts_off: tuple[str, ...] = ()
    faults: Faults | None = None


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
        planned = c.forces  # the log's own controller's (a timing wrapper may drive it)
        forces = np.full((len(c.contacts), 3), np.nan)
        for i, contact in enumerate(c.contacts):
            if contact.name in planned:
                forces[i] = planned[contact.name][:3]
            elif not contact.active:
                forces[i] = 0.0  # a contact switched off exerts none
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
        planned = c.forces
        for i, contact in enumerate(c.contacts):
            f = planned.get(contact.name)
            if f is not None:
                qp[i, : f.shape[0]] = f
            elif not contact.active:
                qp[i, : contact.size] = 0.0  # a contact switched off exerts none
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


"""What a balance run is (:func:`balance_scenario`, :class:`BalanceSettings`) and records (:class:`BalanceLog`).

:func:`force_agreement` compares the QP's foot forces with MuJoCo's on the same steps.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc.apps.log import Columns, LeggedColumns, Log
from wbc.apps.scenario import Scenario as AppScenario
from wbc.apps.scenario import directed_push
from wbc.balance_stack import SOLVER
from wbc.exceptions import TaskDefinitionError

if TYPE_CHECKING:
    from wbc.apps.faults import Faults
    from wbc.apps.runner import Runner
    from wbc.qp_controller import QPController
    from wbc.tasks.com_task import CoMTask
    from wbc.tasks.frame_position_task import FramePositionTask

#: The steps the QP's and MuJoCo's foot forces are compared on (the quiet steps): from
#: :data:`QUIET_SETTLE_S` on (the first steps land the robot on MuJoCo's soft floor) and out of the
#: push and the :data:`QUIET_AFTER_PUSH_S` after it [s].
QUIET_SETTLE_S = 0.1
QUIET_AFTER_PUSH_S = 0.5


#: The tasks a balance run may add to the stand (``None``: the stand alone).
TASKS = (None, "reach", "momentum")


@dataclass(frozen=True)
class BalanceSettings:
    """``wbc balance``'s own part of a :class:`wbc.apps.scenario.Scenario`.

    Attributes:
        task: The task added to the stand: ``None``, ``"reach"`` (the G1's
            hand) or ``"momentum"`` (the centroidal-momentum stack).
        solver: QP solver name.
        contacts_off: Contacts switched off before the run
            (:meth:`wbc.QPController.set_contact_active`), the centre of mass
            left where it is: the run shows what the controller does when support is lost.
    """

    task: str | None = None
    solver: str = SOLVER
    contacts_off: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            msg = f"task must be one of {list(TASKS)}, got {self.task!r}"
            raise TaskDefinitionError(msg)
        if not isinstance(self.solver, str) or not self.solver:
            msg = f"solver must be a QP solver's name, got {self.solver!r}"
            raise TaskDefinitionError(msg)
        names = (self.contacts_off,) if isinstance(self.contacts_off, str) else tuple(self.contacts_off)
        if not all(isinstance(name, str) and name for name in names):
            msg = f"contacts_off must be contact names (strings), got {self.contacts_off!r}"
            raise TaskDefinitionError(msg)
        object.__setattr__(self, "contacts_off", names)


def balance_scenario(robot: str = "go2", duration: float = 5.0, push_force: float = 0.0,
                     push_direction: tuple[float, float, float] = (0.0, 1.0, 0.0), push_start: float = 1.0,
                     push_duration: float = 0.1, push_body: str | None = None, task: str | None = None,
                     solver: str = SOLVER, contacts_off: tuple[str, ...] = (),
                     faults: Faults | None = None) -> AppScenario:
    """One balance run's :class:`wbc.apps.scenario.Scenario` from the ``wbc balance`` options.

    The push is ``push_force`` [N] along ``push_direction`` (normalised) on ``push_body`` (``None``:
    the base) from ``push_start`` for ``push_duration`` [s]; ``task``, ``solver`` and ``contacts_off``
    are its :class:`BalanceSettings`; ``faults`` the plant's (:class:`wbc.apps.faults.Faults`, ``None`` for none).

    Raises:
        TaskDefinitionError: A bad setting (a negative force, a zero direction for a push, an unknown task, ...).
    """
    push = directed_push(push_force, push_direction, push_start, push_duration, push_body)
    return AppScenario(push=push, duration=duration, robot=robot, faults=faults,
                       settings=BalanceSettings(task=task, solver=solver, contacts_off=contacts_off))


#: The old name of :func:`balance_scenario` (``wbc.apps.balance.Scenario(robot=..., push_force=...)``).
Scenario = balance_scenario


class BalanceColumns(Columns):
    """Balance's own columns beside :class:`wbc.apps.log.LeggedColumns`.

    ``feet``: each foot's position before the step ``(n_feet, 3)`` [m];
    ``com_err``: the centre of mass's distance to its target [m];
    ``hand_err``: the G1's hand's distance to its target [m] (only with a hand task);
    ``qp_wrenches``, ``mj_wrenches``: each foot's wrench, world axes, about its contact point
    (a sole's centre) ``(n_contacts, 6)`` [N, N·m], the QP's (a point contact's moment NaN) and
    MuJoCo's, on the same steps; ``qp_cop``, ``mj_cop``: each sole's centre of pressure in its frame
    ``(n_contacts, 2)`` [m] (NaN for a point foot), the QP's and MuJoCo's.
    """

    names = ("feet", "com_err", "hand_err", "qp_wrenches", "mj_wrenches", "qp_cop", "mj_cop")

    def __init__(self, controller: QPController, com_task: CoMTask, hand_task: FramePositionTask | None = None) -> None:
        self.controller, self.com_task, self.hand_task = controller, com_task, hand_task

    def before(self, log: Log, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Record the feet where they are at this step."""
        log.append("feet", runner.sim.foot_positions())

    def after(self, log: Log, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
              compute_us: float) -> None:
        """Record the step."""
        state = self.controller.last_state
        target = self.com_task.target
        log.append("com_err", float(np.linalg.norm(state.com - target)) if state is not None and target is not None
                   else math.nan)
        self._record_wrenches(log, runner, state)
        if self.hand_task is not None and state is not None and self.hand_task.target is not None:
            log.append("hand_err", float(np.linalg.norm(self.hand_task.position(state) - self.hand_task.target)))

    def _record_wrenches(self, log: Log, runner: Runner, state: Any) -> None:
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
        log.append("qp_wrenches", qp)
        log.append("mj_wrenches", mj)
        log.append("qp_cop", cop_qp)
        log.append("mj_cop", cop_mj)


class BalanceLog(Log):
    """A balance run's :class:`wbc.apps.log.Log`: the common legged columns (a contact switched off
    logged at 0 N) and :class:`BalanceColumns`; ``controller``, ``com_task`` and ``hand_task`` kept."""

    def __init__(self, controller: QPController, com_task: CoMTask, hand_task: FramePositionTask | None = None) -> None:
        super().__init__(LeggedColumns(controller, inactive=0.0), BalanceColumns(controller, com_task, hand_task),
                         controller=controller, com_task=com_task, hand_task=hand_task)

    def write_csv(self, path: str, feet: tuple[str, ...]) -> None:
        """The QP's and MuJoCo's forces per foot on the same steps, with the base and the CoM error."""
        with open(path, "w", newline="", encoding="utf-8") as stream:
            writer = csv.writer(stream)
            header = ["t_s", "base_x_m", "base_y_m", "base_z_m", "com_err_m"]
            for foot in feet:
                header += [f"{foot}_qp_f{a}_n" for a in "xyz"] + [f"{foot}_mujoco_f{a}_n" for a in "xyz"]
            writer.writerow(header)
            base, com_err, qp, mj = self.base, self.com_err, self.qp_forces, self.mj_forces
            for k, t in enumerate(self.t):
                row = [f"{t:.4f}", *(f"{x:.6g}" for x in base[k]), f"{com_err[k]:.6g}"]
                for i in range(len(feet)):
                    row += [f"{x:.6g}" for x in qp[k][i]] + [f"{x:.6g}" for x in mj[k][i]]
                writer.writerow(row)


def quiet_steps(t: np.ndarray, scenario: AppScenario) -> np.ndarray:
    """Which steps are quiet (:data:`QUIET_SETTLE_S`, :data:`QUIET_AFTER_PUSH_S`): a boolean per step."""
    quiet = t >= QUIET_SETTLE_S
    if scenario.pushed:
        end = scenario.push.end + QUIET_AFTER_PUSH_S
        quiet &= (t < scenario.push.start) | (t >= end)
    return quiet


def force_agreement(log: BalanceLog, scenario: AppScenario) -> dict[str, float | None]:
    """The QP's foot forces against MuJoCo's on the same steps (``wbc balance --json``'s ``qp_mujoco_*`` keys).

    ``qp_mujoco_normal_gap_rms_n``: the rms over every step and foot of the difference of the
    normal forces [N]; ``qp_mujoco_normal_gap_quiet_max_n``: its largest on the quiet steps
    (:func:`quiet_steps`; ``None`` if none); ``qp_mujoco_cop_gap_quiet_max_m``: the largest
    distance between the soles' centres of pressure on the quiet steps (``None`` for point feet).
    """
    t = log.array("t")
    qp, mj = log.array("qp_wrenches"), log.array("mj_wrenches")
    if not t.size:
        return {"qp_mujoco_normal_gap_rms_n": None, "qp_mujoco_normal_gap_quiet_max_n": None,
                "qp_mujoco_cop_gap_quiet_max_m": None}
    gap = np.abs(qp[:, :, 2] - mj[:, :, 2])
    quiet = quiet_steps(t, scenario)
    cop = np.linalg.norm(log.array("qp_cop") - log.array("mj_cop"), axis=2)
    soles = ~np.all(np.isnan(cop), axis=0)
    return {
        "qp_mujoco_normal_gap_rms_n": float(np.sqrt(np.nanmean(gap**2))),
        "qp_mujoco_normal_gap_quiet_max_n": float(np.nanmax(gap[quiet])) if quiet.any() else None,
        "qp_mujoco_cop_gap_quiet_max_m": (float(np.nanmax(cop[quiet][:, soles])) if quiet.any() and soles.any()
                                          else None),
    }


r"""A biped that walks on footsteps: a DCM plan over them above the one contact QP (Englsberger 2015).

:class:`BipedWalker` owns the footsteps (:func:`~wbc.locomotion.plan_footsteps`
from a velocity command, or a given list), the
:class:`~wbc.locomotion.DcmPlan` over their soles (continuous double
support), a :class:`~wbc.locomotion.DcmFeedback`, the
:class:`~wbc.locomotion.GaitSchedule` and
:class:`~wbc.locomotion.ContactEventDetector` the Go2's walker uses, each
sole's :class:`~wbc.locomotion.SwingTrajectory`, and a :class:`wbc.QPController`
on one stack:

* level 0: the centre of mass (horizontally the LIP's acceleration
  :math:`\ddot c = \omega^2 (c - p_{cmd})` from the DCM feedback's CoP
  :math:`p_{cmd}`, clipped to the soles in contact; vertically its height
  held at 3000 N/m), the pelvis upright at the soles' mean planned yaw
  (:class:`~wbc.locomotion.yaw_plan.YawPlan`), and per foot a
  :class:`wbc.SwingFootTask` on the sole's centre and a
  :class:`~wbc.tasks.sole_orientation_task.SoleOrientationTask` holding the
  swinging sole flat, turning to its step's yaw over the swing (both idle in stance);
* level 1: the stance posture (arms included) and the least wrenches;
* the two feet's 6-D sole contacts.

Timing (:func:`~wbc.locomotion.plan_footsteps`'s): step k lifts off at
``start + k T`` and lands at ``start + (k + 1) T - T_ds``. The DCM plan
holds the CoP at the starting CoM until the first double support, then
ramps it onto each stance sole over ``T_ds - ramp_time``, so the swing foot
carries nothing when its force bound is ramped to zero (the detector's
``LIFTING``, ``ramp_time`` before the scheduled lift-off). Touchdown is
the detector's event from the measured normal force (given by the
application: no module here reads a simulator); the contact is then added
back, anchored where the sole lies, its bound ramped up from zero.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc.balance_stack import CONTACT_KD, CONTACT_KP, MIN_NORMAL_FORCE, MU, SOLVER
from wbc.contact_qp import JOINT_LIMIT_HORIZON
from wbc.contact_switching import Switch, switch_contact
from wbc.contacts import foot_contacts
from wbc.locomotion import (ContactEventDetector, ContactState, DcmFeedback, DcmPlan, Footstep, Gait, GaitSchedule,
                            Side, StepLimits, SupportPolygon, SwingTrajectory, dcm_steps, plan_footsteps)
from wbc.locomotion.footsteps import relative
from wbc.locomotion.gait import BIPED_FEET
from wbc.locomotion.step_recovery import RecoveryDecision, StepRecoveryPolicy
from wbc.locomotion.step_schedule import StepSchedule
from wbc.locomotion.yaw_plan import YawPlan
from wbc.qp_controller import QPController
from wbc.robots.legged import stance
from wbc.stack import Stack
from wbc.tasks import BaseOrientationTask, CoMTask, ContactForceTask, JointPostureTask, SwingFootTask
from wbc.tasks.acceleration_gains import renamed_keyword
from wbc.tasks.sole_orientation_task import SoleOrientationTask
from wbc.walker import WalkStep

if TYPE_CHECKING:
    from wbc.robot import Robot

__all__ = ["BipedStep", "BipedWalker"]

#: Speed at which a sole late to land keeps descending [m/s].
DESCENT_MPS = 0.1
#: How long the plan rests after the last step [s].
REST_S = 3.0
#: The commanded CoP is clipped to the soles in contact shrunk by this much [m].
COP_MARGIN_M = 0.01
#: A recovery swing is re-aimed at the capture point until this long before its touchdown [s].
RETARGET_STOP_S = 0.05
#: A mid-walk catch holds the capture point on both soles this long before its step out's weight shift [s].
CATCH_HOLD_S = 0.05
#: A walking swing pushed towards the stance sole lands this close to it, across it [m] (the walk's min_gap is wider;
#: closer than about 0.1 m the G1's legs collide as the swing passes the stance foot).
STEP_IN_GAP_M = 0.13
#: A walking swing is re-aimed when the DCM's error exceeds this [m] (a push; the walks' own error stays under 5 mm).
ADJUST_THRESHOLD_M = 0.02


@dataclass(frozen=True)
class BipedStep(WalkStep):
    """One step of the biped walker: :class:`wbc.walker.WalkStep`'s fields (the plan's CoM, its height the held
    one; the pelvis's yaw target; each sole's swing target and centre), and the DCM's and CoP's.

    Attributes:
        dcm, dcm_ref: The measured and planned DCM ``(2,)`` [m]; cop_ref the plan's CoP, cop_cmd the commanded one.
    """

    dcm: np.ndarray
    dcm_ref: np.ndarray
    cop_ref: np.ndarray
    cop_cmd: np.ndarray


class BipedWalker:
    """Walk a biped (the G1) on a velocity command or a footstep list with the contact QP.

    Args:
        robot: The floating-base biped (``robot.feet`` left then right, each a sole).
        command: ``(vx, vy, yaw_rate)`` [m/s, m/s, rad/s] in the starting heading frame.
        n_steps: Steps planned from the command (made even: the gait ends on a whole cycle).
        footsteps: Soles ``(side, x, y, yaw)`` in the world to step on instead of the command.
        step_duration: Touchdown to touchdown :math:`T` [s]; double_support :math:`T_{ds}` [s].
        start: When the first foot lifts off [s] (the robot stands before).
        apex: Swing apex above the ground [m].
        dcm_gain: The DCM error's decay rate [1/s].
        ramp_time: The sole's force bound's ramp [s].
        swing_kp: The swing tasks' ``kp`` [1/s²] (critically damped); default 1000.
        limits: The footsteps' reach limits; default the G1's stance separation.
        recovery: Step to recover when the measured capture point leaves the soles (:meth:`recover`); ``None``: never.
        adjust_limits: While walking, a swing whose DCM error exceeds :data:`ADJUST_THRESHOLD_M` is re-aimed by the
            error grown to touchdown, ``exp(omega (t_td - t)) (dcm - dcm_ref)``, within these limits of the stance
            sole; ``None``: never.
        swing_stiffness: Deprecated name of ``swing_kp`` (a :class:`DeprecationWarning`).
        compiled: Whether the controller runs the compiled step (``False``: the reference numpy path).
        joint_limit_horizon: The QP's joint-position rows' horizon [s] (:class:`wbc.QPController`'s): a longer one
            brakes a joint earlier before its limit.
    """

    def __init__(self, robot: Robot, command: Any = (0.0, 0.0, 0.0), n_steps: int = 20,
                 footsteps: Any = None, step_duration: float = 0.6, double_support: float = 0.2,
                 start: float = 1.0, apex: float = 0.05, dcm_gain: float = 3.0, ramp_time: float = 0.04,
                 swing_kp: float | None = None, limits: StepLimits | None = None, solver: str = SOLVER,
                 recovery: StepRecoveryPolicy | None = None, adjust_limits: StepLimits | None = None, *,
                 swing_stiffness: float | None = None, compiled: bool = True,
                 joint_limit_horizon: float = JOINT_LIMIT_HORIZON) -> None:
        swing_kp = renamed_keyword("BipedWalker", "swing_kp", swing_kp, "swing_stiffness", swing_stiffness, "1/s²")
        swing_kp = 1000.0 if swing_kp is None else swing_kp
        self.robot, self.apex, self.ramp_time, self.start = robot, apex, ramp_time, start
        self.T, self.t_ds, self.dcm_gain = step_duration, double_support, dcm_gain
        self.feet = robot.feet
        self.command = np.asarray(command, dtype=float)
        self.smoothed = self.command.copy()
        stack = Stack(robot)
        self.contacts = foot_contacts(robot, mu=MU, min_normal_force=MIN_NORMAL_FORCE, kp=CONTACT_KP, kd=CONTACT_KD)
        q0 = stance(robot)
        data = robot.pin_model.createData()
        pin.framesForwardKinematics(robot.pin_model, data, q0)
        self.com_height = float(pin.centerOfMass(robot.pin_model, data, q0)[2])
        self.omega = math.sqrt(9.81 / self.com_height)
        soles = [data.oMf[robot.pin_model.getFrameId(c.frame)] for c in self.contacts]
        self.start_soles = [np.array([*(s.translation + s.rotation @ c.offset)[:2], 0.0])
                            for s, c in zip(soles, self.contacts, strict=True)]
        self.ground = [float((s.translation + s.rotation @ c.offset)[2]) for s, c in zip(soles, self.contacts, strict=True)]
        w = float(self.start_soles[0][1] - self.start_soles[1][1])
        self.limits = limits or StepLimits(foot_separation=w, max_step_length=0.3, max_lateral_step=0.06,
                                           max_yaw_step=0.3, min_gap=w - 0.06)
        self.start_yaws = tuple(math.atan2(s.rotation[1, 0], s.rotation[0, 0]) for s in soles)
        self.steps = self._steps(footsteps, n_steps)
        self.footsteps_given = footsteps is not None
        self.yaw_plan = YawPlan(self.steps, self.start_yaws)
        period = 2.0 * step_duration
        self.schedule = GaitSchedule(Gait.stand(BIPED_FEET, period=start), 0.0)
        if self.steps:  # else it stands (until a recovery step)
            first = 0.0 if self.steps[0].side is Side.LEFT else 0.5
            gait = Gait("biped_walk", period, (step_duration + double_support) / period, (first, 0.5 - first), BIPED_FEET)
            self.schedule.request(gait, start)
            self.schedule.request(Gait.stand(BIPED_FEET), self.steps[-1].t_touchdown)
        self.detector = ContactEventDetector(self.schedule, 0.0, ramp_time=ramp_time, force_threshold=40.0,
                                             height_tolerance=0.002, speed_tolerance=0.05)
        self.com_task = CoMTask(robot, stiffness=(0.0, 0.0, 3000.0), damping=(0.0, 0.0, 2.0 * math.sqrt(3000.0 * robot.mass)))
        self.orientation_task = BaseOrientationTask(robot, kp=400.0)
        stack.add(self.com_task, priority=0)
        stack.add(self.orientation_task, priority=0)
        self.swing_tasks = [SwingFootTask(robot, c.frame, kp=swing_kp, offset=c.offset) for c in self.contacts]
        self.sole_tasks = [SoleOrientationTask(robot, c.frame, kp=400.0) for c in self.contacts]
        for task in (*self.swing_tasks, *self.sole_tasks):
            stack.add(task, priority=0)
        stack.add(JointPostureTask(robot, kp=50.0, target=q0), priority=1)
        stack.add(ContactForceTask(robot), priority=1, weight=1e-5)
        for contact in self.contacts:
            stack.add_contact(contact)
        self.controller = QPController(stack, solver, compiled=compiled, joint_limit_horizon=joint_limit_horizon)
        self.feedback = DcmFeedback(self.omega, dcm_gain)
        self.weight = robot.mass * 9.81
        self.plan: DcmPlan | None = None
        self.trajectories: list[SwingTrajectory | None] = [None, None]
        self.landing: list[Footstep | None] = [None, None]  # the step a swinging foot lands
        self._previous: tuple[ContactState, ...] = ()
        self._data = data
        self._soles()  # (the stance's, until the first step)
        self.recovery = recovery
        self.recovery_steps: list[Footstep] = []  # the recovery steps taken so far
        self._touchdowns_before = 0  # touchdowns counted by detectors replaced by a recovery's
        self._recovering_until = -math.inf  # the recovery's last touchdown [s]
        self._step_schedule: StepSchedule | None = None
        self._recovery_open = False  # a recovery's steps not all landed
        self._walk_end = max((s.t_touchdown for s in self.steps), default=-math.inf)
        self._cop = np.zeros(2)
        self.adjust_limits = adjust_limits
        self.adjusted_steps = 0  # walking steps re-aimed by the DCM error
        self.resumes = 0  # pauses on both soles after a push, the walk then planned anew
        self._nominal: list[Footstep | None] = [None, None]  # a re-aimed swing's planned step
        self._inward = False  # the last recovery step is the lateral sequence's step in (not re-aimed)
        self._lateral = False  # the last recovery step is one of the lateral sequence's
        self._stepping_in = [False, False]  # a walking swing re-aimed past min_gap, towards the stance sole (the step in)
        self._held_until = -math.inf  # the pause after a catch: its CMP beyond the soles' sides until then [s]
        self._walk_left: tuple[int, Side] | None = None  # over a mid-walk catch: the walk's steps left, its next foot
        self.catches = 0  # mid-walk lateral catches (the step in, then the other foot's step out)

    def _steps(self, footsteps: Any, n_steps: int) -> tuple[Footstep, ...]:
        T, t_ds, t0 = self.T, self.t_ds, self.start - self.t_ds
        if footsteps is None:
            n = max(2, n_steps + n_steps % 2)
            return plan_footsteps(self.command, n, step_duration=T, double_support=t_ds, limits=self.limits,
                                  start_left=self.start_soles[0], start_right=self.start_soles[1], first=Side.LEFT, t0=t0)
        rows = [(s.side, s.x, s.y, s.yaw) if isinstance(s, Footstep) else (Side(s[0]) if isinstance(s[0], str) else s[0],
                                                                              *map(float, s[1:4])) for s in footsteps]
        if len(rows) % 2:  # end on a whole cycle: the other foot steps where it is
            last = next((r for r in reversed(rows) if r[0] is not rows[-1][0]), None)
            side = rows[-1][0].other
            pose = last[1:] if last is not None else tuple(self.start_soles[0 if side is Side.LEFT else 1])
            rows.append((side, *pose))
        return tuple(Footstep(side, x, y, yaw, t0 + k * T + t_ds, t0 + (k + 1) * T)
                     for k, (side, x, y, yaw) in enumerate(rows))

    def _plan(self, com: np.ndarray) -> DcmPlan:
        initial, cops = dcm_steps(self.steps, self.start_soles[0], self.start_soles[1])
        cops = np.vstack([com[:2], cops])
        durations = [self.start - self.t_ds, *([self.T] * len(self.steps)), REST_S]
        return DcmPlan.plan(cops, durations, com_height=self.com_height, double_support=self.t_ds - self.ramp_time,
                            initial_com=com[:2], t0=0.0)

    def _carried(self, forces: dict[str, np.ndarray], name: str) -> float:
        """The normal force the contact ``name`` carried at the last step [N] (the weight before any step or after a failed one)."""
        value = float(forces[name][2]) if name in forces else self.weight
        return value if math.isfinite(value) else self.weight  # a failed QP step has no forces

    def _soles(self) -> None:
        """Each sole centre's point and yaw at this step's kinematics (read once a step, not per use)."""
        points, yaws = [], []
        for contact in self.contacts:
            placement = self._data.oMf[contact.frame_id]
            R = placement.rotation
            points.append(placement.translation + R @ contact.offset)
            yaws.append(math.atan2(R[1, 0], R[0, 0]))
        self._sole_points, self._sole_yaws = points, yaws

    def _point(self, i: int) -> np.ndarray:
        return self._sole_points[i].copy()

    def _sole_yaw(self, i: int) -> float:
        return self._sole_yaws[i]

    def support(self, active: Any, widen: float = 0.0) -> SupportPolygon | None:
        """The soles in contact (``active`` per foot), shrunk by :data:`COP_MARGIN_M`, then ``widen`` [m] wider on
        each side; ``None`` if none."""
        polygons = [SupportPolygon.rectangle(self._sole_points[i], self._sole_yaws[i], c.half_length - COP_MARGIN_M,
                                             c.half_width - COP_MARGIN_M + widen)
                    for i, c in enumerate(self.contacts) if active[i]]
        return SupportPolygon.union(*polygons) if polygons else None

    def step(self, q: np.ndarray, v: np.ndarray, t: float, normal_force: Any, height: Any,
             vertical_velocity: Any) -> BipedStep:
        """One control step at Pinocchio's ``(q, v)`` and time ``t`` [s] with each sole's measurements.

        Args:
            normal_force: Each sole's measured normal force ``(2,)`` [N].
            height: Each sole centre's height above the ground ``(2,)`` [m].
            vertical_velocity: Its vertical velocity ``(2,)`` [m/s].
        """
        model, data = self.robot.pin_model, self._data
        pin.forwardKinematics(model, data, q, v)
        pin.updateFramePlacements(model, data)
        com = pin.centerOfMass(model, data, pin.KinematicLevel.VELOCITY)  # (q, v)'s, on the pass just made
        com_velocity = data.vcom[0].copy()
        self._soles()
        dcm = com[:2] + com_velocity[:2] / self.omega
        if self.plan is None:
            self.plan = self._plan(com)
        plan = self.plan
        ref = plan(t)
        events = self.detector.update(t, normal_force, height, vertical_velocity)
        points = np.array(self._sole_points)
        targets = np.full((2, 3), np.nan)
        for i, (contact, task, sole) in enumerate(zip(self.contacts, self.swing_tasks, self.sole_tasks, strict=True)):
            state = events.state[i]
            before = self._previous[i] if self._previous else ContactState.STANCE
            switch = switch_contact(contact, state, before, float(events.force_scale[i]),
                                    lambda name=contact.name: self._carried(self.controller.forces, name), self.weight)
            if switch in (Switch.STANCE, Switch.RELEASING):  # on the ground: the swing tasks idle
                if task.active:  # (an idle task left as it is: an edit would have the compiled step write it again)
                    task.idle()
                if sole.active:
                    sole.idle()
                continue
            if switch is Switch.LIFTING:
                continue
            if switch is Switch.LIFTED:  # the contact left the QP: the swing planned to this foot's next step
                side = Side.LEFT if i == 0 else Side.RIGHT
                step = next((s for s in self.steps if s.side is side and s.t_touchdown > t), None)
                self.landing[i] = step
                if step is not None:
                    goal = np.array([step.x, step.y, self.ground[i]])
                    self.trajectories[i] = SwingTrajectory.plan(points[i], goal, t, max(step.t_touchdown - t, 0.05),
                                                                self.apex)
            trajectory = self.trajectories[i]
            if self.landing[i] is not None:  # the sole turns to its step's yaw over the swing
                sole.target = pin.utils.rpyToMatrix(0.0, 0.0, self.yaw_plan.sole(Side.LEFT if i == 0 else Side.RIGHT, t)[0])
            if trajectory is None:
                continue
            if state is ContactState.SWING:
                trajectory = self._retarget(i, t, dcm, trajectory)
                if self.adjust_limits is not None and not self._recovery_open:
                    trajectory = self._adjust(i, t, dcm - ref.dcm, trajectory)
            if state is ContactState.DESCENDING or t > trajectory.t_touchdown:
                p = trajectory.touchdown.copy()
                p[2] -= DESCENT_MPS * max(t - trajectory.t_touchdown, 0.0)
                task.set_target(p, [0.0, 0.0, -DESCENT_MPS])
            elif task.trajectory is not trajectory or task.target is not None:
                task.follow(trajectory)
            desired = task.desired(t)
            if desired is not None:
                targets[i] = desired[0]
        touched = all(s is ContactState.STANCE for s in events.state) and any(
            b in (ContactState.SWING, ContactState.DESCENDING) for b in self._previous)
        landed = [i for i in range(2) if touched and self._previous[i] in (ContactState.SWING, ContactState.DESCENDING)]
        if touched and self._recovery_open:
            self._landed(t, com, dcm)
            if not self._recovery_open and self._walk_left is not None:  # a catch landed: the walk resumes
                n, first = self._walk_left
                self._walk_left = None
                self._resume(t, com, n, first)
                self._held_until = t + self.T + self.t_ds
        elif landed and self._stepping_in[landed[0]] and t < self._walk_end:
            self._catch(t, dcm, com, landed[0])
        elif (touched and self.adjust_limits is not None and self.footsteps_given is False and t < self._walk_end
              and float(np.hypot(*(dcm - ref.dcm))) > ADJUST_THRESHOLD_M):
            self._resume(t, com)
        self._previous = events.state
        if self.plan is not plan:  # a landed recovery step re-planned it
            ref = self.plan(t)
        holding = np.array(events.active, dtype=bool)
        if t < self._recovering_until and self._step_schedule is not None:  # the CoP off a sole about to lift
            lifts = self._step_schedule.next_liftoff(t) - t <= self.recovery.shift_time  # type: ignore[union-attr]
            if (holding & ~lifts).any():
                holding &= ~lifts
        cop_cmd = self.feedback(dcm, ref.dcm, ref.dcm_velocity, self.support(holding, self._cmp_width(t, events.state)))
        self._cop = cop_cmd
        acceleration = np.array([*(self.omega**2 * (com[:2] - cop_cmd)), 0.0])
        crouch = self.recovery is not None and bool(self.recovery_steps) and not self._lateral
        height = self.com_height - (self.recovery.crouch if crouch else 0.0)  # type: ignore[union-attr]
        com_target = np.array([*ref.com, height])
        com_velocity_target = np.array([*ref.com_velocity, 0.0])
        self.com_task.set_target(com_target, com_velocity_target, acceleration)
        yaw = self.yaw_plan.heading(t)[0]
        self.orientation_task.target = pin.utils.rpyToMatrix(0.0, 0.0, yaw)
        result = self.controller.step(q, v, t)
        if self.recovery is not None and not self._recovery_open and all(
                s is ContactState.STANCE for s in events.state) and t >= self._walk_end:
            self.recover(t, dcm, com, cop_cmd)
        return BipedStep(result, events, com_target, com_velocity_target.copy(), yaw, targets, points,
                         dcm, ref.dcm, ref.cop, cop_cmd)

    def _cmp_width(self, t: float, states: Any) -> float:
        """How far beyond the soles' sides the commanded CoP may go [m] (the lateral sequence's CMP): standing on both
        soles (side by side: before any recovery step, or after the lateral sequence's), its ``hold_width``; over its
        steps, while the stepping foot is off the ground, its ``cmp_width``. Walking, only while a swing steps in
        (:meth:`_adjust`) and over a catch's step out (:meth:`_catch`), its ``cmp_width``."""
        lateral = self.recovery.lateral if self.recovery is not None else None
        if lateral is None:
            return 0.0
        if not self._recovery_open and t < self._walk_end:  # walking
            if t < self._held_until and all(s is ContactState.STANCE for s in states):  # the pause after a catch
                return lateral.hold_width
            return 0.0
        if not self._recovery_open:
            side_by_side = not self.recovery_steps or self._lateral
            return lateral.hold_width if side_by_side and all(s is ContactState.STANCE for s in states) else 0.0
        i = 0 if self.recovery_steps[-1].side is Side.LEFT else 1
        if self._walk_left is not None and all(s is ContactState.STANCE for s in states):  # a catch's hold
            return lateral.hold_width
        return lateral.cmp_width if self._lateral and states[i] is not ContactState.STANCE else 0.0

    def _retarget(self, i: int, t: float, capture: np.ndarray, trajectory: SwingTrajectory) -> SwingTrajectory:
        """A recovery step's swing re-aimed at the capture point predicted at its touchdown (until shortly before)."""
        policy, step = self.recovery, self.landing[i]
        if (policy is None or step is None or not self.recovery_steps or step is not self.recovery_steps[-1]
                or self._inward or t > trajectory.t_touchdown - RETARGET_STOP_S):
            return trajectory
        pose, _, _ = policy.landing(capture, step.side, self.sole_pose(1 - i), trajectory.t_touchdown - t)
        if np.hypot(*(pose[:2] - step.pose[:2])) < 1e-4:
            return trajectory
        trajectory = trajectory.retarget(t, np.array([pose[0], pose[1], self.ground[i]]))
        moved = replace(step, x=float(pose[0]), y=float(pose[1]), yaw=float(pose[2]))
        self.steps = tuple(moved if s is step else s for s in self.steps)
        self.recovery_steps[-1] = self.landing[i] = moved
        self.trajectories[i] = trajectory
        return trajectory

    def _adjust(self, i: int, t: float, error: np.ndarray, trajectory: SwingTrajectory) -> SwingTrajectory:
        """A walking step re-aimed by the DCM error grown to its touchdown (the planned step plus that error)."""
        step, limits = self.landing[i], self.adjust_limits
        if step is None or limits is None or t > trajectory.t_touchdown - RETARGET_STOP_S:
            return trajectory
        nominal = self._nominal[i] if self._nominal[i] is not None and self._nominal[i].t_touchdown == step.t_touchdown else None
        if nominal is None and float(np.hypot(*error)) < ADJUST_THRESHOLD_M:
            return trajectory
        nominal = nominal or step
        shift = math.exp(self.omega * (trajectory.t_touchdown - t)) * error
        stance, wanted = self.sole_pose(1 - i), np.array([nominal.x + shift[0], nominal.y + shift[1], nominal.yaw])
        lateral = self.recovery.lateral if self.recovery is not None and not self.footsteps_given else None
        if lateral is not None and step.side.sign * relative(stance, wanted)[1] < limits.min_gap:
            # pushed towards the stance sole: this foot cannot catch it without crossing; it steps in, to
            # STEP_IN_GAP_M of the stance sole, and the stance foot's next step is the catching one (_catch)
            self._stepping_in[i] = True
        if self._stepping_in[i]:
            gap = min(STEP_IN_GAP_M, limits.min_gap)
            limits = replace(limits, min_gap=gap, max_lateral_step=max(limits.max_lateral_step, limits.foot_separation - gap))
        pose = limits.clip(step.side, stance, wanted)
        if np.hypot(*(pose[:2] - step.pose[:2])) < 1e-4:
            return trajectory
        if self._nominal[i] is not nominal:
            self._nominal[i] = nominal
            self.adjusted_steps += 1
        trajectory = trajectory.retarget(t, np.array([pose[0], pose[1], self.ground[i]]))
        moved = replace(step, x=float(pose[0]), y=float(pose[1]))
        self.steps = tuple(moved if s is step else s for s in self.steps)
        self.landing[i] = moved
        self.trajectories[i] = trajectory
        return trajectory

    def _resume(self, t: float, com: np.ndarray, n: int | None = None, first: Side | None = None,
                pause: float | None = None) -> None:
        """Pushed off the plan while walking: stand ``pause`` [s] (default a step's time) on both soles, then walk the
        command from them (``n`` steps, ``first`` the first foot; default the plan's steps still to lift off)."""
        remaining = [s for s in self.steps if s.t_liftoff > t]
        if n is None or first is None:
            if not remaining:
                return
            n, first = len(remaining), remaining[0].side
        n += n % 2
        pause = self.T if pause is None else pause
        t0 = t + pause  # the pause's end: the first step's double support begins
        steps = plan_footsteps(self.command, n, step_duration=self.T, double_support=self.t_ds, limits=self.limits,
                               start_left=self.sole_pose(0), start_right=self.sole_pose(1), first=first, t0=t0)
        self._touchdowns_before = self.steps_taken
        self.resumes += pause > 0.0
        self.steps = steps
        self._step_schedule = StepSchedule(steps)
        self.detector = ContactEventDetector(self._step_schedule, t, ramp_time=self.ramp_time, force_threshold=40.0,
                                             height_tolerance=0.002, speed_tolerance=0.05)
        self.yaw_plan = YawPlan(steps, (self._sole_yaw(0), self._sole_yaw(1)))
        middle, cops = dcm_steps(steps, self.sole_pose(0), self.sole_pose(1))
        cops, durations = (np.vstack([middle, cops]), [pause]) if pause > 0.0 else (cops, [])
        self.plan = DcmPlan.plan(cops, [*durations, *([self.T] * len(steps)), REST_S],
                                 com_height=self.com_height, double_support=self.t_ds - self.ramp_time,
                                 initial_cop=self._cop, initial_com=com[:2], t0=t)
        self.trajectories, self.landing = [None, None], [None, None]
        self._walk_end = steps[-1].t_touchdown

    def _landed(self, t: float, com: np.ndarray, capture: np.ndarray) -> None:
        """A recovery step landed: the DCM plan comes to rest where the capture point is, inside the soles."""
        if any(s.t_touchdown > t + 1e-9 and s not in self.recovery_steps[-1:] for s in self.steps):
            return  # a closing step is still to come
        self._recovery_open = False
        support = self.support([True, True])
        middle = capture if support is None else support.closest_point(capture)
        if self._lateral and not self._inward:  # the lateral sequence's step out: midway, both ankles in range
            middle = 0.5 * (self._point(0)[:2] + self._point(1)[:2])
        policy = self.recovery
        ramp = policy.shift_time if policy is not None else self.t_ds
        self.plan = DcmPlan.plan(np.array([middle]), [REST_S], com_height=self.com_height, double_support=ramp,
                                 initial_cop=self._cop, initial_com=com[:2], t0=t)

    @property
    def steps_taken(self) -> int:
        """Touchdowns so far (the walk's and the recovery's)."""
        return self._touchdowns_before + sum(len(ts) for ts in self.detector.latest.touchdown_times)

    def sole_pose(self, i: int) -> np.ndarray:
        """Sole ``i``'s measured pose (x, y, yaw) [m, m, rad] at the last step's kinematics."""
        return np.array([*self._point(i)[:2], self._sole_yaw(i)])

    def recover(self, t: float, capture: np.ndarray, com: np.ndarray, cop: np.ndarray) -> bool:
        """Step at once if the capture point ``capture`` (2,) left the soles: replan steps, contacts and DCM.

        The recovery's steps (its policy's step, then, if it says so, the other foot closing beside it) replace the
        walker's; the detector, yaw plan and DCM plan are made anew from ``t`` [s], the CoM ``com``
        and the CoP ``cop`` [m] now; both soles must be on the ground. Returns whether it steps.
        """
        policy = self.recovery
        if policy is None:
            return False
        decision = policy.decide(t, capture, self.sole_pose(0), self.sole_pose(1),
                                 self.recovery_steps[-1] if self.recovery_steps else None, after_inward=self._inward)
        if decision is None:
            return False
        self._take(decision, t, com, cop)
        return True

    def _catch(self, t: float, capture: np.ndarray, com: np.ndarray, i: int) -> None:
        """Sole ``i`` landed from a walking swing pushed towards the stance sole (:meth:`_adjust`: clipped at
        ``min_gap``, it could not catch the push): the other foot's step out is the catching one.

        The standing robot's lateral sequence (:mod:`wbc.locomotion.lateral_recovery`) in mid-walk, the pushed walk's
        own swing its step in: both soles hold the capture point for :data:`CATCH_HOLD_S` (the CMP ``hold_width``
        beyond their sides), then the recovery policy's step out (its weight shift and swing), aimed
        from the measured capture point and re-aimed over the swing (:meth:`_retarget`), clipped to its reach and
        ``min_gap``, the CMP ``cmp_width`` beyond the stance sole's side; when it lands the DCM comes to rest
        between the soles and the walk resumes (:meth:`_resume`) with the steps it had left.
        """
        policy = self.recovery
        assert policy is not None and policy.lateral is not None  # (only then is _stepping_in set)
        self._stepping_in = [False, False]
        side = Side.RIGHT if i == 0 else Side.LEFT
        remaining = [s for s in self.steps if s.t_liftoff > t]
        self._walk_left = (max(len(remaining) - 1, 2), side.other)
        hold = CATCH_HOLD_S
        t_liftoff, swing = t + hold + policy.shift_time, policy.swing_time
        landing, predicted, clipped = policy.landing(capture, side, self.sole_pose(i), t_liftoff + swing - t)
        step = Footstep(side, *map(float, landing), t_liftoff, t_liftoff + swing)
        self.catches += 1
        self._take(RecoveryDecision(step, predicted, clipped, lateral=True), t, com, self._cop, hold)

    def _take(self, decision: RecoveryDecision, t: float, com: np.ndarray, cop: np.ndarray, hold: float = 0.0) -> None:
        """Take the recovery step ``decision`` from ``t`` [s] (after ``hold`` [s] on both soles, the DCM plan resting
        between them): steps, detector, yaw and DCM plans anew."""
        policy = self.recovery
        assert policy is not None
        first = decision.step
        self._inward, self._lateral = decision.inward, decision.lateral
        close = policy.close and not decision.lateral
        steps = (first, policy.closing(decision, first.t_touchdown + policy.shift_time)) if close else (first,)
        self._touchdowns_before = self.steps_taken
        self.recovery_steps.append(first)
        self.steps = steps
        self._step_schedule = StepSchedule(steps)
        self.detector = ContactEventDetector(self._step_schedule, t, ramp_time=self.ramp_time, force_threshold=40.0,
                                             height_tolerance=0.002, speed_tolerance=0.05)
        self.yaw_plan = YawPlan(steps, (self._sole_yaw(0), self._sole_yaw(1)))
        middle, cops = dcm_steps(steps, self.sole_pose(0), self.sole_pose(1))
        durations = [first.t_touchdown - t - hold, *np.diff([s.t_touchdown for s in steps]), REST_S]
        if hold > 0.0:
            cops, durations = np.vstack([middle, cops]), [hold, *durations]
        self.plan = DcmPlan.plan(cops, durations, com_height=self.com_height,
                                 double_support=policy.shift_time - self.ramp_time, initial_cop=cop,
                                 initial_com=com[:2], t0=t)
        self.trajectories, self.landing = [None, None], [None, None]
        self._recovering_until = steps[-1].t_touchdown
        self._recovery_open = True

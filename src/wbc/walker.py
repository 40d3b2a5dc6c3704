r"""A quadruped that walks on command: the planners of :mod:`wbc.locomotion` above the one contact QP.

:class:`Walker` owns a :class:`~wbc.locomotion.GaitSchedule`, a
:class:`~wbc.locomotion.ContactEventDetector`, a
:class:`~wbc.locomotion.RaibertFoothold`, each foot's
:class:`~wbc.locomotion.SwingTrajectory` and a :class:`wbc.QPController`
on one stack:

* one level, weighted: the centre of mass (its reference integrated from the
  velocity command through rate limits, with the arc's centripetal
  acceleration when turning, height held), the base's orientation (the
  commanded yaw, roll and pitch zero) at :data:`BODY_WEIGHT`, one
  :class:`wbc.SwingFootTask` per foot (idle in stance) at weight 1, the joints' standing posture at
  :data:`POSTURE_WEIGHT` and the least forces at :data:`FORCE_WEIGHT`;
* the four feet's point contacts.

The bound (:data:`BOUND`) pitches its trunk and surges its CoM on a plan
(:func:`~wbc.locomotion.plan_bound_pitch`): on one pair of feet the weight's moment about the CoM
cannot be held by a level trunk (the QP gave up the height instead), so the orbit's pitch, rate
and acceleration are the orientation task's target (the rate and acceleration as a lead of the
target about the pitch axis, :math:`k_p \delta = k_d \omega_d + \alpha_d`), the surge is added to the
CoM's reference, and the footholds are planned about the nominal path, as the crawl's sway.

One level, not two: a lexicographic QP's solution can jump when a bound
starts or stops binding on the first level (the set of its optima changes
shape), and the ramped force bounds bind at every lift-off and touchdown;
one strictly convex QP's solution moves continuously with its bounds. On the
command profile of ``examples/go2_command_profile.csv`` two levels gave
one-step torque changes up to 64 % of a joint's limit (a profile of the same legs), one level 13 %.

Each step, :meth:`Walker.step` takes the state and each foot's measured
normal force [N], height above the ground [m] and vertical velocity [m/s]
(from the application: no module here reads a simulator), advances the
detector, and: a foot that touched down gets its contact back with the
normal-force bound ramping up from zero; a foot whose lift-off is due has
its bound ramped from the force it carries down to zero (one step at zero),
then its contact removed and its swing planned from where it is to the Raibert foothold,
re-planned (:meth:`~wbc.locomotion.SwingTrajectory.retarget`) during the
first :data:`REPLAN_SHARE` of the swing; a foot late to land descends at
:data:`DESCENT_MPS` until it touches.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc.balance_stack import CONTACT_KD, CONTACT_KP, MIN_NORMAL_FORCE, MU, SOLVER
from wbc.contact_switching import Switch, switch_contact
from wbc.contacts import foot_contacts
from wbc.exceptions import NoSolutionFound, TaskDefinitionError
from wbc.locomotion import (
    BoundPitchPlan,
    ContactEventDetector,
    ContactState,
    CrawlSway,
    Gait,
    GaitSchedule,
    Quintic,
    RaibertFoothold,
    SwingTrajectory,
    plan_bound_pitch,
    support_phases,
)
from wbc.qp_controller import QPController
from wbc.robots.legged import stance
from wbc.stack import Stack
from wbc.tasks import BaseOrientationTask, CoMTask, ContactForceTask, JointPostureTask, SwingFootTask
from wbc.tasks.acceleration_gains import renamed_keyword

if TYPE_CHECKING:
    from wbc.controller import StepResult
    from wbc.locomotion import ContactEvents, SwayPlan
    from wbc.robot import Robot

__all__ = ["Walker", "WalkStep"]

logger = logging.getLogger(__name__)

#: Share of a swing during which its foothold is re-planned [-].
REPLAN_SHARE = 0.6
#: Speed at which a foot late to land keeps descending [m/s].
DESCENT_MPS = 0.3
#: The command's rate limits: linear [m/s²] and yaw [rad/s²] (a step in the command is followed smoothly).
ACCELERATION_LIMIT, YAW_ACCELERATION_LIMIT = 1.0, 2.0
#: Largest distance the CoM reference leads the CoM horizontally [m] (a leash: a stalled robot's reference waits).
LEASH_M = 0.05
#: A touchdown within this of its scheduled time is on time [s]. The trot's swing (0.18 s, apex 7 cm) is within
#: 0.8 mm of the ground for its last 10 ms: the stance feet's sinking into MuJoCo's soft floor (2-3 mm) and the
#: swing's tracking error (0.5 mm rms) are larger, so the first touch falls anywhere in them (measured: 3.6 to
#: 5 ms before the schedule, MuJoCo's first force and the detector alike).
TOUCHDOWN_TOLERANCE_S = 0.01
#: The CoM's and the base orientation's weight beside the swing tasks' 1 [-]: the swings give way to the body.
BODY_WEIGHT = 10.0
#: The standing posture's weight [-].
POSTURE_WEIGHT = 1e-3
#: The least-forces task's weight [-]: it spreads the load over the feet in contact, so a landing foot's force
#: rises with its bound rather than waiting at zero and then jumping.
FORCE_WEIGHT = 3e-3
#: The crawl's gait (:meth:`Gait.walk`): its CoM reference is swayed over the support triangles
#: (:class:`~wbc.locomotion.CrawlSway`); every other gait's moves straight along the command.
CRAWL = "walk"
#: The crawl's CoM is over a triangle this long before its foot's lift-off [s]: the ramp of the lifting
#: foot's force bound (0.02 s) and a margin for the CoM's tracking.
SWAY_LEAD_S = 0.04
#: Along the heading, the crawl's nominal CoM (the command integrated) stays within this of its swayed
#: reference [m] (the sway's own excursion along it is under 1 cm): a crawl held back by its footholds (its
#: first steps out of a sideways trot) does not catch up more than this afterwards.
SWAY_LEASH_M = 0.03
#: The crawl's CoM's planned distance inside its triangle at the lift-off [m] and at the touchdown [m]: nearer
#: the edge at the touchdown, the landing foot takes its share of the weight sooner (the CoM far across the
#: diagonal from it leaves it none, and an unloaded foot just landed slides on MuJoCo's floor).
SWAY_MARGIN_M, SWAY_END_MARGIN_M = 0.02, 0.013
#: The sway is planned from this long before the crawl's first lift-off [s] (from a stand or a trot) ...
SWAY_AHEAD_S = 0.4
#: ... and its plans before the crawl begins leave at least this long to the first phase [s]: a phase that
#: starts sooner (a crawl asked for less than this before its first lift-off) starts then, or is left out.
SWAY_START_S = 0.3
#: The bound's gait (:meth:`Gait.bound`): its trunk pitches and surges on a plan (:func:`plan_bound_pitch`).
BOUND = "bound"
#: The bound's pitch and surge reach their orbit from rest over this long before its start [s] (four feet
#: down), and go back to rest over this long after it [s].
BOUND_ENTRY_S, BOUND_EXIT_S = 0.3, 0.3
#: A bound asked for while walking follows a stand this long [s] (its entry from the trot's diagonal pairs
#: sagged the base to 0.165 m, half its height): the last swings land, then the entry on four feet.
BOUND_STAND_S = 0.4
#: The share of the supports' pitch moment the bound's trunk pitch carries [-]; the rest, a fore-aft surge of
#: the CoM (its horizontal force at the CoM's height).
BOUND_PITCH_SHARE = 0.7


@dataclass(frozen=True)
class WalkStep:
    """One step of the walker: the controller's result and what the logs need.

    Attributes:
        result: The controller's :class:`wbc.StepResult` (``tau`` actuated, ``forces`` by contact name).
        events: The detector's :class:`~wbc.locomotion.ContactEvents`.
        com_target: The CoM reference ``(3,)`` [m] and com_velocity its velocity ``(3,)`` [m/s], world.
        yaw_target: The commanded yaw [rad].
        swing_targets: Each foot's swing target ``(n_feet, 3)`` [m], NaN in stance.
        swing_positions: Each foot's contact point ``(n_feet, 3)`` [m], world.
    """

    result: StepResult
    events: ContactEvents
    com_target: np.ndarray
    com_velocity: np.ndarray
    yaw_target: float
    swing_targets: np.ndarray
    swing_positions: np.ndarray


class Walker:
    """Walk a quadruped on a velocity command with the contact QP.

    Args:
        robot: The floating-base quadruped (its ``feet`` in the gaits' order FL, FR, RL, RR).
        gait: The gait after ``start`` [s] (the robot stands before); default a trot.
        start: When the gait begins [s].
        apex: Swing apex above the ground [m].
        ramp_time: The contact force bound's ramp [s].
        com_stiffness: The CoM task's stiffness [N/m] (critically damped).
        orientation_kp: The base orientation's ``kp`` [1/s²] (critically damped); default 400.
        swing_kp: The swing tasks' ``kp`` [1/s²] (critically damped); default 1500.
        posture_kp: The standing posture's ``kp`` [1/s²] (critically damped); default 50.
        solver: The QP solver.
        compiled: Run the controller's compiled step (``False``: the numpy reference path alone).
        posture_weight: The standing posture's weight on the one level [-].
        force_weight: The least-forces task's weight [-].
        orientation_stiffness, swing_stiffness, posture_stiffness: Deprecated names of ``orientation_kp``,
            ``swing_kp``, ``posture_kp`` (a :class:`DeprecationWarning`).
    """

    def __init__(self, robot: Robot, gait: Gait | None = None, start: float = 0.5, apex: float = 0.07,
                 ramp_time: float = 0.02, com_stiffness: float = 2000.0, orientation_kp: float | None = None,
                 swing_kp: float | None = None, posture_kp: float | None = None, solver: str = SOLVER,
                 compiled: bool = True, posture_weight: float = POSTURE_WEIGHT,
                 force_weight: float = FORCE_WEIGHT, *, orientation_stiffness: float | None = None,
                 swing_stiffness: float | None = None, posture_stiffness: float | None = None) -> None:
        orientation_kp = renamed_keyword("Walker", "orientation_kp", orientation_kp, "orientation_stiffness",
                                         orientation_stiffness, "1/s²")
        swing_kp = renamed_keyword("Walker", "swing_kp", swing_kp, "swing_stiffness", swing_stiffness, "1/s²")
        posture_kp = renamed_keyword("Walker", "posture_kp", posture_kp, "posture_stiffness", posture_stiffness,
                                     "1/s²")
        orientation_kp = 400.0 if orientation_kp is None else orientation_kp
        swing_kp = 1500.0 if swing_kp is None else swing_kp
        posture_kp = 50.0 if posture_kp is None else posture_kp
        self.robot, self.apex, self.ramp_time = robot, apex, ramp_time
        self.feet = robot.feet
        self.schedule = GaitSchedule(Gait.stand(period=start) if start > 0.0 else Gait.stand(), 0.0)
        self.schedule.request(Gait.trot(0.4, 0.55) if gait is None else gait, start)
        self.detector = ContactEventDetector(self.schedule, 0.0, ramp_time=ramp_time, force_threshold=15.0,
                                             height_tolerance=0.004, speed_tolerance=0.1,
                                             timing_tolerance=TOUCHDOWN_TOLERANCE_S)
        stack = Stack(robot)
        self.com_task = CoMTask(robot, stiffness=com_stiffness)
        self.orientation_task = BaseOrientationTask(robot, kp=orientation_kp)
        stack.add(self.com_task, priority=0, weight=BODY_WEIGHT)
        stack.add(self.orientation_task, priority=0, weight=BODY_WEIGHT)
        self.contacts = foot_contacts(robot, mu=MU, min_normal_force=MIN_NORMAL_FORCE, kp=CONTACT_KP, kd=CONTACT_KD)
        self.swing_tasks = [SwingFootTask(robot, c.frame, kp=swing_kp, offset=c.offset)
                            for c in self.contacts]
        for task in self.swing_tasks:
            stack.add(task, priority=0)
        stack.add(JointPostureTask(robot, kp=posture_kp, target=stance(robot)), priority=0,
                  weight=posture_weight)
        stack.add(ContactForceTask(robot), priority=0, weight=force_weight)
        for contact in self.contacts:
            stack.add_contact(contact)
        self.controller = QPController(stack, solver, compiled=compiled)
        self.weight = robot.mass * 9.81
        self._data = robot.pin_model.createData()
        q0 = stance(robot)
        pin.framesForwardKinematics(robot.pin_model, self._data, q0)
        base = q0[:3]
        #: The feet's standing positions in the base's yawed frame (x, y) [m]: the "hips" of the footholds.
        self.hips = np.array([self._point(i)[:2] - base[:2] for i in range(len(self.feet))])
        #: The footholds: Raibert's with the capture point's gain of the standing height, sqrt(z / g).
        self.raibert = RaibertFoothold(com_height=float(base[2]), reach=0.12, friction=MU)
        self.command = np.zeros(3)
        #: The command the reference follows: :attr:`command` through the rate limits (zero while standing).
        self.smoothed = np.zeros(3)
        self.trajectories: list[SwingTrajectory | None] = [None] * len(self.feet)
        self._plan = [False] * len(self.feet)  # a swing to plan at the foot's next swing step
        self._previous: tuple[ContactState, ...] = ()
        self._reference: np.ndarray | None = None  # CoM x, y, z [m] and yaw [rad]
        self._t = 0.0
        self._touchdowns: tuple[float, np.ndarray, float] | None = None  # (asked at, the answer, valid until)
        #: The crawl's CoM sway planner (:class:`~wbc.locomotion.CrawlSway`), re-planned at each touchdown.
        self.sway = CrawlSway(margin=SWAY_MARGIN_M, end_margin=SWAY_END_MARGIN_M)
        self._sway_plan: SwayPlan | None = None
        self._sway_exit: Quintic | None = None  # the sway's offset decaying after the crawl
        self._sway_offset = np.zeros(2)  # the last step's reference less the nominal (x, y) [m]
        model = robot.pin_model
        pin.ccrba(model, self._data, q0, np.zeros(model.nv))
        com0 = pin.centerOfMass(model, self._data, q0)
        pin.framesForwardKinematics(model, self._data, q0)
        feet0 = np.array([self._point(i) for i in range(len(self.feet))])
        #: The bound's single rigid body: the pairs' places along x from the CoM [m], the mass [kg], the
        #: centroidal :math:`I_{yy}` [kg·m²] and the CoM's height above the feet [m], all standing.
        self.bound_body = (float(np.mean(feet0[:2, 0]) - com0[0]), float(np.mean(feet0[2:, 0]) - com0[0]),
                           float(robot.mass), float(self._data.Ig.inertia[1, 1]),
                           float(com0[2] - np.mean(feet0[:, 2])))
        self._bound_plan: BoundPitchPlan | None = None
        self._bound_moves: tuple[Quintic, Quintic] | None = None  # the entry's or the exit's quintics
        self._bound_exit = False

    def _carried(self, name: str) -> float:
        """The normal force the contact ``name`` carried at the last step [N] (the weight before any step)."""
        forces = self.controller.forces  # (the last step's, made on demand after a compiled step)
        return float(forces[name][2]) if name in forces else self.weight

    def set_command(self, vx: float, vy: float, yaw_rate: float) -> None:
        """The velocity command in the base's yawed frame: forward, left [m/s], and the yaw rate [rad/s]."""
        self.command = np.array([vx, vy, yaw_rate], dtype=float)

    def request(self, gait: Gait, t: float) -> float:
        """Switch to ``gait`` at the first cycle boundary after ``t`` [s] (:meth:`GaitSchedule.request`).

        From a stand the boundary is the first one at least two ramps after ``t`` (:attr:`ramp_time`): the
        first feet to lift have their force bounds ramped to zero before, as at every lift-off. The bound
        asked for while walking starts after a stand of :data:`BOUND_STAND_S` from that boundary: its
        pitch's entry (:data:`BOUND_ENTRY_S`) needs four feet down.
        """
        standing = all(s is ContactState.STANCE for s in self._previous) and self.schedule.gait(t).duty >= 1.0
        at = t
        if gait.name == BOUND and not standing and self.schedule.gait(t).duty < 1.0:  # on four feet first
            at = self.schedule.request(Gait.stand(self.feet, period=0.1), t) + BOUND_STAND_S
        start = self.schedule.request(gait, at + 2.0 * self.ramp_time if standing else at)
        self._touchdowns = None  # the schedule's events change
        if not standing:  # the feet's next events, read at their last touchdown or lift-off, may have moved
            self.detector.reschedule(t)
        if standing:  # the feet hold lift-offs of the stand (none): start the detector again on the new schedule
            self.detector = ContactEventDetector(self.schedule, t, ramp_time=self.ramp_time, force_threshold=15.0,
                                                 height_tolerance=0.004, speed_tolerance=0.1,
                                                 timing_tolerance=TOUCHDOWN_TOLERANCE_S)
        return start

    def _next_touchdowns(self, t: float) -> np.ndarray:
        """:meth:`GaitSchedule.next_touchdown` at ``t``, asked again only once ``t`` nears one of its answers.

        Each foot's first touchdown after ``t`` stays the same until ``t`` reaches it (the schedule's events
        are fixed until :meth:`request` adds a gait); ``t`` within 1 µs of one asks the schedule.
        """
        kept = self._touchdowns
        if kept is not None and kept[0] <= t < kept[2]:
            return kept[1]
        touchdowns = self.schedule.next_touchdown(t)
        finite = touchdowns[np.isfinite(touchdowns)]
        self._touchdowns = (t, touchdowns, float(finite.min()) - 1e-6 if finite.size else -math.inf)
        return touchdowns

    def _point(self, i: int) -> np.ndarray:
        contact = self.contacts[i]
        placement = self._data.oMf[contact.frame_id]
        return placement.translation + placement.rotation @ contact.offset

    def _advance_reference(self, t: float, com: np.ndarray, sway: np.ndarray | None = None,
                           anchor: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, float]:
        if self._reference is None:
            self._reference = np.array([com[0], com[1], com[2], 0.0])
        ref, dt = self._reference, max(t - self._t, 0.0)
        yaw = ref[3]
        c, s = math.cos(yaw), math.sin(yaw)
        walking = self.schedule.gait(t).duty < 1.0
        wanted = self.command.tolist() if walking else [0.0, 0.0, 0.0]
        smoothed = []  # each through its rate limit: s + clip(w - s, -l dt, l dt), in floats
        for w, sm, limit in zip(wanted, self.smoothed.tolist(),
                                (ACCELERATION_LIMIT, ACCELERATION_LIMIT, YAW_ACCELERATION_LIMIT), strict=True):
            step = limit * dt
            smoothed.append(sm + min(max(w - sm, -step), step))
        self.smoothed = np.array(smoothed)
        vx, vy, wz = smoothed
        velocity = np.array([c * vx - s * vy, s * vx + c * vy, 0.0])
        ref[0] += velocity[0] * dt
        ref[1] += velocity[1] * dt
        ref[3] += wz * dt
        held = com[:2] if sway is None else com[:2] - sway  # the crawl's CoM less its planned sway
        lead = ref[:2] - held
        if np.linalg.norm(lead) > LEASH_M:
            ref[:2] = held + lead * (LEASH_M / np.linalg.norm(lead))
        if anchor is not None:  # the crawl: the nominal no further than SWAY_LEASH_M ahead of (behind) its sway
            along = (ref[0] - anchor[0]) * c + (ref[1] - anchor[1]) * s
            if abs(along) > SWAY_LEASH_M:
                excess = along - math.copysign(SWAY_LEASH_M, along)
                ref[0] -= excess * c
                ref[1] -= excess * s
        return ref[:3].copy(), velocity, float(ref[3])

    def _centripetal(self, velocity: np.ndarray) -> np.ndarray:
        """The reference's acceleration on its arc, :math:`\\dot\\psi\\,\\hat z \\times v` [m/s²]."""
        return self.smoothed[2] * np.array([-velocity[1], velocity[0], 0.0])

    def step(self, q: np.ndarray, v: np.ndarray, t: float, normal_force: Any, height: Any,
             vertical_velocity: Any) -> WalkStep:
        """One control step at Pinocchio's ``(q, v)`` and time ``t`` [s] with each foot's measurements.

        Args:
            q, v: Pinocchio's configuration and velocity.
            t: Time [s].
            normal_force: Each foot's measured normal force ``(n_feet,)`` [N].
            height: Each foot's contact point's height above the ground ``(n_feet,)`` [m].
            vertical_velocity: Its vertical velocity ``(n_feet,)`` [m/s].
        """
        model, data = self.robot.pin_model, self._data
        # The centre of mass's pass computes the joints' placements too; then only the feet's frames.
        # (Per-step Python is kept short: the controller's compiled step takes a few hundred µs, and an
        # attribute set to the value it holds would still count as an edit the compiled step writes again.)
        com = pin.centerOfMass(model, data, q)
        for contact in self.contacts:
            pin.updateFramePlacement(model, data, contact.frame_id)
        events = self.detector.update(t, normal_force, height, vertical_velocity)
        crawl = self._sway_plan is not None or self.schedule.gait(t + SWAY_AHEAD_S).name == CRAWL
        sway = self._sway_offset if crawl else None
        anchor = self._sway_plan(t)[0] if crawl and self._sway_plan is not None else None
        bound = self._bound_reference(t)
        if bound is not None:  # the bound's surge, along the heading, as the crawl's sway is held
            yaw0 = float(self._reference[3]) if self._reference is not None else 0.0
            heading = np.array([math.cos(yaw0), math.sin(yaw0), 0.0])
            sway, sway_velocity = bound[1][0] * heading[:2], bound[1][1] * heading[:2]  # footholds about the nominal
        com_target, com_velocity, yaw = self._advance_reference(t, com, sway, anchor)
        com_task = self.com_task  # its set_target, without checking the numbers made here
        pitch = 0.0
        if bound is not None:
            (theta, omega, alpha), surge = bound
            com_task.target, com_task.target_velocity = com_target + surge[0] * heading, com_velocity + surge[1] * heading
            com_task.target_acceleration = self._centripetal(com_velocity) + surge[2] * heading
            com_target, com_velocity = com_task.target, com_task.target_velocity
            task = self.orientation_task  # velocity and feedforward as a lead of the target, about the one axis
            pitch = theta + (task.kd * omega + alpha) / max(task.kp, 1e-9)
        elif crawl:
            com_target, com_velocity, acceleration, sway, sway_velocity = self._crawl_reference(
                t, q, com, com_target, com_velocity, events)
            com_task.target, com_task.target_velocity = com_target, com_velocity
            com_task.target_acceleration = acceleration
        else:
            com_task.target, com_task.target_velocity = com_target, com_velocity
            com_task.target_acceleration = self._centripetal(com_velocity)
        wz = self.smoothed[2]
        lead = self.orientation_task.kd * wz / max(self.orientation_task.kp, 1e-9)
        self.orientation_task.target = pin.utils.rpyToMatrix(0.0, pitch, yaw + lead)
        quaternion = q[3:7]  # the base's rotation (robot.base_rotation; the controller checks the state)
        R = pin.Quaternion(quaternion / float(np.linalg.norm(quaternion))).toRotationMatrix()
        base_velocity = R @ v[:3]
        base_yaw = math.atan2(R[1, 0], R[0, 0])
        cy, sy = math.cos(base_yaw), math.sin(base_yaw)
        targets = np.full((len(self.feet), 3), np.nan)
        points = np.array([self._point(i) for i in range(len(self.feet))])
        touchdowns: np.ndarray | None = None
        for i, (contact, task) in enumerate(zip(self.contacts, self.swing_tasks, strict=True)):
            state = events.state[i]
            before = self._previous[i] if self._previous else ContactState.STANCE
            switch = switch_contact(contact, state, before, float(events.force_scale[i]),
                                    lambda name=contact.name: self._carried(name), self.weight)
            if switch is Switch.STANCE:
                if task.active:
                    task.idle()
            elif switch is Switch.RELEASING:
                task.idle()
                self._plan[i] = True
            elif switch is not Switch.LIFTING:
                if switch is Switch.LIFTED:
                    self._plan[i] = True
                if state is ContactState.SWING and touchdowns is None:
                    touchdowns = self._next_touchdowns(t)
                t_td = float(touchdowns[i]) if state is ContactState.SWING else math.inf
                hip = np.array([q[0] + cy * self.hips[i, 0] - sy * self.hips[i, 1],
                                q[1] + sy * self.hips[i, 0] + cy * self.hips[i, 1], q[2]])
                vx, vy = self.smoothed[:2]
                command = np.array([cy * vx - sy * vy, sy * vx + cy * vy]) if math.isfinite(t_td) else 0.0
                base, velocity = q[:3], base_velocity
                if sway is not None:  # the crawl's footholds about the nominal path, its sway's velocity no error
                    hip[:2] -= sway
                    base = q[:3] - np.array([sway[0], sway[1], 0.0])
                    velocity = base_velocity - np.array([sway_velocity[0], sway_velocity[1], 0.0])
                trajectory = self.trajectories[i]
                if state is ContactState.SWING and self._plan[i]:
                    self._plan[i] = False
                    foothold = self._foothold(hip, base, velocity, command, t, t_td)
                    trajectory = SwingTrajectory.plan(points[i], foothold, t, max(t_td - t, 1e-3), self.apex)
                elif (state is ContactState.SWING and trajectory is not None
                      and t < trajectory.t_liftoff + REPLAN_SHARE * trajectory.duration and t_td > t):
                    trajectory = trajectory.retarget(t, self._foothold(hip, base, velocity, command, t, t_td))
                self.trajectories[i] = trajectory
                if state is ContactState.DESCENDING and trajectory is not None:
                    late = t - trajectory.t_touchdown
                    p = trajectory.touchdown.copy()
                    p[2] -= DESCENT_MPS * late
                    task.set_target(p, [0.0, 0.0, -DESCENT_MPS])
                elif trajectory is not None and (task.trajectory is not trajectory or task.target is not None):
                    task.follow(trajectory)
                desired = task.desired(t)
                if desired is not None:
                    targets[i] = desired[0]
        self._previous = events.state
        self._t = t
        result = self.controller.step(q, v, t)
        return WalkStep(result, events, com_target, com_velocity, yaw, targets, points)

    def _bound_reference(self, t: float) -> tuple[np.ndarray, np.ndarray] | None:
        """The bound's planned pitch ``(theta, omega, alpha)`` and surge ``(x, v, a)`` at ``t``, or ``None``.

        The orbit (:func:`~wbc.locomotion.plan_bound_pitch`, at the command's forward speed) is planned
        :data:`BOUND_ENTRY_S` before the bound starts and reached from rest by quintics (four feet down);
        after the bound, quintics from the orbit's state take it back to rest over :data:`BOUND_EXIT_S`.
        """
        now, ahead = self.schedule.gait(t), self.schedule.gait(t + BOUND_ENTRY_S)
        plan = self._bound_plan
        if BOUND in (now.name, ahead.name):
            gait = now if now.name == BOUND else ahead
            start = max(s for s, _ in self.schedule.segments if s <= (t if now.name == BOUND else t + BOUND_ENTRY_S))
            if plan is None or plan.t0 != start or self._bound_exit:
                plan = plan_bound_pitch(gait, start, *self.bound_body, speed=float(self.command[0]),
                                        pitch_share=BOUND_PITCH_SHARE)
                self._bound_plan, self._bound_exit = plan, False
                self._bound_moves = plan.entry(start, BOUND_ENTRY_S) if start > t else None
            if self._bound_moves is not None and t < start:
                return np.array(self._bound_moves[0](t)), np.array(self._bound_moves[1](t))
            return plan(t)
        if plan is None:
            return None
        if not self._bound_exit:
            self._bound_moves = BoundPitchPlan.exit(t, BOUND_EXIT_S, *plan(t))
            self._bound_exit = True
        moves = self._bound_moves
        if moves is None or t >= moves[0].t1:
            self._bound_plan = self._bound_moves = None
            self._bound_exit = False
            return None
        return np.array(moves[0](t)), np.array(moves[1](t))

    def _crawl_reference(self, t: float, q: np.ndarray, com: np.ndarray, nominal: np.ndarray,
                         nominal_velocity: np.ndarray,
                         events: ContactEvents) -> tuple[np.ndarray, ...]:
        """The crawl's CoM reference: position, velocity, acceleration ``(3,)``, and the sway's offset and velocity.

        The sway (:class:`~wbc.locomotion.CrawlSway`) is planned when the crawl is :data:`SWAY_AHEAD_S` away and
        again at each touchdown, from the last plan's state (the reference stays C²), over the next three
        phases: the feet where they stand, and each foot that lifts before a phase where its predicted
        foothold puts it (Raibert's about the nominal path at the commanded velocity). The nominal path is the
        command's (its rate limit left out), from the crawl's first lift-off when it starts from a stand. After
        the crawl the sway's offset from the nominal reference decays to zero over the planner's ``tail``
        (a quintic from its position and velocity), then the plan is dropped.
        """
        walking = CRAWL in (self.schedule.gait(t).name, self.schedule.gait(t + SWAY_AHEAD_S).name)
        plan, zero = self._sway_plan, np.zeros(2)
        if plan is not None and not walking:
            if self._sway_exit is None:
                p, v, _ = plan(t)
                self._sway_exit = Quintic.from_boundary(t, self.sway.tail, (p - nominal[:2], v - nominal_velocity[:2],
                                                                            zero), (zero, zero, zero))
            offset, offset_velocity, offset_acceleration = self._sway_exit(t)
            if t >= self._sway_exit.t1:
                self._sway_plan = self._sway_exit = None
            self._sway_offset = offset
            base = self._centripetal(nominal_velocity)
            return (nominal + np.array([offset[0], offset[1], 0.0]),
                    nominal_velocity + np.array([offset_velocity[0], offset_velocity[1], 0.0]),
                    base + np.array([offset_acceleration[0], offset_acceleration[1], 0.0]), offset, offset_velocity)
        touched = any(s is ContactState.STANCE and b in (ContactState.SWING, ContactState.DESCENDING)
                      for s, b in zip(events.state, self._previous, strict=False))
        if walking and (plan is None or touched):
            self._sway_exit = None
            yaw = float(self._reference[3]) if self._reference is not None else 0.0
            cy, sy = math.cos(yaw), math.sin(yaw)
            vx, vy = float(self.command[0]), float(self.command[1])
            velocity = np.array([cy * vx - sy * vy, sy * vx + cy * vy, 0.0])  # the command, in the world
            moving = self.schedule.gait(t).duty < 1.0
            moving_crawl = self.schedule.gait(t).name == CRAWL  # (before it, another gait's touchdowns re-plan)
            first = t if moving else float(np.min(self.schedule.next_liftoff(t)))
            line = nominal[:2] - velocity[:2] * max(first - t, 0.0) if math.isfinite(first) else nominal[:2]
            start = plan(t) if plan is not None else (nominal[:2].copy(), nominal_velocity[:2].copy(), zero)
            R = pin.Quaternion(q[3:7] / float(np.linalg.norm(q[3:7]))).toRotationMatrix()
            c, s = R[0, 0], R[1, 0]
            norm = math.hypot(c, s)
            c, s = c / norm, s / norm
            base = q[:3] - np.array([com[0] - nominal[0], com[1] - nominal[1], 0.0])  # about the nominal path

            def foothold(i: int, t_td: float) -> np.ndarray:
                hip = np.array([base[0] + c * self.hips[i, 0] - s * self.hips[i, 1],
                                base[1] + s * self.hips[i, 0] + c * self.hips[i, 1], base[2]])
                return self._foothold(hip, base, velocity, velocity[:2], t, t_td)

            positions = np.array([self._point(i) for i in range(len(self.feet))])
            for i, state in enumerate(events.state):
                trajectory = self.trajectories[i]
                if state in (ContactState.SWING, ContactState.DESCENDING) and trajectory is not None:
                    positions[i] = trajectory.touchdown
            try:
                phases = support_phases(self.schedule, t, positions, foothold, SWAY_LEAD_S, gait=CRAWL)
                plan = self.sway.plan(t, start, line, velocity[:2], phases,
                                      first_transition=None if moving_crawl else SWAY_START_S)
            except (NoSolutionFound, TaskDefinitionError) as error:  # feet in a line, a fallen robot: no triangles
                logger.warning("crawl sway not re-planned at t = %.4f s (%s): the last plan is kept", t, error)
            self._sway_plan = plan
        if plan is None:  # (not reached: a crawl has a plan from its first step)
            return (nominal, nominal_velocity, self._centripetal(nominal_velocity), zero, zero)
        p, v, a = plan(t)
        self._sway_offset = p - nominal[:2]
        return (np.array([p[0], p[1], nominal[2]]), np.array([v[0], v[1], 0.0]), np.array([a[0], a[1], 0.0]),
                p - nominal[:2], v - nominal_velocity[:2])

    def _foothold(self, hip: np.ndarray, base: np.ndarray, velocity: np.ndarray, command: Any, t: float,
                  t_td: float) -> np.ndarray:
        gait = self.schedule.gait(t_td - 1e-6 if math.isfinite(t_td) else t)
        ahead = max(t_td - t, 0.0) if math.isfinite(t_td) else 0.0
        return self.raibert(hip, velocity, np.asarray(command, dtype=float) * np.ones(2), gait.stance_duration,
                            yaw_rate=float(self.smoothed[2]), base_position=base, time_to_touchdown=ahead)

r"""The compiled control step: the shipped two-level stacks in one kernel call when no limit is active.

On most steps of a tracking task no limit is active, and the prioritised QP
of :class:`~wbc.qp_controller.QPController` reduces to its equality-first,
closed-form path: level 0 as equalities, level 1's objective, the KKT
system, and a check that its solution meets every limit (it is then the
QP's optimum: the inequalities only cut the feasible set). In Python, that
path is about 25 small calls of glue around Pinocchio; here it is
Pinocchio's calls and one compiled kernel, :func:`wbc._kernels.two_level_step`,
made of the same formulas (the shared ``_into`` kernels), its temporaries in one
workspace.

It applies to a stack of exactly two levels (see :func:`plan`):

* level 0: one translational :class:`~wbc.tasks.OSCTask` or
  :class:`~wbc.tasks.ImpedanceTask` (no orientation rows);
* level 1: one :class:`~wbc.tasks.PostureTask` or
  :class:`~wbc.tasks.JointDampingTask` of weight 1;
* limits: at most one each of :class:`~wbc.limits.TorqueLimit`,
  :class:`~wbc.limits.JointPositionLimit` and
  :class:`~wbc.limits.JointVelocityLimit`, the joint limits with a torque rate
  (as :func:`wbc.limits.default_limits` builds them).

That covers :func:`wbc.stacks.impedance_controller` and
:func:`wbc.stacks.osc_controller`. When a limit would be active (or the
limits contradict, or the KKT system is singular) the kernel says so and the
controller runs the general solve on the same step, so the compiled step
never changes an answer, only its cost (``tests/test_compiled_step.py``
compares the two on runs and random states). Task and limit parameters are
read from the objects every step: changing a gain takes effect at once.
"""

from __future__ import annotations

import time
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from wbc._kernels import two_level_step, two_level_workspace
from wbc.limits import JointPositionLimit, JointVelocityLimit, TorqueLimit
from wbc.limits.limit import JERK_SHARE
from wbc.tasks import ImpedanceTask, JointDampingTask, OSCTask, PostureTask

if TYPE_CHECKING:
    from wbc.qp_controller import QPController
    from wbc.state import RobotState

_WORLD = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_EMPTY = np.zeros(0)
_ZERO6 = np.zeros(6)

#: ``clip`` of :func:`wbc._kernels.two_level_step`: no clip, the robot's box, the torque limit's band.
_NO_CLIP, _BOX, _BAND = 0, 1, 2


class CompiledStep:
    """The compiled step of one controller (build it with :func:`plan`).

    Attributes:
        steps: Steps it produced the torque on.
        declined: Steps it handed to the general solve (a limit active).
    """

    def __init__(self, controller: QPController) -> None:
        self.controller = controller
        robot = controller.robot
        self.model = robot.pin_model
        self.data = controller._data
        self.upper_only = robot._upper_only
        self.zero_v = robot._zero_v
        levels = controller.qp.levels
        self.task: OSCTask | ImpedanceTask = levels[0][0]  # type: ignore[assignment]
        self.below: PostureTask | JointDampingTask = levels[1][0]  # type: ignore[assignment]
        self.frame_id = self.task.frame_id
        self.osc = isinstance(self.task, OSCTask)
        self.posture = isinstance(self.below, PostureTask)
        limits = controller.limits
        self.torque = next((lim for lim in limits if isinstance(lim, TorqueLimit)), None)
        self.position = next((lim for lim in limits if isinstance(lim, JointPositionLimit)), None)
        self.velocity = next((lim for lim in limits if isinstance(lim, JointVelocityLimit)), None)
        self.clip = _NO_CLIP if not limits else (_BAND if self.torque is not None else _BOX)
        self.robot_tau_max = robot.limits.tau_max
        n = robot.nv
        self.tau = np.empty(n)
        self.ddq = np.empty(n)
        self.force = np.empty(3)
        self.workspace = np.empty(two_level_workspace(n))
        self.steps = 0
        self.declined = 0

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> tuple[np.ndarray, float] | None:
        """Return ``(tau, dynamics_us)`` for a validated state, or ``None`` to run the general solve.

        On success the task's wrench, the limits' memory of the command and
        the controller's ``last_ddq`` are updated as the general path does.
        """
        clock = time.perf_counter_ns
        start = clock()
        model, data, fid = self.model, self.data, self.frame_id
        pin.forwardKinematics(model, data, q, v, self.zero_v)
        pin.computeJointJacobians(model, data)
        placement = pin.updateFramePlacement(model, data, fid)
        J6 = pin.getFrameJacobian(model, data, fid, _WORLD)
        # The impedance law does not use Jdot v: spare its call.
        jdv6 = pin.getFrameClassicalAcceleration(model, data, fid, _WORLD).vector if self.osc else _ZERO6
        M_raw = pin.crba(model, data, q)
        h = pin.nonLinearEffects(model, data, q, v)
        dynamics_us = (clock() - start) * 1e-3
        task, below = self.task, self.below
        x_d, xd_d, xdd_d = task.target(t)
        if self.osc:
            K, D, zeta, D_fixed, Kq = task.stiffness, _EMPTY, task.damping_ratio, task.fixed_damping(), _EMPTY  # type: ignore[union-attr]
        else:
            gains = task.gains  # type: ignore[union-attr]
            K, D, zeta, D_fixed, Kq = gains.stiffness, gains.damping, 0.0, _EMPTY, task.joint_damping  # type: ignore[union-attr]
        if self.posture:
            K_post, q_post = below.stiffness, below.target  # type: ignore[union-attr]
        else:
            K_post, q_post = _EMPTY, q
        tl, pl, vl = self.torque, self.position, self.velocity
        if tl is not None:
            banded = tl.rate is not None and tl.previous is not None
            tau_max, tq_prev, tq_rate = tl.tau_max, tl.previous if banded else h, tl.rate if banded else tl.tau_max
        else:
            banded, tau_max, tq_prev, tq_rate = False, self.robot_tau_max, h, self.robot_tau_max
        if pl is not None:
            p_has = pl.previous is not None
            q_lo, q_up, a_max, p_rate, p_prev = pl.q_lower, pl.q_upper, pl.a_max, pl.torque_rate, pl.previous if p_has else h
        else:
            p_has, q_lo, q_up, a_max, p_rate, p_prev = False, _EMPTY, _EMPTY, _EMPTY, _EMPTY, h
        if vl is not None:
            v_has = vl.previous is not None
            v_max, decel, v_rate, v_prev = vl.v_max, vl.deceleration, vl.torque_rate, vl.previous if v_has else h
        else:
            v_has, v_max, decel, v_rate, v_prev = False, _EMPTY, _EMPTY, _EMPTY, h
        self._pinocchio = (q, v, placement, J6, jdv6, M_raw, h)
        ok = two_level_step(
            q, v, J6, jdv6, placement.translation, M_raw, self.upper_only, h,
            self.osc, x_d, xd_d, xdd_d, K, D, zeta, D_fixed, Kq,
            K_post, q_post, below.damping,
            tl is not None, tau_max, tq_prev, tq_rate, banded, self.clip,
            pl is not None, q_lo, q_up, a_max, p_rate, p_prev, p_has,
            vl is not None, v_max, decel, v_rate, v_prev, v_has,
            self.controller.dt, JERK_SHARE, self.tau, self.force, self.ddq, self.workspace,
        )
        if not ok:
            self.declined += 1
            return None
        self.steps += 1
        task.wrench = self.force.copy()
        return self.tau.copy(), dynamics_us

    def declined_state(self) -> RobotState:
        """The :class:`~wbc.RobotState` of the step just declined, from its own Pinocchio calls.

        The general solve of that step reads it, instead of running Pinocchio
        a second time (:meth:`wbc.Robot.state_from_pinocchio`).
        """
        q, v, placement, J6, jdv6, M_raw, h = self._pinocchio
        if not self.osc:  # spared on the compiled path; Pinocchio's data still hold it
            jdv6 = pin.getFrameClassicalAcceleration(self.model, self.data, self.frame_id, _WORLD).vector
        robot = self.controller.robot
        return robot.state_from_pinocchio(q, v, [(self.frame_id, placement, J6, jdv6)], M_raw, h, True)


def plan(controller: QPController) -> CompiledStep | None:
    """Return the compiled step of ``controller``, or ``None`` if its stack is not one it covers (module docstring)."""
    qp = controller.qp
    levels = qp.levels
    if len(levels) != 2 or len(levels[0]) != 1 or len(levels[1]) != 1:
        return None
    task, below = levels[0][0], levels[1][0]
    if type(task) not in (OSCTask, ImpedanceTask) or task.dim != 3:
        return None
    if type(below) not in (PostureTask, JointDampingTask) or below.weight != 1.0:
        return None
    if controller._frames != (task.frame_id,):
        return None  # declined_state() hands the general solve this frame's kinematics only
    kinds = [type(limit) for limit in controller.limits]
    if any(k not in (TorqueLimit, JointPositionLimit, JointVelocityLimit) for k in kinds):
        return None
    if len(set(kinds)) != len(kinds):
        return None
    for limit in controller.limits:
        if isinstance(limit, (JointPositionLimit, JointVelocityLimit)) and limit.torque_rate is None:
            return None
    return CompiledStep(controller)

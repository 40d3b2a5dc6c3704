r"""Tasks: weighted objectives of the per-step QP, one task per module.

The tasks of the contact QP on a floating-base robot (:mod:`wbc.contact_qp`)
are residuals :math:`r = A x - b` over the contact QP's variables
:math:`x = (\ddot q, f)` (:mod:`wbc.floating_state`), an acceleration target
made of a spring-damper on an error. Two kinds of gains (docs/gains.md): a
spring's ``stiffness`` [N/m, N·m/rad] and ``damping`` [N·s/m, N·m·s/rad]
acting on a mass, and an acceleration task's ``kp`` [1/s²] and ``kd`` [1/s]
(:mod:`wbc.tasks.acceleration_gains`), ``kd=None`` being :math:`2\sqrt{k_p}`:

* :class:`CoMTask`: the centre of mass, :math:`m \ddot c_{ref} = K (c_d - c)
  + D (\dot c_d - \dot c) + m \ddot c_d` with ``stiffness`` :math:`K` in N/m
  for the whole mass :math:`m` and :math:`D = 2\sqrt{K m}` (critical) by
  default, as the arm's Cartesian tasks.
* :class:`BaseOrientationTask`: the base's orientation on SO(3),
  :math:`\dot\omega_{ref} = k_p \log(R_d R^\top) - k_d \omega` (world axes).
* :class:`PostureTask` (the arm's posture task too, with ``stiffness`` in
  N·m/rad there; :class:`JointPostureTask` is the same task under its older
  name and argument order): the actuated joints (or, with ``base=True``, the
  whole configuration in the tangent space),
  :math:`\ddot q_{ref} = k_p (q_d \ominus q) - k_d \nu`.
* :class:`FramePositionTask`: a frame's position (a hand),
  :math:`\ddot p_{ref} = k_p (p_d - p) - k_d \dot p`.
* :class:`SwingFootTask`: a swinging foot's point along a trajectory, with
  its feed-forward, :math:`\ddot p_{ref} = \ddot p_d + k_p (p_d - p) + k_d (\dot p_d - \dot p)`.
* :class:`AngularMomentumTask`: the centroidal angular momentum,
  :math:`\dot L_{ref} = k_d (L_d - L)` (world axes about the centre of mass;
  :math:`L_d = 0` by default: the whole body's spin damped).
* :class:`ContactForceTask`: the contact forces towards a reference
  (zero by default: the least-norm forces), the regularisation that picks
  one force distribution among the many that hold the robot; it has no gains.
"""

from wbc.tasks.angular_momentum_task import AngularMomentumTask
from wbc.tasks.base_orientation_task import BaseOrientationTask
from wbc.tasks.cartesian_task import CartesianTask
from wbc.tasks.com_task import CoMTask
from wbc.tasks.contact_force_task import ContactForceTask
from wbc.tasks.frame_position_task import FramePositionTask
from wbc.tasks.hybrid_force_task import HybridForceTask
from wbc.tasks.impedance_task import ImpedanceTask
from wbc.tasks.joint_damping_task import JointDampingTask
from wbc.tasks.joint_posture_task import JointPostureTask
from wbc.tasks.orientation_task import OrientationTask
from wbc.tasks.osc_task import OSCTask, critical_damping
from wbc.tasks.posture_task import PostureTask
from wbc.tasks.swing_foot_task import SwingFootTask
from wbc.tasks.task import Task

__all__ = [
    "AngularMomentumTask",
    "BaseOrientationTask",
    "CartesianTask",
    "CoMTask",
    "ContactForceTask",
    "FramePositionTask",
    "HybridForceTask",
    "ImpedanceTask",
    "JointDampingTask",
    "JointPostureTask",
    "OSCTask",
    "OrientationTask",
    "PostureTask",
    "SwingFootTask",
    "Task",
    "critical_damping",
]

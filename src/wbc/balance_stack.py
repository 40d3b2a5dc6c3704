"""The standing balance stack of a floating-base robot: its centre of mass, trunk and posture on its feet.

The registry's legged entries (``go2-stand``, ``g1-stand``, ``g1-reach``,
``g1-momentum``: :mod:`wbc.stacks`) are built here, and ``wbc balance`` and
``wbc bench`` run them. One :class:`wbc.QPController` on a :class:`wbc.Stack`
that holds the tasks and the feet's contacts.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from wbc.contacts import foot_contacts
from wbc.exceptions import TaskDefinitionError
from wbc.qp_controller import QPController
from wbc.robots.legged import stance
from wbc.stack import Stack
from wbc.tasks.angular_momentum_task import AngularMomentumTask
from wbc.tasks.base_orientation_task import BaseOrientationTask
from wbc.tasks.com_task import CoMTask
from wbc.tasks.contact_force_task import ContactForceTask
from wbc.tasks.frame_position_task import FramePositionTask
from wbc.tasks.joint_posture_task import JointPostureTask

if TYPE_CHECKING:
    from wbc.robot import Robot

#: The centre of mass's stiffness [N/m] and integral gain [N/(m·s)] per robot. The Go2's 6000 N/m
#: (2000 before the plant's friction was made stiff, impratio 100) keeps its 100 N, 0.2 s lateral
#: push standing: at 2000 N/m it fell on that push, at 4000 N/m it stood but took 1.04 s to recover.
COM_STIFFNESS = {"go2": 6000.0, "g1": 3000.0}
COM_INTEGRAL = {"go2": 6000.0, "g1": 6000.0}
#: Another robot's (Talos's, a user's) CoM gains per kilogram of its mass [N/(m·kg), N/(m·s·kg)]: the
#: G1's (33.3 kg), so its CoM loop has the G1's natural frequency, about 9.5 rad/s.
COM_STIFFNESS_PER_KG = 90.0
COM_INTEGRAL_PER_KG = 180.0
#: The centroidal angular momentum's decay rate toward zero in the ``momentum`` stack, its ``kd`` [1/s].
MOMENTUM_KD = 10.0
#: :data:`MOMENTUM_KD` by its older name.
MOMENTUM_DAMPING = MOMENTUM_KD

#: The QP solver: DAQP called directly. Its dual active set settles the binding friction rows of a
#: push exactly; proxsuite took up to 0.7 s on some G1 steps of a 100 N push (its budget, then the
#: second opinion), DAQP 16 ms at most on the same run, with the same figures.
SOLVER = "daqp-native"

#: Friction coefficient the QP assumes [-]: below the floor's (0.8), a margin against slipping.
MU = 0.6

#: Minimum normal force of every contact [N].
MIN_NORMAL_FORCE = 5.0

#: Stabilisation of the contacts' motion constraint: kp [1/s²] and kd [1/s] towards
#: where each foot touched down. Without it MuJoCo's soft contacts let the feet creep under a push
#: (a 150 N lateral push slid the unloaded feet 7 cm); with it the QP plans the feet back.
CONTACT_KP = 400.0
CONTACT_KD = 40.0

#: The G1's hand for the reach task.
G1_HAND = "left_wrist_yaw_link"


def balance_controller(robot: Robot, reach: bool = False, solver: str = SOLVER, momentum: bool = False,
                       compiled: bool = True) -> QPController:
    """The balance stack on the robot's feet.

    Level 0: the centre of mass (:data:`COM_STIFFNESS`, critically damped,
    with :data:`COM_INTEGRAL`; another robot's scaled by its mass,
    :data:`COM_STIFFNESS_PER_KG`), the base's orientation (``kp`` 400 1/s²) and, with
    ``reach``, the G1's hand (``kp`` 400 1/s²; one level below the posture held the
    hand 85 mm short). Level 1: the posture of the joints (``kp`` 100 1/s²,
    weight 1) and the least-norm forces (weight 1e-5). Every foot is a
    contact of the stack with mu :data:`MU`, :data:`MIN_NORMAL_FORCE` and the
    stabilisation :data:`CONTACT_KP`, :data:`CONTACT_KD`.

    With ``momentum`` level 1 holds the posture of the whole configuration
    (the base too, :class:`JointPostureTask` with ``base=True``) and damps the
    centroidal angular momentum toward zero (:class:`AngularMomentumTask`,
    :data:`MOMENTUM_KD`, weight 1).

    ``compiled=False`` runs the numpy reference path alone.

    Raises:
        TaskDefinitionError: A fixed-base robot, or ``reach`` on a robot other than the G1.
    """
    if not robot.floating:
        msg = f"the balance stack stands a floating-base robot on its feet; the {robot.name} is fixed"
        raise TaskDefinitionError(msg)
    if reach and robot.name != "g1":
        msg = f"the reach task is the G1's, not the {robot.name}'s"
        raise TaskDefinitionError(msg)
    stack = Stack(robot)
    stiffness = COM_STIFFNESS.get(robot.name, COM_STIFFNESS_PER_KG * robot.mass)
    integral = COM_INTEGRAL.get(robot.name, COM_INTEGRAL_PER_KG * robot.mass)
    stack.add(CoMTask(robot, stiffness=stiffness, integral=integral), priority=0)
    stack.add(BaseOrientationTask(robot, kp=400.0), priority=0)
    stack.add(JointPostureTask(robot, kp=100.0, target=stance(robot), base=momentum), priority=1)
    if momentum:
        stack.add(AngularMomentumTask(robot, kd=MOMENTUM_KD), priority=1)
    if reach:
        stack.add(FramePositionTask(robot, G1_HAND, kp=400.0), priority=0)
    stack.add(ContactForceTask(robot), priority=1, weight=1e-5)
    for contact in foot_contacts(robot, mu=MU, min_normal_force=MIN_NORMAL_FORCE, kp=CONTACT_KP, kd=CONTACT_KD):
        stack.add_contact(contact)
    return QPController(stack, solver, compiled=compiled)

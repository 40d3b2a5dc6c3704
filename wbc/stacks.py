"""Ready-made task stacks: the ones ``wbc push`` and the benchmarks run."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import nonnegative_vector
from wbc.limits import ROBOT_DEFAULT, default_limits
from wbc.qp_controller import QPController
from wbc.solve import NATIVE_PROXSUITE
from wbc.tasks import ImpedanceTask, JointDampingTask, OSCTask, PostureTask

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.trajectory import Reference


#: Stiffness of the stacks' null-space posture toward ``robot.home`` [N·m/rad].
POSTURE_STIFFNESS = 10.0


def impedance_controller(
    robot: Robot, reference: Reference, kp: Any = 1500.0, solver: str = NATIVE_PROXSUITE,
    torque_rate: Any = ROBOT_DEFAULT, posture_stiffness: Any = POSTURE_STIFFNESS, **kwargs: Any
) -> QPController:
    r"""The lab's J^T law as a QP, with a null-space posture: impedance at the flange, posture below it.

    Level 0: :class:`~wbc.tasks.ImpedanceTask` (stiffness ``kp`` [N/m],
    damping :math:`2\sqrt{K_p}`, the lab's joint damping in its target);
    level 1: :class:`~wbc.tasks.PostureTask` toward ``robot.home`` with
    stiffness ``posture_stiffness`` [N·m/rad] and the lab's joint damping;
    limits: torque (with the torque-rate band ``torque_rate`` [N·m/s],
    ``None`` for none), viable joint position, joint velocity.

    With no limit active the torque is the lab's law plus the dynamically
    consistent null-space posture term,
    :class:`~wbc.baselines.JTImpedance` with the same ``posture_stiffness``
    (``tests/test_closed_form.py``). ``posture_stiffness=0`` puts a
    :class:`~wbc.tasks.JointDampingTask` at level 1 instead: the lab's law
    exactly. That law leaves the four redundant directions of a 7-joint arm
    to damping alone, and over minutes of pushes they drift to the joint ends
    (``wbc soak --posture-stiffness 0``, README), which the posture prevents.
    """
    posture_stiffness = nonnegative_vector("posture_stiffness", posture_stiffness, robot.nv)
    if not np.any(posture_stiffness > 0.0):
        below: JointDampingTask | PostureTask = JointDampingTask(robot, priority=1)
    else:
        below = PostureTask(robot, stiffness=posture_stiffness, priority=1)
    tasks = [
        ImpedanceTask(robot, kp, reference=reference, priority=0),
        below,
    ]
    return QPController(robot, tasks, default_limits(robot, torque_rate), solver, name="impedance", **kwargs)


def osc_controller(
    robot: Robot,
    reference: Reference,
    kp: Any = 1500.0,
    solver: str = NATIVE_PROXSUITE,
    damping_ratio: float = 1.0,
    torque_rate: Any = ROBOT_DEFAULT,
    posture_stiffness: Any = POSTURE_STIFFNESS,
    **kwargs: Any,
) -> QPController:
    """Khatib OSC as a QP: OSC at the flange, posture (the home) one level below.

    Level 0: :class:`~wbc.tasks.OSCTask` (stiffness ``kp`` [N/m], damping
    ratio ``damping_ratio`` in task space, 1 for critical, feed-forward
    acceleration); level 1: :class:`~wbc.tasks.PostureTask` toward
    ``robot.home`` (stiffness ``posture_stiffness`` [N·m/rad], the lab's joint
    damping); limits: torque (with the torque-rate band ``torque_rate``
    [N·m/s], ``None`` for none), viable joint position, joint velocity.
    """
    tasks = [
        OSCTask(robot, kp, damping_ratio=damping_ratio, reference=reference, priority=0),
        PostureTask(robot, stiffness=posture_stiffness, priority=1),
    ]
    return QPController(robot, tasks, default_limits(robot, torque_rate), solver, name="osc", **kwargs)


def hybrid_controller(
    robot: Robot,
    reference: Reference,
    kp: Any = 1500.0,
    solver: str = NATIVE_PROXSUITE,
    force: float = 0.0,
    normal: Any = (0.0, 0.0, 1.0),
    torque_rate: Any = ROBOT_DEFAULT,
    **kwargs: Any,
) -> QPController:
    """Hybrid motion/force control as a QP, the wipe runner's stack (:func:`wbc.apps.wipe.run_wipe`).

    Level 0: :meth:`~wbc.tasks.HybridForceTask.on_surface` for a surface of
    outward normal ``normal`` (default a table): the force along the normal
    (target ``force`` [N], >= 0, pressing), the in-plane position (stiffness
    ``kp`` [N/m], following ``reference``) and the orientation (150 N·m/rad,
    held as at the first step) under motion control, with the wipe runner's
    force-loop gains; level 1: :class:`~wbc.tasks.PostureTask` toward
    ``robot.home`` (10 N·m/rad); limits: torque, viable joint position, joint
    velocity.

    The force loop reads the measured contact wrench: give it every step with
    ``controller.tasks[0].set_measured_wrench(...)``. It starts at zero (no
    contact), so in free space with ``force=0`` the normal axis is only damped.
    """
    from wbc.tasks import HybridForceTask

    task = HybridForceTask.on_surface(
        robot, normal, stiffness=kp, orientation_stiffness=150.0, force_kp=0.5, force_ki=50.0,
        force_damping=200.0, reference=reference, priority=0,
    )
    task.set_force_target(force)
    task.set_measured_wrench(np.zeros(6))
    posture = PostureTask(robot, stiffness=POSTURE_STIFFNESS, priority=1)
    return QPController(robot, [task, posture], default_limits(robot, torque_rate), solver, name="hybrid", **kwargs)

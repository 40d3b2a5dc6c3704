"""The registry of stacks and controllers by name: the one list the CLI, bench, sweep, soak, wipe and viewer use.

Each arm entry builds a controller for a robot and a Cartesian reference with one
signature, ``build(robot, reference, stiffness=..., damping_ratio=...,
solver=..., posture_stiffness=..., **options)``; the QP stacks are also plain
functions (:func:`impedance_controller`, ...) for a user who wants them
directly. The legged entries (``go2-stand``, ``g1-stand``, ``g1-reach``,
``g1-momentum``: :func:`wbc.balance_stack.balance_controller`) build the same
:class:`~wbc.QPController` on a floating-base robot's feet; ``go2-trot`` is
the controller of a :class:`wbc.walker.Walker` (a QP whose targets and
contacts the walker sets each step: the walker comes with it, ``.walker``). :func:`controller`
builds one by name (``wbc.stacks.controller("go2-stand")``: each entry knows
its default robot); :func:`names` lists them.

Every QP stack takes ``torque_rate`` (the torque-rate band [N·m/s], default
the robot's, ``None`` for none) and ``limits`` (the stack's limits instead of
:func:`wbc.limits.default_limits`); other keyword options go to
:class:`~wbc.QPController`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import nonnegative_vector, scalar
from wbc.balance_stack import SOLVER as _BALANCE_SOLVER
from wbc.balance_stack import balance_controller
from wbc.exceptions import TaskDefinitionError, UnknownStack
from wbc.limits import ROBOT_DEFAULT, default_limits
from wbc.qp_controller import QPController
from wbc.solvers.registry import NATIVE_PROXSUITE
from wbc.stack import Stack
from wbc.tasks import HybridForceTask, ImpedanceTask, JointDampingTask, OSCTask, PostureTask

if TYPE_CHECKING:
    from collections.abc import Callable, Sequence

    from wbc.controller import Controller
    from wbc.limits import Limit
    from wbc.robot import Robot
    from wbc.trajectory import Reference


#: Stiffness of the stacks' null-space posture toward ``robot.home`` [N·m/rad].
POSTURE_STIFFNESS = 10.0


def impedance_controller(
    robot: Robot,
    reference: Reference,
    stiffness: Any = 1500.0,
    solver: str = NATIVE_PROXSUITE,
    damping_ratio: float = 1.0,
    torque_rate: Any = ROBOT_DEFAULT,
    posture_stiffness: Any = POSTURE_STIFFNESS,
    limits: Sequence[Limit] | None = None,
    **options: Any,
) -> QPController:
    r"""The J^T impedance law as a QP, with a null-space posture: impedance at the flange, posture below it.

    Level 0: :class:`~wbc.tasks.ImpedanceTask` (``stiffness`` [N/m], damping
    :math:`2\zeta\sqrt{K}`, the robot's joint damping in its target);
    level 1: :class:`~wbc.tasks.PostureTask` toward ``robot.home`` with
    ``posture_stiffness`` [N·m/rad] and the robot's joint damping;
    limits: torque (with the torque-rate band ``torque_rate`` [N·m/s],
    default the robot's, ``None`` for none), viable joint position, joint
    velocity.

    With no limit active the torque is the J^T law plus the dynamically
    consistent null-space posture term,
    :class:`~wbc.baselines.JTImpedance` with the same ``posture_stiffness``
    (``tests/test_closed_form.py``). ``posture_stiffness=0`` puts a
    :class:`~wbc.tasks.JointDampingTask` at level 1 instead: the J^T law
    exactly. That law leaves the redundant directions of the arm to damping
    alone, and over minutes of pushes they drift to the joint ends
    (``wbc soak --posture-stiffness 0``, docs/soak.md), which the posture prevents.
    """
    posture_stiffness = nonnegative_vector("posture_stiffness", posture_stiffness, robot.nv)
    zeta = scalar("damping_ratio", damping_ratio, minimum=0.0, maximum=10.0)
    K = nonnegative_vector("stiffness", stiffness, 3)
    stack = Stack(robot, default_limits(robot, torque_rate) if limits is None else limits)
    stack.add(ImpedanceTask(robot, K, damping=2.0 * zeta * np.sqrt(K), reference=reference), priority=0)
    if not np.any(posture_stiffness > 0.0):
        stack.add(JointDampingTask(robot), priority=1)
    else:
        stack.add(PostureTask(robot, stiffness=posture_stiffness), priority=1)
    return QPController(stack, solver, **{"name": "impedance", **options})


def osc_controller(
    robot: Robot,
    reference: Reference,
    stiffness: Any = 1500.0,
    solver: str = NATIVE_PROXSUITE,
    damping_ratio: float = 1.0,
    torque_rate: Any = ROBOT_DEFAULT,
    posture_stiffness: Any = POSTURE_STIFFNESS,
    limits: Sequence[Limit] | None = None,
    **options: Any,
) -> QPController:
    """Khatib OSC as a QP: OSC at the flange, posture (the home) one level below.

    Level 0: :class:`~wbc.tasks.OSCTask` (``stiffness`` [N/m], damping
    ratio ``damping_ratio`` in task space, 1 for critical, feed-forward
    acceleration); level 1: :class:`~wbc.tasks.PostureTask` toward
    ``robot.home`` (``posture_stiffness`` [N·m/rad], the robot's joint
    damping); limits: torque (with the torque-rate band ``torque_rate``
    [N·m/s], default the robot's, ``None`` for none), viable joint position,
    joint velocity.
    """
    stack = Stack(robot, default_limits(robot, torque_rate) if limits is None else limits)
    stack.add(OSCTask(robot, stiffness, damping_ratio=damping_ratio, reference=reference), priority=0)
    stack.add(PostureTask(robot, stiffness=posture_stiffness), priority=1)
    return QPController(stack, solver, **{"name": "osc", **options})


def hybrid_controller(
    robot: Robot,
    reference: Reference,
    stiffness: Any = 1500.0,
    solver: str = NATIVE_PROXSUITE,
    force: float = 0.0,
    normal: Any = (0.0, 0.0, 1.0),
    torque_rate: Any = ROBOT_DEFAULT,
    posture_stiffness: Any = POSTURE_STIFFNESS,
    limits: Sequence[Limit] | None = None,
    orientation_stiffness: Any = 150.0,
    force_kp: float = 0.5,
    force_ki: float = 50.0,
    force_damping: Any = 200.0,
    posture_target: Any = None,
    **options: Any,
) -> QPController:
    """Hybrid motion/force control as a QP, the wipe's stack (:func:`wbc.apps.wipe.run_wipe`).

    Level 0: :meth:`~wbc.tasks.HybridForceTask.on_surface` for a surface of
    outward normal ``normal`` (default a table): the force along the normal
    (target ``force`` [N], >= 0, pressing), the in-plane position
    (``stiffness`` [N/m], following ``reference``) and the orientation
    (``orientation_stiffness`` [N·m/rad], held as at the first step) under
    motion control, with the force loop's gains ``force_kp``, ``force_ki``,
    ``force_damping`` (:class:`~wbc.tasks.HybridForceTask`); level 1:
    :class:`~wbc.tasks.PostureTask` toward ``posture_target`` (default
    ``robot.home``, ``posture_stiffness`` [N·m/rad]); limits: torque, viable
    joint position, joint velocity.

    The force loop reads the measured contact wrench: give it every step with
    ``controller.tasks[0].set_measured_wrench(...)``. It starts at zero (no
    contact), so in free space with ``force=0`` the normal axis is only damped.
    """
    task = HybridForceTask.on_surface(
        robot, normal, stiffness=stiffness, orientation_stiffness=orientation_stiffness, force_kp=force_kp,
        force_ki=force_ki, force_damping=force_damping, reference=reference,
    )
    task.set_force_target(force)
    task.set_measured_wrench(np.zeros(6))
    stack = Stack(robot, default_limits(robot, torque_rate) if limits is None else limits)
    stack.add(task, priority=0)
    stack.add(PostureTask(robot, target=posture_target, stiffness=posture_stiffness), priority=1)
    return QPController(stack, solver, **{"name": "hybrid", **options})


def osc_pose_controller(
    robot: Robot,
    reference: Reference,
    stiffness: Any = 1500.0,
    solver: str = NATIVE_PROXSUITE,
    damping_ratio: float = 1.0,
    torque_rate: Any = ROBOT_DEFAULT,
    posture_stiffness: Any = POSTURE_STIFFNESS,
    limits: Sequence[Limit] | None = None,
    orientation_stiffness: Any = 150.0,
    posture_target: Any = None,
    **options: Any,
) -> QPController:
    """6-D OSC as a QP: position and orientation at the flange, posture one level below.

    Level 0: :class:`~wbc.tasks.OSCTask` with ``stiffness`` [N/m] and
    ``orientation_stiffness`` [N·m/rad], critically damped in task space at
    ``damping_ratio`` 1 (the orientation target is the frame's orientation at
    the first step unless set); level 1: :class:`~wbc.tasks.PostureTask`
    toward ``posture_target`` (default ``robot.home``, ``posture_stiffness``
    [N·m/rad]); limits: torque (with the torque-rate band), viable joint
    position, joint velocity. The wipe presses with it by impedance: its
    target lies force/stiffness below the surface.
    """
    stack = Stack(robot, default_limits(robot, torque_rate) if limits is None else limits)
    task = OSCTask(
        robot, stiffness, damping_ratio=damping_ratio, reference=reference,
        orientation_stiffness=orientation_stiffness,
    )
    stack.add(task, priority=0)
    stack.add(PostureTask(robot, target=posture_target, stiffness=posture_stiffness), priority=1)
    return QPController(stack, solver, **{"name": "osc-pose", **options})


#: Frame of the second Cartesian task of :func:`osc_2task_controller`: the forearm's
#: wrist-end origin (the elbow's own origin, ``panda_link4``, has a rank-deficient
#: position Jacobian at the home, hence no task-space inertia there).
ELBOW_FRAME = "panda_link5"


def osc_3level_controller(
    robot: Robot,
    reference: Reference,
    stiffness: Any = 1500.0,
    solver: str = NATIVE_PROXSUITE,
    damping_ratio: float = 1.0,
    torque_rate: Any = ROBOT_DEFAULT,
    posture_stiffness: Any = POSTURE_STIFFNESS,
    limits: Sequence[Limit] | None = None,
    orientation_stiffness: Any = 150.0,
    **options: Any,
) -> QPController:
    """Position OSC at level 0, orientation at level 1, posture at level 2, all at the flange.

    Level 0: translational :class:`~wbc.tasks.OSCTask` (``stiffness`` [N/m]);
    level 1: :class:`~wbc.tasks.OrientationTask` (``orientation_stiffness``
    [N·m/rad], held as at the first step), acting only where the position
    leaves freedom; level 2: :class:`~wbc.tasks.PostureTask` toward
    ``robot.home``; limits: torque (with the torque-rate band), viable joint
    position, joint velocity.
    """
    from wbc.tasks import OrientationTask

    stack = Stack(robot, default_limits(robot, torque_rate) if limits is None else limits)
    stack.add(OSCTask(robot, stiffness, damping_ratio=damping_ratio, reference=reference), priority=0)
    stack.add(OrientationTask(robot, orientation_stiffness, damping_ratio=damping_ratio), priority=1)
    stack.add(PostureTask(robot, stiffness=posture_stiffness), priority=2)
    return QPController(stack, solver, **{"name": "osc-3level", **options})


def osc_2task_controller(
    robot: Robot,
    reference: Reference,
    stiffness: Any = 1500.0,
    solver: str = NATIVE_PROXSUITE,
    damping_ratio: float = 1.0,
    torque_rate: Any = ROBOT_DEFAULT,
    posture_stiffness: Any = POSTURE_STIFFNESS,
    limits: Sequence[Limit] | None = None,
    elbow_weight: float = 0.1,
    **options: Any,
) -> QPController:
    """Two Cartesian OSC tasks at level 0 (flange and :data:`ELBOW_FRAME`), posture below.

    The flange follows ``reference`` (weight 1); the second frame follows the
    same path shifted by its offset from the flange at the home (weight
    ``elbow_weight``), so the arm's distal part translates with the flange.
    Their six rows have rank five (that frame's origin moves with the first
    four joints only, in a way the flange's rows already span once), so the
    level is a weighted compromise, not two equalities. Both ``stiffness``
    [N/m]; level 1: :class:`~wbc.tasks.PostureTask`; the default limits.
    """
    from wbc.trajectory import Shifted

    flange, elbow = robot.frame(robot.ee_frame), robot.frame(ELBOW_FRAME)
    home = robot.compute_state(robot.home, np.zeros(robot.nv), (flange, elbow))
    offset = home.frame(elbow).position - home.frame(flange).position
    stack = Stack(robot, default_limits(robot, torque_rate) if limits is None else limits)
    stack.add(OSCTask(robot, stiffness, damping_ratio=damping_ratio, reference=reference), priority=0)
    stack.add(
        OSCTask(robot, stiffness, damping_ratio=damping_ratio, frame=ELBOW_FRAME, reference=Shifted(reference, offset)),
        priority=0, weight=elbow_weight,
    )
    stack.add(PostureTask(robot, stiffness=posture_stiffness), priority=1)
    return QPController(stack, solver, **{"name": "osc-2task", **options})


def _jt(
    robot: Robot, reference: Reference, stiffness: Any = 1500.0, damping_ratio: float = 1.0, **options: Any
) -> Controller:
    from wbc.baselines import JTImpedance

    K = nonnegative_vector("stiffness", stiffness, 3)
    zeta = scalar("damping_ratio", damping_ratio, minimum=0.0)  # K_d = 2 zeta sqrt(K): any zeta >= 0 is a law
    return JTImpedance(robot, reference, stiffness=K, damping=2.0 * zeta * np.sqrt(K), **options)


def _osc_closed_form(
    robot: Robot, reference: Reference, stiffness: Any = 1500.0, damping_ratio: float = 1.0, **options: Any
) -> Controller:
    from wbc.baselines import ClosedFormOSC

    return ClosedFormOSC(robot, reference, stiffness=stiffness, damping_ratio=damping_ratio, **options)


@dataclass(frozen=True)
class StackEntry:
    """One named controller of the registry.

    Attributes:
        name: Its name on the command line and in reports.
        description: One line: what it is.
        build: ``(robot, reference, stiffness=..., damping_ratio=..., **options) -> Controller``.
        qp: Whether it solves a QP each step (it takes ``solver``,
            ``posture_stiffness`` and the :class:`~wbc.QPController` options).
        scenarios: The applications it serves (``"push"``, ``"soak"``, ``"wipe"``, ``"balance"``).
        robot: The robot it is built for when :func:`controller` is given none
            (a name of :func:`wbc.robots.by_name`, or ``go2`` / ``g1``).
        floating: Whether it stands a floating-base robot on its contacts
            (``build(robot, solver=..., **options)``, no Cartesian reference).
    """

    name: str
    description: str
    build: Callable[..., Controller]
    qp: bool
    scenarios: frozenset[str]
    robot: str = "panda"
    floating: bool = False


_PUSH = frozenset({"push"})
_PUSH_SOAK = frozenset({"push", "soak"})
_BALANCE = frozenset({"balance", "bench"})


def _stand(robot: Robot, solver: str | None = None, **options: Any) -> Controller:
    return balance_controller(robot, solver=solver or _BALANCE_SOLVER, **options)


def _reach(robot: Robot, solver: str | None = None, **options: Any) -> Controller:
    return balance_controller(robot, reach=True, solver=solver or _BALANCE_SOLVER, **options)


def _momentum(robot: Robot, solver: str | None = None, **options: Any) -> Controller:
    return balance_controller(robot, momentum=True, solver=solver or _BALANCE_SOLVER, **options)

def _trot(robot: Robot, solver: str | None = None, **options: Any) -> Controller:
    """The walker's controller (a trot at 0.4 s, duty 0.55, from 0.5 s), with its :class:`wbc.walker.Walker` as ``.walker``.

    The controller alone holds the stack; the walker sets its targets and switches its contacts each
    step (``controller.walker.step(q, v, t, normal_force, height, vertical_velocity)``).
    """
    from wbc.locomotion import Gait
    from wbc.walker import Walker

    walker = Walker(robot, Gait.trot(0.4, 0.55), start=0.5, solver=solver or _BALANCE_SOLVER, **options)
    controller = walker.controller
    controller.walker = walker  # type: ignore[attr-defined]
    return controller


def _g1_walk(robot: Robot, solver: str | None = None, **options: Any) -> Controller:
    """The G1 walker's controller (steps of 0.6 s, 0.2 s double support, from 1 s), its :class:`wbc.biped_walker.BipedWalker` as ``.walker``.

    The controller alone holds the stack; the walker plans the footsteps and the DCM from its command
    (``controller.walker.command``, default standing in place) and sets the soles' targets and contacts each
    step (``controller.walker.step(q, v, t, normal_force, height, vertical_velocity)``).
    """
    from wbc.biped_walker import BipedWalker

    walker = BipedWalker(robot, step_duration=0.6, double_support=0.2, start=1.0,
                         solver=solver or _BALANCE_SOLVER, **options)
    controller = walker.controller
    controller.walker = walker  # type: ignore[attr-defined]
    return controller


#: The registry, by name (the order ``wbc push --viewer`` cycles through with PgUp/PgDn).
REGISTRY: dict[str, StackEntry] = {
    entry.name: entry
    for entry in (
        StackEntry("jt", "the J^T impedance law, closed form (wbc.baselines.JTImpedance)", _jt, False, _PUSH),
        StackEntry(
            "impedance", "QP: impedance at the flange, posture one level below, torque and joint limits "
            "(wbc.stacks.impedance_controller)", impedance_controller, True, _PUSH_SOAK,
        ),
        StackEntry(
            "osc", "QP: OSC at the flange, posture one level below, torque and joint limits "
            "(wbc.stacks.osc_controller)", osc_controller, True, _PUSH_SOAK,
        ),
        StackEntry(
            "osc-closed-form", "Khatib's OSC with null-space posture, closed form (wbc.baselines.ClosedFormOSC)",
            _osc_closed_form, False, _PUSH,
        ),
        StackEntry(
            "hybrid", "QP: hybrid force/motion at the flange (6-D, force along z), posture one level below, "
            "torque and joint limits (wbc.stacks.hybrid_controller)", hybrid_controller, True,
            frozenset({"bench", "wipe"}),
        ),
        StackEntry(
            "osc-pose", "QP: 6-D OSC (position and orientation) at the flange, posture one level below, "
            "torque and joint limits (wbc.stacks.osc_pose_controller)", osc_pose_controller, True,
            frozenset({"bench", "wipe"}),
        ),
        StackEntry(
            "osc-3level", "QP: position OSC at level 0, orientation at level 1, posture at level 2, at the flange, "
            "torque and joint limits (wbc.stacks.osc_3level_controller)", osc_3level_controller, True,
            frozenset({"bench"}),
        ),
        StackEntry(
            "osc-2task", "QP: OSC at the flange and at the forearm (panda_link5) in level 0, posture below, "
            "torque and joint limits (wbc.stacks.osc_2task_controller)", osc_2task_controller, True,
            frozenset({"bench"}),
        ),
        StackEntry(
            "go2-stand", "QP on the feet: the Go2's centre of mass and trunk at level 0, posture and least forces "
            "below, four point contacts (wbc.balance_stack.balance_controller)", _stand, True, _BALANCE,
            robot="go2", floating=True,
        ),
        StackEntry(
            "g1-stand", "QP on the feet: the G1's centre of mass and pelvis at level 0, posture and least forces "
            "below, two sole contacts (wbc.balance_stack.balance_controller)", _stand, True, _BALANCE,
            robot="g1", floating=True,
        ),
        StackEntry(
            "g1-reach", "QP on the feet: g1-stand with the left hand's position at level 0 "
            "(wbc.balance_stack.balance_controller(reach=True))", _reach, True, _BALANCE, robot="g1", floating=True,
        ),
        StackEntry(
            "g1-momentum", "QP on the feet: g1-stand with the whole posture and the centroidal angular momentum "
            "damped at level 1 (wbc.balance_stack.balance_controller(momentum=True))", _momentum, True, _BALANCE,
            robot="g1", floating=True,
        ),
        StackEntry(
            "go2-trot", "QP on the feet, walking: the Go2's centre of mass, trunk and four swing feet at level 0, "
            "posture and least forces below, point contacts switched by the gait (wbc.walker.Walker's controller, "
            "the walker as .walker)", _trot, True, frozenset({"bench", "walk"}), robot="go2", floating=True,
        ),
        StackEntry(
            "g1-walk", "QP on the soles, walking: the G1's centre of mass (a DCM plan), pelvis and the swing sole's "
            "pose at level 0, posture and least wrenches below, 6-D sole contacts switched by the footsteps "
            "(wbc.biped_walker.BipedWalker's controller, the walker as .walker)", _g1_walk, True,
            frozenset({"bench", "walk"}), robot="g1", floating=True,
        ),
    )
}


def names(scenario: str | None = None, floating: bool | None = None) -> tuple[str, ...]:
    """Return the registered names, or those serving ``scenario`` (``"push"``, ``"soak"``, ``"wipe"``, ``"balance"``, ...).

    ``floating``: only the legged entries (``True``) or only the arm's (``False``); default both.
    """
    return tuple(
        name for name, entry in REGISTRY.items()
        if (scenario is None or scenario in entry.scenarios) and (floating is None or entry.floating == floating)
    )


def entry(name: str) -> StackEntry:
    """Return the registry entry ``name``.

    Raises:
        UnknownStack: No such name; the message lists the registered ones.
    """
    try:
        return REGISTRY[name]
    except (KeyError, TypeError):
        raise UnknownStack(str(name), list(REGISTRY)) from None


def controller(
    name: str,
    /,
    robot: Robot | None = None,
    reference: Reference | None = None,
    stiffness: Any = 1500.0,
    damping_ratio: float = 1.0,
    solver: str | None = None,
    posture_stiffness: Any = None,
    **options: Any,
) -> Controller:
    r"""Build the controller ``name`` for ``robot`` tracking ``reference``.

    Args:
        name: A registered name (:func:`names`).
        robot: The robot; default the entry's (:attr:`StackEntry.robot`).
        reference: The Cartesian reference of the end effector; default the
            robot's circle (``robot.circle``). A legged entry takes none.
        stiffness: Cartesian stiffness [N/m].
        damping_ratio: :math:`\zeta`: the task damping :math:`2\zeta\sqrt{K}`
            [N·s/m] for ``jt`` and ``impedance`` (the lab's rule at 1), the
            task-space damping ratio for the OSC laws.
        solver: QP solver of the QP stacks; default native proxsuite.
        posture_stiffness: The QP stacks' null-space posture [N·m/rad];
            default :data:`POSTURE_STIFFNESS`. The closed-form laws keep their
            own and refuse it.
        **options: Passed to the builder (for the QP stacks,
            :class:`~wbc.QPController`'s keyword options).

    Raises:
        UnknownStack: Unknown name.
        TaskDefinitionError: A posture stiffness or solver for a closed-form
            law, a reference or Cartesian gains for a legged entry, a robot of
            the wrong base, or a bad gain.
    """
    from wbc.robots import by_name

    spec = entry(name)
    if robot is None:
        robot = by_name(spec.robot)
    if spec.floating:
        if not robot.floating:
            msg = f"{name!r} stands a floating-base robot on its feet; the {robot.name} is fixed"
            raise TaskDefinitionError(msg)
        if reference is not None or posture_stiffness is not None:
            msg = f"{name!r} is a legged stack: it takes no Cartesian reference or posture stiffness"
            raise TaskDefinitionError(msg)
        return spec.build(robot, solver=solver, **options)
    if robot.floating:
        msg = f"{name!r} is an arm's stack; the {robot.name} floats (its stacks: {', '.join(names(floating=True))})"
        raise TaskDefinitionError(msg)
    if reference is None:
        reference = robot.circle
    if not spec.qp:
        if posture_stiffness is not None:
            msg = f"posture_stiffness sets the QP stacks' posture, not the closed-form {name!r}'s"
            raise TaskDefinitionError(msg)
        if solver is not None:
            msg = f"solver sets the QP stacks' solver; {name!r} is a closed form"
            raise TaskDefinitionError(msg)
        return spec.build(robot, reference, stiffness=stiffness, damping_ratio=damping_ratio, **options)
    extra: dict[str, Any] = dict(options)
    if posture_stiffness is not None:
        extra["posture_stiffness"] = posture_stiffness
    if spec.build is not hybrid_controller:
        extra["damping_ratio"] = damping_ratio
    return spec.build(robot, reference, stiffness, solver or NATIVE_PROXSUITE, **extra)

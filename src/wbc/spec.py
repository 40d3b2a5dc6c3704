r"""What the compiled assembly needs to know of a task or a limit.

A task or limit that the compiled step (:mod:`wbc.compiled_stack`) can
assemble says so through two public methods: ``compiled_spec()`` returns a
:class:`TaskSpec` or :class:`LimitSpec` (its kind and sizes, fixed when the
controller is built), and ``compiled_inputs(...)`` writes the numbers that
may change between steps (targets, gains, the previous command) into a
preallocated row of :func:`task_params` floats, in the layout below.
``compiled_spec()`` returns ``None`` for a task the assembly does not know
(the controller then runs the reference path).

Cartesian task parameters (``CARTESIAN`` layout, ``n_v`` the joints):

====================  =====================================================
index                 content
====================  =====================================================
``0``                 weight
``1:4, 4:7, 7:10``    target position [m], velocity [m/s], acceleration [m/s²]
``10:19``             orientation target :math:`R_d`, row-major
``19:25``             stiffness (first ``dim`` entries) [N/m, N·m/rad]
``25:31``             damping (first ``dim``) [N·s/m, N·m·s/rad]
``31``                damping ratio (OSC)
``32``                1 when the damping is fixed (OSC), else 0
``33:49``             the reference's compiled form (:data:`REFERENCE_PARAMS`
                      floats; kind 0: the targets above are written from Python)
``49:49+n_v``         joint damping :math:`K_q` (impedance) [N·m·s/rad]
====================  =====================================================

A reference's compiled form (``REFERENCE`` layout, what
:meth:`wbc.trajectory.Circle.compiled_form` and its peers return): ``0`` its
kind (:data:`FIXED_REFERENCE` ...), ``1:4`` an offset added to its position
[m] (:class:`wbc.trajectory.Shifted`), ``4:16`` its parameters. The
compiled step evaluates it at the step's time
(:func:`wbc.kernels.reference.evaluate`), so a shipped trajectory costs no
Python per step.

Joint task parameters (``JOINT`` layout): ``0`` weight, ``1`` 1 with a
spring (posture) else 0, then stiffness, target and damping, ``n_v`` each.

Limit parameters: see :func:`limit_params`; the last ``n_v + 1`` entries of
every limit's row are the previous command and whether there is one.

The floating base's compiled step (:mod:`wbc.compiled_contact`) asks its
tasks and contacts the same way: a task's :class:`TaskSpec` has one of the
floating kinds (:data:`COM` ...) and the floats of its row
(``n_params``); a contact's :class:`ContactSpec` its force's size and its
inequality rows; ``compiled_inputs`` writes their numbers, in the layouts
named below (``COM_*``, ``ORIENTATION_*``, ``FRAME_*``, ``POSTURE_*``,
``MOMENTUM_*``, ``CONTACT_*``; weight at :data:`WEIGHT` for every task).
"""

from __future__ import annotations

from dataclasses import dataclass

#: Task kinds of the compiled assembly (fixed base).
OSC, IMPEDANCE, JOINT = 1, 2, 3
#: Task kinds of the compiled contact step (floating base; WHOLE_POSTURE: a posture whose rows cover the base
#: too; MOMENTUM: the centroidal angular momentum; CONTACT_FORCE: the contacts' forces toward zero).
COM, ORIENTATION, POSTURE, FRAME_POSITION, CONTACT_FORCE, WHOLE_POSTURE, MOMENTUM = 10, 11, 12, 13, 14, 15, 16
#: A fixed-base task whose rows Python writes into the compiled workspace each step (the hybrid step,
#: :mod:`wbc.compiled_stack`): a task without a compiled form, evaluated by its own ``compute_residual``. No task
#: declares it; its row (``ROWS_*`` layout) is the weight, 1.0 when ``A`` is known to have full column rank, then
#: the metric :math:`W` (``dim x dim``, row-major).
PYTHON_ROWS = 4
ROWS_FULL_RANK, ROWS_METRIC = 1, 2
#: The kinds each compiled step runs.
FIXED_KINDS = frozenset({OSC, IMPEDANCE, JOINT})
FLOATING_KINDS = frozenset({COM, ORIENTATION, POSTURE, FRAME_POSITION, CONTACT_FORCE, WHOLE_POSTURE, MOMENTUM})
#: A :attr:`TaskSpec.dim` of one row per contact-force coordinate (the active contacts decide how many).
FORCE_ROWS = -1

#: Every task's weight, first in its row.
WEIGHT = 0

#: Cartesian task row (``CARTESIAN`` layout above): target position, velocity, acceleration, orientation target,
#: stiffness, damping, damping ratio, whether the damping is fixed.
(CARTESIAN_POSITION, CARTESIAN_VELOCITY, CARTESIAN_ACCELERATION, CARTESIAN_ROTATION, CARTESIAN_STIFFNESS,
 CARTESIAN_DAMPING, CARTESIAN_RATIO, CARTESIAN_FIXED_DAMPING) = 1, 4, 7, 10, 19, 25, 31, 32
#: Joint task row (``JOINT`` layout): 1.0 with a spring, then stiffness, target and damping (``n_v`` each).
JOINT_SPRING, JOINT_GAINS = 1, 2

#: CoM task row: stiffness (3), damping (3), target position, velocity, acceleration (3 each), the robot's mass,
#: the integral gain and its bound, then the integrator (integral xyz, last time or NaN), updated in place.
(COM_STIFFNESS, COM_DAMPING, COM_TARGET, COM_VELOCITY, COM_ACCELERATION, COM_MASS, COM_INTEGRAL,
 COM_INTEGRAL_LIMIT, COM_INTEGRATOR) = 1, 4, 7, 10, 13, 16, 17, 18, 19
COM_PARAMS = 23
#: Orientation task row: stiffness, damping, the target rotation (row-major), and whether it is on (1.0; 0.0: an
#: idle sole, zero rows).
ORIENTATION_STIFFNESS, ORIENTATION_DAMPING, ORIENTATION_TARGET, ORIENTATION_ON, ORIENTATION_PARAMS = 1, 2, 3, 12, 13
#: Frame position task row: stiffness (3), damping (3), target position (3), the feed-forward velocity (3) and
#: acceleration (3), the tracked point's offset in the frame (3), and whether it is on (1.0; 0.0: an idle swing
#: foot, zero rows). A FramePositionTask is one with no feed-forward, offset zero, on.
FRAME_STIFFNESS, FRAME_DAMPING, FRAME_TARGET, FRAME_VELOCITY, FRAME_ACCELERATION, FRAME_OFFSET, FRAME_ON = (
    1, 4, 7, 10, 13, 16, 19)
FRAME_PARAMS = 20
#: Posture row: stiffness, then damping (one per row each), then the target configuration (``n_q``).
POSTURE_GAINS = 1
#: Angular momentum row: damping (3), target (3).
MOMENTUM_DAMPING, MOMENTUM_TARGET, MOMENTUM_PARAMS = 1, 4, 7
#: Contact-force task row: its weight alone.
FORCE_PARAMS = 1
#: Contact row: kp, kd, offset (3), anchor position (3), anchor rotation (9, row-major), the normal-force row's
#: upper bound (the contact's ``normal_force_bound``, a ramp, else a large number), then the inequality rows
#: (``rows x size``) and their lower bounds (``rows``), from :data:`CONTACT_FIXED` on.
CONTACT_KP, CONTACT_KD, CONTACT_OFFSET, CONTACT_ANCHOR, CONTACT_ANCHOR_ROTATION, CONTACT_UPPER, CONTACT_FIXED = (
    0, 1, 2, 5, 8, 17, 18)
#: The contact step's robot row (after the tasks and contacts): the joint-limit horizon, the mass, gravity (3),
#: then the torque limits, the joints' lower and upper positions (``n_a`` each, from :data:`ROBOT_TAU_MAX` on).
ROBOT_HORIZON, ROBOT_MASS, ROBOT_GRAVITY, ROBOT_TAU_MAX = 0, 1, 2, 5


def posture_params(rows: int, nq: int) -> int:
    """Floats in a posture's row: weight, stiffness and damping (``rows`` each), the target (``nq``)."""
    return POSTURE_GAINS + 2 * rows + nq


def contact_params(size: int, rows: int) -> int:
    """Floats in a contact's row: :data:`CONTACT_FIXED`, its inequality rows and their lower bounds."""
    return CONTACT_FIXED + rows * size + rows


def robot_params(na: int) -> int:
    """Floats in the contact step's robot row (:data:`ROBOT_HORIZON` ...)."""
    return ROBOT_TAU_MAX + 3 * na
#: Limit kinds of the compiled assembly.
TORQUE, POSITION, VELOCITY = 1, 2, 3

#: A limit's row before its ``has_rate`` flag, in multiples of ``n_v`` (:func:`limit_params`).
TORQUE_BODY, POSITION_BODY, VELOCITY_BODY = 2, 4, 3

#: Reference kinds of the compiled assembly (0: none, the targets come from Python).
FIXED_REFERENCE, CIRCLE_REFERENCE, LINE_REFERENCE, FIGURE_EIGHT_REFERENCE, MINIMUM_JERK_REFERENCE = 1, 2, 3, 4, 5
#: Floats in a reference's compiled form.
REFERENCE_PARAMS = 16
#: Where a Cartesian task's row holds its reference's compiled form.
CARTESIAN_REFERENCE = 33
#: Fixed part of a Cartesian task's parameter row (the joint damping follows).
CARTESIAN_FIXED = CARTESIAN_REFERENCE + REFERENCE_PARAMS


def task_params(kind: int, nv: int) -> int:
    """Floats in the parameter row of a task of ``kind`` for ``nv`` joints."""
    return CARTESIAN_FIXED + nv if kind in (OSC, IMPEDANCE) else 2 + 3 * nv


def rows_params(dim: int) -> int:
    """Floats in the parameter row of a :data:`PYTHON_ROWS` task of ``dim`` rows: weight, full rank, metric."""
    return ROWS_METRIC + dim * dim


def limit_params(kind: int, nv: int) -> int:
    """Floats in the parameter row of a limit of ``kind`` for ``nv`` joints.

    Torque: ``tau_max, rate`` (``2 n_v``) and ``has_rate``; position:
    ``q_lower, q_upper, a_max, rate`` and ``has_rate``; velocity:
    ``v_max, deceleration, rate`` and ``has_rate``; then for every kind the
    previous command (``n_v``) and ``has_previous``.
    """
    body = {TORQUE: TORQUE_BODY, POSITION: POSITION_BODY, VELOCITY: VELOCITY_BODY}[kind] * nv
    return body + 1 + nv + 1


@dataclass(frozen=True)
class TaskSpec:
    """A task as a compiled step sees it.

    Attributes:
        kind: :data:`OSC`, :data:`IMPEDANCE` or :data:`JOINT` (fixed base), or one of :data:`FLOATING_KINDS`.
        frame: Pinocchio frame id (a task on a frame), else -1.
        row0: First of the frame's six Jacobian rows the task uses (0 linear, 3 angular).
        dim: Task rows (``n_v`` for a joint task; :data:`FORCE_ROWS`: one per contact-force coordinate).
        n_params: Floats in its parameter row; 0: :func:`task_params` of its kind (the fixed base's kinds).
    """

    kind: int
    frame: int
    row0: int
    dim: int
    n_params: int = 0


@dataclass(frozen=True)
class ContactSpec:
    """A contact as the compiled contact step sees it.

    Attributes:
        frame: Pinocchio frame id of the contact's link.
        size: Force coordinates (3: a point's force, 6: a sole's wrench).
        rows: Its inequality rows (friction pyramid, or the wrench cone).
        n_params: Floats in its parameter row (:func:`contact_params`).
    """

    frame: int
    size: int
    rows: int
    n_params: int


def _defining_class(kind: type, name: str) -> type | None:
    return next((klass for klass in kind.__mro__ if name in vars(klass)), None)


def compiled_as_defined(item: object, formulas: tuple[str, ...]) -> bool:
    """Whether ``item`` (a task or a contact) has a compiled form written for its own formulas.

    A subclass that overrides one of the methods ``formulas`` names (how the
    residual or the contact's rows are made) but not ``compiled_spec`` would
    be compiled as its parent: it runs the general path instead.
    """
    if item.compiled_spec() is None:  # type: ignore[attr-defined]
        return False
    kind = type(item)
    owner = _defining_class(kind, "compiled_spec")
    return all(
        (definer := _defining_class(kind, name)) is None or issubclass(owner, definer)  # type: ignore[arg-type]
        for name in formulas
    )


@dataclass(frozen=True)
class LimitSpec:
    """A limit as the compiled assembly sees it.

    Attributes:
        kind: :data:`TORQUE`, :data:`POSITION` or :data:`VELOCITY`.
        rows: Inequality rows it adds (``n_v`` for the torque limit, 0 for bounds).
        n_params: Floats in its parameter row (:func:`limit_params`).
    """

    kind: int
    rows: int
    n_params: int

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

Limit parameters: see :data:`LIMIT_PARAMS`; the last ``n_v + 1`` entries of
every limit's row are the previous command and whether there is one.
"""

from __future__ import annotations

from dataclasses import dataclass

#: Task kinds of the compiled assembly.
OSC, IMPEDANCE, JOINT = 1, 2, 3
#: Limit kinds of the compiled assembly.
TORQUE, POSITION, VELOCITY = 1, 2, 3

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


def limit_params(kind: int, nv: int) -> int:
    """Floats in the parameter row of a limit of ``kind`` for ``nv`` joints.

    Torque: ``tau_max, rate`` (``2 n_v``) and ``has_rate``; position:
    ``q_lower, q_upper, a_max, rate`` and ``has_rate``; velocity:
    ``v_max, deceleration, rate`` and ``has_rate``; then for every kind the
    previous command (``n_v``) and ``has_previous``.
    """
    body = {TORQUE: 2 * nv, POSITION: 4 * nv, VELOCITY: 3 * nv}[kind]
    return body + 1 + nv + 1


@dataclass(frozen=True)
class TaskSpec:
    """A task as the compiled assembly sees it.

    Attributes:
        kind: :data:`OSC`, :data:`IMPEDANCE` or :data:`JOINT`.
        frame: Pinocchio frame id (Cartesian tasks), else -1.
        row0: First of the frame's six Jacobian rows the task uses (0 linear, 3 angular).
        dim: Task rows (``n_v`` for a joint task).

    Its parameter row has :func:`task_params` floats.
    """

    kind: int
    frame: int
    row0: int
    dim: int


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

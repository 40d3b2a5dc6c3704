r"""The compiled step of the floating-base contact QP (:class:`wbc.contact_qp.ContactQPController`).

When the controller is built, every task and contact is asked for its
``compiled_spec`` (:mod:`wbc.spec`, the protocol of the fixed base's
compiled step too): when each has one of the floating base's kinds, written
for its own formulas (:func:`wbc.spec.compiled_as_defined`), the structure is
laid out in integer tables and one parameter array, each task's and
contact's row written by its own ``compiled_inputs``: which task at which
level with how many rows, which frame each task and contact reads, where
each contact's force sits in :math:`x`, its inequality rows. It is laid out
again when the set of active contacts changes, and its numbers (targets,
gains, anchors, friction rows) are written again when a task or a contact is
edited (:attr:`wbc.tasks.Task.edits`, :attr:`wbc.contacts.Contact.edits`).

A step is Pinocchio's calls (the centre of mass with its drift, the joint
Jacobians with their time variation, each frame's pose and world-aligned
Jacobians, ``crba`` and ``nonLinearEffects``) and one compiled call,
:func:`wbc.kernels.contact.contact_step`, on two packed arrays
(:mod:`wbc.kernels.contact_workspace`: the tables and Pinocchio's buffers'
addresses, every float the step reads or writes; it allocates nothing), which forms the contact
dynamics' solution set, every level's rows, the inequalities, and tries the
hierarchy's closed form. When an inequality would be violated the
workspace holds the assembled levels and rows for
:meth:`wbc.solve.HierarchicalQP.solve_assembled`, as the numpy path makes them.
"""

from __future__ import annotations

import sys
import time
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from wbc.contacts import Contact
from wbc.compiled_step import CompiledStep
from wbc.kernels import cached_on_disk, interpreted, memory
from wbc.kernels import contact as kernel
from wbc.kernels import contact_workspace as workspace
from wbc.kernels.frames import frame_poses, joint_pose_table
from wbc.kernels.contact_layout import BIG, CLOSED_FORM, INVALID, M_RELAXED, M_ROWS_USED, M_TORQUE_OK, REFERENCE, SOLVE
from wbc.solvers.hierarchy import REGULARIZATION
from wbc.spec import (
    FLOATING_KINDS,
    FORCE_ROWS,
    ROBOT_GRAVITY,
    ROBOT_HORIZON,
    ROBOT_MASS,
    ROBOT_TAU_MAX,
    compiled_as_defined,
    robot_params,
)
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.robot import Robot

__all__ = ["CLOSED_FORM", "INVALID", "REFERENCE", "SOLVE", "CompiledContactQP", "announce_contact_compile", "why_not_compiled"]

_ANNOUNCED = False

#: Time numba takes to compile the contact kernels with a cold cache [s]: 55 s measured for the first two steps
#: of a Go2 balance controller on the shared 2-core machine (an empty ``NUMBA_CACHE_DIR``).
CONTACT_COMPILE_S = 60

#: The methods whose formulas a floating-base task's compiled form stands for (:func:`wbc.spec.compiled_as_defined`).
TASK_FORMULAS = ("compute_residual", "kinematics", "desired", "position", "momentum", "torque")


def contact_kernel_cached() -> bool:
    """Whether numba's on-disk cache holds the compiled :func:`~wbc.kernels.contact.contact_step`."""
    return cached_on_disk(kernel.contact_step)


def announce_contact_compile() -> None:
    """Say on stderr, once per process, that numba compiles the contact kernel when its cache is cold."""
    global _ANNOUNCED
    if _ANNOUNCED:
        return
    _ANNOUNCED = True
    if interpreted.active() or kernel.contact_step.signatures or contact_kernel_cached():
        return
    print(f"wbc: compiling the contact QP's kernels, once: about {CONTACT_COMPILE_S} s (longer on a busy machine)",
          file=sys.stderr, flush=True)


def why_not_compiled(robot: Robot, tasks: Sequence[Task], contacts: Sequence[Contact]) -> str:
    """Why the compiled step cannot run these tasks and contacts ('' when it can)."""
    if robot.nq != robot.nv + 1 or robot.na != robot.nv - 6:
        return "the joints are not all one-coordinate joints"
    for task in tasks:
        name = type(task).__name__
        spec = task.compiled_spec()
        if spec is None:
            return f"{name} has no compiled form (compiled_spec() is None)"
        if spec.kind not in FLOATING_KINDS:
            return f"{name}'s compiled form is not one of the floating base's"
        if not compiled_as_defined(task, TASK_FORMULAS):
            return f"{name} changes its parent's formulas but not its compiled form (compiled_spec)"
    for contact in contacts:
        if not compiled_as_defined(contact, contact.formulas):
            return f"{type(contact).__name__} changes its parent's formulas but not its compiled form (compiled_spec)"
    data = robot.pin_model.createData()
    if not buffers_in_place(robot, data):
        return "this Pinocchio lays out M, h, J, J̇, Jcom, Ag or dAg otherwise (not column-major in place)"
    if joint_pose_table(robot.pin_model, data) is None:
        return "this Pinocchio lays out its joints' poses (data.oMi) otherwise"
    return ""


def pinocchio_buffers(data: pin.Data) -> tuple[np.ndarray, ...]:
    """The views of ``data`` the contact kernel reads at their addresses, in :func:`wbc.kernels.contact_workspace.pinocchio_buffers`' order."""
    return data.M, data.nle, data.J, data.dJ, data.Jcom, data.Ag, data.dAg


def buffers_in_place(robot: Robot, data: pin.Data) -> bool:
    """Whether Pinocchio's buffers in ``data`` are column-major float64 of the kernel's shapes, in place across a pass."""
    nv = robot.nv
    shapes = ((nv, nv), (nv,), (6, nv), (6, nv), (3, nv), (6, nv), (6, nv))
    before = [memory.address(b) for b in pinocchio_buffers(data)]
    pin.computeAllTerms(robot.pin_model, data, robot.standing, np.zeros(nv))
    buffers = pinocchio_buffers(data)
    return before == [memory.address(b) for b in buffers] and all(
        b.shape == shape and b.dtype == np.float64 and bool(b.flags.f_contiguous)
        for b, shape in zip(buffers, shapes, strict=True))


class CompiledContactQP(CompiledStep):
    """The compiled step of one contact QP (built by the controller; see the module docstring).

    Attributes:
        steps: Steps the closed form decided; declined: steps handed to the solver.
        sizes: The QP's size of the current layout (``variables``, ``equalities``, ``inequalities``).
    """

    def __init__(self, robot: Robot, levels: Sequence[Sequence[Task]], contacts: Sequence[Contact],
                 joint_limit_horizon: float | None) -> None:
        super().__init__(robot, robot.pin_model.createData())
        self.levels = [list(level) for level in levels]
        self.contacts = list(contacts)
        self.horizon = joint_limit_horizon
        self.nv, self.na = robot.nv, robot.na
        self.dynamics_us = 0.0
        self.active: tuple[Contact, ...] = ()
        self.task_edits = -1
        self.contact_edits = -1
        self.ready = False
        self.layout_changed = False
        # Pinocchio's results as views of its data, taken once (each attribute read makes a new array
        # object, about half a microsecond): the centre of mass's Jacobian, M's upper triangle, h, the
        # joints' world Jacobians and their time variation, the centre of mass.
        data = self.data
        #: The addresses of Pinocchio's buffers the kernel reads (wbc.kernels.memory): M's upper triangle, h, the
        #: joints' world Jacobians and their time variation, the centre of mass's Jacobian, the centroidal momentum
        #: matrix and its time variation (the momentum task), all of one computeAllTerms; self.data keeps them.
        self._addresses = tuple(memory.address(buffer) for buffer in pinocchio_buffers(data))
        self._com = data.com[0]
        #: Each set of active contacts' layout, kept (a gait switches among a few; a layout takes ~0.8 ms).
        self._layouts: dict[tuple[Contact, ...], dict[str, object]] = {}
        self._state_keys = frozenset(self.__dict__) - {"active"} | {"_state_keys"}
        announce_contact_compile()

    # -- layout -------------------------------------------------------------------------------------------------

    def _lay_out(self, active: tuple[Contact, ...]) -> None:
        """Tables and workspace for the active contacts ``active`` (a layout laid out before is taken again).

        Its numbers are written again after (:meth:`prepare`): a kept layout holds the tables and the
        workspace, the CoM task's integrator moves into its parameters.
        """
        kept = self._layouts.get(active)
        if kept is not None:
            self.__dict__.update(kept)
            for task, row in self.task_rows:  # (the CoM task's integrator moves into its row)
                task.bind_compiled_row(row)
            return
        self._lay_out_anew(active)
        self._layouts[active] = {key: value for key, value in self.__dict__.items() if key not in self._state_keys}

    def _lay_out_anew(self, active: tuple[Contact, ...]) -> None:
        robot, nv, na = self.robot, self.nv, self.na
        self.active = active
        frames: list[int] = []

        def slot(fid: int) -> int:
            if fid not in frames:
                frames.append(fid)
            return frames.index(fid)

        nf = sum(c.size for c in active)
        nx = nv + nf
        nz = nx - 6 - nf
        tasks_i, levels_i = [], []
        row = p = 0
        offsets = []
        for k, level in enumerate(self.levels):
            r0 = row
            for task in level:
                spec = task.compiled_spec()
                dim = nf if spec.dim == FORCE_ROWS else spec.dim
                tasks_i.append((spec.kind, k, -1 if spec.frame < 0 else slot(spec.frame), row, dim, p))
                offsets.append((task, p, spec.n_params))
                row += dim
                p += spec.n_params
            levels_i.append((r0, row))
        #: Each task's revision when its numbers were last written (-1: not yet).
        self.revisions = [-1] * len(offsets)
        self._python = [False] * len(offsets)
        self.unanchored: tuple[int, ...] = ()
        contacts_i = []
        contact_offsets = []
        col, ineq = nv, 0
        for contact in active:
            spec = contact.compiled_spec()
            contacts_i.append((spec.size, slot(spec.frame), col, p, ineq, spec.rows))
            contact_offsets.append((contact, p, spec.n_params))
            col += spec.size
            ineq += spec.rows
            p += spec.n_params
        self.global_offset = g = p
        p += robot_params(na)
        n_ineq = na + (0 if self.horizon is None else na) + ineq
        sizes = [nv, na, nf, nx, nz, row, g, 0 if self.horizon is None else 1, robot.nq]
        # The kernel's two arrays (wbc.kernels.contact_workspace): the tables, sizes and Pinocchio's addresses in
        # `plan`, every float in `store`; the attributes below are views of them.
        self.plan, self.store = workspace.lay_out(
            np.asarray(sizes, dtype=np.int64), np.array(tasks_i, dtype=np.int64).reshape(-1, 6),
            np.array(levels_i, dtype=np.int64).reshape(-1, 2), np.array(contacts_i, dtype=np.int64).reshape(-1, 6),
            len(frames), n_ineq, p, self._addresses)
        self.tasks_i, self.levels_i, self.contacts_i, self.mode, _, _ = workspace.plan_tables(self.plan)

        def view(k: int, *shape: int) -> np.ndarray:
            return workspace.at(self.plan, self.store, k).reshape(shape) if shape else workspace.at(
                self.plan, self.store, k)

        self.params = view(workspace.F_PARAMS)
        limits = self.params[g + ROBOT_TAU_MAX : g + ROBOT_TAU_MAX + 3 * na].reshape(3, na)
        limits[:] = robot.tau_max, robot.q_lower, robot.q_upper
        self.params[g + ROBOT_HORIZON] = 1.0 if self.horizon is None else self.horizon
        self.params[g + ROBOT_MASS] = sum(inertia.mass for inertia in self.model.inertias)
        self.params[g + ROBOT_GRAVITY : g + ROBOT_GRAVITY + 3] = self.model.gravity.linear
        #: Per task: the task and its parameter row (a view of :attr:`params`); per active contact the same.
        self.task_rows = [(task, self.params[off : off + n]) for task, off, n in offsets]
        self.contact_rows = [(contact, self.params[off : off + n]) for contact, off, n in contact_offsets]
        self.nf, self.nx, self.nz = nf, nx, nz
        self.n_ineq = n_ineq
        self.frame_ids = tuple(frames)
        self.frames = view(workspace.F_FRAMES, max(len(frames), 1), 12 * nv + 16)
        # A view of the joints' poses in Pinocchio's data (oMi), each frame's parent joint and its placement on it:
        # wbc.kernels.frames.frame_poses makes the frames' poses from them. plan() checked that the view exists.
        *self._poses, supports = self.frame_tables(self.frame_ids)
        view(workspace.F_MASKS, len(frames), nv)[:] = supports
        self.com = view(workspace.F_COM, 3, 3)
        n_levels = len(self.levels)
        self.xp, self.Z = view(workspace.F_XP), view(workspace.F_Z, nx, nz)
        Az, bz = view(workspace.F_AZ, row, nz), view(workspace.F_BZ)
        Hs, cs = view(workspace.F_HS, n_levels, nz, nz), view(workspace.F_CS, n_levels, nz)
        self.Cz, self.lower, self.upper = view(workspace.F_CZ, n_ineq, nz), view(workspace.F_LOWER), view(workspace.F_UPPER)
        self.bounds, self.lb = view(workspace.F_BOUNDS), view(workspace.F_LB)
        self.x, self.tau = view(workspace.F_X), view(workspace.F_TAU)
        self.level_views = [(Hs[k], cs[k], Az[r0:r1], bz[r0:r1]) for k, (r0, r1) in enumerate(levels_i)]
        #: Each active contact's slice of x.
        self.slices = tuple(slice(int(c[2]), int(c[2] + c[0])) for c in contacts_i)
        self.sizes = {"variables": nx, "equalities": 6 + nf, "inequalities": n_ineq}
        for task, row_ in self.task_rows:
            task.bind_compiled_row(row_)

    def _write(self, tasks_only: bool = False) -> bool:
        """Write the tasks' and contacts' numbers; ``False`` when one is not set yet (a target, an anchor).

        ``tasks_only``: the tasks edited since they were last written (their :attr:`~wbc.tasks.Task.revision`
        moved; a reach's target each step), the contacts as they were.
        """
        revisions = self.revisions
        python = self._python
        moved = False
        for i, (task, row) in enumerate(self.task_rows):
            revision = getattr(task, "revision", 0)
            if tasks_only and revisions[i] == revision:
                continue
            revisions[i] = -1
            if not task.compiled_ready:
                return False
            task.compiled_inputs(0.0, None, row)
            revisions[i] = revision
            in_python = task.targets_in_python
            if in_python != python[i]:
                python[i] = in_python
                moved = True
        if moved or not tasks_only:  # (a kept layout's list may predate its flags: made again on every full write)
            self.python_targets = [(task, row) for (task, row), on in zip(self.task_rows, python, strict=True) if on]
        if tasks_only:
            return True
        unanchored = []
        for k, (contact, row) in enumerate(self.contact_rows):
            if contact.anchor is None:  # a contact switched on: it anchors where it is at this step (__call__)
                unanchored.append(k)
                continue
            contact.compiled_inputs(row, BIG)
        self.unanchored = tuple(unanchored)
        return True

    def _anchor(self) -> None:
        """Anchor the contacts switched on where their point is now (the frames' poses of this step), as
        :meth:`wbc.contacts.Contact.kinematics` does on the numpy path, and write their numbers."""
        nv = self.nv
        for k in self.unanchored:
            contact, row = self.contact_rows[k]
            pose = self.frames[self.frame_ids.index(contact.frame_id), 12 * nv :].reshape(4, 4)
            R = pose[:3, :3].copy()
            contact.anchor = (pose[:3, 3] + R @ contact.offset, R)
            contact.compiled_inputs(row, BIG)
        self.unanchored = ()
        self.contact_edits = Contact.edits  # (the anchors' own edits: nothing else to write again)

    def prepare(self) -> bool:
        """Lay out and write again after an edit; whether the compiled step can take this step.

        ``False``: a target is still unset (the numpy path's first step sets it). A contact switched on is
        anchored by the step itself (where its point is at that step, as the numpy path anchors it).
        :attr:`layout_changed` says whether the active contacts changed.
        """
        self.layout_changed = False
        if Contact.edits != self.contact_edits or not self.ready:
            active = tuple(c for c in self.contacts if c.active)
            if active != self.active or not hasattr(self, "params"):
                self._lay_out(active)
                self.layout_changed = True
            self.ready = bool(active) and self._write()
            self.contact_edits, self.task_edits = Contact.edits, Task.edits
        elif Task.edits != self.task_edits:
            self.ready = self._write(tasks_only=True)
            self.task_edits = Task.edits
        return self.ready

    # -- step ---------------------------------------------------------------------------------------------------

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float, relaxed: bool = False) -> int:
        """Pinocchio and the kernel on a state of the right shapes: :data:`CLOSED_FORM`, :data:`SOLVE`, :data:`REFERENCE`.

        :data:`INVALID` when ``q`` or ``v`` is not finite or the base quaternion not of unit norm (the kernel
        checks, in one pass; nothing is computed from them).

        With ``relaxed`` the kernel runs on the Pinocchio results of the last call (the fallback's rung).
        """
        model, data = self.model, self.data
        self.write_python_targets(t)  # (a trajectory's target at this step's time)
        if not relaxed:
            start = time.perf_counter_ns()
            # One pass for M (its upper triangle), h, the joints' world Jacobians and their time variation
            # (the kernel makes the frames' and their drifts from them), the centre of mass and its
            # Jacobian; then the frames' poses.
            pin.computeAllTerms(model, data, q, v)
            self.com[0] = self._com
            # The frames' poses from their joints' in one compiled call, where updateFramePlacements costs
            # 1.7-2.0 µs for the Go2's 63 frames and the G1's 79, and one call per frame 0.7 µs each.
            frame_poses(*self._poses, self.frames, self.nv)
            self.take_state(q, v)
            if self.unanchored:
                self._anchor()
            self.dynamics_us = (time.perf_counter_ns() - start) * 1e-3
        self.mode[M_RELAXED] = 1 if relaxed else 0
        code = kernel.contact_step(self.plan, self.store, self.q_in, self.v_in, float(t), REGULARIZATION)
        if code in (CLOSED_FORM, SOLVE):
            self.count(code == CLOSED_FORM)
        return int(code)

    @property
    def torque_ok(self) -> bool:
        """Whether the last closed form's torque is finite and within the limits (the kernel checked, then clipped it)."""
        return bool(self.mode[M_TORQUE_OK])

    def assembled(self) -> tuple[list[tuple[np.ndarray, ...]], np.ndarray, np.ndarray, np.ndarray, np.ndarray,
                                 np.ndarray]:
        """The QP the last :data:`SOLVE` left: ``(levels, C, lower, upper, lb, ub)`` on z (views of the workspace)."""
        m = int(self.mode[M_ROWS_USED])
        np.negative(self.bounds, out=self.lb)
        return self.level_views, self.Cz[:m], self.lower[:m], self.upper[:m], self.lb, self.bounds

    def finish(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(x, tau)`` of a solver's ``z`` (copies)."""
        kernel.solution_torque(self.plan, self.store, np.ascontiguousarray(z, dtype=float))
        return self.x.copy(), self.tau.copy()

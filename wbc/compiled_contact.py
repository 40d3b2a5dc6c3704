r"""The compiled step of the floating-base contact QP (:class:`wbc.contact_qp.ContactQPController`).

When the controller is built, its tasks are checked: when every one is a
shipped task of :mod:`wbc.tasks` (of that very class, with a
form the kernel knows) and every contact a shipped one, the structure is
laid out in integer tables and one parameter array: which task at which
level with how many rows, which frame each task and contact reads, where
each contact's force sits in :math:`x`, its inequality rows. It is laid out
again when the set of active contacts changes, and its numbers (targets,
gains, anchors, friction rows) are written again when a task or a contact is
edited (:attr:`wbc.tasks.Task.edits`, :attr:`wbc.contacts.Contact.edits`).

A step is Pinocchio's calls (the centre of mass with its drift, the joint
Jacobians with their time variation, each frame's pose and world-aligned
Jacobians, ``crba`` and ``nonLinearEffects``) and one compiled call,
:func:`wbc.kernels.contact.contact_step`, which forms the contact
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

from wbc.contacts import Contact, PointContact, SoleContact
from wbc.kernels import cached_on_disk, kernel_state, memory
from wbc.kernels import contact as kernel
from wbc.kernels.assembly import frame_placements, frame_poses, joint_pose_table
from wbc.kernels.contact_layout import (
    CLOSED_FORM,
    COM,
    COM_INTEGRATOR,
    COM_PARAMS,
    CONTACT_FIXED,
    CONTACT_FORCE,
    CONTACT_UPPER,
    BIG,
    FORCE_PARAMS,
    FRAME_ACCELERATION,
    FRAME_DAMPING,
    FRAME_OFFSET,
    FRAME_ON,
    FRAME_PARAMS,
    FRAME_POSITION,
    FRAME_STIFFNESS,
    FRAME_TARGET,
    FRAME_VELOCITY,
    INVALID,
    M_RELAXED,
    M_ROWS_USED,
    M_TORQUE_OK,
    MOMENTUM,
    MOMENTUM_PARAMS,
    ORIENTATION,
    ORIENTATION_PARAMS,
    POSTURE,
    REFERENCE,
    SOLVE,
    WHOLE_POSTURE,
)
from wbc.solvers.hierarchy import REGULARIZATION
from wbc.tasks.angular_momentum_task import AngularMomentumTask
from wbc.tasks.base_orientation_task import BaseOrientationTask
from wbc.tasks.com_task import CoMTask
from wbc.tasks.contact_force_task import ContactForceTask
from wbc.tasks.frame_position_task import FramePositionTask
from wbc.tasks.joint_posture_task import JointPostureTask
from wbc.tasks.swing_foot_task import SwingFootTask
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.robot import Robot

__all__ = ["CLOSED_FORM", "INVALID", "REFERENCE", "SOLVE", "CompiledContactQP", "announce_contact_compile", "why_not_compiled"]

_ANNOUNCED = False

#: Time numba takes to compile the contact kernels with a cold cache [s]: 55 s measured for the first two steps
#: of a Go2 balance controller on the shared 2-core machine (an empty ``NUMBA_CACHE_DIR``).
CONTACT_COMPILE_S = 60

_KINDS = {CoMTask: COM, BaseOrientationTask: ORIENTATION, JointPostureTask: POSTURE,
          FramePositionTask: FRAME_POSITION, ContactForceTask: CONTACT_FORCE, AngularMomentumTask: MOMENTUM,
          SwingFootTask: FRAME_POSITION}  # a swing foot: a frame's point with feed-forward terms


def _kind(task: Task) -> int:
    """The kernel's kind of a shipped task (a posture over the base too is a kind of its own)."""
    kind = _KINDS[type(task)]
    return WHOLE_POSTURE if kind == POSTURE and task.base else kind


def contact_kernel_cached() -> bool:
    """Whether numba's on-disk cache holds the compiled :func:`~wbc.kernels.contact.contact_step`."""
    return cached_on_disk(kernel.contact_step)


def announce_contact_compile() -> None:
    """Say on stderr, once per process, that numba compiles the contact kernel when its cache is cold."""
    global _ANNOUNCED
    if _ANNOUNCED:
        return
    _ANNOUNCED = True
    if kernel.contact_step.signatures or contact_kernel_cached():
        return
    print(f"wbc: compiling the contact QP's kernels, once: about {CONTACT_COMPILE_S} s (longer on a busy machine)",
          file=sys.stderr, flush=True)


def why_not_compiled(robot: Robot, tasks: Sequence[Task], contacts: Sequence[Contact]) -> str:
    """Why the compiled step cannot run these tasks and contacts ('' when it can)."""
    if robot.nq != robot.nv + 1 or robot.na != robot.nv - 6:
        return "the joints are not all one-coordinate joints"
    for task in tasks:
        kind = type(task)
        if kind not in _KINDS:
            return f"{kind.__name__} is not a shipped floating-base task of wbc.tasks"
        if kind is ContactForceTask and task.reference is not None:
            return "ContactForceTask with a reference: a Python callable"
    for contact in contacts:
        if type(contact) not in (Contact, PointContact, SoleContact):
            return f"{type(contact).__name__} is not a shipped contact"
    if joint_pose_table(robot.pin_model, robot.pin_model.createData()) is None:
        return "this Pinocchio lays out its joints' poses (data.oMi) otherwise"
    return ""


class CompiledContactQP(memory.Pinned):
    """The compiled step of one contact QP (built by the controller; see the module docstring).

    Attributes:
        steps: Steps the closed form decided; declined: steps handed to the solver.
        sizes: The QP's size of the current layout (``variables``, ``equalities``, ``inequalities``).
    """

    def __init__(self, robot: Robot, levels: Sequence[Sequence[Task]], contacts: Sequence[Contact],
                 joint_limit_horizon: float | None) -> None:
        self.robot = robot
        self.model = robot.pin_model
        self.data = self.model.createData()
        self.levels = [list(level) for level in levels]
        self.contacts = list(contacts)
        self.horizon = joint_limit_horizon
        self.nv, self.na = robot.nv, robot.na
        self.com = np.zeros((3, 3))
        self.q_in = np.zeros(robot.nq)
        self.v_in = np.zeros(robot.nv)
        self.mode = np.zeros(3, dtype=np.int64)
        self.steps = 0
        self.declined = 0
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
        self._views = (data.Jcom, data.M, data.nle, data.J, data.dJ)
        #: The centroidal momentum matrix and its time variation, from the same computeAllTerms (the momentum task).
        self._centroidal = (data.Ag, data.dAg)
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
            for task, kind, off in self.task_params:
                if kind == COM:
                    task.keep_integrator_in(self.params[off + COM_INTEGRATOR : off + COM_INTEGRATOR + 4])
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
        self.task_params: list[tuple[Task, int, int]] = []
        for k, level in enumerate(self.levels):
            r0 = row
            for task in level:
                kind = _kind(task)
                if kind == COM:
                    dim, n_params, fs = 3, COM_PARAMS, -1
                elif kind == ORIENTATION:
                    dim, n_params, fs = 3, ORIENTATION_PARAMS, slot(task.frame_id)
                elif kind == FRAME_POSITION:
                    dim, n_params, fs = 3, FRAME_PARAMS, slot(task.frame_id)
                elif kind == POSTURE:
                    dim, n_params, fs = na, 1 + 2 * na + robot.nq, -1
                elif kind == WHOLE_POSTURE:
                    dim, n_params, fs = nv, 1 + 2 * nv + robot.nq, -1
                elif kind == MOMENTUM:
                    dim, n_params, fs = 3, MOMENTUM_PARAMS, -1
                else:
                    dim, n_params, fs = nf, FORCE_PARAMS, -1
                tasks_i.append((kind, k, fs, row, dim, p))
                self.task_params.append((task, kind, p))
                row += dim
                p += n_params
            levels_i.append((r0, row))
        #: Each task's revision when its numbers were last written (-1: not yet).
        self.revisions = [-1] * len(self.task_params)
        #: The swing tasks, with their numbers' offset: a trajectory's target is read at each step's time.
        self.swings = [(task, p) for task, kind, p in self.task_params if type(task) is SwingFootTask]
        self.unanchored: tuple[int, ...] = ()
        contacts_i = []
        self.contact_params: list[tuple[Contact, int, int]] = []
        col, ineq = nv, 0
        for contact in active:
            n_rows = 5 if contact.size == 3 else 17
            contacts_i.append((contact.size, slot(contact.frame_id), col, p, ineq, n_rows))
            self.contact_params.append((contact, p, n_rows))
            col += contact.size
            ineq += n_rows
            p += CONTACT_FIXED + n_rows * contact.size + n_rows
        self.global_offset = p
        p += 3 * na + 5
        self.params = np.zeros(p)
        g = self.global_offset
        self.params[g : g + na] = robot.tau_max
        self.params[g + na : g + 2 * na] = robot.q_lower
        self.params[g + 2 * na : g + 3 * na] = robot.q_upper
        self.params[g + 3 * na] = 1.0 if self.horizon is None else self.horizon
        self.params[g + 3 * na + 1] = sum(inertia.mass for inertia in self.model.inertias)
        self.params[g + 3 * na + 2 : g + 3 * na + 5] = self.model.gravity.linear
        self.tasks_i = np.array(tasks_i, dtype=np.int64).reshape(-1, 6)
        self.levels_i = np.array(levels_i, dtype=np.int64).reshape(-1, 2)
        self.contacts_i = np.array(contacts_i, dtype=np.int64).reshape(-1, 6)
        self.sizes_i = np.array([nv, na, nf, nx, nz, row, g, 0 if self.horizon is None else 1, robot.nq],
                                dtype=np.int64)
        self.nf, self.nx, self.nz = nf, nx, nz
        n_ineq = na + (0 if self.horizon is None else na) + ineq
        self.n_ineq = n_ineq
        self.frame_ids = tuple(frames)
        self.frames = np.zeros((max(len(frames), 1), 12 * nv + 16))
        # A view of the joints' poses in Pinocchio's data (oMi), each frame's parent joint and its placement on it:
        # wbc.kernels.assembly.frame_poses makes the frames' poses from them. plan() checked that the view exists.
        self._poses = (joint_pose_table(self.model, self.data), *frame_placements(self.model, self.frame_ids))
        self.masks = np.zeros((len(frames), nv), dtype=np.int64)
        model = self.model
        for s, fid in enumerate(frames):
            for joint in model.supports[model.frames[fid].parentJoint]:
                if joint > 0:
                    jm = model.joints[joint]
                    self.masks[s, jm.idx_v : jm.idx_v + jm.nv] = 1
        n_levels = len(self.levels)
        self.xp = np.zeros(nx)
        self.Z = np.zeros((nx, nz))
        self.Az = np.zeros((row, nz))
        self.bz = np.zeros(row)
        self.Hs = np.zeros((n_levels, nz, nz))
        self.cs = np.zeros((n_levels, nz))
        self.Cz = np.zeros((n_ineq, nz))
        self.lower = np.zeros(n_ineq)
        self.upper = np.zeros(n_ineq)
        self.bounds = np.zeros(nz)
        self.lb = np.zeros(nz)
        self.x = np.zeros(nx)
        self.tau = np.zeros(na)
        self.Jc = np.zeros((nf, nv))
        self.level_views = [(self.Hs[k], self.cs[k], self.Az[r0:r1], self.bz[r0:r1])
                            for k, (r0, r1) in enumerate(levels_i)]
        #: Each active contact's slice of x.
        self.slices = tuple(slice(int(c[2]), int(c[2] + c[0])) for c in contacts_i)
        self.sizes = {"variables": nx, "equalities": 6 + nf, "inequalities": n_ineq}
        for task, kind, off in self.task_params:
            if kind == COM:
                task.keep_integrator_in(self.params[off + COM_INTEGRATOR : off + COM_INTEGRATOR + 4])

    def _write(self, tasks_only: bool = False) -> bool:
        """Write the tasks' and contacts' numbers; ``False`` when one is not set yet (a target, an anchor).

        ``tasks_only``: the tasks edited since they were last written (their :attr:`~wbc.tasks.Task.revision`
        moved; a reach's target each step), the contacts as they were.
        """
        params = self.params
        revisions = self.revisions
        for i, (task, kind, p) in enumerate(self.task_params):
            revision = getattr(task, "revision", 0)
            if tasks_only and revisions[i] == revision:
                continue
            revisions[i] = -1
            params[p] = task.weight
            if kind == COM:
                if task.target is None:
                    return False
                params[p + 1 : p + 4] = task.stiffness
                params[p + 4 : p + 7] = task.damping
                params[p + 7 : p + 10] = task.target
                params[p + 10 : p + 13] = task.target_velocity
                params[p + 13 : p + 16] = task.target_acceleration
                params[p + 16] = task.mass
                params[p + 17] = task.integral
                params[p + 18] = task.integral_limit
            elif kind == ORIENTATION:
                if task.target is None:
                    return False
                params[p + 1] = task.stiffness
                params[p + 2] = task.damping
                params[p + 3 : p + 12] = np.asarray(task.target).ravel()
            elif kind == FRAME_POSITION:
                params[p + FRAME_STIFFNESS : p + FRAME_STIFFNESS + 3] = task.stiffness
                params[p + FRAME_DAMPING : p + FRAME_DAMPING + 3] = task.damping
                if type(task) is SwingFootTask:
                    params[p + FRAME_OFFSET : p + FRAME_OFFSET + 3] = task.offset
                    params[p + FRAME_ON] = 1.0 if task.active else 0.0
                    if task.target is not None:  # (a trajectory's target is read at each step's time: __call__)
                        position, velocity, acceleration = task.target
                        params[p + FRAME_TARGET : p + FRAME_TARGET + 3] = position
                        params[p + FRAME_VELOCITY : p + FRAME_VELOCITY + 3] = velocity
                        params[p + FRAME_ACCELERATION : p + FRAME_ACCELERATION + 3] = acceleration
                else:
                    if task.target is None:
                        return False
                    params[p + FRAME_TARGET : p + FRAME_TARGET + 3] = task.target
                    params[p + FRAME_ON] = 1.0  # no feed-forward, offset zero (the layout's zeros)
            elif kind in (POSTURE, WHOLE_POSTURE):
                rows = self.na if kind == POSTURE else self.nv
                params[p + 1 : p + 1 + rows] = task.stiffness
                params[p + 1 + rows : p + 1 + 2 * rows] = task.damping
                params[p + 1 + 2 * rows : p + 1 + 2 * rows + self.robot.nq] = task.target
            elif kind == MOMENTUM:
                params[p + 1 : p + 4] = task.damping
                params[p + 4 : p + 7] = task.target
            revisions[i] = revision
        if tasks_only:
            return True
        unanchored = []
        for k, (contact, p, n_rows) in enumerate(self.contact_params):
            if contact.anchor is None:  # a contact switched on: it anchors where it is at this step (__call__)
                unanchored.append(k)
                continue
            self._write_contact(contact, p, n_rows)
        self.unanchored = tuple(unanchored)
        return True

    def _write_contact(self, contact: Contact, p: int, n_rows: int) -> None:
        """One contact's numbers: gains, offset, anchor, the normal-force row's upper bound, the inequality rows."""
        params = self.params
        params[p] = contact.kp
        params[p + 1] = contact.kd
        params[p + 2 : p + 5] = contact.offset
        params[p + 5 : p + 8] = contact.anchor[0]
        params[p + 8 : p + 17] = np.asarray(contact.anchor[1]).ravel()
        bound = contact.normal_force_bound
        params[p + CONTACT_UPPER] = BIG if bound is None else bound
        C, lower = contact.inequalities()
        rows = p + CONTACT_FIXED
        params[rows : rows + n_rows * contact.size] = C.ravel()
        params[rows + n_rows * contact.size : rows + n_rows * contact.size + n_rows] = lower

    def _anchor(self) -> None:
        """Anchor the contacts switched on where their point is now (the frames' poses of this step), as
        :meth:`wbc.contacts.Contact.kinematics` does on the numpy path, and write their numbers."""
        nv = self.nv
        for k in self.unanchored:
            contact, p, n_rows = self.contact_params[k]
            pose = self.frames[self.frame_ids.index(contact.frame_id), 12 * nv :].reshape(4, 4)
            R = pose[:3, :3].copy()
            contact.anchor = (pose[:3, 3] + R @ contact.offset, R)
            self._write_contact(contact, p, n_rows)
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
        params = self.params
        for task, p in self.swings:
            if task.trajectory is not None:  # the target at this step's time
                position, velocity, acceleration = task.desired(t)
                params[p + FRAME_TARGET : p + FRAME_TARGET + 3] = position
                params[p + FRAME_VELOCITY : p + FRAME_VELOCITY + 3] = velocity
                params[p + FRAME_ACCELERATION : p + FRAME_ACCELERATION + 3] = acceleration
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
            self.q_in, self.v_in = kernel_state(q, v)
            if self.unanchored:
                self._anchor()
            self.dynamics_us = (time.perf_counter_ns() - start) * 1e-3
        Jcom, M_raw, h, Jw, dJw = self._views
        self.mode[M_RELAXED] = 1 if relaxed else 0
        code = kernel.contact_step(
            self.tasks_i, self.levels_i, self.contacts_i, self.sizes_i, self.mode, self.params, self.q_in, self.v_in,
            M_raw, h, Jw, dJw, self.masks, self.frames, self.com, Jcom, *self._centroidal, float(t), REGULARIZATION, self.xp, self.Z, self.Az, self.bz,
            self.Hs, self.cs, self.Cz, self.lower, self.upper, self.bounds, self.x, self.tau, self.Jc,
        )
        if code == CLOSED_FORM:
            self.steps += 1
        elif code == SOLVE:
            self.declined += 1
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
        M_raw, h = self._views[1:3]
        kernel.solution_torque(M_raw, h, self.Jc, self.xp, self.Z, np.ascontiguousarray(z, dtype=float),
                               self.sizes_i, self.x, self.tau)
        return self.x.copy(), self.tau.copy()

    @property
    def state_arguments(self) -> tuple[np.ndarray, np.ndarray]:
        """The last step's ``(q, v)`` (the controller's own copies, not overwritten)."""
        return self.q_in, self.v_in

r"""The compiled step of any stack of the shipped tasks and limits.

When the controller is built, every task and limit is asked for its
:meth:`compiled_spec` (:mod:`wbc.spec`); if each has one, the stack's
structure (which task at which level, how many rows, which frames) is laid
out once in integer tables and one float workspace. A step then runs
Pinocchio's calls, writes each task's targets and gains and each limit's
previous command into one parameter array (``compiled_inputs``), and makes
one compiled call, :func:`wbc.kernels.assembly.assemble_step`, which
assembles every row and tries the equality-first closed form. When a limit
would be active, the same workspace holds every level's objective and the
limits, and :meth:`wbc.solve.HierarchicalQP.solve_assembled` solves them: the
same solver code as the reference path, on the same numbers.

A task without a compiled form (a user's :class:`~wbc.Task` subclass with
``compute_residual`` only) makes the step *hybrid*: it is laid out as
:data:`~wbc.spec.PYTHON_ROWS`, and each step one compiled call makes the state
it reads (:class:`HybridState`), its ``compute_residual`` runs once, and its
rows, weight and metric are written into the workspace before the kernel call
(:meth:`CompiledStack.write_user_rows`); nothing else runs in Python per task.
"""

from __future__ import annotations

import sys
import time
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from wbc.compiled_step import CompiledStep
from wbc.kernels import assembly, cached_on_disk, interpreted, memory
from wbc.kernels.assembly import CLOSED_FORM, CONTRADICT, NOT_FINITE, SOLVE
from wbc.kernels.frames import joint_pose_table
from wbc.kernels.assembly import (
    L_A, L_B, L_C, L_C_LEVEL, L_H, L_LB, L_LOWER, L_M, L_MINV, L_TAU, L_UB, L_UPPER, L_WRENCH, L_X, M_BOX,
    M_CLIP, M_TORQUE, M_TRY,
)
from wbc.solvers.hierarchy import NULL_SPACE_RCOND, REGULARIZATION
from wbc.spec import (
    FIXED_KINDS, JOINT, PYTHON_ROWS, ROWS_FULL_RANK, ROWS_METRIC, TORQUE, TaskSpec, compiled_as_defined, rows_params,
    task_params,
)

from wbc.kernels.dynamics import mass_matrix_terms
from wbc.state import FrameState, RobotState
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.limits import Limit
    from wbc.objective import Residual
    from wbc.robot import Robot

_ANNOUNCED = False

#: Time numba takes to compile the step's kernels with a cold cache [s]: 54 s measured on an idle
#: 2-core machine, 122 s on the same machine under load (``python benchmarks/first_step.py --cold``).
FIRST_COMPILE_S = 60


def announce_first_compile() -> None:
    """Say on stderr, once per process, that numba compiles the kernels when its cache is cold.

    The kernels are cached on disk (``cache=True``), so only the first process
    after an install (or a change of the kernels) compiles them.
    """
    global _ANNOUNCED
    if _ANNOUNCED:
        return
    _ANNOUNCED = True
    if interpreted.active() or assembly.assemble_step.signatures or kernels_cached():
        return
    print(f"wbc: compiling kernels, once: about {FIRST_COMPILE_S} s (longer on a busy machine)", file=sys.stderr,
          flush=True)


def kernels_cached() -> bool:
    """Whether numba's on-disk cache holds the compiled :func:`~wbc.kernels.assembly.assemble_step`."""
    return cached_on_disk(assembly.assemble_step)


#: :meth:`CompiledStack.__call__`'s code when a Python task's rows changed in number: the stack is laid out again
#: (:meth:`CompiledStack.plan` with :attr:`CompiledStack.user_dims`) before the kernel runs.
RESHAPE = 4

__all__ = ["CLOSED_FORM", "CONTRADICT", "NOT_FINITE", "RESHAPE", "SOLVE", "CompiledStack", "announce_first_compile",
           "kernels_cached", "python_task"]


#: The methods whose formulas a task's compiled form stands for.
_RESIDUAL_METHODS = ("compute_residual", "errors", "jacobian", "jacobian_dot_v", "target")


def _compiled_as_defined(task: Task) -> bool:
    """Whether ``task`` has a fixed-base compiled form written for its own residual (:func:`wbc.spec.compiled_as_defined`).

    A subclass that overrides how the residual is made (``compute_residual``,
    ``errors``, ``jacobian``, ...) but not ``compiled_spec`` would be
    assembled as its parent: it runs the reference path instead.
    """
    return compiled_as_defined(task, _RESIDUAL_METHODS) and task.compiled_spec().kind in FIXED_KINDS  # type: ignore[union-attr]


def python_task(task: Task) -> bool:
    """Whether the hybrid step evaluates ``task`` in Python for its rows: a task without a compiled form.

    The library's :class:`~wbc.tasks.HybridForceTask` (and its subclasses)
    keeps the general path: its force integral and measured wrench make the
    figures of ``wbc wipe``, which are the general path's; moving it to the
    hybrid step is a change of its own, checked against them.
    """
    from wbc.tasks.hybrid_force_task import HybridForceTask

    return not _compiled_as_defined(task) and not isinstance(task, HybridForceTask)


def _buffers_in_place(data: pin.Data, n: int) -> bool:
    """Whether Pinocchio's M, h, J and J̇ in ``data`` are the contiguous views the kernel reads at their addresses."""
    def fortran(a: np.ndarray, shape: tuple[int, int]) -> bool:
        return a.shape == shape and a.dtype == np.float64 and bool(a.flags.f_contiguous)

    nle = data.nle
    return (fortran(data.M, (n, n)) and fortran(data.J, (6, n)) and fortran(data.dJ, (6, n))
            and nle.shape == (n,) and nle.dtype == np.float64 and bool(nle.flags.c_contiguous))


def _readonly_view(array: np.ndarray) -> np.ndarray:
    """A read-only view of ``array`` (which the compiled step keeps writing)."""
    view = array.view()
    view.setflags(write=False)
    return view


class HybridState(RobotState):
    """The :class:`~wbc.RobotState` the hybrid step gives the Python tasks, made once and renewed in place.

    Its arrays are read-only views of the compiled step's store and of
    Pinocchio's ``h``, which each step rewrites (:meth:`CompiledStack.write_user_rows`):
    it holds the step under way (a task that keeps it keeps a moving view).
    :math:`M` and :math:`M^{-1}` are made when first read in a step, from
    that step's ``crba`` (one compiled Cholesky, as the general path's).
    """

    @classmethod
    def over(cls, q: np.ndarray, v: np.ndarray, M_raw: np.ndarray, h: np.ndarray,
             frames: dict[int, FrameState]) -> HybridState:
        """The state viewing ``q``, ``v``, Pinocchio's ``M_raw`` (upper triangle) and ``h``, and ``frames``."""
        state = object.__new__(cls)
        state.__dict__.update(q=_readonly_view(q), v=_readonly_view(v), h=_readonly_view(h), frames=frames,
                              _M_raw=M_raw, _terms=None)
        return state

    def renew(self) -> None:
        """Forget the last step's :math:`M` and :math:`M^{-1}` (the arrays it views are this step's)."""
        self.__dict__["_terms"] = None

    def _mass_terms(self) -> tuple[np.ndarray, np.ndarray]:
        terms = self.__dict__["_terms"]
        if terms is None:
            # The upper triangle, as the kernel reads crba's output (wbc.kernels.assembly).
            M, M_inv = mass_matrix_terms(self.__dict__["_M_raw"], True)
            M.setflags(write=False)
            M_inv.setflags(write=False)
            terms = self.__dict__["_terms"] = (M, M_inv)
        return terms

    @property  # type: ignore[override]
    def M(self) -> np.ndarray:
        """:math:`M`, shape ``(n_v, n_v)`` [kg·m²]."""
        return self._mass_terms()[0]

    @property  # type: ignore[override]
    def M_inv(self) -> np.ndarray:
        """:math:`M^{-1}`, shape ``(n_v, n_v)`` [1/(kg·m²)]."""
        return self._mass_terms()[1]


class CompiledStack(CompiledStep):
    """The compiled step of one controller's stack (build it with :meth:`plan`).

    Attributes:
        steps: Steps on which the closed form gave the torque.
        declined: Steps handed to the solver (a limit active, or no closed form tried).
    """

    def __init__(self, robot: Robot, levels: Sequence[Sequence[Task]], limits: Sequence[Limit],
                 data: pin.Data, dt: float, user_dims: dict[Task, int] | None = None) -> None:
        super().__init__(robot, data)
        self.dt = float(dt)
        n = robot.nv
        self.n = n
        self.tasks = [task for level in levels for task in level]
        self.limits = list(limits)
        #: The rows of each task evaluated in Python (the hybrid step); -1 before its first evaluation.
        self.user_dims = {task: (user_dims or {}).get(task, -1) for task in self.tasks if python_task(task)}
        specs = [
            TaskSpec(PYTHON_ROWS, -1, 0, max(self.user_dims[task], 0)) if task in self.user_dims
            else task.compiled_spec() for task in self.tasks
        ]
        lspecs = [limit.compiled_spec() for limit in self.limits]
        #: The frames the Python tasks read: frame slots too, made for their state (:meth:`write_user_rows`).
        self.user_frames = tuple(sorted({f for task in self.user_dims for f in task.frames}))
        frames = sorted({s.frame for s in specs if s.kind not in (JOINT, PYTHON_ROWS)} | set(self.user_frames))
        self.frame_ids = tuple(frames)
        slot = {f: i for i, f in enumerate(frames)}
        # Structure tables.
        tasks_i, levels_i = [], []
        row = p = t = 0
        for k, level in enumerate(levels):
            start_row, start_task = row, t
            for _task in level:
                s = specs[t]
                tasks_i.append((s.kind, k, slot.get(s.frame, -1), s.row0, s.dim, p, row))
                row += s.dim
                p += rows_params(s.dim) if s.kind == PYTHON_ROWS else task_params(s.kind, n)
                t += 1
            levels_i.append((start_row, row, start_task, t))
        self.task_offsets = [r[5] for r in tasks_i]
        limits_i = []
        m = 0
        self.limit_offsets = []
        for s in lspecs:
            limits_i.append((s.kind, p, m))
            self.limit_offsets.append(p)
            p += s.n_params
            m += s.rows
        box = p
        p += n
        n_tasks, n_levels = len(self.tasks), len(levels)
        sizes = [n * n, n * n, row * n, row, n_tasks * 36, n_levels * n * n, n_levels * n, m * n, m, m, n, n, n, n,
                 n_tasks * 6, n_tasks * n, assembly.step_work(n, row)]
        offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
        # The kernel's two arrays (assembly.assemble_step): the integer tables in `plan`, every float in `store`;
        # the attributes below are views of them.
        n_frames, width = len(frames), 12 * n + 16
        tables = [np.array(tasks_i, dtype=np.int64).reshape(-1, 7), np.array(levels_i, dtype=np.int64).reshape(-1, 4),
                  np.array(limits_i, dtype=np.int64).reshape(-1, 3)]
        # Views of Pinocchio's joint Jacobians (column-major, updated in place by each pass), of M, h and of the
        # joints' poses (the kernel makes the frames' from them; plan() checked that the poses' view exists). The
        # kernel reads them at their addresses, in the header (wbc.kernels.memory): self.data keeps them.
        self.joint_J, self.joint_dJ = data.J, data.dJ
        self._M_raw, self._h = data.M, data.nle
        self.joint_poses, frame_joints, placements, supports = self.frame_tables(tuple(frames))
        buffers = (self._M_raw, self._h, self.joint_J, self.joint_dJ, self.joint_poses)
        header = [n_tasks, n_levels, len(limits_i), n_frames, p, int(offsets[-1]), self.model.njoints,
                  *(memory.address(buffer) for buffer in buffers)]
        # Each frame's parent joint and its placement on it: the kernel makes the frames' poses from the joints'
        # (wbc.kernels.frames.frame_poses, on a view of Pinocchio's data.oMi, self.joint_poses).
        user_slots = [slot[f] for f in self.user_frames]
        self.plan = np.concatenate([header, *(table.ravel() for table in tables), frame_joints, offsets[:-1],
                                    np.zeros(assembly.N_MODE + 3 * n_levels), [len(user_slots)], user_slots,
                                    ]).astype(np.int64)
        o = assembly.PLAN_HEADER
        views = []
        for table in tables:
            views.append(self.plan[o : o + table.size].reshape(table.shape))
            o += table.size
        self.tasks_i, self.levels_i, self.limits_i = views
        self.frame_joints = self.plan[o : o + n_frames]
        o += n_frames
        self.layout = self.plan[o : o + assembly.N_LAYOUT]
        self.mode = self.plan[o + assembly.N_LAYOUT : o + assembly.N_LAYOUT + assembly.N_MODE]
        slots = max(n_frames, 1)
        # After the workspace: the Python tasks' q, v, and per frame they read J̇v and Jv (wbc.kernels.assembly.user_state_step).
        user_floats = 2 * n + 12 * len(user_slots) if self.user_dims else 0
        self.store = np.zeros(p + assembly.STORE_CONSTANTS + slots * width + n_frames * (n + 12) + int(offsets[-1])
                              + user_floats)
        self.params = self.store[:p]
        self.params[box:box + n] = robot.limits.tau_max
        self.store[p : p + assembly.STORE_CONSTANTS] = (self.dt, REGULARIZATION, NULL_SPACE_RCOND)
        o = p + assembly.STORE_CONSTANTS
        # Per frame: J and J̇ (6 x n each, world-aligned), then its placement as the 4 x 4 homogeneous
        # matrix (one copy a step); the kernel takes J̇v = J̇ v (the frame's classical drift acceleration).
        self.frames = self.store[o : o + slots * width].reshape(slots, width)
        o += slots * width
        self.frame_views = [
            (fr[: 6 * n].reshape(6, n), fr[6 * n : 12 * n].reshape(6, n), fr[12 * n :].reshape(4, 4))
            for fr in self.frames
        ]
        #: Per frame: 1.0 on the velocity indices of the joints that move it (the kernel forms its J and J̇ from
        #: Pinocchio's joint Jacobians, :func:`wbc.kernels.frames.frame_kinematics`).
        self.supports = self.store[o : o + n_frames * n].reshape(n_frames, n)
        o += n_frames * n
        self.placements = self.store[o : o + n_frames * 12].reshape(n_frames, 12)
        self.placements[:] = placements
        o += n_frames * 12
        self.ws = self.store[o : len(self.store) - user_floats]
        torque = next((i for i, s in enumerate(lspecs) if s.kind == TORQUE), -1)
        self.mode[M_CLIP] = 0 if not lspecs else (2 if torque >= 0 else 1)
        self.mode[M_TORQUE] = max(torque, 0)
        self.mode[M_BOX] = box
        self.supports[:] = supports
        # Views the solver and the controller read.
        ws, lay = self.ws, self.layout
        self.M = ws[lay[L_M] : lay[L_M] + n * n].reshape(n, n)
        self.M_inv = ws[lay[L_MINV] : lay[L_MINV] + n * n].reshape(n, n)
        A = ws[lay[L_A] : lay[L_A] + row * n].reshape(row, n)
        b = ws[lay[L_B] : lay[L_B] + row]
        H = ws[lay[L_H] : lay[L_H] + n_levels * n * n].reshape(n_levels, n, n)
        c = ws[lay[L_C_LEVEL] : lay[L_C_LEVEL] + n_levels * n].reshape(n_levels, n)
        self.level_views = [(H[k], c[k], A[r0:r1], b[r0:r1]) for k, (r0, r1, _, _) in enumerate(levels_i)]
        self.C = ws[lay[L_C] : lay[L_C] + m * n].reshape(m, n)
        self.lower = ws[lay[L_LOWER] : lay[L_LOWER] + m]
        self.upper = ws[lay[L_UPPER] : lay[L_UPPER] + m]
        self.lb = ws[lay[L_LB] : lay[L_LB] + n]
        self.ub = ws[lay[L_UB] : lay[L_UB] + n]
        self.x = ws[lay[L_X] : lay[L_X] + n]
        self.tau = ws[lay[L_TAU] : lay[L_TAU] + n]
        self.wrench = ws[lay[L_WRENCH] : lay[L_WRENCH] + n_tasks * 6].reshape(n_tasks, 6)
        #: Per Cartesian task: the task, its parameter row, its frame slot, its rows, its index.
        self.cartesian = [
            (task, self.params[off : off + task_params(s.kind, n)], slot[s.frame], s.dim, i)
            for i, (task, s, off) in enumerate(zip(self.tasks, specs, self.task_offsets, strict=True))
            if s.kind not in (JOINT, PYTHON_ROWS)
        ]
        self.joint = [
            (task, self.params[off : off + task_params(s.kind, n)])
            for task, s, off in zip(self.tasks, specs, self.task_offsets, strict=True) if s.kind == JOINT
        ]
        self.limit_rows = [
            (limit, self.params[off : off + s.n_params]) for limit, s, off in zip(self.limits, lspecs, self.limit_offsets, strict=True)
        ]
        for limit, out in self.limit_rows:
            limit.compiled_inputs(out)
            # The last n + 1 floats of the row: the kernel records each command there itself.
            limit.keep_previous_in(out[-1 - n :])
        for task, _out, _slot, dim, i in self.cartesian:
            task.keep_wrench_in(self.wrench[i, :dim])
        #: Per task evaluated in Python: the task, its rows ``A`` and ``b`` in the workspace, its parameter row
        #: (weight, full rank, metric), its rows.
        self.user = [
            (task, A[r:r + s.dim], b[r:r + s.dim], self.params[off:off + rows_params(s.dim)], s.dim)
            for task, s, off, r in zip(self.tasks, specs, self.task_offsets, (t[6] for t in tasks_i), strict=True)
            if s.kind == PYTHON_ROWS
        ]
        #: Whether the step is hybrid: the kernel assembles the shipped tasks, Python writes the others' rows.
        self.hybrid = bool(self.user)
        #: The state the Python tasks read, its arrays read-only views of the store that each step rewrites
        #: (:meth:`write_user_rows`), ``None`` without such tasks.
        self.user_state = self._user_state(user_slots, user_floats) if self.user_dims else None
        #: Residuals computed on a step whose rows did not fit the layout, for the step laid out again.
        self.pending: list[Residual] | None = None
        #: The Python tasks' ``compute_residual`` time in the last step [µs] (what the hybrid step adds to the
        #: compiled one is this and a few µs of glue, docs/performance.md).
        self.user_us = 0.0
        #: Per Python task: whether its parameter row holds the identity metric.
        self.identity: dict[Task, bool] = {}
        #: Per task: the task, its parameter row, its frame's rotation this step (``None``: a joint task).
        self.task_rows = [(task, out, self.frame_views[slot][2][:3, :3]) for task, out, slot, _d, _i in self.cartesian]
        self.task_rows += [(task, out, None) for task, out in self.joint]
        #: :attr:`wbc.tasks.Task.edits` when the parameters were last written (-1: never).
        self.edits = -1
        self.zero_v = np.zeros(n)
        self._tried: bool | None = None  # what mode[M_TRY] holds (written when it changes)
        announce_first_compile()

    @classmethod
    def plan(cls, robot: Robot, levels: Sequence[Sequence[Task]], limits: Sequence[Limit], data: pin.Data,
             dt: float, user_dims: dict[Task, int] | None = None) -> CompiledStack | None:
        """Return the compiled step of a stack, or ``None`` if a limit, or a task of the library's, has no
        :meth:`compiled_spec`.

        A user's task without a compiled form makes the step hybrid (:func:`python_task`): its rows are
        evaluated in Python each step (``user_dims``: their number, when known) and the kernel does the rest.
        """
        if robot.nq != robot.nv:
            return None  # the joint kernels take q and v of one size
        if any(not _compiled_as_defined(task) and not python_task(task) for level in levels for task in level):
            return None
        if any(limit.compiled_spec() is None for limit in limits):
            return None
        if joint_pose_table(robot.pin_model, data) is None or not _buffers_in_place(data, robot.nv):
            return None  # this Pinocchio lays out its joints' poses or its buffers otherwise
        return cls(robot, levels, limits, data, dt, user_dims)

    def _user_state(self, user_slots: list[int], user_floats: int) -> HybridState:
        """The Python tasks' :class:`HybridState`, viewing the store's tail and the frame slots they read."""
        n = self.n
        tail = self.store[len(self.store) - user_floats :]
        frames = {}
        for i, (fid, slot) in enumerate(zip(self.user_frames, user_slots, strict=True)):
            J, _dJ, pose = self.frame_views[slot]
            drift, velocity = tail[2 * n + 12 * i : 2 * n + 12 * i + 6], tail[2 * n + 12 * i + 6 : 2 * n + 12 * i + 12]
            frame = object.__new__(FrameState)  # the dataclass's fields, read-only views
            frame.__dict__.update(frame_id=fid, position=_readonly_view(pose[:3, 3]),
                                  rotation=_readonly_view(pose[:3, :3]), jacobian=_readonly_view(J),
                                  jacobian_dot_v=_readonly_view(drift), velocity=_readonly_view(velocity))
            frames[fid] = frame
        return HybridState.over(tail[:n], tail[n : 2 * n], self._M_raw, self._h, frames)

    def write_user_rows(self, q: np.ndarray, v: np.ndarray, t: float) -> bool:
        r"""Evaluate each Python task once on this step's state and write its rows, weight and metric.

        One compiled call (:func:`wbc.kernels.assembly.user_state_step`) makes
        the state the tasks read (:attr:`user_state`): the frames' poses,
        world-aligned :math:`J`, :math:`\dot J\nu` and :math:`J\nu` from this
        step's Pinocchio passes, as the compiled tasks see them, with ``q``,
        ``v`` and :math:`h` (:math:`M`, :math:`M^{-1}` when a task reads
        them). Returns ``False`` (the residuals kept in :attr:`pending`,
        :attr:`user_dims` updated) when a task's rows are not the number laid out.
        """
        assembly.user_state_step(self.plan, self.store, q, v)
        state = self.user_state
        state.renew()  # type: ignore[union-attr]
        pending, self.pending = self.pending, None
        start = time.perf_counter_ns()
        residuals = pending or [task.compute_residual(state, t) for task, *_ in self.user]
        self.user_us = (time.perf_counter_ns() - start) * 1e-3
        fits = True
        for (task, A, b, row, dim), residual in zip(self.user, residuals, strict=True):
            if residual.b.shape[0] != dim:
                self.user_dims[task] = residual.b.shape[0]
                fits = False
                continue
            A[:] = residual.A
            b[:] = residual.b
            row[0] = task.weight
            row[ROWS_FULL_RANK] = 1.0 if residual.full_rank else 0.0
            metric = residual.metric
            if metric is not None:
                row[ROWS_METRIC:] = metric.ravel()
                self.identity[task] = False
            elif not self.identity.get(task, False):  # the identity, written once while it lasts
                row[ROWS_METRIC:] = np.eye(dim).ravel()
                self.identity[task] = True
        if not fits:
            self.pending = residuals
        return fits

    def write_task_inputs(self, t: float) -> None:
        """Write every task's parameters (after an edit of some task, :attr:`wbc.tasks.Task.edits`).

        A task without a target takes its frame's orientation this step: the
        frames' poses are made here first (the kernel makes them again, the same).
        """
        self.edits = Task.edits
        self.make_frame_poses(self.joint_poses, self.frame_joints, self.placements, self.frames)
        for task, out, rotation in self.task_rows:
            task.compiled_inputs(t, rotation, out)
        self.python_targets = [(task, out) for task, out, _rotation in self.task_rows if task.targets_in_python]

    def refresh_limits(self) -> None:
        """Read every limit's parameters again (after a change to one, or a reset)."""
        for limit, out in self.limit_rows:
            limit.compiled_inputs(out)

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float, try_closed_form: bool) -> tuple[int, float]:
        """Run Pinocchio and the compiled assembly on a validated state; return ``(code, dynamics_us)``.

        ``code`` is :data:`~wbc.kernels.assembly.CLOSED_FORM` (the torque is
        in :attr:`tau`, :math:`\\ddot q` in :attr:`x`), ``SOLVE`` (the
        workspace holds the QP: :attr:`level_views`, :attr:`C`, ... ),
        ``CONTRADICT`` or ``NOT_FINITE`` (the state holds a NaN or an
        infinity: the kernel checks it, so the caller need not).
        """
        clock = time.perf_counter_ns
        start = clock()
        model, data = self.model, self.data
        # The kinematics, the joints' Jacobians and their time derivatives (J̇v is the classical drift
        # acceleration of getFrameClassicalAcceleration with a = 0, for two calls fewer), M (its upper triangle)
        # and h: the kernel forms each frame's J, J̇ and pose from the joints' (data.J, data.dJ, data.oMi),
        # read at their addresses. Three passes rather than computeAllTerms, which also makes the centre of mass,
        # its Jacobian and the energies: about the same in a loop of their own, but 14-15 µs against 16-17 on
        # the cold caches of a step among other controllers (docs/performance.md, seventh round). The
        # reference path (Robot.compute_state) makes the same three passes, so both see the same M to the bit.
        pin.computeJointJacobiansTimeVariation(model, data, q, v)
        pin.crba(model, data, q)
        pin.nonLinearEffects(model, data, q, v)
        dynamics_us = (clock() - start) * 1e-3
        # What follows is CompiledStep.write_python_targets, take_state and count written out: three calls
        # fewer on every step (docs/performance.md, eleventh round).
        if Task.edits != self.edits:
            self.write_task_inputs(t)
        for task, out in self.python_targets:
            task.compiled_targets(t, out)
        if try_closed_form != self._tried:
            self._tried = try_closed_form
            self.mode[M_TRY] = 1 if try_closed_form else 0
        if not (q.flags.carray and v.flags.carray):  # wbc.kernels.kernel_state: read-only or strided, copied
            q, v = q.copy(), v.copy()
        self.q_in, self.v_in = q, v
        hybrid = self.hybrid  # (Python tasks: fixed at the layout)
        if hybrid and not self.write_user_rows(q, v, t):
            return RESHAPE, dynamics_us
        # write_user_rows made the frames this step (user_state_step): the kernel does not make them again
        code = assembly.assemble_step(self.plan, self.store, q, v, t, hybrid)
        if code == CLOSED_FORM:
            self.steps += 1
        else:
            self.declined += 1
        return code, dynamics_us

    @property
    def h(self) -> np.ndarray:
        """Pinocchio's :math:`h` of the last step [N·m]."""
        return self._h

    def state(self) -> RobotState:
        """The :class:`~wbc.RobotState` of the last step, from its own Pinocchio calls (for the fallbacks)."""
        q, v = self.q_in, self.v_in  # this step's state, as the kernel had it
        with np.errstate(over="ignore", invalid="ignore"):  # an absurd but finite v: J̇v is inf, the chain copes
            kinematics = [
                (fid, pin.SE3(pose[:3, :3].copy(), pose[:3, 3].copy()), J.copy(), dJ @ v)
                for fid, (J, dJ, pose) in zip(self.frame_ids, self.frame_views, strict=False)
            ]
        # Copies: M and h are views of Pinocchio's data, which the next step overwrites.
        # (The Python tasks' frames are frame slots too: the fallbacks, which evaluate every task, find them.)
        return self.robot.state_from_pinocchio(q.copy(), v.copy(), kinematics, self._M_raw.copy(), self._h.copy(),
                                               True)


"""One log for every run: named columns, one value a control step, filled by column sets.

A :class:`Log` is a hook of the simulation loop (:class:`wbc.apps.runner.Runner`)
holding named columns. It is built from :class:`Columns` objects, each one a
scenario's set of columns: what every floating-base run records
(:class:`LeggedColumns`: time, base, tilt, centre of mass, the QP's and
MuJoCo's foot forces, torques, joints, step time, rung) once, and each
application's own set beside it (balance's wrenches and centres of pressure,
the walk's swing targets and contact states, the biped's DCM and CoP), or
the arm's push run's (:class:`RunLog`, filled by
:class:`wbc.apps.scenario.ArmColumns`).

A list column takes any value a step (:meth:`Log.append`; :meth:`Log.array` makes it an array). An array
column has a row shape and a type (:attr:`Columns.shapes`) and is filled in place by index
(:class:`wbc.apps.stream.Rows`): sized for the run up front (``Log(capacity=steps)``), grown by doubling
when its length is unknown, and streamed to files (:class:`wbc.apps.stream.ColumnStore`) past ``chunk``
steps, so an hour-long run is held and summarised in bounded memory.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._io import save_npz
from wbc.apps.checks import make_folder
from wbc.apps.runner import Hook, Runner
from wbc.apps.stream import ColumnStore, Rows, csv_rows, percentile, write_csv, write_npz
from wbc.exceptions import TaskDefinitionError

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence
    from typing import ClassVar

    from wbc.qp_controller import QPController


class Columns:
    """A set of a log's columns: what one kind of run records at each step.

    A subclass names its columns in :attr:`names` and appends one value to
    each of them per step (:meth:`Log.append`), in :meth:`before` (with the
    state before the controller) or :meth:`after` (after MuJoCo's step). A
    column named in :attr:`shapes` is an array column instead: the set writes
    its step's value at row ``log.rows.row`` of ``log.rows.arrays[name]``, and
    the log ends the row after the step (:meth:`Log.after`).
    """

    #: The columns this set fills.
    names: tuple[str, ...] = ()
    #: The row shape of each array column of the set (the others are list columns).
    shapes: ClassVar[Mapping[str, tuple[int, ...]]] = {}
    #: The type of an array column other than float64.
    dtypes: ClassVar[Mapping[str, Any]] = {}

    def before(self, log: Log, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Record what is read before the controller's step (default nothing)."""

    def after(self, log: Log, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
              compute_us: float) -> None:
        """Record the step just taken (default nothing)."""


class Log(Hook):
    """Named columns of one run, one value a control step per column.

    Args:
        *columns: The column sets that fill the log each step, in order; a
            log with none is filled by :meth:`append` alone.
        capacity: Steps the run takes at most (its array columns are sized
            for them), or ``None`` if unknown (they grow by doubling).
        chunk: Steps of array columns held in memory; a longer run streams
            them to files (:class:`wbc.apps.stream.Rows`); ``None`` for never.
        folder: Where a streamed run's files go (default the system's temporary folder).
        **context: Objects the log keeps as attributes for its readers (the
            controller, the driver), e.g. ``Log(..., controller=c)`` gives ``log.controller``.

    A list column's values are read as the list they were appended to
    (``log.t``, ``log.column("t")``) or as one array (:meth:`array`); an array
    column's as the array of its rows written (a streamed run's: a read-only
    memory map of its file).

    Raises:
        TaskDefinitionError: Two column sets name the same column, or a
            context name is a column's or the log's own.
    """

    def __init__(self, *columns: Columns, capacity: int | None = None, chunk: int | None = None,
                 folder: str | Path | None = None, **context: Any) -> None:
        self.sets = list(columns)
        self._columns: dict[str, list[Any] | None] = {}
        self._arrays: dict[str, tuple[int, np.ndarray]] = {}
        self.rows = Rows(capacity, chunk, folder)
        for group in self.sets:
            for name in group.names:
                self.declare(name, group.shapes.get(name), group.dtypes.get(name, float))
        for name, value in context.items():
            if name in self._columns or hasattr(type(self), name) or name in self.__dict__:
                msg = f"log context {name!r} is taken (a column or an attribute of the log)"
                raise TaskDefinitionError(msg)
            setattr(self, name, value)

    def declare(self, name: str, shape: tuple[int, ...] | None = None, dtype: Any = float) -> None:
        """Add an empty column ``name``: a list column, or an array column of row shape ``shape`` and type ``dtype``.

        Raises:
            TaskDefinitionError: ``name`` is already a column, or an array
                column is declared after the log's first step.
        """
        if name in self._columns:
            msg = f"log column {name!r} is declared twice"
            raise TaskDefinitionError(msg)
        if shape is None:
            self._columns[name] = []
            return
        try:
            self.rows.declare(name, shape, dtype)
        except ValueError as error:
            raise TaskDefinitionError(str(error)) from None
        self._columns[name] = None

    def adopt(self, arrays: Mapping[str, np.ndarray], store: ColumnStore | None = None) -> None:
        """Add the filled array columns ``arrays`` (one row a step; a streamed run's: the columns of ``store``).

        Raises:
            TaskDefinitionError: A name is already a column, or columns of different lengths.
        """
        taken = [name for name in arrays if name in self._columns]
        if taken:
            msg = f"log column {taken[0]!r} is declared twice"
            raise TaskDefinitionError(msg)
        try:
            self.rows.adopt({name: np.asanyarray(a) for name, a in arrays.items()}, store)
        except ValueError as error:
            raise TaskDefinitionError(str(error)) from None
        self._columns.update(dict.fromkeys(arrays))

    def does(self, phase: str) -> bool:
        """Whether the log records at ``phase``: after the step, before it if a set has a :meth:`Columns.before`."""
        return phase == "after" or (phase == "before" and any(type(g).before is not Columns.before for g in self.sets))

    def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """Let each column set record what it reads before the step."""
        for group in self.sets:
            group.before(self, runner, k, t, q, v)

    def start(self, runner: Runner) -> None:
        """Make the files of a run that streams its array columns from its first step."""
        self.rows.open()

    def after(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
              compute_us: float) -> None:
        """Let each column set record the step, then end the array columns' row."""
        for group in self.sets:
            group.after(self, runner, k, t, q, v, tau, compute_us)
        if self.rows.shapes:
            self.rows.advance()

    def append(self, name: str, value: Any) -> None:
        """Append this step's ``value`` to list column ``name`` (declared first if new).

        Raises:
            TaskDefinitionError: ``name`` is an array column (filled by index).
        """
        if name not in self._columns:
            self.declare(name)
        column = self._columns[name]
        if column is None:
            msg = f"log column {name!r} is an array column: its sets write it by index (log.rows)"
            raise TaskDefinitionError(msg)
        column.append(value)

    @property
    def stream(self) -> ColumnStore | None:
        """The store the array columns of a run longer than its chunk were streamed to, or ``None`` (in memory)."""
        return self.rows.store

    @property
    def names(self) -> tuple[str, ...]:
        """The columns, in the order they were declared."""
        return tuple(self._columns)

    def __contains__(self, name: object) -> bool:
        """Whether ``name`` is a column."""
        return name in self._columns

    def __len__(self) -> int:
        """Steps logged: the length of the ``t`` column (of the first column if none is ``t``)."""
        name = "t" if "t" in self._columns else next(iter(self._columns), None)
        if name is None:
            return 0
        column = self._columns[name]
        return len(self.rows) if column is None else len(column)

    def column(self, name: str) -> Any:
        """The values of column ``name``, one a step: a list column's list, an array column's rows written.

        Raises:
            TaskDefinitionError: No such column.
        """
        if name not in self._columns:
            msg = f"the log has no column {name!r}; columns: {', '.join(self._columns) or 'none'}"
            raise TaskDefinitionError(msg)
        column = self._columns[name]
        return self.rows.column(name) if column is None else column

    def array(self, name: str) -> np.ndarray:
        """Column ``name`` as one array, shape ``(T, ...)`` (``np.array`` of its values; made again only after a new step).

        Raises:
            TaskDefinitionError: No such column.
        """
        values = self.column(name)
        if self._columns[name] is None:
            return values
        cached = self._arrays.get(name)
        if cached is None or cached[0] != len(values):
            cached = (len(values), np.array(values))
            self._arrays[name] = cached
        return cached[1]

    def __getattr__(self, name: str) -> Any:
        """A column's values by attribute (``log.t``), as :meth:`column`."""
        columns = self.__dict__.get("_columns")
        if columns is not None and name in columns:
            return self.column(name)
        msg = f"{type(self).__name__!r} object has no attribute or column {name!r}"
        raise AttributeError(msg)

    def save(self, path: str | Path, names: Sequence[str] | Mapping[str, str] | None = None) -> Path:
        """Write columns to ``path``: ``.npz`` (one array a column, compressed) or ``.csv`` (one row a step).

        Args:
            path: The file, ending in ``.npz`` or ``.csv``.
            names: The columns to write, in order (default all); a mapping
                gives each file key its column (``{"biped_dcm": "dcm"}``).
                In a ``.csv`` file a column of shape ``(T, a, b)`` is
                written as ``name_i_j`` for each index.

        Raises:
            TaskDefinitionError: Another ending, or a column the log does not have.
        """
        path = Path(path)
        if path.suffix not in (".npz", ".csv"):
            msg = f"log path must end in .npz or .csv, got {str(path)!r}"
            raise TaskDefinitionError(msg)
        if names is None:
            names = self.names
        keys = dict(names) if hasattr(names, "keys") else {name: name for name in names}  # type: ignore[arg-type]
        arrays = {key: self.array(name) for key, name in keys.items()}
        make_folder(path.parent)
        if path.suffix == ".npz":
            np.savez_compressed(path, **arrays)  # type: ignore[arg-type]
            return path
        header, blocks = [], []
        for key, array in arrays.items():
            flat = array.reshape(len(array), -1) if array.ndim > 1 else array[:, None]
            header += [key] if array.ndim == 1 else [f"{key}_{'_'.join(map(str, i))}"
                                                     for i in np.ndindex(*array.shape[1:])]
            blocks.append(flat)
        with path.open("w", newline="", encoding="utf-8") as stream:
            writer = csv.writer(stream)
            writer.writerow(header)
            writer.writerows(csv_rows(blocks, len(self)))
        return path


class LeggedColumns(Columns):
    """The columns of every floating-base run, read from its QP controller and the plant after each step.

    ``t`` [s]; ``base`` the base's position ``(3,)`` [m]; ``tilt`` its angle
    from upright [deg]; ``com`` the centre of mass ``(3,)`` [m] (NaN before
    a state); ``qp_forces`` the QP's force on each contact ``(n_contacts, 3)``,
    world axes [N] (a contact absent from the step's forces: ``inactive``
    if it is switched off, else NaN); ``mj_forces`` MuJoCo's on each foot
    ``(n_feet, 3)`` [N]; ``tau`` the commanded torque [N·m]; ``joints`` the
    joint positions [rad]; ``step_us`` the controller's time [µs]; ``rung`` the
    step's rung (:class:`wbc.status.Rung` value).

    Args:
        controller: The QP controller whose contacts, forces and state are
            read (the log's own: a timing wrapper or a walker may drive it).
        inactive: The force logged for a contact switched off [N]: balance
            logs 0 (it exerts none), the walks NaN (no force in the QP).
    """

    names = ("t", "base", "tilt", "com", "qp_forces", "mj_forces", "tau", "joints", "step_us", "rung")

    def __init__(self, controller: QPController, inactive: float = float("nan")) -> None:
        self.controller, self.inactive = controller, float(inactive)

    def after(self, log: Log, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
              compute_us: float) -> None:
        """Record the step."""
        c = self.controller
        state = c.last_state
        R = runner.robot.base_rotation(q)
        log.append("t", t)
        log.append("base", q[:3].copy())
        log.append("tilt", float(np.degrees(np.arccos(np.clip(R[2, 2], -1.0, 1.0)))))
        log.append("com", state.com.copy() if state is not None else np.full(3, np.nan))
        planned = c.forces
        contacts = c.contacts
        forces = np.full((len(contacts), 3), np.nan)
        for i, contact in enumerate(contacts):
            if contact.name in planned:
                forces[i] = planned[contact.name][:3]
            elif not contact.active:
                forces[i] = self.inactive
        log.append("qp_forces", forces)
        log.append("mj_forces", runner.sim.foot_forces())
        log.append("tau", tau.copy())
        log.append("joints", q[7:].copy())
        log.append("step_us", compute_us)
        result = runner.result
        log.append("rung", str(result.rung.value) if result is not None else "")


class RunLog(Log):
    """Every step of one run of the arm, one row per control step: a :class:`Log` of array columns.

    Args:
        *columns: The sets that fill the log as it runs (:class:`wbc.apps.scenario.ArmColumns`); none for
            a log of the filled ``**arrays`` (:data:`LOGGED`, ``R`` if any: a robot run's).
        capacity, chunk, folder: The run's length and streaming (:class:`Log`).
        stream: The store a streamed run's ``arrays`` are the columns of.

    Attributes:
        controller: Controller name.
        t: Time, shape ``(T,)`` [s].
        q: Joint positions, ``(T, n_v)`` [rad].
        qd: Joint velocities, ``(T, n_v)`` [rad/s].
        tau: Commanded torques, ``(T, n_v)`` [N·m].
        tau_applied: Torques the motors applied after clipping, ``(T, n_v)`` [N·m].
        x: End-effector position (MuJoCo site), ``(T, 3)`` [m].
        R: End-effector orientation (the site's rotation matrix, world frame), ``(T, 3, 3)``;
            ``None`` in a log that has none.
        xd: End-effector velocity, ``(T, 3)`` [m/s].
        x_des: Reference position, ``(T, 3)`` [m].
        xd_des: Reference velocity, ``(T, 3)`` [m/s].
        task_force: Commanded Cartesian force, ``(T, 3)``, world frame [N].
        push_force: External force applied, ``(T, 3)``, world frame [N].
        sensor_wrench: Flange force/torque sensor, ``(T, 6)``, site frame [N, N·m].
        compute_us: Controller compute time per step, ``(T,)`` [µs].
        tau_limit: Torque limits, ``(n_v,)`` [N·m].
        q_lower, q_upper: Joint ranges, ``(n_v,)`` [rad].
        push: The perturbation of the run.
        qp_failures: Steps on which the QP failed and the fallback acted.
        meta: Free-form description of the run (gains, solver, ...).
        fallbacks: Steps on which each fallback rung acted (``relaxed``, ``jt``, ``brake``).
        first_fallback: Status of the first fallback step (:meth:`wbc.status.ControlStatus.as_dict`), or ``None``.
        stream: For a run longer than its chunk (:data:`wbc.apps.stream.CHUNK_STEPS`
            steps), the :class:`wbc.apps.stream.ColumnStore` its steps were
            streamed to: the arrays are then read-only memory maps of its
            files, and :meth:`metrics` and :meth:`save` read them a chunk at
            a time, so the log of any duration is summarised and written in
            bounded memory. ``None`` for a log held in memory.

    Raises:
        TaskDefinitionError: ``arrays`` that are not the logged ones, or of different lengths.
    """

    def __init__(self, controller: str, push: Any, tau_limit: np.ndarray, q_lower: np.ndarray, q_upper: np.ndarray,
                 *columns: Columns, qp_failures: int = 0, meta: dict[str, Any] | None = None,
                 fallbacks: dict[str, int] | None = None, first_fallback: dict[str, Any] | None = None,
                 capacity: int | None = None, chunk: int | None = None, folder: str | Path | None = None,
                 stream: ColumnStore | None = None, **arrays: np.ndarray | None) -> None:
        super().__init__(*columns, capacity=capacity, chunk=chunk, folder=folder)
        given = {name: array for name, array in arrays.items() if array is not None}
        if given or not columns:
            wrong = sorted(set(given) - {*LOGGED, "R"}) or sorted(set(LOGGED) - set(given))
            if wrong:
                msg = f"a RunLog holds the arrays {', '.join(LOGGED)} (and R); got {', '.join(sorted(given))}"
                raise TaskDefinitionError(msg)
            self.adopt(given, stream)
        self.controller, self.push = controller, push
        self.tau_limit, self.q_lower, self.q_upper = tau_limit, q_lower, q_upper
        self.qp_failures, self.meta = qp_failures, {} if meta is None else meta
        self.fallbacks, self.first_fallback = {} if fallbacks is None else fallbacks, first_fallback

    @property
    def R(self) -> np.ndarray | None:  # noqa: N802 - the rotation's usual name
        """The end-effector's rotation matrices ``(T, 3, 3)``, or ``None`` in a log that has none."""
        return self.column("R") if "R" in self else None

    @property
    def error(self) -> np.ndarray:
        """Tracking error norm :math:`|x - x_d|`, shape ``(T,)`` [m]."""
        return np.linalg.norm(self.x - self.x_des, axis=1)

    def window(self, start: float, end: float) -> np.ndarray:
        """Boolean mask of the steps with ``start <= t < end``."""
        return (self.t >= start) & (self.t < end)

    def metrics(self) -> dict[str, Any]:
        """Return the run's figures of merit (the keys of ``wbc push --json``).

        ``peak_disp_m`` and ``peak_force_n`` are taken over the push window,
        ``mean_err_m`` from t = 1 s to the push start (the first second is the
        start-up transient), torques are the commanded ones. A streamed log
        (:attr:`stream`) is read a chunk at a time, to the same figures.
        """
        if len(self.t) == 0:
            msg = "the run has no steps: duration shorter than one control period"
            raise TaskDefinitionError(msg)
        if self.stream is not None:
            return self._figures(self._streamed_measures())
        err = self.error
        push = self.window(self.push.start, self.push.end)
        before = self.window(min(1.0, self.push.start), self.push.start)
        force = np.linalg.norm(self.task_force, axis=1)
        over = np.maximum(self.q - self.q_upper, self.q_lower - self.q)

        def peak(values: np.ndarray, mask: np.ndarray) -> float:
            picked = values[mask]
            return float(np.nanmax(picked)) if picked.size and not np.all(np.isnan(picked)) else float("nan")

        return self._figures({
            "peak_disp_m": peak(err, push),
            "peak_force_n": peak(force, push),
            "mean_err_m": float(np.mean(err[before])) if before.any() else float("nan"),
            "max_abs_tau_nm": np.max(np.abs(self.tau), axis=0).tolist(),
            "joint_limit_violation_rad": float(max(0.0, np.max(over))),
            "step_us_p50": float(np.percentile(self.compute_us, 50)),
            "step_us_p99": float(np.percentile(self.compute_us, 99)),
            "max_tau_rate_nm_s": (
                float(np.max(np.abs(np.diff(self.tau, axis=0)) / np.diff(self.t)[:, None]))
                if len(self.t) > 1 else 0.0
            ),
            "peak_sensor_force_n": peak(np.linalg.norm(self.sensor_wrench[:, :3], axis=1), push),
            "tau_over_limit_steps": int(np.sum(np.any(np.abs(self.tau) > self.tau_limit + 1e-9, axis=1))),
            "final_err_m": float(err[-1]),
        })

    def _figures(self, measured: dict[str, Any]) -> dict[str, Any]:
        """The figures of merit in their order: ``measured`` (from the steps) and the run's description."""
        kp = self.meta.get("kp")
        kp_min = float(np.min(kp)) if kp is not None else None
        push_norm = float(np.linalg.norm(self.push.force))
        m = measured
        return {
            "controller": self.controller,
            "kp": kp,
            "posture_stiffness": self.meta.get("posture_stiffness"),
            "solver": self.meta.get("solver"),
            "peak_disp_m": m["peak_disp_m"],
            "peak_force_n": m["peak_force_n"],
            "mean_err_m": m["mean_err_m"],
            "max_abs_tau_nm": m["max_abs_tau_nm"],
            "tau_limit_nm": self.tau_limit.tolist(),
            "joint_limit_violation_rad": m["joint_limit_violation_rad"],
            "step_us_p50": m["step_us_p50"],
            "step_us_p99": m["step_us_p99"],
            "qp_failures": int(self.qp_failures),
            "fallbacks": dict(self.fallbacks),
            "first_fallback": self.first_fallback,
            "max_tau_rate_nm_s": m["max_tau_rate_nm_s"],
            "push_force_n": self.push.force.tolist(),
            "push_start_s": self.push.start,
            "push_duration_s": self.push.duration,
            "static_disp_pred_m": push_norm / kp_min if kp_min else None,
            "peak_sensor_force_n": m["peak_sensor_force_n"],
            "tau_over_limit_steps": m["tau_over_limit_steps"],
            "final_err_m": m["final_err_m"],
            "steps": len(self.t),
            "dt_s": float(self.meta.get("dt", float("nan"))),
        }

    def _streamed_measures(self) -> dict[str, Any]:
        """The measured figures of :meth:`metrics` from a streamed log, one chunk of steps at a time."""
        assert self.stream is not None
        store = self.stream
        names = ("t", "q", "tau", "x", "x_des", "task_force", "sensor_wrench")
        peaks = {"peak_disp_m": -np.inf, "peak_force_n": -np.inf, "peak_sensor_force_n": -np.inf}
        err_sum, err_count, over_limit = 0.0, 0, 0
        tau_max = np.zeros(self.tau_limit.shape)
        violation = rate = -np.inf
        last_t = last_tau = None
        final_err = float("nan")
        for c in store.chunks(names):
            t = c["t"]
            err = np.linalg.norm(c["x"] - c["x_des"], axis=1)
            push = (t >= self.push.start) & (t < self.push.end)
            before = (t >= min(1.0, self.push.start)) & (t < self.push.start)
            for key, values in (("peak_disp_m", err), ("peak_force_n", np.linalg.norm(c["task_force"], axis=1)),
                                ("peak_sensor_force_n", np.linalg.norm(c["sensor_wrench"][:, :3], axis=1))):
                picked = values[push]
                if picked.size and not np.all(np.isnan(picked)):
                    peaks[key] = max(peaks[key], float(np.nanmax(picked)))
            err_sum += float(np.sum(err[before]))
            err_count += int(np.count_nonzero(before))
            tau = c["tau"]
            tau_max = np.maximum(tau_max, np.max(np.abs(tau), axis=0))  # NaN propagates, as np.max's
            over = np.maximum(c["q"] - self.q_upper, self.q_lower - c["q"])
            violation = np.max([violation, np.max(over)])
            if last_t is not None:
                t, tau = np.concatenate([[last_t], t]), np.vstack([last_tau, tau])
            if len(t) > 1:
                rate = np.max([rate, np.max(np.abs(np.diff(tau, axis=0)) / np.diff(t)[:, None])])
            over_limit += int(np.sum(np.any(np.abs(c["tau"]) > self.tau_limit + 1e-9, axis=1)))
            last_t, last_tau = t[-1], tau[-1]
            final_err = float(err[-1])
        n = len(store)

        def compute_us() -> Any:
            return (c["compute_us"] for c in store.chunks(("compute_us",)))

        return {
            **{key: value if math.isfinite(value) else float("nan") for key, value in peaks.items()},
            "mean_err_m": err_sum / err_count if err_count else float("nan"),
            "max_abs_tau_nm": tau_max.tolist(),
            "joint_limit_violation_rad": float(max(0.0, violation)),
            "step_us_p50": percentile(compute_us, n, 50),
            "step_us_p99": percentile(compute_us, n, 99),
            "max_tau_rate_nm_s": float(rate) if n > 1 else 0.0,
            "tau_over_limit_steps": over_limit,
            "final_err_m": final_err,
        }

    def save(self, path: str | Path) -> Path:
        """Write the log as ``.npz`` (arrays by name, metadata and metrics as JSON under ``meta``) or ``.csv``.

        A ``.csv`` file has one row per step and the columns of :meth:`columns`.
        A streamed log (:attr:`stream`) is written a chunk of steps at a time,
        to the same file.

        Raises:
            TaskDefinitionError: The path ends in neither ``.npz`` nor ``.csv``.
        """
        if Path(path).suffix not in (".npz", ".csv"):
            msg = f"log path must end in .npz or .csv, got {str(path)!r}"
            raise TaskDefinitionError(msg)
        path = Path(path)
        if path.suffix == ".csv":
            if self.stream is not None:
                blocks = (np.column_stack(list(columns_of(chunk).values())) for chunk in self.stream.chunks())
                return write_csv(path, list(columns_of(self._head())), blocks)
            columns = self.columns()
            make_folder(path.parent)
            np.savetxt(path, np.column_stack(list(columns.values())), delimiter=",", fmt="%.10g",
                       header=",".join(columns), comments="")
            return path
        names = [*LOGGED, *(("R",) if self.R is not None else ())]
        fixed = {k: getattr(self, k) for k in ("tau_limit", "q_lower", "q_upper")}
        meta = {"controller": self.controller, **self.meta, "metrics": self.metrics()}
        if self.stream is not None:
            store = self.stream
            chunks = {name: (lambda name=name: (c[name] for c in store.chunks((name,)))) for name in names}
            shapes = {name: (len(store), *store.shapes[name]) for name in names}
            return write_npz(path, chunks, shapes, fixed, meta)
        arrays = {k: getattr(self, k) for k in LOGGED}
        arrays.update(fixed)
        if self.R is not None:
            arrays["R"] = self.R
        return save_npz(path, arrays, meta)

    def _head(self) -> dict[str, np.ndarray]:
        """The first step of each logged array (its column names and shapes)."""
        return {k: np.asarray(getattr(self, k)[:1]) for k in LOGGED}

    def columns(self) -> dict[str, np.ndarray]:
        """Every step's values as named columns of shape ``(T,)``, the ``.csv`` log's, in order.

        ``t`` [s]; ``q0..`` [rad], ``qd0..`` [rad/s], ``tau0..`` (commanded) and
        ``tau_applied0..`` [N·m] per joint; the flange ``x, y, z`` [m] and
        ``vx, vy, vz`` [m/s], the target ``x_des, y_des, z_des`` [m] and
        ``vx_des..`` [m/s]; ``error`` = :math:`|x - x_d|` [m]; the commanded
        ``task_force_x..`` [N], the ``push_force_x..`` applied [N], the flange
        sensor's ``sensor_force_x..`` [N] and ``sensor_torque_x..`` [N·m]
        (site frame); ``compute_us`` [µs].
        """
        return columns_of({k: getattr(self, k) for k in LOGGED})


#: The per-step arrays of a :class:`RunLog`, in the order its ``.npz`` file holds them (``R`` last, if any).
LOGGED = ("t", "q", "qd", "tau", "tau_applied", "x", "xd", "x_des", "xd_des",
          "task_force", "push_force", "sensor_wrench", "compute_us")


def columns_of(a: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """The ``.csv`` columns (:meth:`RunLog.columns`) of the logged arrays ``a`` (:data:`LOGGED`), in order."""
    out: dict[str, np.ndarray] = {"t": a["t"]}
    for name in ("q", "qd", "tau", "tau_applied"):
        array = a[name]
        out.update({f"{name}{j}": array[:, j] for j in range(array.shape[1])})
    xyz = ("x", "y", "z")
    out.update({c: a["x"][:, i] for i, c in enumerate(xyz)})
    out.update({f"v{c}": a["xd"][:, i] for i, c in enumerate(xyz)})
    out.update({f"{c}_des": a["x_des"][:, i] for i, c in enumerate(xyz)})
    out.update({f"v{c}_des": a["xd_des"][:, i] for i, c in enumerate(xyz)})
    out["error"] = np.linalg.norm(a["x"] - a["x_des"], axis=1)
    for name, array in (("task_force", a["task_force"]), ("push_force", a["push_force"]),
                        ("sensor_force", a["sensor_wrench"][:, :3]), ("sensor_torque", a["sensor_wrench"][:, 3:])):
        out.update({f"{name}_{c}": array[:, i] for i, c in enumerate(xyz)})
    out["compute_us"] = a["compute_us"]
    return out

"""The live viewer's log (:class:`LiveLog`): every step of a live run, streamed to disk as it goes."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from wbc.apps.checks import make_folder
from wbc.apps.log import Log
from wbc.exceptions import TaskDefinitionError

#: Steps of a live log held in memory; the others are on disk (:class:`LiveLog`).
LIVE_CHUNK_STEPS = 4096


class LiveLog(Log):
    """Every control step of a live run: streamed to disk as it goes, and into a ``.csv`` file if one is named.

    Columns (:meth:`columns`): ``t`` [s]; ``controller`` (its command-line
    name); ``kp`` [N/m]; the joint positions ``q0..`` [rad]; the flange ``x, y,
    z`` and its target ``x_des, y_des, z_des`` [m]; ``error`` =
    :math:`|x - x_d|` [m]; the scenario's ``push_force_x..`` and the mouse's
    ``mouse_force_x..``, world frame [N]. The names the scenario's log shares
    mean the same there. A ``.csv`` file gets each frame's rows when they are
    run (``tail -f`` follows the run); a ``.npz`` file is written by
    :meth:`close`. The columns are a :class:`wbc.apps.log.Log`'s array
    columns of unknown length: in memory up to :data:`LIVE_CHUNK_STEPS`
    steps, then a chunk at a time in memory and the rest in a temporary folder
    (:class:`wbc.apps.stream.ColumnStore`), so a session of hours runs in
    bounded memory.

    Args:
        n_q: Number of joint positions.
        path: ``.csv`` or ``.npz`` file; ``None`` to keep the log only until the session ends.

    Attributes:
        store: Where a session past its chunk keeps its steps (one column per
            name; ``controller`` as an index), ``None`` before.

    Raises:
        TaskDefinitionError: A path ending in neither.
    """

    def __init__(self, n_q: int, path: str | Path | None = None) -> None:
        super().__init__(chunk=LIVE_CHUNK_STEPS)
        self.path = None if path is None else Path(path)
        if self.path is not None and self.path.suffix not in (".csv", ".npz"):
            msg = f"log path must end in .npz or .csv, got {str(path)!r}"
            raise TaskDefinitionError(msg)
        xyz = ("x", "y", "z")
        for name in ("t", "controller", "kp", *(f"q{j}" for j in range(n_q)), *xyz, *(f"{a}_des" for a in xyz),
                     "error", *(f"push_force_{a}" for a in xyz), *(f"mouse_force_{a}" for a in xyz)):
            self.declare(name, ())
        self._controllers: list[str] = []  # the "controller" column holds indices into it
        self._file = None
        if self.path is not None and self.path.suffix == ".csv":
            make_folder(self.path.parent)
            self._file = self.path.open("w", encoding="utf-8")
            self._file.write(",".join(self.names) + "\n")

    def append(self, controller: str, kp: float, t: np.ndarray, q: np.ndarray, x: np.ndarray, x_des: np.ndarray,
               push_force: np.ndarray, mouse_force: np.ndarray) -> None:
        """Add ``k`` steps run by one controller at one Kp.

        Args:
            controller: Its command-line name.
            kp: Its stiffness [N/m].
            t: Times, shape ``(k,)`` [s].
            q: Joint positions, ``(k, n_q)`` [rad].
            x: Flange positions, ``(k, 3)``, world frame [m].
            x_des: Target positions, ``(k, 3)`` [m].
            push_force: The scenario's push, ``(k, 3)``, world frame [N].
            mouse_force: The mouse's force, ``(k, 3)``, world frame [N].
        """
        if not len(t):
            return
        if controller not in self._controllers:
            self._controllers.append(controller)
        numbers = np.column_stack(
            [t, q, x, x_des, np.linalg.norm(np.asarray(x) - x_des, axis=1), push_force, mouse_force])
        rest = [name for name in self.names if name not in ("controller", "kp")]
        rows = {name: numbers[:, j] for j, name in enumerate(rest)}
        rows["controller"] = np.full(len(t), float(self._controllers.index(controller)))
        rows["kp"] = np.full(len(t), float(kp))
        self.rows.extend(rows)
        if self._file is not None:
            block = np.empty((len(t), len(self.names)), dtype=object)
            block[:, 1] = controller
            block[:, 2] = float(kp)
            block[:, [0, *range(3, len(self.names))]] = numbers
            np.savetxt(self._file, block, fmt=["%.10g", "%s"] + ["%.10g"] * (len(self.names) - 2), delimiter=",")
            self._file.flush()

    @property
    def store(self) -> Any:
        """Where a session past its chunk keeps its steps (:class:`wbc.apps.stream.ColumnStore`), or ``None``."""
        return self.rows.store

    def _chunks(self, name: str) -> Any:
        """The column ``name``'s chunks in order (``controller`` as names)."""
        names = np.array(self._controllers or [""])
        for chunk in self.rows.chunks((name,)):
            column = chunk[name]
            yield names[column.astype(int)] if name == "controller" else column

    def columns(self) -> dict[str, np.ndarray]:
        """The steps so far as named columns of shape ``(T,)``, in file order (read back into memory)."""
        out = {}
        for name in self.names:
            blocks = list(self._chunks(name))
            out[name] = (np.concatenate(blocks) if blocks else np.zeros(0, dtype=str if name == "controller"
                                                                        else float))
        return out

    def close(self, meta: dict[str, Any] | None = None) -> None:
        """Finish the file: close the ``.csv``, or write the ``.npz`` (the columns by name, ``meta`` as JSON)."""
        if self._file is not None:
            self._file.close()
            self._file = None
        elif self.path is not None and self.path.suffix == ".npz":
            from wbc.apps.stream import write_npz

            width = max((len(name) for name in self._controllers), default=1)
            write_npz(self.path, {name: (lambda name=name: self._chunks(name)) for name in self.names},
                      dict.fromkeys(self.names, (len(self),)), {}, meta or {},
                      dtypes={"controller": f"<U{width}"})

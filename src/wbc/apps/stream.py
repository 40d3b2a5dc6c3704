"""Columns of a long run kept one chunk at a time in memory, full chunks appended to files.

A run of hours logs millions of steps: :class:`ColumnStore` keeps a buffer
of :data:`CHUNK_STEPS` rows per column and appends each full buffer to a raw
file of its own (float64, row-major) in a temporary folder, so the memory a
run holds does not grow with its length. The columns are read back a chunk
at a time (:meth:`ColumnStore.chunks`, plain reads: nothing stays mapped), to
compute figures (:func:`order_statistic`) and to write the ``.npz`` or
``.csv`` file by streaming (:func:`write_npz`, :func:`write_csv`).

The folder is the system's temporary folder (``TMPDIR``) unless given; it
is removed when the store is closed or garbage collected, and at exit.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import tempfile
import weakref
import zipfile
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc.apps.checks import make_folder
from wbc._io import json_safe

if TYPE_CHECKING:
    from collections.abc import Callable, Iterable, Iterator, Mapping

#: Rows a store keeps in memory per column; a run of at most this many steps is never streamed.
CHUNK_STEPS = 1 << 16

#: Values :func:`order_statistic` sorts in memory at most; above, it narrows the range by a histogram first.
SELECT_IN_MEMORY = 1 << 18


class ColumnStore:
    """Named columns of fixed row shape, appended row by row, spilled to files a chunk at a time.

    Args:
        shapes: Row shape of each column (``()`` for a scalar per row).
        chunk: Rows kept in memory per column.
        folder: Where the spill folder is made; ``None`` for the system's temporary folder.
        dtypes: Type of a column other than float64 (a fixed-size type: ``bool``, ``int64``).

    Attributes:
        buffers: The in-memory chunk of each column, shape ``(chunk, *shape)``;
            row :attr:`filled` is the next one written.
        filled: Rows of the current chunk written.
        spilled: Rows already in the files.
        folder: The spill folder.
    """

    def __init__(self, shapes: Mapping[str, tuple[int, ...]], chunk: int = CHUNK_STEPS,
                 folder: str | Path | None = None, dtypes: Mapping[str, Any] | None = None) -> None:
        self.shapes = {name: tuple(shape) for name, shape in shapes.items()}
        self.dtypes = {name: np.dtype((dtypes or {}).get(name, "<f8")).newbyteorder("<") for name in self.shapes}
        self.chunk = int(chunk)
        self.buffers = {name: np.zeros((self.chunk, *shape), dtype=self.dtypes[name])
                        for name, shape in self.shapes.items()}
        self.filled = 0
        self.spilled = 0
        self.flushes = 0
        self.folder = Path(tempfile.mkdtemp(prefix="wbc-run-", dir=folder))
        self._files = {name: open(self.folder / f"{name}.f8", "ab") for name in self.shapes}  # noqa: SIM115
        self._finalizer = weakref.finalize(self, _remove, self.folder, list(self._files.values()))

    def __len__(self) -> int:
        """Rows written in all."""
        return self.spilled + self.filled

    def advance(self) -> None:
        """Count the row just written in the buffers; spill the chunk once it is full."""
        self.filled += 1
        if self.filled == self.chunk:
            self.flush()

    def extend(self, rows: Mapping[str, np.ndarray]) -> None:
        """Append ``k`` rows of every column at once (``rows[name]`` of shape ``(k, *shape)``)."""
        k = len(next(iter(rows.values())))
        done = 0
        while done < k:
            n = min(self.chunk - self.filled, k - done)
            for name, buffer in self.buffers.items():
                buffer[self.filled : self.filled + n] = rows[name][done : done + n]
            self.filled += n
            done += n
            if self.filled == self.chunk:
                self.flush()

    def flush(self) -> None:
        """Append the rows in the buffers to the files and start a new chunk."""
        if self.filled == 0:
            return
        for name, file in self._files.items():
            file.write(np.ascontiguousarray(self.buffers[name][: self.filled]).tobytes())
            file.flush()
        self.spilled += self.filled
        self.filled = 0
        self.flushes += 1

    def row_bytes(self, name: str) -> int:
        """Bytes of one row of column ``name``."""
        return self.dtypes[name].itemsize * int(np.prod(self.shapes[name], dtype=int))

    def read(self, name: str, start: int, stop: int) -> np.ndarray:
        """Rows ``start:stop`` of column ``name``, read from its file (flushed rows only)."""
        stop = min(stop, self.spilled)
        count = max(0, stop - start) * int(np.prod(self.shapes[name], dtype=int))
        data = np.fromfile(self.folder / f"{name}.f8", dtype=self.dtypes[name], count=count,
                           offset=start * self.row_bytes(name))
        return data.reshape(-1, *self.shapes[name])

    def chunks(self, names: tuple[str, ...] | list[str] | None = None, rows: int | None = None
               ) -> Iterator[dict[str, np.ndarray]]:
        """The flushed rows of ``names`` (default all), ``rows`` at a time (default a chunk), in order."""
        names = list(self.shapes) if names is None else list(names)
        rows = self.chunk if rows is None else int(rows)
        for start in range(0, self.spilled, rows):
            yield {name: self.read(name, start, start + rows) for name in names}

    def column(self, name: str) -> np.ndarray:
        """Column ``name`` as a read-only memory map of its file (flushed rows; touched pages load)."""
        shape = (self.spilled, *self.shapes[name])
        if self.spilled == 0:
            return np.zeros(shape, dtype=self.dtypes[name])
        return np.memmap(self.folder / f"{name}.f8", dtype=self.dtypes[name], mode="r", shape=shape)

    def close(self) -> None:
        """Remove the spill folder (the store's columns are gone after this)."""
        self._finalizer()


class Rows:
    """A log's array columns: one row a step, filled in place, in memory or streamed to a :class:`ColumnStore`.

    A run of known length (``capacity``) of at most ``chunk`` steps is held in
    arrays sized for it up front; a longer one is streamed from its first step
    (a :class:`ColumnStore` of ``chunk`` rows per column, full chunks appended
    to files in ``folder``). A run of unknown length (``capacity=None``) is held
    in arrays grown by doubling, and moved to a store once it passes ``chunk``
    steps; ``chunk=None`` never streams. The row being written is
    :attr:`row` of each of :attr:`arrays`; :meth:`advance` ends it.

    Args:
        capacity: Steps the run takes at most, or ``None`` if unknown.
        chunk: Steps held in memory before the run streams; ``None`` for never.
        folder: Where a streamed run's files go (default the system's temporary folder).

    Attributes:
        shapes: Row shape of each column.
        dtypes: Type of each column.
        arrays: The array of each column the current row is written in.
        row: The index in :attr:`arrays` of the row being written.
        store: The store a streamed run's rows go to, or ``None``.
    """

    #: Rows a log of unknown length starts with.
    START = 64

    def __init__(self, capacity: int | None = None, chunk: int | None = CHUNK_STEPS,
                 folder: str | Path | None = None) -> None:
        self.capacity = None if capacity is None else int(capacity)
        self.chunk = None if chunk is None else int(chunk)
        self.folder = folder
        self.shapes: dict[str, tuple[int, ...]] = {}
        self.dtypes: dict[str, np.dtype] = {}
        self.arrays: dict[str, np.ndarray] = {}
        self.row = 0
        self.store: ColumnStore | None = None
        self._size = 0  # rows of each of self.arrays in memory (read every step: no len(next(iter(...))) then)

    def declare(self, name: str, shape: tuple[int, ...], dtype: Any = float) -> None:
        """Add column ``name`` of row shape ``shape`` (before any row is written)."""
        if self.row or self.store is not None:
            msg = f"log column {name!r} is declared after the log's first step"
            raise ValueError(msg)
        self.shapes[name], self.dtypes[name] = tuple(int(n) for n in shape), np.dtype(dtype)
        streams = self.capacity is not None and self.chunk is not None and self.capacity > self.chunk
        if streams:
            self.store = None  # made with every column, on the first step (:meth:`open`)
        else:
            rows = self.START if self.capacity is None else self.capacity
            if self.chunk is not None and self.capacity is None:
                rows = min(rows, self.chunk)
            self.arrays[name] = np.zeros((rows, *self.shapes[name]), dtype=self.dtypes[name])
            self._size = rows

    def adopt(self, arrays: Mapping[str, np.ndarray], store: ColumnStore | None = None) -> None:
        """Hold the filled columns ``arrays`` (all of one length; a streamed run's: those of ``store``)."""
        self.store = store
        if store is not None:
            self.shapes, self.dtypes = dict(store.shapes), dict(store.dtypes)
            return
        lengths = {len(a) for a in arrays.values()}
        if len(lengths) > 1:
            msg = f"log columns of different lengths: {sorted(lengths)}"
            raise ValueError(msg)
        for name, array in arrays.items():
            self.shapes[name], self.dtypes[name], self.arrays[name] = array.shape[1:], array.dtype, array
        self.row = self._size = lengths.pop() if lengths else 0

    def open(self) -> None:
        """Make the store of a run that streams from its first step (before its first row)."""
        if self.store is None and not self.arrays and self.shapes:
            self.store = ColumnStore(self.shapes, self.chunk or CHUNK_STEPS, self.folder, self.dtypes)
            self.arrays = self.store.buffers

    def advance(self) -> None:
        """End the row written: the next one is written at :attr:`row`, in new arrays if these are full."""
        store = self.store
        if store is not None:
            store.advance()
            self.row = store.filled
            return
        self.row += 1
        if self.row < self._size:
            return
        if self.chunk is not None and self.row >= self.chunk:  # past a chunk: stream from here on
            store = ColumnStore(self.shapes, self.chunk, self.folder, self.dtypes)
            store.extend(self.arrays)
            self.store, self.arrays, self.row = store, store.buffers, store.filled
            return
        grown = 2 * self.row if self.chunk is None else min(2 * self.row, self.chunk)
        self.arrays = {name: np.concatenate([a, np.zeros((grown - len(a), *a.shape[1:]), dtype=a.dtype)])
                       for name, a in self.arrays.items()}
        self._size = grown

    def extend(self, rows: Mapping[str, np.ndarray]) -> None:
        """Write ``k`` rows of every column at once (``rows[name]`` of shape ``(k, *shape)``), as ``k`` :meth:`advance`."""
        k = len(next(iter(rows.values())))
        done = 0
        self.open()
        while done < k:
            if self.store is not None:
                self.store.extend({name: row[done:] for name, row in rows.items()})
                self.row = self.store.filled
                return
            n = min(len(next(iter(self.arrays.values()))) - self.row, k - done)
            for name, array in self.arrays.items():
                array[self.row : self.row + n] = rows[name][done : done + n]
            self.row += n - 1
            done += n
            self.advance()

    def chunks(self, names: tuple[str, ...] | list[str]) -> Iterator[dict[str, np.ndarray]]:
        """The rows written of ``names``, a chunk at a time (a streamed run's read back from its files)."""
        if self.store is not None:
            self.store.flush()
            self.row = 0
            yield from self.store.chunks(names)
        elif self.row:
            yield {name: self.arrays[name][: self.row] for name in names}

    def __len__(self) -> int:
        """Rows written."""
        return len(self.store) if self.store is not None else self.row

    def column(self, name: str) -> np.ndarray:
        """Column ``name``'s rows written: a view of its array, or a streamed run's memory map (after a flush)."""
        if self.store is not None:
            self.store.flush()
            self.row = 0
            return self.store.column(name)
        array = self.arrays[name]
        return array if len(array) == self.row else array[: self.row]


def _remove(folder: Path, files: list[Any]) -> None:
    for file in files:
        file.close()
    shutil.rmtree(folder, ignore_errors=True)


def order_statistic(chunks: Callable[[], Iterator[np.ndarray]], k: int) -> float:
    """The ``k``-th smallest (0-based) of the values a pass of ``chunks()`` yields, exactly, in bounded memory.

    Each pass narrows a value range holding the wanted one by a 1024-bin
    histogram, until the range holds at most :data:`SELECT_IN_MEMORY` values,
    which are then sorted. The values must be finite.
    """
    lo, hi, hi_closed, below = -np.inf, np.inf, True, 0
    for _ in range(64):
        count, vmin, vmax = 0, np.inf, -np.inf
        for values in chunks():
            picked = values[(values >= lo) & ((values <= hi) if hi_closed else (values < hi))]
            if picked.size:
                count += picked.size
                vmin, vmax = min(vmin, float(picked.min())), max(vmax, float(picked.max()))
        if count == 0:
            msg = f"no value of rank {k} among the values"
            raise ValueError(msg)
        if count <= SELECT_IN_MEMORY or vmin == vmax:
            break
        edges = np.linspace(vmin, vmax, 1025)
        hist = np.zeros(1024, dtype=np.int64)
        for values in chunks():
            picked = values[(values >= vmin) & (values <= vmax)]
            hist += np.bincount(np.clip(np.searchsorted(edges, picked, side="right") - 1, 0, 1023), minlength=1024)
        cumulative = np.cumsum(hist)
        b = int(np.searchsorted(cumulative, k - below, side="right"))
        if hist[b] == count:  # the edges cannot split the range further (adjacent floats)
            break
        below += int(cumulative[b - 1]) if b > 0 else 0
        lo, hi, hi_closed = float(edges[b]), float(edges[b + 1]), b == 1023
    gathered = np.sort(np.concatenate(
        [v[(v >= lo) & ((v <= hi) if hi_closed else (v < hi))] for v in chunks()]))
    return float(gathered[k - below])


def percentile(chunks: Callable[[], Iterator[np.ndarray]], n: int, q: float) -> float:
    """``numpy.percentile(values, q)`` (its linear method) of the ``n`` values ``chunks()`` yields."""
    virtual = (n - 1) * (q / 100.0)
    lo = int(np.floor(virtual))
    hi = min(lo + 1, n - 1)
    a = order_statistic(chunks, lo)
    b = a if hi == lo else order_statistic(chunks, hi)
    t = virtual - lo
    diff = b - a
    return float(b - diff * (1.0 - t)) if t >= 0.5 else float(a + diff * t)


def write_npz(path: Path, columns: Mapping[str, Callable[[], Iterator[np.ndarray]]],
              shapes: Mapping[str, tuple[int, ...]], arrays: Mapping[str, np.ndarray],
              meta: Mapping[str, Any], dtypes: Mapping[str, Any] | None = None) -> Path:
    """Write a compressed ``.npz`` as ``numpy.savez_compressed`` does, the big columns streamed in chunks.

    Args:
        path: The file.
        columns: For each streamed array, a function giving its row chunks in order.
        shapes: Full shape of each streamed array.
        arrays: Small arrays written whole.
        meta: Stored as a JSON string under ``meta``.
        dtypes: Type of a streamed array written as other than float64 (a string column).
    """
    with _replacing(path) as part, zipfile.ZipFile(part, mode="w", compression=zipfile.ZIP_DEFLATED,
                                                   allowZip64=True) as archive:
        for name, chunks in columns.items():
            dtype = np.dtype((dtypes or {}).get(name, "<f8"))
            with archive.open(f"{name}.npy", "w", force_zip64=True) as entry:
                header = {"descr": np.lib.format.dtype_to_descr(dtype), "fortran_order": False,
                          "shape": tuple(shapes[name])}
                np.lib.format.write_array_header_1_0(entry, header)
                for block in chunks():
                    entry.write(np.ascontiguousarray(block, dtype=dtype).tobytes())
        small = {**arrays, "meta": np.array(json.dumps(json_safe(dict(meta)), default=str))}
        for name, array in small.items():
            with archive.open(f"{name}.npy", "w", force_zip64=True) as entry:
                np.lib.format.write_array(entry, np.asanyarray(array), allow_pickle=False)
    return path


def write_csv(path: Path, header: list[str], blocks: Iterator[np.ndarray]) -> Path:
    """Write rows of ``blocks`` (each ``(rows, len(header))``) as ``numpy.savetxt`` does, one block at a time."""
    with _replacing(path) as part, open(part, "w") as file:
        first = True
        for block in blocks:
            np.savetxt(file, block, delimiter=",", fmt="%.10g", header=",".join(header) if first else "",
                       comments="")
            first = False
        if first:  # no rows: the header alone, as savetxt writes it for an empty table
            file.write(",".join(header) + "\n")
    return path


def csv_rows(blocks: list[np.ndarray], steps: int) -> Iterable[list[str]]:
    """The ``.csv`` rows of the flattened columns ``blocks`` (numbers as ``%.10g``, text as it is)."""
    for k in range(steps):
        row: list[str] = []
        for block in blocks:
            values = block[k] if k < len(block) else ()
            row += [f"{x:.10g}" if isinstance(x, (float, int, np.floating, np.integer)) and not isinstance(x, bool)
                    else str(x) for x in values]
        yield row


@contextlib.contextmanager
def _replacing(path: Path) -> Iterator[Path]:
    """A sibling file to write, put in ``path``'s place only once whole (an interrupted write leaves nothing)."""
    make_folder(path.parent)
    part = path.with_name(f".{path.name}.part")
    try:
        yield part
    except BaseException:
        part.unlink(missing_ok=True)
        raise
    os.replace(part, path)

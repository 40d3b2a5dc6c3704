"""Output helpers shared by the runners and the command line: JSON, logs, quiet solvers."""

from __future__ import annotations

import contextlib
import ctypes
import json
import math
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc.exceptions import TaskDefinitionError

if TYPE_CHECKING:
    from collections.abc import Iterator, Mapping


def json_safe(value: Any) -> Any:
    """Replace NaN and inf (not valid JSON) by ``None`` and numpy scalars by Python's, recursively."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [json_safe(v) for v in value]
    if isinstance(value, np.generic):
        return json_safe(value.item())
    return value


def save_npz(path: str | Path, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> Path:
    """Write ``arrays`` by name and ``meta`` as a JSON string (key ``meta``) to a ``.npz`` file.

    Raises:
        TaskDefinitionError: The path does not end in ``.npz``.
    """
    path = Path(path)
    if path.suffix != ".npz":
        msg = f"log path must end in .npz, got {str(path)!r}"
        raise TaskDefinitionError(msg)
    path.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(path, **arrays, meta=np.array(json.dumps(json_safe(dict(meta)), default=str)))
    return path


@contextlib.contextmanager
def silence_native_stdout() -> Iterator[None]:
    """Send stdout to the null device, descriptor 1 and ``sys.stdout``: OSQP prints even when not verbose.

    Python's own ``sys.stdout`` is flushed first and works as before once the
    block ends, so ``--json`` output stays one clean object. The C library's
    stdout buffer is flushed before the descriptor is restored, or what OSQP
    printed would leave it later, on the real stdout.
    """
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):
        yield  # no real descriptor 1 (an embedded interpreter): nothing to silence
        return
    try:
        with open(os.devnull, "w") as devnull:
            os.dup2(devnull.fileno(), 1)
            # OSQP's Python build prints through PySys_WriteStdout, i.e. ``sys.stdout``,
            # which need not write to descriptor 1 (pytest's capture does not).
            with contextlib.redirect_stdout(devnull):
                yield
    finally:
        with contextlib.suppress(OSError, ValueError):
            sys.stdout.flush()
        _flush_c_stdout()
        os.dup2(saved, 1)
        os.close(saved)


def _flush_c_stdout() -> None:
    """``fflush(NULL)``: empty the C library's output buffers (a no-op where there is no libc)."""
    with contextlib.suppress(OSError, AttributeError, TypeError):
        _LIBC.fflush(None)


try:
    _LIBC: Any = ctypes.CDLL(None)
except OSError:  # pragma: no cover - platforms without a process-wide C library handle
    _LIBC = None

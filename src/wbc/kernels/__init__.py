"""Compiled kernels of the control step (numba), split by what they compute.

``linalg``: small dense products, the symmetric eigen-decomposition, Cholesky and its
solves; ``projection``: the null-space projector of a matrix; ``dynamics``: the mass
matrix and its inverse; ``task_terms``: the arm tasks' terms (OSC, impedance, joint
torques); ``limits``: the limits' bounds and torque rows; ``qp``: a level QP's bounds,
violation and DAQP arrays; ``rotation``: the SO(3) and SE(3) logarithms and a quaternion's matrix; ``assembly``: a
whole stack's rows, its levels' objectives and the equality-first closed form, in one
call; ``hierarchy``: the hierarchy's closed form and its rank tests; ``frames``: the frames'
poses, Jacobians and drifts of both steps; ``contact``: the
floating base's contact QP step (its rows in ``contact_rows``, its codes in ``contact_layout``, its two
packed arrays in ``contact_workspace``, its QR in ``qr``);
``levels``: a lower level of the level-by-level solve on the null space of the levels above, and its KKT check. Each is checked against a numpy
or Pinocchio reference (``tests/test_kernels.py``, ``tests/test_fast_path.py``).
"""

from __future__ import annotations

from typing import Any

import numpy as np


def cached_on_disk(kernel: Any) -> bool:
    """Whether numba's on-disk cache holds a compiled version of ``kernel`` (an ``@njit(cache=True)`` function).

    numba keeps its cache in ``__pycache__`` beside the kernel's source, or
    under ``NUMBA_CACHE_DIR`` alone when that is set (numba's documented cache
    locations), as ``<module>.<function>-<line>.*.nbi`` index files.
    """
    import os
    import sys
    from pathlib import Path

    function = kernel.py_func
    module = sys.modules[function.__module__]
    custom = os.environ.get("NUMBA_CACHE_DIR")
    place = Path(custom) if custom else Path(module.__file__).resolve().parent / "__pycache__"
    stem = function.__module__.rsplit(".", 1)[-1]
    return place.is_dir() and any(place.rglob(f"{stem}.{function.__name__}-*.nbi"))


def kernel_state(q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``(q, v)`` as the compiled steps pass them to their kernels: the caller's arrays, or copies.

    numba compiles a kernel once per array type, and a read-only or strided
    array (a robot's home, a column of a log) is another type, which would cost
    a second compile of every kernel: those are copied; writable contiguous
    ones are passed as they are (the kernels do not write them).
    """
    if q.flags.carray and v.flags.carray:  # C-contiguous, aligned and writeable: the type the kernels have
        return q, v
    return q.copy(), v.copy()

r"""A lower level of the level-by-level solve, on the null space of the levels above (:mod:`wbc.solvers.hierarchy`).

:func:`null_space_level` writes the level on :math:`z`, :math:`x = x^*_{k-1} + N z`
with :math:`E_{<k} N = 0`; :func:`optimal_at_start` proves, by its KKT
conditions, when :math:`z = 0` is already its optimum. Each has its numpy
reference here.
"""

from __future__ import annotations

import math

import numpy as np

from wbc.kernels import cached_on_disk, interpreted
from wbc.kernels.levels import null_space_level as null_space_level_kernel
from wbc.kernels.levels import start_is_optimal
from wbc.solvers.level import BIG, LevelQP

#: A null-space level's row counts as active at z = 0 when its bound is within this of 0 [the row's units].
ACTIVE_TOLERANCE = 1e-9
#: Largest residual of the KKT conditions at z = 0, relative to the gradient (:func:`optimal_at_start`).
KKT_TOLERANCE = 1e-9


def optimal_at_start(qp: LevelQP) -> bool:
    r"""Whether :math:`z = 0` is the optimum of a null-space level (:func:`null_space_level`), by its KKT conditions.

    With :math:`g` the gradient at 0 and the rows :math:`R` whose upper (lower)
    bound is active there, :math:`z = 0` is optimal exactly when
    :math:`g + R_U^T\mu - R_L^T\nu = 0` has a solution with
    :math:`\mu, \nu \ge 0`: a non-negative least squares decides it
    (sufficient for a convex QP, and necessary). So a level the ones above leave no feasible descent costs one
    small NNLS instead of a solve, and proximal and ADMM solvers no longer
    meet those degenerate optima: on proxsuite it proves 158 of the 210
    level-1 problems of an ``osc`` push run (``benchmarks/lower_levels.py``).

    One compiled call, :func:`wbc.kernels.levels.start_is_optimal` (its
    Lawson-Hanson NNLS; reference :func:`reference_optimal_at_start`).
    """
    return bool(start_is_optimal(qp.H, qp.c, qp.C, qp.lower, qp.upper, ACTIVE_TOLERANCE, KKT_TOLERANCE))


def reference_optimal_at_start(qp: LevelQP) -> bool:
    """:func:`optimal_at_start` with numpy and ``scipy.optimize.nnls`` (the test oracle of the compiled check)."""
    from scipy.optimize import nnls  # here: importing scipy.optimize costs a process about 0.3 s
    g = qp.c
    scale = float(np.linalg.norm(g))
    if not (math.isfinite(scale) and np.all(np.isfinite(qp.H))):
        return False  # a task's NaN: the solver's check reports it
    if scale == 0.0:
        return True
    up, low = qp.upper <= ACTIVE_TOLERANCE, qp.lower >= -ACTIVE_TOLERANCE
    if not (up.any() or low.any()):
        return False
    G = np.hstack([qp.C[up].T, -qp.C[low].T])
    _, residual = nnls(G, -g)
    return bool(residual <= KKT_TOLERANCE * scale)


def reference_null_space_basis(E: np.ndarray) -> np.ndarray:
    """An orthonormal basis of the null space of ``E`` as columns, ``(n, n - rank E)`` (rank cut-off as :func:`wbc.solvers.hierarchy.stack_equalities`)."""
    n = E.shape[1]
    if E.shape[0] == 0:
        return np.eye(n)
    _, s, Vt = np.linalg.svd(E, full_matrices=True)
    rank = int(np.sum(s > 1e-9 * max(float(s[0]), 1.0)))
    return np.ascontiguousarray(Vt[rank:].T)


def null_space_level(H: np.ndarray, c: np.ndarray, E: np.ndarray, x: np.ndarray, C: np.ndarray, lower: np.ndarray,
                     upper: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> tuple[LevelQP, np.ndarray]:
    """:func:`reference_null_space_level` on the null space of ``E``, and that basis ``N``, in one compiled call.

    :func:`wbc.kernels.levels.null_space_level` takes :math:`N` from the QR of
    :math:`E^T`; rows it finds dependent go to numpy's SVD
    (:func:`reference_null_space_basis`).
    """
    if not _LEVEL_KERNELS_READY:
        prepare_level_kernels()
    n, m = E.shape[1], E.shape[0]
    r, mc = n - m, C.shape[0]
    N, Hz, cz = np.empty((n, r)), np.empty((r, r)), np.empty(r)
    rows, low, high = np.empty((mc + n, r)), np.empty(mc + n), np.empty(mc + n)
    arrays = [_kernel_array(a) for a in (E, H, c, x, C, lower, upper, lb, ub)]
    if not null_space_level_kernel(*arrays, N, Hz, cz, rows, low, high):
        N = reference_null_space_basis(E)
        return reference_null_space_level(H, c, N, x, C, lower, upper, lb, ub), N
    return LevelQP(Hz, cz, np.zeros((0, r)), np.zeros(0), rows, low, high, np.full(r, -BIG), np.full(r, BIG)), N


#: Time numba takes to compile :mod:`wbc.kernels.levels` with a cold cache [s] (13 s measured on the 2-core machine).
LEVEL_KERNELS_COMPILE_S = 15

_LEVEL_KERNELS_READY = False


def prepare_level_kernels() -> None:
    """Compile (or load from numba's cache) the null-space level's kernels, once per process.

    The first level-by-level step of a process calls it: 13 s with a cold cache (the first process after
    an install says so on stderr), about 0.5 s from the cache. Not at set-up, so a process that never
    goes level by level, and every process's first step, are spared it (a second ``wbc push`` process
    reaches its first step in under 3 s); the FR3 bridge's warm-up
    (:func:`wbc.apps.hardware.franka.warm_up`) takes the level-by-level path before its 1 kHz loop.
    """
    global _LEVEL_KERNELS_READY
    if _LEVEL_KERNELS_READY:
        return
    _LEVEL_KERNELS_READY = True
    import sys

    if not interpreted.active() and not cached_on_disk(start_is_optimal):  # as Python: nothing compiles
        print(f"wbc: compiling the level-by-level solve's kernels, once: about {LEVEL_KERNELS_COMPILE_S} s",
              file=sys.stderr, flush=True)
    qp, _ = null_space_level(np.eye(2), np.zeros(2), np.ones((1, 2)), np.zeros(2), np.ones((1, 2)), -np.ones(1),
                             np.ones(1), -np.ones(2), np.ones(2))
    optimal_at_start(qp)


def _kernel_array(a: np.ndarray) -> np.ndarray:
    """``a`` as the kernels take it, copied only if it must be: float, C-contiguous and writable.

    (numba compiles a kernel once per array type, and a read-only or strided array is another type.)
    """
    if type(a) is np.ndarray and a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a
    return np.array(a, dtype=np.float64)


def reference_null_space_level(H: np.ndarray, c: np.ndarray, N: np.ndarray, x: np.ndarray, C: np.ndarray,
                               lower: np.ndarray, upper: np.ndarray, lb: np.ndarray, ub: np.ndarray) -> LevelQP:
    r"""A lower level's QP on :math:`z`, :math:`x' = x + N z`: the levels above kept exactly by construction.

    :math:`\min \tfrac12 z^T N^T H N z + (N^T (H x + c))^T z` s.t. the limits on
    :math:`x + N z` (the box on x as rows :math:`N z`). Written on x, with the
    optima of the levels above as equalities, a binding limit leaves a feasible
    set a point thick in some directions, which proximal, ADMM and
    interior-point solvers fail on (proxqp failed 197 of the 206 level-1
    problems of an ``osc`` push run written so, DAQP none of its 210:
    ``benchmarks/lower_levels.py`` on the tree before). On z those equalities
    are gone. Each bound is widened to hold
    :math:`z = 0`, the point of the levels above, which their solver may have
    left off a bound by its tolerance: a lower level never fails for that,
    and never makes it worse.
    """
    Hz = N.T @ H @ N
    Hz = 0.5 * (Hz + Hz.T)
    Cx = C @ x
    rows = np.vstack([C @ N, N])
    low = np.minimum(np.concatenate([lower - Cx, lb - x]), 0.0)
    high = np.maximum(np.concatenate([upper - Cx, ub - x]), 0.0)
    r = N.shape[1]
    return LevelQP(Hz, N.T @ (H @ x + c), np.zeros((0, r)), np.zeros(0), rows, low, high,
                   np.full(r, -BIG), np.full(r, BIG))

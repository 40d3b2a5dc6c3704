"""The names ``wbc.solve`` has always offered, kept for users' and benchmarks' imports.

The solvers live in :mod:`wbc.solvers`: the hierarchical solve in
:mod:`wbc.solvers.hierarchy`, a lower level on the null space of the levels
above in :mod:`wbc.solvers.null_space`, the level types in
:mod:`wbc.solvers.level`, the registry in :mod:`wbc.solvers.registry`, one
module per back-end, and the numpy references in :mod:`wbc.solvers.reference`.
wbc's own modules import from there.
"""

from __future__ import annotations

import contextlib

from wbc.solvers.hierarchy import (
    EQUALITY_FIRST_BACKOFF,
    FEASIBILITY_TOLERANCE,
    NULL_SPACE_RCOND,
    REGULARIZATION,
    SECOND_OPINION,
    HierarchicalQP,
)
from wbc.solvers.level import LevelQP, SolveInfo
from wbc.solvers.null_space import (
    ACTIVE_TOLERANCE,
    KKT_TOLERANCE,
    LEVEL_KERNELS_COMPILE_S,
    null_space_level,
    optimal_at_start,
    prepare_level_kernels,
    reference_null_space_basis,
    reference_null_space_level,
    reference_optimal_at_start,
)
from wbc.solvers.reference import (
    inv3,
    reference_closed_form_hierarchy,
    reference_equality_qp,
    reference_null_projector,
)
from wbc.solvers.registry import NATIVE_DAQP, NATIVE_PROXSUITE, available_solvers, check_solver

with contextlib.suppress(ImportError):  # the back-ends' settings, when their packages are installed
    from wbc.solvers.proxsuite_native import (
        EQUALITY_FIRST_MAX_ITER,
        PROXSUITE_LOWER_LEVEL_PRIMAL_INF,
        PROXSUITE_MAX_ITER,
    )
with contextlib.suppress(ImportError):
    from wbc.solvers.qpsolvers_backend import QPSOLVERS_SETTINGS

__all__ = [
    "ACTIVE_TOLERANCE",
    "EQUALITY_FIRST_BACKOFF",
    "EQUALITY_FIRST_MAX_ITER",
    "FEASIBILITY_TOLERANCE",
    "KKT_TOLERANCE",
    "LEVEL_KERNELS_COMPILE_S",
    "NATIVE_DAQP",
    "NATIVE_PROXSUITE",
    "NULL_SPACE_RCOND",
    "PROXSUITE_LOWER_LEVEL_PRIMAL_INF",
    "PROXSUITE_MAX_ITER",
    "QPSOLVERS_SETTINGS",
    "REGULARIZATION",
    "SECOND_OPINION",
    "HierarchicalQP",
    "LevelQP",
    "SolveInfo",
    "available_solvers",
    "check_solver",
    "inv3",
    "null_space_level",
    "optimal_at_start",
    "prepare_level_kernels",
    "reference_closed_form_hierarchy",
    "reference_equality_qp",
    "reference_null_projector",
    "reference_null_space_basis",
    "reference_null_space_level",
    "reference_optimal_at_start",
]

"""The QP solvers of the hierarchical solve, one module per back-end, and their registry.

Each back-end is registered by a guarded import, the way qpsolvers does it
(``qpsolvers/solvers/__init__.py``): a back-end whose package is missing is
simply not registered, and :func:`available_solvers` lists the registered
ones. ``proxsuite`` (:mod:`~wbc.solvers.proxsuite_native`) and ``daqp-native``
(:mod:`~wbc.solvers.daqp_native`) are called directly; every back-end of
qpsolvers (``quadprog``, ``daqp``, ``osqp``, ...) through its bridge
(:mod:`~wbc.solvers.qpsolvers_backend`). The hierarchical solve is
:class:`~wbc.solvers.hierarchy.HierarchicalQP`; a level's QP and what a solve
did are :mod:`~wbc.solvers.level`.
"""

from wbc.solvers.hierarchy import HierarchicalQP
from wbc.solvers.level import LevelQP, SolveInfo
from wbc.solvers.registry import (
    NATIVE_DAQP,
    NATIVE_PROXSUITE,
    available_solvers,
    check_solver,
    register,
    register_bridge,
)

try:
    from wbc.solvers.proxsuite_native import NativeProxsuite
except ImportError:  # proxsuite is not installed
    pass
else:
    register(NATIVE_PROXSUITE, lambda name, eps_abs, warm_start: NativeProxsuite(eps_abs))

try:
    from wbc.solvers.daqp_native import NativeDaqp
except ImportError:  # daqp is not installed
    pass
else:
    register(NATIVE_DAQP, lambda name, eps_abs, warm_start: NativeDaqp())

try:
    import qpsolvers

    from wbc.solvers.qpsolvers_backend import QpsolversBackend
except ImportError:  # qpsolvers is not installed
    pass
else:
    register_bridge(lambda: qpsolvers.available_solvers, lambda name, eps_abs, warm_start: QpsolversBackend(name, warm_start))

__all__ = [
    "NATIVE_DAQP",
    "NATIVE_PROXSUITE",
    "HierarchicalQP",
    "LevelQP",
    "SolveInfo",
    "available_solvers",
    "check_solver",
]

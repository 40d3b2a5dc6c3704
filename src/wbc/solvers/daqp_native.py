"""The native DAQP back-end: DAQP called directly, without the qpsolvers conversion layer.

Registered as :data:`~wbc.solvers.registry.NATIVE_DAQP` when daqp imports (:mod:`wbc.solvers`).
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import daqp
import numpy as np

from wbc.kernels.qp import pack_daqp

if TYPE_CHECKING:
    from wbc.solvers.level import LevelQP


#: DAQP's proximal-point weight on the retry of a level it called infeasible (:meth:`NativeDaqp.solve`).
PROXIMAL_EPS = 1e-6


class NativeDaqp:
    """DAQP called directly (dual active-set, exact): no qpsolvers conversion layer.

    DAQP starts from the unconstrained optimum and adds the constraints it
    violates, so a step whose limits do not bind costs one Cholesky
    factorisation. Bounds go first in its constraint list, then the equality
    rows (``sense`` 5), then the inequality rows. Its arrays are kept per
    problem shape and filled in place by one compiled call
    (:func:`wbc.kernels.qp.pack_daqp`): its interface wants writable arrays,
    and the state's are read-only.
    """

    def __init__(self) -> None:
        self._solve = daqp.solve
        self._buffers: dict[tuple[int, int, int], tuple[np.ndarray, ...]] = {}

    def solve(self, level: int, qp: LevelQP, x0: np.ndarray | None) -> tuple[np.ndarray | None, int]:
        """Solve ``qp``, the QP of ``level`` (:meth:`wbc.solvers.registry.Backend.solve`)."""
        H = qp.H
        n, m_eq, m_in = H.shape[0], qp.E.shape[0], qp.C.shape[0]
        key = (n, m_eq, m_in)
        buffers = self._buffers.get(key)
        if buffers is None:
            m = n + m_eq + m_in
            buffers = (
                np.zeros((n, n)), np.zeros(n), np.zeros((m_eq + m_in, n)), np.zeros(m), np.zeros(m),
                np.zeros(m, dtype=np.intc),
            )
            self._buffers[key] = buffers
        Hb, f, A, upper, lower, sense = buffers
        pack_daqp(H, qp.c, qp.E, qp.d, qp.C, qp.lower, qp.upper, qp.lb, qp.ub, Hb, f, A, upper, lower, sense)
        x, _, exitflag, info = self._solve(Hb, f, A, upper, lower, sense)
        iterations = int(info["iterations"])
        if exitflag < 1 and x0 is not None:
            # x0 is a feasible point (a null-space level's z = 0). Where more of its rows meet at x0 than
            # there are variables (a degenerate vertex) and the objective is nearly flat along a direction,
            # DAQP can call the level infeasible from its unconstrained start: `osc-3level`'s orientation
            # level was, at one step, on a 1e-14 change of input (tests/test_null_space_levels.py). Started
            # from x0's active set it solves. (DAQP leaves its arguments as they were: no second pack.)
            x, _, exitflag, info = self._solve(Hb, f, A, upper, lower, sense, primal_start=x0)
            iterations += int(info["iterations"])
        if exitflag < 1:
            # A nearly singular H (a contact level's tiny regulariser: diagonal 6e-8 against 0.13, cond 1.5e7)
            # can make DAQP's dual steps lose the precision they need and call a feasible level infeasible
            # (-1): a G1 walking step whose level quadprog solved to 2.5e-10 (tests/test_daqp_native.py).
            # Proximal-point iterations (DAQP's ``eps_prox``) solve each step's strictly convex proximal QP
            # and converge to the same optimum; taken only after a failure, so a solved step costs nothing.
            x, _, exitflag, info = self._solve(Hb, f, A, upper, lower, sense, eps_prox=PROXIMAL_EPS)
            iterations += int(info["iterations"])
        if exitflag < 1:
            return None, iterations
        return x, iterations

    def reset(self) -> None:
        """Drop warm-start data."""
        self._buffers.clear()

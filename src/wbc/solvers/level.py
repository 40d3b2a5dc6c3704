"""The types of one level's QP and of what a hierarchical solve did (:mod:`wbc.solvers.hierarchy`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from wbc.kernels.qp import violation

if TYPE_CHECKING:
    import qpsolvers

#: The bound that stands for none (solvers want finite bounds).
BIG = 1e10


@dataclass
class LevelQP:
    r"""One level's QP, :math:`\min \tfrac12 x^THx + c^Tx` s.t. :math:`Ex = d`, :math:`l \le Cx \le u`, bounds.

    Attributes:
        H: Shape ``(n, n)``.
        c: Shape ``(n,)``.
        E: Equality rows, shape ``(m_eq, n)`` (may have 0 rows).
        d: Shape ``(m_eq,)``.
        C: Inequality rows, shape ``(m_in, n)`` (may have 0 rows).
        lower: Shape ``(m_in,)``.
        upper: Shape ``(m_in,)``.
        lb: Shape ``(n,)``.
        ub: Shape ``(n,)``.
    """

    H: np.ndarray
    c: np.ndarray
    E: np.ndarray
    d: np.ndarray
    C: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    lb: np.ndarray
    ub: np.ndarray

    def problem(self, sparse: bool = False) -> qpsolvers.Problem:
        """Return the same QP as a :class:`qpsolvers.Problem` (``G x <= h`` form); with ``sparse``, ``P, G, A`` as CSC."""
        import qpsolvers  # here: the level types do not need the qpsolvers bridge
        from scipy.sparse import csc_matrix

        G = np.vstack([self.C, -self.C]) if self.C.shape[0] else None
        h = np.concatenate([self.upper, -self.lower]) if self.C.shape[0] else None
        A = self.E if self.E.shape[0] else None
        b = self.d if self.E.shape[0] else None
        # Some back-ends (daqp) write into their inputs: hand them copies.
        P, A = np.array(self.H), None if A is None else np.array(A)
        if sparse:  # the back-ends that want CSC matrices (qpsolvers converts and warns otherwise)
            P, G, A = csc_matrix(P), None if G is None else csc_matrix(G), None if A is None else csc_matrix(A)
        return qpsolvers.Problem(
            P, np.array(self.c), G, h, A, None if b is None else np.array(b), np.array(self.lb), np.array(self.ub),
        )

    def daqp_arrays(self) -> tuple[np.ndarray, ...]:
        """Return DAQP's ``(H, f, A, bupper, blower, sense)`` built with numpy.

        The reference of the compiled :func:`wbc.kernels.qp.pack_daqp`: bounds
        first, then the equality rows (sense 5), then the inequality rows.
        """
        n, m_eq, m_in = self.H.shape[0], self.E.shape[0], self.C.shape[0]
        sense = np.zeros(n + m_eq + m_in, dtype=np.intc)
        sense[n : n + m_eq] = 5
        return (
            np.array(self.H), np.array(self.c), np.vstack([self.E, self.C]),
            np.concatenate([self.ub, self.d, self.upper]), np.concatenate([self.lb, self.d, self.lower]), sense,
        )

    def violation(self, x: np.ndarray) -> float:
        """Largest constraint violation of ``x`` (0 when feasible, NaN if ``x`` is not finite)."""
        return float(violation(x, self.E, self.d, self.C, self.lower, self.upper, self.lb, self.ub))

    def reference_violation(self, x: np.ndarray) -> float:
        """:meth:`violation` computed with numpy (the reference of the compiled kernel)."""
        parts = [self.lb - x, x - self.ub]
        if self.E.shape[0]:
            r = self.E @ x - self.d
            parts += [r, -r]
        if self.C.shape[0]:
            Cx = self.C @ x
            parts += [self.lower - Cx, Cx - self.upper]
        return max(0.0, float(np.concatenate(parts).max()))



@dataclass
class SolveInfo:
    """What the last hierarchical solve did.

    Attributes:
        success: Whether every level solved.
        levels: Number of levels solved.
        iterations: Solver iterations per level.
        solve_us: Solver time per level [µs].
        message: Why the solve failed, when it did.
        kept_levels: Levels whose QP failed and whose higher-level solution was
            kept (still within every limit); their tasks were not served.
        equality_first: Whether the one-QP shortcut gave the solution.
        closed_form: Whether that QP's solution came from its KKT system
            (:mod:`wbc.kernels.hierarchy`) with no inequality active, no
            solver call needed.
        second_opinions: Levels re-solved with :data:`~wbc.solvers.hierarchy.SECOND_OPINION` after the
            chosen solver failed on them.
        optimal_at_start: Levels below the first whose optimum was the point of
            the levels above, proven by their KKT conditions
            (:func:`~wbc.solvers.null_space.optimal_at_start`): no solver call.
    """

    success: bool = True
    kept_levels: list[int] = field(default_factory=list)
    equality_first: bool = False
    closed_form: bool = False
    second_opinions: int = 0
    optimal_at_start: int = 0
    levels: int = 0
    iterations: list[int] = field(default_factory=list)
    solve_us: list[float] = field(default_factory=list)
    message: str = ""

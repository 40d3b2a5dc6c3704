r"""The pieces a QP is assembled from.

The decision variable of every QP in :mod:`wbc` is the joint acceleration
:math:`x = \ddot q \in \mathbb{R}^{n_v}`. The torque is eliminated through the
rigid-body dynamics, :math:`\tau = M(q)\ddot q + h(q, \dot q)`, which therefore
holds exactly for every candidate; torque objectives and torque limits are
expressed on :math:`\ddot q` through that map.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Residual:
    r"""A task residual :math:`r = A x - b` with its metric :math:`W`.

    The task's cost is :math:`\tfrac{w}{2}\, r^T W r` with :math:`w` the task
    weight.

    Attributes:
        A: Shape ``(k, n_v)``.
        b: Shape ``(k,)``.
        metric: :math:`W`, symmetric positive definite, shape ``(k, k)``;
            ``None`` for the identity.
        full_rank: Whether ``A`` is known to have full column rank (the
            level needs no regulariser).
        unweighted: The task's :math:`(A^TWA, -A^TWb)` when it knows them
            more cheaply than the products (e.g. a posture task:
            :math:`(M, -\tau_0)`); ``None`` to compute them.
    """

    A: np.ndarray
    b: np.ndarray
    metric: np.ndarray | None = None
    full_rank: bool = False
    unweighted: tuple[np.ndarray, np.ndarray] | None = None

    def objective(self, weight: float = 1.0) -> Objective:
        r"""Return :math:`\tfrac{w}{2} (Ax-b)^T W (Ax-b)` as ``(H, c)``, dropping the constant."""
        if self.unweighted is not None:
            H, c = self.unweighted
            return Objective(H if weight == 1.0 else weight * H, c if weight == 1.0 else weight * c)
        WA = self.A if self.metric is None else self.metric @ self.A
        return Objective(weight * (self.A.T @ WA), -weight * (WA.T @ self.b))

    def value(self, x: np.ndarray, weight: float = 1.0) -> float:
        r"""Return :math:`\tfrac{w}{2} (Ax-b)^T W (Ax-b)` at ``x``."""
        r = self.A @ x - self.b
        Wr = r if self.metric is None else self.metric @ r
        return 0.5 * weight * float(r @ Wr)


@dataclass(frozen=True)
class Objective:
    r"""A quadratic cost :math:`\tfrac12 x^T H x + c^T x`.

    Attributes:
        H: Shape ``(n_v, n_v)``, symmetric positive semi-definite.
        c: Shape ``(n_v,)``.
    """

    H: np.ndarray
    c: np.ndarray

    def value(self, x: np.ndarray) -> float:
        r"""Return :math:`\tfrac12 x^T H x + c^T x`."""
        return 0.5 * float(x @ self.H @ x) + float(self.c @ x)


@dataclass(frozen=True)
class Inequality:
    r"""Linear inequalities :math:`l \le C x \le u` and bounds :math:`lb \le x \le ub`.

    Either part may be ``None``.

    Attributes:
        C: Shape ``(m, n_v)``.
        lower: :math:`l`, shape ``(m,)``.
        upper: :math:`u`, shape ``(m,)``.
        lb: Shape ``(n_v,)``.
        ub: Shape ``(n_v,)``.
    """

    C: np.ndarray | None = None
    lower: np.ndarray | None = None
    upper: np.ndarray | None = None
    lb: np.ndarray | None = None
    ub: np.ndarray | None = None

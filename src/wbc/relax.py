r"""The relaxed solve: the first rung of the fallback chain, and the diagnosis of a failed QP.

When the prioritised QP has no solution, one QP is solved in which every
*soft* limit (joint position and velocity bounds) may be violated, at a
price. With :math:`\sigma^u_j, \sigma^l_j` the slacks of soft limit :math:`j`
on its upper and lower sides (one per joint each, so even a limit whose own
bounds cross leaves the QP feasible):

.. math::

    \min_{\ddot q,\,\sigma} \; \sum_k \frac{\rho^k}{s_k} \sum_{i \in k} \tfrac{w_i}{2} \|A_i \ddot q - b_i\|^2_{W_i}
        + \tfrac{\mu}{2} \sum_j \|\sigma^u_j\|^2 + \|\sigma^l_j\|^2 + \tfrac{\epsilon}{2}\|\ddot q\|^2
    \quad \text{s.t.} \quad l \le C_{hard}\, \ddot q \le u, \quad
    \ddot q + \sigma^u_j \le ub_j, \quad \ddot q + \sigma^l_j \ge lb_j

Levels are weighted by :math:`\rho^k` (:data:`PRIORITY_RATIO`, a soft
hierarchy: strict priorities are what failed), each normalised by its
Hessian's scale :math:`s_k`, so :math:`\mu` (:data:`SLACK_WEIGHT`) compares
a slack of 1 rad/s² with a task miss of :math:`\sqrt{\mu}` rad/s². The hard
limits (torques and torque rate) are kept: a torque box always admits a
solution, so this QP fails only when a hard limit contradicts itself.

The nonzero slacks name the limits that could not be met and by how much;
the top level's residuals say how far its tasks are from their desired
accelerations. That is the diagnosis the controller's status reports.
"""

from __future__ import annotations

import logging
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import qpsolvers

from wbc.exceptions import NoSolutionFound
from wbc.status import TaskShortfall, Violation

if TYPE_CHECKING:
    from collections.abc import Sequence

    from wbc.limits import Limit
    from wbc.robot import Robot
    from wbc.state import RobotState
    from wbc.tasks import Task

logger = logging.getLogger(__name__)

#: Weight of a priority level relative to the one above it.
PRIORITY_RATIO = 1e-3

#: Weight :math:`\mu` of the squared slacks, relative to a normalised level.
SLACK_WEIGHT = 1e4

#: Regulariser :math:`\epsilon` on the accelerations (strict convexity).
REGULARIZATION = 1e-9

#: Slack below which a limit counts as met [rad/s²].
SLACK_TOLERANCE = 1e-6

#: Back-end of the relaxed solve: dual active-set, exact on small dense QPs.
RELAXED_SOLVER = "daqp"

#: Largest violation of a hard limit accepted from the solver (relative).
HARD_TOLERANCE = 1e-6


@dataclass(frozen=True)
class RelaxedSolution:
    """The result of a relaxed solve.

    Attributes:
        ddq: Joint accelerations, shape ``(n_v,)`` [rad/s²].
        violations: Soft limits violated, largest first.
        shortfalls: Top-level tasks whose residual is not zero.
    """

    ddq: np.ndarray
    violations: tuple[Violation, ...]
    shortfalls: tuple[TaskShortfall, ...]


class RelaxedQP:
    """Solve the task stack with the soft limits relaxed (see the module docstring).

    Args:
        robot: The robot (for joint names).
        tasks: The task stack.
        limits: The limits; ``limit.soft`` says which may be relaxed.
        solver: A qpsolvers back-end name.
    """

    def __init__(
        self, robot: Robot, tasks: Sequence[Task], limits: Sequence[Limit], solver: str = RELAXED_SOLVER
    ) -> None:
        self.joint_names = robot.joint_names
        priorities = sorted({task.priority for task in tasks})
        self.levels = [[t for t in tasks if t.priority == p] for p in priorities]
        self.limits = list(limits)
        self.solver = solver

    def solve(self, state: RobotState, t: float, dt: float) -> RelaxedSolution:
        """Return the relaxed solution at ``state``.

        Raises:
            NoSolutionFound: The hard limits admit no acceleration, or the solver failed.
        """
        n = state.v.shape[0]
        H = np.zeros((n, n))
        c = np.zeros(n)
        top: list[tuple[Task, np.ndarray, np.ndarray]] = []
        for k, level in enumerate(self.levels):
            H_k, c_k = np.zeros((n, n)), np.zeros(n)
            for task in level:
                residual = task.compute_residual(state, t)
                objective = residual.objective(task.weight)
                H_k += objective.H
                c_k += objective.c
                if k == 0:
                    top.append((task, residual.A, residual.b))
            scale = max(float(np.trace(H_k)) / n, 1e-12)
            H += (PRIORITY_RATIO**k / scale) * H_k
            c += (PRIORITY_RATIO**k / scale) * c_k
        hard_rows, hard_low, hard_up = [], [], []
        lb, ub = np.full(n, -np.inf), np.full(n, np.inf)
        soft: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]] = []  # (name, C, lower, upper)
        for limit in self.limits:
            ineq = limit.compute_qp_inequalities(state, dt)
            name = type(limit).__name__
            if limit.soft:
                if ineq.C is not None:
                    soft.append((name, ineq.C, ineq.lower, ineq.upper))
                if ineq.lb is not None:
                    soft.append((name, np.eye(n), ineq.lb, ineq.ub))
            else:
                if ineq.C is not None:
                    hard_rows.append(ineq.C)
                    hard_low.append(ineq.lower)
                    hard_up.append(ineq.upper)
                if ineq.lb is not None:
                    lb, ub = np.maximum(lb, ineq.lb), np.minimum(ub, ineq.ub)
        if any((lo > hi).any() for lo, hi in zip(hard_low, hard_up, strict=True)) or (lb > ub).any():
            msg = "the hard limits (torques) contradict each other: no torque is admissible"
            raise NoSolutionFound(msg)
        # Each soft row gets two slacks, one per side, so that even a limit whose
        # own bounds cross (lower > upper) leaves the relaxed QP feasible.
        rows_soft = sum(C.shape[0] for _, C, _, _ in soft)
        m = 2 * rows_soft
        N = n + m
        P = np.zeros((N, N))
        P[:n, :n] = H + REGULARIZATION * np.eye(n)
        P[n:, n:] = SLACK_WEIGHT * np.eye(m)
        q = np.concatenate([c, np.zeros(m)])
        G_parts, h_parts = [], []
        for C_h, l_h, u_h in zip(hard_rows, hard_low, hard_up, strict=True):
            padded = np.hstack([C_h, np.zeros((C_h.shape[0], m))])
            G_parts += [padded, -padded]
            h_parts += [u_h, -l_h]
        offset = n
        for _, C_s, l_s, u_s in soft:
            k = C_s.shape[0]
            upper_rows = np.zeros((k, N))
            upper_rows[:, :n] = C_s
            upper_rows[:, offset : offset + k] = np.eye(k)  # C x + s_u <= u
            lower_rows = np.zeros((k, N))
            lower_rows[:, :n] = -C_s
            lower_rows[:, offset + k : offset + 2 * k] = -np.eye(k)  # -(C x + s_l) <= -l
            G_parts += [upper_rows, lower_rows]
            h_parts += [np.minimum(u_s, 1e10), -np.maximum(l_s, -1e10)]
            offset += 2 * k
        finite_box = np.isfinite(lb).any() or np.isfinite(ub).any()
        box_lb = np.concatenate([np.maximum(lb, -1e10), np.full(m, -1e10)])
        box_ub = np.concatenate([np.minimum(ub, 1e10), np.full(m, 1e10)])
        problem = qpsolvers.Problem(
            P, q, np.vstack(G_parts), np.concatenate(h_parts), None, None,
            box_lb if finite_box else None, box_ub if finite_box else None,
        )
        try:
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=".*exited with status", category=UserWarning)
                solution = qpsolvers.solve_problem(problem, solver=self.solver)
        except Exception as error:
            msg = f"the relaxed QP's solver {self.solver} raised {type(error).__name__}: {error}"
            raise NoSolutionFound(msg) from error
        z = solution.x
        if not solution.found or z is None or not np.all(np.isfinite(z)):
            msg = f"the relaxed QP's solver {self.solver} found no solution"
            raise NoSolutionFound(msg)
        x = np.asarray(z[:n])
        for C_h, l_h, u_h in zip(hard_rows, hard_low, hard_up, strict=True):
            Cx = C_h @ x
            scale = 1.0 + np.abs(Cx)
            if ((l_h - Cx) > HARD_TOLERANCE * scale).any() or ((Cx - u_h) > HARD_TOLERANCE * scale).any():
                msg = "the relaxed QP's solution violates a hard limit"
                raise NoSolutionFound(msg)
        return RelaxedSolution(x, self._violations(soft, x), self._shortfalls(top, x))

    def _violations(
        self, soft: list[tuple[str, np.ndarray, np.ndarray, np.ndarray]], x: np.ndarray
    ) -> tuple[Violation, ...]:
        found = []
        for name, C, lower, upper in soft:
            Cx = C @ x
            for i in range(C.shape[0]):
                joint = self.joint_names[i] if C.shape[0] == len(self.joint_names) else f"row {i}"
                if Cx[i] - upper[i] > SLACK_TOLERANCE:
                    found.append(Violation(name, joint, float(Cx[i] - upper[i]), "upper"))
                if lower[i] - Cx[i] > SLACK_TOLERANCE:
                    found.append(Violation(name, joint, float(lower[i] - Cx[i]), "lower"))
        return tuple(sorted(found, key=lambda v: -v.amount))

    @staticmethod
    def _shortfalls(top: list[tuple[Task, np.ndarray, np.ndarray]], x: np.ndarray) -> tuple[TaskShortfall, ...]:
        out = []
        for task, A, b in top:
            residual = float(np.linalg.norm(A @ x - b))
            if residual > SLACK_TOLERANCE:
                frame = getattr(task, "frame_name", None)
                label = type(task).__name__ + (f"({frame})" if frame else "")
                out.append(TaskShortfall(label, residual))
        return tuple(out)

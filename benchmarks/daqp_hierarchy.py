"""DAQP's hierarchical mode against the level-by-level solve, on the steps the compiled closed form hands over.

The fast-path issue suggests trying DAQP's own hierarchical mode
(``daqp.solve(..., break_points=...)``: every priority level in one C call)
for the steps where a limit binds. This script measures whether it gives the
lexicographic optimum the level-by-level solve gives, and how fast.

It runs the push scenario with a stack (native DAQP), and on every step the
compiled step hands to the solver it writes the same hierarchy as DAQP's
hierarchical problem: the limits first (simple bounds and the torque rows),
then each level's tasks as soft equalities in least-squares form
(:math:`R = \\sqrt w L^T A`, :math:`r = \\sqrt w L^T b` with :math:`W = LL^T`,
:math:`\\Lambda` for a Cartesian task, :math:`M` for a joint task). It
prints, per level, the cost each answer reaches (a lexicographic optimum
cannot lose on a level to another feasible point without winning on a level
above), the largest torque difference, and the time of each.

Usage::

    python benchmarks/daqp_hierarchy.py [--stack osc] [--duration 8]

Measured on 2026-12-20 (``--stack osc``, the lab's 8 s push; a shared 2-core machine under
load): 162 of the 8000 steps went to the solver; DAQP's hierarchical call took 34 µs at the
median where the level-by-level step took 221 µs, but on 143 of the 162 steps its answer lost
on the first level where the two differ (a higher level's cost up to about 1 % above the
level-by-level answer's, or, that level met by both, a lower level's several per cent above),
and the torques differed by up to 2 N·m. It is not the lexicographic optimum of these
problems as posed here, so the level-by-level solve stays the hierarchy's solver.
"""

from __future__ import annotations

import argparse
import time

import daqp
import numpy as np

from wbc import Circle, panda
from wbc.apps.scenario import Scenario, run
from wbc.kernels.assembly import L_LAM
from wbc.spec import JOINT
from wbc.stacks import controller


def hierarchy(step) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, list[tuple[int, int]]]:
    """The compiled step's workspace as DAQP's hierarchical problem: ``(A, upper, lower, breaks, level rows)``."""
    n = step.M.shape[0]
    A = np.vstack([view[2] for view in step.level_views])
    b = np.concatenate([view[3] for view in step.level_views])
    lam = step.ws[step.layout[L_LAM] : step.layout[L_LAM] + len(step.tasks) * 36].reshape(-1, 6, 6)
    R, r = np.zeros_like(A), np.zeros_like(b)
    for t, (kind, _level, _slot, _row0, dim, p, row) in enumerate(step.tasks_i):
        W = step.M if kind == JOINT else lam[t, :dim, :dim]
        L = np.linalg.cholesky(W)
        sw = np.sqrt(step.params[p])
        R[row : row + dim] = sw * L.T @ A[row : row + dim]
        r[row : row + dim] = sw * L.T @ b[row : row + dim]
    m = step.C.shape[0]
    rows = [(int(r0), int(r1)) for r0, r1, _t0, _t1 in step.levels_i]
    breaks = np.array([n + m] + [n + m + r1 for _r0, r1 in rows], dtype=np.intc)
    return (np.vstack([step.C, R]), np.concatenate([step.ub, step.upper, r]),
            np.concatenate([step.lb, step.lower, r]), breaks, rows), (R, r)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--stack", default="osc")
    parser.add_argument("--duration", type=float, default=8.0)
    args = parser.parse_args()
    robot = panda()
    recorder = controller(args.stack, robot, Circle(), solver="daqp-native")
    log = run(robot, recorder, Scenario(duration=args.duration))
    c = controller(args.stack, robot, Circle(), solver="daqp-native")
    c.reset()
    c.start(log.q[0], log.qd[0])
    step = c.compiled_step
    n = robot.nv
    worst_tau, losses, steps, t_daqp, t_levels = 0.0, 0, 0, [], []
    for q, v, t in zip(log.q, log.qd, log.t, strict=True):
        c(q, v, float(t))
        if c.last_path not in ("levels", "equality-first"):
            continue
        steps += 1
        x_levels = c.last_ddq.copy()
        t_levels.append(sum(c.qp.info.solve_us) + c.phase_us["assembly"])
        (A, upper, lower, breaks, rows), (R, r) = hierarchy(step)
        start = time.perf_counter_ns()
        x, _, exitflag, _ = daqp.solve(np.eye(n), np.zeros(n), A, upper, lower,
                                       np.zeros(upper.shape[0], dtype=np.intc), break_points=breaks)
        t_daqp.append((time.perf_counter_ns() - start) * 1e-3)
        if exitflag < 1:
            print(f"t = {t:.3f} s: DAQP's hierarchical mode failed (exit flag {exitflag})")
            continue
        worst_tau = max(worst_tau, float(np.max(np.abs(step.M @ (x - x_levels)))))
        for r0, r1 in rows:  # the first level where the two differ decides which is better
            mine = float(np.sum((R[r0:r1] @ x - r[r0:r1]) ** 2))
            theirs = float(np.sum((R[r0:r1] @ x_levels - r[r0:r1]) ** 2))
            if abs(mine - theirs) > 1e-6 * (1.0 + theirs):
                losses += mine > theirs
                break
    print(f"stack {args.stack}: {steps} solver steps of {len(log.t)}")
    print(f"DAQP hierarchical call: p50 {np.median(t_daqp):.1f} µs; level-by-level step (solve and its Python): "
          f"p50 {np.median(t_levels):.1f} µs")
    print(f"steps where DAQP's answer loses on the first level the two answers differ: {losses}")
    print(f"largest torque difference: {worst_tau:.3g} N·m")


if __name__ == "__main__":
    main()

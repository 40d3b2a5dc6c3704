"""The native DAQP back-end on a level it once called infeasible: a G1 walking step's contact QP.

The fixture (``data/daqp_near_singular_contact_level.npz``) is the first level of the G1's
walking contact QP at one step of ``wbc soak --robot g1 --gait walk --seed 3`` (soak time
16.256 s, both soles in stance): its Hessian is nearly singular (diagonal 6e-8 against 0.13,
condition number 1.5e7), and DAQP's dual active-set steps, started from the unconstrained
optimum, stop with exit flag -1 (infeasible) after about 100 iterations. quadprog solves it to
a violation of 2.5e-10. :class:`wbc.solvers.daqp_native.NativeDaqp` retries a failed level with
DAQP's proximal-point iterations (``eps_prox``), which solve it; without that retry this test
fails (the level goes to the fallback's relaxed rung, and at that step's next states to the brake).
"""

from pathlib import Path

import daqp
import numpy as np
import qpsolvers

from wbc.solvers.daqp_native import PROXIMAL_EPS, NativeDaqp
from wbc.solvers.level import LevelQP

FIXTURE = Path(__file__).parent / "data" / "daqp_near_singular_contact_level.npz"


def _level() -> LevelQP:
    data = np.load(FIXTURE)
    return LevelQP(*(data[k] for k in ("H", "c", "E", "d", "C", "lower", "upper", "lb", "ub")))


def test_the_fixture_is_a_level_daqp_calls_infeasible_from_its_own_start():
    qp = _level()
    assert np.linalg.cond(qp.H) > 1e6
    n = qp.H.shape[0]
    A = np.ascontiguousarray(qp.C)
    upper = np.concatenate([qp.ub, qp.upper])
    lower = np.concatenate([qp.lb, qp.lower])
    sense = np.zeros(n + qp.C.shape[0], dtype=np.intc)
    _, _, exitflag, _ = daqp.solve(qp.H.copy(), qp.c.copy(), A, upper, lower, sense)
    assert exitflag < 1, "DAQP now solves this level without help: the fixture no longer shows the fault"
    want = qpsolvers.solve_problem(qp.problem(), solver="quadprog")
    assert want.found and qp.violation(want.x) <= 1e-8


def test_native_daqp_solves_it_by_its_proximal_retry_to_quadprogs_optimum():
    qp = _level()
    want = qpsolvers.solve_problem(qp.problem(), solver="quadprog")
    x, iterations = NativeDaqp().solve(0, qp, None)
    assert x is not None and iterations > 0
    assert qp.violation(x) <= 1e-6
    objective = lambda z: 0.5 * z @ qp.H @ z + qp.c @ z  # noqa: E731
    assert abs(objective(x) - objective(want.x)) <= 1e-6 * abs(objective(want.x))
    np.testing.assert_allclose(x, want.x, atol=1e-4 * (1.0 + np.abs(want.x).max()))
    assert 0.0 < PROXIMAL_EPS < 1e-3

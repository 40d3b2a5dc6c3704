"""The levels below the first, solved on the null space of the rows above (wbc.solve).

* The compiled null-space level (its basis from a QR) is the numpy one's
  problem (its basis from an SVD) up to the basis: the same N N^T, the same
  level solution; the compiled NNLS is scipy's, and the compiled KKT check
  answers as the numpy one.
* ``optimal_at_start`` says z = 0 is a null-space level's optimum exactly when
  its KKT conditions hold there: on problems built with z = 0 optimal (a
  gradient in the cone of the active rows' normals) it says so, and whenever it
  says so an exact solver (DAQP) finds z = 0 too.
* A level-by-level step's lower level, solved on the null space, is the
  optimum of the problem it parametrises (the level's objective with the levels
  above as exact equalities and every limit) as DAQP solves that problem on x.
* A lower level whose optimum is the levels-above point calls no solver.
* A degenerate lower level (more rows meet at z = 0 than it has variables),
  recorded from `osc-3level`, that DAQP calls infeasible from its own start:
  the native back-end solves it from z = 0, to quadprog's optimum; proxsuite
  solves it once its threshold for an infeasibility certificate is tight.
"""

from __future__ import annotations

from pathlib import Path

import daqp
import numpy as np
import pytest
import qpsolvers

from helpers import qp_controller
from wbc.limits import default_limits
from scipy.optimize import nnls as scipy_nnls

from wbc.kernels.levels import nnls
from wbc.solve import (
    HierarchicalQP,
    LevelQP,
    null_space_level,
    optimal_at_start,
    reference_null_space_basis,
    reference_null_space_level,
    reference_optimal_at_start,
)
from wbc.tasks import OSCTask, PostureTask
from wbc.trajectory import Fixed

BIG = 1e10


def random_level(rng, r, m):
    """H positive definite (r x r), rows R (m x r) with bounds around 0 that z = 0 meets."""
    A = rng.normal(size=(r, r))
    H = A @ A.T + 0.1 * np.eye(r)
    R = rng.normal(size=(m, r))
    low = -rng.uniform(0.1, 2.0, m)
    high = rng.uniform(0.1, 2.0, m)
    return H, R, low, high


def level(H, g, R, low, high):
    r = H.shape[0]
    return LevelQP(H, g, np.zeros((0, r)), np.zeros(0), R, low, high, np.full(r, -BIG), np.full(r, BIG))


def exact(qp):
    solution = qpsolvers.solve_problem(qp.problem(), solver="daqp")
    assert solution.found
    return solution.x


@pytest.mark.parametrize("seed", range(20))
def test_a_gradient_in_the_cone_of_the_active_normals_is_optimal_at_start(seed):
    rng = np.random.default_rng(seed)
    r, m = int(rng.integers(2, 6)), int(rng.integers(3, 10))
    H, R, low, high = random_level(rng, r, m)
    upper_active = rng.random(m) < 0.3
    lower_active = ~upper_active & (rng.random(m) < 0.3)
    high[upper_active] = 0.0
    low[lower_active] = 0.0
    mu = rng.uniform(0.0, 3.0, m) * upper_active
    nu = rng.uniform(0.0, 3.0, m) * lower_active
    g = -(R.T @ mu - R.T @ nu)  # H z + g + R^T mu - R^T nu = 0 at z = 0
    qp = level(H, g, R, low, high)
    assert optimal_at_start(qp)
    np.testing.assert_allclose(exact(qp), 0.0, atol=1e-9)


def test_whenever_it_says_optimal_at_start_an_exact_solver_agrees():
    """Gradients in the active cone, then pushed off it by a little: sound always, and rarely too cautious."""
    rng = np.random.default_rng(100)
    said, missed, cases = 0, 0, 200
    for k in range(cases):
        r, m = int(rng.integers(2, 6)), int(rng.integers(3, 10))
        H, R, low, high = random_level(rng, r, m)
        upper_active = rng.random(m) < 0.4
        high[upper_active] = 0.0
        mu = rng.uniform(0.0, 3.0, m) * upper_active
        g = -R.T @ mu + (rng.normal(size=r) * 10.0 ** rng.uniform(-6, 0) if k % 2 else 0.0)
        qp = level(H, g, R, low, high)
        z = exact(qp)
        assert optimal_at_start(qp) == reference_optimal_at_start(qp)
        if optimal_at_start(qp):
            said += 1
            np.testing.assert_allclose(z, 0.0, atol=1e-9)
        elif np.abs(z).max() < 1e-12:
            missed += 1  # the optimum is 0 but the conditions were not proven: the solver decides, no harm
    assert said >= cases // 2  # every unperturbed case, and perturbed ones the cone still holds
    assert said < cases  # some perturbations move the optimum off 0
    assert missed <= cases // 20


def test_no_active_row_and_a_gradient_is_not_optimal_at_start():
    rng = np.random.default_rng(7)
    H, R, low, high = random_level(rng, 3, 5)
    qp = level(H, np.array([1.0, -2.0, 0.5]), R, low, high)
    assert not optimal_at_start(qp)
    assert np.abs(exact(qp)).max() > 1e-3


def test_a_non_finite_level_is_left_to_the_solver():
    rng = np.random.default_rng(8)
    H, R, low, high = random_level(rng, 3, 5)
    high[0] = 0.0
    assert not optimal_at_start(level(H, np.array([np.nan, 0.0, 0.0]), R, low, high))


def test_the_null_space_basis_is_orthonormal_and_spans_the_kernel(rng):
    E = rng.normal(size=(3, 7))
    N = reference_null_space_basis(np.vstack([E, E[0] + E[1]]))  # a dependent row
    assert N.shape == (7, 4)
    np.testing.assert_allclose(N.T @ N, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(E @ N, 0.0, atol=1e-12)
    np.testing.assert_allclose(reference_null_space_basis(np.zeros((0, 5))), np.eye(5))
    _, N = null_space_level(np.eye(7), np.zeros(7), E, np.zeros(7), np.zeros((0, 7)), np.zeros(0), np.zeros(0),
                            -np.ones(7), np.ones(7))
    np.testing.assert_allclose(N.T @ N, np.eye(4), atol=1e-12)
    np.testing.assert_allclose(E @ N, 0.0, atol=1e-12)


@pytest.mark.parametrize("seed", range(10))
def test_the_compiled_null_space_level_is_the_numpy_one_up_to_its_basis(seed):
    rng = np.random.default_rng(200 + seed)
    n, m, mc = 7, int(rng.integers(1, 6)), 7
    E, A = rng.normal(size=(m, n)), rng.normal(size=(n, n))
    H, c, x, C = A @ A.T + np.eye(n), rng.normal(size=n), rng.normal(size=n), rng.normal(size=(mc, n))
    Cx = C @ x
    lower, upper = Cx - rng.uniform(0, 1, mc), Cx + rng.uniform(0, 1, mc)
    lower[0] = Cx[0] + 1e-9  # x off a bound by a solver's tolerance
    lb, ub = x - rng.uniform(0, 1, n), x + rng.uniform(0, 1, n)
    qp, N = null_space_level(H, c, E, x, C, lower, upper, lb, ub)
    N_ref = reference_null_space_basis(E)
    ref = reference_null_space_level(H, c, N_ref, x, C, lower, upper, lb, ub)
    np.testing.assert_allclose(N @ N.T, N_ref @ N_ref.T, atol=1e-12)  # the same subspace
    np.testing.assert_allclose(qp.H, N.T @ H @ N, atol=1e-12)
    assert np.array_equal(qp.H, qp.H.T)
    np.testing.assert_allclose(qp.c, N.T @ (H @ x + c), atol=1e-12)
    np.testing.assert_allclose(qp.lower, ref.lower, atol=1e-12)
    np.testing.assert_allclose(qp.upper, ref.upper, atol=1e-12)
    assert qp.violation(np.zeros(n - m)) == 0.0
    # The same level solved on either basis gives the same point.
    x_new, x_ref = x + N @ exact(qp), x + N_ref @ exact(ref)
    np.testing.assert_allclose(x_new, x_ref, atol=1e-8 * (1.0 + np.abs(x_ref).max()))


@pytest.mark.parametrize("seed", range(20))
def test_the_compiled_nnls_is_scipys(seed):
    rng = np.random.default_rng(300 + seed)
    m, k = int(rng.integers(2, 8)), int(rng.integers(1, 12))
    A, b = rng.normal(size=(m, k)), rng.normal(size=m) * 10.0 ** rng.uniform(-3, 3)
    x, residual, _ = nnls(A, b, 100)
    want, want_residual = scipy_nnls(A, b)
    assert np.all(x >= 0.0)
    assert residual == pytest.approx(np.linalg.norm(A @ x - b), rel=1e-12, abs=1e-12)
    assert residual <= want_residual + 1e-10 * (1.0 + np.linalg.norm(b))
    if k <= m:  # full column rank: one minimiser
        np.testing.assert_allclose(x, want, atol=1e-8 * (1.0 + np.abs(want).max()))


def test_the_null_space_level_keeps_the_point_above_feasible():
    """The bounds are widened just enough that z = 0 (the levels above's point) meets them."""
    rng = np.random.default_rng(9)
    n = 5
    H = np.eye(n)
    C = rng.normal(size=(4, n))
    x = rng.normal(size=n)
    Cx = C @ x
    lower, upper = Cx - 1.0, Cx + 1.0
    lower[0] = Cx[0] + 1e-9  # the solver above left x off this bound by 1e-9
    lb, ub = x - 1.0, x + 1.0
    qp, N = null_space_level(H, np.zeros(n), rng.normal(size=(2, n)), x, C, lower, upper, lb, ub)
    zero = np.zeros(N.shape[1])
    assert qp.violation(zero) == 0.0
    assert qp.C.shape == (4 + n, N.shape[1])
    np.testing.assert_allclose(qp.lower[1:4], lower[1:] - Cx[1:])
    assert qp.lower[0] == 0.0


def level_by_level_controller(robot):
    controller = qp_controller(
        robot,
        [OSCTask(robot, 6000.0, reference=Fixed((0.5, 0.2, 0.35))), PostureTask(robot, stiffness=10.0)],
        default_limits(robot, torque_rate=None),
        solver="daqp-native", compiled=False,
    )
    controller.qp.equality_first = False  # the one-QP shortcut off: every step with a binding limit goes level by level
    return controller


def test_a_lower_level_on_the_null_space_is_the_optimum_of_the_problem_it_parametrises(robot, rng):
    controller = level_by_level_controller(robot)
    lim = robot.limits
    solved = proven = 0
    for _ in range(40):
        q = rng.uniform(lim.q_lower + 0.2, lim.q_upper - 0.2)
        v = 0.5 * rng.uniform(-lim.v_max, lim.v_max)
        controller(q, v, 0.0)
        info = controller.qp.info
        if info.closed_form or info.kept_levels or info.levels < 2:
            continue
        lower = controller.qp.last_problems[-1]  # on x: the levels above as exact equalities, every limit
        assert lower.E.shape[0] > 0
        x = controller.last_ddq
        np.testing.assert_allclose(lower.E @ x, lower.d, atol=1e-9 * (1.0 + np.abs(lower.d).max()))
        want = exact(lower)
        scale = 1.0 + np.abs(want).max()
        np.testing.assert_allclose(x, want, atol=1e-6 * scale)
        solved += 1
        proven += info.optimal_at_start
    assert solved >= 10, f"only {solved} of 40 states went level by level"
    assert proven >= 1, "no lower level was proven optimal at the point above"


def test_daqp_solves_a_degenerate_lower_level_it_calls_infeasible_from_its_own_start(robot):
    """A null-space level at a degenerate vertex: 5 of its rows meet at z = 0 in 4 variables.

    Recorded from `osc-3level` (the orientation level, at one step of the
    push lab's run). DAQP, from its unconstrained start, calls it infeasible
    on a 1e-14 change of its input, though z = 0 is feasible by construction;
    quadprog and DAQP started from z = 0 solve it. The native back-end
    re-solves from the feasible point it is given.
    """
    data = np.load(Path(__file__).parent / "data" / "degenerate_null_space_level.npz")
    qp = level(data["H"], data["c"], data["C"], data["lower"], data["upper"])
    assert np.array_equal(qp.lb, data["lb"]) and np.array_equal(qp.ub, data["ub"])
    zero = np.zeros(qp.c.shape[0])
    assert qp.violation(zero) == 0.0
    assert np.sum(np.abs(qp.upper) < 1e-20) + np.sum(np.abs(qp.lower) < 1e-20) > zero.shape[0]  # rows at z = 0
    want = qpsolvers.solve_problem(qp.problem(), solver="quadprog")
    assert want.found

    A = np.ascontiguousarray(qp.C)
    sense = np.zeros(zero.shape[0] + qp.C.shape[0], dtype=np.intc)
    bounds = (np.concatenate([qp.ub, qp.upper]), np.concatenate([qp.lb, qp.lower]))
    _, _, exitflag, _ = daqp.solve(qp.H.copy(), qp.c.copy(), A, *bounds, sense)
    assert exitflag < 1, "DAQP now solves this level from its own start: the fixture no longer shows the fault"
    _, _, exitflag, _ = daqp.solve(qp.H.copy(), qp.c.copy(), A, *bounds, sense, primal_start=zero)
    assert exitflag >= 1, "DAQP started from the feasible z = 0 no longer solves it"
    backend = HierarchicalQP([PostureTask(robot)], solver="daqp-native").backend
    z, iterations = backend.solve(1, qp, zero)
    assert z is not None and iterations > 0
    assert qp.violation(z) <= 1e-9
    np.testing.assert_allclose(z, want.x, atol=1e-9 * (1.0 + np.abs(want.x).max()))


def test_proxsuite_solves_the_degenerate_lower_level_without_a_loose_infeasibility_certificate(robot):
    """The same level: at its default threshold (1e-4, kept for the first level) proxsuite finds a
    certificate of infeasibility; at :data:`wbc.solve.PROXSUITE_LOWER_LEVEL_PRIMAL_INF` it solves it."""
    data = np.load(Path(__file__).parent / "data" / "degenerate_null_space_level.npz")
    qp = level(data["H"], data["c"], data["C"], data["lower"], data["upper"])
    want = qpsolvers.solve_problem(qp.problem(), solver="quadprog")
    backend = HierarchicalQP([PostureTask(robot)], solver="proxsuite").backend
    as_first_level, _ = backend.solve(0, qp, None)
    z, _ = backend.solve(1, qp, np.zeros(qp.c.shape[0]))
    assert as_first_level is None, "proxsuite now solves this level at its default threshold: the fixture shows nothing"
    assert z is not None
    assert qp.violation(z) <= 1e-6
    np.testing.assert_allclose(z, want.x, atol=1e-6 * (1.0 + np.abs(want.x).max()))

"""Solver choice: refusal of unknown names, agreement of every back-end, warm starts, warnings.

* An unknown solver name raises wbc.SolverNotAvailable (a wbc.WbcError and a
  ValueError) whose message lists wbc.solve.available_solvers(), from every
  entry point that takes a solver name.
* Every available back-end commands the same torque on the same state as
  daqp (dual active set, exact on these 7-variable QPs), on states where no
  limit binds and on states where the torque limits saturate; each step is
  solved by the back-end (the compiled step and the closed-form shortcut are
  off, and the controller's step counts say the solver ran).
* The native proxsuite path warm-starts: the second solve, on a nearby state,
  takes no more iterations (QPController.qp.info.iterations) than a cold
  solve of that same state.
* A back-end emits no warnings (the project treats warnings as errors).
"""

from __future__ import annotations

import logging

import numpy as np
import pytest

import wbc
from helpers import on_the_solver, qp_controller, solver_steps
from wbc.limits import TorqueLimit
from wbc.solve import HierarchicalQP, available_solvers, check_solver
from wbc.stacks import impedance_controller, osc_controller
from wbc.tasks import JointDampingTask, OSCTask
from wbc.trajectory import Circle, Fixed

STACKS = {"impedance": impedance_controller, "osc": osc_controller}

#: Warnings of the osqp back-end that are not wbc's doing (qpsolvers converts
#: dense matrices for osqp; osqp announces its raise_error default), ignored
#: where osqp runs; test_backends_emit_no_warnings keeps the ones wbc causes.
OSQP_NOT_WBC = (
    "ignore::qpsolvers.warnings.SparseConversionWarning",
    "ignore::PendingDeprecationWarning:osqp",
)
OSQP_ALL = (*OSQP_NOT_WBC, "ignore::DeprecationWarning:osqp")


def ignoring(specs):
    def mark(test):
        for spec in specs:
            test = pytest.mark.filterwarnings(spec)(test)
        return test

    return mark


# --- unknown names ------------------------------------------------------------------


def entry_points(robot):
    reference = Circle()
    return {
        "QPController": lambda name: qp_controller(robot, [(JointDampingTask(robot), 0)], solver=name),
        "HierarchicalQP": lambda name: HierarchicalQP([JointDampingTask(robot)], solver=name),
        "impedance_controller": lambda name: impedance_controller(robot, reference, solver=name),
        "osc_controller": lambda name: osc_controller(robot, reference, solver=name),
        "check_solver": check_solver,
    }


@pytest.mark.parametrize("name", ["foo", "PROXSUITE", "", "osqp "])
@pytest.mark.parametrize(
    "entry", ["QPController", "HierarchicalQP", "impedance_controller", "osc_controller", "check_solver"]
)
def test_unknown_solver_is_refused_with_the_list(robot, entry, name):
    with pytest.raises(wbc.SolverNotAvailable) as info:
        entry_points(robot)[entry](name)
    error = info.value
    assert isinstance(error, wbc.WbcError)
    assert isinstance(error, ValueError)
    message = str(error)
    assert repr(name) in message, f"the message must name what was asked for: {message}"
    available = available_solvers()
    assert available, "at least the native solver must be available"
    for solver in available:
        assert solver in message, f"available solver {solver!r} missing from: {message}"
    assert error.available == available
    assert error.solver == name


def test_available_solvers_are_accepted(robot):
    for name in available_solvers():
        assert check_solver(name) == name
        qp_controller(robot, [(JointDampingTask(robot), 0)], solver=name)


# --- agreement ----------------------------------------------------------------------

#: Torque agreement with daqp [N·m]. When limits bind, the lower level keeps
#: the level above's task accelerations a within a relative slack of 1e-9
#: (wbc.solve), and |a| reaches 1e4 m/s² at 6000 N/m: two exact solvers may
#: land anywhere in that slack, a torque difference up to |J^T Lambda| x 1e-5
#: ~ 1e-4 N·m (measured: 1.2e-5). osqp (ADMM, eps 1e-7): its stopping rule
#: allows ~1e-3 N·m (see test_closed_form.py; measured 4e-5).
AGREEMENT_NM = {
    "proxsuite": 1e-4, "daqp-native": 1e-4, "daqp": 1e-4, "quadprog": 1e-4, "proxqp": 1e-4, "osqp": 1e-3,
}
DEFAULT_AGREEMENT_NM = 1e-3

#: qpsolvers warns when osqp gives up on a level (the second opinion then solves it).
OSQP_GAVE_UP = "ignore:OSQP exited with status:UserWarning"


def agreement_states(robot, rng, n=4):
    """Half calm (target 3 cm away, slow), half saturating (far target, 6000 N/m)."""
    lim = robot.limits
    ee = robot.frame(robot.ee_frame)
    states = []
    for i in range(2 * n):
        q = rng.uniform(lim.q_lower + 0.3, lim.q_upper - 0.3)
        v = 0.1 * rng.uniform(-lim.v_max, lim.v_max)
        if i % 2 == 0:
            x = robot.compute_state(q, np.zeros(robot.nv), (ee,)).frame(ee).position
            states.append((q, v, Fixed(x + rng.uniform(-0.03, 0.03, 3)), 1000.0))
        else:
            states.append((q, v, Fixed(rng.uniform((0.2, -0.5, 0.1), (0.8, 0.5, 0.9))), 6000.0))
    return states


@pytest.mark.parametrize("solver", available_solvers())
@pytest.mark.parametrize("stack", sorted(STACKS))
@ignoring((*OSQP_ALL, OSQP_GAVE_UP))
def test_every_solver_gives_the_same_torque(robot, rng, stack, solver):
    tol = AGREEMENT_NM.get(solver, DEFAULT_AGREEMENT_NM)
    saturated = 0
    for k, (q, v, reference, kp) in enumerate(agreement_states(robot, rng)):
        expected_controller = on_the_solver(STACKS[stack](robot, reference, kp, solver="daqp", compiled=False))
        expected = expected_controller(q, v, 0.0)
        controller = on_the_solver(STACKS[stack](robot, reference, kp, solver=solver, compiled=False))
        tau = controller(q, v, 0.0)
        assert controller.qp_failures == expected_controller.qp_failures == 0, controller.qp.info.message
        assert solver_steps(controller) == solver_steps(expected_controller) == 1, controller.steps_by_path
        err = float(np.max(np.abs(tau - expected)))
        assert err <= tol, f"{stack}, state {k}: {solver} differs from daqp by {err:.3e} N·m (> {tol:.0e})"
        saturated += bool(np.any(np.abs(expected) >= robot.limits.tau_max - 1e-6))
    assert saturated >= 2, "not a test of active limits: no state saturated a torque"


# --- warm start ---------------------------------------------------------------------


def warm_and_cold(robot, stack, q, v, reference, kp, rng):
    """Iterations of (cold solve of state 1, warm solve of a nearby state 2, cold solve of state 2)."""
    controller = on_the_solver(STACKS[stack](robot, reference, kp, compiled=False))
    tau = controller(q, v, 0.0)
    cold_first = sum(controller.qp.info.iterations)
    q2 = q + 1e-4 * rng.standard_normal(robot.nv)
    v2 = v + 1e-3 * rng.standard_normal(robot.nv)
    controller(q2, v2, 0.001)
    warm = sum(controller.qp.info.iterations)
    fresh = on_the_solver(STACKS[stack](robot, reference, kp, compiled=False))
    # The same QP as the warm step's: the torque-rate band around the first torque.
    next(lim for lim in fresh.limits if isinstance(lim, TorqueLimit)).commanded(tau)
    fresh(q2, v2, 0.001)
    cold = sum(fresh.qp.info.iterations)
    assert controller.qp_failures == fresh.qp_failures == 0
    assert solver_steps(controller) == 2 and solver_steps(fresh) == 1, "every step must reach proxsuite"
    return cold_first, warm, cold


@pytest.mark.parametrize("stack", sorted(STACKS))
def test_native_path_warm_starts(robot, rng, stack):
    """Warm from the previous step never costs more than starting cold on the same state.

    Where no limit is active, proxsuite's cold start (the equality-constrained
    guess) already is the solution after 2-3 iterations; the warm start is
    allowed one more iteration there.
    """
    report, bad = [], []
    for k, (q, v, reference, kp) in enumerate(agreement_states(robot, rng, n=3)):
        cold_first, warm, cold = warm_and_cold(robot, stack, q, v, reference, kp, rng)
        calm = k % 2 == 0
        report.append(f"state {k} ({'calm' if calm else 'saturating'}): cold {cold_first}, "
                      f"warm next {warm}, cold next {cold}")
        if warm > cold + (1 if calm else 0):
            bad.append(report[-1])
    logging.getLogger(__name__).info("\n".join(report))
    assert not bad, f"{stack}: the warm start cost more than a cold start:\n" + "\n".join(bad)


# --- warnings -----------------------------------------------------------------------


@pytest.mark.parametrize("solver", available_solvers())
@ignoring(OSQP_NOT_WBC)
def test_backends_emit_no_warnings(robot, solver):
    """Warnings are errors here (pyproject): a step must not warn.

    Found: osqp 1.x deprecated the ``polish`` setting wbc passed (fixed);
    qpsolvers warns "OSQP exited with status 'primal infeasible'" whenever the
    one-QP equality-first attempt, infeasible by design when a limit binds,
    goes to osqp.
    """
    reference = Fixed((0.5, 0.1, 0.45))
    for stack in STACKS.values():
        controller = on_the_solver(stack(robot, reference, 3000.0, solver=solver, compiled=False))
        for step in range(3):
            controller(robot.home, np.zeros(robot.nv), 0.001 * step)
        assert solver_steps(controller) == 3, f"{solver} must solve every step: {controller.steps_by_path}"


def test_second_opinion_must_be_known(robot):
    with pytest.raises(wbc.WbcError):
        qp_controller(
            robot, [OSCTask(robot, reference=Circle()), JointDampingTask(robot)], second_opinion="foo"
        )


def test_wbc_solve_re_exports_the_solvers_names():
    """``wbc.solve`` is the thin module users import from: the same objects as :mod:`wbc.solvers`'s modules."""
    import wbc.solve
    from wbc.solvers import hierarchy, level, null_space, qpsolvers_backend, reference, registry

    for name in wbc.solve.__all__:
        homes = [m for m in (hierarchy, level, null_space, qpsolvers_backend, reference, registry) if hasattr(m, name)]
        if name.startswith("PROXSUITE") or name == "EQUALITY_FIRST_MAX_ITER":
            from wbc.solvers import proxsuite_native

            homes.append(proxsuite_native)
        assert homes, name
        assert getattr(wbc.solve, name) is getattr(homes[0], name), name
    assert wbc.solve.available_solvers() == wbc.solvers.available_solvers()


def test_a_back_end_whose_package_is_missing_is_not_registered():
    """As in qpsolvers: without daqp, neither DAQP back-end is offered, and the others still are."""
    import subprocess
    import sys

    child = "import sys\nsys.modules['daqp'] = None\nimport wbc.solvers as s\nprint(' '.join(s.available_solvers()))\n"
    done = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, check=True)
    names = done.stdout.split()
    assert "daqp-native" not in names
    assert "daqp" not in names
    assert names[0] == "proxsuite"
    assert "quadprog" in names

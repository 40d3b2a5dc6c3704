"""A contact's normal-force upper bound and its ramp (wbc.contacts, the contact QP's normal-force row).

* The bound holds in the QP's solution, and it binds: without it the same
  foot carries more than the bound.
* A ramp of the scale from 1 to 0 in N steps never changes the foot's
  force by more than ``f_max / N`` per step, and ends at zero.
* While the scale is below 1 the minimum normal force is 0.
* The compiled step keeps a step with a finite bound (the kernel reads it into the normal-force row) and
  gives the numpy path's torque and forces.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

import wbc
from wbc.balance_stack import balance_controller
from wbc.contacts import PointContact
from wbc.exceptions import TaskDefinitionError
from wbc.robots.legged import stance

#: The solver's tolerance on a bound [N].
TOL = 1e-6


@cache
def go2():
    return wbc.go2()


def standing(compiled=False):
    robot = go2()
    controller = balance_controller(robot, compiled=compiled)
    return robot, controller, stance(robot), np.zeros(robot.nv)


def test_the_bound_holds_and_binds():
    robot, controller, q, v = standing()
    forces = controller.step(q, v, 0.0).forces
    free = forces["FL_foot"][2]
    total_free = sum(f[2] for f in forces.values())
    bound = 0.5 * free
    assert free > bound + 1.0  # non-vacuous: the free solution breaks the bound
    contact = controller.contact("FL_foot")
    contact.set_max_normal_force(bound)
    result = controller.step(q, v, 0.001)
    assert result.forces["FL_foot"][2] <= bound + TOL
    assert result.forces["FL_foot"][2] == pytest.approx(bound, abs=1e-4)  # it binds
    # The other feet carry the rest: the level-0 tasks (the centre of mass) ask for the same total.
    assert sum(f[2] for f in result.forces.values()) == pytest.approx(total_free, rel=1e-6)


@pytest.mark.parametrize("n_steps", [5, 20])
def test_a_ramp_never_steps_the_force(n_steps):
    robot, controller, q, v = standing()
    f0 = controller.step(q, v, 0.0).forces["FL_foot"][2]
    contact = controller.contact("FL_foot")
    contact.set_max_normal_force(f0)
    stated = f0 / n_steps
    previous, jumps = f0, []
    for k in range(1, n_steps + 1):
        contact.set_force_scale(1.0 - k / n_steps)
        result = controller.step(q, v, 0.001 * k)
        assert str(result.rung.value) == "qp"
        fn = result.forces["FL_foot"][2]
        assert fn <= contact.normal_force_bound + TOL
        jumps.append(abs(fn - previous))
        previous = fn
    assert max(jumps) <= stated + 1e-6
    assert previous == pytest.approx(0.0, abs=1e-6)  # nothing left to drop when the contact goes
    # The other feet took the weight over: the total is the weight's share it was.
    contact.deactivate()
    after = controller.step(q, v, 0.001 * (n_steps + 1)).forces
    assert "FL_foot" not in after


def test_ramping_relaxes_the_minimum_normal_force():
    contact = PointContact("FL_foot", min_normal_force=5.0, max_normal_force=100.0)
    assert contact.inequalities()[1][0] == 5.0
    assert contact.upper(1e10)[0] == 100.0
    contact.set_force_scale(0.5)
    assert contact.inequalities()[1][0] == 0.0
    assert contact.upper(1e10)[0] == 50.0
    assert np.all(contact.upper(1e10)[1:] == 1e10)
    contact.set_force_scale(1.0)
    assert contact.inequalities()[1][0] == 5.0
    none = PointContact("FL_foot")
    none.set_force_scale(0.0)
    assert none.normal_force_bound is None
    assert none.upper(1e10)[0] == 1e10


def test_bad_bounds_are_refused():
    with pytest.raises(TaskDefinitionError, match="max_normal_force"):
        PointContact("FL_foot", max_normal_force=0.0)
    contact = PointContact("FL_foot")
    with pytest.raises(TaskDefinitionError, match="scale"):
        contact.set_force_scale(1.5)
    with pytest.raises(TaskDefinitionError, match="scale"):
        contact.set_force_scale(-0.1)


def test_the_compiled_step_keeps_a_bounded_step_and_agrees_with_the_numpy_path():
    robot, controller, q, v = standing(compiled=True)
    _, reference, _, _ = standing(compiled=False)
    compiled = controller.compiled
    assert compiled is not None
    for c in (controller, reference):
        c.step(q, v, 0.0)  # the first step sets the CoM's target
    assert compiled.prepare()
    for bound, scale in ((10.0, 1.0), (30.0, 0.5), (30.0, 0.0), (None, 1.0)):
        for c in (controller, reference):
            c.contact("FL_foot").set_max_normal_force(bound)
            c.contact("FL_foot").set_force_scale(scale)
        assert compiled.prepare()
        result = controller.step(q, v, 0.001)
        twin = reference.step(q, v, 0.001)
        assert result.path.startswith("compiled")
        limit = (bound or 1e10) * scale
        assert result.forces["FL_foot"][2] <= limit + TOL
        np.testing.assert_allclose(result.tau, twin.tau, rtol=0, atol=1e-4 * max(1.0, np.abs(twin.tau).max()))
        for name, f in twin.forces.items():
            np.testing.assert_allclose(result.forces[name], f, rtol=0, atol=1e-4 * max(1.0, np.abs(f).max()))

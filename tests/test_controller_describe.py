"""Every controller says what a log records of it (``describe``); the closed forms take a new stiffness in place."""

from __future__ import annotations

import numpy as np
import pytest

import wbc
from wbc import stacks
from wbc.baselines.jt_impedance import JTImpedance
from wbc.baselines.osc import ClosedFormOSC
from wbc.controller import Controller, parameters
from wbc.exceptions import TaskDefinitionError


def _reference(t):
    return np.array([0.45, 0.1, 0.5]), np.zeros(3), np.zeros(3)


@pytest.fixture(scope="module")
def panda():
    return wbc.panda()


def test_the_base_names_the_law_and_the_laws_add_their_gains(panda):
    class Zero(Controller):
        name = "zero"

        def compute(self, q, v, t):
            return np.zeros(self.robot.nv)

    assert Zero(panda).describe() == {"controller": "zero"}
    jt = JTImpedance(panda, _reference, stiffness=[100.0, 100.0, 400.0])
    assert jt.describe() == {"controller": "jt", "kp": [100.0, 100.0, 400.0], "kd": [20.0, 20.0, 40.0],
                             "posture_stiffness": 0.0}
    osc = ClosedFormOSC(panda, _reference, stiffness=900.0, damping_ratio=0.7)
    assert osc.describe() == {"controller": "osc-closed-form", "kp": 900.0, "kd": None, "damping_ratio": 0.7,
                              "posture_stiffness": 10.0}


def test_a_qp_controller_describes_its_first_cartesian_task_its_solver_and_its_posture(panda):
    osc = stacks.controller("osc", panda, _reference, stiffness=800.0)
    assert osc.describe() == parameters("osc", osc.gains, 1.0, osc.solver, np.full(panda.nv, 10.0))
    assert osc.describe()["kd"] is None
    impedance = stacks.controller("impedance", panda, _reference, stiffness=400.0)
    assert impedance.describe()["kd"] == [40.0, 40.0, 40.0] and "damping_ratio" not in impedance.describe()
    stand = stacks.controller("go2-stand")
    assert stand.describe() == {"controller": stand.name, "solver": stand.solver, "posture_stiffness": 0.0}


@pytest.mark.parametrize("law", [JTImpedance, ClosedFormOSC])
def test_set_stiffness_gives_the_torque_of_a_law_built_at_that_stiffness(panda, law):
    """The setter in place against a fresh law at the new stiffness, on a state off the target."""
    q = np.array(panda.home, dtype=float) + 0.05
    v = np.linspace(-0.2, 0.2, panda.nv)
    kept = law(panda, _reference, stiffness=1500.0)
    kept.set_stiffness([300.0, 500.0, 700.0])
    fresh = law(panda, _reference, stiffness=[300.0, 500.0, 700.0])
    np.testing.assert_allclose(kept(q, v, 0.0), fresh(q, v, 0.0), rtol=0, atol=1e-12)
    assert kept.describe() == fresh.describe()
    with pytest.raises(TaskDefinitionError, match="stiffness"):
        kept.set_stiffness(-1.0)

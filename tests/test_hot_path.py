"""The fast paths of the control step give the answers of the readable ones."""

from __future__ import annotations

import numpy as np

from wbc.apps.scenario import Scenario, run
from wbc.stacks import impedance_controller, osc_controller
from wbc.trajectory import Circle, Fixed


def test_proxsuite_equality_first_recovers_after_a_failed_step(robot):
    """A failed warm-started solve must not poison the next steps' starts.

    The circle's start is far from the home pose, so the first steps' QPs
    are infeasible; the equality-first attempt then has to succeed again
    (it never did for the impedance stack at Kp 1500 before the solver was
    set up afresh after a failure).
    """
    controller = impedance_controller(robot, Circle(), 1500.0, "proxsuite", second_opinion=None)
    controller.qp.closed_form_first = False  # make proxsuite solve the equality-first QP itself
    successes = []

    class Watch:
        def __init__(self, inner):
            self.inner = inner

        def __getattr__(self, name):
            return getattr(self.inner, name)

        def __call__(self, q, v, t):
            tau = self.inner(q, v, t)
            successes.append(self.inner.qp.info.equality_first)
            return tau

    run(robot, Watch(controller), Scenario(reference=Circle(), duration=0.5))
    assert not all(successes[:5]), "the first steps were expected to fail the equality-first QP"
    assert np.mean(successes[-200:]) > 0.9, (
        f"equality-first succeeded on {np.mean(successes[-200:]):.0%} of the last 200 steps"
    )


def test_closed_form_shortcut_gives_the_solvers_torque(robot, rng):
    ee = robot.frame(robot.ee_frame)
    for make in (osc_controller, impedance_controller):
        shortcut = 0
        for _ in range(20):
            q = robot.home + rng.normal(size=robot.nv) * 0.05
            v = rng.normal(size=robot.nv) * 0.05
            x = robot.compute_state(q, v, (ee,)).frame(ee).position
            target = Fixed(x + rng.normal(size=3) * 0.005)
            fast = make(robot, target, 1500.0, "daqp-native", second_opinion=None)
            slow = make(robot, target, 1500.0, "daqp-native", second_opinion=None)
            slow.qp.closed_form_first = False
            tau_fast, tau_slow = fast(q, v, 0.0), slow(q, v, 0.0)
            shortcut += fast.qp.info.closed_form
            assert not slow.qp.info.closed_form
            np.testing.assert_allclose(tau_fast, tau_slow, atol=1e-6)
        assert shortcut > 0, "no state left the limits inactive: the test compares nothing"

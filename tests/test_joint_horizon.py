"""A floating base's joint-position rows hold the joint in range over the whole horizon, not only at its end.

The rows bound each actuated joint's acceleration so that, held for the
horizon :math:`T`, the joint's parabola :math:`q + v t + \\ddot q t^2/2` stays
in range for every :math:`t \\in [0, T]`. A bound at :math:`t = T` alone lets a
joint moving toward its limit and braking peak past it inside the horizon
(the G1's frontal 100 N push left a range by 5.5 mm·rad that way). Checked
here against the parabola sampled densely, both implementations (the numpy
path's and the compiled kernel's) against each other, and end to end on the
frontal push.
"""

from __future__ import annotations

import numpy as np
import pytest
from test_contact_qp import legged

import wbc
from wbc.apps.balance import Scenario, run
from wbc.kernels.contact_rows import horizon_bounds

T = 0.05
SAMPLES = np.linspace(0.0, T, 2001)


def random_joints(rng, n=400):
    """Joints in range or just outside it, moving either way, some fast toward a limit."""
    q_low, q_up = -1.0, 1.5
    q = rng.uniform(q_low - 0.01, q_up + 0.01, n)
    near = rng.random(n) < 0.5  # half of them close to a limit, where the peak can fall inside the horizon
    q[near] = np.where(rng.random(near.sum()) < 0.5, q_low + rng.uniform(0, 0.05, near.sum()),
                       q_up - rng.uniform(0, 0.05, near.sum()))
    v = rng.normal(0.0, 3.0, n)
    return q_low, q_up, q, v


def peak(q, v, a):
    """Largest and smallest of q + v t + a t^2 / 2 over the horizon: sampled, and at the vertex if it falls inside."""
    times = SAMPLES if a == 0.0 or not 0.0 < -v / a < T else np.append(SAMPLES, -v / a)
    path = q + v * times + 0.5 * a * times**2
    return path.max(), path.min()


def test_at_either_bound_the_parabola_stays_in_range_and_touches_the_limit(rng):
    q_low, q_up, q, v = random_joints(rng)
    peaked = 0
    for qi, vi in zip(q, v, strict=True):
        lo, up = horizon_bounds(q_low, q_up, qi, vi, T)
        if not q_low <= qi <= q_up:
            continue  # outside the range: the rows ask for the fastest way back, checked below
        top, _ = peak(qi, vi, up)
        _, bottom = peak(qi, vi, lo)
        assert top <= q_up + 1e-12
        assert bottom >= q_low - 1e-12
        # Tight: at the bound the joint reaches its limit (at the horizon's end or at the parabola's peak) ...
        if qi + vi * T + 0.5 * up * T * T >= q_up - 1e-12 or vi > 0:
            assert top == pytest.approx(max(q_up, qi), abs=1e-6)
        # ... and a little more acceleration passes it.
        if vi > 0.0:
            assert peak(qi, vi, up + 1e-3 * (1.0 + abs(up)))[0] > q_up
        peaked += int(vi > 0.0 and 0.0 < q_up - qi < 0.5 * vi * T)
    assert peaked >= 20, "too few states whose peak falls inside the horizon"


def test_the_end_of_horizon_bound_alone_would_pass_the_limit():
    q_low, q_up, q, v = -1.0, 1.0, 0.99, 1.0  # 1 cm from the limit at 1 rad/s: 0.5 v T = 2.5 cm
    end_only = 2.0 * (q_up - q - v * T) / T**2
    assert peak(q, v, end_only)[0] > q_up + 1e-3
    _, up = horizon_bounds(q_low, q_up, q, v, T)
    assert up == pytest.approx(-v * v / (2.0 * (q_up - q)))
    assert peak(q, v, up)[0] == pytest.approx(q_up, abs=1e-9)


def test_outside_the_range_the_bound_drives_the_joint_back():
    q_low, q_up = -1.0, 1.0
    _, up = horizon_bounds(q_low, q_up, 1.01, 0.5, T)
    assert up < 0.0
    assert 1.01 + 0.5 * T + 0.5 * up * T * T <= q_up + 1e-12
    lo, _ = horizon_bounds(q_low, q_up, -1.01, -0.5, T)
    assert lo > 0.0
    assert -1.01 - 0.5 * T + 0.5 * lo * T * T >= q_low - 1e-12


def test_the_numpy_path_and_the_kernel_give_the_same_bounds(rng):
    robot = legged("g1")
    controller = wbc_controller(robot)
    form = controller.formulation
    for _ in range(20):
        qa = rng.uniform(robot.q_lower - 0.01, robot.q_upper + 0.01)
        va = rng.normal(0.0, 3.0, robot.na)
        low, up = form.joint_horizon_bounds(qa, va)
        kernel = np.array([horizon_bounds(robot.q_lower[i], robot.q_upper[i], qa[i], va[i], T) for i in range(robot.na)])
        np.testing.assert_allclose(low, kernel[:, 0], rtol=1e-13, atol=1e-12)
        np.testing.assert_allclose(up, kernel[:, 1], rtol=1e-13, atol=1e-12)


def wbc_controller(robot):
    controller = wbc.stacks.controller("g1-stand", robot=robot)  # the robot by keyword, as the docs write it
    assert type(controller) is wbc.QPController
    assert controller.joint_limit_horizon == T
    return controller


@pytest.mark.slow
def test_the_g1_keeps_its_joints_in_range_through_the_frontal_push():
    figures, _ = run(Scenario(robot="g1", duration=2.5, push_force=100.0, push_duration=0.1,
                              push_direction=(1.0, 0.0, 0.0), push_start=1.0))
    assert figures["fell"] is False
    assert figures["qp_failures"] == 0
    # 5.5e-3 rad with the end-of-horizon rows; what is left is the plant's discrete step and the torque tracking.
    assert figures["joint_limit_violation_rad"] < 1e-4

"""Raibert footholds with the capture-point term against hand computations, and their clipping."""

from __future__ import annotations

import math

import numpy as np
import pytest

from wbc import TaskDefinitionError
from wbc.locomotion import RaibertFoothold

HIP = np.array([0.19, 0.05, 0.30])
K = math.sqrt(0.30 / 9.81)  # the LIP capture-point gain for z_c = 0.3 m: 0.17489 s


def test_raibert_plus_capture_point_by_hand():
    planner = RaibertFoothold(com_height=0.30)
    assert planner.gain == pytest.approx(0.174874, abs=1e-6)
    p = planner(HIP, [0.5, 0.1, 0.02], [0.4, 0.0], stance_duration=0.25, ground_height=0.01)
    # v T/2 = (0.0625, 0.0125); k (v - v_cmd) = k (0.1, 0.1)
    np.testing.assert_allclose(p, [0.19 + 0.0625 + 0.1 * K, 0.05 + 0.0125 + 0.1 * K, 0.01])


def test_at_the_commanded_velocity_the_foot_lands_half_a_stance_ahead():
    p = RaibertFoothold(com_height=0.3)(HIP, [0.6, 0.0], [0.6, 0.0], stance_duration=0.3)
    np.testing.assert_allclose(p, [0.19 + 0.09, 0.05, 0.0])


def test_yaw_rate_term_is_the_hip_velocity_of_the_turn():
    base = np.array([0.0, 0.0, 0.3])
    p = RaibertFoothold(com_height=0.3, gain=0.0)(
        HIP, [0.5, 0.0], [0.5, 0.0], stance_duration=0.2, yaw_rate=1.0, base_position=base
    )
    # hip velocity = v + psi_dot z x (0.19, 0.05) = (0.5 - 0.05, 0.19)
    np.testing.assert_allclose(p, [0.19 + 0.45 * 0.1, 0.05 + 0.19 * 0.1, 0.0])


def test_time_to_touchdown_predicts_the_hip():
    p = RaibertFoothold(com_height=0.3, gain=0.0)(HIP, [0.5, 0.0], [0.5, 0.0], 0.2, time_to_touchdown=0.1)
    np.testing.assert_allclose(p, [0.19 + 0.05 + 0.05, 0.05, 0.0])


def test_reach_clip_keeps_the_direction():
    planner = RaibertFoothold(com_height=0.3, reach=0.05)
    p = planner(HIP, [0.5, 0.1], [0.4, 0.0], stance_duration=0.25)
    raw = np.array([0.0625 + 0.1 * K, 0.0125 + 0.1 * K])
    np.testing.assert_allclose(p[:2] - HIP[:2], 0.05 * raw / np.linalg.norm(raw))


def test_friction_clip_keeps_the_leg_force_in_the_cone():
    planner = RaibertFoothold(com_height=0.3, friction=0.5, friction_margin=0.8)
    p = planner(HIP, [2.0, 0.0], [0.0, 0.0], stance_duration=0.3, ground_height=0.05)
    h = 0.30 - 0.05
    assert planner.radius(h) == pytest.approx(0.8 * 0.5 * h)
    np.testing.assert_allclose(p, [0.19 + 0.8 * 0.5 * h, 0.05, 0.05])
    leg = HIP - p  # the leg's force acts along it
    assert np.linalg.norm(leg[:2]) <= 0.5 * leg[2] + 1e-12
    assert planner.radius(-0.1) == 0.0  # a hip below the ground: the foot under it


def test_several_feet_at_once_match_one_at_a_time(rng):
    planner = RaibertFoothold(com_height=0.28, reach=0.12, friction=0.6)
    hips = np.column_stack([rng.uniform(-0.2, 0.2, (4, 2)), rng.uniform(0.2, 0.35, 4)])
    base = np.array([0.01, -0.02, 0.3])
    args = ([0.7, -0.2], [0.3, 0.1], 0.25)
    together = planner(hips, *args, yaw_rate=0.8, base_position=base)
    for hip, p in zip(hips, together, strict=True):
        np.testing.assert_allclose(p, planner(hip, *args, yaw_rate=0.8, base_position=base))
        assert np.linalg.norm(p[:2] - hip[:2]) <= planner.radius(hip[2]) + 1e-12


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"com_height": 0.0}, "com_height must be > 0, got 0"),
        ({"com_height": 0.3, "gain": -0.1}, "gain must be >= 0, got -0.1"),
        ({"com_height": 0.3, "reach": 0.0}, "reach must be > 0, got 0"),
        ({"com_height": 0.3, "friction": -1.0}, "friction must be > 0, got -1"),
        ({"com_height": 0.3, "friction_margin": 1.5}, "friction_margin must be <= 1, got 1.5"),
        ({"com_height": 0.3, "gravity": float("nan")}, "gravity must be finite, got nan"),
    ],
)
def test_errors(kwargs, message):
    with pytest.raises(TaskDefinitionError) as excinfo:
        RaibertFoothold(**kwargs)
    assert message in str(excinfo.value)


def test_the_float_foothold_is_numpys_and_many_hips_are_each_one(rng):
    """The foothold in floats against the formula on numpy's arrays; (n, 3) hips give each hip's foothold."""
    from wbc.locomotion import RaibertFoothold

    for _ in range(200):
        hip = np.array([*rng.uniform(-1.0, 1.0, 2), rng.uniform(0.2, 0.4)])
        velocity, command = rng.uniform(-0.6, 0.6, 3), rng.uniform(-0.6, 0.6, 2)
        base, yaw_rate = hip + np.array([*rng.uniform(-0.3, 0.3, 2), 0.0]), float(rng.uniform(-1.5, 1.5))
        stance_duration, ahead = float(rng.uniform(0.1, 0.5)), float(rng.uniform(0.0, 0.2))
        raibert = RaibertFoothold(com_height=0.3, reach=0.12, friction=0.6)
        r = hip[:2] - base[:2]
        hv = velocity[:2] + yaw_rate * np.array([-r[1], r[0]])
        offset = hv * (0.5 * stance_duration) + raibert.gain * (velocity[:2] - command)
        radius = min(0.12, 0.8 * 0.6 * hip[2])
        norm = np.sqrt(offset @ offset)
        expected = hip[:2] + hv * ahead + offset * (radius / norm if norm > radius else 1.0)
        got = raibert(hip, velocity, command, stance_duration, yaw_rate=yaw_rate, base_position=base,
                      time_to_touchdown=ahead)
        np.testing.assert_allclose(got[:2], expected, rtol=0, atol=1e-15)
        assert got[2] == 0.0
        many = raibert(np.array([hip, hip + 0.1]), velocity, command, stance_duration, yaw_rate=yaw_rate,
                       base_position=base, time_to_touchdown=ahead)
        np.testing.assert_array_equal(many[0], got)
        np.testing.assert_array_equal(many[1], raibert(hip + 0.1, velocity, command, stance_duration,
                                                       yaw_rate=yaw_rate, base_position=base,
                                                       time_to_touchdown=ahead))

"""wbc.estimation.LegOdometry against MuJoCo's true base state: a trotting Go2 and a pushed G1, on a biased, noisy IMU.

The accelerometer is made from MuJoCo's truth (the base's world acceleration between steps,
less gravity, in the base's axes) plus a bias and white noise; the gyro and the orientation
are MuJoCo's. Integrating that accelerometer alone drifts (checked: the legs are what holds the
estimate), the filter with the stance legs must not.
"""

from __future__ import annotations

from functools import cache

import numpy as np
import pytest

from wbc import go2
from wbc.apps.balance import LeggedSim, Push
from wbc.apps.runner import Hook, Runner
from wbc.apps.walk import GAIT_START_S, GAITS, Measurements, WalkerDriver
from wbc.contacts import foot_contacts
from wbc.estimation import LegOdometry
from wbc.exceptions import TaskDefinitionError
from wbc.robots.legged import g1, stance
from wbc.stacks import controller
from wbc.walker import Walker

GRAVITY = np.array([0.0, 0.0, -9.81])
BIAS = np.array([0.2, -0.2, 0.1])  # m/s², an uncalibrated accelerometer
NOISE = 0.5  # m/s², its white noise


class Imu(Hook):
    """Feeds the estimator each step from MuJoCo's state: orientation, gyro, a biased noisy accelerometer."""

    def __init__(self, robot, estimator, stance_of, legs=True):
        self.robot, self.estimator, self.stance_of, self.legs = robot, estimator, stance_of, legs
        self.rng = np.random.default_rng(0)
        self.previous = None
        self.truth, self.estimate = [], []

    def after(self, runner, k, t, q, v, tau, compute_us):
        R = self.robot.base_rotation(q)
        velocity = R @ v[:3]
        if self.previous is None:
            self.estimator.start(q, v)
        else:
            acceleration = (velocity - self.previous) / self.robot.dt
            f = R.T @ (acceleration - GRAVITY) + BIAS + NOISE * self.rng.standard_normal(3)
            flags = self.stance_of() if self.legs else [False] * self.estimator.n
            self.estimator.update(self.robot.dt, q[3:7], v[3:6], f, q[7:], v[6:], flags)
            self.truth.append(np.concatenate([q[:3], velocity]))
            self.estimate.append(np.concatenate([self.estimator.position, self.estimator.velocity]))
        self.previous = velocity

    def errors(self):
        d = np.array(self.estimate) - np.array(self.truth)
        return float(np.sqrt(np.mean(d[:, 3:] ** 2))), float(np.max(np.abs(d[:, :3])))


@cache
def trot(legs):
    robot = go2()
    walker = Walker(robot, GAITS["trot"](), start=GAIT_START_S)
    walker.set_command(0.5, 0.0, 0.0)
    measurements = Measurements(robot, [c.offset for c in walker.contacts])
    imu = Imu(robot, LegOdometry(robot, walker.contacts), lambda: list(measurements.normal > 10.0), legs)
    Runner(robot, WalkerDriver(walker, measurements), [measurements, imu], sim=LeggedSim(robot)).run(2000)
    return imu


def test_a_trotting_go2s_velocity_is_estimated_from_its_legs():
    velocity_rms, position_max = trot(True).errors()
    print(f"go2 trot: velocity {velocity_rms * 100:.1f} cm/s rms, position {position_max * 1e3:.1f} mm")  # with -s
    assert velocity_rms < 0.03, f"velocity {velocity_rms:.3f} m/s rms off MuJoCo's"
    assert position_max < 0.02, f"position {position_max:.3f} m off"


def test_without_the_legs_the_same_imu_drifts():
    """The oracle's teeth: the accelerometer alone (every foot flagged in swing) is far off, so the legs are what works."""
    velocity_rms, _ = trot(False).errors()
    print(f"go2 trot, the IMU alone: velocity {velocity_rms * 100:.1f} cm/s rms")  # shown with -s
    assert velocity_rms > 0.1, f"the IMU alone gave {velocity_rms:.3f} m/s rms: the check above proves nothing"


@pytest.mark.parametrize("force", [0.0, 100.0])
def test_a_pushed_g1_standing_on_its_soles(force):
    robot = g1()
    ctl = controller("g1-stand", robot)
    contacts = foot_contacts(robot)
    imu = Imu(robot, LegOdometry(robot, contacts), lambda: [True, True])
    push = Push(np.array([0.0, force, 0.0]), robot.base_frame, 0.5, 0.1)
    Runner(robot, ctl, [push, imu], sim=LeggedSim(robot)).run(1500)
    velocity_rms, position_max = imu.errors()
    print(f"g1 {force:g} N: velocity {velocity_rms * 100:.1f} cm/s rms, position {position_max * 1e3:.1f} mm")  # -s
    assert velocity_rms < 0.03, f"velocity {velocity_rms:.3f} m/s rms off MuJoCo's"
    assert position_max < 0.01, f"position {position_max:.3f} m off"


def test_standing_still_it_stays_put():
    """No motion: the legs say the base is still whatever the accelerometer's bias says."""
    robot = go2()
    q, v = stance(robot), np.zeros(robot.nv)
    estimator = LegOdometry(robot, foot_contacts(robot))
    estimator.start(q, v)
    for _ in range(2000):
        estimator.update(robot.dt, q[3:7], np.zeros(3), -GRAVITY + BIAS, q[7:], v[6:], [True] * 4)
    q_hat, v_hat = estimator.state()
    assert np.max(np.abs(v_hat)) < 0.01
    assert np.max(np.abs(q_hat - q)) < 0.005


def test_bad_input_is_named():
    robot = go2()
    estimator = LegOdometry(robot, foot_contacts(robot))
    q = stance(robot)
    args = (robot.dt, q[3:7], np.zeros(3), -GRAVITY, q[7:], np.zeros(robot.na), [True] * 4)
    with pytest.raises(TaskDefinitionError, match="before start"):
        estimator.update(*args)
    estimator.start(q, np.zeros(robot.nv))
    with pytest.raises(TaskDefinitionError, match="quaternion"):
        estimator.update(robot.dt, 2.0 * q[3:7], *args[2:])
    with pytest.raises(TaskDefinitionError, match="stance"):
        estimator.update(*args[:-1], [True] * 3)
    with pytest.raises(TaskDefinitionError, match="accelerometer_noise"):
        LegOdometry(robot, foot_contacts(robot), accelerometer_noise=0.0)
    from wbc import panda

    with pytest.raises(TaskDefinitionError, match="fixed"):
        LegOdometry(panda(), foot_contacts(robot))

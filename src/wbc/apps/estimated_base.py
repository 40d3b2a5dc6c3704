r"""The controller fed the leg odometry's base estimate instead of MuJoCo's true base state (``--estimator``).

A real robot does not measure its base's position and linear velocity.
:class:`EstimatedBase` stands between the runner and the controller, as a
driver and a hook at once: each step it gives :class:`wbc.estimation.LegOdometry`
what a robot has (the IMU's orientation and gyro as the controller reads
them, an accelerometer, the joints, each foot's contact from its measured
normal force) and hands the controller the filter's state
(:meth:`~wbc.estimation.LegOdometry.state`): the base's estimated position
and velocity, the rest as read. The accelerometer reads the true base
acceleration (the difference of MuJoCo's base velocity over one step) less
gravity, in the base's axes, with white noise of :data:`ACCELEROMETER_NOISE`.
A foot is in stance for the filter when MuJoCo's normal force on it over the
last step was above :data:`STANCE_FORCE_SHARE` of the robot's weight.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np

from wbc.apps.runner import Hook
from wbc.contacts import foot_contacts
from wbc.controller import Controller
from wbc.estimation import LegOdometry

if TYPE_CHECKING:
    from wbc.apps.runner import Runner
    from wbc.robot import Robot

#: The accelerometer's white noise [m/s²] (the filter's own assumption).
ACCELEROMETER_NOISE = 0.5
#: A foot carrying more than this share of the weight is in stance for the filter [-].
STANCE_FORCE_SHARE = 0.05
#: Gravity in the world [m/s²].
GRAVITY = np.array([0.0, 0.0, -9.81])


class Readings(Hook):
    """What the estimator is given from the plant each step: the true base acceleration, each foot's contact.

    Also the truth and the estimate per step, for :meth:`errors`.
    """

    def __init__(self, robot: Robot) -> None:
        self.robot = robot
        self.threshold = STANCE_FORCE_SHARE * robot.mass * 9.81
        self.stance = np.ones(len(robot.feet), dtype=bool)
        self.velocity: np.ndarray | None = None  # the true base velocity, world axes, of the last step [m/s]
        self.acceleration = np.zeros(3)
        self.truth: list[np.ndarray] = []  # per step: true position, velocity (world) [m, m/s]
        self.estimate: list[np.ndarray] = []

    def before(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray) -> None:
        """The true base acceleration over the last step, for the accelerometer."""
        velocity = self.robot.base_rotation(q) @ v[:3]
        if self.velocity is not None:
            self.acceleration = (velocity - self.velocity) / self.robot.dt
        self.velocity = velocity
        self.truth.append(np.concatenate([q[:3], velocity]))

    def after(self, runner: Runner, k: int, t: float, q: np.ndarray, v: np.ndarray, tau: np.ndarray,
              compute_us: float) -> None:
        """Each foot's contact from MuJoCo's normal force of the step just taken."""
        self.stance = runner.sim.foot_forces()[:, 2] > self.threshold

    def errors(self) -> dict[str, float]:
        """The estimate against the truth over the run: velocity rms [m/s], position largest [m] (the JSON's)."""
        n = min(len(self.truth), len(self.estimate))
        if not n:
            return {"estimate_velocity_err_rms_mps": 0.0, "estimate_position_err_max_m": 0.0}
        d = np.array(self.estimate[:n]) - np.array(self.truth[:n])
        return {"estimate_velocity_err_rms_mps": float(np.sqrt(np.mean(np.sum(d[:, 3:] ** 2, axis=1)))),
                "estimate_position_err_max_m": float(np.max(np.linalg.norm(d[:, :3], axis=1)))}


class EstimatedBase:
    """A controller (or driver) fed the leg odometry's base estimate; its :attr:`readings` go in the runner's hooks.

    Args:
        controller: A :class:`wbc.Controller` or a driver (``reset``, ``start``, ``driver(q, v, t)``); the
            state it is called with is what the sensors read (:class:`wbc.apps.faults.FaultySensors`'s,
            when wrapped in it).
        robot: The floating-base robot.
        seed: The accelerometer noise's seed.
    """

    def __init__(self, controller: Any, robot: Robot, seed: int = 0) -> None:
        self.inner, self.robot = controller, robot
        self._step = controller.step if isinstance(controller, Controller) else controller
        self.odometry = LegOdometry(robot, foot_contacts(robot))
        self.rng = np.random.default_rng(seed)
        self.readings = Readings(robot)

    def reset(self) -> None:
        """Reset the controller."""
        self.inner.reset()

    def start(self, q: np.ndarray, v: np.ndarray) -> None:
        """Start the filter and the controller where the robot was put down (at rest, known)."""
        self.odometry.start(q, v)
        self.inner.start(q, v)

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> Any:
        """The controller's step on the estimate (the first step's is the known start)."""
        r = self.readings
        if len(r.truth) > 1:
            R = self.robot.base_rotation(q)
            f = R.T @ (r.acceleration - GRAVITY) + self.rng.normal(0.0, ACCELEROMETER_NOISE, 3)
            self.odometry.update(self.robot.dt, q[3:7], v[3:6], f, q[7:], v[6:], list(r.stance))
        q_est, v_est = self.odometry.state()
        r.estimate.append(np.concatenate([self.odometry.position, self.odometry.velocity]))
        return self._step(q_est, v_est, t)

    def __getattr__(self, name: str) -> Any:
        """Anything else is the controller's."""
        return getattr(self.inner, name)

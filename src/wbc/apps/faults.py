r"""Plant faults and model error for the legged runs: what a real robot adds to a clean simulation.

A :class:`Faults` value names them; :meth:`Faults.apply` puts them on one
run of the loop (:class:`wbc.apps.runner.Runner`) in three places:

* **sensors** (:class:`FaultySensors`, wrapping the controller: the hooks and
  the logs still see the truth): each joint's encoder reads
  :math:`q + b + n_q`, :math:`\dot q + n_{\dot q}` with white noise
  :math:`n \sim \mathcal N(0, \sigma^2)` and a bias :math:`b` per joint
  drawn once, uniform in :math:`\pm` ``encoder_bias``; the base's state
  (IMU-like) is ``base_delay`` steps old, its orientation turned by a random
  rotation vector of standard deviation ``base_noise[0]`` per axis, its
  angular and linear velocity given white noise of ``base_noise[1]`` and
  ``base_noise[2]``;
* **actuators** (:class:`FaultyActuators`, the last hook's
  :meth:`~wbc.apps.runner.Hook.command`): the torque the controller
  commanded at step :math:`k` reaches the motors at step
  :math:`k + d` (``control_delay``; the first command fills the queue), each
  motor then tracks it through a first-order lag of time constant
  :math:`\tau_m` (``motor_tau``), discretised exactly,
  :math:`y_{k+1} = y_k + (1 - e^{-\Delta t / \tau_m})(u_k - y_k)`, and
  applies ``torque_gain`` times it;
* **the plant's model** (:func:`plant_model`, a copy of the robot's MuJoCo
  model; the controller's Pinocchio model is not touched, so it does not
  know): a point ``payload`` [kg] on the base at ``payload_offset`` (base
  frame) [m], merged into the base body's mass, centre of mass and inertia
  (parallel axes); every geom's sliding friction capped at ``floor_mu``
  (MuJoCo takes the larger of two geoms' friction, so the floor alone would
  not do), the floor's set to it.

With ``estimator`` the controller is fed, instead of the base's position and
linear velocity it reads, the leg odometry's estimate from the IMU and the
stance legs (:class:`wbc.apps.estimated_base.EstimatedBase`, on the sensors'
readings when they are faulty too).
"""

from __future__ import annotations

import copy
import math
from collections import deque
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import mujoco
import numpy as np
import pinocchio as pin

from wbc.apps.runner import Hook
from wbc.controller import Controller
from wbc.exceptions import TaskDefinitionError

if TYPE_CHECKING:
    from wbc.apps.runner import Runner
    from wbc.robot import Robot

#: The largest delay in steps a fault may ask (a second at 1 kHz).
MAX_DELAY_STEPS = 1000


def _nonnegative(name: str, value: Any) -> float:
    try:
        x = float(value)
    except (TypeError, ValueError):
        msg = f"{name} must be a number, got {value!r}"
        raise TaskDefinitionError(msg) from None
    if not (math.isfinite(x) and x >= 0.0):
        msg = f"{name} must be finite and >= 0, got {value!r}"
        raise TaskDefinitionError(msg)
    return x


def _steps(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or not 0 <= value <= MAX_DELAY_STEPS:
        msg = f"{name} must be a whole number of control steps in [0, {MAX_DELAY_STEPS}], got {value!r}"
        raise TaskDefinitionError(msg)
    return int(value)


@dataclass(frozen=True)
class Faults:
    """The faults of one run; every default is no fault.

    Attributes:
        encoder_noise: White noise of the joints' encoders: position [rad], velocity [rad/s] (standard deviations).
        encoder_bias: Each joint's position bias, drawn once uniform in ``±encoder_bias`` [rad].
        base_noise: White noise of the base state: orientation (rotation vector, per axis) [rad], angular
            velocity [rad/s], linear velocity [m/s] (standard deviations).
        base_delay: Age of the base state the controller is given [control steps].
        control_delay: Steps between the controller's torque and the motors' [control steps].
        torque_gain: The motors apply this times the torque they track [-], > 0.
        motor_tau: The motors' first-order time constant [s] (0: none).
        payload: A mass on the base the controller's model does not have [kg].
        payload_offset: Where on the base, base frame, shape ``(3,)`` [m].
        floor_mu: The floor's friction coefficient [-], ``None`` for the model's (the QP's mu is 0.6).
        seed: The noise's seed.
        estimator: Feed the controller the leg odometry's base estimate
            (:class:`wbc.apps.estimated_base.EstimatedBase`) instead of the base position and velocity read.
    """

    encoder_noise: tuple[float, float] = (0.0, 0.0)
    encoder_bias: float = 0.0
    base_noise: tuple[float, float, float] = (0.0, 0.0, 0.0)
    base_delay: int = 0
    control_delay: int = 0
    torque_gain: float = 1.0
    motor_tau: float = 0.0
    payload: float = 0.0
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    floor_mu: float | None = None
    seed: int = 0
    estimator: bool = False

    def __post_init__(self) -> None:
        """Check every field (a one-line error naming it)."""
        if len(self.encoder_noise) != 2 or len(self.base_noise) != 3 or len(self.payload_offset) != 3:
            msg = (f"encoder_noise takes 2 numbers, base_noise 3 and payload_offset 3; got {self.encoder_noise!r}, "
                   f"{self.base_noise!r}, {self.payload_offset!r}")
            raise TaskDefinitionError(msg)
        for i, x in enumerate(self.encoder_noise):
            _nonnegative(f"encoder_noise[{i}]", x)
        for i, x in enumerate(self.base_noise):
            _nonnegative(f"base_noise[{i}]", x)
        _nonnegative("encoder_bias", self.encoder_bias)
        _steps("base_delay", self.base_delay)
        _steps("control_delay", self.control_delay)
        if not _nonnegative("torque_gain", self.torque_gain) > 0.0:
            msg = f"torque_gain must be > 0, got {self.torque_gain!r}"
            raise TaskDefinitionError(msg)
        _nonnegative("motor_tau", self.motor_tau)
        _nonnegative("payload", self.payload)
        for x in self.payload_offset:
            if not math.isfinite(float(x)):
                msg = f"payload_offset must be finite [m], got {self.payload_offset!r}"
                raise TaskDefinitionError(msg)
        if self.floor_mu is not None and not _nonnegative("floor_mu", self.floor_mu) > 0.0:
            msg = f"floor_mu must be > 0, got {self.floor_mu!r}"
            raise TaskDefinitionError(msg)
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            msg = f"seed must be an integer >= 0, got {self.seed!r}"
            raise TaskDefinitionError(msg)

    @property
    def sensing(self) -> bool:
        """Whether any sensor fault is set."""
        return any(x > 0.0 for x in (*self.encoder_noise, *self.base_noise, self.encoder_bias)) or self.base_delay > 0

    @property
    def changed(self) -> bool:
        """Whether the faults change anything (a fault set, or the estimator)."""
        return self.sensing or self.actuating or self.modelling or self.estimator

    @property
    def actuating(self) -> bool:
        """Whether any actuator fault is set."""
        return self.control_delay > 0 or self.torque_gain != 1.0 or self.motor_tau > 0.0

    @property
    def modelling(self) -> bool:
        """Whether the plant's model differs from the robot's."""
        return self.payload > 0.0 or self.floor_mu is not None

    def as_dict(self) -> dict[str, Any]:
        """The faults as the JSON's ``faults``."""
        out = asdict(self)
        return {k: list(v) if isinstance(v, tuple) else v for k, v in out.items()}

    def apply(self, robot: Robot, controller: Any, hooks: list[Hook],
              q0: np.ndarray | None = None) -> tuple[Any, list[Hook], Any]:
        """The run's controller, hooks and plant with the faults on (each unchanged where none is set).

        ``q0``: the plant's start configuration (``None``: the robot's stance).

        Returns:
            ``(controller, hooks, sim)``: for :class:`wbc.apps.runner.Runner`'s ``controller``, ``hooks``
            and ``sim``.
        """
        from wbc.apps.sim import MujocoSim

        rng = np.random.default_rng(self.seed)
        sim = MujocoSim(robot, q0, model=plant_model(robot, self)) if self.modelling else MujocoSim(robot, q0)
        if self.estimator:
            from wbc.apps.estimated_base import EstimatedBase

            controller = EstimatedBase(controller, robot, seed=self.seed + 1)
            hooks = [controller.readings, *hooks]
        if self.sensing:
            controller = FaultySensors(controller, robot, self, rng)
        if self.actuating:
            hooks = [*hooks, FaultyActuators(self, sim.timestep)]
        return controller, hooks, sim

    def report(self, hooks: list[Any]) -> dict[str, Any]:
        """The JSON's ``faults`` and, with the estimator, its errors against the truth (the run's ``hooks``)."""
        from wbc.apps.estimated_base import Readings

        out: dict[str, Any] = {"faults": self.as_dict()}
        for hook in hooks:
            if isinstance(hook, Readings):
                out.update(hook.errors())
        return out


class FaultySensors:
    """A controller fed the encoders' and the base's readings instead of the truth (a runner's driver).

    Args:
        controller: A :class:`wbc.Controller` or a driver (``reset``, ``start``, ``driver(q, v, t)``).
        robot: The floating-base robot.
        faults: The noise, bias and delay.
        rng: The noise's generator.
    """

    def __init__(self, controller: Any, robot: Robot, faults: Faults, rng: np.random.Generator) -> None:
        self.inner, self.robot, self.faults, self.rng = controller, robot, faults, rng
        self._step = controller.step if isinstance(controller, Controller) else controller
        na = robot.nv - 6
        self.bias = rng.uniform(-faults.encoder_bias, faults.encoder_bias, na) if faults.encoder_bias else np.zeros(na)
        self.history: deque[tuple[np.ndarray, np.ndarray]] = deque(maxlen=faults.base_delay + 1)

    def reset(self) -> None:
        """Reset the controller and forget the base's history."""
        self.inner.reset()
        self.history.clear()

    def start(self, q: np.ndarray, v: np.ndarray) -> None:
        """Start the controller on the true state (the robot starts at rest where it is)."""
        self.inner.start(q, v)

    def measure(self, q: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The readings of the true ``(q, v)`` (Pinocchio's coordinates), copies."""
        f, rng = self.faults, self.rng
        q, v = np.array(q, dtype=float), np.array(v, dtype=float)
        self.history.append((q[:7].copy(), v[:6].copy()))
        base_q, base_v = self.history[0]  # base_delay steps old once the history is full
        q[:7], v[:6] = base_q, base_v
        sq, sv = f.encoder_noise
        na = q.size - 7
        q[7:] += self.bias + (rng.normal(0.0, sq, na) if sq else 0.0)
        if sv:
            v[6:] += rng.normal(0.0, sv, na)
        so, sw, sl = f.base_noise
        if so:
            turned = pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix() @ pin.exp3(rng.normal(0.0, so, 3))
            quat = pin.Quaternion(turned)
            q[3:7] = [quat.x, quat.y, quat.z, quat.w]
        if sl:
            v[:3] += rng.normal(0.0, sl, 3)
        if sw:
            v[3:6] += rng.normal(0.0, sw, 3)
        return q, v

    def __call__(self, q: np.ndarray, v: np.ndarray, t: float) -> Any:
        """The controller's step on the readings: its :class:`wbc.StepResult` or torque."""
        return self._step(*self.measure(q, v), t)

    def __getattr__(self, name: str) -> Any:
        """Anything else is the controller's (its forces, its last state, ...)."""
        return getattr(self.inner, name)


class FaultyActuators(Hook):
    """The motors between the controller and the plant: a delay of steps, a first-order lag, a gain.

    Args:
        faults: ``control_delay``, ``motor_tau``, ``torque_gain``.
        dt: The control period [s].
    """

    def __init__(self, faults: Faults, dt: float) -> None:
        self.delay, self.gain = faults.control_delay, faults.torque_gain
        self.alpha = 1.0 - math.exp(-dt / faults.motor_tau) if faults.motor_tau > 0.0 else 1.0
        self.queue: deque[np.ndarray] = deque()
        self.tracked: np.ndarray | None = None

    def command(self, runner: Runner, k: int, t: float, tau: np.ndarray) -> np.ndarray:
        """The torque the motors apply at this step [N·m]."""
        tau = np.array(tau, dtype=float)
        if not self.queue:  # the first command fills the delay
            self.queue.extend(tau.copy() for _ in range(self.delay))
        self.queue.append(tau)
        due = self.queue.popleft()
        if self.tracked is None:
            self.tracked = due.copy()
        else:
            self.tracked = self.tracked + self.alpha * (due - self.tracked)
        return self.gain * self.tracked


def plant_model(robot: Robot, faults: Faults) -> mujoco.MjModel:
    """A copy of the robot's MuJoCo model with the payload merged into the base and the floor's friction."""
    model = copy.copy(robot.mj_model)
    if faults.payload > 0.0:
        body = model.body(robot.base_frame).id
        mass, m = float(model.body_mass[body]), faults.payload
        com, point = model.body_ipos[body].copy(), np.array(faults.payload_offset, dtype=float)
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, model.body_iquat[body])
        R = R.reshape(3, 3)
        total = mass + m
        merged = (mass * com + m * point) / total
        d1, d2 = com - merged, point - merged
        eye = np.eye(3)
        inertia = (R @ np.diag(model.body_inertia[body]) @ R.T + mass * (d1 @ d1 * eye - np.outer(d1, d1))
                   + m * (d2 @ d2 * eye - np.outer(d2, d2)))
        values, vectors = np.linalg.eigh(inertia)
        if np.linalg.det(vectors) < 0.0:
            vectors[:, 0] = -vectors[:, 0]
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(quat, vectors.reshape(-1))
        model.body_mass[body] = total
        model.body_ipos[body] = merged
        model.body_iquat[body] = quat
        model.body_inertia[body] = values
    if faults.floor_mu is not None:
        model.geom_friction[:, 0] = np.minimum(model.geom_friction[:, 0], faults.floor_mu)
        floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        if floor >= 0:
            model.geom_friction[floor, 0] = faults.floor_mu
    data = mujoco.MjData(model)
    mujoco.mj_setConst(model, data)  # the masses' derived constants
    return model

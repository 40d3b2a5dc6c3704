"""The centre of mass of a floating-base robot, held with a spring-damper in newtons (:mod:`wbc.contact_qp`)."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import nonnegative_vector, scalar, vector
from wbc.objective import Residual
from wbc.spec import (
    COM,
    COM_ACCELERATION,
    COM_DAMPING,
    COM_INTEGRAL,
    COM_INTEGRAL_LIMIT,
    COM_INTEGRATOR,
    COM_MASS,
    COM_PARAMS,
    COM_STIFFNESS,
    COM_TARGET,
    COM_VELOCITY,
    WEIGHT,
    TaskSpec,
)
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from wbc.floating_state import FloatingState
    from wbc.robot import Robot

__all__ = ["CoMTask"]


class CoMTask(Task):
    r"""The centre of mass follows a target with a spring-damper in newtons.

    An integral term :math:`K_i \int (c_d - c)\,dt` (``integral``, N/(m·s),
    clamped to ``integral_limit`` newtons per axis) removes the steady error a
    constant unmodelled force leaves (MuJoCo's feet touch the floor on small
    patches, which carry moments the point contacts do not model).

    Args:
        robot: The floating-base robot.
        stiffness: :math:`K`, scalar or ``(3,)`` [N/m].
        damping: :math:`D` [N·s/m]; default :math:`2\sqrt{K m}` (critical for the robot's mass).
        target: The target position [m]; default where the centre of mass is at the first step.
        integral: :math:`K_i` [N/(m·s)], >= 0; 0 for none.
        integral_limit: The integral force's bound per axis [N]; default 5 % of the weight.
    """

    volatile_attributes = frozenset({"wrench", "revision", "_integrator"})

    def __init__(self, robot: Robot, stiffness: Any = 2000.0, damping: Any = None, target: Any = None,
                 integral: float = 0.0, integral_limit: float | None = None) -> None:
        super().__init__()
        self.integral = scalar("integral", integral, minimum=0.0)
        self.integral_limit = (
            0.05 * robot.mass * 9.81 if integral_limit is None else scalar("integral_limit", integral_limit, minimum=0.0)
        )
        #: The integral force (3) and the time of the last step (NaN: none yet), in one array the
        #: compiled step updates in place (:meth:`keep_integrator_in`).
        self._integrator = np.array([0.0, 0.0, 0.0, math.nan])
        self.mass = robot.mass
        self.stiffness = nonnegative_vector("stiffness", stiffness, 3)
        self.damping = (
            2.0 * np.sqrt(self.stiffness * self.mass) if damping is None else nonnegative_vector("damping", damping, 3)
        )
        self.target: np.ndarray | None = None if target is None else vector("target", target, 3)
        self.target_velocity = np.zeros(3)
        self.target_acceleration = np.zeros(3)

    def set_target(self, position: Any, velocity: Any = None, acceleration: Any = None) -> None:
        """Hold the centre of mass at ``position`` [m] (with a velocity and acceleration, default zero)."""
        self.target = vector("position", position, 3)
        self.target_velocity = np.zeros(3) if velocity is None else vector("velocity", velocity, 3)
        self.target_acceleration = np.zeros(3) if acceleration is None else vector("acceleration", acceleration, 3)

    @property
    def integral_force(self) -> np.ndarray:
        """The integral term's force now [N] (a copy)."""
        return self._integrator[:3].copy()

    def keep_integrator_in(self, out: np.ndarray) -> None:
        """Keep the integrator (integral force xyz, last step's time or NaN) in ``out`` (4 floats) from now on.

        The compiled step (:mod:`wbc.compiled_contact`) updates it there; the numpy path reads the same numbers.
        """
        out[:] = self._integrator
        self._integrator = out

    def compiled_spec(self) -> TaskSpec:
        """Three rows on the centre of mass (:mod:`wbc.spec`, ``COM_*``)."""
        return TaskSpec(COM, -1, 0, 3, COM_PARAMS)

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write weight, gains, target, mass and the integral's gain and bound into ``out`` (``COM_*``)."""
        out[WEIGHT] = self.weight
        out[COM_STIFFNESS : COM_STIFFNESS + 3] = self.stiffness
        out[COM_DAMPING : COM_DAMPING + 3] = self.damping
        out[COM_TARGET : COM_TARGET + 3] = self.target
        out[COM_VELOCITY : COM_VELOCITY + 3] = self.target_velocity
        out[COM_ACCELERATION : COM_ACCELERATION + 3] = self.target_acceleration
        out[COM_MASS] = self.mass
        out[COM_INTEGRAL] = self.integral
        out[COM_INTEGRAL_LIMIT] = self.integral_limit

    def bind_compiled_row(self, out: np.ndarray) -> None:
        """Keep the integrator in the row's :data:`~wbc.spec.COM_INTEGRATOR` floats, where the kernel updates it."""
        self.keep_integrator_in(out[COM_INTEGRATOR : COM_INTEGRATOR + 4])

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state``."""
        if self.target is None:
            self.target = state.com.copy()
        error = self.target - state.com
        state_ = self._integrator
        if self.integral > 0.0:
            last = float(state_[3])
            if not math.isnan(last) and t > last:
                step = self.integral * error * (t - last)
                state_[:3] = np.clip(state_[:3] + step, -self.integral_limit, self.integral_limit)
            elif math.isnan(last) or t < last:  # a new run
                state_[:3] = 0.0
            state_[3] = t
        force = self.stiffness * error + self.damping * (self.target_velocity - state.com_velocity) + state_[:3]
        b = self.target_acceleration + force / self.mass - state.com_drift
        return Residual(state.pad(state.com_jacobian), b)

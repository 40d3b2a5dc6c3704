r"""Actuator torque limits and torque-rate limits, through the dynamics."""

from __future__ import annotations

import math
from typing import TYPE_CHECKING, Any

import numpy as np

from wbc._validation import nonnegative_vector, positive_vector, vector
from wbc.kernels.limits import clip_to_band, torque_rows
from wbc.limits.limit import Limit, require_fixed_base
from wbc.objective import Inequality
from wbc.spec import TORQUE, LimitSpec, limit_params

if TYPE_CHECKING:
    from wbc.robot import Robot
    from wbc.state import RobotState

class TorqueLimit(Limit):
    r"""Keep :math:`|\tau_i| \le \tau_{max,i}` and, optionally, :math:`|\tau_i - \tau_{prev,i}| \le r_i\,\Delta t`.

    With :math:`\tau = M\ddot q + h` both are rows on :math:`M\ddot q`:

    .. math::

        \max(-\tau_{max},\, \tau_{prev} - r\Delta t) - h \;\le\; M \ddot q
        \;\le\; \min(\tau_{max},\, \tau_{prev} + r\Delta t) - h

    :math:`\tau_{prev}` is the torque commanded at the previous step, which the
    controller reports with :meth:`commanded`; before the first command (and
    after :meth:`reset`) only the box applies. The band always contains a
    torque, since :math:`\tau_{prev}` itself lies within the box: a hard
    constraint that cannot go infeasible on its own.

    Args:
        robot: The robot.
        tau_max: Limits, scalar or ``(n_v,)`` [N·m]; default the robot's.
        rate: Torque-rate limit, scalar or ``(n_v,)`` [N·m/s], or ``None`` for
            none.
    """

    #: A hard limit: the fallback's relaxed solve keeps it.
    soft = False

    def __init__(self, robot: Robot, tau_max: Any = None, rate: Any = None) -> None:
        require_fixed_base(robot, "TorqueLimit")
        self.tau_max = nonnegative_vector(
            "tau_max", robot.limits.tau_max if tau_max is None else tau_max, robot.nv
        )
        # A zero rate would freeze the torque at its first value.
        self.rate = None if rate is None else positive_vector("rate", rate, robot.nv)
        self.previous: np.ndarray | None = None

    def band(self, dt: float) -> tuple[np.ndarray, np.ndarray]:
        """Return the admissible torques ``(low, high)`` of the next command [N·m]."""
        if self.rate is None or self.previous is None:
            return -self.tau_max, self.tau_max
        step = self.rate * dt
        return np.maximum(-self.tau_max, self.previous - step), np.minimum(self.tau_max, self.previous + step)

    def clip(self, tau: np.ndarray, dt: float) -> np.ndarray:
        """Return ``tau`` clipped to :meth:`band` [N·m]."""
        banded = self.rate is not None and self.previous is not None
        return clip_to_band(
            tau, self.tau_max, self.previous if banded else tau, self.rate if banded else self.tau_max, dt, banded
        )

    def commanded(self, tau: np.ndarray) -> None:
        """Record the torque sent to the robot, the centre of the next step's rate band.

        Raises:
            TaskDefinitionError: Wrong shape, NaN or inf.
        """
        tau = np.array(tau, dtype=float)
        # One dot product screens for NaN and inf (an overflow only sends a finite torque to the full check).
        if tau.shape != self.tau_max.shape or not math.isfinite(tau @ tau):
            tau = vector("tau", tau, self.tau_max.shape[0])
        self.previous = tau

    def reset(self) -> None:
        """Forget the previous command (the next step has the box only)."""
        self.previous = None

    def compute_qp_inequalities(self, state: RobotState, dt: float) -> Inequality:
        """Return the torque rows :math:`l \\le M\\ddot q \\le u` (compiled; :meth:`reference_inequalities`)."""
        banded = self.rate is not None and self.previous is not None
        lower, upper = torque_rows(
            self.tau_max, state.h, self.previous if banded else state.h,
            self.rate if banded else self.tau_max, dt, banded,
        )
        return Inequality(C=state.M, lower=lower, upper=upper)

    def compiled_spec(self) -> LimitSpec:
        """``n_v`` rows on :math:`M\\ddot q` (:mod:`wbc.spec`)."""
        n = self.tau_max.shape[0]
        return LimitSpec(TORQUE, n, limit_params(TORQUE, n))

    def compiled_inputs(self, out: np.ndarray) -> None:
        """Write ``tau_max``, ``rate`` and whether there is a rate into ``out`` (:mod:`wbc.spec`)."""
        n = self.tau_max.shape[0]
        out[:n] = self.tau_max
        out[2 * n] = 0.0 if self.rate is None else 1.0
        if self.rate is not None:
            out[n : 2 * n] = self.rate

    def reference_inequalities(self, state: RobotState, dt: float) -> Inequality:
        """:meth:`compute_qp_inequalities` in numpy, from :meth:`band`."""
        low, high = self.band(dt)
        return Inequality(C=state.M, lower=low - state.h, upper=high - state.h)

    def __repr__(self) -> str:
        rate = None if self.rate is None else self.rate.tolist()
        return f"TorqueLimit(tau_max={self.tau_max.tolist()}, rate={rate})"

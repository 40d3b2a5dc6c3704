"""The centroidal angular momentum of a floating-base robot damped towards a target (:mod:`wbc.contact_qp`)."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from wbc._validation import nonnegative_vector, readonly, vector
from wbc.objective import Residual
from wbc.spec import MOMENTUM, MOMENTUM_DAMPING, MOMENTUM_PARAMS, MOMENTUM_TARGET, WEIGHT, TaskSpec
from wbc.tasks.acceleration_gains import renamed_keyword, warn_renamed
from wbc.tasks.task import Task

if TYPE_CHECKING:
    from wbc.floating_state import FloatingState
    from wbc.robot import Robot

__all__ = ["AngularMomentumTask"]


class AngularMomentumTask(Task):
    r"""The centroidal angular momentum damped towards a target: :math:`\dot L_{ref} = k_d (L_d - L)`.

    :math:`L` is the angular part of the centroidal momentum
    :math:`h_g = A_g(q)\,\nu` (world axes, about the centre of mass;
    Pinocchio's centroidal momentum matrix). The rows are its rate,
    :math:`A_{g,\omega}\ddot q = \dot L_{ref} - \dot A_{g,\omega}\nu`, from
    ``computeCentroidalMapTimeVariation`` on a Pinocchio data of the task's
    own (the contact QP's data keeps its zero-acceleration kinematics).

    :math:`k_d` is a rate [1/s], the ``kd`` of the other acceleration tasks
    (:mod:`wbc.tasks.acceleration_gains`): the momentum has no spring, only
    this first-order decay with time constant :math:`1/k_d`.

    Args:
        robot: The floating-base robot.
        kd: :math:`k_d`, scalar or ``(3,)`` [1/s]; default 10.
        target: :math:`L_d` [kg·m²/s]; default zero.
        damping: Deprecated name of ``kd`` (a :class:`DeprecationWarning`).

    Raises:
        TaskDefinitionError: ``kd`` negative, not finite or of the wrong shape, or given under both names.
    """

    def __init__(self, robot: Robot, kd: Any = None, target: Any = None, *, damping: Any = None) -> None:
        super().__init__()
        kd = renamed_keyword(type(self).__name__, "kd", kd, "damping", damping, "1/s")
        self.set_kd(10.0 if kd is None else kd)
        self.target = np.zeros(3) if target is None else vector("target", target, 3)
        self._data = robot.pin_model.createData()

    def set_kd(self, kd: Any) -> None:
        """Set :math:`k_d`, scalar or ``(3,)`` [1/s].

        Raises:
            TaskDefinitionError: Negative, not finite, or of another shape.
        """
        self.kd = readonly(nonnegative_vector("kd", kd, 3))

    @property
    def damping(self) -> np.ndarray:
        """Deprecated: :attr:`kd` [1/s]."""
        warn_renamed(type(self).__name__, "damping", "kd", "1/s")
        return self.kd

    @damping.setter
    def damping(self, value: Any) -> None:
        warn_renamed(type(self).__name__, "damping", "kd", "1/s", stacklevel=4)
        self.set_kd(value)

    def set_target(self, momentum: Any) -> None:
        """Damp the angular momentum towards ``momentum`` [kg·m²/s]."""
        self.target = vector("momentum", momentum, 3)

    def momentum(self, state: FloatingState) -> np.ndarray:
        """:math:`L` at ``state`` [kg·m²/s], world axes about the centre of mass."""
        data = self._data
        pin.computeCentroidalMomentum(state.model, data, state.q, state.v)
        return data.hg.angular.copy()

    def compiled_inputs(self, t: float, rotation: np.ndarray | None, out: np.ndarray) -> None:
        """Write weight, ``kd`` and target into ``out`` (``MOMENTUM_*``)."""
        out[WEIGHT] = self.weight
        out[MOMENTUM_DAMPING : MOMENTUM_DAMPING + 3] = self.kd
        out[MOMENTUM_TARGET : MOMENTUM_TARGET + 3] = self.target

    def compute_residual(self, state: FloatingState, t: float) -> Residual:
        """The task's rows on the contact QP's variables at ``state``."""
        data = self._data
        dAg = pin.computeCentroidalMapTimeVariation(state.model, data, state.q, state.v)
        Ag = data.Ag[3:].copy()
        L = Ag @ state.v
        b = self.kd * (self.target - L) - dAg[3:] @ state.v
        return Residual(state.pad(Ag), b)

    def compiled_spec(self) -> TaskSpec:
        """Three rows on the centroidal angular momentum (:mod:`wbc.spec`, ``MOMENTUM_*``)."""
        return TaskSpec(MOMENTUM, -1, 0, 3, MOMENTUM_PARAMS)

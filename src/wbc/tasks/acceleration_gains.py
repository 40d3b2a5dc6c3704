r"""The gains of the tasks whose target is an acceleration: ``kp`` [1/s²] and ``kd`` [1/s].

The floating-base tasks (:class:`~wbc.tasks.BaseOrientationTask`,
:class:`~wbc.tasks.FramePositionTask`, :class:`~wbc.tasks.SwingFootTask`,
:class:`~wbc.tasks.sole_orientation_task.SoleOrientationTask`, a floating
base's :class:`~wbc.tasks.PostureTask`) ask for
:math:`a^* = k_p e + k_d \dot e` directly, whatever the mass moved, so their
gains are rates: :math:`k_p` in 1/s², :math:`k_d` in 1/s, and
``kd=None`` is :math:`2\sqrt{k_p}`, critical for that loop. The contacts'
stabilisation uses the same two names (:class:`wbc.contacts.PointContact`).
``stiffness`` and ``damping`` are the springs' words, in N/m and N·s/m (or
N·m/rad and N·m·s/rad): docs/gains.md has the whole vocabulary.

Until the next release the older keywords and attributes ``stiffness`` and
``damping`` of these tasks still work, with a :class:`DeprecationWarning`
naming the new one (:func:`renamed_keyword`, :class:`AccelerationGains`).
"""

from __future__ import annotations

import math
import warnings
from typing import Any

import numpy as np

from wbc._validation import nonnegative_vector, readonly, scalar
from wbc.exceptions import TaskDefinitionError

__all__ = ["AccelerationGains", "critical_kd", "renamed_keyword", "warn_renamed"]


def warn_renamed(owner: str, old: str, new: str, unit: str, stacklevel: int = 3) -> None:
    """Warn that ``owner``'s ``old`` is deprecated for ``new`` [``unit``] (a :class:`DeprecationWarning`)."""
    msg = f"{owner}: {old} is deprecated, use {new} [{unit}] (the same number; removed in the next release)"
    warnings.warn(msg, DeprecationWarning, stacklevel=stacklevel)


def renamed_keyword(owner: str, new: str, new_value: Any, old: str, old_value: Any, unit: str,
                    stacklevel: int = 4) -> Any:
    """The value given for the keyword ``new``, or for its older name ``old`` (with a :class:`DeprecationWarning`).

    ``None`` means not given.

    Raises:
        TaskDefinitionError: Both were given.
    """
    if old_value is None:
        return new_value
    if new_value is not None:
        msg = f"{owner} takes {new} [{unit}]; {old} is its older name: pass one of them, not both"
        raise TaskDefinitionError(msg)
    warn_renamed(owner, f"{old}=", f"{new}=", unit, stacklevel)
    return old_value


def critical_kd(kp: float | np.ndarray) -> float | np.ndarray:
    r""":math:`k_d = 2\sqrt{k_p}` [1/s]: critical damping of :math:`\ddot e = -k_p e - k_d \dot e`."""
    if isinstance(kp, np.ndarray):
        return 2.0 * np.sqrt(kp)
    return 2.0 * math.sqrt(kp)


class AccelerationGains:
    r"""``kp`` [1/s²] and ``kd`` [1/s] of an acceleration task, with their setters and deprecated older names.

    A task mixes it in and calls :meth:`init_gains` in its constructor.
    ``kd`` left ``None`` is critical, :math:`2\sqrt{k_p}`, and follows
    :meth:`set_kp` until :meth:`set_kd` sets a number.

    Attributes:
        kd_follows_kp: Whether :math:`k_d` is the critical :math:`2\sqrt{k_p}` and follows :meth:`set_kp`.
    """

    #: The gains' length: ``None`` for one number (an orientation's), else the task's rows.
    gain_size: int | None = None

    def init_gains(self, kp: Any, kd: Any, default_kp: Any, size: int | None = None, stiffness: Any = None,
                   damping: Any = None) -> None:
        """Set ``kp`` and ``kd`` from the constructor's keywords (``stiffness``/``damping``: their older names).

        Raises:
            TaskDefinitionError: A gain negative, not finite or of the wrong shape, or a gain given
                under both of its names.
        """
        owner = type(self).__name__
        kp = renamed_keyword(owner, "kp", kp, "stiffness", stiffness, "1/s²", stacklevel=5)
        kd = renamed_keyword(owner, "kd", kd, "damping", damping, "1/s", stacklevel=5)
        self.gain_size = size
        self._kp = self.checked_gain("kp", default_kp if kp is None else kp)
        self.set_kd(kd)

    def checked_gain(self, name: str, value: Any) -> Any:
        """``value`` as this task's gain: a float >= 0, or a read-only ``(gain_size,)`` vector (a scalar broadcast).

        Raises:
            TaskDefinitionError: Negative, not finite, or of another shape.
        """
        if self.gain_size is None:
            return scalar(name, value, minimum=0.0)
        return readonly(nonnegative_vector(name, value, self.gain_size))

    @property
    def kp(self) -> Any:
        """:math:`k_p` [1/s²]; set it as :meth:`set_kp` does."""
        return self._kp

    @kp.setter
    def kp(self, value: Any) -> None:
        self.set_kp(value)

    @property
    def kd(self) -> Any:
        """:math:`k_d` [1/s]; set it as :meth:`set_kd` does."""
        return self._kd

    @kd.setter
    def kd(self, value: Any) -> None:
        self.set_kd(value)

    def set_kp(self, kp: Any) -> None:
        r"""Set :math:`k_p` [1/s²]; a critical :math:`k_d` (never set to a number) follows, :math:`2\sqrt{k_p}`.

        Raises:
            TaskDefinitionError: Negative, not finite, or of another shape.
        """
        self._kp = self.checked_gain("kp", kp)
        if self.kd_follows_kp:
            self._kd = critical_kd(self._kp)

    def set_kd(self, kd: Any) -> None:
        r"""Set :math:`k_d` [1/s]; ``None``: critical, :math:`2\sqrt{k_p}`, following :meth:`set_kp`.

        Raises:
            TaskDefinitionError: Negative, not finite, or of another shape.
        """
        self.kd_follows_kp = kd is None
        self._kd = critical_kd(self._kp) if kd is None else self.checked_gain("kd", kd)

    @property
    def stiffness(self) -> Any:
        """Deprecated: :attr:`kp` [1/s²]."""
        warn_renamed(type(self).__name__, "stiffness", "kp", "1/s²")
        return self._kp

    @stiffness.setter
    def stiffness(self, value: Any) -> None:
        warn_renamed(type(self).__name__, "stiffness", "kp", "1/s²", stacklevel=4)
        self.set_kp(value)

    @property
    def damping(self) -> Any:
        """Deprecated: :attr:`kd` [1/s]."""
        warn_renamed(type(self).__name__, "damping", "kd", "1/s")
        return self._kd

    @damping.setter
    def damping(self, value: Any) -> None:
        warn_renamed(type(self).__name__, "damping", "kd", "1/s", stacklevel=4)
        self.set_kd(value)

    def set_stiffness(self, stiffness: Any) -> None:
        """Deprecated: :meth:`set_kp` [1/s²]."""
        warn_renamed(type(self).__name__, "set_stiffness()", "set_kp()", "1/s²")
        self.set_kp(stiffness)

    def set_damping(self, damping: Any) -> None:
        """Deprecated: :meth:`set_kd` [1/s]."""
        warn_renamed(type(self).__name__, "set_damping()", "set_kd()", "1/s")
        self.set_kd(damping)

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

    A task whose two gains are, on some robots, a spring's (a fixed base's
    :class:`~wbc.tasks.PostureTask`, N·m/rad and N·m·s/rad) sets
    :attr:`spring_gains`: then ``stiffness``/``damping`` and their setters are
    the gains' own names, without a warning, and ``kp``/``kd`` are errors.

    Attributes:
        kd_follows_kp: Whether :math:`k_d` is the critical :math:`2\sqrt{k_p}` and follows :meth:`set_kp`.
        spring_gains: Whether the gains are a spring's stiffness and damping, not acceleration gains.
    """

    #: The gains' length: ``None`` for one number (an orientation's), else the task's rows.
    gain_size: int | None = None
    spring_gains: bool = False
    kd_follows_kp: bool = True

    def init_gains(self, kp: Any, kd: Any, default_kp: Any, size: int | None = None, stiffness: Any = None,
                   damping: Any = None) -> None:
        """Set ``kp`` and ``kd`` from the constructor's keywords (``stiffness``/``damping``: their older names).

        Raises:
            TaskDefinitionError: A gain negative, not finite or of the wrong shape, or a gain given
                under both of its names.
        """
        owner = self.gain_owner()
        kp = renamed_keyword(owner, "kp", kp, "stiffness", stiffness, "1/s²", stacklevel=5)
        kd = renamed_keyword(owner, "kd", kd, "damping", damping, "1/s", stacklevel=5)
        self.gain_size = size
        self._kp = self.checked_gain("kp", default_kp if kp is None else kp)
        self.set_kd(kd)

    def init_spring_gains(self, stiffness: Any, damping: Any, size: int) -> None:
        """Set the gains as a spring's, ``stiffness`` and ``damping`` (:attr:`spring_gains`), each ``(size,)``.

        Raises:
            TaskDefinitionError: A gain negative, not finite or of the wrong shape.
        """
        self.spring_gains = True
        self.gain_size = size
        self._kp = self.checked_gain("stiffness", stiffness)
        self._kd = self.checked_gain("damping", damping)
        self.kd_follows_kp = False

    def gain_owner(self) -> str:
        """The task's name in the gains' messages."""
        return type(self).__name__

    def spring_message(self, name: str) -> str:
        """The error for ``name``, an acceleration gain, on a task whose gains are a spring's."""
        return (f"{self.gain_owner()} takes stiffness [N·m/rad] and damping [N·m·s/rad] (a joint spring), "
                f"not {name} (a floating base's acceleration gains [1/s², 1/s])")

    def checked_gain(self, name: str, value: Any) -> Any:
        """``value`` as this task's gain: a float >= 0, or a read-only ``(gain_size,)`` vector (a scalar broadcast).

        Raises:
            TaskDefinitionError: Negative, not finite, or of another shape.
        """
        if self.gain_size is None:
            return scalar(name, value, minimum=0.0)
        return readonly(nonnegative_vector(name, value, self.gain_size))

    def _critical_kd(self) -> Any:
        kd = critical_kd(self._kp)
        return readonly(kd) if isinstance(kd, np.ndarray) else kd

    @property
    def kp(self) -> Any:
        """:math:`k_p` [1/s²]; set it as :meth:`set_kp` does.

        Raises:
            AttributeError: The gains are a spring's (:attr:`stiffness`).
        """
        if self.spring_gains:
            raise AttributeError(self.spring_message("kp"))
        return self._kp

    @kp.setter
    def kp(self, value: Any) -> None:
        self.set_kp(value)

    @property
    def kd(self) -> Any:
        """:math:`k_d` [1/s]; set it as :meth:`set_kd` does.

        Raises:
            AttributeError: The gains are a spring's (:attr:`damping`).
        """
        if self.spring_gains:
            raise AttributeError(self.spring_message("kd"))
        return self._kd

    @kd.setter
    def kd(self, value: Any) -> None:
        self.set_kd(value)

    def set_kp(self, kp: Any) -> None:
        r"""Set :math:`k_p` [1/s²]; a critical :math:`k_d` (never set to a number) follows, :math:`2\sqrt{k_p}`.

        Raises:
            TaskDefinitionError: Negative, not finite, of another shape, or the gains are a spring's.
        """
        if self.spring_gains:
            raise TaskDefinitionError(self.spring_message("set_kp()"))
        self._kp = self.checked_gain("kp", kp)
        if self.kd_follows_kp:
            self._kd = self._critical_kd()

    def set_kd(self, kd: Any) -> None:
        r"""Set :math:`k_d` [1/s]; ``None``: critical, :math:`2\sqrt{k_p}`, following :meth:`set_kp`.

        Raises:
            TaskDefinitionError: Negative, not finite, of another shape, or the gains are a spring's.
        """
        if self.spring_gains:
            raise TaskDefinitionError(self.spring_message("set_kd()"))
        self.kd_follows_kp = kd is None
        self._kd = self._critical_kd() if kd is None else self.checked_gain("kd", kd)

    @property
    def stiffness(self) -> Any:
        """A spring's stiffness (:attr:`spring_gains`); else the deprecated name of :attr:`kp` [1/s²]."""
        if not self.spring_gains:
            warn_renamed(self.gain_owner(), "stiffness", "kp", "1/s²")
        return self._kp

    @stiffness.setter
    def stiffness(self, value: Any) -> None:
        self._set_stiffness(value, "stiffness", "kp", stacklevel=5)  # Task.__setattr__ is a frame too

    @property
    def damping(self) -> Any:
        """A spring's damping (:attr:`spring_gains`); else the deprecated name of :attr:`kd` [1/s]."""
        if not self.spring_gains:
            warn_renamed(self.gain_owner(), "damping", "kd", "1/s")
        return self._kd

    @damping.setter
    def damping(self, value: Any) -> None:
        self._set_damping(value, "damping", "kd", stacklevel=5)

    def set_stiffness(self, stiffness: Any) -> None:
        """Set a spring's stiffness (:attr:`spring_gains`, the damping kept); else deprecated: :meth:`set_kp`.

        Raises:
            TaskDefinitionError: Negative, not finite, or of another shape.
        """
        self._set_stiffness(stiffness, "set_stiffness()", "set_kp()", stacklevel=4)

    def set_damping(self, damping: Any) -> None:
        """Set a spring's damping (:attr:`spring_gains`); else deprecated: :meth:`set_kd`.

        Raises:
            TaskDefinitionError: Negative, not finite, or of another shape.
        """
        self._set_damping(damping, "set_damping()", "set_kd()", stacklevel=4)

    def _set_stiffness(self, value: Any, old: str, new: str, stacklevel: int) -> None:
        if self.spring_gains:
            self._kp = self.checked_gain("stiffness", value)
            return
        warn_renamed(self.gain_owner(), old, new, "1/s²", stacklevel=stacklevel)
        self.set_kp(value)

    def _set_damping(self, value: Any, old: str, new: str, stacklevel: int) -> None:
        if self.spring_gains:
            self._kd = self.checked_gain("damping", value)
            return
        warn_renamed(self.gain_owner(), old, new, "1/s", stacklevel=stacklevel)
        self.set_kd(value)

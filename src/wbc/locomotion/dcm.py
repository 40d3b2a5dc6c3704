r"""A DCM walking pattern after Englsberger, Ott and Albu-Schäffer (2015), in closed form.

Given the CoP of each step (the stance soles' centres) and the steps'
durations, the reference DCM is found backwards from a final resting DCM
:math:`\xi_{end}`: within a segment of duration :math:`T` whose CoP moves
linearly from :math:`a` to :math:`b` (:math:`p(s) = a + \beta s`,
:math:`\beta = (b - a)/T`; :math:`\beta = 0` in single support), the
solution of :math:`\dot\xi = \omega (\xi - p)` that ends at
:math:`\xi_e` is

.. math::

    \xi(s) = p(s) + \frac{\beta}{\omega} + e^{\omega (s - T)}
             \Big(\xi_e - b - \frac{\beta}{\omega}\Big),

which for a fixed CoP is Englsberger's
:math:`\xi(s) = p + e^{\omega(s - T)}(\xi_{eos} - p)`; each segment's
initial DCM is the previous segment's end, so the DCM is continuous (and,
with double support, so is its velocity). The reference CoM solves
:math:`\dot c = \omega (\xi - c)` in closed form per segment,

.. math::

    c(s) = p(s) + \tfrac12 e^{\omega(s - T)} D
           + \big(c_0 - a - \tfrac12 e^{-\omega T} D\big) e^{-\omega s},
    \qquad D = \xi_e - b - \beta/\omega,

and satisfies the pendulum's :math:`\ddot c = \omega^2 (c - p)`.

Layout of the steps (continuous double support). Step :math:`i` lasts
:math:`T_i`: it begins when sole :math:`i` touches down, its CoP ramps
linearly from :math:`p_{i-1}` to :math:`p_i` over the double-support time
:math:`T_{ds}` (both feet on the ground; the previous sole lifts off at the
ramp's end), then stays at :math:`p_i` for :math:`T_i - T_{ds}`. The first
step ramps from ``initial_cop`` if one is given, else it has no ramp. After
the last step the plan rests: CoP and DCM at :math:`\xi_{end}`, the CoM
converging to it. Vectors are world (x, y) [m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from wbc._validation import readonly, scalar, vector
from wbc.exceptions import TaskDefinitionError
from wbc.locomotion.foothold import GRAVITY
from wbc.locomotion.lipm import natural_frequency

__all__ = ["DcmPlan", "DcmReference"]


@dataclass(frozen=True)
class DcmReference:
    r"""The pattern at one time: every array of shape ``(2,)``, world (x, y).

    Attributes:
        cop: Centre of pressure [m].
        dcm: Divergent component of motion :math:`\xi` [m].
        dcm_velocity: :math:`\dot\xi = \omega(\xi - p)` [m/s].
        com: Centre of mass [m].
        com_velocity: [m/s].
        com_acceleration: :math:`\ddot c = \omega^2 (c - p)` [m/s²].
    """

    cop: np.ndarray
    dcm: np.ndarray
    dcm_velocity: np.ndarray
    com: np.ndarray
    com_velocity: np.ndarray
    com_acceleration: np.ndarray


@dataclass(frozen=True)
class DcmPlan:
    """A DCM/CoM pattern as closed-form segments; build it with :meth:`plan`, evaluate it with ``plan(t)``.

    Attributes:
        omega: The pendulum's natural frequency [1/s].
        starts: Each segment's start time, shape ``(k,)`` [s]; the last segment (rest) never ends.
        durations: Each segment's duration, shape ``(k,)`` [s] (``inf`` for the rest).
        cop_start: Each segment's CoP at its start, shape ``(k, 2)`` [m].
        cop_end: At its end, shape ``(k, 2)`` [m] (equal in single support).
        dcm_end: The DCM at each segment's end, shape ``(k, 2)`` [m].
        com_start: The CoM at each segment's start, shape ``(k, 2)`` [m].
        step_end_dcm: The DCM at the end of each step, shape ``(n_steps, 2)`` [m].
    """

    omega: float
    starts: np.ndarray
    durations: np.ndarray
    cop_start: np.ndarray
    cop_end: np.ndarray
    dcm_end: np.ndarray
    com_start: np.ndarray
    step_end_dcm: np.ndarray
    _rows: tuple = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        # each segment's coefficients once, as Python floats (``plan(t)`` runs every control step on 2-vectors):
        # start, T, a, beta, D, e^{-omega T}, c0, per axis as :func:`_segment` computes them
        rows, w = [], float(self.omega)
        for j, (t0, T) in enumerate(zip(self.starts.tolist(), self.durations.tolist(), strict=True)):
            a, b, xi_e, c0 = (x[j].tolist() for x in (self.cop_start, self.cop_end, self.dcm_end, self.com_start))
            beta = [0.0, 0.0] if math.isinf(T) else [(b[k] - a[k]) / T for k in range(2)]
            D = [0.0, 0.0] if math.isinf(T) else [xi_e[k] - b[k] - beta[k] / w for k in range(2)]
            rows.append((t0, T, a, beta, D, 0.0 if math.isinf(T) else math.exp(-w * T), c0))
        object.__setattr__(self, "_rows", (self.starts.tolist(), tuple(rows), [0]))  # [0]: the last segment found

    @classmethod
    def plan(
        cls,
        cops: np.ndarray,
        durations: np.ndarray,
        *,
        com_height: float,
        double_support: float = 0.0,
        initial_cop: np.ndarray | None = None,
        final_dcm: np.ndarray | None = None,
        initial_com: np.ndarray | None = None,
        t0: float = 0.0,
        gravity: float = GRAVITY,
    ) -> DcmPlan:
        """Plan the DCM and CoM through the steps.

        Args:
            cops: Each step's CoP (its stance sole's centre), shape ``(n, 2)`` [m], n >= 1.
            durations: Each step's duration :math:`T_i`, shape ``(n,)`` [s], > 0 (and >= the
                double-support time where the step ramps).
            com_height: The CoM's height :math:`z_c` [m], > 0.
            double_support: The CoP's ramp time :math:`T_{ds}` [s], >= 0.
            initial_cop: Where the CoP is before the first step, shape ``(2,)`` [m]; the first
                step ramps from it. ``None``: no ramp in the first step.
            final_dcm: The resting DCM at the end, shape ``(2,)`` [m]; default the last CoP.
            initial_com: The CoM at ``t0``, shape ``(2,)`` [m]; default the plan's DCM at ``t0``.
            t0: The first step's start [s].
            gravity: Gravity's magnitude [m/s²].

        Raises:
            TaskDefinitionError: Wrong shapes, non-finite values, or durations out of range.
        """
        omega = natural_frequency(com_height, gravity)
        P = np.atleast_2d(np.array(cops, dtype=float)) if np.ndim(cops) >= 1 else np.zeros((0, 2))
        if P.ndim != 2 or P.shape[0] < 1 or P.shape[1] != 2 or not np.all(np.isfinite(P)):
            msg = f"cops must be a finite array of shape (n, 2) with n >= 1, got {cops!r}"
            raise TaskDefinitionError(msg)
        n = P.shape[0]
        T = vector("durations", durations, n)
        t_ds = scalar("double_support", double_support, minimum=0.0)
        previous = None if initial_cop is None else vector("initial_cop", initial_cop, 2)
        starts, lengths, a, b, step_last = [], [], [], [], []
        t = scalar("t0", t0)
        for i in range(n):
            ramps = t_ds > 0.0 and previous is not None
            if T[i] <= 0.0 or (ramps and T[i] < t_ds):
                low = f">= {t_ds:g} (the double support)" if ramps else "> 0"
                msg = f"durations[{i}] must be {low}, got {T[i]:g}"
                raise TaskDefinitionError(msg)
            pieces = [(previous, P[i], t_ds)] if ramps else []
            pieces.append((P[i], P[i], T[i] - (t_ds if ramps else 0.0)))
            for start_cop, end_cop, length in pieces:
                if length > 0.0:
                    starts.append(t)
                    lengths.append(length)
                    a.append(start_cop)
                    b.append(end_cop)
                    t += length
            step_last.append(len(starts) - 1)
            previous = P[i]
        xi_end = P[-1].copy() if final_dcm is None else vector("final_dcm", final_dcm, 2)
        k = len(starts)
        A, B, L = np.array(a), np.array(b), np.array(lengths)
        dcm_end = np.zeros((k, 2))
        xi = xi_end
        for j in range(k - 1, -1, -1):  # backwards from the resting DCM
            dcm_end[j] = xi
            beta = (B[j] - A[j]) / L[j]
            xi = A[j] + beta / omega + math.exp(-omega * L[j]) * (xi - B[j] - beta / omega)
        com = xi.copy() if initial_com is None else vector("initial_com", initial_com, 2)
        com_start = np.zeros((k + 1, 2))
        for j in range(k):  # forwards: each segment's CoM starts where the last one ended
            com_start[j] = com
            com = _segment(omega, A[j], B[j], L[j], dcm_end[j], com, L[j])[3]
        com_start[k] = com
        rest = np.array([xi_end])
        return cls(
            omega,
            readonly(np.append(starts, t)),
            readonly(np.append(L, math.inf)),
            readonly(np.vstack([A, rest])),
            readonly(np.vstack([B, rest])),
            readonly(np.vstack([dcm_end, rest])),
            readonly(com_start),
            readonly(dcm_end[step_last].copy()),
        )

    @property
    def t_end(self) -> float:
        """When the last step ends and the rest begins [s]."""
        return float(self.starts[-1])

    def __call__(self, t: float) -> DcmReference:
        """The pattern at ``t`` [s]; before the first step it holds its start."""
        starts, rows, last = self._rows
        j = last[0]  # the last call's segment (time moves on), else the one searched for
        if not (starts[j] <= t and (j + 1 == len(starts) or t < starts[j + 1])):
            j = last[0] = max(0, int(np.searchsorted(self.starts, t, side="right")) - 1)
        t0, T, a, beta, D, E0, c0 = rows[j]
        w = float(self.omega)
        s = max(t - t0, 0.0)
        E, decay_s = (0.0 if math.isinf(T) else math.exp(w * (s - T))), math.exp(-w * s)
        out = []  # _segment's arithmetic per axis, in its order
        for k in range(2):
            p = a[k] + beta[k] * s
            decay = (c0[k] - a[k] - 0.5 * E0 * D[k]) * decay_s
            c = p + 0.5 * E * D[k] + decay
            xi = p + beta[k] / w + E * D[k]
            out.append((p, xi, w * (xi - p), c, beta[k] + 0.5 * w * E * D[k] - w * decay, w**2 * (c - p)))
        return DcmReference(*np.array(out).T.copy())


def _segment(
    omega: float, a: np.ndarray, b: np.ndarray, T: float, xi_e: np.ndarray, c0: np.ndarray, s: float
) -> tuple[np.ndarray, ...]:
    """``(cop, dcm, dcm_velocity, com, com_velocity, com_acceleration)`` at ``s`` [s] into a segment."""
    if math.isinf(T):  # the rest: CoP and DCM at xi_e
        beta, D, E, E0 = np.zeros(2), np.zeros(2), 0.0, 0.0
    else:
        beta = (b - a) / T
        D = xi_e - b - beta / omega
        E, E0 = math.exp(omega * (s - T)), math.exp(-omega * T)
    p = a + beta * s
    decay = (c0 - a - 0.5 * E0 * D) * math.exp(-omega * s)
    c = p + 0.5 * E * D + decay
    cd = beta + 0.5 * omega * E * D - omega * decay
    xi = p + beta / omega + E * D
    return p, xi, omega * (xi - p), c, cd, omega**2 * (c - p)

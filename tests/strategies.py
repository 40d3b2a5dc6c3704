"""Hypothesis strategies for the QP-core tests: states, references, gains.

Everything is drawn with :func:`hypothesis.extra.numpy.arrays` of floats in
a unit range (:func:`unit_arrays`) and scaled to the Panda's limits (read
once from :func:`wbc.robots.panda`): failures shrink toward the lower end of
each range (positions), toward zero (velocities, offsets) and toward small
gains. No strategy touches a global random state.

* :func:`joint_positions`: within the joint ranges, optionally a margin away
  from both ends.
* :func:`joint_velocities`: within a fraction of the velocity limits.
* :func:`joint_offsets`: small joint displacements (postures near a state).
* :func:`workspace_points`: a box around the Panda's reachable workspace in
  front of the base (the lab's circle at (0.4, 0, 0.5) lies inside).
* :func:`offsets`: small Cartesian displacements (targets near the flange).
* :func:`references`: a :class:`wbc.trajectory.Fixed` target or a
  :class:`wbc.trajectory.Circle` around a given centre strategy.
* :func:`stiffnesses`, :func:`joint_dampings`, :func:`damping_ratios`,
  :func:`times`: gains and times in sensible ranges.
* :func:`spd_matrices`: symmetric positive definite matrices with a bounded
  condition number (task-space inertias).
"""

from __future__ import annotations

from functools import cache

import numpy as np
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from wbc.robot import JointLimits
from wbc.robots import panda
from wbc.trajectory import Circle, Fixed

NV = 7

#: Box the random targets are drawn from [m]: in front of the base, from
#: knee height to above the shoulder (the Panda reaches ~0.85 m).
WORKSPACE_LOW = np.array([0.2, -0.5, 0.1])
WORKSPACE_HIGH = np.array([0.8, 0.5, 0.9])


@cache
def panda_limits() -> JointLimits:
    """The default Panda's joint limits (built once)."""
    return panda().limits


def unit_arrays(
    shape: int | tuple[int, ...], low: float = 0.0, high: float = 1.0
) -> st.SearchStrategy[np.ndarray]:
    """Arrays of floats in ``[low, high]``: the raw material every strategy scales."""
    return arrays(
        np.float64, shape, elements=st.floats(low, high, allow_nan=False, allow_infinity=False, width=64)
    )


def joint_positions(margin: float = 0.0) -> st.SearchStrategy[np.ndarray]:
    """Joint positions within the ranges, ``margin`` [rad] away from each end."""
    lim = panda_limits()
    low, high = lim.q_lower + margin, lim.q_upper - margin
    assert np.all(high > low), f"margin {margin} leaves an empty range"
    return unit_arrays(NV).map(lambda u: low + u * (high - low))


def joint_velocities(fraction: float = 1.0) -> st.SearchStrategy[np.ndarray]:
    """Joint velocities within ``fraction`` of the velocity limits [rad/s]."""
    v_max = panda_limits().v_max
    return unit_arrays(NV, -1.0, 1.0).map(lambda u: fraction * u * v_max)


def joint_offsets(size: float) -> st.SearchStrategy[np.ndarray]:
    """Joint displacements with every entry in ``[-size, size]`` [rad]."""
    return unit_arrays(NV, -1.0, 1.0).map(lambda u: size * u)


def workspace_points() -> st.SearchStrategy[np.ndarray]:
    """Points in the box :data:`WORKSPACE_LOW`..:data:`WORKSPACE_HIGH` [m]."""
    return unit_arrays(3).map(lambda u: WORKSPACE_LOW + u * (WORKSPACE_HIGH - WORKSPACE_LOW))


def offsets(size: float) -> st.SearchStrategy[np.ndarray]:
    """Cartesian displacements with every coordinate in ``[-size, size]`` [m]."""
    return unit_arrays(3, -1.0, 1.0).map(lambda u: size * u)


def references(
    centers: st.SearchStrategy[np.ndarray] | None = None, max_radius: float = 0.15
) -> st.SearchStrategy[Fixed | Circle]:
    """A fixed target at a centre, or a circle around it (radius, frequency drawn)."""
    centers = workspace_points() if centers is None else centers
    fixed = centers.map(Fixed)
    circle = st.builds(
        Circle,
        centers,
        st.floats(0.0, max_radius),
        st.floats(0.05, 0.5),
    )
    return st.one_of(fixed, circle)


def stiffnesses(low: float = 50.0, high: float = 5000.0) -> st.SearchStrategy[float]:
    """Translational stiffness [N/m]."""
    return st.floats(low, high)


def joint_dampings(low: float = 0.5, high: float = 10.0) -> st.SearchStrategy[np.ndarray]:
    """Per-joint viscous damping [N·m·s/rad]."""
    return unit_arrays(NV).map(lambda u: low + u * (high - low))


def posture_stiffnesses(low: float = 0.0, high: float = 50.0) -> st.SearchStrategy[np.ndarray]:
    """Per-joint posture stiffness [N·m/rad]."""
    return unit_arrays(NV).map(lambda u: low + u * (high - low))


def damping_ratios(low: float = 0.3, high: float = 2.0) -> st.SearchStrategy[float]:
    """Task-space damping ratio."""
    return st.floats(low, high)


def times(high: float = 20.0) -> st.SearchStrategy[float]:
    """A time in ``[0, high]`` [s]."""
    return st.floats(0.0, high)


def spd_matrices(
    size: int = 3, max_condition: float = 1e3, scale: float = 5.0
) -> st.SearchStrategy[np.ndarray]:
    """SPD matrices :math:`Q\\,\\mathrm{diag}(s)\\,Q^T`, eigenvalues in ``[scale/max_condition, scale]``.

    ``Q`` is the orthogonal factor of a drawn matrix (QR); drawn matrices that
    are numerically singular are replaced by the identity.
    """

    def build(raw: np.ndarray, logs: np.ndarray) -> np.ndarray:
        Q, R = np.linalg.qr(raw)
        if np.min(np.abs(np.diag(R))) < 1e-6:
            Q = np.eye(size)
        s = scale * max_condition ** (-logs)
        return (Q * s) @ Q.T

    return st.builds(build, unit_arrays((size, size), -1.0, 1.0), unit_arrays(size))


def control_inputs() -> dict[str, st.SearchStrategy]:
    """A state, a reference, a time and a stiffness: the inputs every control law takes (``@given(**...)``)."""
    return {
        "q": joint_positions(), "v": joint_velocities(), "reference": references(), "t": times(),
        "kp": stiffnesses(),
    }

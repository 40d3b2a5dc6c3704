"""The contacts' friction rows against the Coulomb cone they stand for, written here from ``mu`` alone.

A contact with friction coefficient ``mu`` may exert the forces of the cone
:math:`\\|f_t\\| \\le \\mu f_n`. The QP cannot hold a cone, so each contact
holds the largest pyramid inside it: four faces, its edges (the corners of
the square section) on the cone, :math:`|f_x|, |f_y| \\le \\mu/\\sqrt 2\\,f_n`.
Sampled forces check both sides: every force the rows accept lies in the
cone (a pyramid with its edges at ``mu`` would accept forces outside it), and
every force of the inscribed square is accepted (a pyramid narrower than
that would throw away grip). The world rows are checked the same way on a
tilted floor, in the floor's own axes.
"""

from __future__ import annotations

import numpy as np
import pytest

from wbc.contacts import PointContact, SoleContact


def sampled_forces(rng, mu, n=4000):
    """Forces of unit normal part, the tangential part over a square twice the cone's width."""
    ft = rng.uniform(-1.5 * mu, 1.5 * mu, (n, 2))
    return np.column_stack([ft, np.ones(n)])


def frame_of(normal):
    """Two tangents and the normal of a floor (columns), built here from the normal."""
    n = np.asarray(normal, dtype=float) / np.linalg.norm(normal)
    helper = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    t1 = np.cross(helper, n)
    t1 /= np.linalg.norm(t1)
    return np.column_stack([t1, np.cross(n, t1), n])


@pytest.mark.parametrize("mu", [0.3, 0.6, 1.0])
def test_a_point_foot_accepts_only_forces_in_its_cone_and_all_of_the_inscribed_pyramid(rng, mu):
    contact = PointContact("foot", mu=mu, min_normal_force=0.0)
    C, lower = contact.local_rows()
    f = sampled_forces(rng, mu)
    accepted = np.all(f @ C.T >= lower - 1e-12, axis=1)
    tangential = np.hypot(f[:, 0], f[:, 1])
    assert accepted.any()
    assert np.all(tangential[accepted] <= mu * (1.0 + 1e-9)), "the rows accept forces outside the friction cone"
    inscribed = np.all(np.abs(f[:, :2]) <= mu / np.sqrt(2.0) * (1.0 - 1e-9), axis=1)
    assert np.all(accepted[inscribed]), "the rows refuse forces of the pyramid inscribed in the cone"
    # The pyramid's edges touch the cone: a force just past an edge is refused, one just inside it accepted.
    edge = mu / np.sqrt(2.0)
    assert np.all(np.array([edge, edge, 1.0]) * 0.999 @ C.T >= lower * 0.999 - 1e-12)
    assert np.min(C @ np.array([edge * 1.001, edge * 1.001, 1.0]) - lower) < 0.0


def test_on_a_tilted_floor_the_world_rows_hold_the_cone_about_the_floors_normal(rng):
    normal = np.array([0.2, -0.3, 1.0])
    mu = 0.5
    contact = PointContact("foot", mu=mu, min_normal_force=0.0, normal=normal)
    C, lower = contact.inequalities()
    R = frame_of(normal)  # an independent tangent basis: the cone does not depend on which one
    f_local = sampled_forces(rng, mu)
    f_world = f_local @ R.T
    accepted = np.all(f_world @ C.T >= lower - 1e-12, axis=1)
    tangential = np.hypot(f_local[:, 0], f_local[:, 1])
    assert accepted.any()
    assert np.all(tangential[accepted] <= mu * (1.0 + 1e-9))
    assert np.all(accepted[tangential <= mu / np.sqrt(2.0) * (1.0 - 1e-9)])  # the inscribed circle, any tangents


def test_a_soles_net_force_stays_in_its_cone(rng):
    mu = 0.7
    sole = SoleContact("ankle", half_length=0.08, half_width=0.03, mu=mu, min_normal_force=0.0)
    C, lower = sole.local_rows()
    f = sampled_forces(rng, mu)
    w = np.column_stack([f, np.zeros((len(f), 3))])  # the force at the sole's centre, no moment
    accepted = np.all(w @ C.T >= lower - 1e-12, axis=1)
    tangential = np.hypot(f[:, 0], f[:, 1])
    assert accepted.any()
    assert np.all(tangential[accepted] <= mu * (1.0 + 1e-9)), "the sole's rows accept a force outside the cone"
    assert np.all(accepted[np.all(np.abs(f[:, :2]) <= mu / np.sqrt(2.0) * (1.0 - 1e-9), axis=1)])

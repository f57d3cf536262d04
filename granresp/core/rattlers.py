"""Rattler detection.

A rattler cannot be held in mechanical equilibrium by its contacts: it has
fewer than ``d + 1 = 3`` contacts, or all of its contacts lie in a closed
half-plane (largest angular gap between contact directions >= pi), so no set
of repulsive forces on it can balance. Removing a rattler can make its
neighbours rattlers, so the test is repeated until nothing changes (each pass
is vectorised; the number of passes is small).
"""

from __future__ import annotations

import numpy as np

__all__ = ["find_rattlers"]

# Contacts exactly on a half-plane boundary (gap == pi to round-off) cannot
# balance finite forces either, hence the small allowance below pi.
_GAP_TOL = 1e-10


def _max_angular_gap(owner, angle, n_particles):
    """Largest gap between successive contact directions of each particle."""
    order = np.lexsort((angle, owner))
    owner, angle = owner[order], angle[order]
    gaps = np.full(n_particles, 2.0 * np.pi)
    if len(owner) == 0:
        return gaps
    start = np.flatnonzero(np.r_[True, owner[1:] != owner[:-1]])
    end = np.r_[start[1:], len(owner)] - 1
    inner = np.diff(angle)
    inner[owner[1:] != owner[:-1]] = -np.inf  # gaps across particles do not count
    inner = np.r_[inner, -np.inf]
    wrap = angle[start] + 2.0 * np.pi - angle[end]
    best = np.maximum.reduceat(inner, start) if len(inner) else wrap
    gaps[owner[start]] = np.maximum(best, wrap)
    return gaps


def find_rattlers(i, j, normals, n_particles: int) -> np.ndarray:
    """Boolean mask (N,) of rattlers.

    Parameters
    ----------
    i, j : (M,) int
        Contact particle indices.
    normals : (M, 2) float
        Unit vectors from ``i`` to ``j``.
    n_particles : int
        N.

    Returns
    -------
    (N,) bool
        True for rattlers (fewer than 3 contacts, or all contacts in a closed half-plane,
        removed iteratively: :mod:`granresp.conventions`).
    """
    i = np.asarray(i)
    j = np.asarray(j)
    ang_i = np.arctan2(normals[:, 1], normals[:, 0])
    ang_j = np.arctan2(-normals[:, 1], -normals[:, 0])
    rattler = np.zeros(n_particles, bool)
    while True:
        alive = ~(rattler[i] | rattler[j])
        owner = np.r_[i[alive], j[alive]]
        angle = np.r_[ang_i[alive], ang_j[alive]]
        count = np.bincount(owner, minlength=n_particles)
        gap = _max_angular_gap(owner, angle, n_particles)
        new = (count < 3) | (gap >= np.pi - _GAP_TOL)
        if np.array_equal(new | rattler, rattler):
            return rattler
        rattler |= new

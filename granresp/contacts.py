"""Contacts of a packing and the quantities summed over them.

Sign conventions (DESIGN.md): the branch vector ``d`` of contact ``(i, j)``
points from ``i`` to ``j`` (minimum image), ``n = d / r``; ``f = -V'(r) > 0`` is
the repulsive force magnitude, so the force *on j* is ``+f n`` and on ``i`` is
``-f n``; ``k = V''(r)``. The stress is the virial
``sigma_ab = (1/A) sum V'(r) r n_a n_b`` (negative in compression).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cell import neighbour_pairs, pair_vectors

__all__ = ["Contacts", "find_contacts", "contacts_from_pairs", "residual_forces", "virial_stress", "balance_floor"]


@dataclass(frozen=True, eq=False)
class Contacts:
    """Contacts (overlapping pairs) of a packing, one row per contact.

    Attributes
    ----------
    i, j : (M,) int
        Particle indices, ``i < j``.
    shift : (M, 2) int
        Image shift: ``d = (x_j - cell @ shift) - x_i``.
    d : (M, 2) float
        Branch vector from ``i`` to ``j`` (length).
    r : (M,) float
        Centre distance ``|d|`` (length).
    n : (M, 2) float
        Unit normal ``d / r`` (from i to j).
    delta : (M,) float
        Overlap ``R_i + R_j - r`` (> 0).
    f : (M,) float
        Repulsive force magnitude ``-V'(r)`` (force).
    k : (M,) float
        Stiffness ``V''(r)`` (force / length).
    energy : (M,) float
        Pair energy ``V`` (energy).
    """

    i: np.ndarray
    j: np.ndarray
    shift: np.ndarray
    d: np.ndarray
    r: np.ndarray
    n: np.ndarray
    delta: np.ndarray
    f: np.ndarray
    k: np.ndarray
    energy: np.ndarray

    def __len__(self):
        return len(self.i)

    def select(self, mask) -> "Contacts":
        """The subset of contacts where ``mask`` is true."""
        return Contacts(**{name: getattr(self, name)[mask] for name in self.__dataclass_fields__})


def contacts_from_pairs(positions, radii, cell, law, i, j, shift, *, keep_all=False) -> Contacts:
    """Evaluate candidate pairs and keep the overlapping ones.

    ``keep_all=True`` keeps non-overlapping candidates too (zero force), which
    the minimisers use with a Verlet list.
    """
    d = pair_vectors(positions, cell, i, j, shift)
    r = np.sqrt(np.einsum("ij,ij->i", d, d))
    delta = radii[i] + radii[j] - r
    if not keep_all:
        sel = delta > 0.0
        i, j, shift, d, r, delta = i[sel], j[sel], shift[sel], d[sel], r[sel], delta[sel]
    ri, rj = radii[i], radii[j]
    with np.errstate(divide="ignore", invalid="ignore"):
        n = d / r[:, None]
    return Contacts(
        i=i, j=j, shift=shift, d=d, r=r, n=n, delta=delta,
        f=law.force(delta, ri, rj), k=law.stiffness(delta, ri, rj), energy=law.energy(delta, ri, rj),
    )


def find_contacts(positions, radii, cell, law) -> Contacts:
    """All contacts (``R_i + R_j > r``) of a configuration."""
    i, j, shift = neighbour_pairs(positions, cell, 2.0 * float(radii.max()))
    return contacts_from_pairs(positions, radii, cell, law, i, j, shift)


def residual_forces(c: Contacts, n_particles: int) -> np.ndarray:
    """Net contact force on every particle, shape (N, 2) (force)."""
    fn = c.f[:, None] * c.n
    out = np.empty((n_particles, 2))
    for a in range(2):  # two components, not a loop over particles
        out[:, a] = np.bincount(c.j, fn[:, a], n_particles) - np.bincount(c.i, fn[:, a], n_particles)
    return out


def balance_floor(c: Contacts, positions: np.ndarray) -> float:
    """Float64 floor of ``max net force / mean contact force`` (dimensionless).

    Centres are stored to ``ulp(max |x|)``; that quantisation alone moves each
    contact force by ``k ulp``, so no float64 configuration balances better
    than ``max_i sqrt(sum_c (k_c ulp)^2) / <f>``. Near jamming (small overlaps,
    large cells) this can exceed 1e-10.
    """
    if not len(c):
        return float("inf")
    n = len(positions)
    ulp = float(np.spacing(np.abs(positions).max()))
    var = np.bincount(c.i, (c.k * ulp) ** 2, n) + np.bincount(c.j, (c.k * ulp) ** 2, n)
    return float(np.sqrt(var.max()) / c.f.mean())


def virial_stress(c: Contacts, area: float) -> np.ndarray:
    """Virial stress ``(1/A) sum V'(r) r n n``, shape (2, 2) (force / length)."""
    return -np.einsum("c,ca,cb->ab", c.f * c.r, c.n, c.n) / area

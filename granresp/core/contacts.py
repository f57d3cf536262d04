"""Contacts of a packing and the quantities summed over them.

Sign conventions (:mod:`granresp.conventions`): the branch vector ``d`` of contact ``(i, j)``
points from ``i`` to ``j`` (minimum image), ``n = d / r``; ``f = -V'(r) > 0`` is
the repulsive force magnitude, so the force *on j* is ``+f n`` and on ``i`` is
``-f n``; ``k = V''(r)``. The stress is the virial
``sigma_ab = (1/A) sum V'(r) r n_a n_b`` (negative in compression).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .cell import neighbour_pairs, pair_vectors, pair_vectors_dd, two_square, two_sum

__all__ = [
    "Contacts",
    "find_contacts",
    "contacts_from_pairs",
    "residual_forces",
    "virial_stress",
    "balance_floor",
    "overlaps",
]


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

    def select(self, mask) -> Contacts:
        """The subset of contacts where ``mask`` is true.

        Parameters
        ----------
        mask : (M,) bool or int array
            Which contacts to keep (a boolean mask or indices).

        Returns
        -------
        Contacts
            The selected rows, in their order.
        """
        return Contacts(**{name: getattr(self, name)[mask] for name in self.__dataclass_fields__})


def overlaps(d_hi, d_lo, ri, rj):
    """Overlaps ``R_i + R_j - |d|`` to full relative precision, shape (M,).

    The plain ``s - r`` has an absolute error of a few ``ulp(r)`` (rounding of
    ``d.d``, of the square root and of ``R_i + R_j``): ~1e-16 for unit
    diameters, i.e. a relative error of 1e-3 at ``delta = 1e-13``, and
    ``1e-16 / delta`` in every force and stiffness. Here
    ``delta = (s^2 - |d|^2) / (s + |d|)`` with ``s^2 - |d|^2`` from error-free
    squares and sums of the double-double ``d`` and of ``s = R_i + R_j``:
    the cancellation happens exactly, and ``delta`` is correct to a few eps
    relative for any size (radii and centres taken as exact).

    Parameters
    ----------
    d_hi, d_lo : (M, 2)
        Branch vectors as ``hi + lo`` (:func:`granresp.core.cell.pair_vectors_dd`).
    ri, rj : (M,)
        Radii.

    Returns
    -------
    (M,) float
        Overlaps (length), positive for overlapping pairs.
    """
    s, es = two_sum(ri, rj)
    s2, e0 = two_square(s)
    x2, ex = two_square(d_hi[:, 0])
    y2, ey = two_square(d_hi[:, 1])
    t, et = two_sum(x2, y2)
    # s^2 - |d|^2, the large parts cancel exactly (Sterbenz: t ~ s2 near contact)
    big = s2 - t
    small = (e0 - ex - ey - et) + 2.0 * s * es - 2.0 * (d_hi[:, 0] * d_lo[:, 0] + d_hi[:, 1] * d_lo[:, 1])
    r = np.sqrt(t)
    return (big + small) / ((s + es) + r)


def contacts_from_pairs(
    positions, radii, cell, law, i, j, shift, *, keep_all=False, exact_overlaps=False, below_floor=False
) -> Contacts:
    """Evaluate candidate pairs and keep the overlapping ones.

    ``keep_all=True`` keeps non-overlapping candidates too (zero force), which
    the minimisers use with a Verlet list. ``below_floor=True`` keeps the overlapping
    pairs that the law's contact criterion (``law.contact_floor``) counts as no contact:
    the smooth problem in which rattlers of such a law are relaxed
    (:func:`granresp.jamming.newton.free_rattlers`). ``exact_overlaps=True`` computes
    branch vectors and overlaps with error-free transformations
    (:func:`overlaps`, a few times the cost of the plain kernel), so that
    overlaps near round-off keep their digits; :func:`find_contacts` always does.
    (measured: validation/benchmarks/RESULTS.md, section 'Error-free overlaps: cost')

    Parameters
    ----------
    positions : (N, 2) float
        Centres (length).
    radii : (N,) float
        Radii (length).
    cell : (2, 2) float
        Cell matrix, columns = lattice vectors.
    law : Law
        The contact law (:mod:`granresp.laws`) giving force, energy and stiffness.
    i, j : (M,) int
        Candidate pairs, e.g. from :func:`granresp.core.cell.neighbour_pairs`.
    shift : (M, 2) int
        Their image shifts.
    keep_all : bool
        Keep non-overlapping candidates too (zero force).
    exact_overlaps : bool
        Error-free branch vectors and overlaps.
    below_floor : bool
        Keep overlapping pairs below the law's contact criterion.

    Returns
    -------
    Contacts
        One row per kept pair.
    """
    if exact_overlaps:
        d, d_lo = pair_vectors_dd(positions, cell, i, j, shift)
        r = np.sqrt(np.einsum("ij,ij->i", d, d))
        delta = overlaps(d, d_lo, radii[i], radii[j])
    else:
        d = pair_vectors(positions, cell, i, j, shift)
        r = np.sqrt(np.einsum("ij,ij->i", d, d))
        delta = radii[i] + radii[j] - r
    if not keep_all:
        sel = delta > 0.0
        i, j, shift, d, r, delta = i[sel], j[sel], shift[sel], d[sel], r[sel], delta[sel]
    ri, rj = radii[i], radii[j]
    with np.errstate(divide="ignore", invalid="ignore"):
        n = d / r[:, None]
    f, energy, k = law.terms(delta, ri, rj)
    floor = law.contact_floor
    if floor is not None and not (keep_all or below_floor) and len(f):
        sel = f > floor  # the law's contact criterion: a weaker force is no contact
        i, j, shift, d, r, n, delta, f, k, energy = (a[sel] for a in (i, j, shift, d, r, n, delta, f, k, energy))
    return Contacts(
        i=i,
        j=j,
        shift=shift,
        d=d,
        r=r,
        n=n,
        delta=delta,
        f=f,
        k=k,
        energy=energy,
    )


def find_contacts(positions, radii, cell, law, below_floor=False) -> Contacts:
    """All contacts (``R_i + R_j > r``) of a configuration, overlaps to full precision.

    Parameters
    ----------
    positions : (N, 2) float
        Centres (length).
    radii : (N,) float
        Radii (length).
    cell : (2, 2) float
        Cell matrix, columns = lattice vectors.
    law : Law
        The contact law (:mod:`granresp.laws`).
    below_floor : bool
        Also the overlapping pairs below the law's contact criterion
        (:func:`contacts_from_pairs`).

    Returns
    -------
    Contacts
        Every overlapping pair, ``i < j``.
    """
    i, j, shift = neighbour_pairs(positions, cell, 2.0 * float(radii.max()))
    return contacts_from_pairs(positions, radii, cell, law, i, j, shift, exact_overlaps=True, below_floor=below_floor)


def residual_forces(c: Contacts, n_particles: int) -> np.ndarray:
    """Net contact force on every particle.

    Parameters
    ----------
    c : Contacts
        The contacts.
    n_particles : int
        Number of particles ``N``.

    Returns
    -------
    (N, 2) float
        Net force on each particle (force).
    """
    fn = c.f[:, None] * c.n
    out = np.empty((n_particles, 2))
    for a in range(2):  # two components, not a loop over particles
        out[:, a] = np.bincount(c.j, fn[:, a], n_particles) - np.bincount(c.i, fn[:, a], n_particles)
    return out


def balance_floor(c: Contacts, positions: np.ndarray) -> float:
    """Float64 floor of ``max net force / mean contact force`` (dimensionless).

    Centres are stored to ``ulp(max |x|)``; that quantisation alone moves each
    contact force by ``k ulp``, so no float64 configuration balances better
    than ``max_i sqrt(sum_c (k_c ulp)^2) / <f>``. It grows near jamming (small
    overlaps, ``k / f ~ 1 / delta``) and in large cells (larger ``ulp``).
    (measured: validation/benchmarks/RESULTS.md, section 'Float64 force balance of jammed packings')

    Parameters
    ----------
    c : Contacts
        The contacts whose forces are balanced (usually the backbone).
    positions : (N, 2) float
        Centres as stored (their largest magnitude sets ``ulp``).

    Returns
    -------
    float
        ``inf`` when there are no contacts.
    """
    if not len(c):
        return float("inf")
    n = len(positions)
    ulp = float(np.spacing(np.abs(positions).max()))
    var = np.bincount(c.i, (c.k * ulp) ** 2, n) + np.bincount(c.j, (c.k * ulp) ** 2, n)
    return float(np.sqrt(var.max()) / c.f.mean())


def virial_stress(c: Contacts, area: float) -> np.ndarray:
    """Virial stress ``(1/A) sum V'(r) r n n`` (energy convention: negative in compression).

    Parameters
    ----------
    c : Contacts
        The contacts.
    area : float
        Cell area ``A`` (length^2).

    Returns
    -------
    (2, 2) float
        Stress (force / length).
    """
    return -np.einsum("c,ca,cb->ab", c.f * c.r, c.n, c.n) / area

"""Many force dipoles per packing from one factorisation: ``C(r)`` with statistics, and its length.

One dipole's bond-length-change profile (:mod:`granresp.response.correlation`)
is noisy, and a dipole near the cell centre samples one neighbourhood. Here
``n`` dipoles (:class:`~granresp.response.loads.dipole.Dipole`, periodic
boundary, unit magnitude) sit on backbone bonds spread over the cell — the bond
whose midpoint is nearest each point of a regular ``k × k`` grid in fractional
coordinates, ``k = ceil(sqrt(n))``, the first ``n`` distinct ones — and are
solved together: one factorisation of the periodic dynamical matrix, ``n``
right-hand sides (:meth:`granresp.linalg.system.LinearSystem.solve`). Each
response gives ``y_b = (dr_b / dr_0)^2`` on every bond ``b`` at distance ``r``
(minimum image, mean diameters) from its dipole's midpoint; the bins pool the
bonds of all dipoles (count-weighted), and the spread over dipoles gives each
bin's standard error and the peak length's.

A dipole's periodic images are all in the response: bonds are counted to half
the smaller cell height (:func:`~granresp.response.correlation.reach`), where a
bond is as near an image as the dipole itself. With ``images=True`` they are
divided out: the continuum twin of each dipole — a point dipole in isotropic
elasticity with the packing's K and G — has the bond strain ``e_inf`` in the
plane (:func:`continuum.analytic.dipole_bond_strain`) and ``e_inf + Delta`` in
the periodic cell (:func:`continuum.analytic.periodic_dipole_images`), at each
bond's midpoint and along its direction; each bin's ``C`` is multiplied by
``sum e_inf^2 / sum (e_inf + Delta)^2`` over its bonds (all dipoles pooled),
the plane's profile of the same discrete response to the extent that the
images act as in the continuum. Far from the dipole the corrected ``r^4 C`` of
a continuum-like solid is flat up to half the cell instead of bending with the
images.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from continuum.analytic import dipole_bond_strain, periodic_dipole_images

from ..core import checks
from ..core.cell import cell_heights
from ..core.reprs import one_line
from ..linalg.solvers import SolverInfo
from ..linalg.system import linear_system
from .correlation import BondCorrelation, peak_length
from .geometry import contact_midpoints, distances_from_point
from .moduli import elastic_moduli

__all__ = ["DipoleEnsemble", "spread_contacts", "dipole_ensemble"]


@dataclass(frozen=True, eq=False)
class DipoleEnsemble:
    """``C(r)`` of ``n`` dipoles on one packing, pooled, with their spread.

    Attributes
    ----------
    contacts : (n,) int
        The dipoles' bonds (indices into ``packing.backbone``).
    mean : BondCorrelation
        The count-weighted pool of every dipole's bonds (``C`` dimensionless, ``r`` in ``<d>``).
    C : (n, B)
        Each dipole's ``C`` per bin (NaN in its empty bins).
    count : (n, B)
        Each dipole's bonds per bin.
    C_stderr : (B,)
        Standard error of ``mean.C`` over dipoles (NaN with fewer than two in a bin).
    peak_length : float
        :func:`~granresp.response.correlation.peak_length` of the pool (``<d>``).
    peak_lengths : (n,)
        Each dipole's own peak length (``<d>``; NaN where it has none).
    image_factor : (B,) or None
        With ``images=True``: ``sum e_inf^2 / sum e_per^2`` per bin (module docstring); None otherwise.
    corrected : BondCorrelation or None
        ``mean`` with ``C`` (and ``r4C``) multiplied by ``image_factor``; None without ``images``.
    peak_length_corrected : float
        :func:`~granresp.response.correlation.peak_length` of ``corrected`` (NaN without ``images``).
    solver_info : SolverInfo
        The one solve (``n`` right-hand sides).
    prestress : bool
    """

    contacts: np.ndarray
    mean: BondCorrelation
    C: np.ndarray
    count: np.ndarray
    C_stderr: np.ndarray
    peak_length: float
    peak_lengths: np.ndarray
    image_factor: np.ndarray | None
    corrected: BondCorrelation | None
    peak_length_corrected: float
    solver_info: SolverInfo
    prestress: bool

    @property
    def n(self) -> int:
        return len(self.contacts)

    def __repr__(self) -> str:
        return one_line(
            "DipoleEnsemble",
            dipoles=self.n,
            bins=len(self.mean.count),
            peak_length=self.peak_length,
            prestress=self.prestress,
        )


def spread_contacts(packing, n: int) -> np.ndarray:
    """``n`` distinct backbone bonds spread over the cell: nearest the points of a ``k × k`` fractional grid.

    ``k = ceil(sqrt(n))``; grid points ``cell @ ((i + 1/2) / k, (j + 1/2) / k)``; each takes the
    bond whose midpoint is nearest (minimum image) among those not yet taken, in row order, and
    the first ``n`` are returned.

    Parameters
    ----------
    packing : Packing
        The packing.
    n : int
        Number of bonds, >= 1.

    Returns
    -------
    (n,) int
        Indices into ``packing.backbone``.

    Raises
    ------
    ValueError
        ``n`` < 1 or more than the packing's backbone bonds.
    """
    n = checks.integer("n", n, 1)
    c = packing.backbone
    if n > len(c):
        raise ValueError(f"n = {n} dipoles need as many backbone bonds; the packing has {len(c)}")
    k = math.ceil(math.sqrt(n))
    g = (np.arange(k) + 0.5) / k
    points = np.stack(np.meshgrid(g, g, indexing="ij"), axis=-1).reshape(-1, 2) @ np.asarray(packing.cell).T
    mid = contact_midpoints(packing, c)
    taken = np.zeros(len(c), bool)
    out = []
    for p in points[:n]:  # a loop over the n grid points (not over particles)
        d2 = (distances_from_point(packing, p, mid) ** 2).sum(axis=1)
        d2[taken] = np.inf
        b = int(np.argmin(d2))
        taken[b] = True
        out.append(b)
    return np.asarray(out, dtype=np.int64)


def dipole_ensemble(
    packing,
    n: int = 64,
    edges=None,
    *,
    bins: int = 24,
    spacing: str = "log",
    prestress: bool = True,
    solver: str = "auto",
    tol: float = 1e-10,
    images: bool = False,
) -> DipoleEnsemble:
    """``C(r)`` of ``n`` unit dipoles spread over the periodic cell, from one factorisation (module docstring).

    Parameters
    ----------
    packing : Packing
        Force-balanced and jammed (checked).
    n : int
        Number of dipoles (default 64; at most the backbone's bonds).
    edges : (B+1,) array, optional
        Increasing bin edges in ``<d>``; default ``bins`` bins from 1 to half the smaller cell
        height, equal in ``log r`` (``spacing="log"``) or ``r`` (``"linear"``).
    bins : int
    spacing : {"log", "linear"}
    prestress : bool
        Keep the ``-(f/r) u_perp^2`` term of the dynamical matrix.
    solver : {"auto", "direct", "amg"}
    tol : float
        Relative residual asked of the solve.
    images : bool
        Divide the periodic images out of ``C`` (module docstring; needs the packing's moduli,
        :func:`~granresp.response.moduli.elastic_moduli` with the same ``prestress``).

    Returns
    -------
    DipoleEnsemble
    """
    checks.packing(packing)
    solver, tol = checks.solver_name(solver), checks.tolerance(tol)
    contacts = spread_contacts(packing, n)
    d_mean = 2.0 * packing.mean_radius
    reach = 0.5 * float(cell_heights(packing.cell).min()) / d_mean
    if edges is None:
        if spacing not in ("log", "linear"):
            raise ValueError(f"spacing must be 'log' or 'linear', got {spacing!r}")
        bins = checks.integer("bins", bins, 1)
        if not reach > 1.0:
            raise ValueError(f"half the cell is only {reach:.3g} <d>: no bins above 1 <d>")
        edges = (np.geomspace if spacing == "log" else np.linspace)(1.0, reach, bins + 1)
    edges = np.asarray(edges, float)
    if edges.ndim != 1 or len(edges) < 2 or not np.all(np.isfinite(edges)) or np.any(np.diff(edges) <= 0):
        raise ValueError("edges must be an increasing, finite 1-D array of at least two bin edges (in <d>)")

    c = packing.backbone
    system = linear_system(packing, prestress=prestress, solver=solver)
    # unit dipoles: -n on i, +n on j of each bond (zero net force: no balancing needed)
    k = len(contacts)
    F = np.zeros((packing.n, 2, k))
    cols = np.arange(k)
    F[c.i[contacts], :, cols] -= c.n[contacts]
    F[c.j[contacts], :, cols] += c.n[contacts]
    U, info = system.solve(F[system.free].reshape(-1, k), tol=tol)
    u = np.zeros((packing.n, 2, k))
    u[system.free] = U.reshape(-1, 2, k)
    u_par = np.einsum("mak,ma->mk", u[c.j] - u[c.i], c.n)  # (M, k): each bond's length change, each dipole
    dr0 = u_par[contacts, cols]
    if not np.all(np.isfinite(dr0) & (dr0 != 0)):
        raise ValueError("a dipole's own bond does not change length: C(r) is undefined")
    y = (u_par / dr0) ** 2

    mid = contact_midpoints(packing, c)
    nb = len(edges) - 1
    count = np.zeros((k, nb))
    sy = np.zeros((k, nb))
    sr = np.zeros((k, nb))
    s_inf = np.zeros(nb)
    s_per = np.zeros(nb)
    if images:
        m = elastic_moduli(packing, prestress=prestress, solver=solver)
        K, G = float(m.K), float(m.G)
        if not (K > 0 and G > 0):
            raise ValueError(f"images need a solid with K > 0 and G > 0 (the continuum twin), got K = {K}, G = {G}")
        delta = periodic_dipole_images(K, G, packing.cell)
    for a, b in enumerate(contacts):  # a loop over the dipoles; each is vectorised over the bonds
        rel = distances_from_point(packing, mid[b], mid)
        r = np.sqrt((rel**2).sum(axis=1)) / d_mean
        sel = (r >= edges[0]) & (r < edges[-1]) & (r < reach)
        sel[b] = False
        kb = np.digitize(r[sel], edges) - 1
        count[a] = np.bincount(kb, minlength=nb)
        sy[a] = np.bincount(kb, y[sel, a], nb)
        sr[a] = np.bincount(kb, r[sel], nb)
        if images:
            e_inf = dipole_bond_strain(K, G, rel[sel], c.n[b], c.n[sel])
            e_per = e_inf + delta(rel[sel], c.n[b], c.n[sel])
            s_inf += np.bincount(kb, e_inf**2, nb)
            s_per += np.bincount(kb, e_per**2, nb)
    with np.errstate(invalid="ignore", divide="ignore"):
        C_each = sy / count
        r_each = sr / count
        tot = count.sum(axis=0)
        C = sy.sum(axis=0) / tot
        rm = sr.sum(axis=0) / tot
        good = count > 0
        m = good.sum(axis=0)
        dev = np.where(good, C_each - C, 0.0)
        C_se = np.where(m >= 2, np.sqrt((dev**2).sum(axis=0) / np.maximum(m - 1, 1) / np.maximum(m, 1)), np.nan)
    mean = BondCorrelation(edges=edges, count=tot, C=C, r=rm, r4C=rm**4 * C)
    peaks = np.array([_peak_or_nan(r_each[a], r_each[a] ** 4 * C_each[a], count[a]) for a in range(k)])
    factor = corrected = None
    if images:
        with np.errstate(invalid="ignore", divide="ignore"):
            factor = np.where(tot > 0, s_inf / s_per, np.nan)
        corrected = BondCorrelation(edges=edges, count=tot, C=C * factor, r=rm, r4C=rm**4 * C * factor)
    return DipoleEnsemble(
        contacts=contacts,
        mean=mean,
        C=C_each,
        count=count,
        C_stderr=C_se,
        peak_length=_peak_or_nan(rm, mean.r4C, tot),
        peak_lengths=peaks,
        image_factor=factor,
        corrected=corrected,
        peak_length_corrected=_peak_or_nan(rm, corrected.r4C, tot) if images else float("nan"),
        solver_info=info,
        prestress=bool(prestress),
    )


def _peak_or_nan(r, r4C, count) -> float:
    try:
        return peak_length(r, r4C, count)
    except ValueError:
        return float("nan")

"""Bond-length-change profile of a force dipole: ``C(r)`` and the length ``l_c`` (Lerner et al. 2014).

Lerner, DeGiuli, Düring & Wyart, "Breakdown of continuum elasticity in
amorphous solids", Soft Matter (2014), arXiv:1312.2146. For the response to a
:class:`~granresp.response.loads.dipole.Dipole` on bond ``0``, every other backbone
bond ``b`` changes length by ``dr_b = u_par[b] = (u_j - u_i) . n`` (length).
Over bonds whose midpoints lie at distance ``r`` (minimum image, in mean
diameters ``<d> = 2 <R>``) from the dipole's midpoint,

    C(r) = < dr_b^2 > / dr_0^2,

normalised by the squared length change ``dr_0`` of the dipole's own bond, so
that ``C`` is dimensionless and independent of the dipole's magnitude. In
continuum elasticity the strain of a dipole decays as ``1/r^2``, so
``r^4 C(r)`` is flat far from it; near jamming it peaks at ``l_c ~ dz^(-1/2)``
(:func:`peak_length`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.cell import cell_heights
from ..core.reprs import one_line
from .geometry import contact_midpoints, default_contact, distances_from_point
from .loads.dipole import Dipole

__all__ = [
    "BondCorrelation",
    "reach",
    "bond_correlation",
    "bond_distances",
    "correlation_edges",
    "peak_length",
    "mean_correlation",
]

_SPACINGS = ("log", "linear")


@dataclass(frozen=True, eq=False)
class BondCorrelation:
    """``C(r)`` of one dipole response, or the count-weighted mean of several.

    Attributes
    ----------
    edges : (B+1,)
        Bin edges in mean diameters ``<d>``, increasing.
    count : (B,)
        Number of bonds per bin (float: summed over realisations).
    C : (B,)
        Mean ``dr_b^2 / dr_0^2`` per bin (dimensionless); NaN in empty bins.
    r : (B,)
        Mean distance of the bonds in the bin (``<d>``); NaN in empty bins.
    r4C : (B,)
        ``r**4 * C`` (``<d>^4``); NaN in empty bins.
    """

    edges: np.ndarray
    count: np.ndarray
    C: np.ndarray
    r: np.ndarray
    r4C: np.ndarray

    def __repr__(self) -> str:
        return one_line(
            "BondCorrelation", bins=len(self.count), bonds=float(np.sum(self.count)), r_max=float(self.edges[-1])
        )


def correlation_edges(packing, response, bins: int = 24, spacing: str = "log") -> np.ndarray:
    """Default bin edges (``<d>``): from 1 to the reach of the response (:func:`reach`).

    ``bins`` bins equal in ``log r`` (``"log"``) or in ``r`` (``"linear"``). They
    depend on the packing; to average realisations (:func:`mean_correlation`)
    give every one the same ``edges``.

    Parameters
    ----------
    packing : Packing
        The packing ``response`` was computed on.
    response : Response
        The response to a :class:`~granresp.response.loads.dipole.Dipole`.
    bins : int
        Number of bins, >= 1.
    spacing : {"log", "linear"}
        Equal in ``log r`` or in ``r``.

    Returns
    -------
    (bins + 1,) float
        Increasing bin edges (``<d>``).
    """
    if isinstance(bins, (bool, np.bool_)) or not isinstance(bins, (int, np.integer)) or bins < 1:
        raise ValueError(f"bins must be an integer >= 1, got {bins!r}")
    if spacing not in _SPACINGS:
        raise ValueError(f"spacing must be one of {_SPACINGS}, got {spacing!r}")
    r_max = reach(packing, response)
    if not r_max > 1.0:
        raise ValueError(f"the response reaches only {r_max:.3g} <d> from the dipole: no bins above 1 <d>")
    grid = np.geomspace if spacing == "log" else np.linspace
    return grid(1.0, r_max, int(bins) + 1)


def reach(packing, response) -> float:
    """How far from the dipole bonds are counted (``<d>``): the clamp radius, or half the smaller cell height.

    Beyond the clamp the grains are held (their bonds do not change length);
    beyond half the cell a bond is nearer another periodic image of the dipole.

    Parameters
    ----------
    packing : Packing
        The packing ``response`` was computed on.
    response : Response
        The response to a dipole.

    Returns
    -------
    float
        The reach (``<d>``).
    """
    rc = _dipole(response).resolve(packing).radius
    return (rc if rc is not None else 0.5 * float(cell_heights(packing.cell).min())) / (2.0 * packing.mean_radius)


def bond_distances(packing, response):
    """Distance ``r`` of every backbone bond's midpoint from the dipole's (``<d>``), and its contact index.

    Parameters
    ----------
    packing : Packing
        The packing ``response`` was computed on.
    response : Response
        The response to a dipole.

    Returns
    -------
    r : (M,)
        Minimum-image distances in mean diameters (0 for the dipole's own bond).
    contact : int
        The dipole's bond (index into ``packing.backbone``, as ``response.contacts``).
    """
    load = _dipole(response)
    b = default_contact(packing) if load.contact is None else load.contact
    mid = contact_midpoints(packing, response.contacts)
    rel = distances_from_point(packing, mid[b], mid)
    return np.sqrt((rel**2).sum(axis=1)) / (2.0 * packing.mean_radius), b


def bond_correlation(packing, response, edges=None, *, bins: int = 24, spacing: str = "log") -> BondCorrelation:
    """The bond-length-change profile ``C(r)`` of a dipole response (module docstring).

    Parameters
    ----------
    packing : Packing
        The packing ``response`` was computed on.
    response : Response
        The response to a :class:`~granresp.response.loads.dipole.Dipole`.
    edges : (B+1,) array, optional
        Increasing bin edges in ``<d>``; default :func:`correlation_edges` ``(bins, spacing)``.
    bins : int
    spacing : {"log", "linear"}

    Returns
    -------
    BondCorrelation
        Bonds outside ``[edges[0], edges[-1])``, beyond :func:`reach` (bins
        there stay empty or partly filled) and the dipole's own bond are left out.

    Raises
    ------
    ValueError
        Not a dipole response, bad edges, or a dipole bond that does not change
        length (nothing to normalise by, e.g. ``magnitude = 0``).
    """
    if edges is None:
        edges = correlation_edges(packing, response, bins, spacing)
    edges = np.asarray(edges, float)
    if edges.ndim != 1 or len(edges) < 2 or not np.all(np.isfinite(edges)) or np.any(np.diff(edges) <= 0):
        raise ValueError("edges must be an increasing, finite 1-D array of at least two bin edges (in <d>)")
    r, b = bond_distances(packing, response)
    dr0 = float(response.u_par[b])
    if not (np.isfinite(dr0) and dr0 != 0.0):
        raise ValueError(f"the dipole's own bond {b} does not change length (u_par = {dr0!r}): C(r) is undefined")
    # the normalisation makes C dimensionless and independent of the dipole's magnitude
    y = (np.asarray(response.u_par, float) / dr0) ** 2
    sel = (r >= edges[0]) & (r < edges[-1]) & (r < reach(packing, response))
    sel[b] = False
    k = np.digitize(r[sel], edges) - 1
    nb = len(edges) - 1
    count = np.bincount(k, minlength=nb).astype(float)
    with np.errstate(invalid="ignore", divide="ignore"):
        C = np.bincount(k, y[sel], nb) / count
        rm = np.bincount(k, r[sel], nb) / count
    return BondCorrelation(edges=edges, count=count, C=C, r=rm, r4C=rm**4 * C)


def mean_correlation(corrs) -> BondCorrelation:
    """Count-weighted mean of several :class:`BondCorrelation` on the same edges (C and r per bin).

    Parameters
    ----------
    corrs : iterable of BondCorrelation
        Profiles on identical edges (e.g. realisations).

    Returns
    -------
    BondCorrelation
        Summed counts; ``C`` and ``r`` averaged with the counts as weights.
    """
    corrs = list(corrs)
    if not corrs:
        raise ValueError("no bond correlations to average")
    e = np.asarray(corrs[0].edges)
    if any(not np.array_equal(np.asarray(c.edges), e) for c in corrs):
        raise ValueError("bond correlations with different edges cannot be averaged")
    count = np.sum([np.asarray(c.count, float) for c in corrs], axis=0)
    # empty bins hold NaN: they carry zero weight
    sC = np.sum([np.where(c.count > 0, c.C * c.count, 0.0) for c in corrs], axis=0)
    sr = np.sum([np.where(c.count > 0, c.r * c.count, 0.0) for c in corrs], axis=0)
    with np.errstate(invalid="ignore", divide="ignore"):
        C, r = sC / count, sr / count
    return BondCorrelation(edges=e, count=count, C=C, r=r, r4C=r**4 * C)


def peak_length(r, r4C, count=None) -> float:
    """Position of the maximum of ``r^4 C(r)`` (units of ``r``, e.g. ``<d>``): the length ``l_c``.

    The largest of the finite, positive values (bins with ``count > 0`` if
    ``count`` is given), refined by the vertex of the parabola through
    ``(log r, log r4C)`` of that bin and its two neighbours among those values
    (a log-normal bump is exactly such a parabola); the bin's ``r`` when it is
    the first or last, or the parabola does not open downwards.

    Parameters
    ----------
    r : (B,) float
        Bin positions (e.g. :attr:`BondCorrelation.r`).
    r4C : (B,) float
        ``r^4 C(r)`` per bin.
    count : (B,) float, optional
        Bonds per bin; bins with none are left out.

    Returns
    -------
    float
        ``l_c`` (units of ``r``).

    Raises
    ------
    ValueError
        No finite positive ``r4C`` (at a finite ``r > 0``), or mismatched shapes.
    """
    r, y = np.asarray(r, float), np.asarray(r4C, float)
    if r.shape != y.shape or r.ndim != 1:
        raise ValueError(f"r and r4C must be 1-D arrays of one shape, got {r.shape} and {y.shape}")
    ok = np.isfinite(r) & (r > 0) & np.isfinite(y) & (y > 0)
    if count is not None:
        count = np.asarray(count, float)
        if count.shape != r.shape:
            raise ValueError(f"count must have the shape of r {r.shape}, got {count.shape}")
        ok &= count > 0
    if not ok.any():
        raise ValueError("r4C has no finite positive value: no peak to locate")
    x, ly = np.log(r[ok]), np.log(y[ok])
    k = int(np.argmax(ly))
    if k == 0 or k == len(x) - 1:
        return float(np.exp(x[k]))
    c2, c1, _ = np.polyfit(x[k - 1 : k + 2], ly[k - 1 : k + 2], 2)
    if not c2 < 0:
        return float(np.exp(x[k]))
    return float(np.exp(np.clip(-c1 / (2 * c2), x[k - 1], x[k + 1])))


def _dipole(response) -> Dipole:
    load = getattr(response, "load", None)
    if not isinstance(load, Dipole):
        raise ValueError(f"bond_correlation needs the response to a Dipole, got the response to {load!r}")
    return load

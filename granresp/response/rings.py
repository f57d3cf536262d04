"""Ring analysis of the inflation response (paper Fig. 3b-d).

For every contact at distance ``r`` from the inflated grain (``r`` to the
contact point ``x_i + (R_i - delta/2) n``, minimum image), the radial part of
the force change is ``df_r = df (n . r_hat)^2``. Over concentric rings of
width ``dr`` (and over realisations) this gives the ring mean ``<df_r>(r)``
and the RMS fluctuation about it ``h(r)``.

Amplitude normalisation: the continuum twin (Lamé, clamped disk of radius
``R_c``) has radial stress ``sigma_rr = -2B (mu/r^2 + K/R_c^2)``, so
``<df_r>(r) = A (1/r^2 + c)``; ``A`` is fitted by linear least squares of
``<df_r>`` on ``(1/r^2, 1)`` over ``r_min <= r <= r_max`` (each ring weighted
by its number of contacts) and the normalised fluctuation is ``h / A`` — the
paper's "we normalise the forces by fitting the radial stress to the elastic
response". ``h r^2 / A`` then tends to a plateau (the relative fluctuations do
not decay), which the paper finds to grow as ``Delta z^-2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .geometry import distances_from

__all__ = [
    "loglog_slope",
    "RingStats",
    "ring_stats",
    "contact_radial",
    "combine",
    "fit_amplitude",
    "plateau",
    "crossover_length",
    "scaling_exponent",
]


@dataclass(frozen=True)
class RingStats:
    """Accumulated ring statistics (sums, so realisations combine by addition).

    Attributes
    ----------
    edges : (B+1,)
        Ring edges (length).
    count, sum, sumsq : (B,)
        Number of contacts, sum of ``df_r`` and of ``df_r^2`` per ring.
    delta_z : float
        Mean excess contact number of the packings accumulated.
    realisations : int
    """

    edges: np.ndarray
    count: np.ndarray
    sum: np.ndarray
    sumsq: np.ndarray
    delta_z: float
    realisations: int

    @property
    def r(self) -> np.ndarray:
        """Ring centres (length)."""
        return 0.5 * (self.edges[1:] + self.edges[:-1])

    @property
    def mean(self) -> np.ndarray:
        """``<df_r>(r)`` (force); NaN in empty rings."""
        with np.errstate(invalid="ignore", divide="ignore"):
            return self.sum / self.count

    @property
    def h(self) -> np.ndarray:
        """RMS fluctuation ``sqrt(<df_r^2> - <df_r>^2)`` (force); NaN in empty rings."""
        with np.errstate(invalid="ignore", divide="ignore"):
            var = self.sumsq / self.count - self.mean**2
        return np.sqrt(np.maximum(var, 0.0))


def ring_stats(packing, response, particle: int, edges) -> RingStats:
    """Ring statistics of one inflation response about ``particle``.

    Parameters
    ----------
    packing : Packing
        The packing ``response`` was computed on.
    response : Response
        The response to an :class:`~granresp.Inflation` of ``particle``.
    particle : int
        The inflated grain.
    edges : (B+1,) array
        Increasing ring edges (length).

    Returns
    -------
    RingStats
        Counts, sums and sums of squares of ``df_r`` per ring, with the packing's ``delta_z``.
    """
    edges = np.asarray(edges, float)
    if edges.ndim != 1 or len(edges) < 2 or np.any(np.diff(edges) <= 0):
        raise ValueError("edges must be an increasing 1-D array of at least two ring edges")
    r, dfr = contact_radial(packing, response, particle)
    sel = (r >= edges[0]) & (r < edges[-1])
    b = np.searchsorted(edges, r[sel], side="right") - 1
    nb = len(edges) - 1
    return RingStats(
        edges=edges,
        count=np.bincount(b, minlength=nb).astype(float),
        sum=np.bincount(b, dfr[sel], nb),
        sumsq=np.bincount(b, dfr[sel] ** 2, nb),
        delta_z=float(packing.delta_z),
        realisations=1,
    )


def contact_radial(packing, response, particle: int):
    """Distance ``r`` (length) of every contact point from ``particle``, and ``df_r`` (force).

    The grain's own contacts are left out (they carry the imposed load).

    Parameters
    ----------
    packing : Packing
        The packing ``response`` was computed on.
    response : Response
        The response (usually to an inflation of ``particle``).
    particle : int
        The centre grain.

    Returns
    -------
    r : (M',) float
        Distances of the contact points (length).
    df_r : (M',) float
        ``df (n . r_hat)^2`` per contact (force).
    """
    c = response.contacts
    rel = distances_from(packing, particle)
    point = rel[c.i] + (packing.radii[c.i] - 0.5 * c.delta)[:, None] * c.n
    r = np.sqrt((point**2).sum(axis=1))
    own = (c.i == particle) | (c.j == particle)
    rhat = point[~own] / r[~own, None]
    dfr = response.df[~own] * np.einsum("ca,ca->c", c.n[~own], rhat) ** 2
    return r[~own], dfr


def combine(stats) -> RingStats:
    """Sum ring statistics of several realisations (same edges).

    Parameters
    ----------
    stats : iterable of RingStats
        One per realisation, on identical edges.

    Returns
    -------
    RingStats
        The sums, with the realisation-weighted mean ``delta_z``.
    """
    stats = list(stats)
    if not stats:
        raise ValueError("no ring statistics to combine")
    e = stats[0].edges
    if any(not np.array_equal(s.edges, e) for s in stats):
        raise ValueError("ring statistics with different edges cannot be combined")
    n = sum(s.realisations for s in stats)
    return RingStats(
        edges=e,
        count=sum(s.count for s in stats),
        sum=sum(s.sum for s in stats),
        sumsq=sum(s.sumsq for s in stats),
        delta_z=float(sum(s.delta_z * s.realisations for s in stats) / n),
        realisations=n,
    )


def fit_amplitude(stats: RingStats, r_min: float, r_max: float) -> tuple[float, float]:
    """Fit ``<df_r> = A (1/r^2) + C`` over ``r_min <= r <= r_max``; returns ``(A, C)``.

    Least squares over the populated rings, each weighted by its number of contacts.

    Parameters
    ----------
    stats : RingStats
        The ring statistics.
    r_min, r_max : float
        The fitting range (length).

    Returns
    -------
    A, C : float
        Amplitude (force x length^2) and constant (force).
    """
    r, m = stats.r, stats.mean
    sel = (r >= r_min) & (r <= r_max) & (stats.count > 0)
    if sel.sum() < 2:
        raise ValueError(f"fewer than two populated rings in [{r_min}, {r_max}] to fit the amplitude")
    X = np.column_stack([1.0 / r[sel] ** 2, np.ones(sel.sum())])
    w = np.sqrt(stats.count[sel])  # rings with more contacts are better determined
    coef, *_ = np.linalg.lstsq(X * w[:, None], m[sel] * w, rcond=None)
    return float(coef[0]), float(coef[1])


def plateau(stats: RingStats, amplitude: float, r_min: float, r_max: float) -> float:
    """Median of ``h r^2 / A`` over ``r_min <= r <= r_max`` (dimensionless).

    Parameters
    ----------
    stats : RingStats
        The ring statistics.
    amplitude : float
        ``A`` of :func:`fit_amplitude`.
    r_min, r_max : float
        The range (length).

    Returns
    -------
    float
        The plateau value.
    """
    r = stats.r
    sel = (r >= r_min) & (r <= r_max) & (stats.count > 0)
    return float(np.median(stats.h[sel] * r[sel] ** 2 / abs(amplitude)))


def crossover_length(stats: RingStats, amplitude: float, plateau_value: float) -> float:
    """Radius at which ``h r^2 / A`` first reaches half its plateau (length).

    The fluctuations build up over ``l*``; this half-rise radius is one
    operational definition of it (expected ``~ 1/Delta z``). Interpolated
    linearly in ``log r`` between the last ring below half the plateau and the
    first at or above it (so it is not quantised by the ring width); the
    first ring's radius if that one already reaches it, NaN if none does.

    Parameters
    ----------
    stats : RingStats
        The ring statistics.
    amplitude : float
        ``A`` of :func:`fit_amplitude`.
    plateau_value : float
        The plateau of :func:`plateau`.

    Returns
    -------
    float
        The half-rise radius (length), or NaN.
    """
    populated = stats.count > 0
    r, y = stats.r[populated], (stats.h * stats.r**2 / abs(amplitude))[populated]
    half = 0.5 * plateau_value
    ok = np.flatnonzero(y >= half)
    if not len(ok):
        return float("nan")
    k = int(ok[0])
    if k == 0:
        return float(r[0])
    t = (half - y[k - 1]) / (y[k] - y[k - 1])
    return float(np.exp(np.log(r[k - 1]) + t * (np.log(r[k]) - np.log(r[k - 1]))))


def collapse_exponent(curves, betas=np.linspace(0.0, 2.0, 81)) -> tuple[float, float]:  # noqa: B008 (read only)
    """The ``beta`` for which curves ``y(r)`` at several ``Delta z`` collapse on ``r Delta z^beta``.

    Each curve is ``log y`` against ``x = log r + beta log Delta z``. The curves
    are ordered by ``Delta z`` and each is compared with its neighbour over
    their own overlap in ``x`` (32 points): the misfit is the mean over the
    neighbouring pairs of the variance between the two, minimised over
    ``betas`` and refined by a parabola through the best three. A ``beta``
    at which some neighbouring pair overlaps by less than a factor ``e`` is
    not admitted. Neighbours rather than one range common to all curves:
    curves that each span a factor ``e^3`` over a ``Delta z`` range of
    ``e^4`` share no common range once ``beta > 1/2``, which would censor the
    search at the very values it has to tell apart. ``beta = 1``: one length
    ``l* ~ 1/Delta z`` (the paper's Fig. 3c, no vertical rescaling).

    Parameters
    ----------
    curves : sequence of (delta_z, r, y)
        ``r`` increasing (length), ``y > 0`` (e.g. ``h / A``); at least two curves.
    betas : array
        The search grid.

    Returns
    -------
    (beta, misfit) : float
        NaN if at no ``beta`` every neighbouring pair overlaps by a factor ``e``.
    """
    curves = [(float(dz), np.asarray(r, float), np.asarray(y, float)) for dz, r, y in curves]
    if len(curves) < 2:
        raise ValueError("need at least two curves to collapse")
    curves = [(dz, r[(y > 0) & np.isfinite(y)], y[(y > 0) & np.isfinite(y)]) for dz, r, y in curves]
    curves.sort(key=lambda c: c[0])

    def misfit(beta):
        xs = [(np.log(r) + beta * np.log(dz), np.log(y)) for dz, r, y in curves]
        v = []
        for (xa, ya), (xb, yb) in zip(xs[:-1], xs[1:]):
            if xa.size < 2 or xb.size < 2:
                return np.inf
            lo, hi = max(xa[0], xb[0]), min(xa[-1], xb[-1])
            if hi - lo < 1.0:
                return np.inf
            g = np.linspace(lo, hi, 32)
            v.append(np.mean((np.interp(g, xa, ya) - np.interp(g, xb, yb)) ** 2) / 4.0)  # variance of two
        return float(np.mean(v))

    betas = np.asarray(betas, float)
    v = np.array([misfit(b) for b in betas])
    if not np.isfinite(v).any():
        return float("nan"), float("nan")
    k = int(np.argmin(v))
    if 0 < k < len(betas) - 1 and np.all(np.isfinite(v[k - 1 : k + 2])):
        c = np.polyfit(betas[k - 1 : k + 2], v[k - 1 : k + 2], 2)
        if c[0] > 0:
            b = float(np.clip(-c[1] / (2 * c[0]), betas[k - 1], betas[k + 1]))
            return b, misfit(b)
    return float(betas[k]), float(v[k])


def loglog_slope(x, y) -> float:
    """Least-squares slope of ``log y`` on ``log x``.

    NaN if fewer than two positive, finite points, or if their ``x`` span less than a relative
    1e-9 (realisations of one target pressure: a slope there is round-off, not a law).

    Parameters
    ----------
    x, y : array_like
        The points; non-positive or non-finite ones are left out.

    Returns
    -------
    float
        The slope, or NaN.
    """
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    if ok.sum() < 2:
        return float("nan")
    lx, ly = np.log(x[ok]), np.log(y[ok])
    if np.ptp(lx) <= 1e-9:
        return float("nan")
    dx = lx - lx.mean()
    return float(dx @ (ly - ly.mean()) / (dx @ dx))


def scaling_exponent(x, y) -> tuple[float, float]:
    """Least-squares slope of ``log y`` against ``log x`` and its standard error.

    Parameters
    ----------
    x, y : array_like
        At least two positive points.

    Returns
    -------
    slope, stderr : float
        The slope and its standard error (NaN with two points).
    """
    lx, ly = np.log(np.asarray(x, float)), np.log(np.asarray(y, float))
    if len(lx) < 2:
        raise ValueError("need at least two points to fit an exponent")
    A = np.column_stack([lx, np.ones_like(lx)])
    coef, res, *_ = np.linalg.lstsq(A, ly, rcond=None)
    dof = len(lx) - 2
    if dof > 0:
        s2 = float(np.sum((ly - A @ coef) ** 2)) / dof
        se = float(np.sqrt(s2 * np.linalg.inv(A.T @ A)[0, 0]))
    else:
        se = float("nan")
    return float(coef[0]), se

"""Fit coarse-grained inflation responses to the Lamé solution: ``fit_inflation``.

Each realisation inflates its central grain inside a clamped disk of radius
``R_c``; stress change and displacement are coarse-grained on offsets from
that grain and ensemble-averaged, as for :func:`granresp.fit_moduli`.

The continuum twin is the clamped annulus with a radially displaced hole
(:func:`continuum.inflation`), whose exact solution is Lamé's
(:mod:`continuum.analytic`)::

    u     = B x (1/r^2 - 1/R^2)
    sigma = -2 B (K/R^2) I - 2 B G (2 n⊗n - I) / r^2        (Cauchy, tension > 0)

The displacement shape does not depend on the moduli, so the fit is linear:
with the coarse-grained stress modelled as ``sigma - p tr(eps) I`` (the
kernel-advection term that :func:`granresp.coarse_grain` omits, see
:mod:`granresp.fit.point`; here ``tr eps = -2B/R^2``), the three unknowns
``B``, ``B G_phys`` and ``B (K_phys - p)`` enter linearly and one weighted
linear least-squares solve gives them. ``B`` (length^2) is the strength of
the dilation the inflated grain imposes on its surroundings — fixed by the
displacement — the ``1/r^2`` (deviatoric) stress fixes ``G`` and the uniform
(isotropic) stress set up by the clamp fixes ``K``. Both moduli therefore
come from one inflation, unlike the paper, which used the radial stress only
to normalise ``df_r`` (Fig. 3b–d): that normalisation is
``stress_amplitude = -2 B G_phys``, the coefficient of ``1/r^2`` in
``sigma_rr``.

Because every term is harmonic away from the origin, smoothing with a
radially symmetric kernel (Gaussian truncated at 3 w) leaves the Lamé fields
unchanged at ``r > 3 w``: no smeared twin is needed. Defaults and moduli
conventions (``K_phys = K + p/2``, ``G_phys = G - p/2``) are those of
:mod:`granresp.fit.point`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

import continuum

from ..coarse.fields import Fields, ensemble_average, fields_around
from ..core import checks
from ..core.bootstrap import resample
from ..core.units import UnitSystem
from ..response import Inflation, default_particle
from ..response.boundary import Clamped
from ..response.loads import respond
from .common import (
    annulus_offsets,
    clamp_defaults,
    ensemble_arguments,
    ensemble_units,
    expanded_percentiles,
    modulus_unit,
    reduce_moduli,
    twin_offset,
    weights,
)

__all__ = ["InflationFit", "fit_inflation", "fit_lame_fields", "lame_basis"]


@dataclass(frozen=True, eq=False)
class InflationFit:
    """Moduli and dilation strength fitted to an (ensemble-averaged) inflation response.

    Attributes
    ----------
    K, G : float
        Energy-convention moduli (compare ``elastic_moduli(...).K, .G``), in the stress unit of
        ``units`` (the unit of ``Packing.reduced_pressure``; :mod:`granresp.core.units`).
    K_phys, G_phys : float
        Stress–strain moduli, fitted directly (same unit).
    B : float
        Lamé coefficient of ``u_r = B (1/r - r/R^2)`` per unit ``dR`` (length^2 per length).
    stress_amplitude : float
        ``-2 B G_phys``: ``sigma_rr`` falls off as ``stress_amplitude / r^2`` (internal
        force·length per unit ``dR``, like ``fit_stress``).
    K_ci, G_ci, B_ci : (2,) float
        95% bootstrap intervals over realisations (NaN for one packing); ``K_ci``, ``G_ci`` in
        the stress unit of ``units``.
    residual : dict
        Relative RMS misfit ``|data - fit| / |data|`` of ``"stress"`` and ``"displacement"``.
    mean, stderr : Fields
        Ensemble-averaged coarse-grained fields at ``offsets`` and their standard errors.
    offsets : (M, 2)
        Field points relative to the inflated grain (length).
    fit_stress, fit_displacement : (M, 2, 2), (M, 2)
        The fitted Lamé fields at ``offsets`` for the given ``dR`` (compare ``mean``; the
        stress less the advection term).
    clamp_radius, twin_radius : float
        ``R_c`` of the discrete clamp and ``R`` of the twin's clamped circle (length).
    width, r_min, r_max, dR : float
        Internal lengths.
    pressure : float
        Mean pressure of the realisations (stress unit of ``units``).
    realisations : int
    bootstrap : (n_bootstrap, 3)
        Bootstrap samples of ``(K, G, B)`` (``K``, ``G`` in the stress unit of ``units``).
    units : UnitSystem
        The packings' unit system. ``mean``, ``stderr``, ``offsets``, ``fit_stress`` and
        ``fit_displacement`` are in internal units.
    """

    K: float
    G: float
    K_phys: float
    G_phys: float
    B: float
    stress_amplitude: float
    K_ci: np.ndarray
    G_ci: np.ndarray
    B_ci: np.ndarray
    residual: dict
    mean: Fields
    stderr: Fields
    offsets: np.ndarray
    fit_stress: np.ndarray
    fit_displacement: np.ndarray
    clamp_radius: float
    twin_radius: float
    width: float
    r_min: float
    r_max: float
    pressure: float
    dR: float
    realisations: int
    bootstrap: np.ndarray = field(repr=False)
    units: UnitSystem | None = None

    boundary = Clamped.name

    @property
    def unit(self) -> str:
        """Name of the unit of ``K``, ``G`` and ``pressure``."""
        return modulus_unit(self.units)

    def __repr__(self) -> str:
        return (
            f"InflationFit(K={self.K:.6g} {list(np.round(self.K_ci, 6))}, "
            f"G={self.G:.6g} {list(np.round(self.G_ci, 6))}, "
            f"K_phys={self.K_phys:.6g}, G_phys={self.G_phys:.6g}, B={self.B:.6g}, pressure={self.pressure:.6g}, "
            f"realisations={self.realisations}, unit={self.unit!r})"
        )

    @property
    def fe_stress(self):
        """Alias of ``fit_stress`` (the plotting functions of :mod:`granresp.plot.figures` take both fits)."""
        return self.fit_stress

    @property
    def fe_displacement(self):
        return self.fit_displacement

    @property
    def ratio(self) -> float:
        """``K_phys / G_phys``."""
        return self.K_phys / self.G_phys

    @property
    def fe(self):
        """The FE twin at the fitted values (:meth:`continuum`, computed on first use)."""
        if "_fe" not in self.__dict__:
            object.__setattr__(self, "_fe", self.continuum())
        return self.__dict__["_fe"]

    def continuum(self, **kwargs):
        """The FE twin (:func:`continuum.inflation`) at the fitted moduli and dilation.

        Hole radius ``r_min / 3`` (any radius inside the annulus' inner edge gives the
        same field outside it); keyword arguments go to :func:`continuum.inflation`. In internal
        units, like ``mean`` (the moduli times ``units.stress``).

        Parameters
        ----------
        **kwargs
            Discretisation options of :func:`continuum.inflation` (``mesh_size``, ``order``, ...).

        Returns
        -------
        continuum.Solution
            The Lamé twin's FE solution.
        """

        a = self.r_min / 3.0
        U = self.dR * self.B * (1.0 / a - a / self.twin_radius**2)
        s = self.units.stress if self.units is not None else 1.0
        return continuum.inflation(
            self.K_phys * s, self.G_phys * s, self.twin_radius, a, inner_displacement=U, **kwargs
        )


def lame_basis(offsets, clamp_radius):
    """The three unit Lamé fields at ``offsets`` (M, 2).

    Returns
    -------
    u1 : (M, 2)
        Displacement for ``B = 1``.
    sG : (M, 2, 2)
        Stress per unit ``B G``: ``-2 (2 n⊗n - I) / r^2``.
    sK : (M, 2, 2)
        Stress per unit ``B K``: ``-2 I / R^2``.
    """
    x = np.asarray(offsets, float)
    r2 = np.einsum("mi,mi->m", x, x)
    R2 = float(clamp_radius) ** 2
    nn = x[:, :, None] * x[:, None, :] / r2[:, None, None]
    eye = np.eye(2)[None]
    u1 = x * (1.0 / r2 - 1.0 / R2)[:, None]
    sG = -2.0 * (2.0 * nn - eye) / r2[:, None, None]
    sK = np.broadcast_to(-2.0 * eye / R2, nn.shape).copy()
    return u1, sG, sK


def _solve(s_d, u_d, ws, wu, basis):
    """Weighted linear least squares for ``(B, B G_phys, B (K_phys - p))``."""
    u1, sG, sK = (b.reshape(-1) for b in basis)
    nu, ns = u1.size, sG.size
    A = np.zeros((nu + ns, 3))
    A[:nu, 0] = np.sqrt(wu) * u1
    A[nu:, 1] = np.sqrt(ws) * sG
    A[nu:, 2] = np.sqrt(ws) * sK
    y = np.concatenate([np.sqrt(wu) * u_d, np.sqrt(ws) * s_d])
    coef, *_ = np.linalg.lstsq(A, y, rcond=None)
    return coef


def fit_inflation(
    packings,
    dR=1.0,
    width=None,
    clamp_radius=None,
    *,
    r_min=None,
    r_edge=None,
    spacing=None,
    n_bootstrap=200,
    solver="auto",
    seed=0,
    boundary_offset=None,
) -> InflationFit:
    """K, G and the dilation strength from fits of coarse-grained inflation responses.

    Parameters
    ----------
    packings : Packing or sequence of Packing
        Realisations at one pressure (force-balanced, jammed).
    dR : float
        Radius change of the inflated (central) grain (length); the response is linear in it.
    width, clamp_radius, r_min, r_edge, spacing :
        As :func:`granresp.fit_moduli`: Gaussian width (default one mean diameter), ``R_c``
        (default ``0.45 x`` the smallest cell height), annulus ``3 w <= r <= R_c - 2 w``,
        grid spacing ``w / 2``.
    n_bootstrap : int
        Bootstrap resamples of realisations for the intervals.
    solver : {"auto", "direct", "amg"}
        Linear solver of the discrete responses (:func:`granresp.respond`).
    seed : int
        Seed of the bootstrap resampling.
    boundary_offset : float, optional
        The twin is clamped at ``R = R_c + boundary_offset`` (default the mean radius: the held
        grains' centres lie beyond ``R_c``, on average half a spacing out).

    Returns
    -------
    InflationFit
        Moduli in the packings' unit system (``InflationFit.units``); fields in internal units.
    """
    packings, solver = ensemble_arguments(packings, solver, n_bootstrap)
    dR = checks.real("dR", dR)
    if dR == 0:
        raise ValueError("dR must be non-zero (the response is per unit dR)")
    w, rc, rmin, rmax = clamp_defaults(packings, width, clamp_radius, r_min, r_edge)
    offsets = annulus_offsets(rmin, rmax, 0.5 * w if spacing is None else float(spacing))

    per = []
    for pk in packings:
        c = default_particle(pk)
        r = respond(pk, Inflation(particle=c, dR=dR, boundary=Clamped(rc)), solver=solver)
        per.append(fields_around(pk, r, c, offsets, width=w, kernel="gaussian"))
    mean, err = ensemble_average(per)
    S = np.stack([f.dstress.reshape(-1) for f in per]) / dR
    U = np.stack([f.displacement.reshape(-1) for f in per]) / dR
    p = float(np.mean([pk.pressure for pk in packings]))
    R = rc + twin_offset(packings, boundary_offset)
    res = fit_lame_fields(S, U, offsets, R, p, n_bootstrap=n_bootstrap, seed=seed)
    res["fit_stress"], res["fit_displacement"] = dR * res["fit_stress"], dR * res["fit_displacement"]
    units = ensemble_units(packings)
    res = reduce_moduli(res, units.stress, ("K", "G", "K_phys", "G_phys", "K_ci", "G_ci"))
    boot = np.array(res["bootstrap"], float)
    boot[:, :2] /= units.stress
    res["bootstrap"] = boot
    return InflationFit(
        mean=mean,
        stderr=err,
        offsets=offsets,
        clamp_radius=rc,
        twin_radius=R,
        width=w,
        r_min=rmin,
        r_max=rmax,
        pressure=p / units.stress,
        dR=dR,
        realisations=len(per),
        units=units,
        **res,
    )


def fit_lame_fields(S, U, offsets, radius, pressure, *, n_bootstrap=200, seed=0) -> dict:
    """The fit itself, on per-realisation fields (see module docstring).

    Parameters
    ----------
    S : (n, M*4)
        Coarse-grained stress changes of ``n`` realisations at ``offsets`` (flattened (M, 2, 2)),
        per unit ``dR``.
    U : (n, M*2)
        Coarse-grained displacements per unit ``dR`` (flattened (M, 2)).
    offsets : (M, 2)
        Field points relative to the inflated grain (length), none at the origin.
    radius : float
        ``R`` of the twin's clamped circle (length).
    pressure : float
        Prestress ``p`` (force/length) for the advection term and the energy/Birch conversion.

    Returns
    -------
    dict with K, G, K_phys, G_phys, B, stress_amplitude, K_ci, G_ci, B_ci, residual, fit_stress,
    fit_displacement (per unit dR), bootstrap.
    """
    S, U = np.atleast_2d(np.asarray(S, float)), np.atleast_2d(np.asarray(U, float))
    offsets = np.asarray(offsets, float)
    m = len(offsets)
    if S.shape[1:] != (4 * m,) or U.shape[1:] != (2 * m,) or len(S) != len(U) or len(S) == 0:
        raise ValueError(f"S must be (n, {4 * m}) and U (n, {2 * m}) for {m} offsets, got {S.shape}, {U.shape}")
    if not (np.all(np.isfinite(S)) and np.all(np.isfinite(U))):
        raise ValueError("the coarse-grained fields contain NaN or inf (a field point without grains?)")
    p = float(pressure)
    n = len(S)
    s_d, u_d = S.mean(axis=0), U.mean(axis=0)
    ws = weights(s_d, S.std(axis=0, ddof=1) / np.sqrt(n) if n > 1 else None, n)
    wu = weights(u_d, U.std(axis=0, ddof=1) / np.sqrt(n) if n > 1 else None, n)
    basis = lame_basis(offsets, radius)
    B, BG, BKp = _solve(s_d, u_d, ws, wu, basis)
    if not B > 0:
        raise ValueError(
            f"the fitted dilation B = {B:.3g} is not positive: the inflation response is not "
            "Lamé-like on this annulus (too few realisations, or the annulus lies inside the "
            "inflated grain's neighbourhood)"
        )
    G_phys, K_phys = BG / B, BKp / B + p
    boot = np.full((n_bootstrap if n > 1 else 0, 3), np.nan)
    for b, idx in enumerate(resample(n, len(boot), seed)[0]):
        Bb, BGb, BKb = _solve(S[idx].mean(axis=0), U[idx].mean(axis=0), ws, wu, basis)
        if Bb > 0:  # a resample with no dilation has no moduli; it drops out of the percentiles
            boot[b] = (BKb / Bb + p / 2, BGb / Bb + p / 2, Bb)
    ci = np.nanpercentile(boot, expanded_percentiles(n), axis=0) if len(boot) else np.full((2, 3), np.nan)
    u1, sG, sK = basis
    fit_u = B * u1
    # Cauchy stress less the advection term p tr(eps) I; tr(eps) = -2B/R^2
    fit_s = B * G_phys * sG + B * (K_phys - p) * sK
    resid = {
        "stress": float(np.linalg.norm(s_d - fit_s.reshape(-1)) / np.linalg.norm(s_d)),
        "displacement": float(np.linalg.norm(u_d - fit_u.reshape(-1)) / np.linalg.norm(u_d)),
    }
    return dict(
        K=K_phys - p / 2,
        G=G_phys + p / 2,
        K_phys=K_phys,
        G_phys=G_phys,
        B=float(B),
        stress_amplitude=float(-2.0 * B * G_phys),
        K_ci=ci[:, 0],
        G_ci=ci[:, 1],
        B_ci=ci[:, 2],
        residual=resid,
        fit_stress=fit_s,
        fit_displacement=fit_u,
        bootstrap=boot,
    )

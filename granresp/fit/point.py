"""Fit coarse-grained point responses to the continuum twin: ``fit_moduli``.

Each realisation is loaded by a point force on its central grain inside a
clamped disk of radius ``R_c`` (the same ``R_c`` for every realisation),
its response is coarse-grained on offsets from the loaded grain (stress
change ``dsigma`` and displacement), and the fields are ensemble-averaged.
The continuum twin is :class:`continuum.PointLoadProblem` on the disk of
radius ``R = R_c + <R_grain>`` with the load smeared by a Gaussian of the
coarse-graining width (the smeared-load solution is the kernel-smoothed point
solution, up to boundary effects that the annulus keeps away from). The
discrete clamp holds every grain whose centre lies beyond ``R_c``; the first
held grains sit on average half a spacing further out, and that is where the
displacement actually vanishes: in a triangular crystal a twin clamped at
``R_c`` itself fits K and G low, one clamped at ``R_c + <R_grain>`` fits them
closely (measured: validation/benchmarks/RESULTS.md, section
'Point fit: radius of the clamped twin (triangular crystal)').

What is fitted. Under a given force the continuum stress depends only on
``rho = K/G`` and the displacement scales as ``1/G``: a 1-D search in
``log rho`` (over a spline through FE solutions on a grid of ratios), with
``1/G`` from linear least squares at every ``rho``, minimises

    chi2 = sum w_s (dsigma - sigma_FE(rho))^2 + sum w_u (u - u_FE(rho)/G)^2

with inverse-variance weights (the ensemble standard errors; uniform,
scaled by each field's mean square, for one packing).

The coarse-grained stress change (:func:`granresp.coarse_grain`) is taken at
fixed kernel positions without the kernel-advection term, i.e. it omits
``-div(u (x) sigma_0)``, which for the (on average uniform) prestress
``sigma_0 = -p I`` is ``p tr(eps) I``. The model of the data is therefore the
FE Cauchy stress minus ``p tr(eps_FE) I`` — linear in ``1/G`` like the
displacement, so ``1/G`` stays a linear least-squares unknown. Without this
term a strongly prestressed crystal fits K markedly low (measured:
validation/benchmarks/RESULTS.md, section 'Point fit: kernel-advection term').

Which moduli. The long-wavelength response of the prestressed network obeys
isotropic elasticity with the stress–strain (Birch) moduli, not the energy
ones: the quadratic energy of a displacement field is
``(1/2) e:C:e - (p/2) |omega|^2`` (rotation ``omega``), whose Navier
equation has bulk modulus ``K + p/2`` and shear modulus ``G - p/2``. So the
fit measures ``K_phys``, ``G_phys`` directly; ``.K`` and ``.G`` are the
energy-convention moduli ``K_phys - p/2``, ``G_phys + p/2`` that compare
with :func:`granresp.elastic_moduli` ``.K``, ``.G``.

Geometry (``boundary``). In the clamped disk (the paper's set-up) every grain
whose centre lies beyond ``R_c`` is pinned. Near jamming that pinned rim
stiffens the whole disk: the clamped fit over-estimates G, and K too. The
excess falls with the disk size like an additive rim term whose length is of
the order of the rigidity length ``~ 1/Δz`` of the cutting argument, here as
the reach of a pinned boundary; a triangular crystal shows no rim effect.
``boundary="periodic"`` loads the periodic cell (point force balanced by a
uniform body force) and fits the periodic FE twin with a free uniform
translation (the discrete zero-mean gauge is over grains, the FE one over
area). There is no rim, and both moduli agree with the global ones within
their intervals. K is poorly determined there: near incompressibility
(``K/G >> 1``) the point-force stress depends on K/G only through
``K/(K+G)``, so a small change of its trace moves K by several times as much.
So: the periodic fit is the unbiased one; the clamped fit pins K more tightly
but over-estimates G near jamming unless ``R_c`` is many rim lengths. The
periodic fitting annulus (``r <= H/2 - w``) is too small in small cells, and
the intervals on G narrow with the number of realisations (measured:
validation/benchmarks/RESULTS.md, section
'Point fit: clamped rim and periodic boundary (Hertz)').

Annulus defaults: ``r_min = 3 w`` (inside it the smoothed load and the
grain-scale structure of the loaded grain's neighbourhood dominate) and
``r_edge = 2 w`` (within ~2 kernel widths of ``R_c`` the kernel sees the
held particles, which the twin replaces by ``u = 0`` on a sharp circle);
for ``boundary="periodic"`` ``r_edge = w`` below half the smallest cell height.

Confidence intervals: expanded percentiles (:func:`expanded_percentiles`) of a
bootstrap over realisations (mean fields of resampled realisations refitted
with the same weights); NaN for a single packing. They cover realisation
noise, not model bias (the rim effect, the K conditioning above).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.optimize import minimize_scalar
from threadpoolctl import threadpool_limits

import continuum

from ..coarse.fields import Fields, ensemble_average, fields_around
from ..core import checks
from ..core.bootstrap import resample
from ..core.units import UnitSystem
from ..response import PointForce, default_particle
from ..response.boundary import DEFAULT_BOUNDARY, Boundary, Clamped, as_boundary
from ..response.loads import respond
from .common import (
    annulus_offsets,
    clamp_defaults,
    ensemble_arguments,
    ensemble_units,
    expanded_percentiles,
    kernel_width,
    modulus_unit,
    reduce_moduli,
    twin_offset,
    weights,
)

__all__ = ["PointFit", "fit_moduli", "annulus_offsets", "fit_fields", "ratio_model", "refit", "ensemble_fields"]


@dataclass(frozen=True, eq=False)
class PointFit:
    """Moduli fitted to an (ensemble-averaged) point response.

    Attributes
    ----------
    K, G : float
        Energy-convention moduli (compare ``elastic_moduli(...).K, .G``), in the stress unit of
        ``units`` (the unit of ``Packing.reduced_pressure``; :mod:`granresp.core.units`).
    K_phys, G_phys : float
        Stress–strain moduli, fitted directly (same unit).
    K_ci, G_ci : (2,) float
        95% bootstrap intervals of ``K`` and ``G`` (same unit; NaN for one packing).
    ratio : float
        ``K_phys / G_phys``.
    residual : dict
        Relative RMS misfit of each fitted field, ``|data - fit| / |data|`` (keys ``"stress"``,
        ``"displacement"``), and the misfit realisation noise alone would leave,
        ``|standard error of the mean| / |data|`` (``"stress_noise"``, ``"displacement_noise"``; NaN
        for one packing): a misfit near its noise level is all the data can resolve. The
        bootstrap's 95% interval of each misfit (every resample refitted; the basic interval,
        which removes the extra noise of resampled means): ``"stress_ci_lo"``, ``"stress_ci_hi"``,
        ``"displacement_ci_lo"``, ``"displacement_ci_hi"`` (NaN for one packing).
    fitted : tuple of str
        The fields that entered the fit.
    mean, stderr : Fields
        Ensemble-averaged coarse-grained fields at ``offsets`` and their standard errors, for the
        force as given (internal units: the packings' own lengths, stresses and forces).
    offsets : (M, 2)
        Field points relative to the loaded grain (internal length; ``<d>`` for packings of
        :func:`granresp.jam`).
    fe : continuum.Solution
        The FE solution at the fitted moduli, in internal units like ``mean`` (solved at
        ``K_phys * units.stress``, ``G_phys * units.stress`` and the force as given); the same
        twin in the unit system is ``continuum`` at ``K_phys``, ``G_phys`` with the force
        divided by ``units.force`` and lengths by ``units.length``.
    fe_stress, fe_displacement : (M, 2, 2), (M, 2)
        The fitted FE fields at ``offsets`` (internal units, like ``mean``).
    clamp_radius, width, r_min, r_max : float
        ``R_c`` of the discrete clamp (the twin's circle is ``fe``'s), kernel width, annulus
        (internal length).
    pressure : float
        Mean pressure of the realisations (stress unit of ``units``).
    realisations : int
    bootstrap : (B, 2)
        Bootstrap samples of ``(K, G)`` (stress unit of ``units``).
    boundary : str
        The name of the boundary of the responses and the twin
        (:data:`granresp.response.boundary.BOUNDARIES`; ``clamp_radius`` is NaN for periodic).
    """

    K: float
    G: float
    K_phys: float
    G_phys: float
    K_ci: np.ndarray
    G_ci: np.ndarray
    ratio: float
    residual: dict
    fitted: tuple
    mean: Fields
    stderr: Fields
    offsets: np.ndarray
    fe: object
    fe_stress: np.ndarray
    fe_displacement: np.ndarray
    clamp_radius: float
    width: float
    r_min: float
    r_max: float
    pressure: float
    realisations: int
    bootstrap: np.ndarray = field(repr=False)
    boundary: str = Clamped.name
    units: UnitSystem | None = None

    @property
    def unit(self) -> str:
        """Name of the unit of ``K``, ``G`` and ``pressure``."""
        return modulus_unit(self.units)

    def __repr__(self) -> str:
        return (
            f"PointFit(K={self.K:.6g} {list(np.round(self.K_ci, 6))}, G={self.G:.6g} {list(np.round(self.G_ci, 6))}, "
            f"K_phys={self.K_phys:.6g}, G_phys={self.G_phys:.6g}, ratio={self.ratio:.6g}, "
            f"pressure={self.pressure:.6g}, realisations={self.realisations}, boundary={self.boundary!r}, "
            f"unit={self.unit!r})"
        )


class _RatioModel:
    """FE fields at the offsets on a grid of ``log rho``, splined for the 1-D search."""

    def __init__(self, problem, offsets, force, log_rho):

        self.problem, self.offsets, self.force = problem, offsets, np.asarray(force, float)
        sig, disp, tr = [], [], []
        for lr in log_rho:
            s = problem.solve(np.exp(lr), 1.0, self.force)
            sig.append(s.stress(offsets).reshape(-1))
            disp.append(s.displacement(offsets).reshape(-1))
            t = np.trace(s.strain(offsets), axis1=1, axis2=2)
            tr.append((t[:, None, None] * np.eye(2)[None]).reshape(-1))
        self.log_rho = np.asarray(log_rho)
        self.sig = CubicSpline(self.log_rho, np.array(sig), axis=0)
        self.u1 = CubicSpline(self.log_rho, np.array(disp), axis=0)  # at G = 1
        self.tr1 = CubicSpline(self.log_rho, np.array(tr), axis=0)  # tr(eps) I at G = 1


def _chi2(model, lr, s_d, u_d, ws, wu, use_s, use_u, p, translate=False):
    """Misfit at ``log rho = lr`` and the best ``a = 1/G``.

    Model: ``u = a u1 (+ t)``, ``dsigma = sigma1 - p a tr(eps1) I`` (the second
    term: the coarse-grained stress omits kernel advection, see module docstring).
    ``a`` (and, for a periodic twin, a uniform translation ``t`` that absorbs the
    difference between the discrete particle-mean and the FE area-mean gauges)
    come from linear least squares on both fields.
    """
    u1, s1, t1 = model.u1(lr), model.sig(lr), -p * model.tr1(lr)
    cols = [(u1, t1 if use_s else None)]
    if translate:
        for k in range(2):
            e = np.zeros(u1.size)
            e[k::2] = 1.0
            cols.append((e, None))
    ys, yu = s_d - s1, u_d

    def dot(a, b):
        v = float(np.sum(wu * a[0] * b[0]))
        if a[1] is not None and b[1] is not None:
            v += float(np.sum(ws * a[1] * b[1]))
        return v

    A = np.array([[dot(a, b) for b in cols] for a in cols])
    rhs = np.array([dot(a, (yu, ys if use_s else None)) for a in cols])
    theta = np.linalg.solve(A, rhs)
    a = float(theta[0])
    u_model = a * u1 + sum(th * c[0] for th, c in zip(theta[1:], cols[1:]))
    chi = 0.0
    if use_s:
        chi += float(np.sum(ws * (ys - a * t1) ** 2))
    if use_u:
        chi += float(np.sum(wu * (u_d - u_model) ** 2))
    return chi, a, theta[1:]


def _best(model, s_d, u_d, ws, wu, use_s, use_u, p, translate=False):

    def chi(lr):
        return _chi2(model, lr, s_d, u_d, ws, wu, use_s, use_u, p, translate)[0]

    grid = model.log_rho
    vals = [chi(lr) for lr in grid]
    k = int(np.argmin(vals))
    lo, hi = grid[max(k - 1, 0)], grid[min(k + 1, len(grid) - 1)]
    lr = (
        float(minimize_scalar(chi, bounds=(lo, hi), method="bounded", options=dict(xatol=1e-6)).x)
        if hi > lo
        else float(grid[k])
    )
    return (lr,) + _chi2(model, lr, s_d, u_d, ws, wu, use_s, use_u, p, translate)[1:]


def fit_moduli(
    packings,
    force=(0.0, -1.0),
    width=None,
    clamp_radius=None,
    *,
    r_min=None,
    r_edge=None,
    spacing=None,
    fields=("stress", "displacement"),
    ratio_range=(0.5, 1000.0),
    n_ratio=15,
    n_bootstrap=200,
    mesh_size=None,
    solver="auto",
    seed=0,
    boundary=DEFAULT_BOUNDARY,
    boundary_offset=None,
    translate=None,
) -> PointFit:
    """Elastic moduli from fits of coarse-grained point responses to continuum elasticity.

    Parameters
    ----------
    packings : Packing or sequence of Packing
        Realisations at one pressure (force-balanced, jammed).
    force : (2,)
        Point force on the central grain (internal force units, as :class:`granresp.PointForce`).
    width : float, optional
        Gaussian coarse-graining width (length); default one mean diameter.
    clamp_radius : float, optional
        ``R_c`` (length); default ``0.45 x`` the smallest cell height of the ensemble.
    r_min, r_edge : float, optional
        Annulus ``r_min <= r <= R_c - r_edge``; defaults ``3 w`` and ``2 w`` (module docstring).
        Periodic: ``r <= H/2 - r_edge`` (``H`` the smallest cell height), default ``r_edge = w``.
    spacing : float, optional
        Spacing of the square grid of field points (default ``w / 2``).
    fields : tuple of {"stress", "displacement"}
        Fields that enter the misfit (the displacement is always used for ``G``).
    ratio_range, n_ratio :
        Grid of ``K/G`` on which FE solutions are computed (log-spaced; one FE factorisation
        each). The 1-D search runs on a cubic spline through them; the default 15 points over
        0.5–1000 fit noiseless twin data back accurately (measured: validation/benchmarks/RESULTS.md,
        section 'Point fit: accuracy of the K/G spline').
    n_bootstrap : int
        Bootstrap resamples for the intervals.
    mesh_size : float, optional
        FE element size. Clamped: at the boundary, default a tenth of the twin's radius
        ``R_c + boundary_offset``; periodic: away from the load, default ``min(box) / 16``
        (:func:`continuum.mesh.periodic_box_mesh`).
    solver : {"auto", "direct", "amg"}
        Linear solver of the discrete responses (:func:`granresp.respond`).
    seed : int
        Seed of the bootstrap resampling.
    boundary : Boundary or {"clamped", "periodic"}
        Clamped disk (the paper's geometry; a :class:`~granresp.response.boundary.Clamped` may carry
        ``clamp_radius``) or the periodic cell with the point force balanced
        by a uniform body force, fitted to the periodic FE twin on the realisations' mean cell
        (the cells must be rectangular and within 5% of it; at fixed N and p they agree closely,
        measured: validation/benchmarks/RESULTS.md,
        section 'Point fit: periodic cells of an ensemble'). Near jamming the pinned rim of a
        clamped disk stiffens the response (module docstring); the periodic fit has no rim.
    boundary_offset : float, optional
        The twin is clamped at ``R_c + boundary_offset`` (length); default the mean grain
        radius (module docstring).
    translate : bool, optional
        Fit the displacement up to a uniform translation (default: True for periodic, where
        the gauges differ; False for clamped).

    Returns
    -------
    PointFit
        Moduli in the packings' unit system (``PointFit.units``: the unit of
        ``Packing.reduced_pressure``); fields in internal units.
    """

    packings, solver = ensemble_arguments(packings, solver, n_bootstrap)
    checks.integer("n_ratio (points of the splined K/G grid)", n_ratio, 4)
    try:
        lo, hi = (checks.positive("ratio_range", v) for v in ratio_range)
    except (TypeError, ValueError):
        lo = hi = None
    if lo is None or not lo < hi:
        raise ValueError(f"ratio_range must be two finite ratios 0 < low < high, got {ratio_range!r}")
    fields = tuple(fields)
    if not fields or any(f not in ("stress", "displacement") for f in fields):
        raise ValueError(f"fields must be a non-empty subset of ('stress', 'displacement'), got {fields!r}")
    ef = ensemble_fields(
        packings,
        force,
        width,
        clamp_radius,
        r_min=r_min,
        r_edge=r_edge,
        spacing=spacing,
        mesh_size=mesh_size,
        solver=solver,
        boundary=boundary,
        boundary_offset=boundary_offset,
    )
    mean, err = ensemble_average(ef.per)

    # single-threaded BLAS: SuperLU's small dense calls run slower with threads
    with threadpool_limits(limits=1, user_api="blas"):
        res = fit_fields(
            ef.S,
            ef.U,
            ef.offsets,
            ef.problem,
            ef.force,
            ef.pressure,
            fields=fields,
            ratio_range=ratio_range,
            n_ratio=n_ratio,
            n_bootstrap=n_bootstrap,
            seed=seed,
            translate=ef.periodic if translate is None else bool(translate),
        )
    units = ef.units
    return PointFit(
        mean=mean,
        stderr=err,
        offsets=ef.offsets,
        clamp_radius=ef.clamp_radius,
        width=ef.width,
        r_min=ef.r_min,
        r_max=ef.r_max,
        pressure=ef.pressure / units.stress,
        realisations=len(ef.per),
        fitted=fields,
        boundary=ef.boundary.name,
        units=units,
        **reduce_moduli(res, units.stress, ("K", "G", "K_phys", "G_phys", "K_ci", "G_ci", "bootstrap")),
    )


@dataclass(frozen=True, eq=False)
class EnsembleFields:
    """Per-realisation coarse-grained point responses of an ensemble and its continuum twin.

    Attributes
    ----------
    per : list of Fields
        Each realisation's fields at ``offsets`` (internal units).
    S, U : (n, M*4), (n, M*2)
        The same stacked: stress changes (internal stress) and displacements (internal length).
    offsets : (M, 2)
        Field points relative to the loaded grain (internal length).
    problem : continuum.PointLoadProblem or continuum.PeriodicPointLoadProblem
        The twin (not yet solved).
    force : (2,)
        Point force (internal force).
    pressure : float
        Mean pressure of the realisations (internal stress).
    width, clamp_radius, r_min, r_max : float
        As :class:`PointFit` (internal length; ``clamp_radius`` NaN for periodic).
    periodic : bool
        Not :attr:`boundary`'s ``held``: the periodic cell and its twin.
    units : UnitSystem
    boundary : Boundary
        The responses' boundary (a :class:`~granresp.response.boundary.Clamped` carries ``clamp_radius``).
    """

    per: list
    S: np.ndarray
    U: np.ndarray
    offsets: np.ndarray
    problem: object
    force: np.ndarray
    pressure: float
    width: float
    clamp_radius: float
    r_min: float
    r_max: float
    periodic: bool
    units: UnitSystem
    boundary: Boundary = DEFAULT_BOUNDARY


def ensemble_fields(
    packings,
    force=(0.0, -1.0),
    width=None,
    clamp_radius=None,
    *,
    r_min=None,
    r_edge=None,
    spacing=None,
    mesh_size=None,
    solver="auto",
    boundary=DEFAULT_BOUNDARY,
    boundary_offset=None,
) -> EnsembleFields:
    """The point responses of :func:`fit_moduli`, coarse-grained, and its twin, before any fit.

    Parameters as :func:`fit_moduli` (same defaults). With :func:`ratio_model` and :func:`refit`
    a study refits subsets of the realisations without recomputing responses or FE solves.

    Returns
    -------
    EnsembleFields
    """
    packings, solver = ensemble_arguments(packings, solver, 0)
    F = np.asarray(force, float)
    if F.shape != (2,) or not np.all(np.isfinite(F)) or not np.any(F):
        raise ValueError(f"force must be a finite, non-zero 2-vector, got {force!r}")
    bnd = as_boundary(boundary)
    periodic = not bnd.held
    if periodic:
        cells = np.array([np.asarray(pk.cell, float) for pk in packings])
        if np.any(cells[:, 0, 1] != 0) or np.any(cells[:, 1, 0] != 0):
            raise ValueError(f"boundary={bnd.name!r} needs rectangular cells (the periodic twin is a rectangle)")
        box = cells[:, [0, 1], [0, 1]].mean(axis=0)
        if np.any(np.abs(cells[:, [0, 1], [0, 1]] / box - 1) > 0.05):
            raise ValueError(f"boundary={bnd.name!r} fits one twin box: the realisations' cells differ by > 5%")
        if clamp_radius is not None:
            raise ValueError(f"clamp_radius has no meaning for boundary={bnd.name!r}")
        w = kernel_width(packings, width)
        rmin = 3.0 * w if r_min is None else float(r_min)
        rc = float("nan")
        rmax = 0.5 * float(cells[:, [0, 1], [0, 1]].min()) - (w if r_edge is None else float(r_edge))
        if not (np.isfinite(rmin) and np.isfinite(rmax) and rmax > rmin >= 0):
            raise ValueError(
                f"empty fitting annulus: r_min = {rmin:.3g} >= H/2 - r_edge = {rmax:.3g}; "
                "use larger packings, a smaller width or a smaller r_min"
            )
    else:
        bnd = as_boundary(bnd, clamp_radius)
        w, rc, rmin, rmax = clamp_defaults(packings, width, bnd.radius, r_min, r_edge)
        bnd = Clamped(rc)
    offsets = annulus_offsets(rmin, rmax, 0.5 * w if spacing is None else float(spacing))

    per = []
    for pk in packings:
        c = default_particle(pk)
        load = PointForce(particle=c, force=tuple(F), boundary=bnd)
        per.append(fields_around(pk, respond(pk, load, solver=solver), c, offsets, width=w, kernel="gaussian"))
    S = np.stack([f.dstress.reshape(-1) for f in per])
    U = np.stack([f.displacement.reshape(-1) for f in per])
    p_mean = float(np.mean([pk.pressure for pk in packings]))
    with threadpool_limits(limits=1, user_api="blas"):
        if periodic:
            problem = continuum.PeriodicPointLoadProblem(tuple(box), mesh_size=mesh_size, smear=w)
        else:
            problem = continuum.PointLoadProblem(
                rc + twin_offset(packings, boundary_offset), mesh_size=mesh_size, smear=w
            )
    return EnsembleFields(
        per, S, U, offsets, problem, F, p_mean, w, rc, rmin, rmax, periodic, ensemble_units(packings), bnd
    )


def fit_fields(
    S,
    U,
    offsets,
    problem,
    force,
    pressure,
    *,
    fields=("stress", "displacement"),
    ratio_range=(0.5, 1000.0),
    n_ratio=15,
    n_bootstrap=200,
    seed=0,
    translate=False,
    model=None,
) -> dict:
    """The fit itself, on per-realisation fields (see module docstring).

    Parameters
    ----------
    S : (n, M*4)
        Coarse-grained stress changes of ``n`` realisations at ``offsets`` (flattened (M, 2, 2)).
    U : (n, M*2)
        Coarse-grained displacements (flattened (M, 2)).
    offsets : (M, 2)
    problem : continuum.PointLoadProblem or continuum.PeriodicPointLoadProblem
        The twin (load smeared like the coarse-graining).
    force : (2,)
    pressure : float
        Prestress ``p`` (force/length) for the advection term and the energy/Birch conversion.
    translate : bool
        Fit a uniform translation of the displacement too (periodic twins: the discrete and
        FE zero-mean gauges differ).
    model : optional
        The twin's fields on the K/G grid, :func:`ratio_model` of the same ``problem``, ``offsets``
        and ``force`` (then ``ratio_range`` and ``n_ratio`` are not used): a prebuilt model saves
        its ``n_ratio`` FE solves when the same fields are refitted many times (subsets of the
        realisations); the result is the same as building it here.

    Returns
    -------
    dict with K, G, K_phys, G_phys, K_ci, G_ci, ratio, residual, fe, fe_stress, fe_displacement, bootstrap.
    """
    F = np.asarray(force, float)
    p_mean = float(pressure)
    n = len(S)
    if model is None:
        model = ratio_model(problem, offsets, F, ratio_range, n_ratio)
    core = _fit_core(S, U, model, p_mean, fields, n_bootstrap, seed, translate, misfits=True)
    s_d, u_d, lr, a, t, boot, boot_misfit = (
        core[k] for k in ("s_d", "u_d", "lr", "a", "t", "bootstrap", "boot_misfit")
    )
    rho, G_phys = float(np.exp(lr)), 1.0 / a
    q = expanded_percentiles(n)
    ci = np.percentile(boot, q, axis=0) if len(boot) else np.full((2, 2), np.nan)
    ci_misfit = np.percentile(boot_misfit, q, axis=0) if len(boot) else np.full((2, 2), np.nan)

    fe = problem.solve(rho * G_phys, G_phys, F)
    fe_u = fe.displacement(offsets) + (np.asarray(t)[None, :] if translate else 0.0)
    # the FE twin of the coarse-grained stress: Cauchy stress less the advection term
    fe_s = fe.stress(offsets) - p_mean * np.trace(fe.strain(offsets), axis1=1, axis2=2)[:, None, None] * np.eye(2)
    resid = {
        "stress": float(np.linalg.norm(s_d - fe_s.reshape(-1)) / np.linalg.norm(s_d)),
        "displacement": float(np.linalg.norm(u_d - fe_u.reshape(-1)) / np.linalg.norm(u_d)),
    }
    # the misfit that realisation noise alone leaves: |standard error of the mean field| / |mean field|
    for name, X, m in (("stress", S, s_d), ("displacement", U, u_d)):
        resid[f"{name}_noise"] = (
            float(np.linalg.norm(X.std(axis=0, ddof=1) / np.sqrt(n)) / np.linalg.norm(m)) if n > 1 else float("nan")
        )
    # a misfit of a resampled mean carries more noise than the misfit itself (duplicates): the
    # percentile interval sits above the estimate, so the *basic* interval (2 m - q_hi, 2 m - q_lo)
    # is the one that corrects that bias
    for j, name in enumerate(("stress", "displacement")):
        m = resid[name]
        resid[f"{name}_ci_lo"] = float(max(2 * m - ci_misfit[1, j], 0.0))
        resid[f"{name}_ci_hi"] = float(2 * m - ci_misfit[0, j])
    return dict(
        K=rho * G_phys - p_mean / 2,
        G=G_phys + p_mean / 2,
        K_phys=rho * G_phys,
        G_phys=G_phys,
        K_ci=ci[:, 0],
        G_ci=ci[:, 1],
        ratio=rho,
        residual=resid,
        fe=fe,
        fe_stress=fe_s,
        fe_displacement=fe_u,
        bootstrap=boot,
    )


def ratio_model(problem, offsets, force, ratio_range=(0.5, 1000.0), n_ratio=15):
    """The FE fields of the twin at ``offsets`` on a log grid of ``K/G`` (``n_ratio`` FE solves).

    Parameters
    ----------
    problem : continuum.PointLoadProblem or continuum.PeriodicPointLoadProblem
    offsets : (M, 2)
        Field points (internal length).
    force : (2,)
        Point force (internal force).
    ratio_range, n_ratio :
        As :func:`fit_moduli`.

    Returns
    -------
    The model :func:`fit_fields` and :func:`refit` take as ``model=``.
    """
    return _RatioModel(problem, offsets, np.asarray(force, float), np.linspace(*np.log(ratio_range), n_ratio))


def _fit_core(S, U, model, p_mean, fields, n_bootstrap, seed, translate, misfits):
    """Best fit of the mean fields and its bootstrap over realisations (``fit_fields`` without the FE output)."""
    n = len(S)
    s_d, u_d = S.mean(axis=0), U.mean(axis=0)
    ws = weights(s_d, S.std(axis=0, ddof=1) / np.sqrt(n) if n > 1 else None, n)
    wu = weights(u_d, U.std(axis=0, ddof=1) / np.sqrt(n) if n > 1 else None, n)
    use_s, use_u = "stress" in fields, "displacement" in fields
    lr, a, t = _best(model, s_d, u_d, ws, wu, use_s, use_u, p_mean, translate)
    boot = np.full((n_bootstrap if n > 1 else 0, 2), np.nan)
    boot_misfit = np.full((len(boot), 2), np.nan)  # stress, displacement
    for b, idx in enumerate(resample(n, len(boot), seed)[0]):
        sb, ub = S[idx].mean(axis=0), U[idx].mean(axis=0)
        lrb, ab, tb = _best(model, sb, ub, ws, wu, use_s, use_u, p_mean, translate)
        boot[b] = (np.exp(lrb) / ab - p_mean / 2, 1.0 / ab + p_mean / 2)
        if misfits:
            fs = model.sig(lrb) - p_mean * ab * model.tr1(lrb)
            fu = ab * model.u1(lrb) + (np.tile(np.asarray(tb, float), len(model.offsets)) if translate else 0.0)
            boot_misfit[b] = (
                np.linalg.norm(sb - fs) / np.linalg.norm(sb),
                np.linalg.norm(ub - fu) / np.linalg.norm(ub),
            )
    return dict(s_d=s_d, u_d=u_d, lr=lr, a=a, t=t, bootstrap=boot, boot_misfit=boot_misfit)


def refit(S, U, model, pressure, *, fields=("stress", "displacement"), n_bootstrap=200, seed=0, translate=False):
    """K and G of per-realisation fields on a prebuilt ``model``, with their bootstrap (no FE solve).

    The moduli, and the bootstrap samples bit for bit, that :func:`fit_fields` gives for the same
    arguments and seed, without its residuals and FE output; for refitting subsets of an ensemble.

    Parameters
    ----------
    S : (n, M*4)
        Coarse-grained stress changes (internal stress), as :func:`fit_fields`.
    U : (n, M*2)
        Coarse-grained displacements (internal length).
    model :
        :func:`ratio_model` of the twin.
    pressure : float
        Prestress ``p`` (internal stress).
    fields, n_bootstrap, seed, translate :
        As :func:`fit_fields`.

    Returns
    -------
    dict
        ``K``, ``G``, ``K_phys``, ``G_phys`` (internal stress), ``ratio``, ``bootstrap`` ``(B, 2)``
        samples of ``(K, G)`` (internal stress; ``B = 0`` for one realisation).
    """
    p = float(pressure)
    c = _fit_core(np.asarray(S), np.asarray(U), model, p, tuple(fields), int(n_bootstrap), seed, translate, False)
    rho, G_phys = float(np.exp(c["lr"])), 1.0 / c["a"]
    return dict(
        K=rho * G_phys - p / 2,
        G=G_phys + p / 2,
        K_phys=rho * G_phys,
        G_phys=G_phys,
        ratio=rho,
        bootstrap=c["bootstrap"],
    )

"""What accuracy costs in time: small studies for the validation report, cached.

Each study varies one knob, holds the rest at their defaults, and records the
error it leaves against a tighter reference and the wall time:

* ``balance`` — force-balance tolerance of the packing: the first-order
  (L-BFGS) stage of :func:`granresp.jam` stopped at ``ftol``, against the
  Newton-polished packing of the same run; error in K and G.
* ``solver`` — direct vs AMG-CG at tolerances 1e-4 … 1e-12; error in K, G
  against the direct solve at 1e-12.
* ``fe`` — FE mesh size and order of the point-load twin: relative L2 error
  of ``u`` and σ against the exact clamped-disk solution (:func:`fe_study`).
* ``cg_order`` — Gauss–Legendre order of the coarse-graining line integral;
  error of the coarse-grained stress change against order 12.
* ``cg_width`` — coarse-graining width of the point fit; ``|K_fit/K − 1|``,
  ``|G_fit/G − 1|`` against the global moduli of the same packings.
* ``pointfit_R`` — not a knob: the point fit of the report (periodic, as the
  scene's ``point_force`` load) refitted on random subsets of the realisations
  (:func:`granresp.validate.studies.pointfit_subsamples`; responses and FE solves
  done once), for the half-width of K and G against realisations in
  :mod:`granresp.validate.studies`. Its times are CPU seconds of this process.

The statistics (realisations, N) and finite-size studies are in
:mod:`granresp.validate.studies`; the figures in :mod:`granresp.validate.cost_figures`.

Results are cached in ``folder/cache`` (keyed by the packing and the knob), so a
rerun of ``granresp validate`` recomputes nothing (the times are those of the run
that computed each row). Times are wall seconds of that run.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_limits

import continuum
from continuum import analytic

from ..coarse.fields import fields_around
from ..core.errors import GranrespError
from ..core.packing import Packing
from ..fit.common import modulus_unit
from ..fit.point import annulus_offsets, ensemble_fields, fit_moduli, ratio_model
from ..jamming.newton import newton
from ..jamming.protocol import make_radii, relax
from ..jamming.state import EnthalpyState
from ..laws import make_law
from ..response import PointForce, default_particle
from ..response.boundary import Periodic
from ..response.loads import respond
from ..response.moduli import elastic_moduli
from ..workflow.cache import Cache, stage_key
from ..workflow.fingerprint import function_fingerprint
from .studies import SIZES, pointfit_subsamples

DEFAULTS = {
    "balance": "Newton to 1e-10 or 5x the float64 floor",
    "solver": "auto → direct, tol 1e-10",
    "fe": "P2, h = R/10, grading 1",
    "cg_order": "order 6",
    "cg_width": "w = <d>",
}


def study_fingerprint(name: str) -> str:
    """Code fingerprint of the study ``name`` (:data:`STUDIES`), as in a stage's cache key."""
    return function_fingerprint(STUDIES[name])


def _cached(cache, name, params, fn):
    key = stage_key(f"accuracy:{name}", params, version=study_fingerprint(name))
    hit, v = cache.get(f"accuracy_{name}", key)
    if hit:
        return v, False
    v = fn()
    cache.put(f"accuracy_{name}", key, v, lineage={f"accuracy:{name}": study_fingerprint(name)})
    return v, True


def _pick(d, p0):
    return min(d, key=lambda q: abs(np.log(q / p0))) if d else None


def _rel(a, b):
    return float(abs(a / b - 1.0))


# ---------------------------------------------------------------- studies
def balance_study(n, pressure, seed, ftols, newton_steps=(1, 2, 3)):
    """Force balance vs error in K, G and time.

    Rows of the first-order stage alone (L-BFGS stopped at each ``ftol``), then of
    Newton stopped after ``k`` iterations from the L-BFGS state at ``ftols[-1]``;
    errors against the fully polished state of the same run (``newton`` to its
    float64 floor): relative errors of K, G and the relative L2 error of the point
    response ``u`` (unit force on the central grain, clamped disk). A packing the
    linear-response check refuses (max net force / mean contact force > 1e-7) gets
    no error. Times are wall seconds of the jam from the same start (cumulative for
    the Newton rows).
    """

    law = make_law("hertz")

    def start():
        rng = np.random.default_rng(seed)  # the start of jam_series(seed)
        radii = make_radii(n, "uniform", rng=rng)
        L = np.sqrt(np.pi * np.sum(radii**2) / 0.9)
        return EnthalpyState(
            x=rng.uniform(0.0, L, (n, 2)),
            scale=L,
            cell0=np.eye(2),
            radii=radii,
            law=law,
            pressure=float(pressure) * law.pressure_unit(float(radii.mean())),
        )

    def packing(st):
        return Packing(positions=st.x.copy(), radii=st.radii, box=np.diag(st.cell).copy(), law="hertz")

    states = []
    for ftol in ftols:
        st = start()
        t0 = time.perf_counter()
        relax(st, law, ftol=float(ftol), max_steps=200_000, progress=False, label="", minimizer="lbfgs")
        states.append((f"L-BFGS ftol {ftol:.0e}", st, time.perf_counter() - t0))
    base, t_base = states[-1][1], states[-1][2]
    ref = dataclasses.replace(base, x=base.x.copy())
    newton(ref)
    for k in newton_steps:
        st = dataclasses.replace(base, x=base.x.copy())
        t0 = time.perf_counter()
        newton(st, max_iter=int(k))
        states.append((f"+ Newton {k} it.", st, t_base + time.perf_counter() - t0))
    pref = packing(ref)
    mr = elastic_moduli(pref)
    c = default_particle(pref)
    ur = respond(pref, PointForce(particle=c)).u
    rows = []
    for label, st, sec in states:
        pk = packing(st)
        try:
            m = elastic_moduli(pk)
            u = respond(pk, PointForce(particle=c)).u
            eK, eG, note = _rel(m.K, mr.K), _rel(m.G, mr.G), ""
            eu = float(np.linalg.norm(u - ur) / np.linalg.norm(ur))
        except GranrespError:
            eK = eG = eu = float("nan")
            note = "refused by the linear-response check"
        rows.append(
            dict(
                stage=label,
                residual=float(pk.relative_residual),
                seconds=float(sec),
                err_K=eK,
                err_G=eG,
                err_u=eu,
                note=note,
            )
        )
    return rows


def solver_study(pk, tols):

    ref = elastic_moduli(pk, solver="direct", tol=1e-12)
    rows = []
    for method in ("direct", "amg"):
        for tol in tols if method == "amg" else [1e-10]:
            t0 = time.perf_counter()
            m = elastic_moduli(pk, solver=method, tol=tol)
            dt = time.perf_counter() - t0
            rows.append(
                dict(
                    method=method,
                    tol=float(tol),
                    seconds=dt,
                    err_K=_rel(m.K, ref.K),
                    err_G=_rel(m.G, ref.G),
                    iterations=int(getattr(m.solver_info, "iterations", 0) or 0),
                )
            )
    return rows


def cg_order_study(pk, orders):

    c = default_particle(pk)
    r = respond(pk, PointForce(particle=c))
    off = annulus_offsets(1.0, 6.0, 0.5)
    ref = fields_around(pk, r, c, off, width=1.0, order=12).dstress
    rows = []
    for o in orders:
        t0 = time.perf_counter()
        f = fields_around(pk, r, c, off, width=1.0, order=int(o)).dstress
        dt = time.perf_counter() - t0
        rows.append(dict(order=int(o), seconds=dt, err=float(np.linalg.norm(f - ref) / np.linalg.norm(ref))))
    return rows


def cg_width_study(pks, K, G, widths, n_bootstrap, n_ratio=25):

    rows = []  # fit_moduli reports K, G in the packings' unit system, that of K, G here
    for w in widths:
        t0 = time.perf_counter()
        try:
            f = fit_moduli(pks, width=float(w), n_bootstrap=n_bootstrap, n_ratio=n_ratio)
        except ValueError as exc:  # e.g. an empty fitting annulus for a wide kernel in a small cell
            nan = float("nan")
            rows.append(dict(width=float(w), seconds=nan, err_K=nan, err_G=nan, K=nan, G=nan, note=str(exc)))
            continue
        dt = time.perf_counter() - t0
        rows.append(
            dict(
                width=float(w),
                seconds=dt,
                err_K=_rel(f.K, K),
                err_G=_rel(f.G, G),
                K=f.K,
                G=f.G,
            )
        )
    return rows


#: the point force of the report's point fit (scenes/validate_hertz.toml, load "point_force")
POINT_LOAD = dict(force=(0.0, -1.0), boundary=Periodic.name)


def pointfit_R_study(pks, n_subsets, n_ratio=15, sizes=SIZES):
    """Point-fit K and G refitted on subsets of the realisations ``pks`` (one pressure).

    The per-realisation fields and the twin's ``n_ratio`` FE solves are computed once
    (:func:`granresp.fit.point.ensemble_fields`, :func:`granresp.fit.point.ratio_model`);
    then :func:`granresp.validate.studies.pointfit_subsamples`. Returns its dict plus
    ``stress_unit`` (the packings' stress unit, internal stress), ``unit`` (its name), ``points`` (field points M),
    and CPU seconds of this process: ``cpu_fields`` (responses and coarse-graining),
    ``cpu_model`` (FE solves), ``cpu_total`` (everything).
    """
    t0 = time.process_time()
    ef = ensemble_fields(pks, POINT_LOAD["force"], boundary=POINT_LOAD["boundary"])
    t1 = time.process_time()
    with threadpool_limits(limits=1, user_api="blas"):  # as fit_moduli: SuperLU's small dense calls
        model = ratio_model(ef.problem, ef.offsets, ef.force, n_ratio=int(n_ratio))
        t2 = time.process_time()
        res = pointfit_subsamples(ef.S, ef.U, model, ef.pressure, sizes, n_subsets, translate=ef.periodic)
    res.update(
        stress_unit=float(ef.units.stress),
        unit=modulus_unit(ef.units),
        points=int(len(ef.offsets)),
        realisations=len(pks),
        cpu_fields=float(t1 - t0),
        cpu_model=float(t2 - t1),
        cpu_total=float(time.process_time() - t0),
    )
    return res


def annulus_quadrature(r0: float, r1: float, nr: int = 40, nt: int = 256):
    """Gauss-Legendre (radius) x trapezoid (angle) quadrature of the annulus ``r0 <= r <= r1``.

    Returns points ``(nr nt, 2)`` and weights ``(nr nt,)`` summing to the annulus area.
    """
    x, w = np.polynomial.legendre.leggauss(nr)
    r = 0.5 * (r1 - r0) * x + 0.5 * (r1 + r0)
    th = 2 * np.pi * np.arange(nt) / nt
    pts = np.stack([np.outer(r, np.cos(th)), np.outer(r, np.sin(th))], -1).reshape(-1, 2)
    return pts, np.repeat(0.5 * (r1 - r0) * w * r, nt) * 2 * np.pi / nt


def relative_l2(a, b, weights) -> float:
    """``||a - b|| / ||b||`` in the quadrature's L2 norm; ``a``, ``b`` of shape ``(M, ...)``."""
    d = (np.asarray(a) - b).reshape(len(weights), -1)
    return float(np.sqrt(weights @ (d**2).sum(1) / (weights @ (np.asarray(b).reshape(len(weights), -1) ** 2).sum(1))))


#: the point-load meshes of the FE study: order -> disk radius / mesh size (grading 1)
FE_SERIES = {1: (4, 8, 16, 32), 2: (4, 8, 10, 16, 20)}
FE_SMOKE = {2: (4, 10)}


def fe_study(series=FE_SERIES) -> list[dict]:
    """FE accuracy of the point-load twin against its exact solution, per mesh size and order.

    A clamped disk of radius 1 (K = 3, G = 1, force (1, 0.5)); relative L2
    errors of ``u`` and ``sigma`` over ``0.2 <= r <= 0.9``
    (:func:`continuum.analytic.clamped_disk_displacement`, ``..._stress``),
    and the wall time of a fresh solve (mesh, assembly, factorisation).
    """
    K, G, F = 3.0, 1.0, np.array([1.0, 0.5])
    pts, wts = annulus_quadrature(0.2, 0.9)
    rows = []
    for order, ns in series.items():
        for n in ns:
            t0 = time.perf_counter()
            sol = continuum.PointLoadProblem(1.0, mesh_size=1.0 / n, order=order, grading=1.0).solve(K, G, F)
            seconds = time.perf_counter() - t0
            rows.append(
                dict(
                    order=f"P{order}",
                    grading=1.0,
                    h=f"R/{n}",
                    dofs=int(sol.info.ndofs),
                    err_u=relative_l2(
                        sol.displacement(pts), analytic.clamped_disk_displacement(K, G, 1.0, pts, F), wts
                    ),
                    err_sigma=relative_l2(sol.stress(pts), analytic.clamped_disk_stress(K, G, 1.0, pts, F), wts),
                    seconds=seconds,
                    default=(order == 2 and n == 10),
                )
            )
    return rows


#: the studies by name (their code is in their cache keys)
STUDIES = {
    "balance": balance_study,
    "solver": solver_study,
    "cg_order": cg_order_study,
    "cg_width": cg_width_study,
    "fe": fe_study,
    "pointfit_R": pointfit_R_study,
}


# ---------------------------------------------------------------- driver
def accuracy_study(M, glob, loc, folder, runner=None) -> dict:
    """Run (or read from the cache) every study for mode ``M``; returns ``{study: rows}`` plus provenance.

    Parameters
    ----------
    M : Mode
        The validation mode (:data:`granresp.validate.runner.MODES`): sizes and tolerances.
    glob, loc : dict
        The main Hertz ensemble's data per pressure, global and local (as :func:`run_validation` collects them).
    folder : path
        Folder of the studies' cache (``folder/cache``).
    runner : Runner, optional
        Told which studies ran (its ``executed`` list), for the report's provenance.

    Returns
    -------
    dict
        Rows per study, and the studies executed.
    """

    cache = Cache(Path(folder) / "cache")
    smoke = M.accuracy == "smoke"
    out, executed = {}, []

    def run(name, params, fn):
        v, ran = _cached(cache, name, params, fn)
        if ran:
            executed.append(name)
        out[name] = v

    n_bal = 64 if smoke else M.n_global
    # the check refuses residuals > 1e-7: 1e-5 shows that, 1e-7 ... 1e-10 are the accepted knob values
    ftols = [1e-5, 1e-7] if smoke else [1e-5, 1e-7, 1e-8, 1e-9, 1e-10]
    run(
        "balance",
        dict(n=n_bal, p=1e-2, seed=0, ftols=ftols, v=3),
        lambda: balance_study(n_bal, 1e-2, 0, ftols, newton_steps=(1, 2)),
    )
    out["balance_n"] = n_bal
    if glob:
        p = min(glob)
        pk = glob[p]["packings"][0]
        tols = [1e-4, 1e-8] if smoke else [1e-4, 1e-6, 1e-8, 1e-10, 1e-12]
        run("solver", dict(p=p, n=pk.n, x=pk.positions, tols=tols), lambda: solver_study(pk, tols))
        out["solver_pressure"] = p
    if loc:
        p = _pick(loc, 1e-2)
        e = loc[p]
        pks = e["packings"]
        orders = [1, 2, 6] if smoke else [1, 2, 3, 4, 6, 8]
        run("cg_order", dict(p=p, x=pks[0].positions, orders=orders), lambda: cg_order_study(pks[0], orders))
        K, G = float(np.mean(e["K"])), float(np.mean(e["G"]))
        nb = 50
        if not smoke:  # each width is one more point fit (FE solves): too slow for the test suite
            widths = [0.5, 0.75, 1.0, 1.25, 1.5]  # 2 <d> leaves no fitting annulus at N = 500
            run(
                "cg_width",
                dict(p=p, x=[q.positions for q in pks], widths=widths, nb=nb),
                lambda: cg_width_study(pks, K, G, widths, nb),
            )
        out["fit_pressure"] = p
        if not smoke and len(pks) >= 6:  # the point fit's half-width against realisations, at the same p
            # subsets of up to half the realisations (studies.pointfit_subsamples): >= 6 for two sizes;
            # a refit without bootstrap is one fit, so 24 subsets a size stay within CPU seconds
            ns = 24
            nr = M.n_ratio or 15
            run(
                "pointfit_R",
                dict(p=p, x=[q.positions for q in pks], ns=ns, n_ratio=nr, load=POINT_LOAD),
                lambda: pointfit_R_study(pks, ns, nr),
            )
            out["pointfit_R"] = dict(out["pointfit_R"], pressure=p)
    run(
        "fe",
        dict(series={str(k): v for k, v in (FE_SMOKE if smoke else FE_SERIES).items()}),
        lambda: fe_study(FE_SMOKE if smoke else FE_SERIES),
    )
    out["executed"] = executed
    if runner is not None:
        runner.executed += [(f"accuracy:{n}", 0.0) for n in executed]
    return out

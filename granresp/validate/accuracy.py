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
* ``ensemble`` — realisations in the point fit and in the global moduli:
  95% interval half-width relative to the value.

Results are cached in ``folder/cache`` (keyed by the packing and the knob), so a
rerun of ``granresp validate`` recomputes nothing (the times are those of the run
that computed each row). Times are wall seconds of that run.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
from matplotlib.ticker import NullFormatter

import continuum
from continuum import analytic

from ..coarse.fields import fields_around
from ..core.errors import GranrespError
from ..core.laws import make_law
from ..core.packing import Packing
from ..fit.point import annulus_offsets, fit_moduli
from ..jamming.newton import newton
from ..jamming.protocol import make_radii, relax
from ..jamming.state import EnthalpyState
from ..plot.figures import save_figure, subplots
from ..response.local import PointForce, default_particle
from ..response.moduli import elastic_moduli
from ..response.quasistatic import respond
from ..workflow.cache import Cache, stage_key
from ..workflow.fingerprint import function_fingerprint
from .statistics import bootstrap

DEFAULTS = {
    "balance": "Newton to 1e-10 or 5x the float64 floor",
    "solver": "auto → direct, tol 1e-10",
    "fe": "P2, h = R/10, grading 1",
    "cg_order": "order 6",
    "cg_width": "w = <d>",
    "ensemble": "—",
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
    float64 floor). A packing the linear-response check refuses (max net force /
    mean contact force > 1e-7) gets no error.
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
    mr = elastic_moduli(packing(ref))
    rows = []
    for label, st, sec in states:
        pk = packing(st)
        try:
            m = elastic_moduli(pk)
            eK, eG, note = _rel(m.K, mr.K), _rel(m.G, mr.G), ""
        except GranrespError:
            eK = eG = float("nan")
            note = "refused by the linear-response check"
        rows.append(
            dict(stage=label, residual=float(pk.relative_residual), seconds=float(sec), err_K=eK, err_G=eG, note=note)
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
        f = fit_moduli(pks, width=float(w), n_bootstrap=n_bootstrap, n_ratio=n_ratio)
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


def ensemble_study(pks, K_all, G_all, sizes, n_bootstrap):
    """Point-fit and global-moduli 95% half-widths (relative) against the number of realisations."""

    rows = []  # fit_moduli reports K, G in the packings' unit system, that of K_all, G_all
    for m in sizes:
        t0 = time.perf_counter()
        f = fit_moduli(pks[:m], n_bootstrap=n_bootstrap)
        dt = time.perf_counter() - t0
        hw = {}
        for key, arr in (("K", np.asarray(K_all[:m])), ("G", np.asarray(G_all[:m]))):
            v, ci, _ = bootstrap([m], lambda idx, a=arr: float(np.mean(a[idx[0]])), 200)
            hw[key] = float((ci[1] - ci[0]) / 2 / v) if m > 1 else float("nan")
        rows.append(
            dict(
                realisations=int(m),
                fit_seconds=dt,
                fit_hw_K=float(np.ptp(f.K_ci) / 2 / f.K) if m > 1 else float("nan"),
                fit_hw_G=float(np.ptp(f.G_ci) / 2 / f.G) if m > 1 else float("nan"),
                fit_err_K=_rel(f.K, np.mean(K_all)),
                fit_err_G=_rel(f.G, np.mean(G_all)),
                glob_hw_K=hw["K"],
                glob_hw_G=hw["G"],
            )
        )
    return rows


def _main_fit_row(f, K_all, G_all):
    """The ensemble-size row of the report's own point fit (all realisations; its time is the fe_fit stage's)."""

    m = len(K_all)
    hw = {}
    for key, arr in (("K", np.asarray(K_all)), ("G", np.asarray(G_all))):
        v, ci, _ = bootstrap([m], lambda idx, a=arr: float(np.mean(a[idx[0]])), 200)
        hw[key] = float((ci[1] - ci[0]) / 2 / v)
    return dict(
        realisations=m,
        fit_seconds=float("nan"),
        fit_hw_K=float(np.ptp(f["K_ci"]) / 2 / f["K"]),
        fit_hw_G=float(np.ptp(f["G_ci"]) / 2 / f["G"]),
        fit_err_K=_rel(f["K"], np.mean(K_all)),
        fit_err_G=_rel(f["G"], np.mean(G_all)),
        glob_hw_K=hw["K"],
        glob_hw_G=hw["G"],
    )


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
    "ensemble": ensemble_study,
    "fe": fe_study,
}


# ---------------------------------------------------------------- driver
def accuracy_study(M, glob, loc, folder, runner=None) -> dict:
    """Run (or read from the cache) every study for mode ``M``; returns ``{study: rows}`` plus provenance."""

    cache = Cache(Path(folder) / "cache")
    smoke = M.accuracy == "smoke"
    out, executed = {}, []

    def run(name, params, fn):
        v, ran = _cached(cache, name, params, fn)
        if ran:
            executed.append(name)
        out[name] = v

    n_bal = 64 if smoke else M.n_global
    ftols = [1e-3, 1e-4, 1e-5]
    run("balance", dict(n=n_bal, p=1e-2, seed=0, ftols=ftols, v=2), lambda: balance_study(n_bal, 1e-2, 0, ftols))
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
        if not smoke:  # each width or size is one more point fit (FE solves): too slow for the test suite
            # the default (w = <d>, all realisations) is the main fit of the report, not refitted
            widths = [0.5, 1.5]
            run(
                "cg_width",
                dict(p=p, x=[q.positions for q in pks], widths=widths, nb=nb),
                lambda: cg_width_study(pks, K, G, widths, nb),
            )
            f = e["fit"]
            out["cg_width"] = sorted(
                out["cg_width"]
                + [
                    dict(
                        width=1.0,
                        seconds=float("nan"),
                        err_K=_rel(f["K"], K),
                        err_G=_rel(f["G"], G),
                        K=f["K"],
                        G=f["G"],
                    )
                ],
                key=lambda r: r["width"],
            )
            sizes = sorted({1} | ({2} if len(pks) > 2 else set()))
            run(
                "ensemble",
                dict(p=p, x=[q.positions for q in pks], sizes=sizes, nb=nb),
                lambda: ensemble_study(pks, e["K"], e["G"], sizes, nb),
            )
            out["ensemble"] = out["ensemble"] + [_main_fit_row(f, e["K"], e["G"])]
        out["fit_pressure"] = p
    run(
        "fe",
        dict(series={str(k): v for k, v in (FE_SMOKE if smoke else FE_SERIES).items()}),
        lambda: fe_study(FE_SMOKE if smoke else FE_SERIES),
    )
    out["executed"] = executed
    if runner is not None:
        runner.executed += [(f"accuracy:{n}", 0.0) for n in executed]
    return out


def accuracy_figure(acc, path):
    """Pareto panels: error left vs wall time per knob, defaults marked with a star."""

    fig, ax = subplots(2, 3, figsize=(14, 8))
    ax = ax.ravel()

    def panel(a, x, y, labels, title, xl, yl, default=None):
        x, y = np.asarray(x, float), np.asarray(y, float)
        ok = np.isfinite(x) & np.isfinite(y) & (y > 0)

        a.loglog(x[ok], y[ok], "o")
        for xi, yi, lb in zip(x[ok], y[ok], np.asarray(labels, object)[ok]):
            a.annotate(str(lb), (xi, yi), fontsize=7, xytext=(3, 3), textcoords="offset points")
        if default is not None and ok[default]:
            a.loglog([x[default]], [y[default]], "*", ms=14, color="C3", label="default")
            a.legend(fontsize=7)
        a.xaxis.set_minor_formatter(NullFormatter())
        a.yaxis.set_minor_formatter(NullFormatter())
        a.set_title(title, fontsize=9)
        a.set_xlabel(xl)
        a.set_ylabel(yl)

    if acc.get("balance"):
        b = acc["balance"]
        panel(
            ax[0],
            [r["seconds"] for r in b],
            [max(r["err_G"], 1e-17) if np.isfinite(r["err_G"]) else np.nan for r in b],
            [f"{r['stage']} ({r['residual']:.0e})" for r in b],
            "packing force balance (label: max net force / <f>)",
            "jam wall time, one rung [s]",
            "|ΔG/G| vs polished (1e-17 = exact)",
        )
    if acc.get("solver"):
        s = acc["solver"]
        panel(
            ax[1],
            [r["seconds"] for r in s],
            [max(r["err_G"], 1e-17) for r in s],
            [f"{r['method']} {r['tol']:.0e}" for r in s],
            f"solver & tolerance (p = {acc['solver_pressure']:.0e})",
            "moduli wall time [s]",
            "|ΔG/G| vs direct 1e-12 (1e-17 = exact)",
            default=0,
        )
    if acc.get("fe"):
        f = [r for r in acc["fe"] if r["grading"] == 1.0]
        d = [k for k, r in enumerate(f) if r["default"]]
        panel(
            ax[2],
            [r["seconds"] for r in f],
            [r["err_sigma"] for r in f],
            [f"{r['order']} {r['h']}" for r in f],
            "FE mesh & order",
            "FE solve, fresh [s]",
            "rel. L2 error of σ",
            default=d[0] if d else None,
        )
    if acc.get("cg_order"):
        c = acc["cg_order"]
        d = [k for k, r in enumerate(c) if r["order"] == 6]
        panel(
            ax[3],
            [r["seconds"] for r in c],
            [max(r["err"], 1e-17) for r in c],
            [f"order {r['order']}" for r in c],
            "CG quadrature order",
            "CG wall time [s]",
            "rel. error of δσ vs order 12",
            default=d[0] if d else None,
        )
    if acc.get("cg_width"):
        w = acc["cg_width"]
        d = [k for k, r in enumerate(w) if r["width"] == 1.0]
        panel(
            ax[4],
            [r["seconds"] for r in w],
            [r["err_K"] for r in w],
            [f"w {r['width']:g}" for r in w],
            f"CG width of the point fit (p = {acc['fit_pressure']:.0e})",
            "fit wall time [s]",
            "|K_fit / K_global − 1|",
            default=d[0] if d else None,
        )
    if acc.get("ensemble"):
        e = acc["ensemble"]
        panel(
            ax[5],
            [r["realisations"] for r in e],
            [r["fit_err_G"] for r in e],
            [f"{r['realisations']} real." for r in e],
            "ensemble size (point fit; cost ∝ realisations)",
            "realisations",
            "|G_fit / G_global − 1|",
        )
    fig.tight_layout()
    files = [str(p) for p in save_figure(fig, path)]
    return files

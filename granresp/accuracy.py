"""What accuracy costs in time: small measurements for the validation report, cached.

Each study varies one knob, holds the rest at their defaults, and records the
error it leaves against a tighter reference and the wall time:

* ``balance`` — force-balance tolerance of the packing: the first-order
  (L-BFGS) stage of :func:`granresp.jam` stopped at ``ftol``, against the
  Newton-polished packing of the same run; error in K and G.
* ``solver`` — direct vs AMG-CG at tolerances 1e-4 … 1e-12; error in K, G
  against the direct solve at 1e-12.
* ``fe`` — FE mesh size and order: read from the continuum benchmark table
  in ``validation/benchmarks/RESULTS.md`` (error of σ against the analytic
  solution), when that file is present.
* ``cg_order`` — Gauss–Legendre order of the coarse-graining line integral;
  error of the coarse-grained stress change against order 12.
* ``cg_width`` — coarse-graining width of the point fit; ``|K_fit/K − 1|``,
  ``|G_fit/G − 1|`` against the global moduli of the same packings.
* ``ensemble`` — realisations in the point fit and in the global moduli:
  95% interval half-width relative to the value.

Results are cached in ``folder/cache`` (keyed by the packing and the knob), so a
rerun of ``granresp validate`` measures nothing again (the times are those of the
first run). Times are wall seconds on the machine of that run.
"""

from __future__ import annotations

import re
import time
from pathlib import Path

import numpy as np

RESULTS_MD = Path(__file__).resolve().parents[1] / "validation" / "benchmarks" / "RESULTS.md"

DEFAULTS = {"balance": "Newton to 1e-10 or 5x the float64 floor", "solver": "auto → direct, tol 1e-10",
            "fe": "P2, h = R/10, grading 1", "cg_order": "order 6", "cg_width": "w = <d>",
            "ensemble": "—"}


def _cached(cache, name, params, fn):
    from .cache import stage_key

    key = stage_key(f"accuracy:{name}", params)
    hit, v = cache.get(f"accuracy_{name}", key)
    if hit:
        return v, False
    v = fn()
    cache.put(f"accuracy_{name}", key, v)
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
    import dataclasses

    from .errors import GranrespError
    from .jamming import _relax, make_radii
    from .laws import make_law
    from .minimize import EnthalpyState, newton
    from .moduli import elastic_moduli
    from .packing import Packing

    law = make_law("hertz")

    def start():
        rng = np.random.default_rng(seed)  # the start of jam_series(seed)
        radii = make_radii(n, "uniform", rng=rng)
        L = np.sqrt(np.pi * np.sum(radii**2) / 0.9)
        return EnthalpyState(x=rng.uniform(0.0, L, (n, 2)), scale=L, cell0=np.eye(2), radii=radii, law=law,
                             pressure=float(pressure) * law.pressure_unit(float(radii.mean())))

    def packing(st):
        return Packing(positions=st.x.copy(), radii=st.radii, box=np.diag(st.cell).copy(), law="hertz")

    states = []
    for ftol in ftols:
        st = start()
        t0 = time.perf_counter()
        _relax(st, law, ftol=float(ftol), max_steps=200_000, progress=False, label="", minimizer="lbfgs")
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
        rows.append(dict(stage=label, residual=float(pk.relative_residual), seconds=float(sec), err_K=eK, err_G=eG,
                         note=note))
    return rows


def solver_study(pk, tols):
    from .moduli import elastic_moduli

    ref = elastic_moduli(pk, solver="direct", tol=1e-12)
    rows = []
    for method in ("direct", "amg"):
        for tol in (tols if method == "amg" else [1e-10]):
            t0 = time.perf_counter()
            m = elastic_moduli(pk, solver=method, tol=tol)
            dt = time.perf_counter() - t0
            rows.append(dict(method=method, tol=float(tol), seconds=dt, err_K=_rel(m.K, ref.K), err_G=_rel(m.G, ref.G),
                             iterations=int(getattr(m.solver_info, "iterations", 0) or 0)))
    return rows


def cg_order_study(pk, orders):
    from .coarse import fields_around
    from .fit import annulus_offsets
    from .local import PointForce, default_particle
    from .response import respond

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
    from .fit import fit_moduli

    unit = pks[0].pressure_unit
    rows = []
    for w in widths:
        t0 = time.perf_counter()
        f = fit_moduli(pks, width=float(w), n_bootstrap=n_bootstrap, n_ratio=n_ratio)
        dt = time.perf_counter() - t0
        rows.append(dict(width=float(w), seconds=dt, err_K=_rel(f.K / unit, K), err_G=_rel(f.G / unit, G),
                         K=f.K / unit, G=f.G / unit))
    return rows


def ensemble_study(pks, K_all, G_all, sizes, n_bootstrap):
    """Point-fit and global-moduli 95% half-widths (relative) against the number of realisations."""
    from .claims import bootstrap
    from .fit import fit_moduli

    unit = pks[0].pressure_unit
    rows = []
    for m in sizes:
        t0 = time.perf_counter()
        f = fit_moduli(pks[:m], n_bootstrap=n_bootstrap)
        dt = time.perf_counter() - t0
        hw = {}
        for key, arr in (("K", np.asarray(K_all[:m])), ("G", np.asarray(G_all[:m]))):
            v, ci, _ = bootstrap([m], lambda idx, a=arr: float(np.mean(a[idx[0]])), 200)
            hw[key] = float((ci[1] - ci[0]) / 2 / v) if m > 1 else float("nan")
        rows.append(dict(realisations=int(m), fit_seconds=dt,
                         fit_hw_K=float(np.ptp(f.K_ci) / 2 / f.K) if m > 1 else float("nan"),
                         fit_hw_G=float(np.ptp(f.G_ci) / 2 / f.G) if m > 1 else float("nan"),
                         fit_err_K=_rel(f.K / unit, np.mean(K_all)), fit_err_G=_rel(f.G / unit, np.mean(G_all)),
                         glob_hw_K=hw["K"], glob_hw_G=hw["G"]))
    return rows


def _main_fit_row(f, K_all, G_all):
    """The ensemble-size row of the report's own point fit (all realisations; its time is the fe_fit stage's)."""
    from .claims import bootstrap

    m = len(K_all)
    hw = {}
    for key, arr in (("K", np.asarray(K_all)), ("G", np.asarray(G_all))):
        v, ci, _ = bootstrap([m], lambda idx, a=arr: float(np.mean(a[idx[0]])), 200)
        hw[key] = float((ci[1] - ci[0]) / 2 / v)
    return dict(realisations=m, fit_seconds=float("nan"), fit_hw_K=float(np.ptp(f["K_ci"]) / 2 / f["K"]),
                fit_hw_G=float(np.ptp(f["G_ci"]) / 2 / f["G"]), fit_err_K=_rel(f["K"], np.mean(K_all)),
                fit_err_G=_rel(f["G"], np.mean(G_all)), glob_hw_K=hw["K"], glob_hw_G=hw["G"])


def fe_table(path=RESULTS_MD):
    """Point-load rows of the continuum benchmark table in RESULTS.md ([] if absent)."""
    path = Path(path)
    if not path.exists():
        return []
    rows = []
    for line in path.read_text().splitlines():
        m = re.match(r"\| point load \| (P\d) \| ([\d.]+) \| 1/(\d+) \| (\d+) \| \w+ \| ([\d.e+-]+) \| [\w.]+ \| "
                     r"([\d.e+-]+) \| ([\d.]+) \|", line)
        if m:
            rows.append(dict(order=m[1], grading=float(m[2]), h=f"R/{m[3]}", dofs=int(m[4]), err_u=float(m[5]),
                             err_sigma=float(m[6]), seconds=float(m[7]),
                             default=(m[1] == "P2" and m[2] == "1" and m[3] == "10")))
    return rows


# ---------------------------------------------------------------- driver
def accuracy_study(M, glob, loc, folder, runner=None) -> dict:
    """Run (or read from the cache) every study for mode ``M``; returns ``{study: rows}`` plus provenance."""
    from .cache import Cache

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
            run("cg_width", dict(p=p, x=[q.positions for q in pks], widths=widths, nb=nb),
                lambda: cg_width_study(pks, K, G, widths, nb))
            f = e["fit"]
            out["cg_width"] = sorted(out["cg_width"] + [dict(width=1.0, seconds=float("nan"), err_K=_rel(f["K"], K),
                                                             err_G=_rel(f["G"], G), K=f["K"], G=f["G"])],
                                     key=lambda r: r["width"])
            sizes = sorted({1} | ({2} if len(pks) > 2 else set()))
            run("ensemble", dict(p=p, x=[q.positions for q in pks], sizes=sizes, nb=nb),
                lambda: ensemble_study(pks, e["K"], e["G"], sizes, nb))
            out["ensemble"] = out["ensemble"] + [_main_fit_row(f, e["K"], e["G"])]
        out["fit_pressure"] = p
    out["fe"] = fe_table()
    out["executed"] = executed
    if runner is not None:
        runner.executed += [(f"accuracy:{n}", 0.0) for n in executed]
    return out


def accuracy_figure(acc, path):
    """Pareto panels: error left vs wall time per knob, defaults marked with a star."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plots import save_figure

    fig, ax = plt.subplots(2, 3, figsize=(14, 8))
    ax = ax.ravel()

    def panel(a, x, y, labels, title, xl, yl, default=None):
        x, y = np.asarray(x, float), np.asarray(y, float)
        ok = np.isfinite(x) & np.isfinite(y) & (y > 0)
        from matplotlib.ticker import NullFormatter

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
        panel(ax[0], [r["seconds"] for r in b], [max(r["err_G"], 1e-17) if np.isfinite(r["err_G"]) else np.nan
                                                 for r in b], [f"{r['stage']} ({r['residual']:.0e})" for r in b],
              "packing force balance (label: max net force / <f>)", "jam wall time, one rung [s]",
              "|ΔG/G| vs polished (1e-17 = exact)")
    if acc.get("solver"):
        s = acc["solver"]
        panel(ax[1], [r["seconds"] for r in s], [max(r["err_G"], 1e-17) for r in s],
              [f"{r['method']} {r['tol']:.0e}" for r in s], f"solver & tolerance (p = {acc['solver_pressure']:.0e})",
              "moduli wall time [s]", "|ΔG/G| vs direct 1e-12 (1e-17 = exact)", default=0)
    if acc.get("fe"):
        f = [r for r in acc["fe"] if r["grading"] == 1.0]
        d = [k for k, r in enumerate(f) if r["default"]]
        panel(ax[2], [r["seconds"] for r in f], [r["err_sigma"] for r in f], [f"{r['order']} {r['h']}" for r in f],
              "FE mesh & order (RESULTS.md)", "FE solve, fresh [s]", "rel. L2 error of σ", default=d[0] if d else None)
    if acc.get("cg_order"):
        c = acc["cg_order"]
        d = [k for k, r in enumerate(c) if r["order"] == 6]
        panel(ax[3], [r["seconds"] for r in c], [max(r["err"], 1e-17) for r in c], [f"order {r['order']}" for r in c],
              "CG quadrature order", "CG wall time [s]", "rel. error of δσ vs order 12", default=d[0] if d else None)
    if acc.get("cg_width"):
        w = acc["cg_width"]
        d = [k for k, r in enumerate(w) if r["width"] == 1.0]
        panel(ax[4], [r["seconds"] for r in w], [r["err_K"] for r in w], [f"w {r['width']:g}" for r in w],
              f"CG width of the point fit (p = {acc['fit_pressure']:.0e})", "fit wall time [s]",
              "|K_fit / K_global − 1|", default=d[0] if d else None)
    if acc.get("ensemble"):
        e = acc["ensemble"]
        panel(ax[5], [r["realisations"] for r in e], [r["fit_err_G"] for r in e], [f"{r['realisations']} real." for r in e],
              "ensemble size (point fit; cost ∝ realisations)", "realisations", "|G_fit / G_global − 1|")
    fig.tight_layout()
    files = [str(p) for p in save_figure(fig, path)]
    plt.close(fig)
    return files

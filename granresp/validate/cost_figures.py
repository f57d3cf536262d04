"""Figures of the report's cost section: one per question, error (or half-width) against cost.

Each figure plots the rows of :mod:`granresp.validate.accuracy` or the results of
:mod:`granresp.validate.studies`; every knob series is a line with ``gid="knob"``
(so :func:`figure_problems` can check it), the default is a ring marker with the
legend entry "default". Log axes keep matplotlib's own minor-tick labels, so an axis
spanning less than a decade is still labelled. Times are those the studies
recorded (wall seconds for the numerical knobs, CPU seconds for the statistics).
"""

from __future__ import annotations

import numpy as np
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from ..plot.figures import save_figure, subplots
from .studies import all_halfwidths, joint_law

FLOOR = 1e-16  # an error of exactly 0 (identical floats) is drawn here, and said so on the axis


def _pos(v):
    v = np.asarray(v, float)
    return np.where(v == 0, FLOOR, v)


def _knob(ax, x, y, label, fmt="o-", **kw):
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y) & (y > 0) & (x > 0)
    o = np.argsort(x[ok], kind="stable")  # a line through the points in the order of the abscissa
    (line,) = ax.plot(x[ok][o], y[ok][o], fmt, label=label, ms=5, **kw)
    line.set_gid("knob")
    return line


def _default(ax, x, y, first=True):
    if np.isfinite(x) and np.isfinite(y) and y > 0:
        ax.plot([x], [y], "o", ms=13, mfc="none", mec="k", mew=1.5, label="default" if first else None)


def _finish(fig, path):
    for a in fig.axes:
        for axis, lim, setter in ((a.xaxis, a.get_xlim(), a.set_xscale), (a.yaxis, a.get_ylim(), a.set_yscale)):
            if axis.get_scale() == "log" and max(lim) / min(lim) < 10:  # under a decade: linear ticks read better
                setter("linear")
            elif axis.get_scale() == "log" and max(lim) / min(lim) < 100:
                # one to two decades: plain labels at 1, 2, 5 x 10^k (the default labels every minor tick
                # as "3 x 10^0", and they overlap)
                axis.set_major_locator(LogLocator(base=10.0, subs=(1.0, 2.0, 5.0)))
                axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
                axis.set_minor_formatter(NullFormatter())
        a.grid(True, which="major", alpha=0.3)
        if a.get_legend_handles_labels()[0]:
            a.legend(fontsize=7)
    fig.tight_layout()
    return [str(p) for p in save_figure(fig, path)]


def figure_problems(fig, min_points: int = 4) -> list:
    """What makes ``fig`` unreadable: axes without tick labels, knob series with < ``min_points`` points."""
    fig.canvas.draw()
    out = []
    for k, a in enumerate(fig.axes):
        for name, axis, lim, k in (("x", a.xaxis, a.get_xlim(), 0), ("y", a.yaxis, a.get_ylim(), 1)):
            lo, hi = min(lim), max(lim)
            ticks = [  # labels with text, at a position inside the view
                t
                for t in axis.get_majorticklabels() + axis.get_minorticklabels()
                if t.get_text().strip() and t.get_visible() and lo <= t.get_position()[k] <= hi
            ]
            if not ticks:
                out.append(f"axes {k} ({a.get_title()!r}): no tick labels on the {name} axis")
        for line in a.get_lines():
            if line.get_gid() == "knob" and len(line.get_xdata()) < min_points:
                out.append(
                    f"axes {k} ({a.get_title()!r}): series {line.get_label()!r} has {len(line.get_xdata())} "
                    f"points (< {min_points})"
                )
    return out


# ---------------------------------------------------------------- numerical knobs
def balance_figure(rows, n, path):
    """Error in K, G and the point response against the packing's force balance and jam time."""
    fig, ax = subplots(1, 2, figsize=(11, 4.2))
    ok = [r for r in rows if np.isfinite(r["err_K"])]
    res = [r["residual"] for r in ok]
    sec = [r["seconds"] for r in ok]
    for key, lab in (("err_K", "|ΔK/K|"), ("err_G", "|ΔG/G|"), ("err_u", "‖Δu‖/‖u‖ point response")):
        y = _pos([r.get(key, np.nan) for r in ok])
        _knob(ax[0], res, y, lab)
        _knob(ax[1], sec, y, lab)
    d = [k for k, r in enumerate(ok) if r["stage"].startswith("+ Newton") and r["residual"] < 1e-12]
    if d:
        k = d[0]
        _default(ax[0], res[k], _pos([ok[k]["err_G"]])[0])
        _default(ax[1], sec[k], _pos([ok[k]["err_G"]])[0])
    for a in ax:
        a.set_xscale("log")
        a.set_yscale("log")
        a.set_ylabel(f"relative error vs polished state ({FLOOR:.0e} = exact)")
    ax[0].set_xlabel("max net force / mean contact force (the balance tolerance)")
    ax[1].set_xlabel("jam wall time, one rung [s]")
    ax[0].set_title(f"packing force balance (N = {n}, p = 1e-2)", fontsize=9)
    ax[1].set_title("error against wall time", fontsize=9)
    return _finish(fig, path)


def solver_figure(rows, pressure, path):
    """Error in K, G against wall time for AMG-CG at each tolerance; the direct solve marked."""
    fig, ax = subplots(1, 1, figsize=(6.5, 4.5))
    amg = [r for r in rows if r["method"] == "amg"]
    for key, lab in (("err_K", "|ΔK/K|, AMG-CG"), ("err_G", "|ΔG/G|, AMG-CG")):
        _knob(ax, [r["seconds"] for r in amg], _pos([r[key] for r in amg]), lab)
    for r in amg:
        ax.annotate(
            f"{r['tol']:.0e}",
            (r["seconds"], _pos([r["err_G"]])[0]),
            fontsize=7,
            xytext=(4, -8),
            textcoords="offset points",
        )
    d = [r for r in rows if r["method"] == "direct"]
    if d:
        _default(ax, d[0]["seconds"], FLOOR)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("moduli wall time [s]")
    ax.set_ylabel(f"relative error vs direct at 1e-12 ({FLOOR:.0e} = exact)")
    ax.set_title(f"solver and tolerance (labels: AMG tol; p = {pressure:.0e}; default: direct)", fontsize=9)
    return _finish(fig, path)


def fe_figure(rows, path):
    """Relative L2 error of σ and u against the FE solve time, per order (grading 1)."""
    fig, ax = subplots(1, 1, figsize=(6.5, 4.5))
    rows = [r for r in rows if r["grading"] == 1.0]
    for order in sorted({r["order"] for r in rows}):
        rs = [r for r in rows if r["order"] == order]
        _knob(ax, [r["seconds"] for r in rs], [r["err_sigma"] for r in rs], f"{order}: σ")
        _knob(ax, [r["seconds"] for r in rs], [r["err_u"] for r in rs], f"{order}: u", fmt="s--")
    first = True
    for r in rows:
        if r["default"]:
            for key in ("err_sigma", "err_u"):
                _default(ax, r["seconds"], r[key], first)
                first = False
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("FE solve, fresh (mesh, assembly, factorisation) [s]")
    ax.set_ylabel("relative L2 error vs exact solution")
    ax.set_title("FE mesh (h = R/4 … R/32) and order, point load in a clamped disk", fontsize=9)
    return _finish(fig, path)


def cg_order_figure(rows, pressure, path):
    """Error of the coarse-grained stress change against quadrature order and time."""
    fig, ax = subplots(1, 2, figsize=(11, 4.2))
    o = [r["order"] for r in rows]
    e = _pos([r["err"] for r in rows])
    t = [r["seconds"] for r in rows]
    _knob(ax[0], o, e, "rel. error of δσ")
    _knob(ax[1], t, e, "rel. error of δσ")
    for r, ei in zip(rows, e):
        if r["order"] == 6:
            _default(ax[0], 6, ei)
            _default(ax[1], r["seconds"], ei)
    ax[0].set_yscale("log")
    ax[0].set_xlabel("Gauss–Legendre order of the CG line integral")
    ax[1].set_xscale("log")
    ax[1].set_yscale("log")
    ax[1].set_xlabel("coarse-graining wall time [s]")
    for a in ax:
        a.set_ylabel(f"relative error vs order 12 ({FLOOR:.0e} = exact)")
    ax[0].set_title(f"CG quadrature order (point response, p = {pressure:.0e})", fontsize=9)
    ax[1].set_title("error against wall time", fontsize=9)
    return _finish(fig, path)


def cg_width_figure(rows, pressure, path):
    """Point-fit K, G against the global moduli, against CG width and fit time."""
    fig, ax = subplots(1, 2, figsize=(11, 4.2))
    w = [r["width"] for r in rows]
    t = [r["seconds"] for r in rows]
    for key, lab in (("err_K", "|K_fit/K − 1|"), ("err_G", "|G_fit/G − 1|")):
        y = [r[key] for r in rows]
        _knob(ax[0], w, y, lab)
        _knob(ax[1], t, y, lab)
    first = True
    for r in rows:
        if r["width"] == 1.0:
            for key in ("err_K", "err_G"):
                _default(ax[0], 1.0, r[key], first)
                _default(ax[1], r["seconds"], r[key], first)
                first = False
    ax[0].set_xlabel("CG width w [<d>]")
    ax[0].set_yscale("log")
    ax[1].set_xscale("log")
    ax[1].set_yscale("log")
    ax[1].set_xlabel("point-fit wall time [s]")
    for a in ax:
        a.set_ylabel("relative distance from the global modulus")
    ax[0].set_title(f"CG width of the point fit (p = {pressure:.0e})", fontsize=9)
    ax[1].set_title("error against wall time", fontsize=9)
    return _finish(fig, path)


# ---------------------------------------------------------------- statistics
NAMES = {
    "K_exp": "K exponent a",
    "G_exp": "G exponent b",
    "ring_plateau": "ring plateau (relative)",
    "K_fit": "point-fit K (relative)",
    "G_fit": "point-fit G (relative)",
}
RELATIVE = ("ring_plateau", "K_fit", "G_fit")  # half-widths relative to the value (dimensionless)


def realisations_figure(stats, default_R, path):
    """95% half-width against realisations (top) and CPU seconds (bottom), per N, with the fitted laws."""
    hws = all_halfwidths(stats)
    obs = [o for o in NAMES if any(h.observable == o for h in hws)]
    fig, ax = subplots(2, len(obs), figsize=(4.6 * len(obs), 8), squeeze=False)
    for j, o in enumerate(obs):
        mine = sorted((h for h in hws if h.observable == o), key=lambda h: h.n)
        first = True
        for k, h in enumerate(mine):
            c = f"C{k}"
            _knob(ax[0, j], h.realisations, h.median, f"N = {h.n}", color=c)
            ax[0, j].fill_between(h.realisations, h.q25, h.q75, color=c, alpha=0.15, lw=0)
            _knob(ax[1, j], h.cpu_seconds, h.median, f"N = {h.n}", color=c)
            if h.law is not None:
                r = np.geomspace(h.realisations.min(), h.realisations.max(), 20)
                ax[0, j].plot(r, h.law(r), ":", color=c, label=f"fit ∝ R^{h.law.exponent:.2f}")
            if default_R in h.realisations:
                i = int(np.flatnonzero(h.realisations == default_R)[0])
                _default(ax[0, j], default_R, h.median[i], first)
                _default(ax[1, j], h.cpu_seconds[i], h.median[i], first)
                first = False
        one_p = np.isfinite(mine[0].pressure)  # an observable of one pressure (the plateau has none set)
        ax[0, j].set_xlabel("realisations R" + ("" if one_p else " per pressure"))
        ax[1, j].set_xlabel(
            "CPU seconds (R × CPU of one realisation" + (")" if one_p else " at every pressure)"), fontsize=8
        )
        unit = "" if o in RELATIVE else " (exponent units)"
        for a in ax[:, j]:
            a.set_xscale("log")
            a.set_yscale("log")
            a.set_ylabel(f"95% half-width, {NAMES[o]}{unit}")
        where = f" (p = {mine[0].pressure:.0e})" if one_p else ""
        ax[0, j].set_title(f"{NAMES[o]}{where}: half-width ∝ R^b\n(b = −1/2: central limit)", fontsize=9)
    return _finish(fig, path)


def sizes_figure(stats, default_N, path):
    """95% half-width at a common R against N, with the joint law ``a R^b N^c``."""
    hws = stats["halfwidths"]
    obs = [o for o in ("K_exp", "G_exp") if any(h.observable == o for h in hws)]
    fig, ax = subplots(1, len(obs), figsize=(5.5 * len(obs), 4.5), squeeze=False)
    ax = ax[0]
    for j, o in enumerate(obs):
        mine = sorted((h for h in hws if h.observable == o), key=lambda h: h.n)
        Rs = sorted(set.intersection(*(set(h.realisations.tolist()) for h in mine)))
        law = joint_law(hws, o)
        for k, R in enumerate(R for R in Rs if R in (2, 4, max(Rs))):
            n = [h.n for h in mine]
            y = [float(h.median[h.realisations == R][0]) for h in mine]
            _knob(ax[j], n, y, f"R = {R}", color=f"C{k}")
            nn = np.geomspace(min(n), max(n), 20)
            ax[j].plot(nn, law(R, nn), ":", color=f"C{k}")
            if default_N in n:
                _default(ax[j], default_N, y[n.index(default_N)], k == 0)
        ax[j].plot([], [], "k:", label=f"joint fit ∝ R^{law.exp_R:.2f} N^{law.exp_N:.2f}")
        ax[j].set_xscale("log")
        ax[j].set_yscale("log")
        ax[j].set_xlabel("N (particles per packing)")
        ax[j].set_ylabel(f"95% half-width, {NAMES[o]}")
        ax[j].set_title(f"{NAMES[o]} against N (p ≥ {stats['p_min']:.0e})", fontsize=9)
    return _finish(fig, path)


def bias_figure(stats, default_N, path):
    """Each exponent against N with its 95% interval; the largest N's value as a band."""
    rows = stats["bias"]
    obs = [o for o in ("K_exp", "G_exp") if any(e.observable == o for e in rows)]
    fig, ax = subplots(1, len(obs), figsize=(5.5 * len(obs), 4.5), squeeze=False)
    ax = ax[0]
    for j, o in enumerate(obs):
        es = sorted((e for e in rows if e.observable == o), key=lambda e: e.n)
        n = np.array([e.n for e in es], float)
        v = np.array([e.value for e in es])
        lo = v - np.array([e.ci[0] for e in es])
        hi = np.array([e.ci[1] for e in es]) - v
        ax[j].errorbar(n, v, yerr=[lo, hi], fmt="none", ecolor="C0", capsize=3)
        _knob(ax[j], n, v, "exponent, 95% CI", color="C0")
        ax[j].axhspan(es[-1].ci[0], es[-1].ci[1], color="C1", alpha=0.2, label=f"N = {es[-1].n}, 95% CI")
        if default_N in n:
            _default(ax[j], default_N, v[list(n).index(default_N)])
        ax[j].set_xscale("log")
        ax[j].set_xlabel("N (particles per packing)")
        ax[j].set_ylabel(f"{NAMES[o]} (p ≥ {stats['p_min']:.0e})")
        ax[j].set_title(f"finite-size bias of the {NAMES[o]}", fontsize=9)
    return _finish(fig, path)


def cost_figures(acc, stats, mode, folder) -> dict:
    """Every cost-section figure whose data exists; ``{name: [paths]}``."""
    figs = {}
    if acc.get("balance"):
        figs["cost_balance"] = balance_figure(acc["balance"], acc.get("balance_n"), folder / "cost_balance")
    if acc.get("solver"):
        figs["cost_solver"] = solver_figure(acc["solver"], acc["solver_pressure"], folder / "cost_solver")
    if acc.get("fe"):
        figs["cost_fe"] = fe_figure(acc["fe"], folder / "cost_fe")
    if acc.get("cg_order"):
        figs["cost_cg_order"] = cg_order_figure(acc["cg_order"], acc["fit_pressure"], folder / "cost_cg_order")
    if acc.get("cg_width"):
        figs["cost_cg_width"] = cg_width_figure(acc["cg_width"], acc["fit_pressure"], folder / "cost_cg_width")
    if stats and stats.get("halfwidths"):
        figs["cost_realisations"] = realisations_figure(stats, mode.realisations, folder / "cost_realisations")
        if len({h.n for h in stats["halfwidths"]}) >= 2:
            figs["cost_sizes"] = sizes_figure(stats, mode.n_global, folder / "cost_sizes")
            figs["cost_bias"] = bias_figure(stats, mode.n_global, folder / "cost_bias")
    return figs

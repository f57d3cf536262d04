"""Figures of the at-scale tier (:mod:`granresp.validate.scale`), PNG + PDF; each returns its paths.

Units: lengths in mean diameters ``<d>``, pressures in ``E* <R>``, ``u⊥`` per unit strain in ``<d>``.
Dotted lines are the anchors' slopes (the paper's −1, Lerner et al.'s −1/2), drawn through the
largest-Δz point.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter

from ..plot.figures import save_figure, subplots


def _save(fig, path) -> list:
    return [str(f) for f in save_figure(fig, path)]


def _ticks(ax, which="xy"):
    """Log axes labelled at 1, 2, 5 × 10^k as plain numbers (one or two decades per axis)."""
    for name in which:
        axis = ax.xaxis if name == "x" else ax.yaxis
        axis.set_major_locator(LogLocator(base=10, subs=(1.0, 2.0, 5.0)))
        axis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
        axis.set_minor_formatter(NullFormatter())


def lengths_figure(M, data, per, path) -> list:
    """r⁴C(r) of the periodic dipole at the largest N (one curve per p, normalised to its peak);
    every length against Δz at each N cached, with the two anchors' slopes."""
    from .scale_analysis import LENGTHS, pooled_profile

    sizes = sorted({n for n, _ in data})
    fig, ax = subplots(1, 1 + len(sizes), figsize=(5.4 * (1 + len(sizes)), 4.4))
    n_top = sizes[-1]  # the largest N cached so far
    big = sorted(((p, e) for (n, p), e in data.items() if n == n_top), key=lambda pe: pe[0])
    for k, (p, e) in enumerate(big):
        for j, (name, ls) in enumerate((("dipole", "-"), ("dipole_bare", "--"))):
            r, y = pooled_profile(e["correlation"][name])
            if len(r) and np.nanmax(y) > 0:
                ax[0].loglog(r, y / np.nanmax(y), ls, color=f"C{k}", label=f"p = {p:.0e}" if j == 0 else None)
    _ticks(ax[0], "x")
    ax[0].set_xlabel("r  [<d>]")
    ax[0].set_ylabel("r⁴ C(r) / max")
    ax[0].set_title(f"dipole, N = {n_top} (dashed: no prestress)")
    ax[0].legend(fontsize=8)
    marks = {"lstar": "o", "dipole": "s", "dipole_clamped": "^", "dipole_bare": "v"}
    for a, n in zip(ax[1:], sizes):
        rows = sorted((np.mean(data[(n, p)]["delta_z"]), per[(n, p)]) for (m, p) in data if m == n)
        if not rows:
            continue
        dz = np.array([r[0] for r in rows])
        for which, mk in marks.items():
            v = np.array([r[1][which][0] for r in rows])
            lo = np.array([r[1][which][1][0] for r in rows])
            hi = np.array([r[1][which][1][1] for r in rows])
            err = np.abs(np.vstack([v - lo, hi - v]))
            err[~np.isfinite(err)] = 0
            a.errorbar(dz, v, yerr=err, fmt=mk, mfc="none", label=LENGTHS[which], capsize=2)
        top = np.nanargmax(dz)
        y0 = np.nanmax([r[1]["dipole"][0] for r in rows])
        x = np.geomspace(dz.min(), dz.max(), 10)
        for s, lab in ((-1.0, "Δz^-1 (paper)"), (-0.5, "Δz^-1/2 (Lerner et al.)")):
            a.loglog(x, y0 * (x / dz[top]) ** s, "k:" if s == -1 else "k-.", lw=1, label=lab)
        a.set_xscale("log")
        a.set_yscale("log")
        _ticks(a)
        a.set_xlabel("Δz")
        a.set_ylabel("length  [<d>]")
        a.set_title(f"N = {n}")
    ax[-1].legend(fontsize=7, loc="center left", bbox_to_anchor=(1.02, 0.5))
    fig.tight_layout()
    return _save(fig, Path(path) / "scale_lengths")


def size_figure(M, size, beta, path) -> list:
    """u⊥/L^1/2 against L/ℓ*, ℓ* = Δz^-β (the fitted β), one marker per N."""
    from .scale_analysis import size_curves

    fig, ax = subplots(1, 1, figsize=(5.5, 4.2))
    for k, (dz, L, y) in enumerate(size_curves(size)):
        ax.loglog(L * dz**beta, y, "o-", color=f"C{k}", mfc="none", label=f"Δz = {dz:.3f}")
    _ticks(ax)
    ax.set_xlabel(f"L / ℓ*,  ℓ* = Δz^-{beta:.2f}")
    ax.set_ylabel("u⊥ / L^1/2  [<d>^1/2 per unit strain]")
    ax.legend(fontsize=8)
    return _save(fig, Path(path) / "scale_size")


def rim_figure(M, mid, rim, path) -> list:
    """G_fit/G against 1/R_c, one line per pressure."""
    fig, ax = subplots(1, 1, figsize=(5.5, 4.2))
    for k, (p, fits) in enumerate(sorted(rim.items())):
        G = float(np.mean(mid[p]["G"][: M.rim_realisations]))
        x = np.array([1 / f["clamp_radius"] for f in fits])
        y = np.array([f["G"] / G for f in fits])
        e = np.array([[(f["G"] - f["G_ci"][0]) / G, (f["G_ci"][1] - f["G"]) / G] for f in fits]).T
        ax.errorbar(x, y, yerr=np.abs(e), fmt="o-", color=f"C{k}", mfc="none", capsize=2, label=f"p = {p:.0e}")
    ax.axhline(1, color="k", lw=0.8)
    ax.set_xlabel("1 / R_c  [1/<d>]")
    ax.set_ylabel("G_fit / G")
    ax.legend(fontsize=8)
    return _save(fig, Path(path) / "scale_rim")


def ensembles_figure(M, fixed, path) -> list:
    """Fraction of fixed-cell packings unstable to shear against p, one line per N."""
    fig, ax = subplots(1, 1, figsize=(5.5, 4.2))
    for k, n in enumerate(sorted({n for n, _ in fixed})):
        ps = sorted(p for m, p in fixed if m == n)
        f = [float(np.mean(~np.asarray(fixed[(n, p)]["stable"], bool))) for p in ps]
        ax.semilogx(ps, f, "o-", color=f"C{k}", mfc="none", label=f"N = {n}")
    ax.set_xlabel("p  [E* <R>]")
    ax.set_ylabel("fraction unstable to shear (fixed cell)")
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize=8)
    return _save(fig, Path(path) / "scale_ensembles")


def length_scales_figure(data, per, statuses, path) -> list:
    """Every bulk length against Δz (log–log; filled: box-free, open: set by the box or a bound), one
    marker per quantity and one colour per N, with the slopes −1 and −1/2; ω* on its own panel
    against the slopes 1 and 3/2.

    ``data[(n, p)]``: :func:`granresp.validate.bulk.bulk_data`; ``per[(n, p)][which] = (value, ci)``;
    ``statuses[which]``: :class:`granresp.validate.box.BoxStatus`."""
    from .bulk import BULK, bulk_censored

    fig, ax = subplots(1, 2, figsize=(13, 6.0), gridspec_kw={"width_ratios": (2.2, 1)})
    marks = {
        "ell_L": "o",
        "ell_T": "s",
        "cross_T": "^",
        "cross_L": "v",
        "dipole_images": "D",
        "dipole_bare_images": "P",
        "omega_star": "o",
    }
    ns = sorted({n for n, _ in data})
    for k, n in enumerate(ns):
        keys = sorted((np.mean(data[(m, p)]["delta_z"]), (m, p)) for (m, p) in data if m == n)
        dz = np.array([d for d, _ in keys])
        for which, bl in BULK.items():
            a = ax[0] if bl.length else ax[1]
            v = np.array([per[key][which][0] for _, key in keys])
            lo = np.array([per[key][which][1][0] for _, key in keys])
            hi = np.array([per[key][which][1][1] for _, key in keys])
            err = np.abs(np.vstack([v - lo, hi - v]))
            err[~np.isfinite(err)] = 0
            free = np.array(
                [not statuses[which].limited[key] and not bulk_censored(data[key], which) for _, key in keys]
            )
            lab = f"{bl.what.split(' (')[0]}, N = {n}"
            for sel, face in ((free, f"C{k}"), (~free, "none")):
                if sel.any():
                    a.errorbar(
                        dz[sel],
                        v[sel],
                        yerr=err[:, sel],
                        fmt=marks[which],
                        color=f"C{k}",
                        mfc=face,
                        capsize=2,
                        label=lab if face != "none" or not free.any() else None,
                    )
    for a, slopes in ((ax[0], ((-1.0, "Δz^-1"), (-0.5, "Δz^-1/2"))), (ax[1], ((1.0, "Δz"), (1.5, "Δz^3/2")))):
        lines = a.get_lines()
        if not lines:
            continue
        x = np.geomspace(
            min(np.mean(e["delta_z"]) for e in data.values()), max(np.mean(e["delta_z"]) for e in data.values()), 10
        )
        y0 = np.nanmedian([y for ln in lines for y in ln.get_ydata()])
        for s, lab in slopes:
            a.plot(x, y0 * (x / np.sqrt(x[0] * x[-1])) ** s, "k:" if abs(s) == 1 else "k-.", lw=1, label=lab)
        a.set_xscale("log")
        a.set_yscale("log")
        _ticks(a, "x")
        a.set_xlabel("Δz")
    ax[0].set_ylabel("length  [<d>]")
    ax[0].set_title("bulk lengths (filled: box-free; open: set by the box, or a bound)")
    ax[1].set_ylabel("ω* / √(k̄/m̄)")
    ax[1].set_title("onset of the plateau of D(ω)")
    ax[0].legend(fontsize=6.5, ncol=2, loc="upper center", bbox_to_anchor=(0.5, -0.12))
    ax[1].legend(fontsize=7)
    fig.subplots_adjust(left=0.06, right=0.98, top=0.94, bottom=0.3, wspace=0.25)
    return _save(fig, Path(path) / "length_scales")

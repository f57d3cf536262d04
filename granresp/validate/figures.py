"""Figures of the validation report (PNG + PDF), from the data of :func:`granresp.validate.runner.run_validation`.

Units: pressure and moduli in ``E* <R>`` (Hertz; the paper's), ``k`` for the
harmonic control; lengths in mean diameters ``<d>``; displacements per unit
strain ``u/γ`` in ``<d>``. Every function returns the saved paths.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
from matplotlib.ticker import NullFormatter

from ..plot.figures import (
    force_network_figure,
    ring_scaling_figure,
    save_figure,
    subplots,
)
from .claims import _groups_by_pressure, ring_summary
from .cost_figures import cost_figures

PU = "p  [E* <R>]"


def _save(fig, path):

    files = save_figure(fig, path)
    return [str(f) for f in files]


def _guide(ax, x, y0, slope, label, x0=None):
    x = np.geomspace(min(x), max(x), 20)
    x0 = x0 if x0 is not None else x[0]
    ax.loglog(x, y0 * (x / x0) ** slope, "k:", lw=1, label=label)


def _sorted(d):
    return [(p, d[p]) for p in sorted(d)]


def _mean_err(a):
    a = np.asarray(a, float)
    return a.mean(), (a.std(ddof=1) / np.sqrt(len(a)) if len(a) > 1 else 0.0)


def moduli_figure(glob, loc, path):
    """K, G vs p (global diamonds, point-fit squares with 95% intervals), Δz vs p, G/K vs Δz."""
    fig, ax = subplots(1, 3, figsize=(13, 4))
    G = _sorted(glob)
    P = np.array([e["pressure"].mean() for _, e in G])
    for key, col in (("K", "C0"), ("G", "C1")):
        m = np.array([_mean_err(e[key]) for _, e in G])
        ax[0].errorbar(P, m[:, 0], yerr=m[:, 1], fmt="D", mfc="none", color=col, label=f"{key} global")
        L = [(p, e) for p, e in _sorted(loc) if "fit" in e]
        if L:
            pl = np.array([e["pressure"].mean() for _, e in L])
            v = np.array([e["fit"][key] for _, e in L])
            ci = np.array([e["fit"][f"{key}_ci"] for _, e in L])
            ax[0].errorbar(
                pl, v, yerr=[v - ci[:, 0], ci[:, 1] - v], fmt="s", color=col, ms=5, label=f"{key} point fit (95% CI)"
            )
    _guide(ax[0], P, np.mean(glob[min(glob)]["K"]), 1 / 3, "p^1/3", P[0])
    _guide(ax[0], P, np.mean(glob[min(glob)]["G"]), 2 / 3, "p^2/3", P[0])
    ax[0].set_xscale("log")
    ax[0].set_yscale("log")
    ax[0].set_xlabel(PU)
    ax[0].set_ylabel("K, G  [E* <R>]  (energy convention)")
    ax[0].legend(fontsize=7)
    ax[0].set_title("(Fig. 2a) moduli")
    dz = np.array([_mean_err(e["delta_z"]) for _, e in G])
    ax[1].errorbar(P, dz[:, 0], yerr=dz[:, 1], fmt="o")
    _guide(ax[1], P, dz[0, 0], 1 / 3, "p^1/3")
    ax[1].set_xscale("log")
    ax[1].set_yscale("log")
    ax[1].set_xlabel(PU)
    ax[1].set_ylabel("Δz = z − 4")
    ax[1].legend(fontsize=7)
    gk = np.array([np.mean(e["G"]) / np.mean(e["K"]) for _, e in G])
    ax[2].loglog(dz[:, 0], gk, "o", label="global")
    _guide(ax[2], dz[:, 0], gk[0], 1.0, "slope 1")
    ax[2].set_xlabel("Δz")
    ax[2].set_ylabel("G / K")
    ax[2].legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


def alpha_figure(glob, path):
    """P(α) for shear and compression across pressures (Fig. 2c, d) with the peak-width inset."""
    fig, axes = subplots(1, 2, figsize=(11, 4.2))
    G = _sorted(glob)
    P = np.array([e["pressure"].mean() for _, e in G])
    for ax, ld, title in zip(axes, ("simple_shear", "compression"), ("(Fig. 2c) shear", "(Fig. 2d) compression")):
        for p, e in G:
            h = sum(r["alpha_counts"] for r in e[ld])
            nb = len(h)
            c = (np.arange(nb) + 0.5) * np.pi / nb
            ax.plot(c / np.pi, h / h.sum() * nb / np.pi, "-", lw=1.2, label=f"p = {p:.0e}")
        ax.set_xlabel("α / π")
        ax.set_ylabel("P(α)")
        ax.set_yscale("log")
        ax.set_title(title)
        ax.legend(fontsize=7, loc="upper left")
        # compression: the high-p peak sits at α = π, so the inset goes bottom left
        ins = ax.inset_axes([0.62, 0.6, 0.35, 0.35] if ld == "simple_shear" else [0.1, 0.12, 0.3, 0.3])
        w = np.array([np.mean([r["ratio"] for r in e[ld]]) for _, e in G])
        ins.loglog(P, w, "o", ms=3)
        _guide(ins, P, w[0], 1 / 3, "p^1/3")
        ins.set_xlabel("p", fontsize=7)
        ins.set_ylabel("median |u∥/u⊥|", fontsize=7)
        ins.tick_params(labelsize=6)

        ins.yaxis.set_minor_formatter(NullFormatter())
        ins.legend(fontsize=6, loc="lower right")
    fig.tight_layout()
    return _save(fig, path)


def uperp_figure(glob, path):
    """Scaled P(u⊥) collapse (Fig. 2b; shear ×p^1/6, compression ×p^1/3) and typical u∥, u⊥ vs p."""
    fig, ax = subplots(1, 3, figsize=(14, 4))
    G = _sorted(glob)
    P = np.array([e["pressure"].mean() for _, e in G])
    for a, ld, s, name in ((ax[0], "simple_shear", 1 / 6, "shear"), (ax[1], "compression", 1 / 3, "compression")):
        for p, e in G:
            u = np.concatenate([r["u_perp_all"] for r in e[ld]]) * p**s
            u = u[u > 0]
            bins = np.geomspace(np.percentile(u, 0.5), np.percentile(u, 99.9), 40)
            h, b = np.histogram(u, bins=bins, density=True)
            a.loglog(np.sqrt(b[1:] * b[:-1]), h, "-", label=f"p = {p:.0e}")
        a.set_xlabel(f"|u⊥| p^{'1/6' if s < 0.2 else '1/3'} / γ  [<d>]")
        a.set_ylabel("P")
        a.set_title(f"(Fig. 2b) scaled P(u⊥), {name}")
        a.legend(fontsize=7)
    for ld, mk, name in (("simple_shear", "o", "shear"), ("compression", "s", "compression")):
        for comp, col in (("u_perp", "C0"), ("u_par", "C1")):
            y = np.array([np.mean([r[comp] for r in e[ld]]) for _, e in G])
            ax[2].loglog(
                P,
                y,
                mk + "-",
                color=col,
                mfc="none" if ld == "compression" else col,
                label=f"{'u⊥' if comp == 'u_perp' else 'u∥'} {name}",
            )
    # guides through the highest-pressure point of the series they belong to
    for ld, comp, sl, lab in (
        ("simple_shear", "u_perp", -1 / 6, "p^−1/6"),
        ("compression", "u_perp", -1 / 3, "p^−1/3"),
        ("simple_shear", "u_par", 1 / 6, "p^1/6"),
    ):
        y0 = np.mean([r[comp] for r in G[-1][1][ld]])
        ax[2].loglog(P, y0 * (P / P[-1]) ** sl, "k:", lw=0.8)
        ax[2].annotate(lab, (P[0], y0 * (P[0] / P[-1]) ** sl), fontsize=7)
    ax[2].set_xlabel(PU)
    ax[2].set_ylabel("median |u| / γ  [<d>]")
    ax[2].legend(fontsize=6, ncol=2)
    fig.tight_layout()
    return _save(fig, path)


def network_figure(loc, path):
    """Force networks of the point response (first realisation) at three pressures (Fig. 1)."""

    L = _sorted(loc)
    pick = sorted({0, len(L) // 2, len(L) - 1})
    panels = [(L[k][1]["packings"][0], L[k][1]["point_response"], f"p = {L[k][0]:.0e}") for k in pick]
    return _save(force_network_figure(panels), path)


def fig3a_figure(loc, p0, folder):
    """Copy the discrete-vs-FE comparison (granresp.plot.figures.fit_comparison_figure) at the pressure nearest p0."""
    p = min(loc, key=lambda q: abs(np.log(q / p0)))
    src = Path(loc[p]["fit_folder"]) / "fe_comparison"
    out = []
    for ext in (".png", ".pdf"):
        dst = Path(folder) / f"fig3a_fe_comparison_p{p:.0e}{ext}"
        shutil.copyfile(src.with_suffix(ext), dst)
        out.append(str(dst))
    return out


def rings_figure(loc, path):
    """Fig. 3b-d (ring_scaling_figure) and ℓ* against 1/Δz."""

    res, dz, ls = [], [], []
    for p, e in _sorted(loc):
        rc = float(e["ring_clamp_radius"])
        st, A, pl, l_star = ring_summary(e["rings"], range(len(e["rings"])), rc)
        res.append(dict(stats=st, amplitude=A, plateau=pl, label=f"p = {p:.0e}"))
        dz.append(st.delta_z)
        ls.append(l_star)
    out = _save(ring_scaling_figure(res), path)
    fig, ax = subplots(figsize=(4, 3.5))
    ax.loglog(1 / np.array(dz), ls, "o")
    _guide(ax, 1 / np.array(dz), ls[0], 1.0, "slope 1")
    ax.set_xlabel("1 / Δz")
    ax.set_ylabel("ℓ*  [<d>]")
    ax.legend(fontsize=7)
    fig.tight_layout()
    return out + _save(fig, Path(path).with_name("lstar"))


def controls_figure(data, path):
    """Harmonic law (K, G vs p), unstressed vs stressed G/K vs Δz, crystal K, G vs p."""

    fig, ax = subplots(1, 3, figsize=(13, 4))
    H = _sorted(data["harmonic"])
    if H:
        P = np.array([e["pressure"].mean() for _, e in H])
        for key in ("K", "G"):
            ax[0].loglog(P, [np.mean(e[key]) for _, e in H], "o-", label=key)
        _guide(ax[0], P, np.mean(H[0][1]["G"]), 0.5, "p^1/2")
        ax[0].set_xlabel("p  [k]")
        ax[0].set_ylabel("K, G  [k]")
        ax[0].set_title("harmonic law")
        ax[0].legend(fontsize=7)
    G = _sorted(data["glob"])
    ax[1].loglog(
        [np.mean(e["delta_z"]) for _, e in G],
        [np.mean(e["G"]) / np.mean(e["K"]) for _, e in G],
        "o-",
        label="prestressed",
    )
    if data["unstressed"]:
        U = _groups_by_pressure(data["unstressed"])
        ax[1].loglog(
            [np.mean(e["delta_z"]) for e in U],
            [np.mean(e["G"]) / np.mean(e["K"]) for e in U],
            "s--",
            mfc="none",
            label="unstressed network",
        )
    ax[1].set_xlabel("Δz")
    ax[1].set_ylabel("G / K")
    ax[1].set_title("prestress on / off")
    ax[1].legend(fontsize=7)
    if data["crystal"]:
        C = _groups_by_pressure(data["crystal"])
        P = np.array([e["pressure"].mean() for e in C])
        for key in ("K", "G"):
            ax[2].loglog(P, [np.mean(e[key]) for e in C], "o-", label=key)
        _guide(ax[2], P, np.mean(C[0]["K"]), 1 / 3, "p^1/3")
        ax[2].set_xlabel(PU)
        ax[2].set_ylabel("K, G  [E* <R>]")
        ax[2].set_title("triangular crystal")
        ax[2].legend(fontsize=7)
    fig.tight_layout()
    return _save(fig, path)


def make_figures(data, folder) -> dict:
    """All report figures; ``{name: [paths]}`` (a figure whose data is missing is left out)."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    glob, loc = data["glob"], data["loc"]
    figs = {}
    if len(glob) >= 2:
        figs["moduli"] = moduli_figure(glob, loc, folder / "moduli")
        figs["alpha"] = alpha_figure(glob, folder / "alpha")
        figs["u_perp"] = uperp_figure(glob, folder / "u_perp")
        figs["controls"] = controls_figure(data, folder / "controls")
    if loc:
        figs["networks"] = network_figure(loc, folder / "fig1_networks")
        figs["fig3a"] = fig3a_figure(loc, data["mode"].fig3a_pressure, folder)
    if len(loc) >= 2:
        figs["rings"] = rings_figure(loc, folder / "fig3_rings")
    if data.get("accuracy") or data.get("statistics"):
        figs.update(cost_figures(data.get("accuracy") or {}, data.get("statistics"), data["mode"], folder))
    return figs

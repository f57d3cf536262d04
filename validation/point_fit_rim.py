"""The pinned rim of a clamped disk stiffens point-response fits near jamming: G_fit vs R_c.

    python validation/point_fit_rim.py --n 4000 --realisations 8 --pressure 1e-3 --fractions 0.2 0.3 0.45 \
        --out validation/reports/rim

For one pressure: ``realisations`` Hertz packings (cached as .npz), the global moduli, and
``fit_moduli`` with the clamped disk at ``R_c = fraction x L`` for each fraction, plus the
periodic fit. If the rim adds a boundary layer of stiffness, ``G_fit/G = 1 + l_rim/R_c``;
the script fits that line (least squares in ``1/R_c``) and reports ``l_rim`` and the
extrapolation ``R_c -> inf``. Writes ``rim_p<p>.json`` and ``rim_p<p>.png/pdf``. Units: E* <R>,
lengths in mean diameters.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
from _ensemble import cached_ensemble


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=4000)
    ap.add_argument("--realisations", type=int, default=8)
    ap.add_argument("--pressure", type=float, default=1e-3)
    ap.add_argument("--fractions", type=float, nargs="+", default=[0.2, 0.3, 0.45])
    ap.add_argument("--bootstrap", type=int, default=100)
    ap.add_argument("--out", default="validation/out/rim")
    a = ap.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import granresp
    from granresp.plot.figures import save_figure

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    p = a.pressure
    pks = cached_ensemble(out, a.n, p, a.realisations)
    ms = [granresp.elastic_moduli(pk) for pk in pks]
    K, G = float(np.mean([m.K for m in ms])), float(np.mean([m.G for m in ms]))
    L = min(float(np.min(np.diag(np.asarray(pk.cell)))) for pk in pks)
    rows = []
    for frac in sorted(a.fractions):
        fit = granresp.fit_moduli(pks, clamp_radius=frac * L, n_bootstrap=a.bootstrap)
        rows.append(
            dict(
                clamp_radius=fit.clamp_radius,
                r_max=fit.r_max,
                K_ratio=fit.K / K,
                G_ratio=fit.G / G,
                K_ci=(fit.K_ci / K).tolist(),
                G_ci=(fit.G_ci / G).tolist(),
                residual=fit.residual,
            )
        )
        print(json.dumps(rows[-1]), flush=True)
    per = granresp.fit_moduli(pks, boundary="periodic", n_bootstrap=a.bootstrap)
    periodic = dict(
        r_max=per.r_max,
        K_ratio=per.K / K,
        G_ratio=per.G / G,
        K_ci=(per.K_ci / K).tolist(),
        G_ci=(per.G_ci / G).tolist(),
        residual=per.residual,
    )
    x = np.array([1.0 / r["clamp_radius"] for r in rows])
    y = np.array([r["G_ratio"] for r in rows])
    slope, icpt = np.polyfit(x, y, 1)
    res = dict(
        N=a.n,
        realisations=a.realisations,
        pressure=p,
        delta_z=float(np.mean([pk.delta_z for pk in pks])),
        K_global=K,
        G_global=G,
        clamped=rows,
        periodic=periodic,
        G_ratio_extrapolated=float(icpt),
        l_rim=float(slope / icpt),
    )
    (out / f"rim_p{p:.0e}.json").write_text(json.dumps(res, indent=1))
    print(json.dumps({k: v for k, v in res.items() if k not in ("clamped", "periodic")}))

    fig, ax = plt.subplots(figsize=(4.5, 3.5))
    ci = np.array([r["G_ci"] for r in rows])
    ax.errorbar(x, y, yerr=[y - ci[:, 0], ci[:, 1] - y], fmt="s", label="clamped disk")
    xx = np.linspace(0, x.max() * 1.05, 20)
    ax.plot(xx, icpt + slope * xx, "--", label=f"1 + l/R_c fit: l = {slope / icpt:.1f}, R_c->inf: {icpt:.2f}")
    ax.errorbar(
        [0],
        [periodic["G_ratio"]],
        yerr=[[periodic["G_ratio"] - periodic["G_ci"][0]], [periodic["G_ci"][1] - periodic["G_ratio"]]],
        fmt="o",
        mfc="none",
        label="periodic",
    )
    ax.axhline(1.0, color="k", lw=0.5)
    ax.set_xlabel("1 / R_c  [1/<d>]")
    ax.set_ylabel("G_fit / G_global")
    ax.set_title(f"N = {a.n}, p = {p:g}, {a.realisations} realisations", fontsize=9)
    ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, out / f"rim_p{p:.0e}.png")


if __name__ == "__main__":
    main()

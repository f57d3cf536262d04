"""Paper Fig. 2a: K and G from point-response fits against the global moduli, across pressures.

    python validation/fig2a_point_fit.py --n 2000 --realisations 16 --pressures 1e-3 1e-2 1e-1 \
        --out validation/reports/fig2a

For each pressure: ``realisations`` Hertz packings (cached as .npz in the output folder),
global moduli from ``elastic_moduli`` (energy convention and stress–strain), and
``fit_moduli`` on the ensemble for each ``--boundary`` (clamped disk, R_c = 0.45 L; periodic
cell; Gaussian CG of one diameter, FE twin of the same geometry). Writes ``fig2a.png/pdf``
(K and G vs p: point fits with 95% bootstrap intervals as squares — filled clamped, open
periodic — global as diamonds), ``compare_<boundary>_p<p>.png`` and ``fig2a.json``. Units: E* <R>.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
from _ensemble import cached_ensemble

from granresp.core import jsonio


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--realisations", type=int, default=4)
    ap.add_argument("--pressures", type=float, nargs="+", default=[1e-3, 1e-2, 1e-1])
    ap.add_argument("--bootstrap", type=int, default=100)
    ap.add_argument("--boundary", nargs="+", default=["clamped", "periodic"], choices=["clamped", "periodic"])
    ap.add_argument("--out", default="validation/out/fig2a")
    a = ap.parse_args()

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    import granresp
    from granresp.plot.figures import fit_comparison_figure, save_figure

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for p in sorted(a.pressures):
        pks = cached_ensemble(out, a.n, p, a.realisations)
        ms = [granresp.elastic_moduli(pk) for pk in pks]
        row = dict(
            pressure=p,
            delta_z=float(np.mean([pk.delta_z for pk in pks])),
            K_global=float(np.mean([m.K for m in ms])),
            G_global=float(np.mean([m.G for m in ms])),
            K_phys_global=float(np.mean([m.K_phys for m in ms])),
            G_phys_global=float(np.mean([m.G_phys for m in ms])),
            p_over_G=float(pks[0].reduced_pressure / np.mean([m.G for m in ms])),
            fits={},
        )
        for b in a.boundary:
            fit = granresp.fit_moduli(pks, n_bootstrap=a.bootstrap, boundary=b)
            save_figure(fit_comparison_figure(fit), out / f"compare_{b}_p{p:.0e}.png")
            row["fits"][b] = dict(
                K_fit=fit.K,
                G_fit=fit.G,
                K_ci=np.asarray(fit.K_ci).tolist(),
                G_ci=np.asarray(fit.G_ci).tolist(),
                residual=fit.residual,
                r_min=fit.r_min,
                r_max=fit.r_max,
                # periodic: no clamp (null, not NaN: JSON has none)
                clamp_radius=float(fit.clamp_radius) if np.isfinite(fit.clamp_radius) else None,
                K_ratio=fit.K / row["K_global"],
                G_ratio=fit.G / row["G_global"],
            )
        rows.append(row)
        print(jsonio.dumps(row, indent=None), flush=True)
    P = np.array([r["pressure"] for r in rows])
    fig, ax = plt.subplots(figsize=(5, 4))
    for key, col in (("K", "C0"), ("G", "C1")):
        for b, dx in zip(a.boundary, (0.93, 1.07)):
            fitv = np.array([r["fits"][b][f"{key}_fit"] for r in rows])
            ci = np.array([r["fits"][b][f"{key}_ci"] for r in rows])
            ax.errorbar(
                P * dx,
                fitv,
                yerr=[fitv - ci[:, 0], ci[:, 1] - fitv],
                fmt="s",
                color=col,
                mfc=col if b == "clamped" else "none",
                label=f"{key} point fit ({b})",
            )
        ax.loglog(
            P,
            [r[f"{key}_global"] for r in rows],
            "D",
            mfc="none",
            color="k" if key == "G" else "0.5",
            label=f"{key} global",
        )
    ax.set_xlabel("p [E* <R>]")
    ax.set_ylabel("K, G [E* <R>]")
    ax.legend(fontsize=8)
    fig.tight_layout()
    save_figure(fig, out / "fig2a.png")
    jsonio.write(out / "fig2a.json", dict(N=a.n, realisations=a.realisations, rows=rows))


if __name__ == "__main__":
    main()

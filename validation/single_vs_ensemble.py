"""The local response is not self-averaging: one packing's point response beside the ensemble.

    python validation/single_vs_ensemble.py --n 2000 --realisations 16 --pressure 1e-3 --out validation/reports/fig2a

Reuses the packings cached by ``fig2a_point_fit.py`` in ``--out`` (jams the missing ones).
Fits the first packing alone and the whole ensemble (clamped disk, the paper's geometry, and
periodic), and writes ``single_vs_ensemble_<boundary>_p<p>.png/pdf`` (δσ_xy maps: one packing,
ensemble average, FE at the ensemble fit) and ``single_vs_ensemble_p<p>.json`` (K, G of both,
residuals). Units: E* <R>, lengths in mean diameters.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from _ensemble import cached_ensemble


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=2000)
    ap.add_argument("--realisations", type=int, default=16)
    ap.add_argument("--pressure", type=float, default=1e-3)
    ap.add_argument("--out", default="validation/out/fig2a")
    a = ap.parse_args()

    import matplotlib

    matplotlib.use("Agg")

    import granresp
    from granresp.plot.figures import save_figure, single_vs_ensemble_figure

    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    p = a.pressure
    pks = cached_ensemble(out, a.n, p, a.realisations)
    res = dict(N=a.n, realisations=a.realisations, pressure=p)
    for b in ("clamped", "periodic"):
        one = granresp.fit_moduli(pks[0], boundary=b, n_bootstrap=0)
        ens = granresp.fit_moduli(pks, boundary=b, n_bootstrap=100)
        save_figure(single_vs_ensemble_figure(one, ens), out / f"single_vs_ensemble_{b}_p{p:.0e}.png")
        res[b] = dict(
            single=dict(K=one.K, G=one.G, residual=one.residual),
            ensemble=dict(
                K=ens.K,
                G=ens.G,
                K_ci=[float(x) for x in ens.K_ci],
                G_ci=[float(x) for x in ens.G_ci],
                residual=ens.residual,
            ),
        )
        print(b, json.dumps(res[b]), flush=True)
    (out / f"single_vs_ensemble_p{p:.0e}.json").write_text(json.dumps(res, indent=1))


if __name__ == "__main__":
    main()

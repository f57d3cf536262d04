"""Can each inflation response be normalised by its own amplitude, as the paper normalises each response?

The paper (Ellenbroek et al. 2006, Fig. 3) normalises the forces of each response "by fitting the
radial stress to the elastic response". The at-scale tier fits one amplitude A to the pooled mean
``<δf_r> = A/r² + C`` of all realisations (:func:`granresp.validate.claims.ring_summary`). This
script fits A to each realisation alone, over ``2 ≤ r ≤ r_max`` (<d>), on the cached N = 1e4
inflation responses of the at-scale tier (``granresp validate --scale --part lengths``), and prints
per pressure the median, range, coefficient of variation and the number of realisations with
``A ≤ 0`` — a response that cannot be normalised by its own amplitude.

Usage::

    python validation/ring_normalisation.py [--cache DIR] [--r-max 0.7 5 10]

``--cache``: the at-scale stage cache (default :func:`granresp.validate.scale.default_cache`);
``--r-max``: upper ends of the fit range (a number ≤ 1 is a fraction of the clamp radius R_c).
Reads the cache only; prints a markdown table (A: the amplitude of ``<δf_r> = A/r² + C``, with δf_r
in the packing's force unit and r in <d>; per unit inflation dR = 1).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from granresp.response.rings import RingStats, fit_amplitude
from granresp.validate.scale import SCALE_MODES, default_cache, is_cached, lengths_scene, plan
from granresp.validate.scale_analysis import lengths_data


def amplitudes(e, r_max) -> np.ndarray:
    """Each realisation's own ``A`` over ``2 ≤ r ≤ r_max`` (<d>)."""
    out = []
    for r in e["rings"]:
        st = RingStats(
            edges=np.asarray(r["edges"]),
            count=np.asarray(r["count"]),
            sum=np.asarray(r["sum"]),
            sumsq=np.asarray(r["sumsq"]),
            delta_z=r["delta_z"],
            realisations=1,
        )
        out.append(fit_amplitude(st, 2.0, r_max)[0])
    return np.array(out)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cache", type=Path, default=None)
    ap.add_argument("--r-max", type=float, nargs="+", default=[0.7, 5.0, 10.0])
    a = ap.parse_args(argv)
    M = SCALE_MODES["scale"]
    cache = a.cache or default_cache()
    runs = cache.parent / "runs"
    print("| p | fit range [<d>] | realisations | median A | min A | max A | std/mean | A ≤ 0 |")
    print("|---|---|---|---|---|---|---|---|")
    for p in M.mid_pressures:
        sc = lengths_scene(
            runs / f"lengths_N{M.n_mid}" / f"p{p:.0e}", cache, M.n_mid, p, M.realisations, M.correlation_bins, True
        )
        P = plan(sc)
        if not is_cached(P):
            print(f"| {p:.0e} | not cached | | | | | | |")
            continue
        e = lengths_data(P, True)
        for rm in a.r_max:
            top = rm * e["clamp_radius"] if rm <= 1 else rm
            A = amplitudes(e, top)
            label = f"2 – {top:.1f}" + (f" ({rm:g} R_c)" if rm <= 1 else "")
            print(
                f"| {p:.0e} | {label} | {len(A)} | {np.median(A):.3g} | {A.min():.3g} | {A.max():.3g} | "
                f"{A.std() / abs(A.mean()):.2f} | {(A <= 0).sum()} |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

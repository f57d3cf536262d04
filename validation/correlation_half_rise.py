"""The half-rise of r⁴C(r) of the dipole responses: a second operational length beside the peak ℓ_c.

For each (N, p) of the at-scale tier's lengths part (``granresp validate --scale --part lengths``)
the bond correlations C(r) of the realisations are pooled (count-weighted per bin,
:func:`granresp.validate.scale_analysis.pooled_profile`), and the half-rise is the radius at which
r⁴C first reaches half its maximum inside the peak's search window (0.35 of the reach:
:data:`granresp.validate.scale_analysis.PEAK_WINDOW`), interpolated linearly in log r. Unlike the
peak it is defined where r⁴C still rises at the window's edge, but it is then a length of the
window as much as of the packing: the ratio to the window is printed beside it.

Usage::

    python validation/correlation_half_rise.py [--cache DIR]

Reads the cache only (default :func:`granresp.validate.scale.default_cache`); prints a markdown
table, lengths in mean diameters <d>.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from granresp.validate.scale import SCALE_MODES, default_cache, is_cached, lengths_scene, plan
from granresp.validate.scale_analysis import DIPOLE_NAMES, lengths_data, pooled_profile


def half_rise(r, y, r_max) -> float:
    """First radius (≤ ``r_max``) at which ``y`` reaches half its maximum over ``r ≤ r_max``; NaN if none."""
    keep = (r <= r_max) & np.isfinite(y) & (y > 0)
    r, y = r[keep], y[keep]
    if len(r) < 2:
        return float("nan")
    half = 0.5 * y.max()
    k = int(np.flatnonzero(y >= half)[0])
    if k == 0:
        return float(r[0])
    t = (half - y[k - 1]) / (y[k] - y[k - 1])
    return float(np.exp(np.log(r[k - 1]) + t * (np.log(r[k]) - np.log(r[k - 1]))))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cache", type=Path, default=None)
    a = ap.parse_args(argv)
    M = SCALE_MODES["scale"]
    cache = a.cache or default_cache()
    runs = cache.parent / "runs"
    print("| N | p | " + " | ".join(f"{nm}: half-rise [<d>] (/ window)" for nm in DIPOLE_NAMES) + " |")
    print("|---|---|" + "---|" * len(DIPOLE_NAMES))
    for n, ps in ((M.n_mid, M.mid_pressures), (M.n_large, M.large_pressures)):
        for p in ps:
            sc = lengths_scene(
                runs / f"lengths_N{n}" / f"p{p:.0e}", cache, n, p, M.realisations, M.correlation_bins, n == M.n_mid
            )
            P = plan(sc)
            if not is_cached(P):
                print(f"| {n} | {p:.0e} | not cached |" + " |" * (len(DIPOLE_NAMES) - 1))
                continue
            e = lengths_data(P, n == M.n_mid)
            cells = []
            for nm in DIPOLE_NAMES:
                r, y = pooled_profile(e["correlation"][nm])
                w = e["peak_window"][nm]
                h = half_rise(r, y, w)
                cells.append(f"{h:.3g} ({h / w:.2f})" if np.isfinite(h) else "—")
            print(f"| {n} | {p:.0e} | " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""Benchmark: coarse-grain an N = 1e4 packing onto a 256 x 256 grid (goal: <= 1 s).

Usage::

    python validation/benchmarks/bench_coarse.py [--n 10000] [--grid 256] [--jam]

By default the packing is random centres at packing fraction 0.88 with the
jam() radii (not force-balanced, which does not matter for timing: the cost
depends only on the numbers of contacts, particles and grid points);
``--jam`` uses ``granresp.jam(n, 1e-2)`` instead (30-60 s to make). The
response is a random stand-in with the attributes coarse_grain reads. Prints
wall time (best of ``--repeat``) and peak traced memory (tracemalloc, numpy
allocations included).
"""

import argparse
import time
import tracemalloc
import types

import numpy as np

import granresp
from granresp.coarse.fields import coarse_grain
from granresp.jamming.protocol import make_radii


def random_packing(n, phi=0.88, seed=0):
    rng = np.random.default_rng(seed)
    radii = make_radii(n, rng=rng)
    L = np.sqrt(np.pi * np.sum(radii**2) / phi)
    return granresp.Packing(positions=rng.uniform(0, L, size=(n, 2)), radii=radii, box=(L, L), law="hertz")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=10000)
    ap.add_argument("--grid", type=int, default=256)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--kernel", default="gaussian")
    ap.add_argument("--jam", action="store_true")
    a = ap.parse_args()
    pk = granresp.jam(a.n, 1e-2) if a.jam else random_packing(a.n)
    c = pk.backbone if len(pk.backbone) else pk.contacts  # random centres: all rattlers
    _ = pk.contacts, pk.rattlers  # contact search is the packing's cost, not coarse-graining's
    rng = np.random.default_rng(1)
    resp = types.SimpleNamespace(
        u=rng.normal(size=(pk.n, 2)), contacts=c, df=rng.normal(size=len(c)), du=rng.normal(size=(len(c), 2))
    )
    print(
        f"N = {pk.n}, contacts = {len(pk.contacts)} (response contacts {len(c)}), grid = {a.grid}^2, "
        f"kernel = {a.kernel}, width = 1 mean diameter, box = {pk.cell[0, 0]:.1f}"
    )
    for label, r in (("static (stress, density)", None), ("static + response", resp)):
        best = np.inf
        for _ in range(a.repeat):
            t = time.perf_counter()
            coarse_grain(pk, r, grid=a.grid, kernel=a.kernel)
            best = min(best, time.perf_counter() - t)
        tracemalloc.start()
        coarse_grain(pk, r, grid=a.grid, kernel=a.kernel)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        print(f"{label:28s} wall {best:6.3f} s   peak traced memory {peak / 2**20:7.1f} MiB")


if __name__ == "__main__":
    main()

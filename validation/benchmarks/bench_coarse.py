"""Benchmark: coarse-grain an N = 16384 packing onto a 256 x 256 grid (goal: <= 0.5 s with a response).

Usage::

    python validation/benchmarks/bench_coarse.py [--n 16384] [--grid 256] [--kernel gaussian]
        [--jam] [--respond] [--engine compiled|numpy|both] [--repeat 3] [--profile]

By default the packing is random centres at packing fraction 0.88 with the
jam() radii (not force-balanced, which does not matter for timing: the cost
depends only on the numbers of contacts, particles and grid points; all its
grains are rattlers, so the response's contacts are all the contacts).
``--jam`` uses ``granresp.jam(n, 1e-2, seed=0)`` instead, cached in
``validation/benchmarks/data/`` (a few minutes to make at N = 16384); its
response lives on the backbone, a subset of the contacts. The response is a
random stand-in with the attributes coarse_grain reads, or with ``--respond``
(jammed packings only) the periodic point response ``granresp.respond(pk,
PointForce(boundary="periodic"))``.

``--engine`` picks the compiled kernels (the default path of
``coarse_grain``), the numpy reference, or both. Prints, per engine, the first
call (numba compiles or loads its cache then), the best of ``--repeat`` wall
(``time.perf_counter``) and CPU (``time.process_time``) times, the peak traced
memory (tracemalloc, numpy allocations included) and the load average
(``os.getloadavg``) before and after: the machine may be shared. ``--profile``
adds, per engine, the functions that take the time in one static + response
call (cProfile, by own time; a compiled kernel is one entry).
"""

import argparse
import cProfile
import io
import os
import pstats
import time
import tracemalloc
import types
from pathlib import Path

import numpy as np

import granresp
from granresp.coarse.fields import _coarse_grain
from granresp.jamming.protocol import make_radii

DATA = Path(__file__).resolve().parent / "data"


def random_packing(n, phi=0.88, seed=0):
    rng = np.random.default_rng(seed)
    radii = make_radii(n, rng=rng)
    L = np.sqrt(np.pi * np.sum(radii**2) / phi)
    return granresp.Packing(positions=rng.uniform(0, L, size=(n, 2)), radii=radii, box=(L, L), law="hertz")


def jammed_packing(n, p=1e-2, seed=0):
    path = DATA / f"bench_coarse_jam_N{n}_p{p:g}_seed{seed}.npz"
    if path.exists():
        return granresp.Packing.load(path)
    t = time.perf_counter()
    pk = granresp.jam(n, p, seed=seed)
    print(f"jammed N = {n} at p = {p:g} in {time.perf_counter() - t:.0f} s; cached in {path}")
    DATA.mkdir(exist_ok=True)
    pk.save(path)
    return pk


def _time(fn, repeat):
    """Best (wall, cpu) of ``repeat`` calls, in seconds."""
    best = (np.inf, np.inf)
    for _ in range(repeat):
        t, c = time.perf_counter(), time.process_time()
        fn()
        best = min(best, (time.perf_counter() - t, time.process_time() - c))
    return best


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=16384)
    ap.add_argument("--grid", type=int, default=256)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--kernel", default="gaussian")
    ap.add_argument("--engine", choices=("compiled", "numpy", "both"), default="both")
    ap.add_argument("--jam", action="store_true")
    ap.add_argument("--respond", action="store_true")
    ap.add_argument("--profile", action="store_true")
    a = ap.parse_args()
    if a.respond and not a.jam:
        ap.error("--respond needs --jam (a response needs a force-balanced packing)")
    pk = jammed_packing(a.n) if a.jam else random_packing(a.n)
    c = pk.backbone if len(pk.backbone) else pk.contacts  # random centres: all rattlers
    _ = pk.contacts, pk.rattlers  # contact search is the packing's cost, not coarse-graining's
    if a.respond:
        t = time.perf_counter()
        resp = granresp.respond(pk, granresp.PointForce(boundary="periodic"))
        print(f"point response in {time.perf_counter() - t:.1f} s")
    else:
        rng = np.random.default_rng(1)
        resp = types.SimpleNamespace(
            u=rng.normal(size=(pk.n, 2)), contacts=c, df=rng.normal(size=len(c)), du=rng.normal(size=(len(c), 2))
        )
    print(
        f"N = {pk.n}, contacts = {len(pk.contacts)} (response contacts {len(resp.contacts)}), grid = {a.grid}^2, "
        f"kernel = {a.kernel}, width = 1 mean diameter, box = {pk.cell[0, 0]:.1f}, repeat = {a.repeat}"
    )
    kw = dict(order=None, cutoff=None, displacement="linear")
    engines = ("numpy", "compiled") if a.engine == "both" else (a.engine,)
    for engine in engines:
        for label, r in (("static (stress, density)", None), ("static + response", resp)):

            def run(r=r, engine=engine):
                return _coarse_grain(pk, r, None, a.grid, None, a.kernel, engine=engine, **kw)

            load0 = os.getloadavg()[0]
            t = time.perf_counter()
            run()
            first = time.perf_counter() - t
            wall, cpu = _time(run, a.repeat)
            tracemalloc.start()
            run()
            peak = tracemalloc.get_traced_memory()[1]
            tracemalloc.stop()
            load1 = os.getloadavg()[0]
            print(
                f"{engine:8s} {label:26s} wall {wall:6.3f} s  cpu {cpu:6.3f} s  first call {first:6.3f} s  "
                f"peak traced memory {peak / 2**20:6.1f} MiB  load average {load0:.2f} -> {load1:.2f}"
            )
        if a.profile:
            prof = cProfile.Profile()
            prof.runcall(run)  # the last run: static + response
            text = io.StringIO()
            pstats.Stats(prof, stream=text).sort_stats("tottime").print_stats(8)
            lines = [line for line in text.getvalue().splitlines() if line.strip()]
            top = next(i for i, line in enumerate(lines) if "ncalls" in line)
            print("\n".join(lines[top:]).replace(str(Path(granresp.__file__).parent.parent) + "/", ""))


if __name__ == "__main__":
    main()

"""Run the at-scale lengths part seed by seed down the pressure ladder, into the tier's cache.

``granresp validate --scale --part lengths`` runs one scene per (N, p), all realisations at once:
at N = 1.6e5 one pressure is hours of CPU, and a sitting that ends mid-ladder leaves packings at
some pressures of many seeds. This runs, for each seed in turn, the tier's own lengths scene
(:func:`granresp.validate.scale.lengths_scene`, one realisation, ``packings.seed`` set) at each
pressure in the order given (highest first), so the lower rung continues the cached one and every finished seed
is a whole realisation of every pressure. The cache keys are the tier's (a packing's key depends on
its seed, not on the scene that made it), so ``granresp validate --scale`` afterwards reads them.

Each (seed, p) appends one JSON line to ``LOG``: CPU seconds per stage kind (``RunResult.cpu``,
exclusive process time), wall seconds, and what was executed — the measured cost beside the
planner's prediction. Several processes may share a cache and a log: give each its own ``--stride``
offset (``--first k --stride 2``).

    NUMBA_NUM_THREADS=1 python validation/scale_chain.py --n 160000 --pressures 1e-2 1e-3 1e-4 \\
        --seeds 20 --first 0 --stride 2 --log chain.jsonl
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict
from dataclasses import replace
from pathlib import Path

from granresp.validate.scale import SCALE_MODES, default_cache, lengths_scene
from granresp.workflow.runner import run_scene


def seed_scene(folder, cache, n, p, seed, bins, with_global):
    """The tier's lengths scene at (n, p), one realisation: seed ``seed``."""
    sc = lengths_scene(folder, cache, n, p, 1, bins, with_global)
    return replace(
        sc, packings={**sc.packings, "seed": int(seed)}, scene={**sc.scene, "name": f"{sc.scene['name']}-s{seed}"}
    )


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, required=True)
    ap.add_argument(
        "--pressures",
        type=float,
        nargs="+",
        required=True,
        help="in this order (a lower rung continues a cached higher one: give the higher first)",
    )
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--stride", type=int, default=1)
    ap.add_argument("--cache", type=Path, default=None, help="default: the tier's (granresp.validate.scale)")
    ap.add_argument("--out", type=Path, default=Path("scale-chain"))
    ap.add_argument("--log", type=Path, required=True)
    a = ap.parse_args(argv)
    M = SCALE_MODES["scale"]
    cache = a.cache or default_cache()
    for seed in range(a.first, a.seeds, a.stride):
        for p in a.pressures:
            sc = seed_scene(a.out / f"N{a.n}-p{p:.0e}-s{seed}", cache, a.n, p, seed, M.correlation_bins, a.n == M.n_mid)
            t = time.time()
            R = run_scene(sc, workers=1, quiet=True)
            by = defaultdict(float)
            for name, cpu in R.cpu.items():
                by[name.split("/")[-1].split(":")[0]] += cpu
            rec = dict(
                n=a.n, p=p, seed=seed, wall=round(time.time() - t, 1), cpu={k: round(v, 1) for k, v in by.items()}
            )
            rec["executed"] = sorted({name.split("/")[-1] for name, _ in R.executed})
            with open(a.log, "a") as f:
                f.write(json.dumps(rec) + "\n")
            print(json.dumps(rec), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

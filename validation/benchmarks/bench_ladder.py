"""What sharing the jam ladder's rungs saves for an ensemble over pressures.

An ensemble at pressures 1e-3 ... 1e-6 jammed independently (``jam(n, p, seed)`` at
each p: every packing walks its whole ladder from 1e-3) against the same packings
made once per seed (``jam`` at 1e-3, then ``decompress`` rung by rung — what a scene's
packing stage does with a shared cache). Checks the two give bit-identical packings.

Run by hand (not a test)::

    python validation/benchmarks/bench_ladder.py --n 1000 --seeds 0 1 2 3

CPU seconds (process time) are reported beside wall time: the machine is shared.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=1000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3])
    ap.add_argument("--p", type=float, nargs="+", default=[1e-3, 1e-4, 1e-5, 1e-6])
    a = ap.parse_args(argv)
    import granresp
    from granresp.jamming.protocol import decompress

    ps = sorted(a.p, reverse=True)
    indep = {"seconds": 0.0, "cpu_seconds": 0.0}
    shared = {"seconds": 0.0, "cpu_seconds": 0.0}
    identical = True
    for s in a.seeds:
        t, c = time.perf_counter(), time.process_time()
        ref = [granresp.jam(a.n, p, seed=s) for p in ps]
        indep["seconds"] += time.perf_counter() - t
        indep["cpu_seconds"] += time.process_time() - c
        t, c = time.perf_counter(), time.process_time()
        top = granresp.jam(a.n, ps[0], seed=s)
        got = [top] + decompress(top, ps[1:])
        shared["seconds"] += time.perf_counter() - t
        shared["cpu_seconds"] += time.process_time() - c
        identical &= all(
            np.array_equal(x.positions, y.positions) and np.array_equal(x.box, y.box) for x, y in zip(ref, got)
        )
    print(
        json.dumps(
            {
                "N": a.n,
                "pressures": ps,
                "seeds": a.seeds,
                "independent": indep,
                "shared": shared,
                "cpu_speedup": indep["cpu_seconds"] / shared["cpu_seconds"],
                "bit_identical": identical,
            }
        )
    )


if __name__ == "__main__":
    main()

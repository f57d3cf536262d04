"""Levers on the number of first-order evaluations near jamming: the rungs of the path to the target.

Run by hand (not a test; a quiet machine)::

    python validation/benchmarks/bench_levers.py --n 3000 --p 1e-6 --seeds 0 1 2 3 4
    python validation/benchmarks/bench_levers.py --n 10000 --p 1e-6 --seeds 0 1 2 3 4 --paths decades half

Each path is a list of rungs from ``start`` (1e-2, the protocol's) down to the target ``p``, jammed by
``granresp.jam_series`` (each rung decompresses the last; only the wall time of the whole path counts):

* ``decades``: the protocol's (:func:`granresp.jamming.protocol.ladder`), ``1e-3, 1e-4, ..., p``;
* ``half``: half-decade rungs, ``10^-2.5, 10^-3, ..., p``;
* ``direct``: the target alone, from the random start (``[p]``).

Per (path, seed) it records the first-order evaluations of every rung (the L-BFGS kernel's count), the
time in the first-order stage (a path that fails with a ``JammingError`` is recorded with the error;
the medians are over the jams that succeeded), the rest (Newton's sparse factorisations, rattlers, saddle checks) and
the wall and CPU time, one JSON line each to ``data/bench_levers.jsonl``; then prints the medians per
path as a markdown table. A path is adopted only if it wins on every seed set measured (RESULTS.md).
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_jam import count_first_order  # noqa: E402 - a sibling script


def path_rungs(name: str, p: float, start: float = 1e-2) -> list[float]:
    """The rungs of path ``name`` to ``p`` (12 significant digits, as the protocol's ladder)."""
    from granresp.jamming.protocol import ladder

    if name == "decades":
        return ladder(p, start)
    if name == "direct":
        return [p]
    if name == "half":
        k = int(round(2 * np.log10(start / p)))
        return [float(f"{start * 10.0 ** (-m / 2):.12g}") for m in range(1, k)] + [p]
    raise ValueError(f"unknown path {name!r}")


def run_one(n, p, seed, path, law):
    import granresp
    from granresp.jamming import protocol

    counts = count_first_order(protocol)
    try:
        rungs = path_rungs(path, p)
        t, c = time.perf_counter(), time.process_time()
        try:
            pk, error = granresp.jam_series(n, rungs, law=law, seed=seed)[-1], None
        except granresp.JammingError as exc:  # a failure of the path: counted, not hidden
            pk, error = None, str(exc)
        wall, cpu = time.perf_counter() - t, time.process_time() - c
    finally:
        counts.pop("restore")()
    return {
        "error": error,
        "N": n,
        "p": p,
        "seed": seed,
        "path": path,
        "rungs": len(rungs),
        "law": law,
        "wall_seconds": wall,
        "cpu_seconds": cpu,
        **counts,
        "other_seconds": wall - counts["first_order_seconds"],
        "z": pk.z if pk else None,
        "relative_residual": pk.relative_residual if pk else None,
    }


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, default=3000)
    ap.add_argument("--p", type=float, default=1e-6)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--paths", nargs="+", default=["decades", "half", "direct"])
    ap.add_argument("--law", default="hertz")
    a = ap.parse_args()
    import granresp

    granresp.jam(64, 1e-3, law=a.law, seed=99)  # numba's cache loaded before any clock starts
    rev = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=HERE)
    rows = []
    for seed in a.seeds:
        for path in a.paths:
            rec = run_one(a.n, a.p, seed, path, a.law)
            rec["commit"] = rev.stdout.strip()
            print(json.dumps(rec), flush=True)
            rows.append(rec)
            with open(HERE / "data" / "bench_levers.jsonl", "a") as fh:
                fh.write(json.dumps(rec) + "\n")
    print(f"\nN = {a.n}, p = {a.p:g}, {a.law}, seeds {a.seeds}: medians (min-max)\n")
    print("| path | rungs | jams (failed) | evaluations | first-order [s] | rest [s] | wall [s] |")
    print("|---|---|---|---|---|---|---|")
    for path in a.paths:
        every = [r for r in rows if r["path"] == path]
        rs = [r for r in every if r["error"] is None] or every

        def cell(key, fmt, rs=rs):
            v = [r[key] for r in rs]
            return f"{fmt.format(statistics.median(v))} ({fmt.format(min(v))}-{fmt.format(max(v))})"

        print(
            f"| {path} | {rs[0]['rungs']} | {len(every)} ({len(every) - len(rs) if rs is not every else len(every)})"
            f" | {cell('evaluations', '{:.0f}')} | {cell('first_order_seconds', '{:.1f}')}"
            f" | {cell('other_seconds', '{:.1f}')} | {cell('wall_seconds', '{:.1f}')} |"
        )


if __name__ == "__main__":
    main()

"""Wall time and peak memory of ``granresp.jam`` and of contact detection.

Run by hand (not a test)::

    python validation/benchmarks/bench_jam.py --n 1000 10000 --p 1e-2 1e-4 1e-6
    python validation/benchmarks/bench_jam.py --n 1000 --p 1e-4 --box shear --law overlap
    python validation/benchmarks/bench_jam.py --contacts 100000

``seconds`` is wall time (numba's cache loaded before, by a small jam),
``cpu_seconds`` the process CPU time (less sensitive to other load on a shared
machine; above it with numba's threads); ``evaluations`` the first-order
enthalpy evaluations of all rungs and ``first_order_seconds`` their time;
``--threads K`` runs the case with ``NUMBA_NUM_THREADS=K``; ``load_during`` the 1-minute load average
sampled every 5 s while the case ran (mean and max), ``load_before`` at its start.

Each case runs in a fresh subprocess so that peak RSS is its own. One JSON
line per case is printed and appended to ``bench_jam.jsonl`` beside this file.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import threading
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


class _LoadSampler:
    """The 1-minute load average every ``every`` seconds, in a daemon thread."""

    def __init__(self, every=5.0):
        self.samples, self._stop = [], threading.Event()
        self.before = os.getloadavg()[0]
        self._t = threading.Thread(target=self._run, args=(every,), daemon=True)
        self._t.start()

    def _run(self, every):
        while not self._stop.wait(every):
            self.samples.append(os.getloadavg()[0])

    def stop(self):
        self._stop.set()
        s = self.samples or [os.getloadavg()[0]]
        return {"load_before": self.before, "load_during_mean": sum(s) / len(s), "load_during_max": max(s)}


def count_first_order(protocol) -> dict:
    """Wrap ``protocol``'s L-BFGS stage to count its evaluations and time (the returned dict, updated)."""
    counts = {"evaluations": 0, "first_order_seconds": 0.0}
    minimiser = protocol.MINIMIZERS["lbfgs"]

    def counted(state, law_, **kw):
        t0 = time.perf_counter()
        r = minimiser(state, law_, **kw)
        counts["evaluations"] += r.steps
        counts["first_order_seconds"] += time.perf_counter() - t0
        return r

    protocol.MINIMIZERS["lbfgs"] = counted
    counts["restore"] = lambda: protocol.MINIMIZERS.__setitem__("lbfgs", minimiser)
    return counts


def _case_jam(n, p, seed, law="hertz", box="isotropic", polydispersity="uniform"):
    import numba

    import granresp
    from granresp.jamming import protocol

    granresp.jam(32, 1e-2, law=law, seed=seed + 1, box=box)  # numba's cache loaded before the clock starts
    counts = count_first_order(protocol)
    t, c0 = time.perf_counter(), time.process_time()
    pk = granresp.jam(n, p, law=law, seed=seed, box=box, polydispersity=polydispersity)
    dt, cpu = time.perf_counter() - t, time.process_time() - c0
    s = pk.stress / pk.pressure
    return {
        "case": "jam",
        "N": n,
        "p": p,
        "law": law,
        "box": box,
        "polydispersity": polydispersity,
        "seconds": dt,
        "cpu_seconds": cpu,
        "z": pk.z,
        "n_rattlers": pk.n_rattlers,
        "relative_residual": pk.relative_residual,
        "balance_floor": pk.balance_floor,
        "pressure_error": abs(pk.reduced_pressure / p - 1),
        "shear_stress": abs(s[0, 1]),
        "normal_difference": abs(s[0, 0] - s[1, 1]),
        "relax_steps_last_rung": pk.metadata["relax_steps"],
        "evaluations": counts["evaluations"],  # (counts["restore"] is not needed: one case a process)
        "first_order_seconds": counts["first_order_seconds"],
        "numba_threads": numba.get_num_threads(),
        "newton_iterations_last_rung": pk.metadata["newton_iterations"],
    }


def _case_contacts(n, seed):
    import numpy as np

    from granresp.core.contacts import find_contacts
    from granresp.jamming.protocol import make_radii
    from granresp.laws import make_law

    rng = np.random.default_rng(seed)
    r = make_radii(n, rng=rng)
    L = np.sqrt(np.pi * np.sum(r**2) / 0.86)
    x = rng.uniform(0, L, (n, 2))
    cell = np.diag([L, L])
    t = time.perf_counter()
    c = find_contacts(x, r, cell, make_law("hertz"))
    dt = time.perf_counter() - t
    return {"case": "contacts", "N": n, "seconds": dt, "n_contacts": len(c)}


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, nargs="*", default=[])
    ap.add_argument("--p", type=float, nargs="*", default=[1e-2, 1e-4, 1e-6])
    ap.add_argument("--contacts", type=int, nargs="*", default=[])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--law", default="hertz")
    ap.add_argument("--box", default="isotropic", choices=["isotropic", "shear"])
    ap.add_argument("--polydispersity", default="uniform")
    ap.add_argument("--threads", type=int, default=None, help="NUMBA_NUM_THREADS of the case (default: numba's)")
    ap.add_argument("--one", nargs="+", help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.one:
        kind = a.one[0]
        sampler = _LoadSampler()
        out = (
            _case_jam(int(a.one[1]), float(a.one[2]), a.seed, a.law, a.box, a.polydispersity)
            if kind == "jam"
            else _case_contacts(int(a.one[1]), a.seed)
        )
        out.update(sampler.stop())
        out["peak_rss_MB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
        print(json.dumps(out))
        return
    cases = [("jam", n, p) for n in a.n for p in a.p] + [("contacts", n, 0) for n in a.contacts]
    machine = f"{platform.machine()} {platform.processor() or ''} python {platform.python_version()}"
    rev = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, cwd=HERE
    ).stdout.strip()
    for kind, n, p in cases:
        r = subprocess.run(
            [
                sys.executable,
                __file__,
                "--seed",
                str(a.seed),
                "--law",
                a.law,
                "--box",
                a.box,
                "--polydispersity",
                a.polydispersity,
                "--one",
                kind,
                str(n),
                str(p),
            ],
            capture_output=True,
            text=True,
            env=dict(os.environ, **({"NUMBA_NUM_THREADS": str(a.threads)} if a.threads else {})),
        )
        line = (
            r.stdout.strip().splitlines()[-1]
            if r.returncode == 0
            else json.dumps(
                {
                    "case": kind,
                    "N": n,
                    "p": p,
                    # a case ended by a signal may leave no stderr
                    "error": (r.stderr.strip().splitlines() or [f"exit status {r.returncode}"])[-1],
                }
            )
        )
        rec = json.loads(line)
        rec["machine"] = machine
        rec["commit"] = rev
        print(json.dumps(rec), flush=True)
        with open(HERE / "bench_jam.jsonl", "a") as fh:
            fh.write(json.dumps(rec) + "\n")


if __name__ == "__main__":
    main()

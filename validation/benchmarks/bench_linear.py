"""Accuracy vs cost of the linear solvers (issue 3): direct vs AMG over N, p and tolerance.

Run by hand (not a test), e.g.::

    python validation/benchmarks/bench_linear.py --n 1000 10000 --p 1e-2 1e-4 1e-6
    python validation/benchmarks/bench_linear.py --n 10000 --p 1e-4 --tile 3        # N = 9e4, tiled
    python validation/benchmarks/bench_linear.py --n 10000 --p 1e-4 --methods direct amg amg:deflate=16

Packings are read from ``--packings`` (default ``/work/scratch/packings``) as
``*_N{N}_p{p:.0e}_s{seed}.npz``; with ``--jam`` a missing one is made with
``granresp.jam(N, p, law="hertz", seed=seed)`` and saved there (never commit
packings). ``--tile k`` replicates the packing k x k periodically (positions
+ lattice offsets, cell x k): the tiled packing is still force-balanced and
at the same pressure, but it is not an independent packing of k^2 N disks
(its modes are those of the small cell folded k^2 times plus new long waves).

Every case (one packing, one method) runs in a fresh subprocess so that its
peak RSS is its own. In it:

1. the packing is loaded and ``elastic_moduli(packing, solver=method,
   tol=1e-8, raise_on_fail=False)`` is timed from scratch (contacts,
   rattlers, checks, assembly, factorisation / hierarchy, 3 solves):
   ``moduli_s`` — the issue's "moduli from a loaded Packing";
2. the same cached system then solves again at every tolerance of
   ``--tol`` (``solve_s``, iterations, residual, K, G).

The error in K and G is taken against the direct solve at the tightest
tolerance (the reference, run first for each packing). A method may carry
solver options after a colon (``amg:deflate=16,precond=unstressed``); they
are passed to :func:`granresp.linalg.system.linear_system` (``rotations=1``: the
local rotation field of the particles is added to the AMG near-nullspace,
which needs positions, so that solver is built here) and the resulting system
is put in the packing's cache under the plain ``"amg"`` key so that the
public ``elastic_moduli`` path uses it (its time is added to ``setup_s`` and
``moduli_s``).

One JSON line per (case, tolerance) is printed and appended to
``bench_linear.jsonl`` beside this file; a table is printed at the end.
"""

from __future__ import annotations

import argparse
import glob
import json
import os
import platform
import resource
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
DEFAULT_PACKINGS = "/work/scratch/packings"


def _rss_mb(field="VmRSS"):
    try:
        with open("/proc/self/status") as fh:
            for line in fh:
                if line.startswith(field + ":"):
                    return int(line.split()[1]) / 1024.0
    except OSError:
        pass
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def tile(packing, k):
    """Periodic k x k replica of ``packing`` (cell x k): force-balanced, same pressure."""
    import numpy as np

    import granresp

    cell = np.asarray(packing.cell)
    x = np.asarray(packing.positions)
    shifts = [a * cell[:, 0] + b * cell[:, 1] for a in range(k) for b in range(k)]
    pos = np.concatenate([x + s[None] for s in shifts])
    md = dict(packing.metadata)
    md["tiled"] = f"{k}x{k} periodic replica of an N={packing.n} packing"
    return granresp.Packing(
        positions=pos,
        radii=np.tile(packing.radii, k * k),
        box=k * cell,
        law=packing.law,
        alpha=packing.alpha,
        epsilon=packing.epsilon,
        metadata=md,
    )


def packing_path(directory, n, p, seed):
    hits = sorted(glob.glob(os.path.join(directory, f"*_N{n}_p{p:.0e}_s{seed}.npz")))
    return hits[0] if hits else None


def get_packing(directory, n, p, seed, tile_k=1, make=False):
    import granresp

    path = packing_path(directory, n, p, seed)
    if path is None:
        if not make:
            raise FileNotFoundError(f"no packing *_N{n}_p{p:.0e}_s{seed}.npz in {directory} (use --jam)")
        pk = granresp.jam(n, p, law="hertz", seed=seed)
        os.makedirs(directory, exist_ok=True)
        path = os.path.join(directory, f"hertz_N{n}_p{p:.0e}_s{seed}.npz")
        pk.save(path)
    pk = granresp.Packing.load(path)
    if tile_k > 1:
        pk = tile(pk, tile_k)
    return pk, path


def parse_method(spec):
    """``"amg:deflate=16,smooth=jacobi"`` -> ("amg", {"deflate": 16, "smooth": "jacobi"})."""
    name, _, rest = spec.partition(":")
    opts = {}
    for item in filter(None, rest.split(",")):
        k, _, v = item.partition("=")
        try:
            v = json.loads(v)
        except json.JSONDecodeError:
            pass
        opts[k] = v
    return name, opts


def run_case(case):
    """Runs in the subprocess: one packing, one method, all tolerances."""
    import numpy as np  # noqa: F401

    import granresp
    from granresp.linalg.system import linear_system

    rss0 = _rss_mb()
    t = time.perf_counter()
    pk, path = get_packing(case["packings"], case["n"], case["p"], case["seed"], case["tile"], make=False)
    load_s = time.perf_counter() - t
    rss_loaded = _rss_mb()
    method, opts = parse_method(case["method"])
    out = []
    t = time.perf_counter()
    if opts.pop("rotations", False):  # local rotations as extra AMG candidates (needs positions)
        import numpy as np

        from granresp.linalg.hessian import dof_index, dynamical_matrix
        from granresp.linalg.solvers import AMGSolver
        from granresp.linalg.system import LinearSystem, check_packing

        t = time.perf_counter()
        check_packing(pk)
        free = ~np.asarray(pk.rattlers)  # as linear_system does for a periodic packing: pin block 0
        dof = dof_index(free)
        H = dynamical_matrix(pk.backbone, dof, prestress=True)
        keep = np.ones(H.shape[0], bool)
        keep[:2] = False
        x = np.asarray(pk.positions)[free]
        x = (np.linalg.solve(pk.cell, x.T).T % 1.0) @ np.asarray(pk.cell).T
        x = x - x.mean(axis=0)
        rot = np.zeros(2 * len(x))
        rot[0::2], rot[1::2] = -x[:, 1], x[:, 0]
        B = np.zeros((2 * len(x), 2))
        B[0::2, 0] = B[1::2, 1] = 1.0
        solver = AMGSolver(H[keep][:, keep], B[keep], extra_candidates=(rot / np.abs(rot).max())[keep], **opts)
        pk.__dict__.setdefault("_linear_systems", {})[(True, None, method, ())] = LinearSystem(
            free=free, dof=dof, H=H, pinned=0, keep=keep, solver=solver, prestress=True
        )
    elif opts:
        sysobj = linear_system(pk, prestress=True, solver=method, **opts)
        pk.__dict__["_linear_systems"][(True, None, method, ())] = sysobj
    m = granresp.elastic_moduli(pk, solver=method, tol=1e-8, raise_on_fail=False)
    moduli_s = time.perf_counter() - t
    info0 = m.solver_info
    ordering = getattr(pk.__dict__["_linear_systems"][(True, None, method, ())].solver, "ordering", None)
    setup_s = info0.setup_seconds  # the solver's own (factorisation / hierarchy / deflation)
    base = dict(
        N=pk.n,
        N_base=case["n"],
        tile=case["tile"],
        p=case["p"],
        p_actual=pk.reduced_pressure,
        z=pk.z,
        n_rattlers=pk.n_rattlers,
        seed=case["seed"],
        method=case["method"],
        method_used=info0.method,
        ordering=ordering,
        load_s=load_s,
        moduli_s=moduli_s,
        moduli_tol=1e-8,
        moduli_iterations=info0.iterations,
        moduli_converged=info0.converged,
        setup_s=setup_s,
        packing=os.path.basename(path),
    )
    for tol in case["tols"]:
        m = granresp.elastic_moduli(pk, solver=method, tol=tol, raise_on_fail=False)
        i = m.solver_info
        out.append(
            dict(
                base,
                tol=tol,
                solve_s=i.seconds,
                iterations=i.iterations,
                residual=i.residual,
                converged=i.converged,
                K=m.K,
                G=m.G,
            )
        )
    peak = _rss_mb("VmHWM")
    for o in out:
        o.update(
            peak_rss_MB=peak,
            rss_import_MB=rss0,
            rss_loaded_MB=rss_loaded,
            kB_per_particle=1024.0 * (peak - rss0) / pk.n,
        )
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--n", type=int, nargs="+", default=[1000, 10000])
    ap.add_argument("--p", type=float, nargs="+", default=[1e-2, 1e-4, 1e-6])
    ap.add_argument("--tol", type=float, nargs="+", default=[1e-4, 1e-6, 1e-8, 1e-10, 1e-12])
    ap.add_argument(
        "--methods",
        nargs="+",
        default=["direct", "amg"],
        help="direct, amg, auto, or NAME:opt=value,... (solver options)",
    )
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--tile", type=int, default=1, help="replicate each packing k x k")
    ap.add_argument("--packings", default=DEFAULT_PACKINGS)
    ap.add_argument("--jam", action="store_true", help="make (and cache) missing packings")
    ap.add_argument("--timeout", type=float, default=1800.0, help="seconds per case")
    ap.add_argument("--jsonl", default=str(HERE / "bench_linear.jsonl"))
    ap.add_argument(
        "--blas-threads",
        default="1",
        help="OPENBLAS/OMP/MKL_NUM_THREADS of the cases (default 1: on a loaded 2-core machine "
        "threaded BLAS turns AMG's tiny dots and coarse solves into 10-20 ms waits)",
    )
    ap.add_argument("--one", help=argparse.SUPPRESS)
    args = ap.parse_args()

    if args.one:
        print(json.dumps(run_case(json.loads(args.one))))
        return

    try:
        import pymetis  # noqa: F401

        metis = "pymetis"
    except ImportError:
        metis = "no pymetis"
    machine = f"{platform.machine()} {os.cpu_count()} cpus python {platform.python_version()} {metis}"
    try:
        load = os.getloadavg()[0]
    except OSError:
        load = float("nan")
    rows = []
    for n in args.n:
        for p in args.p:
            if args.jam:
                get_packing(args.packings, n, p, args.seed, 1, make=True)
            elif packing_path(args.packings, n, p, args.seed) is None:
                print(f"# skip N={n} p={p:.0e}: no packing in {args.packings}", file=sys.stderr)
                continue
            ref = None
            methods = sorted(args.methods, key=lambda s: s != "direct")  # reference first
            for spec in methods:
                try:
                    load = os.getloadavg()[0]
                except OSError:
                    pass
                case = dict(
                    n=n,
                    p=p,
                    seed=args.seed,
                    tile=args.tile,
                    packings=args.packings,
                    method=spec,
                    tols=sorted(args.tol, reverse=True),
                )
                t = time.perf_counter()
                try:
                    env = dict(os.environ)
                    if args.blas_threads:
                        for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
                            env[var] = str(args.blas_threads)
                    r = subprocess.run(
                        [sys.executable, __file__, "--one", json.dumps(case)],
                        capture_output=True,
                        text=True,
                        timeout=args.timeout,
                        env=env,
                    )
                    if r.returncode != 0:
                        raise RuntimeError(
                            r.stderr.strip().splitlines()[-1] if r.stderr.strip() else f"rc {r.returncode}"
                        )
                    res = json.loads(r.stdout.strip().splitlines()[-1])
                except Exception as exc:  # noqa: BLE001 (recorded, the sweep goes on)
                    res = [
                        dict(
                            N=n * args.tile**2,
                            N_base=n,
                            tile=args.tile,
                            p=p,
                            method=spec,
                            error=f"{type(exc).__name__}: {exc}",
                            wall_s=time.perf_counter() - t,
                        )
                    ]
                if spec == "direct" and "K" in res[-1]:
                    ref = (res[-1]["K"], res[-1]["G"], res[-1]["tol"])
                for o in res:
                    if ref and "K" in o:
                        o.update(
                            K_ref=ref[0],
                            G_ref=ref[1],
                            ref=f"direct tol {ref[2]:.0e}",
                            err_K=abs(o["K"] / ref[0] - 1),
                            err_G=abs(o["G"] / ref[1] - 1),
                        )
                    o.update(
                        machine=machine,
                        loadavg_1min=load,
                        blas_threads=args.blas_threads,
                        date=time.strftime("%Y-%m-%d %H:%M"),
                    )
                    print(json.dumps(o), flush=True)
                    with open(args.jsonl, "a") as fh:
                        fh.write(json.dumps(o) + "\n")
                rows.extend(res)

    print()
    hdr = (
        "| N | p | z | method | tol | setup [s] | solve 3 rhs [s] | its | residual | err K | err G "
        "| moduli fresh [s] (its @1e-8) | peak RSS [MB] | kB/particle |"
    )
    print(hdr)
    print("|" + "---|" * hdr.count("|")[:-1] if False else "|" + "---|" * (hdr.count("|") - 1))
    for o in rows:
        if "error" in o:
            print(f"| {o['N']} | {o['p']:.0e} | | {o['method']} | | | | | | | | {o['error'][:80]} | | |")
            continue
        ek = f"{o['err_K']:.1e}" if "err_K" in o else ""
        eg = f"{o['err_G']:.1e}" if "err_G" in o else ""
        print(
            f"| {o['N']}{' (tiled)' if o['tile'] > 1 else ''} | {o['p']:.0e} | {o['z']:.3f} | {o['method']} "
            f"| {o['tol']:.0e} | {o['setup_s']:.3f} | {o['solve_s']:.3f} | {o['iterations']} | {o['residual']:.1e} "
            f"| {ek} | {eg} | {o['moduli_s']:.2f} ({o['moduli_iterations']}) | {o['peak_rss_MB']:.0f} "
            f"| {o['kB_per_particle']:.2f} |"
        )


if __name__ == "__main__":
    main()

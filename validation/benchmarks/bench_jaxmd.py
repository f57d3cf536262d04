"""granresp's jamming against jax-md's CPU FIRE, side by side in one run, at p ~ 1e-2 (bidisperse O'Hern disks).

How to run: the jax-md side lives in its own venv, ``validation/benchmarks/.venv-jaxmd`` (git-ignored; jax-md
is never a dependency of granresp), made and filled from ``jaxmd-requirements.txt`` by ``--setup`` on first
use; this script runs in the project's python and calls ``.venv-jaxmd/bin/python jaxmd_fire.py`` by
subprocess::

    python validation/benchmarks/bench_jaxmd.py --setup --quick   # make the venv, then N = 256 only (~1 min)
    python validation/benchmarks/bench_jaxmd.py                   # N = 1024, 4096, 16384 (tens of minutes)
    python validation/benchmarks/bench_jaxmd.py --sizes 1024 --phi 0.93   # reuse a calibrated phi

It prints a markdown table and writes everything to ``data/bench_jaxmd.json`` (``--quick``:
``data/bench_jaxmd_quick.json``). Run it on a quiet machine: the load average before and after every
timing is recorded, and CPU times are given beside wall times.

What is compared. The issue's goal: granresp >= 5x faster than jax-md's CPU FIRE at p ~ 1e-2 for
N = 1024, 4096, 16384, jax-md timed warm (compilation excluded).

* jax-md (``jaxmd_fire.py``): N disks, 50:50 radii 1 : 1.4 scaled to mean diameter 1, ``V = eps/alpha
  (1 - r/sigma_ij)^alpha`` with ``alpha = 2.5``, ``sigma_ij = R_i + R_j``, periodic square box at a fixed
  packing fraction ``phi``, OrderedSparse neighbour list with a skin of 0.4 <d> (Dense is ~3x slower per
  step on the CPU, jax-md's default skin 0.2 ~15% slower), ``minimize.fire_descent`` with ``dt_max = 0.8``
  (``--dt-max``; jax-md's default 0.4 takes ~2.3x more steps, 1.2 blows up at N = 16384; see
  ``jaxmd_fire.py``) from uniform random positions, in a jitted ``lax.while_loop`` (the neighbour list
  updated every step), until ``max_i |F_i| <= 1e-12 eps/<d>``: at p ~ 1e-2 the mean contact force is
  ~0.009, so this is ~1e-10 x the mean contact force, granresp's own acceptance (``protocol.BALANCE_TOL``).
  The first seed compiles (timed as "first"); the second starts from other random positions with the same
  shapes (timed as "warm").
* phi: calibrated once at N = 1024 (``--quick``: 256) so that jax-md's quench ends at p ~ 1e-2 (a secant
  on ``p^(1/(alpha-1))``, a few quenches), then reused for every N; ``--phi`` skips the calibration.
* granresp: ``granresp.jam(N, p_jaxmd, law="ohern", alpha=2.5, polydispersity="bidisperse", seed=s)`` for
  seeds 0 (first: loads numba's cache) and 1 (warm), at the pressure ``p_jaxmd`` that jax-md's warm run
  reached, so both make packings of one pressure; it balances forces to round-off (Newton) and the pressure
  to 1e-6. ``--warm-runs K`` times K warm runs on each side (seeds 1 .. K; the table shows medians, and
  ``p_jaxmd`` is the median warm pressure): one warm run is noisy, FIRE's step count varies by ~30% from
  seed to seed.
* The pressure is the virial ``(1/2A) sum f_c r_c`` on both sides; jax-md's final configuration is also
  read into a ``granresp.Packing`` (``jaxmd_check`` in the JSON) to show that the two agree.
* Each side runs in its own subprocess, whose peak RSS it reports (``resource.getrusage`` of the child);
  the driver also records ``RUSAGE_CHILDREN``'s running maximum. Neither side's threads are restricted.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
VENV = HERE / ".venv-jaxmd"
VPY = VENV / "bin" / "python"
REQUIREMENTS = HERE / "jaxmd-requirements.txt"
JAXMD = HERE / "jaxmd_fire.py"
TARGET = 1e-2
PHI_GUESS = 0.93  # p = 0.0094 .. 0.0099 at N = 256 .. 16384 in the runs made while writing this
JAXMD_OPTS = [
    "--ftol",
    "1e-12",
    "--format",
    "OrderedSparse",
    "--dt-start",
    "0.1",
    "--skin",
    "0.4",
    "--max-steps",
    "200000",
]


def setup():
    """Create the venv (if missing) and install the pinned jax-md side into it."""
    if not VPY.exists():
        print(f"creating {VENV}", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
    subprocess.run([str(VPY), "-m", "pip", "install", "-q", "-r", str(REQUIREMENTS)], check=True)


def _child(cmd):
    """Run ``cmd``; its last stdout line as JSON, with the driver's view of load and children's memory."""
    load0, t0 = os.getloadavg(), time.perf_counter()
    r = subprocess.run(cmd, stdout=subprocess.PIPE, text=True)  # the child's stderr (progress) shows as it runs
    wall, load1 = time.perf_counter() - t0, os.getloadavg()
    if r.returncode != 0 or not r.stdout.strip():
        raise RuntimeError(f"{' '.join(map(str, cmd))} failed (exit {r.returncode})")
    out = json.loads(r.stdout.strip().splitlines()[-1])
    out["driver"] = {
        "process_seconds": wall,
        "loadavg_before": load0,
        "loadavg_after": load1,
        "children_max_rss_MB": resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024,
    }
    return out


def calibrate(n, dt_max):
    """phi at which jax-md's quench of ``n`` disks ends at p ~ TARGET (within a factor 1.15, or the best probe)."""
    print(f"calibrating phi at N = {n} for p ~ {TARGET:g} ...", file=sys.stderr, flush=True)
    cmd = [str(VPY), str(JAXMD), "calibrate", "--n", str(n), "--phi", str(PHI_GUESS), "--target", str(TARGET)]
    return _child(cmd + JAXMD_OPTS + ["--dt-max", repr(dt_max)])


def run_jaxmd(n, phi, save, warm_runs, dt_max):
    print(f"jax-md N = {n}, phi = {phi:.4f} ...", file=sys.stderr, flush=True)
    seeds = [str(s) for s in range(warm_runs + 1)]
    cmd = [str(VPY), str(JAXMD), "run", "--n", str(n), "--phi", repr(phi), "--seeds", *seeds, "--save", save]
    return _child(cmd + JAXMD_OPTS + ["--dt-max", repr(dt_max)])


def check_packing(path, alpha=2.5):
    """A peer's final configuration (``positions``, ``radii``, ``box`` in an .npz) read as a granresp Packing:
    the pressure granresp measures in it, and its force balance under the exact law."""
    import numpy as np

    import granresp

    d = np.load(path)
    pk = granresp.Packing(positions=d["positions"], radii=d["radii"], box=d["box"], law="ohern", alpha=alpha)
    return {
        "reduced_pressure": pk.reduced_pressure,
        "relative_residual": pk.relative_residual,
        "max_residual_force": pk.max_residual_force,
        "packing_fraction": pk.packing_fraction,
        "z": pk.z,
        "n_rattlers": int(pk.n_rattlers),
    }


def run_granresp(n, p, warm_runs):
    print(f"granresp N = {n}, p = {p:.4g} ...", file=sys.stderr, flush=True)
    me = str(Path(__file__).resolve())
    return _child([sys.executable, me, "--granresp-one", str(n), repr(p), "--warm-runs", str(warm_runs)])


def _granresp_one(n, p, warm_runs):
    """Child process: ``granresp.jam`` at seed 0 (first), then seeds 1 .. warm_runs (warm); one JSON line."""
    import granresp

    runs = []
    for seed in range(warm_runs + 1):
        load0 = os.getloadavg()
        t, c0 = time.perf_counter(), time.process_time()
        pk = granresp.jam(n, p, law="ohern", alpha=2.5, polydispersity="bidisperse", seed=seed)
        dt, cpu = time.perf_counter() - t, time.process_time() - c0
        runs.append(
            {
                "seed": seed,
                "seconds": dt,
                "cpu_seconds": cpu,
                "pressure": pk.reduced_pressure,
                "packing_fraction": pk.packing_fraction,
                "relative_residual": pk.relative_residual,
                "z": pk.z,
                "n_rattlers": int(pk.n_rattlers),
                "relax_steps_last_rung": pk.metadata.get("relax_steps"),
                "newton_iterations_last_rung": pk.metadata.get("newton_iterations"),
                "loadavg_before": load0,
                "loadavg_after": os.getloadavg(),
            }
        )
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps({"N": n, "target_pressure": p, "runs": runs, "peak_rss_MB": peak}))


def _git(*args):
    r = subprocess.run(["git", "-C", str(ROOT), *args], capture_output=True, text=True)
    return r.stdout.strip() if r.returncode == 0 else None


def project_versions():
    """granresp's git revision (and whether its sources differ from it) and the libraries that time it."""
    from importlib.metadata import version

    dirty = _git("status", "--porcelain", "--", "granresp")
    out = {
        "granresp_git_rev": _git("rev-parse", "HEAD"),
        "granresp_dirty": bool(dirty),  # timings of uncommitted granresp sources are not those of the rev
        "python": platform.python_version(),
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip(),
        "cpus": os.cpu_count(),
    }
    for k in ("granresp", "numpy", "scipy", "numba"):
        try:
            out[k] = version(k)
        except Exception:  # not installed: nothing to record
            out[k] = None
    return out


def _warm(runs, key):
    """Median of ``key`` over the warm runs (all but the first)."""
    return statistics.median(r[key] for r in runs[1:])


def table(rows):
    """The markdown table of the results (warm columns: medians over the warm runs)."""
    head = (
        "| N | jax-md phi | jax-md p | jax-md steps | jax-md first [s] | jax-md warm [s] "
        "| granresp p | granresp first [s] | granresp warm [s] | speed-up warm (wall) | speed-up warm (CPU) |"
    )
    lines = [head, "|" + "---|" * head.count(" | ") + "---|"]
    for r in rows:
        jx, gr = r["jaxmd"]["runs"], r["granresp"]["runs"]
        conv = "" if all(x["converged"] for x in jx) else " (not all converged)"
        jw, gw = _warm(jx, "seconds"), _warm(gr, "seconds")
        jc, gc = _warm(jx, "cpu_seconds"), _warm(gr, "cpu_seconds")
        lines.append(
            f"| {r['N']} | {r['phi']:.4f} | {_warm(jx, 'pressure'):.3e} | {_warm(jx, 'steps'):.0f}{conv} "
            f"| {jx[0]['seconds']:.2f} | {jw:.2f} | {_warm(gr, 'pressure'):.3e} | {gr[0]['seconds']:.2f} | {gw:.2f} "
            f"| {jw / gw:.1f}x | {jc / gc:.1f}x |"
        )
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1024,4096,16384", help="comma-separated N (default 1024,4096,16384)")
    ap.add_argument("--setup", action="store_true", help=f"create {VENV.name} and install {REQUIREMENTS.name}")
    ap.add_argument("--quick", action="store_true", help="N = 256 only (calibrated at 256): checks that it works")
    ap.add_argument("--phi", type=float, help="jax-md's packing fraction (skips the calibration)")
    ap.add_argument("--dt-max", type=float, default=0.8, help="jax-md FIRE's largest time step (default 0.8)")
    ap.add_argument("--out", type=Path, help="JSON output (default data/bench_jaxmd.json, --quick: ..._quick.json)")
    ap.add_argument(
        "--warm-runs", type=int, default=1, help="warm runs per side after the first (default 1; the table: medians)"
    )
    ap.add_argument("--granresp-one", nargs=2, help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.granresp_one:
        _granresp_one(int(a.granresp_one[0]), float(a.granresp_one[1]), a.warm_runs)
        return
    if a.setup:
        setup()
    if not VPY.exists():
        sys.exit(f"no jax-md venv at {VENV}: run with --setup first")
    sizes = [256] if a.quick else [int(s) for s in a.sizes.split(",")]
    out_path = a.out or HERE / "data" / ("bench_jaxmd_quick.json" if a.quick else "bench_jaxmd.json")
    result = {"target_pressure": TARGET, "sizes": sizes, "warm_runs": a.warm_runs, "versions": project_versions()}
    result["loadavg_start"] = os.getloadavg()
    if a.phi is None:
        cal = calibrate(256 if a.quick else 1024, a.dt_max)
        phi = cal["phi"]
        result["calibration"] = cal
    else:
        phi = a.phi
        result["calibration"] = {"phi": phi, "given": True}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            jx = run_jaxmd(n, phi, f"{tmp}/jaxmd_{n}", a.warm_runs, a.dt_max)
            check = check_packing(f"{tmp}/jaxmd_{n}_seed1.npz")
            gr = run_granresp(n, _warm(jx["runs"], "pressure"), a.warm_runs)
            rows.append({"N": n, "phi": phi, "jaxmd": jx, "jaxmd_check": check, "granresp": gr})
            print(table(rows[-1:]).splitlines()[-1], file=sys.stderr, flush=True)
    result["rows"] = rows
    result["loadavg_end"] = os.getloadavg()
    result["versions"]["jaxmd_side"] = rows[0]["jaxmd"]["versions"] if rows else None
    result["jaxmd_settings"] = rows[0]["jaxmd"]["settings"] if rows else None
    result["table"] = table(rows)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(result, indent=1) + "\n")
    v = result["versions"]
    jv = v["jaxmd_side"] or {}
    print(
        f"granresp {v['granresp']} @ {str(v['granresp_git_rev'])[:10]}{' (dirty)' if v['granresp_dirty'] else ''}, "
        f"jax {jv.get('jax')}, jax-md {jv.get('jax-md')}; phi = {phi:.4f}; "
        f"load {result['loadavg_start'][0]:.2f} -> {result['loadavg_end'][0]:.2f}\n"
    )
    print(result["table"])
    print(f"\nwritten: {out_path}")


if __name__ == "__main__":
    main()

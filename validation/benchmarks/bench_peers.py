"""granresp's jamming beside two peers, jax-md's FIRE and LAMMPS' minimisers, in one run (bidisperse O'Hern disks).

How to run: each peer lives in its own venv, git-ignored and never a dependency of granresp, made and filled
by ``--setup`` on first use: ``.venv-jaxmd`` from ``jaxmd-requirements.txt`` (``bench_jaxmd.py``'s) and
``.venv-lammps`` from ``lammps-requirements.txt``. This script runs in the project's python and calls
``.venv-jaxmd/bin/python jaxmd_fire.py`` and ``.venv-lammps/bin/python lammps_peer.py`` by subprocess::

    python validation/benchmarks/bench_peers.py --setup --quick   # make both venvs, then N = 256, 2 warm seeds
    python validation/benchmarks/bench_peers.py                   # N = 1024, 4096, 16384, 5 warm seeds (long)
    python validation/benchmarks/bench_peers.py --sizes 4096,16384 --phi 0.93 --peers granresp,lammps

It prints a markdown table and writes everything to ``data/bench_peers.json`` (``--quick``:
``data/bench_peers_quick.json``). Run it on a quiet machine: the load average before and after every
timing is recorded, and CPU times are given beside wall times.

Protocol (``bench_jaxmd.py``'s, whose functions this script imports rather than repeats):

* The system (``peer_system.py``, shared by both peers): N disks 50:50 radii 1 : 1.4 scaled to mean diameter
  1, ``V = eps/alpha (1 - r/sigma_ij)^alpha`` with ``alpha = 2.5``, a periodic square box, uniform random
  starting positions from a seed: seed s starts both peers from the same positions.
* phi: calibrated once by jax-md at N = 1024 (``--quick``: 256) so that its quench ends at p ~ 1e-2
  (``bench_jaxmd.calibrate``), or ``--phi`` (0.93 gives p ~ 9.7e-3); the same phi for both FIRE peers.
* jax-md (``jaxmd_fire.py`` via ``bench_jaxmd.run_jaxmd``): FIRE at fixed phi to ``max_i |F_i| <= 1e-12``.
* LAMMPS FIRE (``lammps_peer.py fire``): ``min_style fire`` at the same phi, jax-md's FIRE parameters
  where LAMMPS has them, ``pair_style table`` for alpha = 2.5 (the law for r >= s/2, its forces within
  ~1e-15 of the law's on the packings, sometimes ~1e-11: see ``lammps_peer.py``), ``minimize 0 1e-12 ...``:
  the 2-norm of the force vector ``<= 1e-12`` (``--lammps-norm two``, LAMMPS' default; it implies
  ``max_i |F_i| <= 1e-12``; ``max`` is jax-md's test, and takes ~7% fewer FIRE steps at N = 1024).
* The target pressure: the median of the warm pressures both FIRE peers reached at that N.
* granresp (``bench_jaxmd.run_granresp``): ``granresp.jam(N, p, law="ohern", alpha=2.5,
  polydispersity="bidisperse", seed=s)`` at that pressure (balance to round-off, pressure to 1e-6).
* LAMMPS CG (``lammps_peer.py cg_boxrelax``): ``min_style cg`` + ``fix box/relax iso p`` at that pressure,
  from the random start at phi, line search ``forcezero``, to the same ftol; the 2-norm then includes
  box/relax's generalised force ``~ 2A (P - p)``, which round-off in the pressure keeps above 1e-12 at
  N >= 1024 (at 256, most runs get there): the minimisation stalls ("linesearch alpha is zero"), is
  repeated, and is then finished at the box it reached ("fixed box" rounds, the pressure already within
  ~1e-12 of its target): ``lammps_peer.py``'s ``--polish``. Every round's phase and stop reason are in the
  JSON and under the table; the table's "converged" counts the warm runs whose last ``minimize`` stopped on
  "force tolerance".
* Warm runs: seed 0 is the first run in each peer's process (jax-md compiles, LAMMPS allocates, granresp
  loads numba's cache), seeds 1 .. K (``--warm-runs``, default 5) are warm; the table shows medians over
  the warm seeds. LAMMPS' setup (instance, box, atoms, pair table) is timed on its own and excluded.
* Checks: each peer's seed-1 configuration is read into a ``granresp.Packing`` (``bench_jaxmd.check_packing``):
  its pressure and force balance as granresp measures them, under the exact law.
* Threads: jax-md's XLA uses every core, granresp's kernels every core from N = 4000 (numba's threads;
  one below), LAMMPS one (its plain serial styles;
  ``--lammps-threads 2`` runs the OPENMP styles on two).
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from collections import Counter
from pathlib import Path

import bench_jaxmd as bj

HERE = Path(__file__).resolve().parent
LVENV = HERE / ".venv-lammps"
LVPY = LVENV / "bin" / "python"
LREQUIREMENTS = HERE / "lammps-requirements.txt"
LAMMPS = HERE / "lammps_peer.py"
PEERS = ("granresp", "jaxmd", "lammps")


def setup_lammps():
    """Create the LAMMPS venv (if missing) and install the pinned LAMMPS side into it."""
    if not LVPY.exists():
        print(f"creating {LVENV}", file=sys.stderr)
        subprocess.run([sys.executable, "-m", "venv", str(LVENV)], check=True)
    subprocess.run([str(LVPY), "-m", "pip", "install", "-q", "-r", str(LREQUIREMENTS)], check=True)


def run_lammps(mode, n, phi, save, warm_runs, opts, pressure=None):
    """``lammps_peer.py MODE`` on seeds 0 .. warm_runs in one process (the first, then the warm ones)."""
    what = f"p = {pressure:.4g}" if pressure is not None else f"phi = {phi:.4f}"
    print(f"LAMMPS {mode} N = {n}, {what} ...", file=sys.stderr, flush=True)
    seeds = [str(s) for s in range(warm_runs + 1)]
    cmd = [str(LVPY), str(LAMMPS), mode, "--n", str(n), "--phi", repr(phi), "--seeds", *seeds, "--save", save]
    if pressure is not None:
        cmd += ["--pressure", repr(pressure)]
    return bj._child(cmd + opts)


def _steps(peer, runs):
    """The steps column: FIRE steps, CG iterations (all rounds), granresp's last rung (relax + Newton)."""
    if peer == "granresp":
        relax = [r["relax_steps_last_rung"] for r in runs[1:] if r.get("relax_steps_last_rung") is not None]
        newton = [
            r["newton_iterations_last_rung"] for r in runs[1:] if r.get("newton_iterations_last_rung") is not None
        ]
        if not relax:
            return "n/a"
        return f"{statistics.median(relax):.0f} + {statistics.median(newton) if newton else 0:.0f} N (last rung)"
    return f"{bj._warm(runs, 'steps'):.0f}"


def _converged(peer, runs):
    """How many warm runs met their own criterion: ``x/K``."""
    warm = runs[1:]
    if peer == "granresp":  # its acceptance: max residual / mean contact force <= protocol.BALANCE_TOL
        from granresp.jamming.protocol import BALANCE_TOL

        ok = sum(1 for r in warm if r["relative_residual"] is not None and r["relative_residual"] <= BALANCE_TOL)
    else:
        ok = sum(1 for r in warm if r["converged"])
    return f"{ok}/{len(warm)}"


LABELS = {
    "jaxmd": ("jax-md", "FIRE, fixed phi"),
    "lammps_fire": ("LAMMPS", "min fire, fixed phi"),
    "lammps_cg": ("LAMMPS", "min cg + box/relax, p"),
    "granresp": ("granresp", "jam(N, p)"),
}


def table(rows):
    """The markdown table: one line per N and peer, warm columns medians over the warm seeds."""
    head = (
        "| N | peer | minimiser | p | steps | converged | setup / first [s] | warm wall [s] | warm CPU [s] "
        "| granresp speed-up, wall | CPU |"
    )
    lines = [head, "|" + "---|" * head.count(" | ") + "---|"]
    for r in rows:
        gr = r.get("granresp")
        gw = bj._warm(gr["runs"], "seconds") if gr else None
        gc = bj._warm(gr["runs"], "cpu_seconds") if gr else None
        for key in ("jaxmd", "lammps_fire", "lammps_cg", "granresp"):
            res = r.get(key)
            if not res:
                continue
            runs = res["runs"]
            peer, how = LABELS[key]
            w, c = bj._warm(runs, "seconds"), bj._warm(runs, "cpu_seconds")
            first = (
                f"{res['setup_seconds']:.2f} / {runs[0]['seconds']:.2f}"
                if "setup_seconds" in res
                else (f"— / {runs[0]['seconds']:.2f}")
            )
            if key == "granresp" or gw is None:
                speed = "— | —"
            else:
                speed = f"{w / gw:.1f}x | {c / gc:.1f}x"
            lines.append(
                f"| {r['N']} | {peer} | {how} | {bj._warm(runs, 'pressure'):.4e} | {_steps(key, runs)} "
                f"| {_converged(key, runs)} | {first} | {w:.2f} | {c:.2f} | {speed} |"
            )
    return "\n".join(lines)


def notes(rows):
    """Lines under the table: LAMMPS' stop reasons, and the peers' seed-1 packings as granresp reads them."""
    out = []
    for r in rows:
        for key in ("lammps_fire", "lammps_cg"):
            if r.get(key):
                stops = Counter(
                    " -> ".join(f"{ph}: {st}" for ph, st in zip(x["phases"], x["stops"])) for x in r[key]["runs"]
                )
                worst = max(x["max_force"] for x in r[key]["runs"])
                exact = max(x["exact"]["max_force"] for x in r[key]["runs"])
                out.append(
                    f"- N = {r['N']}, {' '.join(LABELS[key])}: stops "
                    + "; ".join(f"{k} (x{v})" for k, v in stops.items())
                    + f"; largest max_i |F_i| {worst:.1e} (LAMMPS' own forces), {exact:.1e} (exact law)"
                )
        for key, chk in r.get("checks", {}).items():
            out.append(
                f"- N = {r['N']}, {' '.join(LABELS[key])}, seed 1 read by granresp: p = {chk['reduced_pressure']:.6e}, "
                f"max residual {chk['max_residual_force']:.1e}, relative {chk['relative_residual']:.1e}, "
                f"z = {chk['z']:.3f}, rattlers {chk['n_rattlers']}"
            )
    return "\n".join(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--sizes", default="1024,4096,16384", help="comma-separated N (default 1024,4096,16384)")
    ap.add_argument("--lammps-sizes", help="the N that LAMMPS runs (default: --sizes)")
    ap.add_argument("--peers", default=",".join(PEERS), help="any of granresp,jaxmd,lammps (default: all three)")
    ap.add_argument("--setup", action="store_true", help="create the peers' venvs and install their requirements")
    ap.add_argument("--quick", action="store_true", help="N = 256, 2 warm seeds: checks that it works (minutes)")
    ap.add_argument("--phi", type=float, help="the FIRE peers' packing fraction (skips jax-md's calibration)")
    ap.add_argument("--dt-max", type=float, default=0.8, help="jax-md FIRE's largest time step (default 0.8)")
    ap.add_argument("--warm-runs", type=int, help="warm seeds per peer after the first (default 5; --quick: 2)")
    ap.add_argument("--lammps-threads", type=int, default=1, help="LAMMPS OPENMP threads (default 1: serial)")
    ap.add_argument("--lammps-norm", default="two", choices=["two", "max"], help="LAMMPS min_modify norm")
    ap.add_argument("--lammps-opts", default="", help="further lammps_peer.py options, as one string")
    ap.add_argument("--out", type=Path, help="JSON output (default data/bench_peers.json, --quick: ..._quick.json)")
    a = ap.parse_args(argv)
    peers = [p.strip() for p in a.peers.split(",") if p.strip()]
    if unknown := set(peers) - set(PEERS):
        ap.error(f"unknown peers {sorted(unknown)}")
    if a.setup:
        if "jaxmd" in peers:
            bj.setup()
        if "lammps" in peers:
            setup_lammps()
    for peer, py in (("jaxmd", bj.VPY), ("lammps", LVPY)):
        if peer in peers and not py.exists():
            sys.exit(f"no {peer} venv at {py.parents[1]}: run with --setup first")
    sizes = [256] if a.quick else [int(s) for s in a.sizes.split(",")]
    lsizes = sizes if a.quick or not a.lammps_sizes else [int(s) for s in a.lammps_sizes.split(",")]
    warm = a.warm_runs if a.warm_runs is not None else (2 if a.quick else 5)
    out_path = a.out or HERE / "data" / ("bench_peers_quick.json" if a.quick else "bench_peers.json")
    lopts = ["--threads", str(a.lammps_threads), "--norm", a.lammps_norm, *a.lammps_opts.split()]
    result = {
        "sizes": sizes,
        "lammps_sizes": lsizes,
        "peers": peers,
        "warm_runs": warm,
        "versions": bj.project_versions(),
    }
    result["loadavg_start"] = os.getloadavg()
    if a.phi is not None:
        phi = a.phi
        result["calibration"] = {"phi": phi, "given": True}
    elif "jaxmd" in peers:
        cal = bj.calibrate(256 if a.quick else 1024, a.dt_max)
        phi = cal["phi"]
        result["calibration"] = cal
    else:
        phi = bj.PHI_GUESS
        result["calibration"] = {"phi": phi, "given": False, "note": "no jax-md to calibrate: bench_jaxmd.PHI_GUESS"}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for n in sizes:
            row = {"N": n, "phi": phi, "checks": {}}
            pressures = []
            if "jaxmd" in peers:
                row["jaxmd"] = bj.run_jaxmd(n, phi, f"{tmp}/jaxmd_{n}", warm, a.dt_max)
                row["checks"]["jaxmd"] = bj.check_packing(f"{tmp}/jaxmd_{n}_seed1.npz")
                pressures += [r["pressure"] for r in row["jaxmd"]["runs"][1:]]
            lammps = "lammps" in peers and n in lsizes
            if lammps:
                row["lammps_fire"] = run_lammps("fire", n, phi, f"{tmp}/lfire_{n}", warm, lopts)
                row["checks"]["lammps_fire"] = bj.check_packing(f"{tmp}/lfire_{n}_seed1.npz")
                pressures += [r["pressure"] for r in row["lammps_fire"]["runs"][1:]]
            p = statistics.median(pressures) if pressures else bj.TARGET
            row["target_pressure"] = p
            if "granresp" in peers:
                row["granresp"] = bj.run_granresp(n, p, warm)
            if lammps:
                row["lammps_cg"] = run_lammps("cg_boxrelax", n, phi, f"{tmp}/lcg_{n}", warm, lopts, pressure=p)
                row["checks"]["lammps_cg"] = bj.check_packing(f"{tmp}/lcg_{n}_seed1.npz")
            rows.append(row)
            print(table(rows[-1:]), file=sys.stderr, flush=True)
    result["rows"] = rows
    result["loadavg_end"] = os.getloadavg()
    for key, side in (("jaxmd_side", "jaxmd"), ("lammps_side", "lammps_fire")):
        got = next((r[side] for r in rows if r.get(side)), None)
        result["versions"][key] = got["versions"] if got else None
    result["settings"] = {
        "jaxmd": next((r["jaxmd"]["settings"] for r in rows if r.get("jaxmd")), None),
        "lammps_fire": next((r["lammps_fire"]["settings"] for r in rows if r.get("lammps_fire")), None),
        "lammps_cg": next((r["lammps_cg"]["settings"] for r in rows if r.get("lammps_cg")), None),
        "dt_max": a.dt_max,
    }
    result["table"] = table(rows)
    result["notes"] = notes(rows)
    out_path.parent.mkdir(parents=True, exist_ok=True)
    out_path.write_text(json.dumps(result, indent=1) + "\n")
    v = result["versions"]
    jv, lv = v["jaxmd_side"] or {}, v["lammps_side"] or {}
    sides = [f"granresp {v['granresp']} @ {str(v['granresp_git_rev'])[:10]}{' (dirty)' if v['granresp_dirty'] else ''}"]
    if jv:
        sides.append(f"jax {jv.get('jax')}, jax-md {jv.get('jax-md')}")
    if lv:
        sides.append(f"LAMMPS {lv.get('lammps_version')} (wheel {lv.get('lammps')})")
    print(
        f"{', '.join(sides)}; phi = {phi:.4f}; {warm} warm seeds; "
        f"load {result['loadavg_start'][0]:.2f} -> {result['loadavg_end'][0]:.2f}\n"
    )
    print(result["table"])
    print()
    print(result["notes"])
    print(f"\nwritten: {out_path}")


if __name__ == "__main__":
    main()

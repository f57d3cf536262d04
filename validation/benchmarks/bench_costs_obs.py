"""Measure the cost laws of the bulk observables' stages (spectra, compliance, dipoles) and merge them into costs.json.

    python validation/benchmarks/bench_costs_obs.py                 # the default grid, merges into costs.json
    python validation/benchmarks/bench_costs_obs.py --no-write      # print the fits only

``bench_costs.py`` refits every law on an idle machine; this script measures only the stages of the
bulk observables, the same way (scenes run in-process through the runner, each stage's exclusive
CPU seconds and its peak RSS above its start, :func:`bench_costs.measure`), and merges their laws into
``granresp/workflow/costs.json`` *converted to the reference machine* of that file: CPU seconds here
divided by this machine's calibration (:func:`granresp.workflow.costs.calibration`), as the process
entry is stored. The laws (:func:`granresp.workflow.stages._density_of_states_size`,
``_compliance_size``):

* ``density_of_states:dense`` over ``n`` (LAPACK ``eigh`` without eigenvectors, ~ n^3);
* ``density_of_states:kpm`` over ``n`` and ``work = moments x vectors x n`` (the sparse products; the
  inertia's factorisation and the Lanczos bound ride on ``n``); ``lanczos`` over ``n`` (the shift-invert
  Lanczos of its 256 lowest modes on top of the same KPM);
* ``compliance`` over ``n`` and ``rhs`` (2 right-hand sides per wavevector and polarisation: the solves
  dominate the factorisation, validation/benchmarks/RESULTS.md);
* ``dipoles`` and ``dipoles:images`` over ``n`` and ``rhs`` (the dipoles: one factorisation, a block of
  ``rhs`` solves and a pass over the bonds per dipole; with the images divided out, a second
  factorisation for K and G and the image sums per dipole), measured with and without the prestress
  term (the same law).

The packings (Hertz, p = 1e-2, seed 7) are jammed once and shared through one cache; their cost is
not measured here. Raw rows go to ``validation/benchmarks/data/bench_costs_obs.json``. The shipped
laws are the fit of four runs' rows (``--refit`` of ``data/bench_costs_obs_dos.json``,
``bench_costs_obs_compliance.json``, ``bench_costs_dipoles.json`` — the default dipoles grid — and
``bench_costs_obs_40000.json``, ``--compliance-n 40000 --dipoles-n 40000``, which anchors the
extrapolation to N = 1.6e5: validation/benchmarks/RESULTS.md, issue 34).
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_costs  # noqa: E402  (the same measurement: in-process runner, exclusive CPU, VmHWM)
import numpy as np  # noqa: E402

from granresp.workflow import costs  # noqa: E402

LAW_VARS = {
    "density_of_states:dense": ["n"],
    "density_of_states:kpm": ["n", "work"],
    "density_of_states:lanczos": ["n"],
    "compliance": ["n", "rhs"],
    "dipoles": ["n", "rhs"],
    "dipoles:images": ["n", "rhs"],
}

#: memory exponents are capped at a sparse 2D factor's ~N log N (<= 1.5, as bench_costs.py) except
#: dense eigh's n^2: the small sizes' peaks are a few MiB of allocator noise that a free exponent
#: turned into n^2 (20 GB predicted for 64 dipoles at N = 1.6e5, where 3.6 GB was sampled)
MEM_CAP = {"density_of_states:dense": 2.0}


def scene(n, obs, tmp, tag, physics=None):
    return {
        "scene": {"name": f"obs-{tag}", "output": str(tmp / tag), "cache": str(tmp / "cache")},
        "packings": {"n": n, "pressures": [1e-2], "realisations": 1, "seed": 7},
        "observables": obs,
        **({"physics": physics} if physics else {}),
    }


def grid(a):
    """(tag, n, observables, physics) of every measurement."""
    out = []
    for n in a.dense_n:
        out.append((f"dense{n}", n, {"density_of_states": {"method": "dense"}}, None))
    for n in a.kpm_n:
        for m in a.moments:
            out.append((f"kpm{n}-{m}", n, {"density_of_states": {"method": "kpm", "moments": m}}, None))
    for n in a.lanczos_n:
        out.append((f"lanczos{n}", n, {"density_of_states": {"method": "lanczos"}}, None))
    for n in a.compliance_n:
        for h in ([1, 2], [1, 2, 3, 4, 6, 8, 12, 16, 24, 32]):
            h = [x for x in h if x <= max(int((0.9 * n) ** 0.5 / 2), 1)]  # L / n >= 2 <d>
            out.append((f"compliance{n}-{len(h)}", n, {"compliance": {"harmonics": h}}, None))
    for n in a.dipoles_n:
        for k in (16, 64):
            for images in (False, True):
                for prestress in (True, False):
                    tag = f"dipoles{n}-{k}{'-images' if images else ''}{'' if prestress else '-bare'}"
                    obs = {"dipoles": {"n": k, "images": images}}
                    out.append((tag, n, obs, None if prestress else {"prestress": False}))
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--dense-n", type=int, nargs="*", default=[500, 1000, 2000])
    ap.add_argument("--kpm-n", type=int, nargs="*", default=[1000, 2000, 4000])
    ap.add_argument("--moments", type=int, nargs="+", default=[256, 2048])
    ap.add_argument("--lanczos-n", type=int, nargs="*", default=[1000, 2000, 4000])
    ap.add_argument("--compliance-n", type=int, nargs="*", default=[500, 1000, 2000, 4000])
    ap.add_argument("--dipoles-n", type=int, nargs="*", default=[1000, 4000, 16000])
    ap.add_argument("--no-write", action="store_true")
    ap.add_argument("--data", type=Path, default=HERE / "data" / "bench_costs_obs.json", help="raw rows written here")
    ap.add_argument(
        "--refit", type=Path, nargs="+", default=None, help="fit the raw rows of these files (no measurement)"
    )
    a = ap.parse_args(argv)
    if a.refit:
        runs = [json.loads(f.read_text()) for f in a.refit]
        factor = float(np.mean([r["calibration"] for r in runs]))
        rows = [row for r in runs for row in r["rows"]]
        return fit_and_write(rows, factor, a.no_write, argv)
    bench_costs._instrument()
    factor = costs.calibration()
    print(f"calibration: this machine = {factor:.3f} x the reference machine of costs.json", flush=True)
    rows = []
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        for tag, n, obs, physics in grid(a):
            got = [r for r in bench_costs.measure(scene(n, obs, tmp, tag, physics), tmp) if r["law"] in LAW_VARS]
            for r in got:
                r["cpu_here"] = r["cpu"]
                r["cpu"] = r["cpu_here"] / factor  # reference-machine seconds, the unit of costs.json
            rows += got
            print(
                f"{tag}: " + ", ".join(f"{r['law']} {r['cpu_here']:.2f} CPU s {r['mem'] / 2**20:.0f} MiB" for r in got),
                flush=True,
            )
    a.data.parent.mkdir(exist_ok=True)
    a.data.write_text(json.dumps({"calibration": factor, "seconds": time.perf_counter() - t0, "rows": rows}, indent=1))
    fit_and_write(rows, factor, a.no_write, argv)


def fit_and_write(rows, factor, no_write, argv):
    """Fit each law to its rows (reference CPU s, peak bytes) and merge them into costs.json."""
    laws = {}
    for name, vars_ in LAW_VARS.items():
        rs = [r for r in rows if r["law"] == name]
        if not rs:
            continue
        law = {"vars": vars_, "measurements": len(rs)}
        for what, floor, cap in (("cpu", 1e-4, 3.0), ("mem", 1e5, MEM_CAP.get(name, 1.5))):
            law[what] = costs.fit_law(vars_, [r["sizes"] for r in rs], [max(r[what], floor) for r in rs], cap)
        laws[name] = law
        c = law["cpu"]
        print(
            f"{name:<26} cpu {c['c0']:.3g} + {c['c1']:.3g} * "
            + " ".join(f"{v}^{e:.2f}" for v, e in zip(vars_, c["exps"]))
            + f"  (reference s; rms log {c['rms_log']:.2f}, {len(rs)} pts)"
        )
    if no_write:
        return
    doc = json.loads(costs.COSTS_FILE.read_text())
    for name, law in laws.items():
        law["measured"] = (
            f"{time.strftime('%Y-%m-%d')} by validation/benchmarks/bench_costs_obs.py {' '.join(argv or [])}".rstrip()
            + f" on a machine {factor:.2f}x the reference (calibration), CPU stored divided by it"
        )
        doc["laws"][name] = law
    costs.COSTS_FILE.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"merged {sorted(laws)} into {costs.COSTS_FILE}")


if __name__ == "__main__":
    main(sys.argv[1:])

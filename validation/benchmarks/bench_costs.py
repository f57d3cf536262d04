"""Measure stage CPU times and peak memory over a small grid and refit the planner's cost laws.

    python validation/benchmarks/bench_costs.py                      # the default grid, writes costs.json
    python validation/benchmarks/bench_costs.py --n 64 256 --no-write  # a quicker look, writes nothing

Every stage of a few single-packing scenes (moduli, Δz, responses to shear,
compression, a point force and an inflation, rings, coarse-grained fields,
figures) is run with a fresh cache at each ``(N, p)``, so every packing is
jammed from scratch; point-fit scenes (two realisations) measure the
``fe_fit`` stage. The runner records each stage's exclusive CPU seconds
(``time.process_time``); the peak resident memory of a stage is read from
Linux's ``VmHWM`` after resetting it (``/proc/self/clear_refs``) before the
stage. The per-process startup (loading the compiled kernels, the first figure)
is the CPU of a tiny scene run first minus the same scene run again.

The laws ``c0 + c1 prod v**a`` (:mod:`granresp.workflow.costs`) are fitted per
law and written, with this machine's calibration workload time, to
``granresp/workflow/costs.json``; the raw measurements go to
``validation/benchmarks/data/bench_costs.json``. One process, in-process
stages (``--workers 1``): run it on a machine that is otherwise idle if you
can; CPU times are less sensitive to load than wall times, not immune.
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import tempfile
import time
from pathlib import Path

from granresp.workflow import costs, runner
from granresp.workflow.fingerprint import platform_tag
from granresp.workflow.planner import plan
from granresp.workflow.runner import run_scene
from granresp.workflow.scene import parse_scene

HERE = Path(__file__).resolve().parent
LAW_VARS = {
    "packing": ["n", "inv_p"],
    "packing_file": ["n"],
    "contacts": ["n"],
    "system": ["n"],
    "moduli": ["n"],
    "response": ["n"],
    "rings": ["n"],
    "coarse": ["n", "grid"],
    "fe_fit": ["rn"],
    "plot": ["size"],
}


#: laws of costs.json measured by other scripts (kept when this one refits the rest)
OTHER_LAWS = (
    "packing_file",
    "density_of_states:dense",
    "density_of_states:kpm",
    "density_of_states:lanczos",
    "compliance",
)


def _rss(field="VmRSS") -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return float(line.split()[1]) * 1024.0
    raise RuntimeError(f"no {field} in /proc/self/status (Linux only)")


def _reset_peak():
    Path("/proc/self/clear_refs").write_text("5")


MEM = {}


def _instrument():
    """Record each stage's peak RSS above the RSS it started at (bytes) in ``MEM``."""
    orig = runner._Evaluator._compute

    def compute(self, st):
        r0 = _rss()
        _reset_peak()
        try:
            return orig(self, st)
        finally:
            MEM[st.name] = max(_rss("VmHWM") - r0, 0.0)

    runner._Evaluator._compute = compute


def grid_scene(n, p, grid, out):
    return {
        "scene": {"name": f"bench-{n}-{p:g}", "output": str(out)},
        "packings": {"n": n, "pressures": [p], "realisations": 1, "seed": 7},
        "physics": {"boundary": "periodic"},
        "loads": [
            {"type": "simple_shear"},
            {"type": "compression"},
            {"type": "point_force"},
            {"type": "inflation"},
        ],
        "observables": {
            "moduli": True,
            "delta_z": True,
            "alpha": {"loads": ["simple_shear", "compression"]},
            "rings": {"bins": 8},
            "fields": {"grid": grid, "loads": ["point_force"]},
            "force_network": {"loads": ["inflation"]},
        },
    }


def large_scene(n, out):
    """Large packings (memory and the exponents): no figure whose cost grows with N but the moduli plot."""
    d = grid_scene(n, 1e-2, 24, out)
    d["loads"] = [{"type": "simple_shear"}, {"type": "point_force"}, {"type": "inflation"}]
    d["observables"] = {"moduli": True, "rings": {"bins": 8}, "fields": {"grid": 24, "loads": ["point_force"]}}
    return d


def fit_scene(n, out):
    return {
        "scene": {"name": f"bench-fit-{n}", "output": str(out)},
        "packings": {"n": n, "pressures": [1e-2], "realisations": 2, "seed": 7},
        "physics": {"boundary": "periodic"},
        "loads": [{"type": "point_force"}],
        "observables": {"point_fit": {"n_bootstrap": 50}},
    }


def measure(data, tmp):
    sc = parse_scene(data, source=data["scene"]["name"])
    P = plan(sc)
    MEM.clear()
    r = run_scene(sc, workers=1, quiet=True)
    rows = []
    for name, cpu in r.cpu.items():
        st = P.stages[name]
        law, sizes = costs.stage_sizes(P, st)
        rows.append({"stage": name, "law": law, "kind": st.kind, "sizes": sizes, "cpu": cpu, "mem": MEM.get(name, 0)})
    return rows


def fit_all(rows):
    laws = {}
    groups = {}
    for r in rows:
        groups.setdefault(r["law"], []).append(r)
        if r["kind"] == "plot":
            groups.setdefault("plot", []).append(r)
    for name, rs in groups.items():
        vars_ = LAW_VARS.get(name, LAW_VARS["plot"] if name.startswith("plot") else None)
        sizes = [r["sizes"] for r in rs]
        distinct = {tuple(s[v] for v in vars_) for s in sizes}
        law = {"vars": vars_, "measurements": len(rs)}
        # memory: at most ~N log N (a 2D sparse factor's fill), so exponents <= 1.5
        for what, floor, cap in (("cpu", 1e-4, 3.0), ("mem", 1e5, 1.5)):
            vals = [max(r[what] / r["sizes"].get("copies", 1.0), floor) for r in rs]  # the law of one copy
            if len(distinct) >= len(vars_) + 2:
                law[what] = costs.fit_law(vars_, sizes, vals, max_exponent=cap)
            else:  # too few sizes for a power law: the mean, constant
                law[what] = {"c0": float(statistics.fmean(vals)), "c1": 0.0, "exps": [0.0] * len(vars_)}
        laws[name] = law
    return laws


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, nargs="+", default=[64, 256, 1024])
    ap.add_argument("--p", type=float, nargs="+", default=[1e-1, 1e-2, 1e-3, 1e-4])
    ap.add_argument("--large-n", type=int, nargs="*", default=[4096, 16384], help="p = 1e-2, no figures but one")
    ap.add_argument("--fit-n", type=int, nargs="+", default=[128, 256, 512])
    ap.add_argument("--max-np", type=float, default=3e7, help="skip (N, p) with N / p above this (the slow ones)")
    ap.add_argument("--no-write", action="store_true", help="print the fit, write no costs.json")
    a = ap.parse_args(argv)
    _instrument()
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        warm = [measure(grid_scene(32, 1e-1, 8, tmp / f"warm{i}"), tmp) for i in range(2)]
        startup = sum(r["cpu"] for r in warm[0]) - sum(r["cpu"] for r in warm[1])
        baseline = _rss()
        print(f"startup {startup:.2f} CPU s, baseline RSS {baseline / 2**20:.0f} MiB", flush=True)
        rows = []
        for n in a.n:
            for i, p in enumerate(a.p):
                if n / p > a.max_np:
                    continue
                got = measure(grid_scene(n, p, (16, 24, 32, 24)[i % 4], tmp / f"g{n}-{p:g}"), tmp)
                rows += got
                print(
                    f"N={n} p={p:g}: " + ", ".join(f"{r['stage'].rsplit('/', 1)[-1]} {r['cpu']:.2f}" for r in got),
                    flush=True,
                )
        for n in a.large_n:
            got = measure(large_scene(n, tmp / f"l{n}"), tmp)
            rows += got
            print(
                f"N={n} p=0.01: "
                + ", ".join(
                    f"{r['stage'].rsplit('/', 1)[-1]} {r['cpu']:.2f} s {r['mem'] / 2**20:.0f} MiB" for r in got
                ),
                flush=True,
            )
        for n in a.fit_n:
            got = measure(fit_scene(n, tmp / f"f{n}"), tmp)
            rows += got
            print(
                f"fit N={n}: " + ", ".join(f"{r['stage']} {r['cpu']:.2f}" for r in got if r["kind"] == "fe_fit"),
                flush=True,
            )
    cal = statistics.median(costs.calibration_workload() for _ in range(5))
    laws = fit_all(rows)
    for name, law in sorted(laws.items()):
        c = law["cpu"]
        m = law["mem"]
        print(
            f"{name:<20} mem {m['c0'] / 2**20:.3g} + {m['c1'] / 2**20:.3g} * "
            + " ".join(f"{v}^{e:.2f}" for v, e in zip(law["vars"], m["exps"]))
            + " MiB"
        )
        print(
            f"{name:<20} cpu {c['c0']:.3g} + {c['c1']:.3g} * "
            + " ".join(f"{v}^{e:.2f}" for v, e in zip(law["vars"], c["exps"]))
            + f"  (rms log {c.get('rms_log', 0):.2f}, {law['measurements']} pts)"
        )
    cpu_model = next(
        (
            ln.split(":", 1)[1].strip()
            for ln in Path("/proc/cpuinfo").read_text().splitlines()
            if ln.startswith("model name")
        ),
        platform.processor(),
    )
    doc = {
        "reference": {
            "machine": f"{cpu_model}; {platform_tag()}; {platform.platform()}",
            "calibration_cpu_s": cal,
            "date": time.strftime("%Y-%m-%d"),
            "command": "python validation/benchmarks/bench_costs.py " + " ".join(argv or []),
            "units": "cpu: CPU seconds (time.process_time) on this machine; "
            "mem: bytes of peak RSS above the stage's start",
        },
        "startup": {"cpu": max(startup, 0.0), "baseline_mem": baseline},
        # the command's own process and a cold numba cache (granresp.workflow.costs: wall, kernel_cache)
        "process": {
            "cpu": costs.measure_process(),
            "compile_cpu": costs.measure_compile(),
            "measured": f"{time.strftime('%Y-%m-%d')}: costs.measure_process(), costs.measure_compile()",
        },
        # the laws measured by another script (bench_costs_obs.py: the spectral observables) are kept
        "laws": {**{k: v for k, v in costs.cost_laws()["laws"].items() if k not in laws and k in OTHER_LAWS}, **laws},
    }
    print(f"calibration workload {cal:.3f} CPU s; {time.perf_counter() - t0:.0f} s in all")
    raw = HERE / "data" / "bench_costs.json"
    if not a.no_write:
        costs.COSTS_FILE.write_text(json.dumps(doc, indent=1) + "\n")
        raw.write_text(json.dumps({"reference": doc["reference"], "rows": rows}, indent=1) + "\n")
        print(f"wrote {costs.COSTS_FILE} and {raw}")


if __name__ == "__main__":
    import sys

    main(sys.argv[1:])

"""How well the planner's cost model predicts stage CPU: its ratio distribution, on a quiet and a busy machine.

    python validation/benchmarks/bench_cost_accuracy.py                 # 3 fresh-process runs, quiet
    python validation/benchmarks/bench_cost_accuracy.py --load 2 --runs 3  # two busy processes beside it

Every shipped scene is run small (N = 64; 128 where the point fit needs an annulus) in a fresh
process with a fresh cache, after a warm-up that runs each once (it compiles every kernel on a
fresh clone — the startup, outside the comparison); the estimate (``costs.estimate``) is held
against the stages' exclusive CPU seconds (``time.process_time``). ``--load k`` runs ``k`` busy
Python loops beside it for the whole measurement, as a user's busy machine would. Writes the
rows to ``data/bench_cost_accuracy.json`` (appended) and prints, per scene, the min / median /
max of predicted / measured over the runs, and the peak-memory ratio.

This was a test of the suite (``test_predicted_cpu_of_the_example_scenes_within_a_factor_2``); a
ratio of times depends on what else the machine does (it failed at 0.496 with a load of 2–3 on
2 cores), so it is a benchmark: the suite keeps the model's structure and monotonicity
(``tests/workflow/test_costs.py``). Numbers: ``RESULTS.md``, 'Planner cost model: accuracy
under load'.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]

#: the example scenes, small: N = 64 (128 where the point fit needs an annulus)
SMALL = {"point_fit": 128, "validate_hertz": 128}

PROBE = r"""
import dataclasses, json, resource, sys
from pathlib import Path
from granresp.workflow import costs
from granresp.workflow.planner import plan
from granresp.workflow.runner import run_scene
from granresp.workflow.scene import load_scene, builtin_scenes
small = json.loads(sys.argv[1]); tmp = Path(sys.argv[2])
def run(p, n, out):
    sc = load_scene(p, {"packings": {"n": n}, "scene": {"output": str(out), "cache": ""}})
    sc = dataclasses.replace(sc, accuracy={})  # its first batch (tests/workflow/test_accuracy.py: the rest)
    E = costs.estimate(plan(sc))
    r = run_scene(sc, workers=1, quiet=True)
    return {"predicted": E.cpu, "measured": sum(r.cpu.values()), "peak": E.peak_mem()}
# loads every scene's kernels (on a fresh clone, compiles them: tens of CPU s) -- the startup,
# outside the comparison
out = {"startup": [run(p, small.get(p.stem, 64), tmp / "warm" / p.stem) for p in builtin_scenes()]}
# the peak from here on (Linux): compiling cold kernels in the warm-up can take a GB, which the model leaves out
clear = Path("/proc/self/clear_refs")
if clear.exists():
    clear.write_text("5")
for p in builtin_scenes():
    n = small.get(p.stem, 64)
    out[p.stem] = run(p, n, tmp / p.stem)
    if out[p.stem]["measured"] < 3.0:
        # a sub-second scene's CPU varies by tens of % from run to run (a collection, the allocator);
        # the same stages again (deterministic, fresh cache) and the lesser time: the timing noise out,
        # the model's error kept
        again = run(p, n, tmp / "again" / p.stem)
        out[p.stem]["measured"] = min(out[p.stem]["measured"], again["measured"])
status = Path("/proc/self/status")
hwm = [l for l in status.read_text().splitlines() if l.startswith("VmHWM:")] if status.exists() else []
out["maxrss"] = float(hwm[0].split()[1]) * 1024 if hwm else resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024.0
print(json.dumps(out))
"""


def probe(tmp) -> dict:
    env = {**os.environ, "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")])}
    r = subprocess.run(
        [sys.executable, "-c", PROBE, json.dumps(SMALL), str(tmp)],
        capture_output=True,
        text=True,
        env=env,
        cwd=tmp,
        timeout=1800,
    )
    if r.returncode:
        raise SystemExit(r.stderr[-3000:])
    return json.loads(r.stdout.strip().splitlines()[-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=3, help="fresh-process runs (default: %(default)s)")
    ap.add_argument("--load", type=int, default=0, help="busy processes beside it (default: %(default)s)")
    ap.add_argument("--no-write", action="store_true", help="print only")
    a = ap.parse_args(argv)
    busy = [subprocess.Popen([sys.executable, "-c", "while 1: pass"]) for _ in range(a.load)]
    rows = []
    try:
        for k in range(a.runs):
            with tempfile.TemporaryDirectory() as tmp:
                t0 = time.perf_counter()
                got = probe(Path(tmp))
                got["wall"] = time.perf_counter() - t0
            got["loadavg"] = os.getloadavg()[0]  # what else ran, this one's own busy loops included
            rows.append(got)
            print(f"run {k + 1}/{a.runs}: {got['wall']:.0f} s, load average {got['loadavg']:.1f}", flush=True)
    finally:
        for b in busy:
            b.kill()
    names = sorted(k for k in rows[0] if isinstance(rows[0][k], dict) and "predicted" in rows[0][k])
    la = [x["loadavg"] for x in rows]
    print(f"predicted / measured CPU over {a.runs} runs, {a.load} busy loops, load average {min(la):.1f}–{max(la):.1f}")
    print("(min median max):")
    for n in names:
        r = [x[n]["predicted"] / x[n]["measured"] for x in rows]
        print(f"  {n:<22} {min(r):.2f} {statistics.median(r):.2f} {max(r):.2f}")
    mem = [max(x[n]["peak"] for n in names) / x["maxrss"] for x in rows]
    print(f"  peak memory, predicted / measured: {min(mem):.2f} … {max(mem):.2f}")
    if not a.no_write:
        f = HERE / "data" / "bench_cost_accuracy.json"
        old = json.loads(f.read_text()) if f.exists() else []
        stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
        old.append({"date": stamp, "load": a.load, "cpus": os.cpu_count(), "runs": rows})
        f.write_text(json.dumps(old, indent=1))


if __name__ == "__main__":
    main()

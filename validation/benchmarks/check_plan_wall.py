"""Estimated against measured wall time of the shipped example scenes (the planner's cost model).

Run by hand on an idle machine (not a test: wall time on a shared machine is noise)::

    python validation/benchmarks/check_plan_wall.py                 # every scene, 1 and 2 workers
    python validation/benchmarks/check_plan_wall.py --workers 2 --scenes demo moduli

Each scene runs as shipped, from an empty cache in a temporary folder, after one
warm-up scene (the compiled kernels' loading is a per-process start-up, outside
the comparison). Printed per scene and worker count: ``granresp plan``'s wall
estimate (:func:`granresp.workflow.costs.schedule`), the measured wall seconds of
``run_scene``, their ratio, and the 1-minute load average before and after — a
ratio is only a check of the model where the load stayed below ~0.5. The CPU-time
comparison, which a loaded machine disturbs far less, is the test
``tests/workflow/test_costs.py``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import sys
import tempfile
import time
from pathlib import Path

from granresp.workflow import costs
from granresp.workflow.planner import plan
from granresp.workflow.runner import run_scene
from granresp.workflow.scene import builtin_scenes, load_scene


def _scene(path, out):
    sc = load_scene(path, {"scene": {"output": str(out), "cache": ""}})
    return dataclasses.replace(sc, accuracy={})  # the first batch (the planner estimates that one)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--scenes", nargs="*", default=None, help="scene names (default: every shipped scene)")
    a = ap.parse_args(argv)
    scenes = [p for p in builtin_scenes() if a.scenes is None or p.stem in a.scenes]
    with tempfile.TemporaryDirectory() as tmp:
        run_scene(_scene(scenes[0], Path(tmp) / "warm"), workers=1, quiet=True)
        head = ("scene", "workers", "est. wall [s]", "wall [s]", "est./meas.", "load")
        print("{:22s} {:>7s} {:>13s} {:>9s} {:>10s} {:>10s}".format(*head))
        for k in a.workers:
            for p in scenes:
                out = Path(tmp) / f"{p.stem}-{k}"
                sc = _scene(p, out)
                P = plan(sc)
                est = costs.schedule(P, costs.estimate(P), k)
                load0 = os.getloadavg()[0]
                t0 = time.perf_counter()
                run_scene(sc, workers=k, quiet=True)
                wall = time.perf_counter() - t0
                load = f"{load0:.1f}-{os.getloadavg()[0]:.1f}"
                print(f"{p.stem:22s} {k:7d} {est:13.2f} {wall:9.2f} {est / wall:10.2f} {load:>10s}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())

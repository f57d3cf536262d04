"""The distributions behind the thresholds of the ``ensemble`` tests.

Every statistic that a test in ``tests/`` thresholds on jammed packings is defined once,
as a function of a seed set, in ``tests/ensembles.py``. On another machine (another BLAS
kernel) a seed gives another packing, so the statistic a user's machine sees is a draw
from its distribution over seed sets. This script computes each statistic over seed sets
0 … 24 (set 0 is the one the suite runs), runs each statistic's injected errors
(wrong physics under which its bounds must fail) on seed sets 0 … 2, and writes the
distributions, each bound's margin in σ and the injections' outcome to
``validation/benchmarks/RESULTS.md`` (between the ``ensemble-thresholds`` markers).

Records go to ``validation/benchmarks/data/ensemble_thresholds.jsonl`` as they finish;
a rerun computes only what is missing (an interrupted run loses at most the tasks in
flight).

    python validation/ensemble_thresholds.py                 # everything, 2 workers
    python validation/ensemble_thresholds.py --stats hertz_ladder --sets 1-40
    python validation/ensemble_thresholds.py --sweep --sets 1-40   # the ensemble tests on other seed sets
    python validation/ensemble_thresholds.py --report-only   # rewrite RESULTS.md from the records
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")  # one process per core; packings do not depend on it
os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "tests"))
import ensembles as E  # noqa: E402

RECORDS = HERE / "benchmarks" / "data" / "ensemble_thresholds.jsonl"
RESULTS = HERE / "benchmarks" / "RESULTS.md"
BEGIN, END = "<!-- ensemble-thresholds:begin -->", "<!-- ensemble-thresholds:end -->"
INJECTION_SETS = (0, 1, 2)


def _run(name, seed_set, injection):
    import warnings

    warnings.simplefilter("ignore")
    stat = E.REGISTRY[name]
    knobs = stat.injections[injection] if injection else {}
    t0 = time.process_time()
    try:
        values, error = stat.compute(seed_set, **knobs), None
    except Exception as exc:  # a seed set the statistic cannot be computed on is a datum too
        values, error = {}, f"{type(exc).__name__}: {exc}"
    return {
        "stat": name,
        "seed_set": seed_set,
        "injection": injection,
        "values": {k: float(v) for k, v in values.items()},
        "error": error,
        "cpu_seconds": time.process_time() - t0,
    }


#: ensemble tests whose statistic is computed above (the sweep leaves them out: they cost ~1 min a set)
SWEEP_SKIP = (
    "tests/fit/test_point_fit.py::test_small_jammed_ensemble_agrees_with_global_moduli",
    "tests/fit/test_point_fit.py::test_clamped_rim_stiffens_the_shear_response_near_jamming",
    "tests/validate/test_validate.py",
)


def _sweep(seed_set):
    """``pytest -m ensemble --seed-set K`` (less SWEEP_SKIP) in a subprocess: the failed test ids."""
    import subprocess
    import tempfile
    import xml.etree.ElementTree as ET

    root = HERE.parent
    with tempfile.TemporaryDirectory() as tmp:
        xml = Path(tmp) / "junit.xml"
        cmd = [
            sys.executable,
            "-m",
            "pytest",
            "-q",
            "-p",
            "no:cacheprovider",
            "-m",
            "ensemble",
            "--seed-set",
            str(seed_set),
            f"--junitxml={xml}",
        ]
        cmd += [f"--deselect={s}" for s in SWEEP_SKIP if "::" in s]
        cmd += [f"--ignore={s}" for s in SWEEP_SKIP if "::" not in s]
        t0 = time.perf_counter()
        subprocess.run(cmd, cwd=root, capture_output=True, text=True)
        cases = ET.parse(xml).getroot().iter("testcase")
        ran, failed, skipped = 0, [], []
        for c in cases:
            ran += 1
            name = f"{c.get('classname')}::{c.get('name')}"
            if c.find("failure") is not None or c.find("error") is not None:
                failed.append(name)
            elif c.find("skipped") is not None:
                skipped.append(name)
    return {
        "stat": "suite_sweep",
        "seed_set": seed_set,
        "injection": None,
        "values": {"tests": float(ran), "failed": float(len(failed)), "skipped": float(len(skipped))},
        "failed": failed,
        "skipped": skipped,
        "error": None,
        "cpu_seconds": time.perf_counter() - t0,
    }


def sweep(sets, workers):
    done = {r["seed_set"] for r in load_records() if r["stat"] == "suite_sweep"}
    todo = [k for k in sets if k not in done]
    print(f"sweep: {len(todo)} seed sets", flush=True)
    with ProcessPoolExecutor(workers) as pool, RECORDS.open("a") as fh:
        for rec in pool.map(_sweep, todo):
            fh.write(json.dumps(rec) + "\n")
            fh.flush()
            print(
                f"sweep set {rec['seed_set']}: {int(rec['values']['tests'])} tests, failed {rec['failed']}, "
                f"skipped {rec['skipped']}",
                flush=True,
            )


def load_records():
    if not RECORDS.exists():
        return []
    return [json.loads(ln) for ln in RECORDS.read_text().splitlines() if ln.strip()]


def _sets(text):
    out = []
    for part in text.split(","):
        a, _, b = part.partition("-")
        out += list(range(int(a), int(b or a) + 1))
    return out


def compute(names, sets, workers):
    done = {(r["stat"], r["seed_set"], r["injection"]) for r in load_records()}
    tasks = [(n, k, None) for k in sets for n in names]
    tasks += [(n, k, inj) for n in names for inj in E.REGISTRY[n].injections for k in INJECTION_SETS]
    tasks = [t for t in tasks if t not in done]
    tasks.sort(key=lambda t: (t[2] is not None, t[1], t[0]))
    RECORDS.parent.mkdir(parents=True, exist_ok=True)
    print(f"{len(tasks)} tasks, {len(done)} already recorded", flush=True)
    with ProcessPoolExecutor(workers) as pool, RECORDS.open("a") as fh:
        futs = {pool.submit(_run, *t): t for t in tasks}
        for k, fut in enumerate(as_completed(futs), 1):
            rec = fut.result()
            fh.write(json.dumps(rec) + "\n")
            fh.flush()
            bad = E.REGISTRY[rec["stat"]].failures(rec["values"]) if not rec["error"] else [rec["error"]]
            print(
                f"[{k}/{len(tasks)}] {rec['stat']} set {rec['seed_set']} {rec['injection'] or ''} "
                f"{rec['cpu_seconds']:.0f} s {'FAILS ' + '; '.join(bad) if bad else 'ok'}",
                flush=True,
            )


#: the largest probability a search of the tests may come up empty on a machine
MISS = 1e-6


def _wilson_lower(k, n, z=1.96):
    """Lower end of the Wilson score interval of a binomial proportion k/n."""
    if n == 0:
        return 0.0
    p = k / n
    return max(0.0, (p + z * z / (2 * n) - z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n))) / (1 + z * z / n))


def _fmt(x):
    return "nan" if not np.isfinite(x) else f"{x:.4g}"


def summary(records):
    """The RESULTS.md section: one table per statistic."""
    lines = [
        BEGIN,
        "",
        "## Ensemble tests: the distributions behind their thresholds",
        "",
        "Made by `python validation/ensemble_thresholds.py` (statistics defined in `tests/ensembles.py`; "
        "seed set k = the test's seeds + 1000 k). A seed's packing depends on the machine's BLAS kernel, so the "
        "spread over seed sets is the spread over machines. *margin* is the distance from the mean to the bound "
        "in σ; *beyond extremes* says whether every measured seed set satisfies the bound. Searches give the "
        "first seed of the set with the property the test needs (index from 0), the hit rate per seed "
        "(fraction of seeds scanned that had it) and the probability that all the test's seeds miss.",
        "",
    ]
    for name, stat in E.REGISTRY.items():
        base = [r for r in records if r["stat"] == name and r["injection"] is None]
        if not base:
            continue
        ok = [r for r in base if not r["error"]]
        sets = sorted(r["seed_set"] for r in base)
        cpu = np.mean([r["cpu_seconds"] for r in base])
        lines += [
            f"### `{name}` — `{stat.test}`",
            "",
            f"{len(base)} seed sets ({min(sets)} … {max(sets)}), {len(base) - len(ok)} failed to compute; "
            f"{cpu:.1f} s CPU per seed set.",
            "",
        ]
        for r in base:
            if r["error"]:
                lines.append(f"- seed set {r['seed_set']}: {r['error']}")
        keys = sorted({k for r in ok for k in r["values"]})
        lines += [
            "| quantity | mean | σ | min | 5% | 50% | 95% | max | bound | margin (σ) | beyond extremes |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
        ]
        rule_met = True
        bounds = {b.key: b for b in stat.bounds}
        for key in keys:
            x = np.array([r["values"][key] for r in ok if key in r["values"]])
            fin = x[np.isfinite(x)]
            m, s = (fin.mean(), fin.std(ddof=1)) if len(fin) > 1 else (math.nan, math.nan)
            q = np.percentile(fin, [5, 50, 95]) if len(fin) else [math.nan] * 3
            b = bounds.get(key)
            if b is None:
                bcol, marg, ext = "—", "—", "—"
            else:
                gap = min(m - b.lo, b.hi - m)
                marg = _fmt(gap / s) if s > 0 else "σ = 0"
                ext = "yes" if all(b.holds(v) for v in x) else f"**no** ({sum(not b.holds(v) for v in x)} of {len(x)})"
                rule_met &= bool(stat.search) or (ext == "yes" and (s == 0 or gap / s >= 3.5))
                bcol = (
                    f"≥ {b.lo:g}"
                    if math.isinf(b.hi)
                    else f"≤ {b.hi:g}"
                    if math.isinf(b.lo)
                    else f"[{b.lo:g}, {b.hi:g}]"
                )
                if stat.search:
                    marg = "—"
            lines.append(
                f"| {key} | {_fmt(m)} | {_fmt(s)} | {_fmt(fin.min() if len(fin) else math.nan)} | "
                f"{_fmt(q[0])} | {_fmt(q[1])} | {_fmt(q[2])} | {_fmt(fin.max() if len(fin) else math.nan)} | "
                f"{bcol} | {marg} | {ext} |"
            )
        if not stat.search:
            lines += [
                "",
                "Every bound ≥ 3.5 σ from the mean and beyond the measured extremes: "
                + ("**yes**." if rule_met else "**no**."),
            ]
        if stat.search:
            idx = np.array([r["values"]["first_hit"] for r in ok])
            hits = int(np.sum(idx >= 0))
            scanned = int(np.sum(np.where(idx >= 0, idx + 1, stat.search)))
            rate = hits / scanned
            lo = _wilson_lower(hits, scanned)
            miss = (1 - lo) ** stat.search if lo < 1 else 0.0
            need = math.ceil(math.log(MISS) / math.log(1 - lo)) if 0 < lo < 1 else 1
            lines += [
                "",
                f"Search over {stat.search} seeds: hit rate {rate:.3g} per seed ({hits} hits in {scanned} "
                f"seeds scanned; 95% lower bound {lo:.3g}), so P(no hit among {stat.search}) ≤ {miss:.2g}; "
                f"P < {MISS:g} needs {need} seeds — " + ("met." if stat.search >= need else "**not met**."),
            ]
        inj = [r for r in records if r["stat"] == name and r["injection"] is not None]
        for label in stat.injections:
            rs = [r for r in inj if r["injection"] == label]
            if rs:
                caught = [bool(r["error"]) or bool(stat.failures(r["values"])) for r in rs]
                detail = "; ".join(
                    f"set {r['seed_set']}: "
                    + (r["error"] or ", ".join(f"{k} = {_fmt(r['values'][k])}" for k in bounds if k in r["values"]))
                    for r in rs
                )
                lines += [
                    "",
                    f"Injected error *{label}*: the bounds fail on {sum(caught)} of {len(rs)} seed sets ({detail}).",
                ]
        lines.append("")
    sw = sorted((r for r in records if r["stat"] == "suite_sweep"), key=lambda r: r["seed_set"])
    if sw:
        bad = [r for r in sw if r["failed"]]
        lines += [
            "### The ensemble tests themselves on other seed sets",
            "",
            f"`python validation/ensemble_thresholds.py --sweep` runs `pytest -m ensemble --seed-set K` (less "
            f"the point-fit and smoke-report tests, whose statistics are above) for seed sets "
            f"{sw[0]['seed_set']} … {sw[-1]['seed_set']}: {len(sw) - len(bad)} of {len(sw)} seed sets pass "
            f"all {int(sw[0]['values']['tests'])} tests.",
        ]
        lines += [f"- seed set {r['seed_set']}: failed {', '.join(r['failed'])}" for r in bad]
        # a skip every seed set shares is the machine's (an optional package), not the seed set's
        common = set.intersection(*(set(r.get("skipped", [])) for r in sw))
        own = [(r["seed_set"], [s for s in r.get("skipped", []) if s not in common]) for r in sw]
        n_own = sum(len(s) for _, s in own)
        lines.append(
            "Skipped on every seed set (the machine's, not the seeds'): "
            f"{', '.join(sorted(common)) or 'none'}; "
            f"skipped on some seed sets only: {n_own}"
            + (" (" + "; ".join(f"set {k}: {', '.join(s)}" for k, s in own if s) + ")." if n_own else ".")
        )
        lines.append("")
    lines.append(END)
    return "\n".join(lines) + "\n"


def write_results(records):
    text = RESULTS.read_text() if RESULTS.exists() else ""
    new = summary(records)
    if BEGIN in text:
        a, b = text.index(BEGIN), text.index(END) + len(END) + 1
        # the region it replaces must be its own section: never overwrite text it did not write
        own = new.split("\n", 3)[2]  # the section's heading
        if text[a:b].count("\n## ") != new.count("\n## ") or own not in text[a:b]:
            raise SystemExit(f"{RESULTS}: the text between the {BEGIN} markers is not only this script's section")
        text = text[:a] + new + text[b:]
    else:
        text = text.rstrip("\n") + "\n\n" + new
    RESULTS.write_text(text)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--stats", default=",".join(E.REGISTRY), help="comma-separated statistic names")
    ap.add_argument("--sets", default="0-24", help="seed sets, e.g. 0-24 or 0,3,5-9")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--report-only", action="store_true")
    ap.add_argument("--sweep", action="store_true", help="run the ensemble tests themselves on --sets")
    a = ap.parse_args(argv)
    names = [n for n in a.stats.split(",") if n]
    unknown = set(names) - set(E.REGISTRY)
    if unknown:
        ap.error(f"unknown statistics {sorted(unknown)}; known: {sorted(E.REGISTRY)}")
    if a.sweep:
        sweep(_sets(a.sets), a.workers)
    elif not a.report_only:
        compute(names, _sets(a.sets), a.workers)
    write_results(load_records())
    print(f"wrote {RESULTS}")


if __name__ == "__main__":
    main()

"""Run the at-scale lengths part seed by seed down the pressure ladder, into the tier's cache.

``granresp validate --scale --part lengths`` runs one scene per (N, p), all realisations at once: at
N = 1.6e5 one pressure is hours of CPU, and a sitting that ends mid-ladder leaves packings at some
pressures of many seeds. This runs, for each seed in turn, the tier's own lengths scene
(:func:`granresp.validate.scale.lengths_scene`, one realisation, ``packings.seed`` set) at each
pressure in the order given (highest first), so the lower rung continues the cached one and every
finished seed is a whole realisation of every pressure; ``--bulk`` adds the bulk study's scenes of
the same packings (:func:`granresp.validate.length_scales.run_lengths`) for the seeds that study
has. The cache keys are the tier's (a packing's key depends on its seed, not on the scene that made
it), so ``granresp validate --scale`` afterwards reads them.

Each scene of a (seed, p) appends one JSON line to ``LOG``: CPU seconds per stage kind (``RunResult.cpu``,
exclusive process time), wall seconds, and what was executed — the measured cost beside the
planner's prediction. Several processes may share a cache and a log: give each its own ``--stride``
offset (``--first k --stride 2``). ``--summary`` runs nothing: it prints the log's measured CPU beside the
cost model's prediction (``granresp.workflow.costs.estimate``). ``--peek`` runs nothing either: it runs the
tier's lengths analysis (:func:`granresp.validate.scale_analysis.analyse_lengths`: the table, every
box test and exponent claim) on the seeds cached so far at each (N, p) of ``--sizes`` × ``--pressures``
— a partial ensemble, for a look between sittings; the tier's own verdicts need all its realisations.
``--records DIR`` keeps each finished seed's record (:mod:`granresp.validate.records`) in the repository,
so that an ensemble outlives the machine; ``--section OUT`` writes the report section of two sizes from
the records alone (:mod:`granresp.validate.records_report`); ``--rekey`` carries them across an edit
that changed their code version but not what they hold (:func:`granresp.validate.records.rekey_records`).

    NUMBA_NUM_THREADS=1 python validation/scale_chain.py --n 160000 --pressures 1e-2 1e-3 1e-4 \\
        --seeds 20 --first 0 --stride 2 --log chain.jsonl --bulk
"""

from __future__ import annotations

import argparse
import json
import time
from collections import defaultdict
from pathlib import Path

import numpy as np

from granresp.validate.bulk import BULK_MODES
from granresp.validate.length_scales import bulk_scenes
from granresp.validate.records import seed_scene
from granresp.validate.scale import SCALE_MODES, default_cache, lengths_scene
from granresp.workflow.planner import plan
from granresp.workflow.runner import run_scene


def seed_scenes(folder, cache, n, p, seed, bulk=False):
    """``[(what, scene)]`` at (n, p) for seed ``seed``: the tier's lengths scene and, with ``bulk``, the bulk
    study's two scenes (``granresp validate --lengths``: spectra, compliance, dipoles; the dipoles without
    prestress) where the study has that seed."""
    M = SCALE_MODES["scale"]
    out = [("lengths", seed_scene(lengths_scene(folder, cache, n, p, 1, M.correlation_bins, n == M.n_mid), seed))]
    B = BULK_MODES["lengths"]
    reals = {(m, q): r for m, qs, r in B.sizes for q in qs}.get((n, p), 0)
    if bulk and seed < reals:
        sc, sb = bulk_scenes(B, folder / "bulk", cache, n, p, 1)
        out += [("bulk", seed_scene(sc, seed)), ("bulk_bare", seed_scene(sb, seed))]
    return out


def predicted(n, pressures, factor):
    """``{(p, scene): {stage kind: CPU s}}``: the cost model's prediction for one seed run down ``pressures``
    (the rungs shared as the run shares them; a bulk scene's packing is the lengths scene's)."""
    from granresp.workflow.costs import estimate

    done, out = set(), {}
    for p in pressures:
        for what, sc in seed_scenes(Path("/nonexistent/out"), Path("/nonexistent/cache"), n, p, 0, bulk=True):
            E = estimate(plan(sc), None, factor=factor, done=done if what == "lengths" else set())
            by = defaultdict(float)
            for name, st in E.stages.items():
                kind = name.split("/")[-1].split(":")[0]
                if what == "lengths" or kind != "packing":
                    by[kind] += st.cpu
            out[(p, what)] = dict(by)
    return out


def summary(log, n, pressures) -> str:
    """Measured CPU (min–max over seeds, the packing stage and the scene) beside the cost model's, at the
    reference machine's speed (factor 1) and at this machine's calibration."""
    from granresp.workflow.costs import calibration

    recs = [r for r in _log(log) if r["n"] == n]
    f = calibration()
    ref = predicted(n, pressures, 1.0)
    lines = [
        f"N = {n}: measured CPU s (min–max over seeds) against the cost model (reference machine; x {f:.2f} for "
        "this machine's calibration)",
        f"{'p':>7} {'scene':<10} {'seeds':>5} {'packing':>15} {'pred.':>7} {'scene total':>15} {'pred.':>7}",
    ]
    for p in pressures:
        for what in ("lengths", "bulk", "bulk_bare"):
            rs = [r for r in recs if r["p"] == p and r.get("scene", "lengths") == what]
            if not rs:
                continue
            pk = [r["cpu"].get("packing", 0.0) for r in rs]
            tot = [sum(v for k, v in r["cpu"].items() if k != "plot") for r in rs]
            pr = ref[(p, what)]
            lines.append(
                f"{p:7.0e} {what:<10} {len(rs):5d} {min(pk):7.0f}–{max(pk):<7.0f} {pr.get('packing', 0.0):7.0f} "
                f"{min(tot):7.0f}–{max(tot):<7.0f} {sum(v for k, v in pr.items() if k != 'plot'):7.0f}"
            )
    return "\n".join(lines)


def stage_summary(store, n, pressures, seeds) -> str:
    """Each stage kind's CPU in the records of ``store`` (median and min–max over seeds) beside the cost
    model's prediction (reference machine, factor 1) and their ratio, at (n, p) for each p: the records
    carry the CPU of the stages their scene ran (a bulk record, its two scenes' summed; a scene whose
    packing an earlier sitting jammed is left out of the packing's row)."""
    from granresp.validate.records import get_bulk_record, get_record

    ref = predicted(n, pressures, 1.0)
    lines = [
        f"N = {n}: CPU s of each stage in the records (median, min–max over seeds) against the cost model "
        "(reference machine, factor 1)",
        f"{'p':>7} {'record':<8} {'stage':<18} {'seeds':>5} {'median':>8} {'min–max':>15} {'pred.':>7} {'ratio':>6}",
    ]
    for p in pressures:
        got = {"lengths": [], "bulk": []}
        for seed in seeds:
            sc = dict(seed_scenes(Path("/nonexistent/out"), Path("/nonexistent/cache"), n, p, seed, bulk=True))
            r = get_record(store, plan(sc["lengths"]))
            if r is not None:
                got["lengths"].append(r.get("cost", {}))
            if "bulk" in sc:
                r = get_bulk_record(store, plan(sc["bulk"]), plan(sc["bulk_bare"]))
                if r is not None:
                    got["bulk"].append(r.get("cost", {}))
        pred = {"lengths": ref[(p, "lengths")], "bulk": defaultdict(float)}
        for what in ("bulk", "bulk_bare"):
            for k, v in ref[(p, what)].items():
                pred["bulk"][k] += v
        for what, costs in got.items():
            for kind, pr in sorted(pred[what].items(), key=lambda kv: -kv[1]):
                xs = [c[kind] for c in costs if kind in c]
                if not xs or kind == "plot" or max(max(xs), pr) < 1.0:
                    continue
                med = float(np.median(xs))
                lines.append(
                    f"{p:7.0e} {what:<8} {kind:<18} {len(xs):5d} {med:8.1f} {min(xs):7.1f}–{max(xs):<7.1f} "
                    f"{pr:7.1f} {pr / med:6.2f}"
                )
    return "\n".join(lines)


def log_costs(log) -> dict:
    """``{(n, p, seed, scene): {stage kind: CPU s}}`` of the chain's JSON-lines log (the last line of each wins)."""
    if log is None or not Path(log).exists():
        return {}
    return {(r["n"], r["p"], r["seed"], r.get("scene", "lengths")): r["cpu"] for r in _log(log)}


def _log(log) -> list:
    """The log's lines of scenes that computed something (a rerun of a cached scene logs an empty line)."""
    recs = [json.loads(line) for line in Path(log).read_text().splitlines() if line.strip()]
    return [r for r in recs if r.get("executed")]


def seed_data(cache, n, p, seeds, records=None, export=False, costs=None) -> tuple:
    """``(ensemble, sources)``: the lengths data of the seeds at (n, p) that a record in ``records`` or the
    stage cache holds, merged in seed order (:func:`granresp.validate.records.merge_records`; None if none),
    and ``{seed: "record" | "cache"}``. ``export``: write the record of each seed read from the cache into
    ``records`` (with its CPU from ``costs``, :func:`log_costs`)."""
    from granresp.validate.records import get_record, make_record, merge_records, put_record

    per, src = [], {}
    for seed in seeds:
        (_, sc), *_ = seed_scenes(Path("/nonexistent/out"), cache, n, p, seed)
        P = plan(sc)
        r = get_record(records, P) if records is not None else None
        if r is not None:
            src[seed] = "record"
        else:
            try:
                r = make_record(P, (costs or {}).get((n, p, seed, "lengths")))
            except RuntimeError:  # a stage of this seed is not cached
                continue
            src[seed] = "cache"
            if export:
                put_record(records, P, r)
        per.append(r)
    return (merge_records(per) if per else None), src


def peek(cache, sizes, pressures, seeds, n_bootstrap, records=None) -> str:
    """The lengths table and claims of the seeds recorded or cached so far (:func:`seed_data`), as text."""
    from granresp.validate.scale_analysis import analyse_lengths

    data, srcs = {}, {}
    for n in sizes:
        for p in pressures:
            e, srcs[(n, p)] = seed_data(cache, n, p, seeds, records)
            if e is not None:
                data[(n, p)] = e
    if not data:
        return f"nothing recorded in {records} or cached in {cache} for N = {list(sizes)}, p = {list(pressures)}"
    claims, table, _, _ = analyse_lengths(SCALE_MODES["scale"], data, n_bootstrap)

    def seeds_of(s):
        ks = sorted(s)
        return f"{len(ks)} (seeds {', '.join(map(str, ks))}; {sum(v == 'record' for v in s.values())} from records)"

    lines = ["realisations: " + "; ".join(f"N = {n}, p = {p:.0e}: {seeds_of(srcs[(n, p)])}" for (n, p) in data)]
    lines += ["", *table, ""]
    for c in claims:
        v = f"{c.value:.4g} [{c.ci[0]:.4g}, {c.ci[1]:.4g}]" if np.isfinite(c.value) else "no value"
        lines.append(f"- {c.key}: {v}; box_limited = {c.box_limited}; {c.verdict} ({c.why}) — {c.used}")
    return "\n".join(lines)


def is_recorded(store, what, scenes) -> bool:
    """Whether ``store`` holds the record of scene ``what`` of a seed's ``scenes`` (the bulk pair's, for either
    bulk scene)."""
    from granresp.validate.records import get_bulk_record, get_record

    if what == "lengths":
        return get_record(store, plan(scenes["lengths"])) is not None
    return get_bulk_record(store, plan(scenes["bulk"]), plan(scenes["bulk_bare"])) is not None


def write_record(store, what, sc, plans, cpu) -> None:
    """Record the scene ``sc`` just run: a lengths record, or (once both bulk scenes of the seed ran, their
    plans kept in ``plans``) a bulk record with the two scenes' CPU summed."""
    from granresp.validate.records import make_bulk_record, make_record, put_bulk_record, put_record

    P = plan(sc)
    if what == "lengths":
        put_record(store, P, make_record(P, cpu))
        return
    plans[what] = (P, cpu)
    if what == "bulk_bare" and "bulk" in plans:
        (Pm, cm), (Pb, cb) = plans["bulk"], plans["bulk_bare"]
        cost = {k: cm.get(k, 0.0) + cb.get(k, 0.0) for k in {*cm, *cb}}
        put_bulk_record(store, Pm, Pb, make_bulk_record(Pm, Pb, cost))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, required=True)
    ap.add_argument(
        "--pressures",
        type=float,
        nargs="+",
        required=True,
        help="in this order (a lower rung continues a cached higher one: give the higher first)",
    )
    ap.add_argument("--seeds", type=int, default=20)
    ap.add_argument("--first", type=int, default=0)
    ap.add_argument("--stride", type=int, default=1)
    ap.add_argument("--cache", type=Path, default=None, help="default: the tier's (granresp.validate.scale)")
    ap.add_argument("--out", type=Path, default=Path("scale-chain"))
    ap.add_argument("--log", type=Path, default=None, help="JSON lines, appended (a run needs it)")
    ap.add_argument("--bulk", action="store_true", help="also the bulk study's scenes (granresp validate --lengths)")
    ap.add_argument(
        "--summary",
        action="store_true",
        help="run nothing: LOG's measured CPU (and with --records, each stage's in the records) beside the prediction",
    )
    ap.add_argument("--peek", action="store_true", help="run nothing: the lengths analysis of the seeds cached so far")
    ap.add_argument("--sizes", type=int, nargs="+", default=None, help="--peek: these N (default: --n)")
    ap.add_argument("--bootstrap", type=int, default=400, help="--peek: bootstrap resamples (the tier's)")
    ap.add_argument(
        "--records",
        type=Path,
        default=None,
        help="a record store (granresp.validate.records): the run writes each finished seed's record there; "
        "--peek reads records first, then the cache",
    )
    ap.add_argument(
        "--export",
        action="store_true",
        help="run nothing: write the records of the seeds cached at --sizes x --pressures into --records",
    )
    ap.add_argument(
        "--section",
        type=Path,
        default=None,
        help="run nothing: write the report section of --sizes (two N) x --pressures from --records into this "
        "report folder (granresp.validate.records_report)",
    )
    ap.add_argument(
        "--partial",
        action="store_true",
        help="--section: also the (N, p) not yet recorded for every realisation (a look; the section says so)",
    )
    ap.add_argument(
        "--rekey",
        nargs=2,
        metavar=("LENGTHS_VERSION", "BULK_VERSION"),
        default=None,
        help="run nothing: move the records of --sizes x --pressures x seeds kept under these code versions to the "
        "current ones, each recomputed from the cache where it is there and checked equal "
        "(granresp.validate.records.rekey_records)",
    )
    a = ap.parse_args(argv)
    if (a.export or a.section or a.rekey) and a.records is None:
        ap.error("--export, --section and --rekey need --records DIR")
    if a.rekey is not None:
        from granresp.validate.records import BULK_KIND, KIND, rekey_records

        for n in a.sizes or [a.n]:
            for p in a.pressures:
                sets = {KIND: [], BULK_KIND: []}
                for seed in range(a.first, a.seeds, a.stride):
                    sc = dict(seed_scenes(a.out, a.cache or default_cache(), n, p, seed, bulk=True))
                    sets[KIND].append([plan(sc["lengths"])])
                    if "bulk" in sc:
                        sets[BULK_KIND].append([plan(sc["bulk"]), plan(sc["bulk_bare"])])
                for kind, old in zip((KIND, BULK_KIND), a.rekey):
                    got = rekey_records(a.records, kind, sets[kind], old)
                    print(f"N = {n}, p = {p:.0e}, {kind}: {got}", flush=True)
        return 0
    if a.section is not None:
        from granresp.validate.records_report import records_section

        path = records_section(
            a.records, a.section, tuple(a.sizes or (40000, a.n)), tuple(a.pressures), a.bootstrap, partial=a.partial
        )
        print(path)
        return 0
    seeds = range(a.first, a.seeds, a.stride)
    if a.export:
        costs = log_costs(a.log)
        for n in a.sizes or [a.n]:
            for p in a.pressures:
                _, src = seed_data(a.cache or default_cache(), n, p, seeds, a.records, export=True, costs=costs)
                new = sorted(k for k, v in src.items() if v == "cache")
                print(f"N = {n}, p = {p:.0e}: {len(src) - len(new)} recorded before, {len(new)} written {new}")
        return 0
    if a.peek:
        print(peek(a.cache or default_cache(), a.sizes or [a.n], a.pressures, seeds, a.bootstrap, a.records))
        return 0
    if a.summary:
        if a.log is None and a.records is None:
            ap.error("--summary reads --log FILE (the run's log) or --records DIR (the CPU of each stage they carry)")
        for n in a.sizes or [a.n]:
            if a.log is not None:
                print(summary(a.log, n, a.pressures))
            if a.records is not None:
                print(stage_summary(a.records, n, a.pressures, seeds))
        return 0
    if a.log is None:
        ap.error("a run needs --log FILE")
    cache = a.cache or default_cache()
    for seed in seeds:
        for p in a.pressures:
            plans = {}
            scenes = seed_scenes(a.out / f"N{a.n}-p{p:.0e}-s{seed}", cache, a.n, p, seed, a.bulk)
            for what, sc in scenes:
                # a scene recorded in an earlier sitting is not run again (a lower rung still jams the
                # packings it continues, as its plan asks)
                if a.records is not None and is_recorded(a.records, what, dict(scenes)):
                    print(json.dumps(dict(n=a.n, p=p, seed=seed, scene=what, recorded=True)), flush=True)
                    continue
                t = time.time()
                R = run_scene(sc, workers=1, quiet=True)
                by = defaultdict(float)
                for name, cpu in R.cpu.items():
                    by[name.split("/")[-1].split(":")[0]] += cpu
                rec = dict(n=a.n, p=p, seed=seed, scene=what, wall=round(time.time() - t, 1))
                rec["cpu"] = {k: round(v, 1) for k, v in by.items()}
                rec["executed"] = sorted({name.split("/")[-1] for name, _ in R.executed})
                with open(a.log, "a") as f:
                    f.write(json.dumps(rec) + "\n")
                if a.records is not None:
                    write_record(a.records, what, sc, plans, rec["cpu"])
                print(json.dumps(rec), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

"""The largest size of the length scales from records alone: its rows, its box tests, its section.

The at-scale tier (:mod:`granresp.validate.scale`) and the bulk study
(:mod:`granresp.validate.length_scales`) rebuild their sections from one stage cache, which lives on
one machine. At N = 1.6e5 the ensemble takes more sittings than a machine lasts, so its realisations
are kept as records (:mod:`granresp.validate.records`) in the repository. This reads the records of
two sizes (default N = 4e4 and 1.6e5 at p = 1e-2 … 1e-4) and runs on them the tier's own analyses —
:func:`granresp.validate.scale_analysis.analyse_lengths` (inflation ℓ* and plateau, dipole ℓ_c
periodic, clamped and without prestress) and :func:`granresp.validate.bulk.analyse_bulk` (ω*,
ℓ_L, ℓ_T, the compliance crossovers, the bulk dipoles) — so each length at the larger N is
box-tested against the smaller (:mod:`granresp.validate.box`) and its exponent on Δz fitted over
the box-free pressures only. The larger size's exponent rows are read as the lengths section reads
its own (:func:`granresp.validate.length_scales.length_rows`, :func:`answer_sentence`): the
section's opening sentence follows from their ``verdict`` and ``box_limited`` fields alone.

Box tests between the first two sizes of a run carry no size suffix
(:func:`granresp.validate.box.length_statuses`); here they are named with the larger N
(``scale_lstar_box_p1e-04_N160000``), as the full tier names them, so the two never collide. An
(N, p) with fewer records than its ensemble's realisations is left out and listed as pending; with
``partial`` it is analysed on those it has (two at least), and the section says its rows are what
those realisations give, not the tier's verdicts.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from .bulk import BULK_MODES, analyse_bulk
from .length_scales import _table, answer_sentence, bulk_scenes, length_rows
from .records import merge_records, recorded, recorded_bulk
from .report import _claim_row, write_claims
from .scale import SCALE_MODES, default_cache, lengths_scene
from .scale_analysis import analyse_lengths
from .scale_report import _claim_rows, splice

BEGIN, END = "<!-- records-lengths:begin -->", "<!-- records-lengths:end -->"


def records_data(
    store, sizes=(40000, 160000), pressures=(1e-2, 1e-3, 1e-4), mode="scale", bulk_mode="lengths"
) -> tuple:
    """``(lengths, bulk, counts)`` of the records in ``store``: ``{(N, p): merged data}`` of the tier's lengths
    and of the bulk study (:func:`granresp.validate.records.merge_records`), and ``counts[(part, N, p)] =
    (recorded, wanted)``. Seeds are the ensembles' (0 … realisations − 1); an (N, p) without any record is
    left out. ``mode``, ``bulk_mode``: of :data:`~granresp.validate.scale.SCALE_MODES` and
    :data:`~granresp.validate.bulk.BULK_MODES` (their realisations and parameters)."""
    M, B = SCALE_MODES[mode], BULK_MODES[bulk_mode]
    reals = {(n, p): r for n, ps, r in B.sizes for p in ps}
    where, cache = Path("/nonexistent/records"), default_cache()  # planning only: no scene runs
    L, K, counts = {}, {}, {}
    for n in sizes:
        for p in pressures:
            one = lengths_scene(where, cache, n, p, 1, M.correlation_bins, False)
            got, _ = recorded(store, one, range(M.realisations))
            counts[("lengths", n, p)] = (len(got), M.realisations)
            if got:
                L[(n, p)] = merge_records(got)
            r = reals.get((n, p), 0)
            if r:
                got, _ = recorded_bulk(store, *bulk_scenes(B, where, cache, n, p, 1), range(r))
                counts[("bulk", n, p)] = (len(got), r)
                if got:
                    K[(n, p)] = merge_records(got)
    return L, K, counts


def _named(claims, n_big) -> list:
    """The claims with the first pair's box tests named by the larger N, as the full tier names them."""
    return [
        replace(c, key=f"{c.key}_N{n_big}") if "_box_p" in c.key and "_N" not in c.key.split("_box_p")[1] else c
        for c in claims
    ]


def records_section(
    store, out, sizes=(40000, 160000), pressures=(1e-2, 1e-3, 1e-4), n_bootstrap=None, mode="scale",
    bulk_mode="lengths", partial=False,
) -> Path:  # fmt: skip
    """Write ``out/records_lengths/SECTION.md`` and ``claims.json`` from the records in ``store``, splice the
    section into ``out/REPORT.md`` (after the lengths section); returns its path.

    Parameters
    ----------
    store : path
        The record store (e.g. ``validation/data/scale_records``).
    out : path
        The report folder.
    sizes, pressures : tuple
        The two N (smaller first) and the pressures (``E* <R>``).
    n_bootstrap : int, optional
        Bootstrap resamples (default: the tier's).
    mode, bulk_mode : str
        The tier's and the bulk study's modes (``"smoke"``, ``"smoke"``: the test suite's).
    partial : bool
        Also analyse the (N, p) whose records are not yet all there (at least two realisations: a
        bootstrap over one has no spread), for a look between sittings; the section says so. By
        default an incomplete (N, p) is left out and listed as pending.
    """
    if len(sizes) != 2 or sizes[0] >= sizes[1]:
        raise ValueError(f"records_section needs two sizes, the smaller first; got {sizes}")
    M, BM = SCALE_MODES[mode], BULK_MODES[bulk_mode]
    B = int(n_bootstrap or M.n_bootstrap)
    L, K, counts = records_data(store, sizes, pressures, mode, bulk_mode)

    def enough(part, n, p):
        k, r = counts[(part, n, p)]
        return k >= (min(2, r) if partial else r)

    L = {q: e for q, e in L.items() if enough("lengths", *q)}
    K = {q: e for q, e in K.items() if enough("bulk", *q)}
    big = sizes[1]
    if not any(n == big for n, _ in L):
        need = "two realisations" if partial else "every realisation"
        raise ValueError(f"no (N = {big}, p) has {need} recorded in {store}: nothing to report")
    sc_claims, sc_table, _, _ = analyse_lengths(M, L, B)
    bk_claims, bk_table, _, _ = analyse_bulk(K, min(B, BM.n_bootstrap)) if K else ([], [], {}, {})
    sc_claims, bk_claims = _named(sc_claims, big), _named(bk_claims, big)
    claims = sc_claims + bk_claims
    at = f"_N{big}"
    src = f"records in `{store}`"
    rows = length_rows(
        [c for c in bk_claims if c.key.endswith(at) and "_exp_N" in c.key],
        [_claim_row(c) for c in sc_claims if c.key.endswith(at)],
        src,
    )
    used = {("lengths", *q) for q in L} | {("bulk", *q) for q in K}
    pending = [
        f"{part} N = {n}, p = {p:.0e}: {k} of {r} realisations recorded"
        + ("" if (part, n, p) in used else " (not analysed)")
        for (part, n, p), (k, r) in sorted(counts.items())
        if k < r
    ]
    cpu = _cpu(L, K)
    folder = Path(out) / "records_lengths"
    folder.mkdir(parents=True, exist_ok=True)
    sizes_s = "; ".join(
        f"{part} N = {n}, p = {p:.0e}: {k}" for (part, n, p), (k, _) in sorted(counts.items()) if k
    )  # fmt: skip
    pressures_s = " ".join(f"{p:.0e}" for p in pressures)
    command = (
        f"python validation/scale_chain.py --n {big} --sizes {sizes[0]} {big} --pressures {pressures_s} "
        f"--bootstrap {B} --section {out} --records {store}" + (" --partial" if partial else "")
    )
    text = "\n".join(
        [
            BEGIN,
            f"## Length scales at N = {big} against N = {sizes[0]} (from records)",
            "",
            f"Generated by `{command}` from the per-seed "
            f"records there (granresp.validate.records: each realisation's lengths data, computed in whichever "
            f"sitting it finished, keyed by its stages' cache keys), not from one cache. Realisations: {sizes_s}. "
            "Hertz, fixed square cell; the tier's lengths scene (inflation, three dipole loads) and the bulk "
            "study's scenes (KPM spectrum, compliance, 64 dipoles per packing with and without prestress). Units: "
            "lengths in mean diameters <d>, ω* in √(k̄/m̄), pressures and moduli in E* <R>. Every length at "
            f"N = {big} is box-tested against N = {sizes[0]} at the same p, and its exponent on Δz is fitted over "
            "box-free pressures only, with a 95% bootstrap interval over realisations."
            + (
                " **Partial ensembles** (`--partial`): some (N, p) below have fewer realisations than the tier's "
                "(see Pending); their rows are what those realisations give, not the tier's verdicts."
                if partial and pending
                else ""
            ),
            "",
            f"At N = {big}: " + answer_sentence(rows),
            "",
            f"### Every length exponent at N = {big}",
            "",
            *_table(rows),
            "",
            "### Local lengths per (N, p) (the at-scale tier's analysis)",
            "",
            *sc_table,
            "",
            *(["### Bulk lengths per (N, p) (the bulk study's analysis)", "", *bk_table, ""] if bk_table else []),
            f"### Box tests at N = {big}",
            "",
            *_claim_rows([c for c in claims if "_box_p" in c.key and c.key.endswith(at)], start=1),
            "",
            "### CPU per realisation (measured, from the records)",
            "",
            "CPU seconds of each realisation's scenes as the run that computed it logged them (records written "
            "by `granresp validate` carry none; a realisation some of whose stages an earlier sitting computed "
            "is left out). A lower pressure's packing continues the higher one's: its CPU is the continuation's.",
            "",
            "| part | N | p | realisations with a cost | CPU s, mean (min–max) |",
            "|---|---|---|---|---|",
            *cpu,
            "",
            *(["### Pending (records still to compute)", "", *[f"- {p}" for p in pending], ""] if pending else []),
            END,
        ]
    )
    (folder / "SECTION.md").write_text(text)
    write_claims(folder / "claims.json", claims)
    _splice_after_lengths(Path(out) / "REPORT.md", text)
    return folder / "SECTION.md"


def _cpu(L, K) -> list:
    rows = []
    for part, D in (("lengths", L), ("bulk", K)):
        for (n, p), e in sorted(D.items()):
            costs = [c for c in e.get("costs", []) if c]
            # a scene some of whose stages an earlier sitting computed logs only the rest: left out
            kinds = {k for c in costs for k in c if k != "plot"}
            tot = [sum(v for k, v in c.items() if k != "plot") for c in costs if kinds <= set(c)]
            if tot:
                rows.append(
                    f"| {part} | {n} | {p:.0e} | {len(tot)} | {np.mean(tot):.0f} ({min(tot):.0f}–{max(tot):.0f}) |"
                )
    return rows


def _splice_after_lengths(report: Path, text: str) -> None:
    """Put the section between its markers, else right after the lengths section, else before '## Reproduce'."""
    if not report.exists():
        return
    old = report.read_text()
    end = "<!-- lengths:end -->"
    if BEGIN not in old and end in old:
        i = old.index(end) + len(end)
        report.write_text(old[:i] + "\n\n" + text + old[i:])
        return
    splice(report, text, BEGIN, END)

"""``granresp validate --lengths``: the report's section "Length scales near jamming".

Every length the project measures, with its box test, its exponent on Δz over box-free pressures
with a 95% interval, and its verdict, side by side:

* the bulk lengths of :mod:`granresp.validate.bulk` — ω*, ℓ_L = c_L/ω*, ℓ_T = c_T/ω*, the transverse
  and longitudinal compliance crossovers, the dipole ℓ_c with its periodic images divided out —
  computed here, as scenes in the at-scale tier's cache (:func:`granresp.validate.scale.default_cache`,
  outside the repository, so a later sitting resumes);
* the local lengths of the at-scale tier (inflation ℓ*, its plateau, the dipole ℓ_c periodic, clamped
  and without prestress, the rim length): read from the tier's ``OUT/scale/claims.json`` as that tier
  last wrote it, with its date (this command does not recompute them: ``granresp validate --scale``
  does).

The opening sentence follows from the rows' fields alone (:func:`answer_sentence`): which rows
support Δz^-1 (the paper; Silbert et al.'s ℓ_L; Goodrich, Ellenbroek & Liu 2013's rigidity length of
boundaries), which Δz^-1/2 (Lerner et al.; Silbert et al.'s ℓ_T), which admit both, which exclude
both, and which rest on the box. Written to ``OUT/lengths/`` (``SECTION.md``, ``claims.json``,
``figures/``) and spliced into ``OUT/REPORT.md`` between its markers. Units: lengths in mean
diameters <d>, ω* in √(k̄/m̄) (mean contact stiffness over mean mass), pressures in E* <R>.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from ..workflow.cache import Cache
from .bulk import BULK_MODES, analyse_bulk, bulk_bare_observables, bulk_data, bulk_observables
from .records import merge_records, recorded_bulk, write_bulk_records
from .report import _c, _ci, _f, write_claims
from .runner import Runner
from .scale import default_cache, ensemble_scene
from .scale_report import _claim_rows, record_run, splice
from .statistics import ANCHOR_REFERENCES

__all__ = ["run_lengths", "write_section", "answer_sentence", "length_rows", "BEGIN", "END"]

BEGIN, END = "<!-- lengths:begin -->", "<!-- lengths:end -->"

#: the at-scale tier's length rows (key stem -> where the length is measured)
LOCAL = {
    "lstar": "inflation, clamped disk",
    "plateau": "inflation, clamped disk (goes as a length²)",
    "dipole": "dipole, periodic (images not divided out)",
    "dipole_clamped": "dipole, clamped disk",
    "dipole_bare": "dipole, periodic, no prestress",
}
BULK_WHERE = {
    "omega_star": "spectrum, periodic (KPM)",
    "ell_L": "spectrum + long-wave modulus, periodic",
    "ell_T": "spectrum + long-wave modulus, periodic",
    "cross_T": "wave force, periodic",
    "cross_L": "wave force, periodic",
    "dipole_images": "64 dipoles, periodic, images divided out",
    "dipole_bare_images": "64 dipoles, periodic, images divided out, no prestress",
}

#: the two exponents every length row is read against (ω*: its own anchors, see bulk.BULK)
ONE, HALF = -1.0, -0.5


class _Row:
    """A row of the lengths table read from a Claim or a claims.json dict (the same fields)."""

    def __init__(
        self, key, what, where, source, value, ci, anchors, excludes, box_limited, verdict, why, used, power=1
    ):
        self.key, self.what, self.where, self.source, self.power = key, what, where, source, power
        self.value, self.ci, self.anchors, self.excludes = value, ci, anchors, excludes
        self.box_limited, self.verdict, self.why, self.used = box_limited, verdict, why, used

    @classmethod
    def of_claim(cls, c, where, source):
        return cls(
            c.key,
            c.what,
            where,
            source,
            c.value,
            c.ci,
            c.criterion.anchors(),
            c.excludes,
            c.box_limited,
            c.verdict,
            c.why,
            c.used,
        )

    @classmethod
    def of_json(cls, d, where, source, power=1):
        nan = float("nan")
        ci = tuple(nan if x is None else float(x) for x in (d["ci"] or (None, None)))
        anchors = {**({"paper": d["accepted"][0]} if d.get("accepted") else {}), **d.get("alternatives", {})}
        value = nan if d["value"] is None else float(d["value"])
        return cls(
            d["key"],
            d["what"],
            where,
            source,
            value,
            ci,
            anchors,
            d.get("excludes", []),
            bool(d["box_limited"]),
            d["verdict"],
            d["why"],
            d["used"],
            power,
        )

    def admits(self, x) -> bool:
        """Whether the 95% interval admits the length exponent ``x`` (``power x`` for a length to that power)."""
        x = self.power * x
        lo, hi = self.ci
        return bool(np.isfinite(lo) and np.isfinite(hi) and lo <= x <= hi)

    @property
    def fitted(self) -> bool:
        return not self.box_limited and np.isfinite(self.value) and np.all(np.isfinite(self.ci))


def length_rows(bulk_claims, scale_claims, scale_source) -> list:
    """The rows of the lengths table: every exponent row, bulk first, then the at-scale tier's."""
    rows = []
    for c in bulk_claims:
        stem = c.key.removeprefix("bulk_").rsplit("_exp_N", 1)
        if len(stem) == 2:
            rows.append(_Row.of_claim(c, BULK_WHERE[stem[0]], "this section"))
    by = {d["key"]: d for d in scale_claims}
    for key, d in sorted(by.items()):
        stem = key.removeprefix("scale_").rsplit("_exp_N", 1)
        if len(stem) == 2 and stem[0] in LOCAL:
            rows.append(_Row.of_json(d, LOCAL[stem[0]], scale_source, power=2 if stem[0] == "plateau" else 1))
    if "scale_rim_exp" in by:
        rows.append(_Row.of_json(by["scale_rim_exp"], "clamped point fits at three clamp radii", scale_source))
    return rows


def _name(r) -> str:
    return r.what.split(" ~ ")[0]


#: the rows measured about a clamp (boundaries, Goodrich, Ellenbroek & Liu 2013); the others periodic
CLAMPED = ("scale_lstar_", "scale_plateau_", "scale_dipole_clamped_", "scale_rim_")


def _group(r) -> str:
    """``"bulk"`` (this section's lengths), ``"clamp"`` (measured about a clamp), or ``"cell"`` (the tier's others)."""
    if r.key.startswith("bulk_"):
        return "bulk"
    return "clamp" if r.key.startswith(CLAMPED) else "cell"


def answer_sentence(rows) -> str:
    """What the rows answer, from their fields only: which exponent each fitted length supports.

    A length row "supports Δz^-1" when its 95% interval admits −1 and excludes −1/2 and 0 (a length
    that does not diverge), and the other way round; a row that admits both, neither, or 0 says so; a
    row resting on the box (or without a number) decides nothing. ω* is read against its own anchors
    (1 against 3/2)."""
    lengths = [r for r in rows if not r.key.startswith("bulk_omega_star")]
    fit = [r for r in lengths if r.fitted]
    box = [r for r in lengths if r.box_limited]
    none = [r for r in lengths if not r.fitted and not r.box_limited]
    flat = [r for r in fit if r.admits(0.0)]  # its interval admits a length that does not diverge
    grows = [r for r in fit if not r.admits(0.0)]
    one = [r for r in grows if r.admits(ONE) and not r.admits(HALF)]
    half = [r for r in grows if r.admits(HALF) and not r.admits(ONE)]
    both = [r for r in grows if r.admits(ONE) and r.admits(HALF)]
    neither = [r for r in grows if not r.admits(ONE) and not r.admits(HALF)]
    names = lambda rs: "; ".join(f"{_name(r)} at N = {r.key.rsplit('_N', 1)[-1]}" for r in rs)  # noqa: E731
    s = [f"Of {len(lengths)} length exponents, {len(fit)} are fitted over box-free pressures"]
    for rs, words in (
        (one, "support Δz^-1 (the paper's ℓ*; Silbert et al.'s ℓ_L)"),
        (half, "support Δz^-1/2 (Lerner et al.; Silbert et al.'s ℓ_T)"),
        (both, "admit both"),
        (neither, "exclude both"),
        (flat, "admit a length that does not diverge (exponent 0)"),
    ):
        if rs:
            s.append(f"{len(rs)} {words}: {names(rs)}")
    if box:
        s.append(f"{len(box)} rest on lengths set by the box and decide nothing")
    if none:
        s.append(f"{len(none)} have no number")
    text = "; ".join(s) + "."
    said = []
    for group, words in (("bulk", "the bulk rows"), ("clamp", "the rows measured about a clamp")):
        g_one = [r for r in one if _group(r) == group]
        g_half = [r for r in half if _group(r) == group]
        if g_one or g_half:
            said.append(
                f"{words} support "
                + " and ".join(x for x, rs in (("Δz^-1", g_one), ("Δz^-1/2", g_half)) if rs)
                + (" (two lengths)" if g_one and g_half else "")
            )
        else:
            said.append(f"{words} decide neither")
    if one or half:
        text += " By where they are measured: " + "; ".join(said) + "."
    else:
        text += " No length exponent tells Δz^-1 from Δz^-1/2 here: undecided."
    omega = [r for r in rows if r.key.startswith("bulk_omega_star") and r.fitted]
    for r in omega:
        text += f" ω* ~ Δz^{_f(r.value)} {_ci(r.ci)} at N = {r.key.rsplit('_N', 1)[-1]} ({r.verdict})."
    return text


def _table(rows) -> list:
    L = [
        "| length | measured | N | exponent c (~ Δz^c) | 95% CI | anchors | excludes (95% CI) | box_limited | "
        "verdict | used | source |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        n = r.key.rsplit("_N", 1)[-1] if "_N" in r.key else "—"
        anchors = "; ".join(f"{k}: {v:g}" for k, v in r.anchors.items())
        L.append(
            f"| {_c(_name(r))} | {_c(r.where)} | {n} | {_f(r.value)} | {_ci(r.ci)} | {_c(anchors)} | "
            f"{_c(', '.join(r.excludes) or 'none')} | {'yes' if r.box_limited else 'no'} | "
            f"{_c(r.verdict if r.verdict != 'undecided' else 'undecided (' + r.why + ')')} | {_c(r.used)} | "
            f"{_c(r.source)} |"
        )
    return L


def _scale_claims(out) -> tuple:
    """The at-scale tier's claims as last written into ``out`` and the words that date them."""
    f = Path(out) / "scale" / "claims.json"
    if not f.exists():
        return [], "the at-scale tier (not run into this folder)"
    prov = Path(out) / "scale" / "provenance.json"
    hist = json.loads(prov.read_text()).get("history", []) if prov.exists() else []
    when = hist[-1]["date"] if hist else "undated"
    return json.loads(f.read_text()), f"the at-scale tier, `scale/claims.json` of {when}"


def run_lengths(
    mode="lengths", out="validation/report", cache=None, workers=None, scheduler=None, quiet=False, packings=None,
    records=None,
):  # fmt: skip
    """Run (or resume) the bulk study and write ``out/lengths/SECTION.md``; returns its path.

    Parameters
    ----------
    mode : {"lengths", "smoke"}
        :data:`granresp.validate.bulk.BULK_MODES`.
    out : path
        The report folder (the at-scale tier's claims are read from ``out/scale/claims.json``).
    cache : path, optional
        The stage cache (default: the at-scale tier's, :func:`granresp.validate.scale.default_cache`).
    packings : path, optional
        Run on these packing files instead of jamming: ``packings/N{n}/p{p:.0e}/*.npz`` (sorted; the
        first ``realisations`` of each), e.g. those an earlier run measured
        (``validation/export_cached_packings.py``). A missing (N, p) is listed as pending; fewer files
        than the mode's realisations are used as they are, and the section says how many.
    records : path, optional
        A record store (:mod:`granresp.validate.records`, e.g. ``validation/data/scale_records``):
        an (N, p) whose every realisation has a bulk record there is read from them, without
        running; one the cache holds, or that this run computes, gets its records written.
    """
    if mode not in BULK_MODES:
        raise ValueError(f"mode must be one of {', '.join(BULK_MODES)}, got {mode!r}")
    M = BULK_MODES[mode]
    out = Path(out)
    cache = Path(cache) if cache is not None else default_cache()
    runs = cache.parent / ("runs" if mode == "lengths" else f"runs-{mode}")
    C = Cache(cache)
    R = Runner(workers=workers, scheduler=scheduler, quiet=quiet)
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, flush=True))
    t0 = time.perf_counter()
    data, pending, rec_pending = {}, [], []
    source = "jammed by this command (the seeds of every tier)"
    if packings is not None:
        source = f"packing files from `{packings}`"
        prov = Path(packings) / "provenance.json"
        if prov.exists():
            versions = sorted({v.get("code_version", "?")[:8] for v in json.loads(prov.read_text()).values()})
            source += f" (made by code {', '.join(versions)}; `provenance.json` there)"
    for n, ps, reals in M.sizes:
        for p in ps:
            say(f"lengths: bulk N = {n}, p = {p:.0e}")
            files = None
            if packings is not None:
                files = sorted((Path(packings) / f"N{n}" / f"p{p:.0e}").glob("*.npz"))[:reals]
                if not files:
                    pending.append(f"N = {n}, p = {p:.0e}: no packing files in {packings}")
                    continue
            folder = runs / (f"bulk_N{n}" if files is None else f"bulk_files_N{n}") / f"p{p:.0e}"
            one = None
            if records is not None and files is None:
                one = bulk_scenes(M, folder, C.root, n, p, 1)
                got, lack = recorded_bulk(records, *one, range(reals))
                if not lack:
                    say(f"lengths: bulk N = {n}, p = {p:.0e} from {len(got)} records in {records}")
                    data[(n, p)] = merge_records(got)
                    continue
                rec_pending.append(f"N = {n}, p = {p:.0e}: {len(got)} of {reals} recorded in {records}")
            sc, sb = bulk_scenes(M, folder, C.root, n, p, reals, files)
            P = R.run(sc, f"bulk N={n} p={p:.0e}")
            if P is None:
                pending.append(f"N = {n}, p = {p:.0e}: {R.failures.get(f'bulk N={n} p={p:.0e}', 'failed')}")
                continue
            # the dipoles without prestress: the same packings (cached: not jammed again)
            tag = f"bulk bare N={n} p={p:.0e}"
            Pb = R.run(sb, tag)
            if Pb is None:
                pending.append(f"N = {n}, p = {p:.0e}, no prestress: {R.failures.get(tag, 'failed')}")
            data[(n, p)] = bulk_data(P, Pb)
            if one is not None and Pb is not None:
                write_bulk_records(records, *one, range(reals))
    # an (N, p) partly recorded and not computed now: pending, with what the records hold
    pending += [r for r in rec_pending if not any(r.startswith(f"N = {n}, p = {p:.0e}:") for n, p in data)]
    claims, table, per, st = analyse_bulk(data, M.n_bootstrap) if data else ([], [], {}, {})
    folder = out / "lengths"
    fdir = folder / "figures"
    fdir.mkdir(parents=True, exist_ok=True)
    from .scale_figures import length_scales_figure

    figs = length_scales_figure(data, per, st, fdir) if data else []
    scale_claims, scale_source = _scale_claims(out)
    rows = length_rows([c for c in claims if "_exp_N" in c.key], scale_claims, scale_source)
    seconds = time.perf_counter() - t0
    path = write_section(out, M, rows, claims, table, figs, pending, R, seconds, cache, source, packings)
    say(f"wrote {path} ({seconds:.0f} s, {len(R.executed)} stages executed)")
    return path


def bulk_scenes(M, folder, cache, n, p, realisations, files=None) -> tuple:
    """The bulk study's two scenes at (n, p) of mode ``M``: spectrum, compliance and dipoles, and the
    dipoles again without the prestress term on the same packings (``folder / "bare"``)."""
    sc = ensemble_scene(
        folder, cache, n, p, realisations, (), bulk_observables(M, n), name=f"bulk-N{n}-p{p:.0e}", files=files
    )
    sb = ensemble_scene(
        folder / "bare", cache, n, p, realisations, (), bulk_bare_observables(M), name=f"bulk-bare-N{n}-p{p:.0e}",
        files=files, physics={"prestress": False},
    )  # fmt: skip
    return sc, sb


def write_section(out, M, rows, claims, table, figs, pending, R, seconds, cache, source="", packings=None) -> Path:
    """``OUT/lengths/SECTION.md`` and ``claims.json``, spliced into ``OUT/REPORT.md``."""
    out = Path(out)
    folder = out / "lengths"
    folder.mkdir(parents=True, exist_ok=True)
    history = record_run(folder, M, R, seconds, cache)
    sizes = "; ".join(f"N = {n}: p = {', '.join(f'{p:.0e}' for p in ps)}, {r} realisations" for n, ps, r in M.sizes)
    cmd = "granresp validate --lengths" + ("" if M.name == "lengths" else f" (mode {M.name})")
    cmd += f" --cache {cache}" + (f" --packings {packings}" if packings is not None else "")  # to reproduce it
    L = [
        BEGIN,
        "## Length scales near jamming (`granresp validate --lengths`)",
        "",
        f"Generated by `{cmd} --out {out}`; runs (date, wall s, stages executed): "
        + "; ".join(f"{h['date']}, {h['seconds']:.0f} s, {h['executed']}" for h in history)
        + f". Bulk study: {sizes}; Hertz, fixed square cell; packings: {source or 'jammed by this command'}. Cache "
        f"(resumable, outside the repository): `{cache}`. Units: lengths in mean diameters <d>, ω* in √(k̄/m̄), "
        "pressures in E* <R>. Every length is box-tested (the same p at two N; granresp.validate.box) and its "
        "exponent on Δz is fitted over box-free pressures only, with a 95% bootstrap interval over realisations. "
        "Anchors: the paper (ℓ* ~ 1/Δz); Lerner, DeGiuli, Düring & Wyart 2014 (ℓ_c ~ Δz^-1/2); Silbert, Liu & "
        "Nagel, PRL 95, 098301 (2005) (ω* ~ Δz, ℓ_L ~ Δz^-1, ℓ_T ~ Δz^-1/2); Goodrich, Ellenbroek & Liu, Soft "
        "Matter 2013 (1/Δz for boundaries); Baumgarten, Vågberg & Tighe, PRL 118, 098001 (2017) (compliance "
        "crossovers: 'three distinct length scales, two of which diverge'). " + ANCHOR_REFERENCES,
        "",
        answer_sentence(rows),
        "",
        "### Every length against Δz",
        "",
        *_table(rows),
        "",
    ]
    L += [f"![lengths]({os.path.relpath(f, out)})" for f in figs if f.endswith(".png")] + [""]
    if table:
        L += ["### Bulk lengths per (N, p)", "", *table, ""]
    box = [c for c in claims if "_box_p" in c.key]
    if box:
        L += ["### Box tests of the bulk lengths", ""] + _claim_rows(box, start=1) + [""]
    if pending:
        L += ["### Pending (not yet computed; rerun the command to resume)", ""] + [f"- {p}" for p in pending] + [""]
    if R.failures:
        L += ["### Failures", ""] + [f"- {k}: {v}" for k, v in R.failures.items()] + [""]
    L.append(END)
    text = "\n".join(L)
    (folder / "SECTION.md").write_text(text)
    write_claims(folder / "claims.json", claims)
    splice(out / "REPORT.md", text, BEGIN, END)
    return folder / "SECTION.md"

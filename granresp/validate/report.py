"""``REPORT.md`` of ``granresp validate``: the claims table first, then figures, tables and costs."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..core import jsonio
from ..core.jsonio import finite_or_none
from .accuracy import DEFAULTS
from .outlook import outlook_lines
from .statistics import ANCHOR_REFERENCES
from .studies import all_halfwidths, joint_law, recipes


def _f(x, nd=3):
    if x is None or not np.isfinite(x):
        return "—"
    return f"{x:.{nd}g}"


def _ci(ci):
    lo, hi = ci
    return "—" if not (np.isfinite(lo) and np.isfinite(hi)) else f"[{lo:.3g}, {hi:.3g}]"


def _rel(path, out):
    return os.path.relpath(path, out)


def _c(text) -> str:
    """A markdown table cell: a literal ``|`` would end the cell."""
    return str(text).replace("|", "\\|")


def value_cell(c) -> str:
    """A claim's value for a table: the number, or "—" (its verdict cell says why there is none)."""
    return "—" if c.refusal else _f(c.value)  # the verdict column says why


def verdict_cell(c) -> str:
    """A claim's verdict column: **reproduced**, **not reproduced** or undecided, with why it is undecided."""
    v = c.verdict
    return f"**{v}**" if v != "undecided" else f"undecided ({c.why})"


#: why a claim with a value has a null interval in claims.json ("—" in the table)
NO_CI = "no interval: a count or a largest deviation, or fewer than two resamples gave a finite statistic"


def _claim_row(c) -> dict:
    """One claim as JSON (which has no NaN): a refused claim's value and interval are null, with its
    ``refusal`` (a key of :data:`granresp.validate.statistics.REFUSALS`) and ``reason`` in words; a
    value without an interval has ``ci`` null and a ``ci_reason``."""
    keys = ("key", "what", "paper", "tolerance", "used", "note", "samples", "refusal", "verdict", "why")
    row = {k: getattr(c, k) for k in keys}
    row["box_limited"] = bool(c.box_limited)
    row["excludes"] = list(c.excludes)
    row["accepted"] = [finite_or_none(c.criterion.lo), finite_or_none(c.criterion.hi)]
    row["alternatives"] = {k: float(v) for k, v in c.criterion.alternatives}
    row["value"] = finite_or_none(c.value)
    row["ci"] = [float(x) for x in c.ci] if all(np.isfinite(c.ci)) else None
    row["reason"] = c.reason
    if row["ci"] is None and not c.refusal:
        row["ci_reason"] = NO_CI
    return row


def write_claims(path, claims) -> None:
    """``claims.json``: every claim's fields but its figure (a list of dicts, in table order)."""
    jsonio.write(path, [_claim_row(c) for c in claims])


def scale_section(out) -> str:
    """The section an earlier ``granresp validate --scale`` wrote into ``out`` ("" if none), which a
    rewritten report keeps (:mod:`granresp.validate.scale`)."""
    f = Path(out) / "scale" / "SECTION.md"
    return f.read_text() if f.exists() else ""


def lengths_section(out) -> str:
    """The section an earlier ``granresp validate --lengths`` wrote into ``out`` ("" if none), which a
    rewritten report keeps (:mod:`granresp.validate.length_scales`)."""
    f = Path(out) / "lengths" / "SECTION.md"
    return f.read_text() if f.exists() else ""


def verdict_counts(claims) -> dict:
    """``verdict -> number of claims`` (every verdict of :data:`granresp.validate.statistics.VERDICTS`)."""
    from .statistics import VERDICTS

    return {v: sum(c.verdict == v for c in claims) for v in VERDICTS}


def verdict_paragraph(claims, prefix="") -> list:
    """The report's opening words: what its rows settle and what they do not (from the verdict fields).

    Rows are named by their number in the claims table (``prefix`` + 1, 2, ...)."""
    if not claims:
        return []
    n = verdict_counts(claims)
    num = {id(c): f"{prefix}{k}" for k, c in enumerate(claims, 1)}
    name = lambda cs: ", ".join(num[id(c)] for c in cs) if cs else "none"  # noqa: E731
    und = [c for c in claims if c.verdict == "undecided"]
    return [
        f"**Verdicts**: of {len(claims)} rows, {n['reproduced']} reproduce the paper, {n['not reproduced']} do not, "
        f"and {n['undecided']} are undecided. Settled — reproduced: "
        f"{name([c for c in claims if c.verdict == 'reproduced'])}; not reproduced: "
        f"{name([c for c in claims if c.verdict == 'not reproduced'])}. Not settled — set by the box: "
        f"{name([c for c in und if c.box_limited])}; no number: "
        f"{name([c for c in und if c.refusal and not c.box_limited])}; the interval cannot tell: "
        f"{name([c for c in und if not c.box_limited and not c.refusal])}. "
        "A row is reproduced where its 95% interval meets the paper's value (within its tolerance) and excludes "
        "the alternatives (a named anchor, or the paper's value ± twice its tolerance), not reproduced where the "
        "interval misses it, undecided otherwise (granresp.validate.statistics.judge).",
        "",
    ]


def claims_table(claims) -> list:
    """The claims as markdown rows; an anchored row also says which anchors its interval excludes."""
    lines = [
        "| # | claim | paper | ours | 95% CI | N, pressures, realisations | criterion | excludes (95% CI) | verdict |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for k, c in enumerate(claims, 1):
        anchors = (", ".join(c.excludes) or "none") if c.criterion.anchors() else "—"
        lines.append(
            f"| {k} | {_c(c.what)} | {_c(c.paper)} | {_c(value_cell(c))} | {_ci(c.ci)} | {_c(c.used)} | "
            f"{_c(c.tolerance)} | {_c(anchors)} | {verdict_cell(c)} |"
        )
    return lines


def _pressure_table(data) -> list:
    glob, loc = data["glob"], data["loc"]
    lines = [
        "| p target [E* <R>] | = paper units | p reached (mean) | N | realisations | shear-unstable | z | Δz | "
        "K global | G global | K point fit [95% CI] | G point fit [95% CI] | fit misfit σ, u |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for p in sorted(set(glob) | set(loc)):
        g = glob.get(p) or loc[p]
        e = loc.get(p, {})
        f = e.get("fit")
        fit = (
            ("—", "—", "—")
            if f is None
            else (
                f"{f['K']:.3g} {_ci(f['K_ci'])}",
                f"{f['G']:.3g} {_ci(f['G_ci'])}",
                f"{f['residual']['stress']:.2f}, {f['residual']['displacement']:.2f}",
            )
        )
        lines.append(
            f"| {p:.0e} | {p:.0e} | {np.mean(g['pressure']):.4g} | {g['n']} | {len(g['pressure'])} | "
            f"{int(np.sum(~np.asarray(g['stable'], bool)))} | {np.mean(g['z']):.4f} | {np.mean(g['delta_z']):.4f} | "
            f"{np.mean(g['K']):.4g} | {np.mean(g['G']):.4g} | {fit[0]} | {fit[1]} | {fit[2]} |"
        )
    return lines


def _table_row(row: str, bold: bool) -> str:
    """A markdown table row from ``"a | b | c"``, every cell in bold for the default's row."""
    return f"| **{row.replace(' | ', '** | **')}** |" if bold else f"| {row} |"


#: the recipes' targets: 95% half-widths (exponent units; relative for the ring plateau)
TARGETS = {
    "K_exp": (0.03, 0.01, 0.003),
    "G_exp": (0.05, 0.03, 0.01),
    "ring_plateau": (0.2, 0.1, 0.05),
    "K_fit": (0.05, 0.02, 0.01),
    "G_fit": (0.05, 0.02, 0.01),
}
WORKERS = (8, 32)  # the recipes' Dask workers (wall = CPU / k)
#: a recipe beyond these is not a cost but an extrapolation without support: more realisations per
#: pressure than anyone runs, or far beyond the measured ones, or a half-width that barely falls with R
REACH_REALISATIONS = 10_000
REACH_FACTOR = 100  # x the most realisations measured at that N
REACH_EXPONENT = -0.1  # fitted R exponent above it: the noise decay is not resolved (central limit: -1/2)
OBS_WORDS = {
    "K_exp": "K exponent a (K ~ p^a)",
    "G_exp": "G exponent b (G ~ p^b)",
    "ring_plateau": "ring plateau h r²/A (relative)",
    "K_fit": "point-fit K (relative)",
    "G_fit": "point-fit G (relative)",
}


def _fig(figs, name, out) -> list:
    return [f"![{name}]({_rel(f, out)})" for f in figs.get(name, []) if f.endswith(".png")] + [""]


def _ci2(ci, nd=2) -> str:
    lo, hi = ci
    return "—" if not (np.isfinite(lo) and np.isfinite(hi)) else f"[{lo:.{nd}f}, {hi:.{nd}f}]"


def _recipes_section(stats, M) -> list:
    """The recipes table: read from the fitted statistics laws (granresp.validate.studies.recipes)."""
    hws = all_halfwidths(stats)
    rec = recipes(hws, TARGETS, stats["bias"])
    if not rec:
        return []
    pmin = stats["p_min"]
    L = [
        "### Recipes: what a precision costs",
        "",
        f"Read from the fitted laws below (joint least-squares fit of the 95% half-width against R and N over "
        f"every subsample point; exponents over the pressures p ≥ {pmin:.0e} of the ensembles). R: realisations per "
        "pressure; CPU: R × the measured CPU seconds of one realisation at every pressure of the fit (this "
        "machine, the scenes' own stages included: jam, moduli and, in quick mode, the local responses too); "
        f"wall on k Dask workers = CPU / k (ideal scaling: an assumption, not measured). *extrapolated*: R beyond "
        "the realisations measured at that N (the law carried past its data). Bias: the exponent at that N minus "
        "the exponent at the largest N measured (finite-size systematics; a precision finer than it buys nothing "
        "at that N).",
        "",
    ]
    if stats.get("pointfit"):
        h = stats["pointfit"][0]
        L += [
            f"Point-fit K and G (relative half-widths): one pressure, p = {h.pressure:.0e}, and one N = {h.n} — "
            "the local ensemble of the point fit; R: realisations at that pressure, CPU: R × the CPU seconds of "
            "one realisation of that ensemble (its scene: jam and every local stage). Their law is fitted over "
            "R at that N only, and says nothing of other N or pressures.",
            "",
        ]
    laws = {o: joint_law(hws, o) for o in {r.observable for r in rec}}
    measured = {}
    for h in hws:
        measured[h.observable, h.n] = max(measured.get((h.observable, h.n), 0), int(np.max(h.realisations)))
    beyond = {id(r): _beyond_reach(r, laws[r.observable], measured.get((r.observable, r.n), 0)) for r in rec}
    best = _answer([r for r in rec if not beyond[id(r)]], "K_exp", 0.01)
    if best is not None:
        L += [
            f"**How long for ±0.01 on the K exponent at p ≥ {pmin:.0e}?** {best.cpu_seconds:.3g} CPU seconds on this "
            f"machine (N = {best.n}, R = {best.realisations} realisations at each pressure"
            + (", extrapolated from the measured law" if best.extrapolated else "")
            + f"); {best.cpu_seconds / WORKERS[0]:.3g} s wall on {WORKERS[0]} workers. Law: {best.law}.",
            "",
        ]
    elif _answer(rec, "K_exp", 0.01) is not None:
        L += [f"**How long for ±0.01 on the K exponent at p ≥ {pmin:.0e}?** Beyond reach of the measured law.", ""]
    L += [
        "| observable | ± (95% half-width) | N | R | CPU [s] | "
        + " | ".join(f"wall on {k} workers [s]" for k in WORKERS)
        + " | finite-size bias at N | note |",
        "|---|---|---|---|---|" + "---|" * len(WORKERS) + "---|---|",
    ]
    for r in rec:
        why = beyond[id(r)]
        if why:  # no number: it would be the law carried far past its data
            cost = "beyond reach | — | " + " | ".join("—" for _ in WORKERS)
            note = why
        else:
            cost = f"{r.realisations} | {_f(r.cpu_seconds)} | " + " | ".join(_f(r.cpu_seconds / k) for k in WORKERS)
            note = _note(r, laws)
        L.append(f"| {OBS_WORDS[r.observable]} | {r.target:g} | {r.n} | {cost} | {_f(r.bias, 2)} | {note} |")
    norec = sorted({h.observable for h in hws if h.observable in TARGETS} - {r.observable for r in rec})
    if norec:
        L += [
            "",
            "No recipe for "
            + ", ".join(OBS_WORDS[o] for o in norec)
            + ": the fitted half-width does not fall with R over the realisations measured (statistics table "
            "below), so no law can be read from it.",
        ]
    L += ["", "Laws used:", ""]
    for o in TARGETS:
        w = next((r.law for r in rec if r.observable == o), None)
        if w:
            L.append(f"- {OBS_WORDS[o]}: {w}")
    return L + [""]


def _beyond_reach(r, law, measured) -> str:
    """Why recipe ``r`` has no cost to print ("" if it has one): the law cannot be carried that far.

    ``law``: the observable's :class:`granresp.validate.studies.JointLaw`; ``measured``: the most
    realisations measured at the recipe's N (0: unknown).
    """
    b = law.exp_R
    if not b < REACH_EXPONENT:
        return (
            f"beyond reach: the half-width barely falls with R (fitted R^{b:.2f}, central limit R^-0.5; "
            f"R {law.R_range[0]:g}–{law.R_range[1]:g} measured): no extrapolation"
        )
    limit = min(REACH_REALISATIONS, REACH_FACTOR * measured) if measured > 0 else REACH_REALISATIONS
    if r.realisations > limit:
        return (
            f"beyond reach: needs > {limit:g} realisations at the measured noise decay (half-width ∝ R^{b:.2f}; "
            f"{measured or '?'} measured at this N)"
        )
    return ""


def _note(r, laws) -> str:
    """Extrapolation, and a law whose R exponent excludes the central limit's −1/2 (then not to be trusted far)."""
    out = ["extrapolated"] if r.extrapolated else []
    jl = laws[r.observable]
    lo, hi = jl.exp_R_ci
    if not (np.isfinite(lo) and lo <= -0.5 <= hi):
        out.append(f"R exponent {jl.exp_R:.2f} {_ci2(jl.exp_R_ci)} excludes −1/2: law unreliable")
    return "; ".join(out)


def _answer(rec, obs, target):
    """The cheapest recipe whose N's finite-size bias is within the target (else the largest N's)."""
    mine = [r for r in rec if r.observable == obs and r.target == target]
    if not mine:
        return None
    ok = [r for r in mine if not np.isfinite(r.bias) or abs(r.bias) <= target]
    return min(ok or [max(mine, key=lambda r: r.n)], key=lambda r: r.cpu_seconds)


def _statistics_section(stats, figs, out, M) -> list:
    hws = all_halfwidths(stats)
    L = [
        "### Statistics: precision against realisations",
        "",
        "95% half-width of each observable from subsamples of the ensembles of this report (module "
        "`granresp.validate.studies`): random subsets of R realisations per pressure, a bootstrap over "
        "realisations on each, half-width = 1.96 × bootstrap standard error × √(R/(R−1)), root mean square "
        "over subsets (band: quartiles). R = 1 has no interval and is not shown. CPU seconds: R × the CPU "
        "seconds of one realisation at every pressure of the fit (this machine). Fitted law: half-width ∝ R^b "
        "(least squares in logs, 95% t interval of b); b = −1/2 is the central limit.",
        "",
    ]
    L += _fig(figs, "cost_realisations", out)
    L += [
        "| observable | N | value | R | half-width | quartiles | CPU [s] | fitted b [95% CI] | −1/2 in CI |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for h in hws:
        if h.observable in ("K_fit", "G_fit"):  # their own table: their value has a unit
            continue
        for k, R in enumerate(h.realisations):
            law = h.law
            L.append(
                f"| {OBS_WORDS[h.observable]} | {h.n} | {_f(h.value, 4)} | {R} | {_hw(h.median[k])} | "
                f"{_quartiles(h, k)} | {_f(h.cpu_seconds[k])} | "
                + (
                    f"{law.exponent:.2f} {_ci2(law.exponent_ci)} | {'yes' if law.contains(-0.5) else 'no'} |"
                    if (law is not None and k == 0)
                    else " | |"
                )
            )
    for r in stats.get("refused", []):  # an exponent that does not exist at that N: the reason, no numbers
        L.append(f"| {OBS_WORDS[r.observable]} | {r.n} | — ({_c(r.reason)}) | — | — | — | — | — | — |")
    L.append("")
    if any(not np.isfinite(m) for h in hws for m in h.median):
        L += [f"—: {NO_HALF_WIDTH}.", ""]
    L += _pointfit_table(stats)
    if "cost_sizes" in figs:
        L += [
            "### Statistics: precision against N",
            "",
            "The same half-widths at fixed R against N (the N series: the report's ensembles plus the "
            f"global-only size series N = {', '.join(map(str, M.size_series))}), and the joint law "
            "half-width = a R^b N^c fitted over every (R, N) point (95% t intervals).",
            "",
        ]
        L += _fig(figs, "cost_sizes", out)
        L += [
            "| observable | a | b [95% CI] | c [95% CI] | R range | N range | points |",
            "|---|---|---|---|---|---|---|",
        ]
        for o in ("K_exp", "G_exp"):
            try:
                jl = joint_law(stats["halfwidths"], o)
            except ValueError:
                continue
            L.append(
                f"| {OBS_WORDS[o]} | {jl.prefactor:.3g} | {jl.exp_R:.2f} {_ci2(jl.exp_R_ci)} | "
                f"{jl.exp_N:.2f} {_ci2(jl.exp_N_ci)} | {jl.R_range[0]:g}–{jl.R_range[1]:g} | "
                f"{jl.N_range[0]:g}–{jl.N_range[1]:g} | {jl.points} |"
            )
        L.append("")
        L += [
            "### Systematics: finite-size bias against N",
            "",
            f"Each exponent (p ≥ {stats['p_min']:.0e}) at each N with its 95% bootstrap interval over realisations; "
            "bias = the exponent minus that at the largest N (interval: independent bootstraps of the two).",
            "",
        ]
        L += _fig(figs, "cost_bias", out)
        L += ["| observable | N | R | exponent [95% CI] | bias vs largest N [95% CI] |", "|---|---|---|---|---|"]
        for e in stats["bias"]:
            L.append(f"| {OBS_WORDS[e.observable]} | {e.n} | {e.realisations} | " + " | ".join(_bias_cells(e)) + " |")
        L.append("")
    return L


#: why a half-width of the statistics tables is "—"
NO_HALF_WIDTH = "no half-width: no subset of R realisations gave two resamples with a finite statistic"


def _hw(x) -> str:
    return f"{x:.2g}" if np.isfinite(x) else "—"


def _quartiles(h, k) -> str:
    return f"{h.q25[k]:.2g}–{h.q75[k]:.2g}" if np.isfinite(h.q25[k]) and np.isfinite(h.q75[k]) else "—"


def _bias_cells(e) -> list:
    """The exponent and bias cells of a :class:`granresp.validate.studies.Exponent`: "—" with the reason
    where either does not exist (never ``nan``)."""
    if not np.isfinite(e.value):
        return [f"— ({_c(e.reason or 'no finite exponent')})", "—"]
    ex = f"{e.value:.3f} {_ci2(e.ci, 3)}"
    if not np.isfinite(e.bias):
        return [ex, f"— ({_c(e.reason or 'no finite bias')})"]
    return [ex, f"{e.bias:+.3f} {_ci2(e.bias_ci, 3)}"]


def _pointfit_table(stats) -> list:
    """The point-fit K and G against realisations (granresp.validate.studies.pointfit_subsamples)."""
    pf, raw = stats.get("pointfit"), stats.get("pointfit_study") or {}
    if not pf:
        return []
    unit = raw.get("unit", "the packings' unit")
    L = [
        f"**Point-fit K and G** (`granresp.fit.fit_moduli`, periodic, as the report's point fit; N = {pf[0].n}, "
        f"p = {pf[0].pressure:.0e}, {raw.get('realisations', '?')} realisations). The responses and the "
        "twin's FE solves are computed once (`granresp.fit.point.ensemble_fields`, `ratio_model`); random "
        "subsets of R ≤ n/2 realisations are refitted (`refit`), and the half-width is 1.96 × the standard "
        "deviation of the refits over the subsets divided by √((n − R)/(n − 1)) (subsets of one pool vary "
        "less than independent ensembles), relative to the fit on all realisations "
        "(`granresp.validate.studies.pointfit_subsamples`). Cost of this study (CPU seconds of this process, "
        f"the run that computed it): responses and coarse-graining {_f(raw.get('cpu_fields', np.nan))} s, FE model "
        f"{_f(raw.get('cpu_model', np.nan))} s, one refit {_f(raw.get('cpu_per_fit', np.nan))} s "
        f"× {raw.get('fits', '?')} refits; total {_f(raw.get('cpu_total', np.nan))} s.",
        "",
        f"| modulus | N | p | value [{unit}] | R | relative half-width | quartiles | CPU [s] | fitted b [95% CI] | "
        "−1/2 in CI |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for h in pf:
        for k, R in enumerate(h.realisations):
            law = h.law
            L.append(
                f"| {OBS_WORDS[h.observable]} | {h.n} | {h.pressure:.0e} | {_f(h.value, 4)} | {R} | "
                f"{_hw(h.median[k])} | {_quartiles(h, k)} | {_f(h.cpu_seconds[k])} | "
                + (
                    f"{law.exponent:.2f} {_ci2(law.exponent_ci)} | {'yes' if law.contains(-0.5) else 'no'} |"
                    if (law is not None and k == 0)
                    else " | |"
                )
            )
    return L + [""]


def _accuracy_section(acc, figs, out, stats=None, M=None) -> list:

    L = [
        "## What accuracy costs in time",
        "",
    ]
    if stats:
        L += _recipes_section(stats, M)
    L += [
        "### Numerical knobs",
        "",
        "Each knob varied alone, the others at their defaults; the error it leaves and the wall time "
        "(computed on the packings above and cached; the FE rows by `granresp.validate.accuracy.fe_study` "
        "against the exact clamped-disk solution). **Defaults in bold** (ring marker in the figures). Times are "
        "wall seconds of this run (a row served from the cache keeps the time of the run that computed it).",
        "",
    ]
    b = acc.get("balance") or []
    if b:
        L += _fig(figs, "cost_balance", out)
        L += [
            f"**Packing force balance** (one jam rung, N = {acc.get('balance_n')}, p = 1e-2: jam's L-BFGS stage "
            "stopped at `ftol`, then Newton stopped after k iterations; error against the fully polished state of "
            f"the same run; default: {DEFAULTS['balance']}). The linear response refuses packings whose max net "
            "force / mean contact force exceeds 1e-7 (`system.BALANCE_THRESHOLD`).",
            "",
            "| stage | max net force / <f> | wall, cumulative [s] | \\|ΔK/K\\| | \\|ΔG/G\\| | ‖Δu‖/‖u‖ point "
            "response | note |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in b:
            L.append(
                f"| {r['stage']} | {r['residual']:.1e} | {r['seconds']:.2f} | {_f(r['err_K'], 2)} | "
                f"{_f(r['err_G'], 2)} | {_f(r.get('err_u', np.nan), 2)} | {r['note']} |"
            )
        L.append("")
    s = acc.get("solver") or []
    if s:
        L += _fig(figs, "cost_solver", out)
        L += [
            f"**Linear solver and tolerance** (moduli of one packing at p = {acc['solver_pressure']:.0e}; "
            f"error against the direct solve at 1e-12; default {DEFAULTS['solver']}; N = 1e3–1e6: "
            "validation/benchmarks/RESULTS.md, 'Linear solvers and moduli').",
            "",
            "| method | tol | iterations | wall [s] | \\|ΔK/K\\| | \\|ΔG/G\\| |",
            "|---|---|---|---|---|---|",
        ]
        for k, r in enumerate(s):
            row = (
                f"{r['method']} | {r['tol']:.0e} | {r['iterations']} | {r['seconds']:.3f} | "
                f"{r['err_K']:.1e} | {r['err_G']:.1e}"
            )
            L.append(_table_row(row, bold=k == 0))
        L.append("")
    fe = acc.get("fe") or []
    if fe:
        L += _fig(figs, "cost_fe", out)
        L += [
            "**FE mesh and order** (point load in a disk against the analytic solution, relative L2 errors over "
            f"0.2 R ≤ r ≤ 0.9 R; default {DEFAULTS['fe']}).",
            "",
            "| order | grading | h | dofs | rel. L2 error u | rel. L2 error σ | solve, fresh [s] |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in fe:
            row = (
                f"{r['order']} | {r['grading']:g} | {r['h']} | {r['dofs']} | {r['err_u']:.2e} | "
                f"{r['err_sigma']:.2e} | {r['seconds']:.3f}"
            )
            L.append(_table_row(row, bold=r["default"]))
        L.append("")
    c = acc.get("cg_order") or []
    if c:
        L += _fig(figs, "cost_cg_order", out)
        L += [
            f"**Coarse-graining quadrature** (Gauss–Legendre order of the line integral, point response at "
            f"p = {acc['fit_pressure']:.0e}, w = <d>, annulus 1–6 <d>; error of δσ against order 12; default "
            f"{DEFAULTS['cg_order']}).",
            "",
            "| order | wall [s] | rel. error δσ |",
            "|---|---|---|",
        ]
        for r in c:
            row = f"{r['order']} | {r['seconds']:.3f} | {r['err']:.1e}"
            L.append(_table_row(row, bold=r["order"] == 6))
        L.append("")
    w = acc.get("cg_width") or []
    if w:
        L += _fig(figs, "cost_cg_width", out)
        L += [
            f"**Coarse-graining width of the point fit** (p = {acc['fit_pressure']:.0e}; the fit against the global "
            f"moduli of the same packings; `fit_moduli`'s clamped disk; default {DEFAULTS['cg_width']}).",
            "",
            "| w [<d>] | fit wall [s] | K_fit | G_fit | \\|K_fit/K − 1\\| | \\|G_fit/G − 1\\| | note |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in w:
            row = (
                f"{r['width']:g} | {_f(r['seconds'], 3)} | {_f(r['K'], 4)} | {_f(r['G'], 4)} | "
                f"{_f(r['err_K'], 3)} | {_f(r['err_G'], 3)} | {_c(r.get('note', ''))}"
            )
            L.append(_table_row(row, bold=r["width"] == 1.0))
        L.append("")
    if stats:
        L += _statistics_section(stats, figs, out, M)
    return L


FULL_NOTE = (
    "The **full** mode (N = 1e3 for the global response, N = 1e4 for the local response, 6 pressures "
    "1e-6 … 1e-1, 20 realisations each) is not part of this report: its 120 local packings of N = 1e4, "
    "jammed down to p = 1e-6, cost far more than this mode (wall times: validation/benchmarks/RESULTS.md, "
    "'Validation modes: wall time'). "
    "`granresp validate --full --out DIR [--scheduler ADDR]` runs it resumably (every packing is cached the "
    "moment it is done)."
)


def _why_not_full() -> str:
    why = FULL_NOTE.split(": ", 1)[1].split(". `")[0]
    return why[0].upper() + why[1:]


def write_report(out, data, claims, figs, prov) -> Path:
    """Write ``out/REPORT.md``: verdicts, the claims table, per-pressure values, figures and costs.

    Parameters
    ----------
    out : path
        The report's folder.
    data : dict
        What :func:`granresp.validate.run_validation` collected (as :func:`compute_claims` takes it).
    claims : list of Claim
        From :func:`compute_claims`.
    figs : dict
        Figure files by figure name.
    prov : dict
        Provenance: date, wall time, stages executed, machine, history of the runs.

    Returns
    -------
    Path
        The report file.
    """
    out = Path(out)
    M = data["mode"]
    n_v = verdict_counts(claims)
    cmd = (
        f"granresp validate --{M.name} --out {out}"
        if M.name in ("quick", "full")
        else f"python -c \"from granresp.validate import run_validation; run_validation('{M.name}', out='{out}')\""
    )
    L = [
        f"# granresp validation report ({M.name} mode)",
        "",
        *verdict_paragraph(claims),
        f"Generated by `{cmd}` on {prov['date']} in {prov['seconds']:.0f} s "
        f"({len(prov['executed'])} stages executed this run; a rerun executes none); {prov['machine']}. "
        "Runs that built this folder (date, wall s, stages executed): "
        + "; ".join(f"{h['date']}, {h['seconds']:.0f} s, {h['executed']}" for h in prov.get("history", []))
        + ".",
        "",
        "Units: Hertz packings (`f = (4/3) E* sqrt(R*) δ^3/2`), pressure and moduli in `E* <R>` "
        "(`E*` the effective Young modulus, `<R>` the mean radius) — **the paper's units, conversion factor 1** (the "
        'paper: pressure "in units of the effective Young modulus", lengths in "the characteristic radius of the '
        'balls"; were its length unit the diameter, p_paper would be p / 2); '
        "moduli in the energy convention (`granresp.elastic_moduli(...).K, .G`); lengths in mean diameters `<d>`; "
        "displacements per unit strain `u/γ` in `<d>`. Harmonic control: pressure and moduli in units of the "
        "spring constant `k`. Exponents are least-squares slopes of log ensemble means; intervals are 95% "
        "bootstrap percentiles over realisations (each pressure resampled independently). " + ANCHOR_REFERENCES,
        "",
        f"## Claims ({n_v['reproduced']} reproduced, {n_v['not reproduced']} not reproduced, "
        f"{n_v['undecided']} undecided of {len(claims)})",
        "",
    ]
    L += claims_table(claims)
    L.append("")
    if data["failures"]:
        L += [
            "**Failures and retries** (recorded in the run folders' FAILED*.json, not retried on rerun — delete "
            "them to retry):",
            "",
        ]
        L += [f"- {k}: {v[:300]}" for k, v in data["failures"].items()]
        L.append("")
    notes = [f"- **{c.key}**: {c.note}" for c in claims if c.note]
    if notes:
        L += ["Notes on the rows:", ""] + notes + [""]
    L += [
        "Claims shown by a figure rather than a number: force networks of point loading at three pressures (Fig. 1), "
        "the collapse of P(u⊥) scaled by p^1/6 (shear) and p^1/3 (compression) (Fig. 2b), the collapse of h against "
        "r Δz (Fig. 3c).",
        "",
    ]
    if M.name == "partial":
        L += [
            "This is a **partial full** run: the full mode's 20 realisations, but N = 1e3 for the local response "
            "too (the full mode asks N = 1e4) and p = 1e-5 … 1e-1 (the full mode adds 1e-6). " + _why_not_full() + ".",
            "",
        ]
    elif M.name != "full":
        L += [FULL_NOTE, ""]
    L += (
        [
            "## Per pressure",
            "",
            "Shear-unstable: packings whose enthalpy falls under some homogeneous strain "
            "(`granresp.response.moduli.strain_stability`; jammed at fixed cell shape, they can have a negative "
            "shear modulus in some direction — they stay in every average).",
            "",
        ]
        + _pressure_table(data)
        + [""]
    )
    if data.get("outlook"):
        L += [
            "## The paper's outlook (ii): f ~ exp(−δ^(1−β))",
            "",
            "Packings of the exponential law (`granresp.laws.exponential`; a contact at the relative overlap "
            "delta_ref carries the force eps) jammed at p = 0.1 eps/<d>, one ensemble per (β, delta_ref); the "
            "claims above fit log <Δz> on log <u> per β (`granresp.validate.outlook`). Pressures and moduli in "
            "eps/<d>; the force balance relative to its float64 floor (`Packing.balance_floor`).",
            "",
        ]
        L += outlook_lines(data["outlook"])
    cap = {
        "moduli": "K, G vs p (global: diamonds, mean ± s.e.; point fits: squares with 95% bootstrap CI; Fig. 2a), "
        "Δz vs p, G/K vs Δz.",
        "alpha": "P(α) for shear and compression across pressures (Fig. 2c, d); insets: median |u∥/u⊥| vs p "
        "(the peak width, ~p^1/3).",
        "u_perp": "Scaled P(u⊥): shear × p^1/6, compression × p^1/3 (Fig. 2b); typical u∥, u⊥ per unit strain vs p.",
        "networks": "Force-change networks of a point force (−y) on the central grain, clamped disk, first "
        "realisation at three pressures (Fig. 1); blue: more compressed, red: less; width ∝ |δf|.",
        "fig3a": "Discrete (ensemble-averaged, coarse-grained over one diameter) vs fitted FE stress of the point "
        "response (Fig. 3a; dashed: FE contours over the discrete map).",
        "rings": "Inflation response: h(r)/A, h/A against r Δz, plateau of h r²/A vs Δz (Fig. 3b–d), and ℓ* vs 1/Δz.",
        "controls": "Controls: harmonic law (K ~ p^0, G ~ p^1/2), unstressed network vs prestressed, triangular "
        "crystal (K, G ~ p^1/3).",
    }
    L += ["## Figures", ""]
    for name, files in figs.items():
        if name.startswith("cost_"):
            continue
        pngs = [f for f in files if f.endswith(".png")]
        L += [f"**{name}** — {cap.get(name, '')} (PDF beside each PNG)", ""]
        L += [f"![{name}]({_rel(p, out)})" for p in pngs] + [""]
    L += _accuracy_section(data["accuracy"], figs, out, data.get("statistics"), M)
    scale = scale_section(out)  # an earlier `granresp validate --scale` into this folder: kept
    L += [scale, ""] if scale else []
    lengths = lengths_section(out)  # and an earlier `granresp validate --lengths`
    L += [lengths, ""] if lengths else []
    L += [
        "## Reproduce",
        "",
        f"    {cmd}",
        "",
        "Per-stage timings and what executed: `provenance.json`; the claims as JSON: `claims.json`; the scenes "
        "and their caches: `runs/` (not committed: large; rebuilt by the command above).",
        "",
    ]
    report = out / "REPORT.md"
    report.write_text("\n".join(L))
    write_claims(out / "claims.json", claims)
    return report

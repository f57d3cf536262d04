"""``REPORT.md`` of ``granresp validate``: the claims table first, then figures, tables and costs."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np

from .accuracy import DEFAULTS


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


def claims_table(claims) -> list:
    lines = [
        "| # | claim | paper | ours | 95% CI | N, pressures, realisations | tolerance | pass |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for k, c in enumerate(claims, 1):
        lines.append(
            f"| {k} | {_c(c.what)} | {_c(c.paper)} | {_f(c.value)} | {_ci(c.ci)} | {_c(c.used)} | {_c(c.tolerance)} | "
            f"{'**pass**' if c.passed else '**FAIL**'} |"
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


def _accuracy_section(acc, figs, out) -> list:

    L = [
        "## What accuracy costs in time",
        "",
        "Each knob varied alone, the others at their defaults; the error it leaves and the wall time "
        "(computed on the packings above and cached; the FE rows by `granresp.validate.accuracy.fe_study` "
        "against the exact clamped-disk solution). **Defaults in bold**. Times are wall seconds of this run "
        "(a row served from the cache keeps the time of the run that computed it).",
        "",
    ]
    if "accuracy" in figs:
        L += [f"![accuracy vs cost]({_rel(figs['accuracy'][0], out)})", ""]
    b = acc.get("balance") or []
    if b:
        L += [
            f"**Packing force balance** (one jam rung, N = {acc.get('balance_n')}, p = 1e-2: jam's L-BFGS stage "
            "stopped at `ftol`, then Newton stopped after k iterations; error against the fully polished state of "
            f"the same run; default: {DEFAULTS['balance']}). The linear response refuses packings whose max net "
            "force / mean contact force exceeds 1e-7 (`system.BALANCE_THRESHOLD`).",
            "",
            "| stage | max net force / <f> | wall, cumulative [s] | \\|ΔK/K\\| | \\|ΔG/G\\| | note |",
            "|---|---|---|---|---|---|",
        ]
        for r in b:
            L.append(
                f"| {r['stage']} | {r['residual']:.1e} | {r['seconds']:.2f} | {_f(r['err_K'], 2)} | "
                f"{_f(r['err_G'], 2)} | {r['note']} |"
            )
        L.append("")
    s = acc.get("solver") or []
    if s:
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
        L += [
            f"**Coarse-graining width of the point fit** (p = {acc['fit_pressure']:.0e}; the fit against the global "
            f"moduli of the same packings; default {DEFAULTS['cg_width']}: the report's own fit, time in "
            "provenance.json).",
            "",
            "| w [<d>] | fit wall [s] | K_fit | G_fit | \\|K_fit/K − 1\\| | \\|G_fit/G − 1\\| |",
            "|---|---|---|---|---|---|",
        ]
        for r in w:
            row = (
                f"{r['width']:g} | {_f(r['seconds'], 3)} | {r['K']:.4g} | {r['G']:.4g} | "
                f"{r['err_K']:.3f} | {r['err_G']:.3f}"
            )
            L.append(_table_row(row, bold=r["width"] == 1.0))
        L.append("")
    e = acc.get("ensemble") or []
    if e:
        L += [
            f"**Ensemble size** (p = {acc['fit_pressure']:.0e}): relative 95% half-width of the point-fit and of the "
            "global K, G, and the fit's distance from the global moduli; fit time (the last row is the report's own "
            "fit: its time is the fe_fit stage's in provenance.json; jam and moduli cost per realisation are there "
            "too).",
            "",
            "| realisations | fit wall [s] | K_fit ± | G_fit ± | \\|K_fit/K − 1\\| | \\|G_fit/G − 1\\| | "
            "K global ± | G global ± |",
            "|---|---|---|---|---|---|---|---|",
        ]
        for r in e:
            L.append(
                f"| {r['realisations']} | {_f(r['fit_seconds'], 3)} | {_f(r['fit_hw_K'], 2)} | "
                f"{_f(r['fit_hw_G'], 2)} | "
                f"{r['fit_err_K']:.3f} | {r['fit_err_G']:.3f} | {_f(r['glob_hw_K'], 2)} | {_f(r['glob_hw_G'], 2)} |"
            )
        L.append("")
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
    out = Path(out)
    M = data["mode"]
    n_pass = sum(c.passed for c in claims)
    cmd = (
        f"granresp validate --{M.name} --out {out}"
        if M.name in ("quick", "full")
        else f"python -c \"from granresp.validate import run_validation; run_validation('{M.name}', out='{out}')\""
    )
    L = [
        f"# granresp validation report ({M.name} mode)",
        "",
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
        "bootstrap percentiles over realisations (each pressure resampled independently).",
        "",
        f"## Claims ({n_pass} of {len(claims)} pass)",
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
        if name == "accuracy":
            continue
        pngs = [f for f in files if f.endswith(".png")]
        L += [f"**{name}** — {cap.get(name, '')} (PDF beside each PNG)", ""]
        L += [f"![{name}]({_rel(p, out)})" for p in pngs] + [""]
    L += _accuracy_section(data["accuracy"], figs, out)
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
    (out / "claims.json").write_text(
        json.dumps(
            [
                dict(
                    key=c.key,
                    what=c.what,
                    paper=c.paper,
                    value=c.value,
                    ci=list(c.ci),
                    tolerance=c.tolerance,
                    passed=c.passed,
                    used=c.used,
                    note=c.note,
                    samples=c.samples,
                )
                for c in claims
            ],
            indent=1,
            default=float,
        )
    )
    return report

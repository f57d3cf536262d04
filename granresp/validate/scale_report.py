"""The at-scale tier's section of the report: claims with their anchors, tables, figures, what is pending."""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from ..core import jsonio
from .report import verdict_paragraph, write_claims
from .statistics import ANCHOR_REFERENCES

# ---------------------------------------------------------------- the report section
BEGIN, END = "<!-- scale:begin -->", "<!-- scale:end -->"
TITLES = {
    "lengths": "Local lengths: inflation ℓ* and the dipole's ℓ_c",
    "k_local": "K from local response",
    "global": "Global response at N = 1e4 (compression: the paper's energy argument, per bond population)",
    "rim": "The rim of a clamped disk",
    "ensembles": "Fixed-cell and shear-stabilised ensembles",
    "size": "Finite size: u⊥ = L^1/2 g(ℓ*/L) (compression, fixed cell)",
    "shear_size": "Finite size under shear, shear-stabilised: L Δz against p N²",
    "deep": "Global response below the lengths' pressures",
    "fig3a": "Fig. 3a at the paper's statistics",
    "full": "The full report's length rows, judged by the anchors",
}


def _claim_rows(claims, start=1) -> list:
    from .report import _c, _ci, value_cell, verdict_cell

    lines = [
        "| # | claim | anchors / paper | ours | 95% CI | criterion | excludes (95% CI) | box-limited "
        "| N, pressures, realisations | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k, c in enumerate(claims, start):
        ex = (", ".join(c.excludes) or "none") if c.criterion.anchors() else "—"
        lines.append(
            f"| S{k} | {_c(c.what)} | {_c(c.paper)} | {_c(value_cell(c))} | {_ci(c.ci)} | {_c(c.tolerance)} | "
            f"{_c(ex)} | {'yes' if c.box_limited else 'no'} | {_c(c.used)} | {verdict_cell(c)} |"
        )
    return lines


#: the length exponents whose verdicts make the opening sentence (key stems; the plateau goes as ℓ²)
LENGTH_ROWS = ("lstar", "plateau", "dipole", "dipole_clamped", "dipole_bare")


def support_sentence(claims, n) -> str:
    """The opening sentence: what the length exponents at the largest N settle, from their verdict fields.

    Only rows fitted over box-free pressures with a number count; a box-limited or refused row is
    named as not settled. "The data support" an anchor only where some row excludes the other and
    no row excludes it."""
    rows = [c for c in claims if any(c.key == f"scale_{w}_exp_N{n}" for w in LENGTH_ROWS)]
    if not rows:
        return ""
    ok = [c for c in rows if not c.box_limited and not c.refusal]
    box = [c for c in rows if c.box_limited]
    none = [c for c in rows if c.refusal and not c.box_limited]
    rep = [c for c in ok if c.verdict == "reproduced"]
    non = [c for c in ok if c.verdict == "not reproduced"]
    und = [c for c in ok if c.verdict == "undecided"]
    paper = lambda c: any(k.startswith("paper") for k in c.excludes)  # noqa: E731 - excludes the paper's
    lerner = lambda c: any(k.startswith("Lerner") for k in c.excludes)  # noqa: E731
    for_lerner = [c for c in ok if paper(c) and not lerner(c)]
    for_paper = [c for c in ok if lerner(c) and not paper(c)]
    neither = [c for c in ok if paper(c) and lerner(c)]
    names = lambda cs: ", ".join(c.what.split(" ~ ")[0] for c in cs)  # noqa: E731
    parts = [
        f"At N = {n}, of {len(rows)} length exponents {len(ok)} are fitted over box-free pressures: "
        f"{len(rep)} reproduce the paper, {len(non)} do not, {len(und)} cannot tell"
    ]
    if box:
        parts.append(f"{len(box)} rest on lengths set by the box and decide nothing ({names(box)})")
    if none:
        parts.append(f"{len(none)} have no number ({names(none)})")
    if neither:
        parts.append(f"{len(neither)} exclude both anchors ({names(neither)})")
    if not ok:
        verdict = "no length exponent at this size is free of the box: the anchors stay undecided"
    elif for_lerner and not for_paper:
        verdict = f"the box-free rows support Lerner et al. (Δz^-1/2): {names(for_lerner)} exclude only the paper's −1"
    elif for_paper and not for_lerner:
        verdict = f"the box-free rows support the paper (1/Δz): {names(for_paper)} exclude only Lerner et al.'s −1/2"
    elif for_paper and for_lerner:
        verdict = "the box-free rows disagree (some support each anchor): undecided"
    else:
        verdict = "no box-free row supports one anchor over the other: undecided"
    return "; ".join(parts) + ". " + verdict[0].upper() + verdict[1:] + "."


def size_sentence(claims) -> str:
    """One sentence on the finite-size collapse (outlook (i)): its β against the anchors, and which
    branch of g the sizes reach (the slopes of g over the smaller and the larger half of w)."""
    by = {c.key: c for c in claims}
    b, g, gl = (by.get(k) for k in ("scale_size_collapse", "scale_size_g_exp", "scale_size_g_large"))
    if b is None or g is None or gl is None:
        return ""
    from .report import _ci, _f

    if b.refusal:
        return f"The finite-size collapse u⊥ = L^1/2 g(L Δz^β) (the paper's outlook (i)) has no β: {b.reason}."
    s = (
        f"The finite-size collapse u⊥ = L^1/2 g(L Δz^β) (the paper's outlook (i)) is best at β = {_f(b.value)} "
        f"{_ci(b.ci)} (excludes {', '.join(b.excludes) or 'no anchor'}; {b.verdict}), "
        f"with g ~ w^{_f(g.value)} {_ci(g.ci)} over the "
        f"smaller half of w and w^{_f(gl.value)} {_ci(gl.ci)} over the larger"
    )
    if b.undecided:
        s += f": {b.undecided}"
    if np.isfinite(gl.ci[0]) and gl.ci[0] > 0.25:
        # g ~ w^1/2 on every curve is u⊥ independent of L: then only the heights of the curves fix β
        s += (
            ": no size reaches the constant branch (ℓ* ≫ L), and where every curve has g ~ w^1/2 (u⊥ "
            "independent of L) the collapse measures how u⊥ grows with 1/Δz (u⊥ ~ Δz^-β/2)"
        )
    return s + "."


def record_run(folder, M, R, seconds, cache) -> list:
    """Append this run (date, wall seconds, stages executed) to ``folder/provenance.json``; its history."""
    old = Path(folder) / "provenance.json"
    history = json.loads(old.read_text()).get("history", []) if old.exists() else []
    history.append(
        dict(
            date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), seconds=round(seconds, 1), executed=len(R.executed)
        )
    )
    jsonio.write(old, dict(mode=M.name, history=history, failures=R.failures, cache=str(cache)))
    return history


def write_section(out, M, done, pending, figs, R, seconds, cache, source="", packings=None) -> Path:
    out = Path(out)
    folder = out / "scale"
    folder.mkdir(parents=True, exist_ok=True)
    claims = [c for part in done.values() for c in part[0]]
    history = record_run(folder, M, R, seconds, cache)
    cmd = "granresp validate --scale" + ("" if M.name == "scale" else f" (mode {M.name})")
    if packings is not None:
        cmd += f" --cache {cache} --packings {packings}"
    Ls = [
        BEGIN,
        "## At scale (`granresp validate --scale`)",
        "",
        f"Generated by `{cmd} --out {out}`; runs that built it (date, wall s, stages executed): "
        + "; ".join(f"{h['date']}, {h['seconds']:.0f} s, {h['executed']}" for h in history)
        + f". Cache (resumable, outside the repository): `{cache}`. Units: pressures and moduli in E* <R>, "
        "lengths in mean diameters <d>. Exponent rows give the paper's and Lerner et al.'s anchors and say which "
        "ones the 95% interval (bootstrap over realisations) excludes; every length is box-tested (the same p at "
        "two N, granresp.validate.box) and exponents are fitted over box-free pressures only. "
        + ANCHOR_REFERENCES
        + (f" {source}" if source else ""),
        "",
    ]
    if "lengths" in done:
        keys = [c.key for c in claims if c.key.startswith("scale_lstar_exp_N")]
        n_top = max((int(k.rsplit("_N", 1)[1]) for k in keys), default=M.n_large)
        Ls += [support_sentence(claims, n_top), ""]
    Ls += verdict_paragraph(claims, "S")
    if "size" in done and size_sentence(claims):
        Ls += [size_sentence(claims), ""]
    from .report import verdict_counts

    n_v = verdict_counts(claims)
    head = (
        f"### Claims at scale ({n_v['reproduced']} reproduced, {n_v['not reproduced']} not reproduced, "
        f"{n_v['undecided']} undecided of {len(claims)})"
    )
    Ls += [head, ""] + _claim_rows(claims) + [""]
    for part, (_claims, table) in done.items():
        if table or part in figs:
            Ls += [f"### {TITLES.get(part, part)}", "", *table, ""]
        Ls += [f"![{part}]({os.path.relpath(f, out)})" for f in figs.get(part, []) if f.endswith(".png")]
        Ls += [""] if part in figs else []
    if pending:
        Ls += ["### Pending (not yet computed; rerun the command to resume)", ""]
        Ls += [f"- **{k}**: {v}" for k, v in pending.items()] + [""]
    if R.failures:
        Ls += ["### Failures", ""] + [f"- {k}: {v}" for k, v in R.failures.items()] + [""]
    Ls.append(END)
    text = "\n".join(Ls)
    (folder / "SECTION.md").write_text(text)
    write_claims(folder / "claims.json", claims)
    splice(out / "REPORT.md", text)
    return folder / "SECTION.md"


def splice(report: Path, section: str, begin: str = BEGIN, end: str = END) -> None:
    """Put ``section`` into ``report`` between the markers ``begin`` and ``end`` (replacing an older
    one), else before '## Reproduce'."""
    if not report.exists():
        return
    text = report.read_text()
    if begin in text and end in text:
        a, b = text.index(begin), text.index(end) + len(end)
        text = text[:a] + section + text[b:]
    elif "## Reproduce" in text:
        i = text.index("## Reproduce")
        text = text[:i] + section + "\n\n" + text[i:]
    else:
        text = text.rstrip("\n") + "\n\n" + section + "\n"
    report.write_text(text)

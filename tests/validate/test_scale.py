"""The at-scale tier's pieces: its cache location, the conditioning bound, anchors, the rim fit, the section."""

import re
from pathlib import Path

import numpy as np
import pytest

from granresp.validate import scale, scale_analysis, scale_report
from granresp.validate.statistics import REFUSALS, VERDICTS, anchor_verdict

ROOT = Path(__file__).resolve().parents[2]


def test_the_cache_lives_under_xdg_cache_home_outside_the_repository(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert scale.default_cache() == tmp_path / "xdg" / "granresp" / "validate-scale" / "cache"
    monkeypatch.delenv("XDG_CACHE_HOME")
    c = scale.default_cache()
    assert c.is_relative_to(Path.home()) and not c.resolve().is_relative_to(ROOT)


def test_point_fit_amplification_grows_as_k_over_g_near_incompressibility():
    """Kelvin fields: the stress carries K through 1 - ν ≈ 2G/K, so A_σ ∝ K/G once K ≫ G."""
    a = [scale_analysis.point_fit_amplification(k, 1.0) for k in (1.0, 100.0, 1000.0)]
    assert 1 < a[0]["stress"] < 5  # well conditioned at K = G
    assert a[2]["stress"] / a[1]["stress"] == pytest.approx(10.0, rel=0.05)
    assert a[2]["displacement"] / a[1]["displacement"] == pytest.approx(10.0, rel=0.05)
    # scale-free: the annulus in other units gives the same numbers
    b = scale_analysis.point_fit_amplification(100.0, 1.0, r_min=30.0, r_max=200.0)
    assert b["stress"] == pytest.approx(a[1]["stress"], rel=1e-6)
    with pytest.raises(ValueError, match="K and G"):
        scale_analysis.point_fit_amplification(1.0, float("nan"))


def test_anchor_verdict_names_what_the_interval_excludes():
    v = anchor_verdict((-0.6, -0.4))
    assert v.startswith("excludes paper (-1)") and "consistent with Lerner et al. (-0.5)" in v
    assert anchor_verdict((-1.2, -0.3)).startswith("cannot tell")
    assert anchor_verdict((-0.3, -0.1)).startswith("excludes every anchor")
    assert anchor_verdict((np.nan, 1.0)) == "no interval"
    # an interval that excludes the paper's anchor does not reproduce it (however it sits to Lerner et al.'s)
    c = scale_analysis.anchored_claim("k", "what", -0.5, (-0.6, -0.4), "used", "note", 10)
    assert c.verdict == "not reproduced" and c.excludes == ["paper"]
    c = scale_analysis.anchored_claim("k", "what", -1.0, (-1.1, -0.9), "used", "note", 10)
    assert c.verdict == "reproduced" and c.excludes == ["Lerner et al."]
    assert scale_analysis.anchored_claim("k", "w", -0.7, (-1.2, -0.3), "u", "", 10).verdict == "undecided"


def test_rim_length_recovers_a_synthetic_rim():
    ell, a = 12.0, 0.9
    fits = [
        dict(clamp_radius=rc, G=2.0 * (a + ell / rc), G_ci=[2.0 * (a + ell / rc) - 1e-3, 2.0 * (a + ell / rc) + 1e-3])
        for rc in (20.0, 30.0, 45.0)
    ]
    got, ci, a0 = scale_analysis.rim_length(fits, (2.0, 1e-4), B=200)
    assert got == pytest.approx(ell / a, rel=1e-6) and a0 == pytest.approx(a, rel=1e-6)
    assert ci[0] < ell / a < ci[1]


def test_splice_replaces_the_section_between_its_markers(tmp_path):
    r = tmp_path / "REPORT.md"
    r.write_text("# report\n\n## Reproduce\n\n    cmd\n")
    one = f"{scale_report.BEGIN}\n## At scale\none\n{scale_report.END}"
    scale_report.splice(r, one)
    t = r.read_text()
    assert t.index("one") < t.index("## Reproduce")
    scale_report.splice(r, one.replace("one", "two"))
    t = r.read_text()
    assert "two" in t and "one" not in t and t.count(scale_report.BEGIN) == 1
    scale_report.splice(tmp_path / "missing.md", one)  # no report: nothing written
    assert not (tmp_path / "missing.md").exists()


def test_run_scale_refuses_unknown_modes_and_parts(tmp_path):
    with pytest.raises(ValueError, match="mode"):
        scale.run_scale("huge", out=tmp_path)
    with pytest.raises(ValueError, match="unknown part"):
        scale.run_scale("smoke", out=tmp_path, parts=["lengths", "nope"], cache=tmp_path / "c")


def test_the_smoke_tier_runs_every_part_and_a_rerun_executes_nothing(tmp_path, monkeypatch):
    import json

    out = tmp_path / "report"
    out.mkdir()
    (out / "REPORT.md").write_text("# report\n\n## Reproduce\n\n    cmd\n")
    cache = tmp_path / "cache"
    rec = tmp_path / "records"
    section = scale.run_scale("smoke", out=out, cache=cache, quiet=True, workers=1, records=rec).read_text()
    assert "Pending" not in section, section[-2000:]
    claims = {c["key"]: c for c in json.loads((out / "scale" / "claims.json").read_text())}
    assert "| 1000 | 1e-02 | 3 |" in section  # every (N, p) has its row of lengths, against their windows
    want = {
        "scale_lstar_exp_N1000",
        "scale_K_local_p1e-02",
        "scale_rim_exp",
        "scale_K_exp_shear",
        "scale_shear_stable",
        "scale_size_collapse",
        "scale_fig3a_residual",
    }
    assert want <= set(claims), sorted(set(claims))
    # jam(box="shear") leaves no packing unstable to shear
    assert claims["scale_shear_stable"]["verdict"] == "reproduced"
    assert all(c["verdict"] in VERDICTS and isinstance(c["box_limited"], bool) for c in claims.values())
    # every length is box-tested where it was measured at two sizes, each size against the next (smoke:
    # N = 500, 1000 and 1500, as 1e4, 4e4 and 1.6e5 at scale)
    assert any(k.startswith("scale_lstar_box_p") for k in claims), sorted(claims)
    assert {"scale_lstar_box_p1e-02", "scale_lstar_box_p1e-02_N1500", "scale_dipole_box_p1e-02_N1500"} <= set(claims)
    assert "| 1500 | 1e-02 | 3 |" in section and claims["scale_lstar_exp_N1500"]["refusal"]  # one pressure: no slope
    # every row: a finite value inside its own interval, or a refusal from the closed list
    for k, c in claims.items():
        if c["refusal"]:
            assert c["refusal"] in REFUSALS and c["value"] is None and c["ci"] is None and c["reason"], (k, c)
            assert c["verdict"] == "undecided", k
        else:
            assert np.isfinite(c["value"]), (k, c)
            assert c["ci"] is None or c["ci"][0] <= c["value"] <= c["ci"][1], (k, c)
    # the headline rows the smoke sizes can settle have numbers; the finite-size collapse cannot have
    # one at N = 64, 128 (L spans √2 < e: no β gives an overlap of a factor e), and says so
    # the rim: 2 realisations, ℓ_rim ≤ 0 by noise; the exponent: the smoke's lengths need not be box-free
    headline = want - {"scale_size_collapse", "scale_rim_exp", "scale_lstar_exp_N1000"}
    assert not [k for k in headline if claims[k]["refusal"]], {k: claims[k]["refusal"] for k in headline}
    assert claims["scale_size_collapse"]["refusal"] == "no_overlap"
    assert claims["scale_size_g_exp"]["refusal"] == "depends_on_refused"
    assert claims["scale_rim_exp"]["refusal"] in ("", "nonpositive", "box_limited")
    assert claims["scale_lstar_exp_N1000"]["refusal"] in ("", "box_limited")
    assert not re.search(r"\bnan\b", section, re.IGNORECASE)  # no NaN reaches the report
    # the report names every anchor it judges against
    for who in ("Ellenbroek, Somfai", "Lerner, DeGiuli", "Goodrich, Ellenbroek & Liu", "Goodrich, Liu & Nagel"):
        assert who in section, who
    assert (out / "scale" / "figures" / "scale_lengths.png").exists()
    scale.run_scale("smoke", out=out, cache=cache, quiet=True, workers=1)
    prov = json.loads((out / "scale" / "provenance.json").read_text())
    assert prov["history"][-1]["executed"] == 0  # resumed from the cache: nothing recomputed
    # computing no part renders every part from the cache alone
    again = scale.run_scale("smoke", out=out, cache=cache, quiet=True, workers=1, parts=[]).read_text()
    assert "Pending" not in again and again.count("| S") == section.count("| S")
    text = (out / "REPORT.md").read_text()
    assert text.count(scale_report.BEGIN) == 1 and text.index("At scale") < text.index("## Reproduce")
    # the records written by the first run: one per realisation of every (N, p) but N_mid's; read back
    # (merged seed by seed, not through the ensembles' cache) they give the same section
    M = scale.SCALE_MODES["smoke"]
    want_n = sum(M.realisations * len(ps) for n, ps in M.length_sizes if n != M.n_mid)
    assert len(list((rec / "lengths_record").iterdir())) == want_n
    claims0 = json.loads((out / "scale" / "claims.json").read_text())
    claims0_by = {c["key"]: c for c in claims0}
    read = []
    monkeypatch.setattr(scale, "lengths_data", lambda P, g: read.append(g) or scale_analysis.lengths_data(P, g))
    from_rec = scale.run_scale("smoke", out=out, cache=cache, quiet=True, workers=1, parts=[], records=rec)
    assert read == [True] * sum(len(ps) for n, ps in M.length_sizes if n == M.n_mid)  # N_mid only

    def body(t):
        return re.sub(r"runs that built it[^.]*\.", "", t)

    assert body(from_rec.read_text()) == body(again)
    assert json.loads((out / "scale" / "claims.json").read_text()) == claims0
    # the largest size's section from the records alone: its box tests are the tier's own
    from granresp.validate.records import record_key, seed_scene
    from granresp.validate.records_report import records_section

    big, sizes = M.n_huge, (M.n_large, M.n_huge)
    sec = records_section(rec, out, sizes, M.huge_pressures, mode="smoke", bulk_mode="smoke").read_text()
    assert f"## Length scales at N = {big} against N = {M.n_large}" in sec and "Pending" not in sec
    # the section names the command that rebuilds it, whole
    pressures_s = " ".join(f"{p:.0e}" for p in M.huge_pressures)
    command = f"python validation/scale_chain.py --n {big} --sizes {M.n_large} {big} --pressures {pressures_s} "
    assert f"`{command}--bootstrap {M.n_bootstrap} --section {out} --records {rec}`" in sec
    mine = {c["key"]: c for c in json.loads((out / "records_lengths" / "claims.json").read_text())}
    boxes = [k for k in mine if "_box_p" in k]
    assert boxes and all(k.endswith(f"_N{big}") for k in boxes), boxes
    for k in boxes:
        assert (mine[k]["value"], mine[k]["verdict"], mine[k]["box_limited"]) == (
            claims0_by[k]["value"],
            claims0_by[k]["verdict"],
            claims0_by[k]["box_limited"],
        ), k
    assert (out / "REPORT.md").read_text().count("<!-- records-lengths:begin -->") == 1
    # an ensemble short of a realisation is left out (refused: nothing left at N_huge), unless asked for
    one = scale.lengths_scene(tmp_path, cache, big, M.huge_pressures[0], 1, M.correlation_bins, False)
    (rec / "lengths_record" / f"{record_key(scale.plan(seed_scene(one, 0)))}.npz").unlink()
    with pytest.raises(ValueError, match="every realisation"):
        records_section(rec, out, sizes, M.huge_pressures, mode="smoke", bulk_mode="smoke")
    sec = records_section(rec, out, sizes, M.huge_pressures, mode="smoke", bulk_mode="smoke", partial=True)
    assert "**Partial ensembles**" in sec.read_text() and "2 of 3 realisations recorded" in sec.read_text()
    assert f"--records {rec} --partial`" in sec.read_text()
    # a record kept under an older code version moves to the current key, recomputed from the cache
    # and checked equal; one the current code computes otherwise is refused, and nothing moves
    from granresp.validate.records import KIND, rekey_records
    from granresp.workflow.cache import Cache

    sc_large = scale.lengths_scene(tmp_path, cache, M.n_large, M.huge_pressures[0], 1, M.correlation_bins, False)
    sets = [[scale.plan(seed_scene(sc_large, s))] for s in range(2)]
    store, old = Cache(rec), "0" * 24
    for ps in sets:
        key = record_key(ps[0])
        value = store.get(KIND, key)[1]
        store.put(KIND, record_key(ps[0], old), value, lineage={KIND: old})
        store.path(KIND, key).unlink()
    bad = store.get(KIND, record_key(sets[1][0], old))[1]
    bad["delta_z"] = [x + 1e-12 for x in bad["delta_z"]]
    store.put(KIND, record_key(sets[1][0], old), bad, lineage={KIND: old})
    with pytest.raises(ValueError, match="computes another"):
        rekey_records(rec, KIND, sets, old)
    assert not store.has(KIND, record_key(sets[0][0]))
    store.path(KIND, record_key(sets[1][0], old)).unlink()
    got = rekey_records(rec, KIND, sets, old)
    assert got == dict(moved=1, verified=1, current=0, absent=1), got
    assert store.has(KIND, record_key(sets[0][0]))
    assert rekey_records(rec, KIND, sets, old) == dict(moved=0, verified=0, current=1, absent=1)


def test_the_support_sentence_follows_from_the_verdict_fields():
    mk = scale_analysis.anchored_claim
    claims = [
        mk("scale_lstar_exp_N40000", "ℓ* ~ Δz^c", -0.5, (-0.6, -0.4), "", "", 10),
        mk("scale_dipole_exp_N40000", "ℓ_c ~ Δz^c", -0.55, (-0.7, -0.45), "", "", 10),
        mk("scale_dipole_bare_exp_N40000", "bare ~ Δz^c", -1.0, (-1.2, -0.8), "", "", 10, box_limited=True),
        mk("scale_dipole_exp_N10000", "other N", -1.0, (-1.1, -0.9), "", "", 10),
    ]
    s = scale_report.support_sentence(claims, 40000)
    assert s.startswith(
        "At N = 40000, of 3 length exponents 2 are fitted over box-free pressures: "
        "0 reproduce the paper, 2 do not, 0 cannot tell; 1 rest on lengths set by the box"
    )
    assert s.endswith("The box-free rows support Lerner et al. (Δz^-1/2): ℓ*, ℓ_c exclude only the paper's −1.")
    # a box-free row that excludes Lerner et al.'s anchor too: the rows disagree, nothing is supported
    claims.append(
        mk(
            "scale_plateau_exp_N40000",
            "plateau",
            -2.0,
            (-2.2, -1.8),
            "",
            "",
            10,
            {"paper (ℓ*²)": -2.0, "Lerner et al. (ℓ_c²)": -1.0},
        )
    )
    assert scale_report.support_sentence(claims, 40000).endswith("(some support each anchor): undecided.")
    # a row between the anchors excludes both: it supports neither
    between = [mk("scale_lstar_exp_N40000", "ℓ*", -0.7, (-0.8, -0.6), "", "", 10)]
    s = scale_report.support_sentence(between, 40000)
    assert "1 exclude both anchors (ℓ*)" in s and s.endswith("supports one anchor over the other: undecided.")
    box_only = [mk("scale_lstar_exp_N40000", "ℓ*", np.nan, (np.nan, np.nan), "", "", 0, None, "box_limited", True)]
    assert "No length exponent at this size is free of the box" in scale_report.support_sentence(box_only, 40000)
    assert scale_report.support_sentence(claims, 123) == ""


def test_the_size_sentence_says_which_branch_of_g_the_sizes_reach():
    from granresp.validate.statistics import Claim, anchored

    mk = scale_analysis.anchored_claim
    collapse = mk("scale_size_collapse", "β", 0.93, (0.8, 1.09), "", "", 10, {"paper": 1.0, "Lerner": 0.5})
    branches = {"w^1/2": 0.5, "constant": 0.0}
    small = Claim("scale_size_g_exp", "g small", "1/2", 0.58, (0.52, 0.67), anchored(branches), "", "", 10)

    def large(v, ci):
        return Claim(
            "scale_size_g_large", "g large", "0", v, ci, anchored(dict(reversed(branches.items()))), "", "", 10
        )

    s = scale_report.size_sentence([collapse, small, large(0.45, (0.4, 0.5))])
    assert "β = 0.93 [0.8, 1.09] (excludes Lerner; reproduced)" in s, s
    assert "no size reaches the constant branch" in s
    s = scale_report.size_sentence([collapse, small, large(0.02, (-0.1, 0.1))])  # a crossover seen
    assert "no size reaches" not in s and s.endswith("over the larger.")
    assert scale_report.size_sentence([collapse, small]) == ""


def test_a_peak_at_the_edge_of_its_window_is_a_lower_bound():
    """r⁴C with a hump at 7 <d> and a box-artefact rise towards the reach: the window keeps the hump."""
    r = np.geomspace(1.0, 40.0, 20)
    y = np.exp(-(np.log(r / 7.0) ** 2) / 0.3) + 0.5 + 0.002 * r**2  # hump, plateau, rise near L/2
    edges = np.geomspace(0.9, 44.0, 21)

    def profile(C):  # a cached correlation stage's value
        return [dict(edges=edges, count=np.full(20, 50.0), C=C, r=r, r4C=r**4 * C)]

    corr = profile(y / r**4)
    assert scale_analysis.correlation_peak(corr, [0]) > 30  # unwindowed: the artefact wins
    got = scale_analysis.correlation_peak(corr, [0], r_max=14.0)
    assert got == pytest.approx(7.0, rel=0.08)
    e = {"peak_window": {"dipole": 14.0}, "delta_z": np.ones(1), "correlation": {"dipole": corr}}
    assert not scale_analysis.censored(e, "dipole")
    # r⁴C ∝ r: no hump inside any window — the last bin inside it, a bound
    e["correlation"]["dipole"] = profile(r**-3.0)
    assert scale_analysis.censored(e, "dipole")
    # a hump that is a bin's value exactly (no parabola opening downwards) is a bound even inside the window
    flat = np.where(np.abs(r - 7.0) < 1.0, 1.0, 0.5)
    e["correlation"]["dipole"] = profile(flat / r**4)
    assert scale_analysis.correlation_bound(e["correlation"]["dipole"], [0], 14.0)
    assert scale_analysis.censored(e, "dipole")


def test_a_claim_has_a_finite_value_inside_its_interval_or_a_listed_refusal():
    from granresp.validate.statistics import Claim, at_most, refused, within

    t = within(0.5, 0.1)
    ok = Claim("k", "w", "p", 0.5, (0.45, 0.55), t, "u")
    assert ok.verdict == "reproduced" and not ok.refusal and ok.reason == ""
    with pytest.raises(ValueError, match="without a refusal"):
        Claim("k", "w", "p", float("nan"), (0.4, 0.6), t, "u")
    with pytest.raises(ValueError, match="not one of"):
        refused("k", "w", "p", t, "u", "it broke")
    out = Claim("k", "w", "p", 0.7, (0.4, 0.6), t, "u")  # a biased estimator at this sample size
    assert out.refusal == "outside_interval" and out.verdict == "undecided" and "0.7" in out.note
    none = Claim("k", "w", "p", 3.0, (float("nan"), float("nan")), at_most(3.0), "u")  # a count: no interval
    assert none.verdict == "reproduced" and not none.refusal


def test_refused_rows_are_null_in_json_and_a_reason_in_the_tables(tmp_path):
    import json

    from granresp.validate.report import claims_table, write_claims
    from granresp.validate.statistics import Claim, at_most, refused

    t = at_most(3.0)
    rows = [refused("k", "w", "p", t, "u", "no_overlap"), Claim("c", "w", "p", 2.0, (np.nan, np.nan), t, "u")]
    write_claims(tmp_path / "c.json", rows)
    got = json.loads((tmp_path / "c.json").read_text())  # strict JSON: no NaN token
    assert got[0]["value"] is None and got[0]["ci"] is None and got[0]["refusal"] == "no_overlap"
    assert got[0]["reason"] == REFUSALS["no_overlap"] and got[1]["ci"] is None and got[1]["value"] == 2.0
    text = "\n".join(claims_table(rows))
    assert REFUSALS["no_overlap"] in text and "undecided (no number" in text and not re.search(r"\bnan\b", text)


def test_estimators_refuse_with_the_reason_not_a_nan():
    assert scale_analysis.slope_refusal([0.1, 0.01], [1.0, -2.0]) == "nonpositive"
    assert scale_analysis.slope_refusal([0.1, 0.01], [1.0, np.nan]) == "undefined_length"
    assert scale_analysis.slope_refusal([0.1, 0.1], [1.0, 2.0]) == "few_points"
    assert scale_analysis.slope_refusal([0.1, 0.01], [1.0, 2.0]) == ""
    # a rim length ≤ 0 at one pressure (G_fit/G rising with R_c): the exponent is refused as such
    M = scale.SCALE_MODES["smoke"]
    mid = {p: {"G": [1.0, 1.0], "delta_z": [dz, dz]} for p, dz in ((1e-2, 0.5), (1e-3, 0.2))}

    def fits(slope):
        ci = lambda g: [g - 0.01, g + 0.01]  # noqa: E731
        return [{"clamp_radius": r, "G": 1 + slope / r, "G_ci": ci(1 + slope / r)} for r in (5.0, 10.0)]

    claims, _ = scale_analysis.analyse_rim(M, mid, {1e-2: fits(2.0), 1e-3: fits(-3.0)}, 50, f_star=1.0)
    assert claims[0].refusal == "nonpositive"
    claims, _ = scale_analysis.analyse_rim(M, mid, {1e-2: fits(2.0), 1e-3: fits(5.0)}, 50, f_star=1.0)
    assert not claims[0].refusal and claims[0].ci[0] <= claims[0].value <= claims[0].ci[1]
    # a rim as wide as the box-free fraction of the smallest clamp allows is the clamp's: box-limited
    claims, table = scale_analysis.analyse_rim(M, mid, {1e-2: fits(2.0), 1e-3: fits(5.0)}, 50, f_star=0.3)
    assert claims[0].refusal == "box_limited" and claims[0].box_limited and claims[0].verdict == "undecided"
    assert "box |" in table[3]


def test_the_lengths_part_runs_on_packing_files_and_names_them(tmp_path):
    """--packings: the lengths part reads DIR/N{n}/p{p:.0e}/*.npz instead of jamming; an (N, p) without
    files is pending, by name, and the section says where its packings came from."""
    import granresp

    M = scale.SCALE_MODES["smoke"]
    files = tmp_path / "packings" / f"N{M.n_mid}" / "p1e-02"
    files.mkdir(parents=True)
    for seed in range(M.realisations):
        granresp.jam(M.n_mid, 1e-2, seed=100 + seed).save(files / f"s{seed}.npz")
    out = tmp_path / "report"
    section = scale.run_scale(
        "smoke",
        out=out,
        cache=tmp_path / "cache",
        quiet=True,
        workers=1,
        parts=["lengths"],
        packings=tmp_path / "packings",
    ).read_text()
    assert f"| {M.n_mid} | 1e-02 | {M.realisations} |" in section
    assert f"| {M.n_mid} | 1e-01 |" not in section  # no files there: not jammed instead
    assert f"no packing files in {tmp_path / 'packings'} for N = {M.n_mid}, p = 1e-01" in section
    assert f"ran on the packing files of `{tmp_path / 'packings'}`" in section and "--packings" in section

"""The bulk-length analysis (granresp.validate.bulk) and its report section, on synthetic ensembles of known exponents.

Each (N, p) ensemble is built with lengths that follow a chosen power of Δz (with scatter over
realisations), or that scale with the box: the analysis must recover the exponent, clear the
box-free lengths, refuse the box-set ones, and the section's sentence must follow from the rows.
"""

import re

import numpy as np
import pytest

from granresp.validate.bulk import (
    BULK,
    BULK_MODES,
    analyse_bulk,
    bulk_censored,
    bulk_data,
    bulk_statuses,
    bulk_value,
)
from granresp.validate.length_scales import _Row, answer_sentence, length_rows, write_section

PRESSURES = (1e-2, 1e-3, 1e-4, 1e-5)
SIDES = {10000: 48.0, 40000: 96.0}  # L/2 in <d>


def _dipole_profile(ell, half_side, bins=24):
    """A pooled-profile dict whose r⁴C(r) peaks at ``ell`` (a log-normal bump)."""
    edges = np.geomspace(1.0, 0.4 * 2 * half_side, bins + 1)
    r = np.sqrt(edges[1:] * edges[:-1])
    r4c = np.exp(-((np.log(r) - np.log(ell)) ** 2) / 0.5)
    return {"edges": edges, "count": np.full(bins, 50.0), "C": r4c / r**4, "r": r, "r4C": r4c}


def _compliance(ell, side, R, rng):
    """Ratios M(q)/M0 = 1 - (q ell)^2 on the harmonics (1, 2, 4, ... 32) of a cell of side ``side``."""
    n = np.array([1, 2, 3, 4, 6, 8, 12, 16, 24, 32], float)
    lam = np.repeat(side / n, 2)  # (n, 0) and (0, n)
    q = 2 * np.pi / lam
    base = 1 - (q * ell) ** 2
    ratio = base[None, :] * (1 + 0.002 * rng.standard_normal((R, len(lam))))
    return {"wavelength": lam, "ratio": ratio}


def ensemble(n, p, R=12, box_set=(), seed=0, unresolved=False):
    """One synthetic (N, p) ensemble: ℓ_L ~ Δz^-1, ℓ_T ~ Δz^-1/2, ω* ~ Δz, crossovers ~ ℓ_T and ℓ_L,
    dipole ℓ_c ~ Δz^-1/2; a quantity in ``box_set`` is instead a fixed fraction of the box."""
    # the same draws at every N: the two sizes of a box-free length then agree but for resampling
    rng = np.random.default_rng(seed + int(-np.log10(p) * 7))
    dz = 3.0 * p ** (1 / 3) * (1 + 0.02 * rng.standard_normal(R))
    hs = SIDES[n]
    scatter = lambda: 1 + 0.03 * rng.standard_normal(R)  # noqa: E731
    ellL, ellT = 0.5 / dz * scatter(), 0.8 / np.sqrt(dz) * scatter()
    if "ell_L" in box_set:
        ellL = 0.3 * hs * scatter()
    if "ell_T" in box_set:
        ellT = 0.3 * hs * scatter()
    ell_c = float(np.mean(1.2 / np.sqrt(dz)))
    return dict(
        n=n,
        delta_z=dz,
        pressure=np.full(R, p),
        half_side=hs,
        stable=np.ones(R, bool),
        omega_star_reduced=0.4 * dz * scatter(),
        omega_star_error_reduced=np.zeros(R),
        omega_resolved=np.full(R, not unresolved),
        length_L=ellL,
        length_T=ellT,
        c_L=np.ones(R),
        c_T=np.ones(R),
        compliance={
            "transverse": _compliance(float(np.mean(ellT)) * 0.3, 2 * hs, R, rng),
            "longitudinal": _compliance(float(np.mean(ellL)) * 0.3, 2 * hs, R, rng),
        },
        dipoles=[_dipole_profile(ell_c * (1 + 0.03 * rng.standard_normal()), hs) for _ in range(R)],
        # without prestress: ℓ_c ~ Δz^-1 (another exponent than with it, so that the two are told apart)
        dipoles_bare=[
            _dipole_profile(0.3 / float(np.mean(dz)) * (1 + 0.03 * rng.standard_normal()), hs) for _ in range(R)
        ],
        peak_window=0.35 * hs,
    )


def data(**kw):
    return {(n, p): ensemble(n, p, **kw) for n in SIDES for p in PRESSURES}


@pytest.fixture(scope="module")
def free_result():
    return analyse_bulk(data(), B=200)


def _claim(claims, key):
    return next(c for c in claims if c.key == key)


def test_exponents_of_box_free_lengths_are_recovered(free_result):
    claims, table, per, st = free_result
    expect = {"ell_L": -1.0, "ell_T": -0.5, "omega_star": 1.0, "cross_T": -0.5, "cross_L": -1.0}
    for which, slope in expect.items():
        c = _claim(claims, f"bulk_{which}_exp_N40000")
        assert not c.box_limited, which
        assert c.ci[0] <= slope <= c.ci[1], (which, c.value, c.ci)
        assert c.verdict == "reproduced", (which, c.verdict, c.why)
    # the dipole's synthetic ℓ_c ~ Δz^-1/2 (its binned peak estimator is biased by ~2 %): the paper's −1 excluded
    d = _claim(claims, "bulk_dipole_images_exp_N40000")
    assert "paper" in d.excludes and abs(d.value + 0.5) < 0.03, (d.value, d.ci)
    assert d.verdict == "not reproduced"
    # without prestress (synthetic ℓ_c ~ Δz^-1): its own row, its own exponent
    b = _claim(claims, "bulk_dipole_bare_images_exp_N40000")
    assert "Lerner et al." in b.excludes and abs(b.value + 1.0) < 0.04 and b.verdict == "reproduced", (b.value, b.ci)


def test_box_tests_clear_lengths_that_agree_at_two_sizes(free_result):
    _, _, _, st = free_result
    for which in ("ell_L", "ell_T", "dipole_images"):
        assert all(t.free for t in st[which].tests), which
        assert st[which].free_pressures(40000) == sorted(PRESSURES)
    # at p = 1e-2 the crossover lies below the shortest wavelength of the larger cell (L/32 = 6 <d>): a bound
    for which in ("cross_T", "cross_L"):
        t = {t.p: t for t in st[which].tests}
        assert t[1e-2].claim.refusal == "censored" and st[which].limited[(40000, 1e-2)]
        assert all(t[p].free for p in PRESSURES[1:]), which
    assert st["omega_star"] is st["ell_T"]


def test_lengths_set_by_the_box_decide_nothing():
    claims, _, _, st = analyse_bulk(data(box_set=("ell_T",)), B=200)
    assert all(not t.free for t in st["ell_T"].tests)
    for n in SIDES:
        c = _claim(claims, f"bulk_ell_T_exp_N{n}")
        assert c.box_limited and c.verdict == "undecided"
        # ω* moves with ℓ_T's box: its exponent is refused too
        assert _claim(claims, f"bulk_omega_star_exp_N{n}").box_limited
    assert not _claim(claims, "bulk_ell_L_exp_N40000").box_limited


def test_an_unresolved_omega_star_is_a_bound():
    e = ensemble(10000, 1e-5, unresolved=True)
    assert bulk_censored(e, "omega_star") and bulk_censored(e, "ell_T")
    assert not bulk_censored(e, "cross_T")
    st = bulk_statuses({(10000, 1e-5): e, (40000, 1e-5): ensemble(40000, 1e-5)}, B=50)
    assert st["ell_T"].limited[(10000, 1e-5)]


def test_long_waves_are_taken_over_the_packings_stable_to_shear():
    e = ensemble(10000, 1e-5)
    full = bulk_value(e, np.arange(12), "ell_T")
    e["stable"][:3] = False
    e["length_T"][:3] = np.nan  # no real c_T where a direction has a negative long-wave modulus
    assert bulk_value(e, np.arange(12), "ell_T") == pytest.approx(np.mean(e["length_T"][3:]))
    assert bulk_value(e, np.arange(12), "ell_T") != full
    assert np.isnan(bulk_value(e, np.arange(3), "ell_T"))  # none stable among these
    assert np.isfinite(bulk_value(e, np.arange(3), "omega_star"))  # ω* is every packing's


def test_bulk_value_refuses_an_unknown_quantity():
    with pytest.raises(KeyError, match="unknown bulk quantity"):
        bulk_value(ensemble(10000, 1e-2), [0, 1], "ell_X")


def test_the_crossover_follows_the_synthetic_ratio():
    e = ensemble(40000, 1e-3)
    # exact: 1 - (q ell)^2 = 0.9 at q ell = sqrt(0.1); λ*/2π = 1/q*, within the log interpolation
    ell = float(np.mean(e["length_T"])) * 0.3
    v = bulk_value(e, np.arange(len(e["delta_z"])), "cross_T")
    assert v == pytest.approx(ell / np.sqrt(0.1), rel=0.08)


def _row(key, ci, box=False):
    v = float(np.mean(ci)) if np.all(np.isfinite(ci)) else float("nan")
    return _Row(key, f"{key} ~ Δz^c", "", "", v, ci, {}, [], box, "", "", "")


def test_the_answer_sentence_follows_the_rows():
    rows = [
        _row("bulk_ell_L_exp_N40000", (-1.2, -0.8)),
        _row("bulk_ell_T_exp_N40000", (-0.6, -0.4)),
        _row("scale_lstar_exp_N40000", (-1.1, -0.4)),
        _row("scale_dipole_exp_N40000", (np.nan, np.nan), box=True),
        _row("bulk_omega_star_exp_N40000", (0.9, 1.1)),
        _row("bulk_cross_T_exp_N40000", (-0.6, 0.1)),  # admits -1/2 but also 0: no support
    ]
    s = answer_sentence(rows)
    assert "Of 5 length exponents, 4 are fitted" in s
    assert "1 admit a length that does not diverge" in s and "bulk_cross_T" in s
    assert "1 support Δz^-1" in s and "bulk_ell_L" in s
    assert "1 support Δz^-1/2" in s and "bulk_ell_T" in s
    assert "1 admit both" in s
    assert "1 rest on lengths set by the box" in s
    assert "the bulk rows support Δz^-1 and Δz^-1/2 (two lengths)" in s
    assert "the rows measured about a clamp decide neither" in s
    # a length squared (the inflation plateau) is read against −2 and −1
    sq = _row("scale_plateau_exp_N40000", (-2.2, -1.8))
    sq.power = 2
    assert "support Δz^-1 " in answer_sentence([sq]) + " "
    # with every row box-set nothing is answered
    s = answer_sentence([_row("bulk_ell_L_exp_N40000", (np.nan, np.nan), box=True)])
    assert "undecided" in s and "two lengths" not in s


def test_the_section_carries_every_length_with_its_fields(tmp_path, free_result):
    claims, table, per, st = free_result
    scale = [
        {
            "key": "scale_lstar_exp_N40000",
            "what": "inflation half-rise ℓ* (clamped) ~ Δz^c at N = 40000",
            "value": -0.67,
            "ci": [-0.80, -0.56],
            "accepted": [-1.0, -1.0],
            "alternatives": {"Lerner et al.": -0.5},
            "excludes": ["paper", "Lerner et al."],
            "box_limited": False,
            "verdict": "not reproduced",
            "why": "the 95% interval excludes the accepted values",
            "used": "N = 40000",
        }
    ]
    rows = length_rows([c for c in claims if "_exp_N" in c.key], scale, "the at-scale tier")
    assert len(rows) == len(BULK) * len(SIDES) + 1

    class R:
        executed, failures = [], {}

    from granresp.validate.bulk import BULK_MODES

    path = write_section(tmp_path, BULK_MODES["smoke"], rows, claims, table, [], [], R, 1.0, tmp_path / "c")
    text = path.read_text()
    assert f"--cache {tmp_path / 'c'} --out {tmp_path}" in text  # the command that reproduces it
    assert text.startswith("<!-- lengths:begin -->") and text.rstrip().endswith("<!-- lengths:end -->")
    for r in rows:
        assert r.what.split(" ~ ")[0] in text
    assert "inflation half-rise ℓ* (clamped)" in text and "the at-scale tier" in text
    assert (tmp_path / "lengths" / "claims.json").exists()


def test_the_smoke_tier_runs_end_to_end_and_a_rerun_executes_nothing(tmp_path, monkeypatch):
    from granresp.validate import length_scales
    from granresp.validate.length_scales import run_lengths

    out, cache, rec = tmp_path / "out", tmp_path / "cache", tmp_path / "records"
    (out / "scale").mkdir(parents=True)
    (out / "REPORT.md").write_text("# report\n\n## Reproduce\n")
    text = run_lengths("smoke", out=out, cache=cache, quiet=True, workers=1, records=rec).read_text()
    assert "## Length scales near jamming" in text
    for bl in BULK.values():
        assert bl.what in text
    rows = __import__("json").loads((out / "lengths" / "claims.json").read_text())
    assert {r["key"] for r in rows} >= {f"bulk_{w}_exp_N512" for w in BULK}
    assert all({"verdict", "box_limited"} <= set(r) for r in rows)
    assert "<!-- lengths:begin -->" in (out / "REPORT.md").read_text()
    assert (out / "lengths" / "figures" / "length_scales.png").exists()
    prov = __import__("json").loads((out / "lengths" / "provenance.json").read_text())
    run_lengths("smoke", out=out, cache=cache, quiet=True, workers=1)
    again = __import__("json").loads((out / "lengths" / "provenance.json").read_text())
    assert len(again["history"]) == len(prov["history"]) + 1 and again["history"][-1]["executed"] == 0
    # the bulk records the first run wrote, one per realisation of each (N, p): read back (merged seed by
    # seed, not through the ensembles' cache) they give the same section
    M = BULK_MODES["smoke"]
    assert len(list((rec / "bulk_record").iterdir())) == sum(r * len(ps) for _, ps, r in M.sizes)
    claims0 = (out / "lengths" / "claims.json").read_text()
    read = []
    monkeypatch.setattr(length_scales, "bulk_data", lambda *a: read.append(a) or bulk_data(*a))
    from_rec = run_lengths("smoke", out=out, cache=cache, quiet=True, workers=1, records=rec).read_text()
    assert read == []

    def body(t):
        return re.sub(r"runs \(date[^.]*\.", "", t)

    assert body(from_rec) == body(text)
    assert (out / "lengths" / "claims.json").read_text() == claims0

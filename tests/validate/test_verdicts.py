"""The verdict rule and the box tests on synthetic ensembles with known exponents and known box effects.

The rule (granresp.validate.statistics.judge) was fixed before any new number was looked at; these
tests check it says "reproduced" where the synthetic truth is the paper's, "not reproduced" where it
is not, and "undecided" only where the synthetic data cannot tell — and that the box tests
(granresp.validate.box) find the pressures at which a saturating length is set by the box.
"""

import numpy as np
import pytest

from granresp.validate.box import box_status
from granresp.validate.scale_analysis import exponent_claim
from granresp.validate.statistics import (
    ANCHORS,
    Claim,
    Criterion,
    anchored,
    at_least,
    at_most,
    bootstrap,
    judge,
    loglog_slope,
    within,
)

PRESSURES = (1e-2, 1e-3, 1e-4, 1e-5)


def synthetic(ns, c_true, realisations=20, noise=0.1, box=None, seed=0, pressures=PRESSURES):
    """``(n, p) -> e``: per-realisation lengths ℓ = 0.5 Δz^c_true × log-normal noise.

    ``box``: the fraction b of the reach R = 0.25 √N at which the observed length saturates,
    ℓ_obs = ℓ / sqrt(1 + (ℓ / (b R))²) (None: no box effect)."""
    rng = np.random.default_rng(seed)
    out = {}
    for n in ns:
        R = 0.25 * np.sqrt(n)
        for p in pressures:
            dz = 3.0 * p ** (1 / 3) * (1 + 0.02 * rng.standard_normal(realisations))
            ell = 0.5 * dz**c_true * np.exp(noise * rng.standard_normal(realisations))
            if box is not None:
                ell = ell / np.sqrt(1 + (ell / (box * R)) ** 2)
            out[(n, p)] = dict(n=n, pressure=np.full(realisations, p), delta_z=dz, ell=ell, reach=R)
    return out


def mean_length(e, idx):
    return float(np.mean(e["ell"][idx]))


def study(data, B=300):
    st = box_status(data, mean_length, lambda e: e["reach"], B, "syn", "synthetic ℓ")
    claims = {}
    for n in sorted({n for n, _ in data}):
        ens = {p: e for (m, p), e in data.items() if m == n}
        left = {p: st.why[(n, p)] for p in st.limited_pressures(n)}
        claims[n] = exponent_claim(f"syn_N{n}", "ℓ ~ Δz^c", ens, mean_length, B, ANCHORS, st.free_pressures(n), left)
    return st, claims


# ---------------------------------------------------------------- the rule itself
def test_judge_on_anchors():
    crit = anchored(ANCHORS)
    assert judge(-1.0, (-1.1, -0.9), crit) == ("reproduced", judge(-1.0, (-1.1, -0.9), crit)[1])
    assert judge(-0.5, (-0.6, -0.4), crit)[0] == "not reproduced"
    assert judge(-0.7, (-1.2, -0.3), crit)[0] == "undecided"  # admits both
    assert judge(-0.2, (-0.3, -0.1), crit)[0] == "not reproduced"  # excludes both: not the paper's
    assert judge(-1.0, (-1.1, -0.9), crit, box_limited=True)[0] == "undecided"
    assert judge(np.nan, (np.nan, np.nan), crit, refusal="few_points")[0] == "undecided"


def test_judge_on_bands_and_bounds():
    band = within(0.38, 0.06)  # implicit alternatives 0.26 and 0.50
    assert judge(0.379, (0.378, 0.380), band)[0] == "reproduced"
    assert judge(0.40, (0.30, 0.55), band)[0] == "undecided"  # admits 0.50
    assert judge(0.20, (0.15, 0.25), band)[0] == "not reproduced"
    assert judge(0.1, (0.05, 0.15), at_most(0.2))[0] == "reproduced"
    assert judge(0.18, (0.1, 0.3), at_most(0.2))[0] == "undecided"
    assert judge(0.4, (0.3, 0.5), at_most(0.2))[0] == "not reproduced"
    assert judge(5.0, (4.0, 6.0), at_least(1.0))[0] == "reproduced"
    # no interval (a count): the value itself is judged
    assert judge(0.0, (np.nan, np.nan), at_most(0.0))[0] == "reproduced"
    assert judge(2.0, (np.nan, np.nan), at_most(0.0))[0] == "not reproduced"
    assert judge(0.1, (np.nan, np.nan), at_most(0.5), undecided="noise")[0] == "undecided"


def test_an_exact_anchor_needs_an_alternative_and_a_claim_a_criterion():
    with pytest.raises(ValueError, match="alternatives"):
        Criterion(1.0, 1.0, "= 1")
    with pytest.raises(TypeError, match="Criterion"):
        Claim("k", "w", "p", 1.0, (0.9, 1.1), "|ours − 1| ≤ 0.1", "u")


def test_excludes_names_the_anchors_outside_the_interval():
    c = Claim("k", "w", "p", -0.55, (-0.65, -0.45), anchored(ANCHORS), "u")
    assert c.excludes == ["paper"] and c.verdict == "not reproduced"


# ---------------------------------------------------------------- synthetic ensembles
def test_the_paper_s_truth_is_reproduced_and_the_alternative_s_is_not():
    _, paper = study(synthetic((10000, 40000), -1.0))
    _, lerner = study(synthetic((10000, 40000), -0.5, seed=1))
    assert [c.verdict for c in paper.values()] == ["reproduced", "reproduced"]
    assert [c.verdict for c in lerner.values()] == ["not reproduced", "not reproduced"]
    assert all(not c.box_limited for c in (*paper.values(), *lerner.values()))


def test_data_that_cannot_tell_are_undecided():
    # two pressures a decade apart and a wide spread between realisations: every interval admits both
    # anchors (or, in the box test, both the packing's 1 and the box's 2)
    for seed in range(3):
        data = synthetic((10000, 40000), -1.0, noise=1.5, pressures=(1e-3, 1e-4), seed=10 + seed)
        _, cl = study(data)
        assert all(c.verdict == "undecided" for c in cl.values()), [(c.value, c.ci, c.why) for c in cl.values()]


def test_a_length_set_by_the_box_is_found_and_left_out():
    # saturation at 0.3 of the reach: at N = 1e4 (R = 25) ℓ = 0.5 Δz^-1 reaches it below p ~ 1e-4
    data = synthetic(
        (10000, 40000), -1.0, box=0.3, realisations=40, noise=0.05, seed=3, pressures=(1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
    )
    st, cl = study(data)
    assert st.limited[(10000, 1e-6)] and not st.limited[(10000, 1e-2)]
    assert 0 < st.f_star < 0.3
    # fitted over every pressure, the saturated small box says "not the paper's" — wrongly
    ens = [data[(10000, p)] for p in (1e-2, 1e-3, 1e-4, 1e-5, 1e-6)]
    naive = loglog_slope([np.mean(e["delta_z"]) for e in ens], [np.mean(e["ell"]) for e in ens])
    assert naive > -0.9
    # over its box-free pressures only, the verdict is the truth's, or undecided — never "not reproduced"
    assert cl[10000].verdict in ("reproduced", "undecided")
    assert cl[10000].verdict == "reproduced" or cl[10000].box_limited
    assert cl[40000].verdict == "reproduced"


def test_three_sizes_are_tested_pairwise_and_the_largest_clears_what_the_others_cannot():
    """Of N = 1e4, 4e4, 1.6e5 at a pressure, each size is tested against the next larger one: the
    length saturating at 0.3 of the reach is set by the box at 1e4 and 4e4 at low p, and the largest
    box, where the next-smaller one agrees with it, is box-free there — never by a 1e4-vs-1.6e5 test."""
    ps = (1e-2, 1e-3, 1e-4, 1e-5)
    data = synthetic((10000, 40000, 160000), -1.0, box=0.3, realisations=40, noise=0.05, seed=3, pressures=ps)
    st, cl = study(data)
    pairs = sorted((t.p, t.n_small, t.n_large) for t in st.tests)
    assert pairs == sorted((p, a, b) for p in ps for a, b in ((10000, 40000), (40000, 160000)))
    keys = {t.claim.key for t in st.tests}
    assert len(keys) == len(st.tests) and "syn_box_p1e-04_N160000" in keys and "syn_box_p1e-04" in keys
    assert st.limited[(10000, 1e-5)] and not st.limited[(10000, 1e-2)]
    # every (N, p) the truth leaves free of the box by a wide margin (ℓ < f* R at the largest N) is free
    assert not st.limited[(160000, 1e-2)] and not st.limited[(160000, 1e-3)]
    assert "agree" in st.why[(40000, 1e-2)] or "below the box-free fraction" in st.why[(40000, 1e-2)]
    assert cl[160000].verdict == "reproduced"
    # a size that agrees with the smaller box but fails against the larger is not cleared by the first test
    for (n, p), lim in st.limited.items():
        mine = [t for t in st.tests if t.p == p and n in (t.n_small, t.n_large)]
        if any(t.failed for t in mine) and not lim:
            assert "below the box-free fraction" in st.why[(n, p)]


def test_a_length_set_by_the_box_everywhere_is_refused_as_box_limited():
    data = synthetic((10000, 40000), -1.0, box=0.02, realisations=40, noise=0.05, seed=4)
    _, cl = study(data)
    for c in cl.values():
        assert c.box_limited and c.refusal == "box_limited" and c.verdict == "undecided"


def test_the_bootstrap_interval_of_a_slope_covers_the_truth():
    """Coverage of the expanded percentile bootstrap over realisations (each pressure resampled) on
    400 synthetic ensembles with a known exponent: close to its nominal 95%."""
    rng = np.random.default_rng(5)
    hits = 0
    trials = 400
    dz = np.array([0.3, 0.1, 0.03, 0.01])
    for t in range(trials):
        ell = [0.5 * d**-1.0 * np.exp(0.3 * rng.standard_normal(20)) for d in dz]

        def stat(idx, ell=ell):
            return loglog_slope(dz, [np.mean(e[i]) for e, i in zip(ell, idx)])

        _, (lo, hi), _ = bootstrap([20] * 4, stat, 200, seed=t)
        hits += lo <= -1.0 <= hi
    # binomial s.e. 0.011 at 400 trials; the plain percentile interval gives 0.922 here (it under-covers:
    # validation/bootstrap_coverage.py), the expanded one 0.950
    assert 0.93 <= hits / trials <= 0.98

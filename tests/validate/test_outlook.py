"""The paper's outlook (ii) rows (granresp.validate.outlook) on synthetic ensembles and on real packings.

Synthetic: Δz = A u^c × log-normal noise over a ladder of overlaps, so the claim's verdict is known —
c = β/2 is reproduced, the power laws' c = 1/2 is not, and two realisations per overlap still give an
interval while one does not.
"""

import numpy as np
import pytest

import granresp
from granresp.validate.outlook import LADDERS, outlook_claims, outlook_data, outlook_lines
from granresp.validate.statistics import DZ_OVERLAP_RELATIVE_TOL


def synthetic(beta, c, refs, realisations=10, noise=0.05, seed=0, n=1000):
    rng = np.random.default_rng(seed)
    ens = []
    for r in refs:
        u = r * (1 + 0.01 * rng.standard_normal(realisations))
        dz = 2.0 * u**c * np.exp(noise * rng.standard_normal(realisations))
        ens.append(
            dict(
                beta=beta,
                delta_ref=r,
                n=n,
                u=u,
                delta_z=dz,
                pressure=np.full(realisations, 0.1),
                residual=np.full(realisations, 1e-12),
                floor=np.full(realisations, 1e-12),
                K=np.ones(realisations),
                G=np.full(realisations, 0.1),
            )
        )
    return ens


@pytest.mark.parametrize("beta, refs", LADDERS)
def test_the_prediction_is_reproduced_where_it_holds_and_not_where_the_power_law_does(beta, refs):
    (ok,) = outlook_claims({beta: synthetic(beta, beta / 2, refs)}, 400)
    assert ok.key == f"outlook_dz_beta{beta:g}"
    assert ok.verdict == "reproduced", ok.why
    assert ok.ci[0] <= beta / 2 <= ok.ci[1] and "contains β/2" in ok.note
    assert "power law (1/2)" in ok.excludes
    (power,) = outlook_claims({beta: synthetic(beta, 0.5, refs)}, 400)
    assert power.verdict == "not reproduced", power.why
    assert power.ci[0] <= 0.5 <= power.ci[1]


def test_the_tolerance_is_the_power_law_rows_relative_one_and_an_exact_miss_is_said():
    beta, refs = LADDERS[1]
    c = beta / 2 * (1 + 0.6 * DZ_OVERLAP_RELATIVE_TOL)  # inside the band, clearly off β/2
    (cl,) = outlook_claims({beta: synthetic(beta, c, refs, noise=0.01)}, 400)
    assert cl.criterion.lo == pytest.approx(beta / 2 * (1 - DZ_OVERLAP_RELATIVE_TOL))
    assert cl.criterion.hi == pytest.approx(beta / 2 * (1 + DZ_OVERLAP_RELATIVE_TOL))
    assert cl.verdict == "reproduced" and "excludes β/2" in cl.note
    c = beta / 2 * (1 + 2 * DZ_OVERLAP_RELATIVE_TOL)  # beyond the band
    (cl,) = outlook_claims({beta: synthetic(beta, c, refs, noise=0.01)}, 400)
    assert cl.verdict == "not reproduced"


def test_too_few_overlaps_or_realisations_refuse_the_row():
    beta, refs = LADDERS[0]
    (one,) = outlook_claims({beta: synthetic(beta, beta / 2, refs[:1])}, 100)
    assert one.refusal == "few_points" and np.isnan(one.value)
    (single,) = outlook_claims({beta: synthetic(beta, beta / 2, refs, realisations=1)}, 100)
    assert single.refusal == "few_points"
    assert outlook_claims({}, 100) == []


def test_outlook_data_reads_real_packings_and_refuses_mixed_laws():
    pks = [granresp.jam(64, 0.1, law="exponential", beta=2.0, delta_ref=0.04, seed=s) for s in (0, 1)]
    m = [{"reduced": {"K": 1.0, "G": 0.5}}] * 2
    d = outlook_data(pks, m)
    assert d["beta"] == 2.0 and d["delta_ref"] == 0.04 and d["n"] == 64
    c = pks[0].backbone
    assert d["u"][0] == pytest.approx(np.mean(c.delta / (pks[0].radii[c.i] + pks[0].radii[c.j])), rel=1e-14)
    assert np.all(d["residual"] <= 2 * d["floor"])
    other = granresp.jam(64, 0.1, law="exponential", beta=2.0, delta_ref=0.02, seed=0)
    with pytest.raises(ValueError, match="one law"):
        outlook_data([pks[0], other], m)
    lines = outlook_lines({2.0: [d]})
    assert lines[0].startswith("| β | delta_ref") and "| 2 | 0.04 | 2 |" in lines[2]

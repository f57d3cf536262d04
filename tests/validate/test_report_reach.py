"""The validation report's recipes and opening: no number a law cannot support, no bold FAIL a size cannot settle."""

import numpy as np

from granresp.validate import studies as S
from granresp.validate.report import REACH_REALISATIONS, _recipes_section
from granresp.validate.runner import MODES

RS = np.array([2, 3, 4, 6, 8])


def hw(obs, n, b, a=0.05, cpu=1.0):
    """Half-widths ``a R^b`` of ``obs`` at ``N = n`` (a synthetic study: the fitted law is exact)."""
    med = a * RS.astype(float) ** b
    return S.HalfWidths(obs, n, RS, med, 0.9 * med, 1.1 * med, 0.4, False, cpu, S.fit_power_law(RS, med))


def section(hws):
    return "\n".join(_recipes_section({"halfwidths": hws, "bias": [], "p_min": 1e-5}, MODES["quick"]))


def rows(text, words):
    return [ln for ln in text.splitlines() if ln.startswith(f"| {words}")]


def test_a_flat_noise_decay_gets_no_number():
    # G's half-width barely falls with R (R^-0.04): carried to ±0.01 the law asks ~1e19 realisations
    text = section([hw("K_exp", n, -0.5) for n in (256, 512)] + [hw("G_exp", n, -0.04) for n in (256, 512)])
    g = rows(text, "G exponent")
    assert g and all("beyond reach" in ln and "barely falls" in ln for ln in g), g
    assert not any(any(c.isdigit() for c in ln.split("|")[4] + ln.split("|")[5]) for ln in g), g
    assert "e+" not in text  # no astronomical R or CPU anywhere
    k = rows(text, "K exponent")
    assert k and not any("beyond reach" in ln for ln in k)  # the central-limit law keeps its numbers


def test_realisations_far_past_the_measured_ones_get_no_number():
    # R^-0.3 is a resolved decay, but ±0.003 from 0.05 at R = 8 needs ~1e4 realisations: beyond reach
    text = section([hw("K_exp", n, -0.3) for n in (256, 512)])
    k = {ln.split("|")[2].strip(): ln for ln in rows(text, "K exponent") if ln.split("|")[3].strip() == "256"}
    assert "beyond reach" in k["0.003"] and f"> {min(REACH_REALISATIONS, 100 * 8)}" in k["0.003"]
    assert "beyond reach" not in k["0.03"]  # R = 8 here: within reach


def claim(key, value, ci, tolerance, passed):
    from granresp.validate.statistics import Claim

    return Claim(key, key, "paper", value, ci, tolerance, passed, "N = 500; 4 realisations each")


def test_a_failure_whose_interval_reaches_the_accepted_values_is_not_settled():
    from granresp.validate.report import claims_table, settled

    cs = [
        claim("a", 0.37, (0.36, 0.38), "|ours − 0.38| ≤ 0.06", True),
        claim("wide", 0.08, (-0.14, 0.54), "|ours − 0.38| ≤ 0.06", False),  # reaches [0.32, 0.44]
        claim("far", 0.82, (0.79, 0.84), "|ours − 1| ≤ 0.15", False),  # wholly below 0.85
        claim("neg", -0.19, (-0.26, -0.15), "|ours − -0.333333| ≤ 0.1", False),  # reaches -0.233
        claim("most", 0.61, (0.33, 0.67), "≤ 0.5", False),
        claim("least", 0.7, (0.6, 0.8), "≥ 0.85", False),
        claim("ci", 1.2, (0.9, 1.6), "lower CI bound > 1", False),
        claim("ci_out", 0.6, (0.5, 0.9), "lower CI bound > 1", False),
        claim("nan", 0.7, (np.nan, np.nan), "≤ 0.5", False),  # no interval: a failure stays a failure
    ]
    got = {c.key: settled(c) for c in cs}
    assert got == {
        "a": True,
        "wide": False,
        "far": True,
        "neg": False,
        "most": False,
        "least": True,
        "ci": False,
        "ci_out": True,
        "nan": True,
    }
    table = claims_table(cs)[2:]
    assert [("not settled at this size" in r, "**FAIL**" in r) for r in table] == [
        (not got[c.key], not c.passed and got[c.key]) for c in cs
    ]
    # a refused row (no number) is neither a failure nor unsettled: it says why it has no number
    from granresp.validate.statistics import refused

    row = claims_table([refused("r", "r", "paper", "≤ 0.5", "N = 500", "no_overlap")])[2]
    assert "refused" in row and "FAIL" not in row and "not settled" not in row


def test_the_report_opens_with_the_rows_its_sizes_cannot_settle():
    from granresp.validate.report import _settled_paragraph

    cs = [
        claim("a", 0.37, (0.36, 0.38), "|ours − 0.38| ≤ 0.06", True),
        claim("wide", 0.08, (-0.14, 0.54), "|ours − 0.38| ≤ 0.06", False),
        claim("far", 0.82, (0.79, 0.84), "|ours − 1| ≤ 0.15", False),
    ]
    text = " ".join(_settled_paragraph(cs, MODES["quick"]))
    assert text.startswith("**Row 2 is not settled at this mode's sizes**")
    assert f"N = {MODES['quick'].n_global} global" in text and "(row 3)" in text
    assert _settled_paragraph(cs[:1] + cs[2:], MODES["quick"]) == []


def test_a_nearly_flat_law_does_not_overflow_the_recipes():
    # R^-0.002: the realisations for ±0.003 from 0.05 overflow a float (1e600); still no number, no crash
    text = section([hw("K_exp", n, -0.002) for n in (256, 512)])
    k = rows(text, "K exponent")
    assert k and all("beyond reach" in ln for ln in k)

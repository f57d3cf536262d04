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

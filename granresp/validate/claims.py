"""The claims of the validation report, computed from the cached study results.

``data`` is the dict :func:`granresp.validate.runner.run_validation` assembles:
``glob``/``loc`` map each pressure of the main Hertz ensemble to its
per-realisation arrays (:func:`granresp.validate.data.hertz_data`), ``harmonic``
the harmonic control per pressure, ``unstressed`` and ``crystal`` flat arrays
over packings. Every exponent is the least-squares slope of the logarithms
of the ensemble means at each pressure; its 95% interval is a bootstrap over
realisations (:func:`granresp.validate.statistics.bootstrap`). Point-fit moduli carry
their own bootstrap over realisations (from ``fit_moduli``); an exponent of
them draws one resample per pressure.
"""

from __future__ import annotations

import numpy as np

from ..core.bootstrap import interval, resample
from ..response.boundary import Clamped
from ..response.rings import (
    RingStats,
    collapse_exponent,
    combine,
    crossover_length,
    fit_amplitude,
    plateau,
)
from .outlook import outlook_claims
from .statistics import (
    ANCHORED,
    DZ_OVERLAP_RELATIVE_TOL,
    Claim,
    anchored,
    at_least,
    at_most,
    bootstrap,
    loglog_slope,
    refused,
    within,
)

ALPHA_PEAK_HALF_WIDTH = np.pi / 20  # |α - π/2| < π/20: the peak window (uniform P(α) puts 10% there)


def _used(ens, n, what="realisations"):
    ps = [float(np.mean(e["pressure"])) for e in ens]
    r = sorted({len(e["pressure"]) for e in ens})
    return f"N = {n}; p = {min(ps):.0e} … {max(ps):.0e} ({len(ps)} pressures); {'/'.join(map(str, r))} {what} each"


def _exp_claim(key, what, paper, ref, tol, ens, xkey, ykey, n_boot, n, note="", xf=None, yf=None):
    """Exponent of <y> against <x> over pressures (x, y keys or functions of one pressure's dict and indices)."""
    xf = xf or (lambda e, i: float(np.mean(e[xkey][i])))
    yf = yf or (lambda e, i: float(np.mean(e[ykey][i])))
    # the pressures of the fit: those whose ensemble means (all realisations) have a logarithm. Fixed
    # here, and said in the note: a slope over whichever pressures a resample leaves positive (what
    # loglog_slope would do) silently changes the fit range from resample to resample
    full = [np.arange(len(e["pressure"])) for e in ens]
    mx, my = [np.array([f(e, i) for e, i in zip(ens, full)]) for f in (xf, yf)]
    keep = np.isfinite(mx) & (mx > 0) & np.isfinite(my) & (my > 0)
    if not keep.all():
        name = ykey or "the statistic"
        left = ", ".join(f"{float(np.mean(e['pressure'])):.0e}" for e, k in zip(ens, keep) if not k)
        note = "; ".join(
            x for x in (note, f"p = {left} left out of the fit: the ensemble mean of {name} is not positive there") if x
        )
    sub = [e for e, k in zip(ens, keep) if k]
    if len(sub) < 2:
        why = "nonpositive" if not keep.all() else "few_points"
        return refused(key, what, paper, within(ref, tol), _used(ens, n), why, note)

    def stat(idx):
        x, y = [xf(e, i) for e, i in zip(sub, idx)], [yf(e, i) for e, i in zip(sub, idx)]
        # a resample whose mean is not positive at a pressure of the fit has no slope (NaN: not counted)
        if min(x) <= 0 or min(y) <= 0:
            return float("nan")
        return loglog_slope(x, y)

    v, ci, ns = bootstrap([len(e["pressure"]) for e in sub], stat, n_boot)
    return Claim(key, what, paper, v, ci, within(ref, tol), _used(sub, n), note, ns)


def _sorted(d):
    return [d[p] for p in sorted(d)]


def _pooled_alpha(e, ld, i):
    h = sum(e[ld][j]["alpha_counts"] for j in i)
    return h / h.sum()


def peak_position(pdf) -> float:
    """Position of the maximum of a histogram on [0, π], as a fraction of π: the vertex of the parabola
    through the highest bin and its two neighbours (sub-bin, so not quantised to half a bin); the
    highest bin's centre where it is the first or last bin, or the parabola does not open downwards."""
    pdf = np.asarray(pdf, float)
    nb = len(pdf)
    k = int(np.argmax(pdf))
    if 0 < k < nb - 1:
        a, b, c = pdf[k - 1 : k + 2]
        curv = a - 2 * b + c
        if curv < 0:
            return float((k + 0.5 + 0.5 * (a - c) / curv) / nb)
    return float((k + 0.5) / nb)


def _peak_weight(pdf):
    c = (np.arange(len(pdf)) + 0.5) * np.pi / len(pdf)
    return float(pdf[np.abs(c - np.pi / 2) < ALPHA_PEAK_HALF_WIDTH].sum())


def _peak_growth(e_lo, e_hi, ld, i_lo, i_hi):
    """Weight of P(α) within π/2 ± π/20 at the lowest p over that at the highest p.

    Where no contact of the highest-p realisations falls in the window (compression at
    high p, few realisations: its P(α) sits near π), that weight counts as half a
    contact's (a continuity correction): the ratio stays finite, and is then a lower
    bound of the growth."""
    h_hi = sum(e_hi[ld][j]["alpha_counts"] for j in i_hi)
    w_hi = max(_peak_weight(h_hi / h_hi.sum()), 0.5 / h_hi.sum())
    return _peak_weight(_pooled_alpha(e_lo, ld, i_lo)) / w_hi


def compute_claims(data) -> list:
    """All claims (list of :class:`granresp.validate.statistics.Claim`), in report order.

    Parameters
    ----------
    data : dict
        What :func:`granresp.validate.run_validation` collected: ``mode``, ``glob``, ``loc``,
        ``sizes``, ``harmonic``, ``unstressed``, ``crystal``, ``outlook``, ``accuracy``,
        ``statistics``, ``failures``.

    Returns
    -------
    list of Claim
        One per row of the report's claims table, each with its value, interval and verdict.
    """
    M = data["mode"]
    B = 50 if M.name == "smoke" else 400  # claim resamples (cheap: no refits)
    out = []
    G = _sorted(data["glob"])
    L = _sorted(data["loc"])
    ng = G[0]["n"] if G else 0
    nl = L[0]["n"] if L else 0
    if len(G) >= 2:
        out.append(
            _exp_claim(
                "K_exp_global",
                "K ~ p^a, global compression",
                "a = 0.38 ± 0.03 (theory 1/3)",
                0.38,
                0.06,
                G,
                "pressure",
                "K",
                B,
                ng,
                "tolerance: twice the paper's error bar",
            )
        )
        out.append(
            _exp_claim(
                "G_exp_global",
                "G ~ p^b, global shear",
                "b = 0.70 ± 0.08 (theory 2/3)",
                0.70,
                0.16,
                G,
                "pressure",
                "G",
                B,
                ng,
                "tolerance: twice the paper's error bar",
            )
        )
    if len(L) >= 2:
        out += _point_fit_claims(L, data["loc"], B, nl)
    if len(G) >= 2:
        out.append(
            _exp_claim(
                "dz_exp",
                "Δz ~ p^c (Hertz)",
                "c = 1/3",
                1 / 3,
                0.05,
                G,
                "pressure",
                "delta_z",
                B,
                ng,
                "Δz = z − 4 over non-rattlers",
            )
        )
        out.append(
            _exp_claim(
                "dz_overlap_exp",
                "Δz ~ δ^c (δ: mean overlap / <d>)",
                "c = 1/2",
                0.5,
                0.5 * DZ_OVERLAP_RELATIVE_TOL,
                G,
                "overlap",
                "delta_z",
                B,
                ng,
            )
        )
        out.append(
            _exp_claim(
                "GK_dz_exp",
                "G/K ~ Δz^c",
                "c = 1",
                1.0,
                0.15,
                G,
                None,
                None,
                B,
                ng,
                xf=lambda e, i: float(np.mean(e["delta_z"][i])),
                yf=lambda e, i: float(np.mean(e["G"][i]) / np.mean(e["K"][i])),
            )
        )
        out += _alpha_claims(G, B, ng)
        out += _displacement_claims(G, B, ng)
        out += _energy_claims(G, B, ng)
    if len(L) >= 1:
        out += _fig3a_claim(data["loc"], M.fig3a_pressure, nl)
    if len(L) >= 2:
        out += _ring_claims(L, B, nl)
    out += _control_claims(data, B)
    out += outlook_claims(data.get("outlook", {}), B)
    return out


# ---------------------------------------------------------------- point fits (Fig. 2a)
def _point_fit_claims(L, loc, B, n):
    fits = [e["fit"] for e in L]
    P = np.array([float(np.mean(e["pressure"])) for e in L])
    rng = np.random.default_rng(1)
    res = []
    for k, (name, paper, ref, tol) in enumerate(
        (("K", "a = 0.38 ± 0.03", 0.38, 0.06), ("G", "b = 0.70 ± 0.08", 0.70, 0.16))
    ):
        v = loglog_slope(P, [f[name] for f in fits])
        boots = [np.asarray(f["bootstrap"], float) for f in fits]
        # per replica, one sample of each pressure's own fit bootstrap
        picked = np.column_stack(
            [b[d[:, 0], k] for b, d in zip(boots, resample([len(b) for b in boots], B, rng, sizes=1))]
        )
        s = np.array([loglog_slope(P, row) for row in picked])
        s = s[np.isfinite(s)]
        ci = tuple(interval(s))
        res.append(
            Claim(
                f"{name}_exp_pointfit",
                f"{name} ~ p^{'a' if k == 0 else 'b'}, point-response fits",
                paper + " (fig. 2a squares)",
                v,
                ci,
                within(ref, tol),
                _used(L, n),
                f"fit_moduli, {fits[0].get('boundary', Clamped.name)} geometry, Gaussian CG w = <d>",
                len(s),
            )
        )
    # agreement of the two methods on the same packings: the global moduli of the packings that were fitted
    both = sorted(loc)
    for k, name in enumerate(("K", "G")):
        ratios = np.array([loc[p]["fit"][name] / np.mean(loc[p][name]) for p in both])
        bad = ~(np.isfinite(ratios) & (ratios > 0))
        # a ratio <= 0 (a mean global G <= 0: shear-unstable packings) has no logarithm: no geometric mean
        v = float(np.exp(np.mean(np.log(ratios)))) if not bad.any() else float("nan")
        at = ", ".join(f"{p:.0e}" for p in np.array(both)[bad])
        why = f"no geometric mean: the ratio is not positive at p = {at}; " if bad.any() else ""
        bs = [np.asarray(loc[p]["fit"]["bootstrap"], float) for p in both]
        gs = [np.asarray(loc[p][name], float) for p in both]
        # per replica and pressure: one sample of the fit's own bootstrap, then a resample of the global moduli
        draws = resample(
            [m for b, g in zip(bs, gs) for m in (len(b), len(g))], B, rng, sizes=[m for g in gs for m in (1, len(g))]
        )
        r = np.column_stack(
            [b[db[:, 0], k] / g[dg].mean(axis=1) for b, g, db, dg in zip(bs, gs, draws[::2], draws[1::2])]
        )
        with np.errstate(invalid="ignore"):
            s = np.exp(np.log(r).mean(axis=1))
        s = s[np.isfinite(s)]  # a resampled non-positive G (shear-unstable packing) has no log
        ci = tuple(interval(s)) if not bad.any() else (np.nan, np.nan)
        per = ", ".join(f"{p:.0e}: {r:.2f}" for p, r in zip(both, ratios))
        res.append(
            Claim(
                f"{name}_fit_over_global",
                f"{name}(point fit) / {name}(global), geometric mean over p",
                '1 ("agree very well quantitatively")',
                v,
                ci,
                within(1.0, 0.15),
                _used([loc[p] for p in both], n),
                f"{why}per pressure {per}; global moduli of the fitted packings themselves (fit and global "
                "resampled independently: a conservative interval); "
                f"{fits[0].get('boundary', Clamped.name)} geometry. Point fits need the "
                "fitting annulus well beyond the grain-scale disorder; near jamming the periodic K is "
                "ill-conditioned (near incompressibility) and a clamped disk's pinned rim over-estimates G "
                "(granresp.fit.point; system sizes and realisations at which the fits agree: "
                "validation/benchmarks/RESULTS.md, section 'Point fits against the global moduli')",
                len(s),
                refusal="nonpositive" if bad.any() else "",
            )
        )
    return res


# ---------------------------------------------------------------- P(α) (Fig. 2c, d)
def _alpha_claims(G, B, n):
    groups = [len(e["pressure"]) for e in G]
    hi, lo = len(G) - 1, 0  # G sorted by pressure, ascending
    res = []

    def at(k, f):
        return lambda idx: f(idx[k])

    nb = len(G[0]["simple_shear"][0]["alpha_counts"])
    tv = at(hi, lambda i: 0.5 * float(np.abs(_pooled_alpha(G[hi], "simple_shear", i) - 1 / nb).sum()))
    v, ci, ns = bootstrap(groups, tv, B)
    res.append(
        Claim(
            "alpha_shear_flat_high_p",
            f"P(α) under shear flat at the highest p ({G[hi]['pressure'].mean():.0e}):"
            " total-variation distance from 1/π",
            "flat (0)",
            v,
            ci,
            at_most(0.2, "≤ 0.2 (compression at high p: ≫)"),
            _used(G, n),
            f"{nb} bins on [0, π]",
            ns,
        )
    )

    def mode_at(k):
        def f(i):
            return peak_position(_pooled_alpha(G[k], "compression", i))

        return f

    v, ci, ns = bootstrap(groups, at(hi, mode_at(hi)), B)
    note = ""
    edge = (nb - 0.5) / nb  # peak_position of a maximum in the last bin: the bin's centre, censored
    if v == edge and ci[0] == ci[1] == edge:
        # every resample's maximum is in the last bin: the position is known to the bin only
        v, ci = 1.0 - 1.0 / nb, (1.0 - 1.0 / nb, 1.0)
        note = (
            f"the maximum lies in the last of {nb} bins in the sample and in every resample: "
            f"a bound (≥ {v:.3g}), the interval the bin"
        )
    res.append(
        Claim(
            "alpha_comp_peak_pi_high_p",
            "P(α) under compression peaked at π at the highest p: position of the maximum / π",
            "1 (peak at π)",
            v,
            ci,
            at_least(0.85),
            _used(G, n),
            note,
            ns,
        )
    )
    for ld, name in (("simple_shear", "shear"), ("compression", "compression")):
        v, ci, ns = bootstrap(groups, at(lo, lambda i, ld=ld: abs(peak_position(_pooled_alpha(G[lo], ld, i)) - 0.5)), B)
        res.append(
            Claim(
                f"alpha_{ld}_peak_half_pi_low_p",
                f"P(α), {name}, lowest p ({G[lo]['pressure'].mean():.0e}): |position of the maximum / π − 1/2|",
                "0 (peak at π/2)",
                v,
                ci,
                at_most(0.05),
                _used(G, n),
                "",
                ns,
            )
        )
        v, ci, ns = bootstrap(groups, lambda idx, ld=ld: _peak_growth(G[lo], G[hi], ld, idx[lo], idx[hi]), B)
        res.append(
            Claim(
                f"alpha_{ld}_peak_grows",
                f"P(α), {name}: weight within π/2 ± π/20 at lowest / highest p",
                "> 1 (peak grows as p → 0)",
                v,
                ci,
                at_least(1.0, "95% CI above 1"),
                _used(G, n),
                "uniform P(α) puts 0.1 there",
                ns,
            )
        )
        res.append(
            _exp_claim(
                f"peak_width_{ld}",
                f"peak width: median |u∥/u⊥| ~ p^c ({name})",
                "c = 1/3 (insets)",
                1 / 3,
                0.1,
                G,
                None,
                None,
                B,
                n,
                xf=lambda e, i: float(np.mean(e["pressure"][i])),
                yf=lambda e, i, ld=ld: float(np.mean([e[ld][j]["ratio"] for j in i])),
            )
        )
    return res


def _displacement_claims(G, B, n):
    res = []
    pk = G[0]["packings"][0]
    L = float(np.sqrt(abs(np.linalg.det(pk.cell)))) / (2 * pk.mean_radius)
    fs = (
        f"u in <d>, per unit strain γ. Finite size: at the lowest p 1/Δz = {1 / np.mean(G[0]['delta_z']):.0f} <d> "
        f"against L = {L:.0f} <d>; u⊥ stops growing once ℓ* ~ 1/Δz reaches L (the paper's crossover)"
    )
    for ld, name, cpar, cperp in (
        ("simple_shear", "shear", 1 / 6, -1 / 6),
        ("compression", "compression", 0.0, -1 / 3),
    ):
        for comp, c in (("u_perp", cperp), ("u_par", cpar)):
            sym = "u⊥" if comp == "u_perp" else "u∥"
            res.append(
                _exp_claim(
                    f"{comp}_{ld}",
                    f"median |{sym}|/γ ~ p^c ({name}; Fig. 2b scaling)",
                    f"c = {_frac(c)}",
                    c,
                    0.1,
                    G,
                    None,
                    None,
                    B,
                    n,
                    xf=lambda e, i: float(np.mean(e["pressure"][i])),
                    yf=lambda e, i, ld=ld, comp=comp: float(np.mean([e[ld][j][comp] for j in i])),
                    note=fs,
                )
            )
    return res


def _energy_claims(G, B, n):
    """The paper's energy argument for compression u⊥ (its "Scaling of P(α) and P(u⊥)"), put to the data.

    The argument balances ``k u∥²`` against ``(f/r) u⊥²`` bond by bond (u∥/u⊥ ~ √δ ~ p^1/3) and, with
    ``K γ² ~ k u∥²`` under compression, gets u⊥ ~ p^-1/3. Under compression only some bonds are
    transverse (the π/2 peak of P(α)); the others keep an affine u∥ ~ γ. So the rows test, per bond
    population (:func:`granresp.validate.data._strain_scalars`): u⊥ of the peak bonds ~ p^-1/3;
    their two energy terms in balance (E⊥/E∥ ~ p^0); the weight outside the peak finite under
    compression (~ p^0) and vanishing as Δz ~ p^1/3 under shear (the paper's "Linear response")."""
    res = []
    x = lambda e, i: float(np.mean(e["pressure"][i]))  # noqa: E731

    def mean_of(ld, f):
        return lambda e, i: float(np.mean([f(e[ld][j]) for j in i]))

    if "peak_fraction" not in G[0]["compression"][0]:
        return res  # responses summarised by an older code: no per-population terms
    for key, what, paper, ref, tol, ld, f in (
        (
            "u_perp_peak_compression",
            "median |u⊥|/γ of the bonds in the π/2 peak ~ p^c (compression)",
            "c = −1/3 (energy balance in the peak)",
            -1 / 3,
            0.1,
            "compression",
            lambda r: r["u_perp_peak"],
        ),
        (
            "energy_ratio_peak_compression",
            "E⊥/E∥ of the bonds in the π/2 peak ~ p^c (compression)",
            "c = 0 (k u∥² ~ (f/r) u⊥² bond by bond)",
            0.0,
            0.1,
            "compression",
            lambda r: r["e_perp_peak"] / r["e_par_peak"],
        ),
        (
            "off_peak_weight_compression",
            "weight of P(α) outside π/2 ± π/20 ~ p^c (compression)",
            "c = 0 (a finite fraction stays affine-like)",
            0.0,
            0.1,
            "compression",
            lambda r: 1 - r["peak_fraction"],
        ),
        (
            "off_peak_weight_simple_shear",
            "weight of P(α) outside π/2 ± π/20 ~ p^c (shear)",
            "c = 1/3 (vanishes as Δz)",
            1 / 3,
            0.1,
            "simple_shear",
            lambda r: 1 - r["peak_fraction"],
        ),
    ):
        res.append(_exp_claim(key, what, paper, ref, tol, G, None, None, B, n, xf=x, yf=mean_of(ld, f)))
    return res


def energy_table(G) -> list:
    """Per pressure, the compression response's bond populations: the π/2 peak's weight, median u⊥
    of the peak, the other bonds and all, and E⊥/E∥ of each population (energies per γ²)."""
    if "peak_fraction" not in G[0]["compression"][0]:
        return []

    def mean(r, f):
        return float(np.mean([f(x) for x in r]))

    def share(x):  # the peak bonds' part of the energy E∥ − E⊥
        total = x["e_par_peak"] + x["e_par_off"] - x["e_perp_peak"] - x["e_perp_off"]
        return (x["e_par_peak"] - x["e_perp_peak"]) / total

    rows = []
    for e in G:
        r = e["compression"]
        pks = e.get("packings", [])
        # float64: how well each packing is balanced, against the round-off floor at its overlaps
        balance = (
            f"{max(pk.relative_residual for pk in pks):.1e} / {np.median([pk.balance_floor for pk in pks]):.1e}"
            if pks
            else "—"
        )
        rows.append(
            f"| {np.mean(e['pressure']):.0e} | {np.mean(e['overlap']):.2e} | {balance} | "
            f"{mean(r, lambda x: x['peak_fraction']):.3f} | "
            f"{mean(r, lambda x: x['u_perp_peak']):.3g} | {mean(r, lambda x: x['u_perp_off']):.3g} | "
            f"{mean(r, lambda x: x['u_perp']):.3g} | {mean(r, lambda x: x['e_perp_peak'] / x['e_par_peak']):.3g} | "
            f"{mean(r, lambda x: x['e_perp_off'] / x['e_par_off']):.3g} | {mean(r, share):.3f} |"
        )
    return [
        "| p | mean overlap δ/<d> | force residual (largest) / its float64 floor (median) "
        "| compression: weight in π/2 ± π/20 | u⊥ peak | u⊥ other | u⊥ all | E⊥/E∥ peak | E⊥/E∥ other "
        "| peak's share of the energy |",
        "|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
        "u⊥: median |u⊥|/γ in <d>; E∥ = ½ Σ k u∥², E⊥ = ½ Σ (f/r) u⊥² per γ² over each population; the energy "
        "is E∥ − E⊥ (the paper's eq. 1), so a population whose E⊥ exceeds its E∥ has a negative share. Means over "
        "realisations. Force residual: largest net force on a non-rattler over the mean contact force "
        "(granresp.Packing.relative_residual), against the float64 floor of that ratio at the packing's "
        "overlaps (granresp.Packing.balance_floor): where the two meet, float64 balances the packing no better.",
    ]


def _frac(c):
    return {1 / 6: "1/6", -1 / 6: "−1/6", -1 / 3: "−1/3", 0.0: "0", 1 / 3: "1/3"}.get(c, f"{c:g}")


# ---------------------------------------------------------------- Fig. 3a and rings (Fig. 3b-d)
def _ci_text(ci) -> str:
    return f"[{ci[0]:.3g}, {ci[1]:.3g}]" if np.all(np.isfinite(ci)) else "no interval"


#: the largest relative RMS misfit of the fitted FE stress that counts as "fit well"
MISFIT_BOUND = 0.5


def noise_limited(noise: float, bound: float = MISFIT_BOUND) -> str:
    """Why a misfit cannot be judged against ``bound`` ("" if it can): the realisations' noise floor
    alone (relative s.e. of the mean σ) reaches half the bound, so a misfit at the bound could be
    noise and one below it need not be the model's."""
    if not np.isfinite(noise):
        return "no noise floor (one realisation): a misfit alone cannot say whether the model fits"
    if noise > 0.5 * bound:
        return (
            f"the realisations' noise floor {noise:.2f} exceeds half the bound ({0.5 * bound:g}): the test has no power"
        )
    return ""


def _fig3a_claim(loc, p0, n):
    p = min(loc, key=lambda q: abs(np.log(q / p0)))
    f = loc[p]["fit"]
    res = f["residual"]
    r = float(res["stress"])
    ci = (float(res.get("stress_ci_lo", np.nan)), float(res.get("stress_ci_hi", np.nan)))
    noise_v = float(res.get("stress_noise", np.nan))
    noise = f"{noise_v:.2f}" if np.isfinite(noise_v) else "— (one realisation: no standard error)"
    return [
        Claim(
            "fig3a_residual",
            f"ensemble point response continuum-like at p = {p:.0e}: relative RMS misfit "
            "of the fitted FE σ (all components, fitting annulus)",
            '"fit well" (no number; 216 realisations)',
            r,
            (float("nan"), float("nan")),
            at_most(MISFIT_BOUND),
            f"N = {n}; p = {p:.0e}; {f['realisations']} realisations",
            "the misfit falls as realisations grow; realisation noise alone leaves "
            f"{noise} (|standard error of the mean σ| / |σ|); no interval of the raw misfit: the basic "
            f"bootstrap over realisations (each resample refitted) gives {_ci_text(ci)} for the misfit with "
            "the extra noise of resampled means removed, which a noise-dominated misfit lies above",
            0,
            undecided=noise_limited(noise_v),
        )
    ]


#: this tier measures each length at one size: nothing clears it of the box (the at-scale tier's box tests do)
NO_BOX_TEST = (
    "box-limited: one size only, no box test clears it (granresp validate --scale box-tests the lengths at two N)"
)


def ring_summary(rings, idx, rc):
    """Combined ring statistics of realisations ``idx``; amplitude, plateau, crossover length (lengths in <d>)."""

    st = combine(
        [
            RingStats(
                edges=np.asarray(rings[j]["edges"]),
                count=np.asarray(rings[j]["count"]),
                sum=np.asarray(rings[j]["sum"]),
                sumsq=np.asarray(rings[j]["sumsq"]),
                delta_z=rings[j]["delta_z"],
                realisations=1,
            )
            for j in idx
        ]
    )
    A, _ = fit_amplitude(st, 2.0, 0.7 * rc)
    pl = plateau(st, A, 0.3 * rc, 0.7 * rc)
    return st, A, pl, crossover_length(st, A, pl)


def _ring_claims(L, B, n):
    res = []
    rc = [float(e["ring_clamp_radius"]) for e in L]
    groups = [len(e["rings"]) for e in L]

    def stat(which):
        def f(idx):
            dz, y = [], []
            for e, i, r in zip(L, idx, rc):
                st, A, pl, ls = ring_summary(e["rings"], i, r)
                dz.append(st.delta_z)
                y.append(pl if which == "plateau" else ls)
            return loglog_slope(dz, y)

        return f

    def collapse(idx):

        curves = []
        for e, i, r in zip(L, idx, rc):
            st, A, _, _ = ring_summary(e["rings"], i, r)
            keep = (st.count > 0) & (st.r <= 0.7 * r)  # the clamp's rim is not part of the scaling
            curves.append((st.delta_z, st.r[keep], st.h[keep] / abs(A)))
        return collapse_exponent(curves)[0]

    v, ci, ns = bootstrap(groups, collapse, B)
    res.append(
        Claim(
            "ring_collapse_exp",
            "Fig. 3c collapse: h/A against r Δz^β collapses best at β",
            "β = 1 (h collapses against r Δz)",
            v,
            ci,
            anchored(ANCHORED["ring_collapse_exp"]),
            _used(L, n),
            "β minimises the variance between pressures of log(h/A) on a common grid of "
            "log(r Δz^β) (granresp.response.rings.collapse_exponent), rings up to 0.7 R_c, no vertical rescaling; "
            + NO_BOX_TEST,
            ns,
            box_limited=True,
        )
    )
    for which, key, what, paper in (
        ("plateau", "ring_plateau_exp", "plateau of h r²/A ~ Δz^c (Fig. 3d)", "c = −2"),
        ("lstar", "lstar_exp", "ℓ* (half-rise radius of h r²) ~ Δz^c", "c = −1 (ℓ* ~ 1/Δz)"),
    ):
        v, ci, ns = bootstrap(groups, stat(which), B)
        res.append(
            Claim(
                key,
                what,
                paper,
                v,
                ci,
                anchored(ANCHORED[key]),
                _used(L, n),
                "clamped inflation; A from <δf_r> = A/r² + C on 2 ≤ r ≤ 0.7 R_c; plateau "
                "median over 0.3–0.7 R_c; ℓ* is quantised by the ring width. With few realisations the fitted "
                "amplitude A is noise-dominated (the response is not self-averaging; the paper used 216 "
                "realisations): A can change sign between realisations; " + NO_BOX_TEST,
                ns,
                box_limited=True,
            )
        )
    return res


# ---------------------------------------------------------------- controls
def _groups_by_pressure(d):
    """Split flat per-packing arrays into pressure groups (by the reduced pressure, 1% bins in log)."""
    key = np.round(np.log10(d["pressure"]), 2)
    out = []
    for k in sorted(set(key)):
        s = key == k
        out.append({q: np.asarray(d[q])[s] for q in ("pressure", "delta_z", "K", "G")})
    return out


#: the harmonic control's fit keeps p N² at or above this (p in units of k)
PN2_MIN = 100.0


def _control_claims(data, B):
    res = []
    H = _sorted(data["harmonic"])
    failed = [t for t in data["failures"] if t.startswith("harmonic")]
    note = "pressures in units of k" + (
        f"; could not jam: {', '.join(t.split()[-1] for t in failed)}" if failed else ""
    )
    # fixed-cell harmonic packings are shear-unstable where p N² is small (Goodrich, Liu & Nagel, PRL 109,
    # 095704 (2012)): the scaling of G holds for p N² ≫ 1, so the fit keeps p N² ≥ PN2_MIN only
    kept = {p: float(np.mean(e["pressure"])) * e["n"] ** 2 >= PN2_MIN for p, e in data["harmonic"].items()}
    H = [data["harmonic"][p] for p in sorted(kept) if kept[p]]
    left = [p for p in sorted(kept) if not kept[p]]
    if left:
        note += f"; p N² ≥ {PN2_MIN:g} only (left out: p = {', '.join(f'{p:.0e}' for p in left)})"
    rows = (
        ("harmonic_K_exp", "control, harmonic law: K ~ p^a", "a = 0", 0.0, "K"),
        ("harmonic_G_exp", "control, harmonic law: G ~ p^b", "b = 1/2", 0.5, "G"),
    )
    for key, what, paper, ref, q in rows if len(data["harmonic"]) >= 2 else ():
        if len(H) >= 2:
            res.append(_exp_claim(key, what, paper, ref, 0.1, H, "pressure", q, B, H[0]["n"], note))
        else:
            n = next(iter(data["harmonic"].values()))["n"]
            res.append(refused(key, what, paper, within(ref, 0.1), f"N = {n}", "few_points", note))
    U = data["unstressed"]
    if U:
        Ug = _groups_by_pressure(U)
        if len(Ug) >= 2:
            res.append(
                _exp_claim(
                    "unstressed_GK_dz",
                    "control, unstressed network (prestress off): G/K ~ Δz^c",
                    "c = 1 (geometry, not prestress)",
                    1.0,
                    0.15,
                    Ug,
                    None,
                    None,
                    B,
                    U["n"],
                    xf=lambda e, i: float(np.mean(e["delta_z"][i])),
                    yf=lambda e, i: float(np.mean(e["G"][i]) / np.mean(e["K"][i])),
                    note="the same packings as the main ensemble",
                )
            )
    C = data["crystal"]
    if C:
        Cg = _groups_by_pressure(C)
        if len(Cg) >= 2:
            nc = C["n"]
            res.append(
                _exp_claim(
                    "crystal_K_exp",
                    "control, triangular crystal (Hertz): K ~ p^a",
                    "a = 1/3 (affine)",
                    1 / 3,
                    0.05,
                    Cg,
                    "pressure",
                    "K",
                    B,
                    nc,
                    "deterministic: zero-width interval",
                )
            )
            res.append(
                _exp_claim(
                    "crystal_GK_exp",
                    "control, crystal: G/K ~ p^c (no anomalous G)",
                    "c = 0",
                    0.0,
                    0.05,
                    Cg,
                    None,
                    None,
                    B,
                    nc,
                    xf=lambda e, i: float(np.mean(e["pressure"][i])),
                    yf=lambda e, i: float(np.mean(e["G"][i]) / np.mean(e["K"][i])),
                    note="deterministic: zero-width interval",
                )
            )
    return res

"""The paper's outlook (ii): Δz ~ δ^(β/2) for the non-power-law contact ``f ~ exp(-δ^(1-β))``.

Ellenbroek et al. (PRL 97, 258001 (2006)) close by asking "what happens for
non-power-law contact interactions such as f ∼ exp(−δ^(1−β)) with β > 1? Our
analysis suggests Δz ∼ δ^(β/2)". Their argument sets ``Δz² ~ f / (k δ)``, which is
``δ^0`` for a power law (``Δz ~ δ^(1/2)`` then follows from the other relations) and
``u^β / (β − 1)`` for the exponential law (:mod:`granresp.laws.exponential`; ``u =
δ / (R_i + R_j)``): so Δz should scale as ``u^(β/2)``, not as the power laws' ``u^(1/2)``.

Method. For each β of :data:`LADDERS`, packings of the exponential law are jammed
(:func:`granresp.jam`, through the validation scenes and their stage cache) at one
pressure, ``p = 0.1 eps/<d>``, at each reference overlap ``delta_ref`` of the β's
ladder: with the force scale tied to ``delta_ref`` (the law's module docstring),
the typical overlap follows ``delta_ref``, so the ladder runs in δ, not in p. The
claim per β is the slope of ``log <Δz>`` on ``log <u>`` (``<u>`` the mean relative
overlap of the force-bearing contacts, ``<Δz>`` the mean excess coordination, both
over the realisations at one ``delta_ref``), with its 95% interval from the
bootstrap over realisations (:func:`granresp.validate.statistics.bootstrap`),
judged against the paper's β/2 within the relative tolerance the report grants
the same argument's power-law prediction Δz ~ δ^(1/2) (:data:`DZ_OVERLAP_RELATIVE_TOL`:
the row ``dz_overlap_exp``, whose own Hertz measurement lies 11–14% above 1/2 at N = 500 … 1e3;
the band was set after the first measurement below had shown the excess),
with the power laws' 1/2 as the alternative its interval must exclude. The note of
each row says whether the interval also contains β/2 itself: an exact anchor would
not allow for the corrections to scaling that the power-law row shows.

The ladders were fixed before the claim was computed, from a first measurement
(validation/exponential_dz_study.py, RESULTS.md "issue 30"): each keeps ``Δz N ≳ 45`` at
N = 1e3, so the finite-size floor ``Δz N ~ O(1)`` does not set the exponent, and
``Δz ≲ 0.4``, so the fit is not far from jamming; every jam reaches its reference through
the law's ``x_ref`` ladder (:meth:`Exponential.ladder`), far inside its representable range.

Units: pressures and moduli in ``eps / <d>``, the exponential law's unit (a force
``eps`` per mean diameter); ``u`` and Δz are dimensionless.
"""

from __future__ import annotations

import numpy as np

from .statistics import DZ_OVERLAP_RELATIVE_TOL, Claim, Criterion, bootstrap, loglog_slope, refused

__all__ = ["LADDERS", "PRESSURE", "outlook_data", "outlook_claims", "outlook_lines"]

#: the pressure of every jam (eps / <d>): forces of order eps, contacts near delta_ref
PRESSURE = 0.1
#: per beta, the reference overlaps delta_ref (relative, delta/(R_i + R_j)) of the ladder, largest first
LADDERS = (
    (1.5, (0.01, 0.005, 0.0025, 0.00125)),
    (2.0, (0.04, 0.02, 0.01, 0.005)),
    (3.0, (0.1, 0.07, 0.05, 0.035)),
)


def outlook_data(packings, moduli) -> dict:
    """Per-realisation arrays of one (beta, delta_ref) ensemble.

    Parameters
    ----------
    packings : list of Packing
        The jammed packings (one law; each force-balanced to its floor).
    moduli : list of dict
        Their ``moduli`` stage values (``reduced`` K and G, ``eps / <d>``).

    Returns
    -------
    dict
        ``u`` (mean relative overlap δ/(R_i + R_j) of the backbone), ``delta_z``, ``K``, ``G``
        (eps / <d>), ``residual`` and ``floor`` (the force balance and its float64 floor, relative to
        the mean contact force), ``pressure`` (eps / <d>), ``n``, ``beta``, ``delta_ref``.
    """
    law = packings[0].contact_law
    if any(pk.contact_law != law for pk in packings):
        raise ValueError("one outlook ensemble holds packings of one law")
    u = []
    for pk in packings:
        c = pk.backbone
        u.append(float(np.mean(c.delta / (pk.radii[c.i] + pk.radii[c.j]))))
    return dict(
        beta=float(law.beta),
        delta_ref=float(law.delta_ref),
        n=packings[0].n,
        u=np.array(u),
        delta_z=np.array([pk.delta_z for pk in packings]),
        pressure=np.array([pk.reduced_pressure for pk in packings]),
        residual=np.array([pk.relative_residual for pk in packings]),
        floor=np.array([pk.balance_floor for pk in packings]),
        K=np.array([m["reduced"]["K"] for m in moduli]),
        G=np.array([m["reduced"]["G"] for m in moduli]),
    )


def _slope(ens, idx) -> float:
    u = [float(np.mean(e["u"][i])) for e, i in zip(ens, idx)]
    dz = [float(np.mean(e["delta_z"][i])) for e, i in zip(ens, idx)]
    if min(dz) <= 0:  # a resample at the isostatic point has no logarithm: not counted
        return float("nan")
    return loglog_slope(u, dz)


def outlook_claims(outlook: dict, n_boot: int) -> list:
    """One claim per beta: the exponent of <Δz> against <u>, anchored at β/2 against 1/2.

    ``outlook``: ``{beta: [outlook_data of each delta_ref]}`` (the ensembles that were made).
    """
    out = []
    for beta, ens in sorted(outlook.items()):
        ens = sorted(ens, key=lambda e: -e["delta_ref"])
        tol = DZ_OVERLAP_RELATIVE_TOL * beta / 2
        crit = Criterion(
            beta / 2 - tol,
            beta / 2 + tol,
            f"|ours − {beta / 2:g}| ≤ {tol:.3g} (the relative tolerance of Δz ~ δ^(1/2)) and excludes the "
            "power law's 1/2",
            (("power law (1/2)", 0.5),),
        )
        key = f"outlook_dz_beta{beta:g}"
        what = f"Δz ~ δ^c, f ~ exp(−δ^(1−β)) with β = {beta:g} (the paper's outlook (ii))"
        paper = f'c = β/2 = {beta / 2:g} ("our analysis suggests")'
        n = ens[0]["n"] if ens else 0
        r = sorted({len(e["u"]) for e in ens})
        used = (
            f"N = {n}; p = {PRESSURE:g} eps/<d>; delta_ref = "
            + ", ".join(f"{e['delta_ref']:g}" for e in ens)
            + f" ({len(ens)} overlaps); {'/'.join(map(str, r))} realisations each"
        )
        dzn = [float(np.mean(e["delta_z"])) * e["n"] for e in ens]
        note = (
            "slope of log <Δz> on log <u> over the ladder (<u>: mean δ/(R_i + R_j) of the force-bearing contacts); "
            + (f"Δz N = {min(dzn):.0f} … {max(dzn):.0f}" if ens else "no ensemble")
        )
        if len(ens) < 2 or min(r) < 2:
            out.append(refused(key, what, paper, crit, used, "few_points", note))
            continue
        v, ci, ns = bootstrap([len(e["u"]) for e in ens], lambda idx, ens=ens: _slope(ens, idx), n_boot)
        if np.all(np.isfinite(ci)):
            inside = ci[0] <= beta / 2 <= ci[1]
            note += f"; the 95% interval {'contains' if inside else 'excludes'} β/2 = {beta / 2:g} itself"
        out.append(Claim(key, what, paper, v, ci, crit, used, note, ns))
    return out


def outlook_lines(outlook: dict) -> list:
    """The report's table of the outlook ensembles (markdown lines; units eps / <d>; failed jams are
    listed with the report's other failures)."""
    if not outlook:
        return []
    L = [
        "| β | delta_ref | realisations | <u> | <Δz> | Δz N | K [eps/<d>] | G [eps/<d>] | max residual / floor |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for beta, ens in sorted(outlook.items()):
        for e in sorted(ens, key=lambda e: -e["delta_ref"]):
            dz = float(np.mean(e["delta_z"]))
            L.append(
                f"| {beta:g} | {e['delta_ref']:g} | {len(e['u'])} | {np.mean(e['u']):.4g} | {dz:.4g} | "
                f"{dz * e['n']:.0f} | {np.mean(e['K']):.4g} | {np.mean(e['G']):.4g} | "
                f"{np.max(e['residual'] / e['floor']):.2g} |"
            )
    return L + [""]

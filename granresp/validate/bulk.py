"""The bulk lengths near jamming: ω*, ℓ_L, ℓ_T of the spectrum, the compliance crossovers, ℓ_c of dipoles.

The inflation length and the dipole length of the at-scale tier (:mod:`granresp.validate.scale`) are
measured about a clamp or a periodic image, and below p = 1e-3 they move with the box. The lengths
here come from the bulk of a periodic packing — no clamp, no fit:

``omega_star``
    ω* (reduced by √(k̄/m̄), :func:`granresp.omega_star` on the kernel-polynomial spectrum of
    :func:`granresp.density_of_states`): the onset of the plateau of D(ω) above the Debye regime;
    Silbert, Liu & Nagel, PRL 95, 098301 (2005) find ω* ~ Δz.
``ell_L``, ``ell_T``
    ℓ_L = c_L/ω*, ℓ_T = c_T/ω* (:func:`granresp.response.bulk_lengths`; c² the long-wavelength
    modulus over the mass density, prestress included): ℓ_L ~ Δz^-1 and ℓ_T ~ Δz^-1/2 (Silbert et
    al.). For Hertz the contact stiffness k̄ cancels: ω* ∝ √k̄ and c ∝ √(M/ρ) with M ∝ k̄, so the
    Δz exponents of the harmonic case carry over — the reduced quantities are what is fitted.
``cross_T``, ``cross_L``
    The wavelength-resolved compliance (Baumgarten, Vågberg & Tighe, PRL 118, 098001 (2017);
    :func:`granresp.response.compliance.wave_compliance`): λ*/2π, where the transverse modulus G(q) and
    the longitudinal (K + G)(q) leave their long-wavelength values by 10 % (fixed in advance,
    :data:`granresp.response.compliance.CROSSOVER_FRACTION`), with the shells of equal |q| averaged
    over realisations (:func:`granresp.response.compliance.crossover_of`).
``dipole_images``
    ℓ_c, the peak of r⁴C(r) of 64 force dipoles per packing (Lerner, DeGiuli, Düring & Wyart, Soft
    Matter 2014), the periodic images of the continuum dipole divided out of C(r)
    (:func:`granresp.response.dipole_ensemble` with ``images=True``), sought within
    :data:`~granresp.validate.scale_analysis.PEAK_WINDOW` of half the cell.
``dipole_bare_images``
    The same without the prestress term of the dynamical matrix (a second scene on the same
    packings, ``physics.prestress = false``): Lerner et al.'s ℓ_c is a property of the contact
    network, and the prestress term is what moves it towards the box at low p in the at-scale tier.

Every length is box-tested (:mod:`granresp.validate.box`: the same pressure at N = 1e4 and 4e4,
the reach half the smaller cell side) and its exponent on Δz fitted over box-free pressures only.
ω* is not a length; it is box-free where ℓ_T is (c_T is a bulk modulus, so the two move with the
box together). A realisation whose ω* is not resolved by the KPM kernel, a crossover not bracketed by
the wavelengths probed, or a dipole peak at its window's edge makes the value a bound (censored):
never box-free. Units: lengths in mean diameters <d>, frequencies in √(k̄/m̄), pressures in E* <R>.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.bootstrap import bootstrap
from ..response.compliance import CROSSOVER_FRACTION, crossover_of
from .box import box_status
from .data import hertz_data, stage_values
from .scale_analysis import (
    PEAK_WINDOW,
    WINDOW_EDGE,
    _cell,
    _num,
    correlation_bound,
    correlation_peak,
    exponent_claim,
)

__all__ = [
    "BULK",
    "BulkMode",
    "BULK_MODES",
    "bulk_observables",
    "bulk_bare_observables",
    "bulk_data",
    "bulk_value",
    "bulk_censored",
    "bulk_statuses",
    "analyse_bulk",
]


@dataclass(frozen=True)
class BulkLength:
    """One bulk quantity: its words, its anchors (the first the reference's), and whether it is a length."""

    what: str
    anchors: dict
    length: bool = True


#: the bulk quantities, in the order of the tables
BULK = {
    "omega_star": BulkLength(
        "ω* (onset of the plateau of D(ω), reduced by √(k̄/m̄))",
        {"Silbert et al. (ω* ~ Δz)": 1.0, "c_T/ℓ* with the paper's ℓ* ~ 1/Δz (Δz^3/2)": 1.5},
        length=False,
    ),
    "ell_L": BulkLength(
        "ℓ_L = c_L/ω*", {"Silbert et al. (ℓ_L ~ Δz^-1; the paper's exponent)": -1.0, "Lerner et al. (Δz^-1/2)": -0.5}
    ),
    "ell_T": BulkLength(
        "ℓ_T = c_T/ω*", {"Silbert et al. (ℓ_T ~ Δz^-1/2; Lerner et al.'s exponent)": -0.5, "paper (Δz^-1)": -1.0}
    ),
    "cross_T": BulkLength(
        "transverse compliance crossover λ*_T/2π (G(q) leaves G by 10 %)",
        {"ℓ_T (Δz^-1/2)": -0.5, "ℓ_L, the paper's ℓ* (Δz^-1)": -1.0, "no diverging length (Δz^0)": 0.0},
    ),
    "cross_L": BulkLength(
        "longitudinal compliance crossover λ*_L/2π ((K+G)(q) leaves K+G by 10 %)",
        {"ℓ_L, the paper's ℓ* (Δz^-1)": -1.0, "ℓ_T (Δz^-1/2)": -0.5, "no diverging length (Δz^0)": 0.0},
    ),
    "dipole_images": BulkLength(
        "dipole ℓ_c, peak of r⁴C(r), periodic images divided out", {"paper": -1.0, "Lerner et al.": -0.5}
    ),
    "dipole_bare_images": BulkLength(
        "dipole ℓ_c without prestress, peak of r⁴C(r), periodic images divided out",
        {"paper": -1.0, "Lerner et al.": -0.5},
    ),
}

#: the quantities of long waves, taken over the realisations stable to shear: a fixed-cell packing unstable
#: to shear has a direction of negative long-wave modulus (no real c_T; its M/M0 is dominated by M0 ≈ 0)
SOUND = ("ell_L", "ell_T", "cross_T", "cross_L")

#: the box test of each quantity: its own, or (ω*) that of the length it moves with
BOX_OF = {"omega_star": "ell_T"}


@dataclass(frozen=True)
class BulkMode:
    """Sizes of the bulk study (pressures in ``E* <R>``; harmonics ``n`` of the wavevectors 2π(n, 0)/L, 2π(0, n)/L)."""

    name: str
    sizes: tuple  # ((N, pressures, realisations), ...), smaller N first
    harmonics: dict  # N -> harmonics (wavelengths L/n down to a few <d>)
    dipoles: int = 64
    moments: int = 2048
    correlation_bins: int = 24
    n_bootstrap: int = 400


BULK_MODES = {
    "lengths": BulkMode(
        "lengths",
        sizes=(
            # realisations: what one sitting on 2 cores computes (~30 CPU s a packing at 1e4, ~60 s at 4e4)
            (10000, (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6), 20),
            (40000, (1e-2, 1e-3, 1e-4, 1e-5), 10),
            # issue 34: L/2 ≈ 190 <d>, box-tested against 4e4
            (160000, (1e-2, 1e-3, 1e-4), 20),
        ),
        harmonics={
            10000: (1, 2, 3, 4, 6, 8, 12, 16, 24, 32),
            40000: (1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64),
            160000: (1, 2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64, 96, 128),
        },
    ),
    # the test suite's: every piece, tiny (API only)
    "smoke": BulkMode(
        "smoke",
        sizes=((256, (1e-1, 1e-2), 3), (512, (1e-1, 1e-2), 3)),
        harmonics={256: (1, 2, 3, 4), 512: (1, 2, 3, 4, 6)},
        dipoles=8,
        moments=512,
        correlation_bins=8,
        n_bootstrap=40,
    ),
}


def bulk_observables(M: BulkMode, n: int) -> dict:
    """The ``[observables]`` of the bulk scene at N = ``n``."""
    return {
        "moduli": True,
        "delta_z": True,
        "density_of_states": {"method": "kpm", "moments": int(M.moments)},
        "compliance": {"harmonics": [int(h) for h in M.harmonics[n]]},
        "dipoles": {"n": int(M.dipoles), "bins": int(M.correlation_bins), "spacing": "log", "images": True},
    }


def bulk_bare_observables(M: BulkMode) -> dict:
    """The ``[observables]`` of the scene without prestress (its ``physics.prestress = false``): the dipoles only."""
    return {"dipoles": bulk_observables(M, next(iter(M.harmonics)))["dipoles"]}


# ---------------------------------------------------------------- data
def _corrected(d: dict) -> dict:
    """A dipole stage's pooled profile with the periodic images divided out (the keys of ``_pooled``)."""
    r = np.asarray(d["r"], float)
    C = np.asarray(d["C_corrected"], float)
    return {"edges": d["edges"], "count": d["count"], "C": C, "r": r, "r4C": r**4 * C}


def bulk_data(P, bare=None) -> dict:
    """One (N, p) of the bulk study: per-realisation Δz, ω*, ℓ_L, ℓ_T, compliance ratios, dipole profiles.

    ``bare``: the plan of the scene without prestress on the same packings (its dipoles), or None."""
    d = hertz_data(P, local=False, glob=False)
    pks = d.pop("packings")
    d["half_side"] = min(0.5 * float(np.min(np.abs(np.diag(np.asarray(pk.cell))))) / (2 * pk.mean_radius) for pk in pks)
    dos = list(stage_values(P, "density_of_states").values())
    for k in ("omega_star_reduced", "omega_star_error_reduced", "length_L", "length_T", "c_L", "c_T"):
        d[k] = np.array([np.nan if x[k] is None else float(x[k]) for x in dos])
    d["omega_resolved"] = np.array([bool(x["omega_star_resolved"]) for x in dos])
    d["dos_refusals"] = [x.get("refusal") or "" for x in dos]
    comp = list(stage_values(P, "compliance").values())
    d["compliance"] = {}
    for pol in comp[0]["polarisations"]:
        blocks = [c["polarisations"][pol] for c in comp]
        # the cells of one (N, p) differ by ~1 % in side: the mean wavelength of each harmonic, as
        # crossover_wavelength takes it
        lam = np.mean([np.asarray(b["wavelength"], float) for b in blocks], axis=0)
        d["compliance"][pol] = dict(wavelength=lam, ratio=np.array([np.asarray(b["ratio"], float) for b in blocks]))
    d["compliance_residual"] = max(float(c["residual"]) for c in comp)
    d["dipoles"] = [_corrected(x) for x in stage_values(P, "dipoles").values()]
    d["dipoles_bare"] = [_corrected(x) for x in stage_values(bare, "dipoles").values()] if bare is not None else []
    d["peak_window"] = PEAK_WINDOW * d["half_side"]
    d["packing_keys"] = [st.key for st in P.stages.values() if st.kind == "packing"]
    return d


# ---------------------------------------------------------------- estimators over realisations idx
def bulk_value(e: dict, idx, which: str) -> float:
    """The quantity ``which`` of :data:`BULK` on realisations ``idx`` (<d>; ω* in √(k̄/m̄))."""
    idx = np.asarray(idx)
    if which == "omega_star":
        return float(np.mean(e["omega_star_reduced"][idx]))
    if which in SOUND:  # long waves: the realisations stable to shear only (the others have no real c_T)
        idx = idx[np.asarray(e["stable"], bool)[idx]]
        if len(idx) == 0:
            return float("nan")
    if which in ("ell_L", "ell_T"):
        return float(np.mean(e["length_" + which[-1]][idx]))
    if which in ("cross_T", "cross_L"):
        c = e["compliance"]["transverse" if which == "cross_T" else "longitudinal"]
        return crossover_of(c["wavelength"], c["ratio"][idx], CROSSOVER_FRACTION) / (2 * np.pi)
    if which in ("dipole_images", "dipole_bare_images"):
        profiles = e.get("dipoles" if which == "dipole_images" else "dipoles_bare", [])
        return correlation_peak(profiles, idx, e["peak_window"]) if profiles else float("nan")
    raise KeyError(f"unknown bulk quantity {which!r}; known: {', '.join(BULK)}")


def bulk_censored(e: dict, which: str) -> bool:
    """Whether the full-sample value of ``which`` is a bound rather than a measurement (module docstring)."""
    idx = np.arange(len(e["delta_z"]))
    v = bulk_value(e, idx, which)
    if not (np.isfinite(v) and v > 0):
        return True
    if which in ("omega_star", "ell_L", "ell_T"):
        return not bool(np.all(e["omega_resolved"]))
    if which in ("dipole_images", "dipole_bare_images"):
        profiles = e.get("dipoles" if which == "dipole_images" else "dipoles_bare", [])
        return v > WINDOW_EDGE * e["peak_window"] or correlation_bound(profiles, idx, e["peak_window"])
    return False


def bulk_statuses(data: dict, B: int) -> dict:
    """The box status of every bulk length (``which -> BoxStatus``; ω* shares ℓ_T's)."""
    out = {}
    for which, bl in BULK.items():
        if not bl.length:
            continue
        out[which] = box_status(
            data,
            lambda e, idx, w=which: bulk_value(e, idx, w),
            lambda e: e["half_side"],
            B,
            f"bulk_{which}",
            bl.what,
            censored=lambda e, w=which: bulk_censored(e, w),
        )
    for which, like in BOX_OF.items():
        out[which] = out[like]
    return out


def analyse_bulk(data: dict, B: int) -> tuple:
    """Claims, the per-(N, p) table, per-(N, p) values and the box statuses of the bulk study.

    ``data[(n, p)]``: :func:`bulk_data`. Exponents of each quantity on Δz at each N over its box-free
    pressures; the box tests of every length."""
    st = bulk_statuses(data, B)
    rows, per = [], {}
    for (n, p), e in sorted(data.items(), key=lambda kv: (kv[0][0], -kv[0][1])):
        R = len(e["delta_z"])
        vals = {}
        for which in BULK:
            v, ci, _ = bootstrap([R], lambda idx, w=which, e=e: bulk_value(e, idx[0], w), B)
            vals[which] = (v, ci)
        per[(n, p)] = vals
        cells = []
        for w in BULK:
            bound = bulk_censored(e, w)
            cells.append(_cell(*vals[w], bound) + (" box" if st[w].limited[(n, p)] else ""))
        rows.append(
            f"| {n} | {p:.0e} | {R} ({int(np.sum(e['stable']))}) | {np.mean(e['delta_z']):.4f} | "
            f"{e['half_side']:.1f} | " + " | ".join(cells) + f" | {_num(vals['ell_T'][0] / e['half_side'], '.2f')} |"
        )
    table = [
        "| N | p | realisations (stable to shear) | Δz | L/2 [<d>] | "
        + " | ".join(b.what for b in BULK.values())
        + " | ℓ_T/(L/2) |",
        "|" + "---|" * (5 + len(BULK) + 1),
        *rows,
        "",
        "Values with their 95% bootstrap interval over realisations (ℓ_L, ℓ_T and the crossovers over those stable "
        "to shear: a fixed-cell packing unstable to shear has no real transverse sound speed); *box*: set by the "
        "box at that (N, p) "
        "(granresp.validate.box); *≥ x (bound)*: censored (ω* unresolved by the KPM kernel in some realisation, a "
        "crossover not bracketed by the wavelengths probed, a dipole peak at its window's edge). ω* shares ℓ_T's "
        "box status. Largest relative residual of the compliance solves: "
        + f"{max(e.get('compliance_residual', 0.0) for e in data.values()):.1e} (target 1e-10, refused above 1e-8). "
        "Box-free fractions f* of L/2: "
        + ", ".join(f"{BULK[w].what.split(' ')[0]} {st[w].f_star:.2f}" for w in BULK if BULK[w].length)
        + ".",
    ]
    claims = []
    for n in sorted({n for n, _ in data}, reverse=True):
        ens = {p: e for (m, p), e in data.items() if m == n}
        for which, bl in BULK.items():
            free = st[which].free_pressures(n)
            left = {p: st[which].why[(n, p)] for p in st[which].limited_pressures(n)}
            claims.append(
                exponent_claim(
                    f"bulk_{which}_exp_N{n}",
                    f"{bl.what} ~ Δz^c at N = {n}",
                    ens,
                    lambda e, i, w=which: bulk_value(e, i, w),
                    B,
                    bl.anchors,
                    free,
                    left,
                )
            )
    for which, bl in BULK.items():
        if bl.length:
            claims += [t.claim for t in st[which].tests]
    return claims, table, per, st

"""What the validation reads off its cached scenes: per-realisation arrays of each ensemble.

:func:`hertz_data` gives the arrays of one pressure's Hertz ensemble the claims
(:mod:`granresp.validate.claims`) and studies use; :func:`moduli_data` those of a
moduli-only scene (the controls); :func:`stage_values` and :func:`packings_of` read
a plan's stages from its cache (never computing). Units as in :mod:`granresp.validate.runner`.
"""

from __future__ import annotations

import numpy as np

from ..core.packing import Packing
from ..linalg.hessian import STRAIN_BASIS
from ..response.boundary import default_clamp_radius
from ..response.moduli import strain_stability
from ..workflow.cache import Cache
from .claims import ALPHA_PEAK_HALF_WIDTH
from .cpu import cpu_per_realisation

__all__ = ["stage_values", "packings_of", "hertz_data", "moduli_data", "ALPHA_BINS"]


def stage_values(P, sub: str) -> dict:
    """``{unit label: cached value}`` of the stages ``sub`` (e.g. ``"moduli"``) of plan ``P``."""

    cache = Cache(P.scene.cache_dir)
    out = {}
    for st in P.stages.values():
        if st.sub == sub:
            hit, v = cache.get(st.sub, st.key)
            if not hit:
                raise RuntimeError(f"stage {st.name} of {P.scene.output} is not cached; rerun granresp validate")
            out[st.label] = v
    return out


def _packing(state: dict) -> Packing:
    # as granresp.workflow.stages.packing_from_state rebuilds it (tests/validate/test_records.py), not
    # imported from there: the code version of the records (granresp.validate.records) covers this
    # module's imports, and the stage registry's would re-key every record at an edit of a cost law
    return Packing(**state)


def packings_of(P) -> list:

    return [_packing(v) for v in stage_values(P, "packing").values()]


# ---------------------------------------------------------------- data per realisation
def _strain_scalars(resp, d: float) -> dict:
    """Per-realisation typical values of a global-strain response (``u/γ`` in mean diameters ``d``).

    Besides the medians over all bonds, the two terms of the paper's energy expansion (its eq. 1),
    ``E∥ = ½ Σ k u∥²`` and ``E⊥ = ½ Σ (f/r) u⊥²`` per unit γ² (energy), summed over the bonds
    inside the π/2 peak of P(α) (``|α − π/2| < ALPHA_PEAK_HALF_WIDTH``) and outside it, and the
    median |u⊥| of each population: the paper's argument for u⊥ ~ p^-1/3 under compression
    balances the two terms bond by bond, which only the peak bonds can do."""
    g = abs(float(resp.load.gamma))
    upar, uperp = np.abs(np.asarray(resp.u_par)) / (g * d), np.abs(np.asarray(resp.u_perp)) / (g * d)
    a = np.asarray(resp.alpha)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = upar / uperp
    c = resp.contacts
    e_par = 0.5 * np.asarray(c.k) * (np.asarray(resp.u_par) / g) ** 2
    e_perp = 0.5 * np.asarray(c.f) / np.asarray(c.r) * (np.asarray(resp.u_perp) / g) ** 2
    peak = np.abs(a - np.pi / 2) < ALPHA_PEAK_HALF_WIDTH
    med = lambda x: float(np.median(x)) if len(x) else float("nan")  # noqa: E731
    energy = dict(
        peak_fraction=float(peak.mean()),
        e_par_peak=float(e_par[peak].sum()),
        e_perp_peak=float(e_perp[peak].sum()),
        e_par_off=float(e_par[~peak].sum()),
        e_perp_off=float(e_perp[~peak].sum()),
        u_perp_peak=med(uperp[peak]),
        u_perp_off=med(uperp[~peak]),
        u_par_peak=med(upar[peak]),
    )
    return dict(
        **energy,
        u_par=float(np.median(upar)),
        u_perp=float(np.median(uperp)),
        ratio=float(np.median(ratio[np.isfinite(ratio)])),
        alpha_counts=np.histogram(a, bins=ALPHA_BINS, range=(0, np.pi))[0].astype(float),
        u_perp_all=uperp,
        u_par_all=upar,
    )


ALPHA_BINS = 40


def hertz_data(P, local: bool, glob: bool, loads=("simple_shear", "compression")) -> dict:
    """Per-realisation arrays of one pressure's scene (lists in realisation order)."""

    pks = [_packing(v) for v in stage_values(P, "packing").values()]
    c = list(stage_values(P, "contacts").values())
    out = dict(
        pressure=np.array([x["reduced_pressure"] for x in c]),
        delta_z=np.array([x["delta_z"] for x in c]),
        z=np.array([x["z"] for x in c]),
        n=pks[0].n,
        packings=pks,
        overlap=np.array([float(np.mean(pk.backbone.delta)) / (2 * pk.mean_radius) for pk in pks]),
        cpu_per_realisation=cpu_per_realisation(P.scene.output),
    )
    m = list(stage_values(P, "moduli").values())
    out.update(
        K=np.array([x["reduced"]["K"] for x in m]),
        G=np.array([x["reduced"]["G"] for x in m]),
        stable=np.array([_stable_to_shear(x["C"], cc["pressure"]) for x, cc in zip(m, c)]),
    )
    if glob:
        d = [2 * pk.mean_radius for pk in pks]
        for ld in loads:
            rs = list(stage_values(P, f"response:{ld}").values())
            out[ld] = [_strain_scalars(r, di) for r, di in zip(rs, d)]
    if local:
        out["rings"] = list(stage_values(P, "rings:inflation").values())
        # the inflation's clamp radius in <d> (the rings' range; the point fit may be periodic)
        out["ring_clamp_radius"] = min(default_clamp_radius(pk) / (2 * pk.mean_radius) for pk in pks)
        out["fit"] = next(iter(stage_values(P, "fe_fit:point_force").values()))
        out["point_response"] = next(iter(stage_values(P, "response:point_force").values()))
        out["fit_folder"] = P.scene.output / "fits" / next(iter(stage_values(P, "fe_fit:point_force"))).replace("=", "")
    return out


def _stable_to_shear(C, pressure) -> bool:
    """Whether the enthalpy rises under every homogeneous strain (``granresp.response.moduli.strain_stability``)."""

    c3 = np.einsum("mab,abcd,ncd->mn", STRAIN_BASIS, np.asarray(C, float), STRAIN_BASIS)
    return bool(strain_stability(c3, float(pressure))[1] > 0.0)


def moduli_data(P) -> dict:
    """Per-packing pressure, Δz, K, G of a moduli scene (arrays in unit order)."""
    c = list(stage_values(P, "contacts").values())
    m = list(stage_values(P, "moduli").values())
    return dict(
        pressure=np.array([x["reduced_pressure"] for x in c]),
        delta_z=np.array([x["delta_z"] for x in c]),
        K=np.array([x["reduced"]["K"] for x in m]),
        G=np.array([x["reduced"]["G"] for x in m]),
        n=int(c[0]["N"]),
        labels=[u.label for u in P.units],
    )

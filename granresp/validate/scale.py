"""``granresp validate --scale``: the at-scale tier — local lengths, K from local response, ensembles.

The full report leaves open which length governs local response near jamming
(the paper's ℓ* ~ 1/Δz or Lerner et al.'s ℓ_c ~ Δz^-1/2), because at N = 1e4
the inflation length reaches the clamp. This tier runs the studies that
decide it, each as scenes (:func:`granresp.workflow.runner.run_scene`) in one
stage cache that lives **outside the repository** (:func:`default_cache`:
``$XDG_CACHE_HOME/granresp/validate-scale``, else ``~/.cache/...``), so a later
sitting on the same machine resumes where the last one stopped: every packing,
ladder rung, response and fit is a cache entry, and an interrupted run loses
only the stages in flight. Its parts (:data:`PARTS`, run in that order; each
can be run alone with ``--part``):

``lengths``
    N = 1e4 and 4e4 (R_c ≈ 42 and 85 <d>), p = 1e-5 … 1e-2, and 1.6e5 (R_c ≈ 175 <d>) at
    p = 1e-4 … 1e-2, each size box-tested against the next: the inflation
    rings (half-rise ℓ*, plateau of h r²/A) and the force dipole of Lerner,
    DeGiuli, Düring & Wyart (Soft Matter 2014, arXiv:1312.2146) — periodic,
    clamped, and without the prestress term — with ℓ_c the peak of r⁴ C(r)
    (:mod:`granresp.response.correlation`). N = 1e4 also carries the global
    shear and compression responses (p = 1e-6 … 1e-1) and the inflation fit
    of K and G (:func:`granresp.fit_inflation`: the clamp's uniform stress
    pins K, which the periodic point fit cannot — :func:`point_fit_amplification`).
``rim``
    Clamped point fits at three clamp radii and four pressures: the additive
    rim term of G_fit/G = a + ℓ_rim / R_c against Δz.
``ensembles``
    Fixed-cell and shear-stabilised (cell shape free; Dagois-Bohy et al.,
    PRL 109, 095703 (2012)) packings at N = 256 … 1e4: the fraction of
    fixed-cell packings unstable to shear, the K and G exponents of both.
``size``
    Global compression response at N = 256 … 1.6e4: the paper's outlook (i),
    u⊥ = L^1/2 g(ℓ*/L), collapsed.
``fig3a``
    The point-response fit at the paper's statistics: 216 realisations at
    N = 1e4, p = 1e-3, misfit against the noise floor.
``deep``
    Global shear and compression at N = 1e4, p = 1e-7 and 1e-8 (continuing the
    cached ladders): the compression u⊥ rows and the paper's energy argument
    (:func:`granresp.validate.claims._energy_claims`) below the lengths' pressures.
``shear_size``
    The finite-size form u⊥ = L^1/2 g(ℓ*/L) under shear, on shear-stabilised
    packings at N = 64 … 1024 and p = 1e-4 … 1e-6, where ℓ* ≳ L is reached:
    collapsed on L Δz (the paper's ℓ* ~ 1/Δz) and on p N² (Goodrich, Liu &
    Nagel, PRL 109, 095704 (2012)).

Results are written to ``OUT/scale/`` (``SECTION.md``, ``claims.json``,
``figures/``) and spliced into ``OUT/REPORT.md`` between markers; a part whose
stages are not all cached is listed as pending with its planned size. Every
exponent row names both anchors and which one its 95% interval excludes
(:func:`anchor_verdict`). Units as in :mod:`granresp.validate.runner`:
pressures and moduli in ``E* <R>``, lengths in mean diameters ``<d>``.
"""

from __future__ import annotations

import dataclasses
import json
import logging
import os
import time
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core.errors import GranrespError
from ..response.boundary import Clamped, Periodic
from ..workflow.cache import Cache, stage_key
from ..workflow.fingerprint import function_fingerprint
from ..workflow.planner import plan
from ..workflow.scene import SCENES, parse_scene
from .data import hertz_data, stage_values
from .records import merge_records, recorded, write_records
from .runner import Runner
from .scale_analysis import (
    analyse_ensembles,
    analyse_fig3a,
    analyse_k_local,
    analyse_lengths,
    analyse_rim,
    analyse_shear_size,
    analyse_size,
    clamped_fit_summary,
    full_length_claims,
    inflation_fit_summary,
    lengths_data,
)
from .scale_report import write_section

log = logging.getLogger("granresp.validate.scale")


def default_cache() -> Path:
    """The tier's stage cache: ``$XDG_CACHE_HOME/granresp/validate-scale/cache`` (XDG base-directory spec).

    Outside the repository on purpose: the work tree is laid anew for every sitting while the
    machine's disk may be kept, so hours of packings survive a fresh clone.
    """
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "granresp" / "validate-scale" / "cache"


@dataclass(frozen=True)
class ScaleMode:
    """Sizes of the tier (pressures in ``E* <R>``; ``n_*`` particles; ``*_realisations`` seeds)."""

    name: str
    n_large: int
    large_pressures: tuple
    n_mid: int
    mid_pressures: tuple
    realisations: int
    rim_pressures: tuple
    rim_fractions: tuple  # clamp radius / smaller cell side
    rim_realisations: int
    ensemble_n: tuple
    ensemble_pressures: tuple
    ensemble_realisations: int
    size_n: tuple
    size_pressures: tuple
    fig3a_realisations: int
    fig3a_pressure: float = 1e-3
    # global responses below the lengths' pressures at N = n_mid (the compression u⊥ rows)
    deep_pressures: tuple = ()
    # the finite-size form under shear, shear-stabilised packings (sizes where ℓ* ≳ L is reached)
    shear_size_n: tuple = ()
    shear_size_pressures: tuple = ()
    shear_size_realisations: int = 0
    n_bootstrap: int = 100
    correlation_bins: int = 20
    n_ratio: int = 15  # K/G grid of the clamped point fits (fit_moduli's default)
    # a third size of the lengths part, box-tested against n_large (0: none)
    n_huge: int = 0
    huge_pressures: tuple = ()

    @property
    def length_sizes(self) -> tuple:
        """``((N, pressures), ...)`` of the lengths part, smallest N first."""
        sizes = ((self.n_mid, self.mid_pressures), (self.n_large, self.large_pressures))
        return sizes + (((self.n_huge, self.huge_pressures),) if self.n_huge else ())


SCALE_MODES = {
    "scale": ScaleMode(
        "scale",
        n_large=40000,
        large_pressures=(1e-2, 1e-3, 1e-4, 1e-5),
        n_mid=10000,
        mid_pressures=(1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6),
        realisations=20,
        rim_pressures=(1e-2, 1e-3, 1e-4, 1e-5),
        rim_fractions=(0.2, 0.3, 0.45),
        rim_realisations=10,
        ensemble_n=(256, 1024, 4096, 10000),
        ensemble_pressures=(1e-1, 1e-2, 1e-3, 1e-4, 1e-5),
        ensemble_realisations=20,
        size_n=(256, 1024, 4096, 10000, 16384),
        size_pressures=(1e-2, 1e-3, 1e-4, 1e-5),
        fig3a_realisations=216,
        deep_pressures=(1e-7, 1e-8),
        shear_size_n=(64, 128, 256, 512, 1024),
        shear_size_pressures=(1e-4, 1e-5, 1e-6),
        shear_size_realisations=20,
        # issue 34: R_c ≈ 175 <d>, where 1/Δz and Δz^-1/2 separate at p = 1e-4 below a tenth of the clamp
        n_huge=160000,
        huge_pressures=(1e-2, 1e-3, 1e-4),
    ),
    # the test suite's: every part, tiny (API only)
    "smoke": ScaleMode(
        "smoke",
        n_large=1000,
        large_pressures=(1e-2, 1e-3),
        n_mid=500,
        mid_pressures=(1e-1, 1e-2, 1e-3),
        realisations=3,
        rim_pressures=(1e-2, 1e-3),
        rim_fractions=(0.3, 0.45),
        rim_realisations=2,
        ensemble_n=(64, 128),
        ensemble_pressures=(1e-1, 1e-2),
        ensemble_realisations=3,
        size_n=(64, 128),
        size_pressures=(1e-2, 1e-3),
        fig3a_realisations=4,
        fig3a_pressure=1e-2,
        deep_pressures=(1e-4,),
        shear_size_n=(64, 128),
        shear_size_pressures=(1e-2, 1e-3),
        shear_size_realisations=3,
        n_bootstrap=10,
        correlation_bins=8,
        n_ratio=5,
        n_huge=1500,
        huge_pressures=(1e-2,),
    ),
}


# ---------------------------------------------------------------- scenes
GLOBAL_LOADS = (
    {"type": "simple_shear", "name": "simple_shear", "gamma": 1e-6},
    {"type": "compression", "name": "compression", "gamma": 1e-6},
)
INFLATION = {"type": "inflation", "name": "inflation", "dR": 1.0, "boundary": Clamped.name}
DIPOLES = (
    {"type": "dipole", "name": "dipole", "boundary": Periodic.name},
    {"type": "dipole", "name": "dipole_clamped", "boundary": Clamped.name},
    {"type": "dipole", "name": "dipole_bare", "boundary": Periodic.name, "prestress": False},
)


def ensemble_scene(
    folder, cache, n, p, realisations, loads=(), observables=None, box="isotropic", name="", files=None, physics=None
):
    """A Hertz ensemble at one pressure: the packings of ``validate_hertz.toml`` (so every tier and
    ``--full`` share packings seed for seed) with the given loads and observables; ``files``: these
    packing files instead (the usable realisations of a failed ensemble, ``Runner._kept``);
    ``physics``: settings added to the scene's (e.g. ``{"prestress": False}``)."""
    d = tomllib.loads((SCENES / "validate_hertz.toml").read_text())
    d["scene"] = {"name": name or f"scale-N{n}-p{p:.0e}", "output": str(Path(folder).resolve())}
    d["scene"]["cache"] = str(Path(cache).resolve())
    if files is None:
        d["packings"].update(n=int(n), pressures=[float(p)], realisations=int(realisations))
    else:
        d["packings"] = {"files": [str(Path(f).resolve()) for f in files]}
    if box != "isotropic":
        d["packings"]["box"] = box
    d["physics"] = {"boundary": Clamped.name, "clamp_radius": "auto", **(physics or {})}
    d["loads"] = [dict(ld) for ld in loads]
    d["observables"] = observables or {"moduli": True, "delta_z": True}
    return parse_scene(d, source=str(SCENES / "validate_hertz.toml"), root=SCENES)


def lengths_scene(folder, cache, n, p, realisations, bins, with_global, files=None):
    loads = [INFLATION, *DIPOLES] + (list(GLOBAL_LOADS) if with_global else [])
    obs = {
        "moduli": True,
        "delta_z": True,
        "rings": {"bins": 16, "spacing": "log", "load": "inflation"},
        "bond_correlation": {"bins": int(bins), "spacing": "log", "loads": [d["name"] for d in DIPOLES]},
    }
    if with_global:
        obs["alpha"] = {"bins": 40, "loads": ["simple_shear", "compression"]}
    return ensemble_scene(
        folder, cache, n, p, realisations, loads, obs, name=f"scale-lengths-N{n}-p{p:.0e}", files=files
    )


# ---------------------------------------------------------------- memoised API calls
def memo(cache: Cache, kind: str, fn, params: dict, deps=(), compute=True):
    """``fn(**params)``'s value through the cache, keyed by ``params``, ``deps`` and ``fn``'s code.

    For the tier's analyses that are not scene stages (inflation and clamped point fits of cached
    packings): ``deps`` are the cache keys of the packings they read. ``compute=False``: the cached
    value, or None.
    """
    version = function_fingerprint(fn)
    key = stage_key(kind, {k: v for k, v in params.items() if k != "packings"}, list(deps), version)
    hit, value = cache.get(kind, key)
    if hit or not compute:
        return value if hit else None
    value = fn(**params)
    cache.put(kind, key, value, lineage={kind: version})
    return value


def packing_keys(P) -> list:
    return [st.key for st in P.stages.values() if st.kind == "packing"]


def is_cached(P) -> bool:
    """Whether every stage of plan ``P`` is in its cache (a part is rendered only then)."""
    from ..workflow.stages import STAGES

    cache = Cache(P.scene.cache_dir)
    # figures are not results; the factorisations are never stored (in-memory stages)
    kept = [st for st in P.stages.values() if st.kind != "plot" and STAGES[st.kind].cached]
    return all(cache.has(st.sub, st.key) for st in kept)


# ---------------------------------------------------------------- running
PARTS = ("lengths", "rim", "ensembles", "size", "fig3a", "deep", "shear_size")


def _get(R, sc, tag, execute, keep=None):
    """The plan of scene ``sc`` once all its stages are cached: run it if ``execute``; None if not ready.

    ``keep(files) -> scene``: where ``sc`` failed, the scene of its usable packings
    (:meth:`granresp.validate.runner.Runner.run`)."""
    if execute:
        return R.run(sc, tag, keep_jammed=keep)
    P = plan(sc)
    if is_cached(P):
        return P
    return R.kept(sc, tag, keep) if keep is not None else None


def _memo_ok(cache, kind, fn, params, deps, execute):
    """:func:`memo`, computing only if ``execute``; a fit that cannot be made is reported (None), not fatal."""
    try:
        return memo(cache, kind, fn, params, deps, compute=execute)
    except (GranrespError, ValueError) as exc:
        log.warning("%s failed: %s", kind, exc)
        return None


def beside_full(claims, out, n) -> list:
    """The global-response claims at N = ``n``, renamed, with the full report's N = 1e3 value beside each."""
    f = Path(out) / "claims.json"
    full = {c["key"]: c for c in json.loads(f.read_text())} if f.exists() else {}
    res = []
    for c in claims:
        o = full.get(c.key)
        side = (
            f"; full report (N = 1e3): {o['value']:.3g} [{o['ci'][0]:.3g}, {o['ci'][1]:.3g}]"
            if o and o["value"] is not None and all(x is not None for x in o["ci"])
            else ""
        )
        res.append(dataclasses.replace(c, key=f"scale_{c.key}_N{n}", what=f"{c.what} (N = {n}{side})"))
    return res


def run_scale(
    mode="scale", out="validation/report", parts=None, cache=None, workers=None, scheduler=None, quiet=False,
    packings=None, records=None,
):  # fmt: skip
    """Run (or resume) the at-scale tier and write ``out/scale/SECTION.md``; returns its path.

    Parameters
    ----------
    mode : {"scale", "smoke"}
    out : path
        The report folder: the section, its claims and figures go to ``out/scale/``, and the
        section is spliced into ``out/REPORT.md`` if that exists.
    parts : sequence of str, optional
        The parts to compute (default all, :data:`PARTS`); the others are rendered from the
        cache as far as it holds them.
    cache : path, optional
        The stage cache (default :func:`default_cache`); the scenes' own outputs go beside it (``runs/``).
    packings : path, optional
        The lengths part on these packing files instead of jamming: ``packings/N{n}/p{p:.0e}/*.npz``
        (sorted, the first ``realisations``; as :func:`granresp.validate.length_scales.run_lengths`
        takes them), e.g. the packings an earlier code made (``validation/export_cached_packings.py``).
        An (N, p) without files is pending. The other parts jam as always.
    records : path, optional
        A record store (:mod:`granresp.validate.records`, e.g. ``validation/data/scale_records``):
        an (N, p) of the lengths part (N_mid excepted: its global responses are not recorded)
        whose every realisation has a record there is read from them, not from the cache and
        without running; one the cache holds, or that this run computes, gets its records written.
    """
    if mode not in SCALE_MODES:
        raise ValueError(f"mode must be one of {', '.join(SCALE_MODES)}, got {mode!r}")
    todo = tuple(PARTS if parts is None else parts)
    bad = [p for p in todo if p not in PARTS]
    if bad:
        raise ValueError(f"unknown part(s) {', '.join(bad)}; parts: {', '.join(PARTS)}")
    M = SCALE_MODES[mode]
    out = Path(out)
    cache = Path(cache) if cache is not None else default_cache()
    runs = cache.parent / ("runs" if mode == "scale" else f"runs-{mode}")
    C = Cache(cache)
    R = Runner(workers=workers, scheduler=scheduler, quiet=quiet)
    B = 40 if mode == "smoke" else 400
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, flush=True))
    t0 = time.perf_counter()
    done, pending = {}, {}

    # lengths (N_mid also carries the global responses, the K and rim fits read its packings)
    ex = "lengths" in todo
    L, mid_plans, boxes = {}, {}, {}
    missing, rec_pending = [], []
    for n, ps in M.length_sizes:
        for p in ps:
            files, sub = None, f"lengths_N{n}"
            if packings is not None:
                files = sorted((Path(packings) / f"N{n}" / f"p{p:.0e}").glob("*.npz"))[: M.realisations]
                sub = f"lengths_files_N{n}"
                if not files:
                    missing.append(f"N = {n}, p = {p:.0e}")
                    continue
            # records: one-seed scenes of the same parameters (N_mid's global responses are not recorded)
            one = None
            if records is not None and files is None and n != M.n_mid:
                one = lengths_scene(runs / sub / f"p{p:.0e}", C.root, n, p, 1, M.correlation_bins, False)
                got, lack = recorded(records, one, range(M.realisations))
                if not lack:
                    say(f"scale: lengths N = {n}, p = {p:.0e} from {len(got)} records in {records}")
                    L[(n, p)] = merge_records(got)
                    continue
                rec_pending.append(f"N = {n}, p = {p:.0e}: {len(got)} of {M.realisations} recorded")
            say(f"scale: lengths N = {n}, p = {p:.0e}") if ex else None
            sc = lengths_scene(
                runs / sub / f"p{p:.0e}", C.root, n, p, M.realisations, M.correlation_bins, n == M.n_mid, files
            )
            P = _get(R, sc, f"lengths N={n} p={p:.0e}", ex)
            if P is not None:
                L[(n, p)] = lengths_data(P, n == M.n_mid)
                if n == M.n_mid:
                    mid_plans[p] = P
                if one is not None:
                    write_records(records, one, range(M.realisations))
    need = sum(len(ps) for _, ps in M.length_sizes)
    mid = {p: L[(M.n_mid, p)] for p in M.mid_pressures if (M.n_mid, p) in L}
    # deep: global responses at N_mid below the lengths' pressures (jam continues the cached ladders)
    ex = "deep" in todo
    deep = {}
    for p in M.deep_pressures:
        say(f"scale: deep N = {M.n_mid}, p = {p:.0e}") if ex else None
        obs = {"moduli": True, "delta_z": True, "alpha": {"bins": 40, "loads": ["simple_shear", "compression"]}}
        folder = runs / f"deep_N{M.n_mid}" / f"p{p:.0e}"

        def deep_scene(files=None, folder=folder, p=p, obs=obs):
            # files: the realisations that jammed, where some could not (a saddle at 1e-8)
            return ensemble_scene(
                folder if files is None else folder / "kept",
                C.root,
                M.n_mid,
                p,
                M.realisations,
                GLOBAL_LOADS,
                obs,
                name=f"scale-deep-N{M.n_mid}-p{p:.0e}",
                files=files,
            )

        P = _get(R, deep_scene(), f"deep N={M.n_mid} p={p:.0e}", ex, keep=deep_scene)
        if P is not None:
            deep[p] = hertz_data(P, local=False, glob=True)
    if len(deep) < len(M.deep_pressures):
        pending["deep"] = f"{len(deep)} of {len(M.deep_pressures)} pressures below the lengths' at N = {M.n_mid} cached"
    if L:
        cl, table, per, boxes = analyse_lengths(M, L, B)
        done["lengths"] = (cl, table)
        # K from local response: the inflation fit of the N_mid packings
        fits = {}
        for p, P in mid_plans.items():
            f = _memo_ok(
                C,
                "scale_inflation_fit",
                inflation_fit_summary,
                {"packings": mid[p]["packings"], "n_bootstrap": M.n_bootstrap},
                packing_keys(P),
                ex,
            )
            if f is not None:
                fits[p] = f
        if fits:
            done["k_local"] = analyse_k_local(M, mid, fits)
        if len(fits) < len(mid_plans):
            pending["k_local"] = f"{len(fits)} of {len(mid_plans)} pressures fitted"
        if mid and any("simple_shear" in e for e in mid.values()):
            from .claims import _alpha_claims, _displacement_claims, _energy_claims, energy_table

            G = [{**mid, **deep}[p] for p in sorted({**mid, **deep})]
            cl = _alpha_claims(G, B, M.n_mid) + _displacement_claims(G, B, M.n_mid) + _energy_claims(G, B, M.n_mid)
            done["global"] = (beside_full(cl, out, M.n_mid), energy_table(G))
    if len(L) < need:
        pending["lengths"] = (
            f"{len(L)} of {need} (N, p) ensembles cached"
            + (f" (no packing files in {packings} for {'; '.join(missing)})" if missing else "")
            + (f" (records in {records}: {'; '.join(rec_pending)})" if rec_pending else "")
        )

    # rim: clamped point fits of the first rim_realisations N_mid packings
    ex = "rim" in todo
    rim = {}
    for p in M.rim_pressures:
        if p not in mid:
            continue
        pks = mid[p]["packings"][: M.rim_realisations]
        side = min(float(np.min(np.abs(np.diag(np.asarray(pk.cell))))) for pk in pks)
        keys = mid[p]["packing_keys"][: M.rim_realisations]
        row = []
        for frac in M.rim_fractions:
            say(f"scale: rim p = {p:.0e}, R_c = {frac} L") if ex else None
            f = _memo_ok(
                C,
                "scale_clamped_fit",
                clamped_fit_summary,
                {"packings": pks, "clamp_radius": frac * side, "n_bootstrap": M.n_bootstrap, "n_ratio": M.n_ratio},
                keys,
                ex,
            )
            if f is not None:
                row.append(f)
        if len(row) == len(M.rim_fractions):
            rim[p] = row
    if len(rim) >= 2:
        done["rim"] = analyse_rim(M, mid, rim, B, boxes["lstar"].f_star if boxes else 0.0)
    if len(rim) < len(M.rim_pressures):
        pending["rim"] = f"{len(rim)} of {len(M.rim_pressures)} pressures fitted at every clamp radius"

    # fixed-cell and shear-stabilised ensembles
    ex = "ensembles" in todo
    fixed, shear = {}, {}
    for n in M.ensemble_n:
        for p in M.ensemble_pressures:
            for box, store in (("isotropic", fixed), ("shear", shear)):
                say(f"scale: ensembles N = {n}, p = {p:.0e}, box = {box}") if ex else None
                sc = ensemble_scene(
                    runs / f"ensemble_{box}_N{n}" / f"p{p:.0e}",
                    C.root,
                    n,
                    p,
                    M.ensemble_realisations,
                    box=box,
                    name=f"scale-{box}-N{n}-p{p:.0e}",
                )
                P = _get(R, sc, f"{box} N={n} p={p:.0e}", ex)
                if P is not None:
                    store[(n, p)] = hertz_data(P, local=False, glob=False)
    nens = len(M.ensemble_n) * len(M.ensemble_pressures)
    if fixed and shear:
        done["ensembles"] = analyse_ensembles(M, fixed, shear, B)
    if len(fixed) + len(shear) < 2 * nens:
        pending["ensembles"] = f"{len(fixed)} fixed-cell and {len(shear)} shear-stabilised of {nens} (N, p) each"

    # finite size
    ex = "size" in todo
    size = {}
    for n in M.size_n:
        for p in M.size_pressures:
            if n == M.n_mid and p in mid:
                size[(n, p)] = mid[p]
                continue
            say(f"scale: size N = {n}, p = {p:.0e}") if ex else None
            sc = ensemble_scene(
                runs / f"size_N{n}" / f"p{p:.0e}",
                C.root,
                n,
                p,
                M.realisations,
                GLOBAL_LOADS,
                {"moduli": True, "delta_z": True, "alpha": {"bins": 40, "loads": ["simple_shear", "compression"]}},
                name=f"scale-size-N{n}-p{p:.0e}",
            )
            P = _get(R, sc, f"size N={n} p={p:.0e}", ex)
            if P is not None:
                size[(n, p)] = hertz_data(P, local=False, glob=True)
    if len({n for n, _ in size}) >= 2:
        done["size"] = analyse_size(M, size, B)
    if len(size) < len(M.size_n) * len(M.size_pressures):
        pending["size"] = f"{len(size)} of {len(M.size_n) * len(M.size_pressures)} (N, p) ensembles cached"

    # the finite-size form under shear on shear-stabilised packings
    ex = "shear_size" in todo
    ssz = {}
    for n in M.shear_size_n:
        for p in M.shear_size_pressures:
            say(f"scale: shear size N = {n}, p = {p:.0e}") if ex else None
            sc = ensemble_scene(
                runs / f"shear_size_N{n}" / f"p{p:.0e}",
                C.root,
                n,
                p,
                M.shear_size_realisations,
                GLOBAL_LOADS[:1],
                {"moduli": True, "delta_z": True, "alpha": {"bins": 40, "loads": ["simple_shear"]}},
                box="shear",
                name=f"scale-shear-size-N{n}-p{p:.0e}",
            )
            P = _get(R, sc, f"shear size N={n} p={p:.0e}", ex)
            if P is not None:
                ssz[(n, p)] = hertz_data(P, local=False, glob=True, loads=("simple_shear",))
    if len({n for n, _ in ssz}) >= 2:
        done["shear_size"] = analyse_shear_size(M, ssz, B)
    if len(ssz) < len(M.shear_size_n) * len(M.shear_size_pressures):
        pending["shear_size"] = (
            f"{len(ssz)} of {len(M.shear_size_n) * len(M.shear_size_pressures)} (N, p) shear-stabilised cached"
        )

    # Fig. 3a at 216 realisations
    ex = "fig3a" in todo
    say("scale: Fig. 3a") if ex else None
    ld = {"type": "point_force", "name": "point_force", "force": [0.0, -1.0], "boundary": Periodic.name}
    fo = runs / "fig3a" / f"p{M.fig3a_pressure:.0e}"

    def fig3a_scene(files=None):
        obs = {"moduli": True, "delta_z": True, "point_fit": {"n_bootstrap": M.n_bootstrap, "load": "point_force"}}
        folder = fo if files is None else fo / "kept"
        realisations = M.fig3a_realisations
        return ensemble_scene(
            folder, C.root, M.n_mid, M.fig3a_pressure, realisations, [ld], obs, "isotropic", "scale-fig3a", files
        )

    P = _get(R, fig3a_scene(), "fig3a", ex, keep=fig3a_scene)
    if P is not None:
        fit = next(iter(stage_values(P, "fe_fit:point_force").values()))
        mods = list(stage_values(P, "moduli").values())
        Kg, Gg = (float(np.mean([m["reduced"][k] for m in mods])) for k in ("K", "G"))
        done["fig3a"] = analyse_fig3a(M, fit, M.n_mid, Kg, Gg)
    else:
        pending["fig3a"] = (
            f"{M.fig3a_realisations} realisations at N = {M.n_mid}, p = {M.fig3a_pressure:.0e} not cached"
        )

    from . import scale_figures as sf

    fdir = out / "scale" / "figures"
    fdir.mkdir(parents=True, exist_ok=True)
    figs = {}
    if "lengths" in done:
        figs["lengths"] = sf.lengths_figure(M, L, per, fdir)
    if "rim" in done:
        figs["rim"] = sf.rim_figure(M, mid, rim, fdir)
    if "ensembles" in done:
        figs["ensembles"] = sf.ensembles_figure(M, fixed, fdir)
    if "size" in done:
        beta = next(c.value for c in done["size"][0] if c.key == "scale_size_collapse")
        if np.isfinite(beta):
            figs["size"] = sf.size_figure(M, size, beta, fdir)
    f = out / "claims.json"  # the full report's length rows, judged by the same anchors
    full = full_length_claims(json.loads(f.read_text()), boxes, M.n_mid) if f.exists() else []
    if full:
        done["full"] = (full, [])
    seconds = time.perf_counter() - t0
    source = ""
    if packings is not None:
        source = f"The lengths part ran on the packing files of `{packings}`"
        prov = Path(packings) / "provenance.json"
        if prov.exists():
            versions = sorted({v.get("code_version", "?")[:8] for v in json.loads(prov.read_text()).values()})
            source += f" (made by code {', '.join(versions)}; `provenance.json` there)"
        source += "; the other parts jammed their own."
    path = write_section(out, M, done, pending, figs, R, seconds, cache, source=source, packings=packings)
    say(f"wrote {path} ({seconds:.0f} s, {len(R.executed)} stages executed)")
    return path

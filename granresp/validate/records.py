"""Per-seed records of the at-scale lengths data: results that outlive the machine that computed them.

At N = 1.6e5 the lengths part and the bulk study are ~10 CPU hours, more than a sitting computes,
and their stage cache lives outside the repository on a machine that may not come back. A *record*
is what the tier's analyses read of one realisation, small enough to commit (~17 kB), so
realisations computed in different sittings, on different machines, add up to one ensemble. Two
kinds:

- ``lengths_record``: :func:`granresp.validate.scale_analysis.lengths_data` of a one-seed lengths
  scene of the at-scale tier, without the packings: Δz, the pressure, K and G, the inflation's
  :class:`~granresp.response.rings.RingStats`, the dipoles' bond correlations, the clamp radius and
  half cell side (:func:`make_record`).
- ``bulk_record``: :func:`granresp.validate.bulk.bulk_data` of the bulk study's two one-seed scenes
  (spectrum, compliance and dipoles; the dipoles without prestress) of the same packing
  (:func:`make_bulk_record`).

A record store is a :class:`granresp.workflow.cache.Cache` folder. A record's key is
:func:`granresp.workflow.cache.stage_key` of the cache keys of the stages its scenes read (packing,
contacts, moduli, rings, correlations, spectra: each keyed by its parameters, its seed and the
fingerprint of its code) and of the data function's own code, so a record of other parameters or of
other code is never read for this one: it stays in the folder, unread, until :func:`stale_records`
lists it. Each record also carries the CPU seconds its scene took where the writer knew them
(``cost``: stage kind → CPU s, as ``validation/scale_chain.py`` logs them). :func:`merge_records`
makes one ensemble of either kind, exactly as the data function makes it of an ensemble scene.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..workflow.cache import Cache, stage_key
from ..workflow.fingerprint import function_fingerprint
from ..workflow.planner import plan
from .bulk import bulk_data
from .scale_analysis import PEAK_WINDOW, lengths_data

#: the store's entry kind of the lengths records
KIND = "lengths_record"
#: of the bulk records
BULK_KIND = "bulk_record"


def record_versions() -> dict:
    """``{record kind: code version}`` of the current code, for the cache commands
    (:func:`granresp.workflow.maintenance.current_versions`): ``granresp cache prune`` on a record store
    removes the records no current code reads, and keeps the rest."""
    return {KIND: function_fingerprint(lengths_data), BULK_KIND: function_fingerprint(bulk_data)}


def _read_kinds() -> frozenset:
    from ..workflow.stages import STAGES

    # figures are not data, factorisations never stored; every other stage of the scene feeds the record
    return frozenset(k for k, s in STAGES.items() if k != "plot" and s.cached)


def seed_scene(sc, seed):
    """Scene ``sc`` (one realisation) at seed ``seed``: its stages' keys are those of that seed in any ensemble
    of the same parameters (a packing's key depends on its seed, not on the scene that made it)."""
    return replace(
        sc, packings={**sc.packings, "seed": int(seed)}, scene={**sc.scene, "name": f"{sc.scene['name']}-s{seed}"}
    )


def record_key(P) -> str:
    """The record key of plan ``P`` (one seed): its stages' keys and the code of :func:`lengths_data`."""
    kinds = _read_kinds()
    deps = sorted(st.key for st in P.stages.values() if st.kind in kinds)
    return stage_key(KIND, {}, deps, function_fingerprint(lengths_data))


def make_record(P, cost=None) -> dict:
    """The record of plan ``P`` from its cache (``RuntimeError`` if a stage is not cached).

    Parameters
    ----------
    P : Plan
        A lengths scene of one realisation (:func:`granresp.validate.scale.lengths_scene`).
    cost : dict, optional
        ``{stage kind: CPU s}`` of the run that computed it.
    """
    d = {k: v for k, v in lengths_data(P, False).items() if k != "packings"}
    d["cost"] = {str(k): float(v) for k, v in (cost or {}).items()}
    return d


def put_record(store, P, record) -> str:
    """Write ``record`` of plan ``P`` to the store folder ``store``; returns its key."""
    key = record_key(P)
    Cache(store).put(KIND, key, record, lineage={KIND: function_fingerprint(lengths_data)})
    return key


def get_record(store, P):
    """The record of plan ``P`` in the store folder ``store``, or None."""
    hit, v = Cache(store).get(KIND, record_key(P))
    return v if hit else None


def bulk_record_key(P, Pb) -> str:
    """The key of the bulk record of plans ``P`` (spectrum, compliance, dipoles) and ``Pb`` (no prestress)."""
    kinds = _read_kinds()
    deps = sorted(st.key for Q in (P, Pb) for st in Q.stages.values() if st.kind in kinds)
    return stage_key(BULK_KIND, {}, deps, function_fingerprint(bulk_data))


def make_bulk_record(P, Pb, cost=None) -> dict:
    """The bulk record of the bulk study's one-seed plans ``P`` and ``Pb`` (its dipoles without prestress)
    from their cache (``RuntimeError`` if a stage is not cached); ``cost``: ``{stage kind: CPU s}``."""
    d = bulk_data(P, Pb)
    d["cost"] = {str(k): float(v) for k, v in (cost or {}).items()}
    return d


def put_bulk_record(store, P, Pb, record) -> str:
    """Write the bulk ``record`` of plans ``P``, ``Pb`` to ``store``; returns its key."""
    key = bulk_record_key(P, Pb)
    Cache(store).put(BULK_KIND, key, record, lineage={BULK_KIND: function_fingerprint(bulk_data)})
    return key


def get_bulk_record(store, P, Pb):
    """The bulk record of plans ``P``, ``Pb`` in ``store``, or None."""
    hit, v = Cache(store).get(BULK_KIND, bulk_record_key(P, Pb))
    return v if hit else None


def recorded(store, scene, seeds) -> tuple:
    """``(records, missing)``: the records in ``store`` of ``scene`` (one realisation) at each of ``seeds``, in
    order, and the seeds without one."""
    got, missing = [], []
    for s in seeds:
        r = get_record(store, plan(seed_scene(scene, s)))
        (got.append(r) if r is not None else missing.append(int(s)))
    return got, missing


def recorded_bulk(store, scene, bare, seeds) -> tuple:
    """``(records, missing)`` as :func:`recorded`, of the bulk study's one-realisation scenes ``scene`` and
    ``bare`` (the same packings without prestress)."""
    got, missing = [], []
    for s in seeds:
        r = get_bulk_record(store, plan(seed_scene(scene, s)), plan(seed_scene(bare, s)))
        (got.append(r) if r is not None else missing.append(int(s)))
    return got, missing


def write_bulk_records(store, scene, bare, seeds) -> int:
    """As :func:`write_records`, the bulk records of ``scene`` and ``bare`` (one realisation) at ``seeds``."""
    k = 0
    for s in seeds:
        P, Pb = plan(seed_scene(scene, s)), plan(seed_scene(bare, s))
        if get_bulk_record(store, P, Pb) is None:
            try:
                put_bulk_record(store, P, Pb, make_bulk_record(P, Pb))
            except RuntimeError:  # not cached
                continue
            k += 1
    return k


def write_records(store, scene, seeds) -> int:
    """Write the record of ``scene`` (one realisation) at each of ``seeds`` that the scene's cache holds and
    ``store`` does not; returns how many were written."""
    k = 0
    for s in seeds:
        P = plan(seed_scene(scene, s))
        if get_record(store, P) is None:
            try:
                put_record(store, P, make_record(P))
            except RuntimeError:  # not cached
                continue
            k += 1
    return k


def stale_records(store, plans) -> list:
    """The record files in ``store`` that none of ``plans`` reads (other parameters or other code).

    ``plans``: lengths plans, and ``(P, Pb)`` pairs of bulk plans."""
    keys = {bulk_record_key(*P) if isinstance(P, tuple) else record_key(P) for P in plans}
    kinds = (KIND, BULK_KIND)
    return sorted(e.path for e in Cache(store).entries(read=False) if e.kind in kinds and e.key not in keys)


def merge_records(per: list) -> dict:
    """One ensemble from one-realisation data ``per`` (records, or :func:`lengths_data` or :func:`bulk_data`
    of one-seed plans), in order: what the data function gives of the ensemble scene of those seeds.

    Per-realisation lists and arrays are concatenated (the compliance ratios stacked, one row per
    realisation; each harmonic's wavelength the mean over realisations, as :func:`bulk_data` takes
    it); the clamp radius and half side are the smallest, the peak windows follow them; the
    compliance residual is the largest. ``cost`` becomes ``costs``, one per realisation.
    """
    if not per:
        raise ValueError("merge_records needs at least one realisation")
    ns = {int(e["n"]) for e in per}
    if len(ns) > 1:
        raise ValueError(f"records of different N cannot be merged: {sorted(ns)}")
    if len({frozenset(e) for e in per}) > 1:
        raise ValueError("records of different kinds cannot be merged (their fields differ)")
    d = dict(per[0])
    for k, v in d.items():
        if isinstance(v, list):
            d[k] = [x for e in per for x in e[k]]
        elif k == "correlation":
            d[k] = {nm: [x for e in per for x in e[k][nm]] for nm in v}
        elif k == "compliance":
            d[k] = {
                pol: dict(
                    wavelength=np.mean([np.asarray(e[k][pol]["wavelength"], float) for e in per], axis=0),
                    ratio=np.concatenate([np.asarray(e[k][pol]["ratio"], float) for e in per], axis=0),
                )
                for pol in v
            }
        elif isinstance(v, np.ndarray) and v.ndim == 1:
            d[k] = np.concatenate([np.asarray(e[k]) for e in per])
    d["half_side"] = min(float(e["half_side"]) for e in per)
    if "clamp_radius" in d:
        d["clamp_radius"] = min(float(e["clamp_radius"]) for e in per)
    if "compliance_residual" in d:
        d["compliance_residual"] = max(float(e["compliance_residual"]) for e in per)
    if isinstance(d["peak_window"], dict):
        d["peak_window"] = {
            nm: PEAK_WINDOW * (d["clamp_radius"] if nm == "dipole_clamped" else d["half_side"])
            for nm in d["peak_window"]
        }
    else:
        d["peak_window"] = PEAK_WINDOW * d["half_side"]
    d.pop("cost", None)
    d["costs"] = [e.get("cost", {}) for e in per]
    return d

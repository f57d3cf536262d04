"""Per-seed records of the at-scale lengths data: results that outlive the machine that computed them.

At N = 1.6e5 the lengths part is ~14 CPU hours, more than a sitting computes, and its stage cache
lives outside the repository on a machine that may not come back. A *record* is what the tier's
lengths analysis reads of one realisation (:func:`granresp.validate.scale_analysis.lengths_data` of
a one-seed lengths scene, without the packings): Δz, the pressure, K and G, the inflation's
:class:`~granresp.response.rings.RingStats`, the dipoles' bond correlations, the clamp radius and
half cell side. It is a few hundred kB, small enough to commit, so realisations computed in
different sittings, on different machines, add up to one ensemble.

A record store is a :class:`granresp.workflow.cache.Cache` folder (kind ``lengths_record``).
A record's key is :func:`granresp.workflow.cache.stage_key` of the cache keys of the stages its
scene reads (packing, contacts, moduli, rings, correlations: each keyed by its parameters, its seed
and the fingerprint of its code) and of :func:`lengths_data`'s own code, so a record of other
parameters or of other code is never read for this one: it stays in the folder, unread, until
:func:`stale_records` lists it. Each record also carries the CPU seconds its scene took where the
writer knew them (``cost``: stage kind → CPU s, as ``validation/scale_chain.py`` logs them).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..workflow.cache import Cache, stage_key
from ..workflow.fingerprint import function_fingerprint
from ..workflow.planner import plan
from .scale_analysis import PEAK_WINDOW, lengths_data

#: the store's entry kind
KIND = "lengths_record"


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


def recorded(store, scene, seeds) -> tuple:
    """``(records, missing)``: the records in ``store`` of ``scene`` (one realisation) at each of ``seeds``, in
    order, and the seeds without one."""
    got, missing = [], []
    for s in seeds:
        r = get_record(store, plan(seed_scene(scene, s)))
        (got.append(r) if r is not None else missing.append(int(s)))
    return got, missing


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
    """The record files in ``store`` that none of ``plans`` reads (other parameters or other code)."""
    keys = {record_key(P) for P in plans}
    return sorted(e.path for e in Cache(store).entries(read=False) if e.kind == KIND and e.key not in keys)


def merge_records(per: list) -> dict:
    """One ensemble from one-realisation lengths data ``per`` (records or :func:`lengths_data`), in order.

    Per-realisation lists and arrays are concatenated; the clamp radius and half side are the
    smallest (as :func:`lengths_data` takes them over an ensemble) and the peak windows follow them.
    """
    if not per:
        raise ValueError("merge_records needs at least one realisation")
    ns = {int(e["n"]) for e in per}
    if len(ns) > 1:
        raise ValueError(f"records of different N cannot be merged: {sorted(ns)}")
    d = dict(per[0])
    for k, v in d.items():
        if isinstance(v, list):
            d[k] = [x for e in per for x in e[k]]
        elif k == "correlation":
            d[k] = {nm: [x for e in per for x in e[k][nm]] for nm in v}
        elif isinstance(v, np.ndarray) and v.ndim == 1:
            d[k] = np.concatenate([np.asarray(e[k]) for e in per])
    d["clamp_radius"] = min(float(e["clamp_radius"]) for e in per)
    d["half_side"] = min(float(e["half_side"]) for e in per)
    d["peak_window"] = {
        nm: PEAK_WINDOW * (d["clamp_radius"] if nm == "dipole_clamped" else d["half_side"]) for nm in d["peak_window"]
    }
    d.pop("cost", None)
    d["costs"] = [e.get("cost", {}) for e in per]
    return d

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

import dataclasses
import tempfile
from dataclasses import replace
from pathlib import Path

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


def _lengths_record(P) -> dict:
    return {k: v for k, v in lengths_data(P, False).items() if k != "packings"}


#: each record kind's data of its one-seed plans; the data function's code versions the records
DATA = {KIND: (_lengths_record, lengths_data), BULK_KIND: (bulk_data, bulk_data)}


def record_versions() -> dict:
    """``{record kind: code version}`` of the current code, for the cache commands
    (:func:`granresp.workflow.maintenance.current_versions`): ``granresp cache prune`` on a record store
    removes the records no current code reads, and keeps the rest."""
    return {kind: function_fingerprint(fn) for kind, (_, fn) in DATA.items()}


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


# ---------------------------------------------------------------- either kind, of its one-seed plans
def _key(kind, plans, version=None) -> str:
    kinds = _read_kinds()
    deps = sorted(st.key for Q in plans for st in Q.stages.values() if st.kind in kinds)
    return stage_key(kind, {}, deps, version or function_fingerprint(DATA[kind][1]))


def _make(kind, plans, cost=None) -> dict:
    d = DATA[kind][0](*plans)
    d["cost"] = {str(k): float(v) for k, v in (cost or {}).items()}
    return d


def _put(store, kind, plans, record) -> str:
    key = _key(kind, plans)
    Cache(store).put(kind, key, record, lineage={kind: function_fingerprint(DATA[kind][1])})
    return key


def _get(store, kind, plans):
    hit, v = Cache(store).get(kind, _key(kind, plans))
    return v if hit else None


def _recorded(store, kind, scenes, seeds) -> tuple:
    got, missing = [], []
    for s in seeds:
        r = _get(store, kind, [plan(seed_scene(sc, s)) for sc in scenes])
        (got.append(r) if r is not None else missing.append(int(s)))
    return got, missing


def _write(store, kind, scenes, seeds) -> int:
    k = 0
    for s in seeds:
        plans = [plan(seed_scene(sc, s)) for sc in scenes]
        if _get(store, kind, plans) is None:
            try:
                _put(store, kind, plans, _make(kind, plans))
            except RuntimeError:  # not cached
                continue
            k += 1
    return k


# ---------------------------------------------------------------- the lengths records
def record_key(P, version=None) -> str:
    """The record key of plan ``P`` (one seed): its stages' keys and the code of :func:`lengths_data`
    (``version``: another code version's, as :func:`record_versions` gives it; default the current)."""
    return _key(KIND, [P], version)


def make_record(P, cost=None) -> dict:
    """The record of plan ``P`` from its cache (``RuntimeError`` if a stage is not cached).

    Parameters
    ----------
    P : Plan
        A lengths scene of one realisation (:func:`granresp.validate.scale.lengths_scene`).
    cost : dict, optional
        ``{stage kind: CPU s}`` of the run that computed it.
    """
    return _make(KIND, [P], cost)


def put_record(store, P, record) -> str:
    """Write ``record`` of plan ``P`` to the store folder ``store``; returns its key."""
    return _put(store, KIND, [P], record)


def get_record(store, P):
    """The record of plan ``P`` in the store folder ``store``, or None."""
    return _get(store, KIND, [P])


def recorded(store, scene, seeds) -> tuple:
    """``(records, missing)``: the records in ``store`` of ``scene`` (one realisation) at each of ``seeds``, in
    order, and the seeds without one."""
    return _recorded(store, KIND, [scene], seeds)


def write_records(store, scene, seeds) -> int:
    """Write the record of ``scene`` (one realisation) at each of ``seeds`` that the scene's cache holds and
    ``store`` does not; returns how many were written."""
    return _write(store, KIND, [scene], seeds)


# ---------------------------------------------------------------- the bulk records
def bulk_record_key(P, Pb, version=None) -> str:
    """The key of the bulk record of plans ``P`` (spectrum, compliance, dipoles) and ``Pb`` (no prestress)
    (``version`` as :func:`record_key`'s)."""
    return _key(BULK_KIND, [P, Pb], version)


def make_bulk_record(P, Pb, cost=None) -> dict:
    """The bulk record of the bulk study's one-seed plans ``P`` and ``Pb`` (its dipoles without prestress)
    from their cache (``RuntimeError`` if a stage is not cached); ``cost``: ``{stage kind: CPU s}``."""
    return _make(BULK_KIND, [P, Pb], cost)


def put_bulk_record(store, P, Pb, record) -> str:
    """Write the bulk ``record`` of plans ``P``, ``Pb`` to ``store``; returns its key."""
    return _put(store, BULK_KIND, [P, Pb], record)


def get_bulk_record(store, P, Pb):
    """The bulk record of plans ``P``, ``Pb`` in ``store``, or None."""
    return _get(store, BULK_KIND, [P, Pb])


def recorded_bulk(store, scene, bare, seeds) -> tuple:
    """``(records, missing)`` as :func:`recorded`, of the bulk study's one-realisation scenes ``scene`` and
    ``bare`` (the same packings without prestress)."""
    return _recorded(store, BULK_KIND, [scene, bare], seeds)


def write_bulk_records(store, scene, bare, seeds) -> int:
    """As :func:`write_records`, the bulk records of ``scene`` and ``bare`` (one realisation) at ``seeds``."""
    return _write(store, BULK_KIND, [scene, bare], seeds)


def stale_records(store, plans) -> list:
    """The record files in ``store`` that none of ``plans`` reads (other parameters or other code).

    ``plans``: lengths plans, and ``(P, Pb)`` pairs of bulk plans."""
    keys = {_key(BULK_KIND, P) if isinstance(P, tuple) else _key(KIND, [P]) for P in plans}
    return sorted(e.path for e in Cache(store).entries(read=False) if e.kind in DATA and e.key not in keys)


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


# ---------------------------------------------------------------- a new code version of the same data
#: what a record says of the CPU its scene took: from the run's log and its folder, not from its stages
_BOOKKEEPING = frozenset({"cost", "cpu_per_realisation"})


def _same(a, b) -> bool:
    """Whether two decoded records are equal: arrays bit for bit (NaN equal to NaN), recursively."""
    if dataclasses.is_dataclass(a) and not isinstance(a, type):
        return type(a) is type(b) and all(_same(getattr(a, f.name), getattr(b, f.name)) for f in dataclasses.fields(a))
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return isinstance(b, (list, tuple)) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        a, b = np.asarray(a), np.asarray(b)
        nan = a.dtype.kind in "fc" and b.dtype.kind in "fc"
        return a.shape == b.shape and bool(np.array_equal(a, b, equal_nan=nan))
    if isinstance(a, float) and isinstance(b, float) and np.isnan(a) and np.isnan(b):
        return True
    return bool(a == b)


def rekey_records(store, kind, plan_sets, old_version) -> dict:
    """Move the records of ``plan_sets`` kept under code version ``old_version`` to the current version's key.

    A record's code version (:func:`record_versions`) covers every module its data function imports,
    so an edit there that does not change what the function computes (an import moved, a module's
    unrelated code) still re-keys every record. This carries the records across such an edit, and
    checks it: a record whose stages are in its plans' cache is recomputed with the current code and
    must equal the stored one, bit for bit but for its CPU bookkeeping (``cost``, and the
    ``cpu_per_realisation`` its scene folder's log gives) — else ``ValueError``, and nothing has moved; a record
    whose stages are not cached (another machine's) moves on that evidence and the caller's word.
    A record already under the current key is left as it is; the old file is removed once the new
    one is written.

    Parameters
    ----------
    store : path
        The record store (a :class:`granresp.workflow.cache.Cache` folder).
    kind : str
        ``KIND`` or ``BULK_KIND``.
    plan_sets : list of list of Plan
        The one-seed plans of each record (``[P]`` of a lengths record, ``[P, Pb]`` of a bulk one).
    old_version : str
        The code version the records were written under (their entries' ``lineage``).

    Returns
    -------
    dict
        ``{"moved", "verified", "current", "absent"}``: records moved, of which recomputed and equal;
        records already under the current key; plan sets with no record under either.
    """
    if kind not in DATA:
        raise ValueError(f"unknown record kind {kind!r}; one of {sorted(DATA)}")
    cache = Cache(store)
    count = dict(moved=0, verified=0, current=0, absent=0)
    moves = []
    with tempfile.TemporaryDirectory() as tmp:
        fresh = Cache(Path(tmp))
        for plans in plan_sets:
            new, old = _key(kind, plans), _key(kind, plans, old_version)
            if cache.has(kind, new):
                count["current"] += 1
                continue
            hit, rec = cache.get(kind, old)
            if not hit:
                count["absent"] += 1
                continue
            try:
                again = _make(kind, plans, rec.get("cost"))
            except RuntimeError:  # its stages are not cached here
                again = None
            if again is not None:
                fresh.put(kind, new, again)
                again = fresh.get(kind, new)[1]  # through the codec, as the store gives it back
                if not _same(*({k: v for k, v in d.items() if k not in _BOOKKEEPING} for d in (rec, again))):
                    raise ValueError(f"the current code computes another {kind} for {old}: it is not moved")
                count["verified"] += 1
            moves.append((old, new, rec))
    for old, new, rec in moves:
        cache.put(kind, new, rec, lineage={kind: function_fingerprint(DATA[kind][1])})
        cache.path(kind, old).unlink()
        count["moved"] += 1
    return count

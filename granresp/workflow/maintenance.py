"""Managing a cache folder: what it holds, whether it is sound, what no current code can use.

The functions behind ``granresp cache ls | verify | prune | du``. An entry is
*usable* when every stage kind of its lineage (the stage and the kinds
upstream of it, :attr:`granresp.workflow.planner.Stage.lineage`) has the code
version the current code gives it (:func:`current_versions`); an entry made by
other code can never be a cache hit again, since the code version is part of
every key. The code version includes the platform's BLAS kernel
(:func:`granresp.workflow.fingerprint.platform_tag`): a cache shared by
machines of different kinds keeps each kind's entries apart, and ``prune``
run on one kind removes the others'.
"""

from __future__ import annotations

import time
from collections import defaultdict
from datetime import datetime
from pathlib import Path

from .cache import Cache
from .stages import STAGES, stage_version

__all__ = ["open_cache", "current_versions", "usable", "summary", "verify", "prune", "human_size", "parse_date"]


def open_cache(folder) -> Cache:
    """The cache in ``folder``; a ``ValueError`` naming the folder if there is none."""
    p = Path(folder)
    if not p.exists():
        raise ValueError(f"cache folder {p} does not exist")
    if not p.is_dir():
        raise ValueError(f"{p} is not a folder (a cache is a folder of stage folders)")
    return Cache(p)


def current_versions(extra: dict | None = None) -> dict:
    """``{stage kind: code version}`` of the current code (``extra``: other cached kinds, e.g. studies)."""
    return {**{k: stage_version(k) for k in STAGES}, **(extra or {})}


def usable(entry, current: dict) -> str | None:
    """Why no current code can use ``entry``, or None if it can."""
    if entry.error:
        return f"invalid: {entry.error}"
    lineage = entry.meta.get("lineage") or {}
    if not lineage:
        return "no code lineage recorded"
    for kind, version in lineage.items():
        if kind not in current:
            return f"made for a stage kind the code no longer has ({kind})"
        if current[kind] != version:
            return f"made by other {kind} code ({version[:8]}, now {current[kind][:8]})"
    return None


def human_size(n: float) -> str:
    for unit in ("B", "kB", "MB", "GB"):
        if n < 1000 or unit == "GB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1000.0
    return f"{n:.1f} TB"  # pragma: no cover


def _age(seconds: float) -> str:
    for unit, s in (("d", 86400), ("h", 3600), ("min", 60)):
        if seconds >= s:
            return f"{seconds / s:.0f} {unit}"
    return f"{seconds:.0f} s"


def summary(cache: Cache, current: dict) -> str:
    """Entries per stage kind: count, size, own code versions (``*``: the current one), age range."""
    rows = defaultdict(lambda: {"n": 0, "size": 0, "versions": defaultdict(int), "t": [], "bad": 0})
    now = time.time()
    for e in cache.entries():
        r = rows[e.kind]
        r["n"] += 1
        r["size"] += e.size
        if e.error:
            r["bad"] += 1
            continue
        own = next(iter((e.meta.get("lineage") or {}).values()), None)  # the stage's own kind comes first
        v = own or "?"
        r["versions"][v[:8] + ("*" if own and usable(e, current) is None else "")] += 1
        r["t"].append(e.meta.get("created", e.mtime))
    total = sum(r["size"] for r in rows.values())
    lines = [f"cache {cache.root}: {sum(r['n'] for r in rows.values())} entries, {human_size(total)}"]
    if rows:
        lines.append(f"{'kind':<22}{'entries':>8}{'size':>10}  {'newest':>7}  {'oldest':>7}  code (* = current)")
    for kind in sorted(rows):
        r = rows[kind]
        t = r["t"]
        newest, oldest = (_age(now - max(t)), _age(now - min(t))) if t else ("-", "-")
        code = ", ".join(f"{v} ({n})" for v, n in sorted(r["versions"].items()))
        if r["bad"]:
            code += (", " if code else "") + f"{r['bad']} invalid"
        lines.append(f"{kind:<22}{r['n']:>8}{human_size(r['size']):>10}  {newest:>7}  {oldest:>7}  {code}")
    return "\n".join(lines)


def verify(cache: Cache) -> tuple[int, list]:
    """``(number of files, [(path, reason)])``: every file in the stage folders that is not a valid entry."""
    entries = list(cache.entries())
    return len(entries), [(e.path, e.error) for e in entries if e.error]


def parse_date(text: str) -> float:
    """An ISO date or date-time (``2026-12-01``, ``2026-12-01T12:00``) as seconds since the epoch (local time)."""
    try:
        return datetime.fromisoformat(text).timestamp()
    except ValueError:
        raise ValueError(f"--older-than must be an ISO date such as 2026-12-01, got {text!r}") from None


def prune(cache: Cache, current: dict, older_than: float | None = None, dry_run: bool = False) -> list:
    """Remove what no current code can use (and, with ``older_than``, entries made before it).

    Returns ``[(path, reason)]`` of what was (with ``dry_run``: would be) removed,
    stale temporaries of killed writers included.
    """
    out = []
    for e in cache.entries():
        why = usable(e, current)
        if why is None and older_than is not None and e.meta.get("created", e.mtime) < older_than:
            why = "older than the given date"
        if why is not None:
            out.append((e.path, why))
    out += [(p, "temporary of a killed writer") for p in cache.stale_temporaries()]
    if not dry_run:
        for p, _ in out:
            try:
                p.unlink()
            except FileNotFoundError:  # removed by a concurrent prune or sweep
                pass
    return out

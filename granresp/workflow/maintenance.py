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

Every verb works only on a folder marked as a granresp cache (its
:data:`~granresp.workflow.cache.TAG`, written by the cache's first write):
pointed at anything else (an output folder, a home folder) it refuses with a
:class:`~granresp.workflow.cache.NotACacheError`, and in a cache it removes
only what the cache writes, entries (``<kind>/<key>.npz``) and their
temporaries; any other file is listed as not ours and left alone
(:meth:`Cache.foreign`). A cache made before the tag existed is marked by the
next run that writes to it, or by :func:`adopt` (``granresp cache adopt``),
which marks a folder only if every file in it is a valid entry.
"""

from __future__ import annotations

import time
from collections import defaultdict
from datetime import datetime
from pathlib import Path

from .cache import FORMAT, TAG, Cache, NotACacheError, tag_format
from .stages import STAGES, stage_version

__all__ = [
    "open_cache",
    "adopt",
    "current_versions",
    "usable",
    "summary",
    "verify",
    "prune",
    "human_size",
    "parse_date",
]


def _folder(folder) -> Path:
    p = Path(folder)
    if not p.exists():
        raise NotACacheError(f"cache folder {p} does not exist")
    if not p.is_dir():
        raise NotACacheError(f"{p} is not a folder (a cache is a folder of stage folders)")
    return p


def _hint(p: Path) -> str:
    """``"; did you mean P/cache?"`` where there is such a folder (a scene's default cache), else ``""``."""
    sub = p / "cache"
    return f"; did you mean {sub}?" if sub.is_dir() else ""


def open_cache(folder) -> Cache:
    """The granresp cache in ``folder``; a :class:`NotACacheError` naming the folder if it is not one.

    A cache is recognised by its :data:`~granresp.workflow.cache.TAG`. An unmarked folder
    is refused with what it seems to be: a cache made before the tag (every file named as an
    entry: ``granresp cache adopt`` marks it), or something else (an output folder: then the
    message names the ``<folder>/cache`` inside it, if there is one).
    """
    p = _folder(folder)
    fmt = tag_format(p)
    if fmt:
        return Cache(p)
    if fmt == "":
        raise NotACacheError(
            f"{p} is not a granresp cache: its {TAG} was written by another program (no granresp line){_hint(p)}"
        )
    c = Cache(p)
    entries, alien = sum(1 for _ in c.entries(read=False)), c.foreign()
    if entries and not alien:
        raise NotACacheError(
            f"{p} is not marked as a granresp cache (no {TAG}); every file in it is named as a cache entry, "
            f"so it may be one made by granresp before {TAG} existed: `granresp cache adopt {p}` checks every "
            "entry and marks it"
        )
    what = f"it holds {len(alien)} file(s) no granresp cache writes, e.g. {alien[0]}" if alien else "it is empty"
    raise NotACacheError(f"{p} is not a granresp cache (no {TAG}; {what}){_hint(p)}")


def adopt(folder) -> tuple[Cache, int]:
    """Mark ``folder`` as a cache (write its tag) if every file in it is a valid entry; ``(cache, entries)``.

    For a cache made before the tag. A folder holding anything else (a file the cache would
    not write, an entry that does not read) or nothing is refused, naming what is wrong.
    """
    p = _folder(folder)
    c = Cache(p)
    if tag_format(p):
        return c, sum(1 for _ in c.entries(read=False))
    if tag_format(p) == "" or (p / TAG).exists():
        raise NotACacheError(f"{p} has a {TAG} that is not granresp's: not adopted")
    alien = c.foreign()
    if alien:
        raise NotACacheError(
            f"{p} is not adopted as a granresp cache: it holds {len(alien)} file(s) no cache writes, "
            f"e.g. {alien[0]}{_hint(p)}"
        )
    entries = list(c.entries())
    bad = [e for e in entries if e.error]
    if bad:
        raise NotACacheError(
            f"{p} is not adopted as a granresp cache: {len(bad)} of its {len(entries)} entries do not read as "
            f"{FORMAT} entries, e.g. {bad[0].path} ({bad[0].error})"
        )
    if not entries:
        raise NotACacheError(f"{p} is not adopted as a granresp cache: it holds no entries")
    c.mark()
    return c, len(entries)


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
    alien = cache.foreign()
    if alien:
        lines.append(f"{len(alien)} file(s) the cache did not write (left alone by every verb), e.g. {alien[0]}")
    return "\n".join(lines)


def verify(cache: Cache) -> tuple[int, list]:
    """``(number of entries, [(path, reason)])``: every entry file that is not a valid entry.

    Files the cache does not write are not entries and not checked (:meth:`Cache.foreign`).
    """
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
    stale temporaries of killed writers included: only files the cache writes (entries named
    ``<kind>/<key>.npz`` and their temporaries); anything else stays (:meth:`Cache.foreign`).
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

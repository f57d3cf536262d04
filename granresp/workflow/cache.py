"""Resumable on-disk cache of stage results.

Every entry lives at ``<output>/cache/<kind>/<key>.pkl`` where ``key`` is the
SHA-256 of the stage kind, its parameters, the keys of the stages it depends
on and the granresp version (:func:`stage_key`). An entry is written to a
temporary file in the same folder and renamed into place (``os.replace`` is
atomic on POSIX and Windows), so an interrupted run never leaves a
half-written entry. Each file starts with a magic tag and the SHA-256 of its
payload; a truncated or otherwise corrupt entry fails that check, is logged,
removed and recomputed. A writer killed between writing and renaming leaves
only a ``.<name>.*.tmp`` file, which readers never see and :meth:`Cache.sweep`
removes once it is old.
"""

from __future__ import annotations

import hashlib
import json
import logging
import pickle
import time
from pathlib import Path

import numpy as np

from ..core.files import atomic_write_bytes
from ..core.version import __version__

log = logging.getLogger("granresp.workflow.cache")

MAGIC = b"GRCACHE1"


def _canon(o):
    if isinstance(o, dict):
        return {str(k): _canon(v) for k, v in sorted(o.items(), key=lambda kv: str(kv[0]))}
    if isinstance(o, (list, tuple)):
        return [_canon(v) for v in o]
    if isinstance(o, np.ndarray):
        return {
            "__array__": hashlib.sha256(np.ascontiguousarray(o).tobytes()).hexdigest(),
            "shape": list(o.shape),
            "dtype": str(o.dtype),
        }
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, Path):
        return str(o)
    return o


def code_version() -> str:

    return __version__


def stage_key(kind: str, params: dict, deps=(), version: str | None = None) -> str:
    """Content hash (hex) of a stage's inputs and the code version."""
    blob = json.dumps(
        {"kind": kind, "params": _canon(params), "deps": list(deps), "version": version or code_version()},
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(blob.encode()).hexdigest()[:32]


def file_digest(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


class Cache:
    """Stage results under ``root`` (normally ``<output>/cache``)."""

    def __init__(self, root):
        self.root = Path(root)

    def path(self, kind: str, key: str) -> Path:
        return self.root / kind.split(":")[0] / f"{key}.pkl"

    def has(self, kind: str, key: str) -> bool:
        return self.get(kind, key)[0]

    def get(self, kind: str, key: str):
        """``(True, value)`` for a valid entry, ``(False, None)`` if missing or corrupt (then removed)."""
        p = self.path(kind, key)
        try:
            raw = p.read_bytes()
        except FileNotFoundError:
            return False, None
        try:
            if raw[: len(MAGIC)] != MAGIC:
                raise ValueError("bad magic")
            digest, payload = raw[len(MAGIC) : len(MAGIC) + 32], raw[len(MAGIC) + 32 :]
            if hashlib.sha256(payload).digest() != digest:
                raise ValueError("checksum mismatch (truncated or corrupt)")
            return True, pickle.loads(payload)
        except Exception as exc:  # noqa: BLE001 - any unreadable entry is recomputed
            log.warning("corrupt cache entry %s (%s): recomputing", p, exc)
            try:
                p.unlink()
            except OSError:
                pass
            return False, None

    def sweep(self, older_than: float = 3600.0) -> int:
        """Remove temporaries left by writers killed between write and rename; returns how many.

        Only files older than ``older_than`` seconds go, so a run writing into the same
        cache at the same time (another process, a Dask worker) keeps its own.
        """
        if not self.root.is_dir():
            return 0
        now, n = time.time(), 0
        for p in self.root.glob("*/.*.tmp"):
            try:
                if now - p.stat().st_mtime > older_than:
                    p.unlink()
                    n += 1
            except OSError:  # raced with its writer's rename, or with another sweep
                pass
        if n:
            log.info("removed %d stale temporary file(s) from %s", n, self.root)
        return n

    def put(self, kind: str, key: str, value) -> Path:
        payload = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
        p = self.path(kind, key)
        atomic_write_bytes(p, MAGIC + hashlib.sha256(payload).digest() + payload)
        return p

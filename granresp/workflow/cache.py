"""Resumable on-disk cache of stage results: data, never code.

Every entry lives at ``<cache>/<kind>/<key>.npz``. ``key`` is the SHA-256 of
the stage kind, its parameters, the keys of the stages it depends on and the
fingerprint of the code that computes it (:func:`stage_key`;
:mod:`granresp.workflow.fingerprint`), so changed code is recomputed
without anyone bumping a number and an edited docstring recomputes nothing.
An entry is a numpy ``.npz`` file: the result's arrays (:mod:`.codec`) and,
under ``__entry__``, JSON with the result's tree, the stage kind, its key,
the *lineage* (the code fingerprint of the stage and of every stage kind
upstream of it: what :meth:`Cache.prune` checks against the current code),
the platform it was made on, its creation time and a SHA-256 of tree and
arrays. It is read with ``allow_pickle=False``: a pickle, or anything that is
not such an entry, is refused and recomputed, so a shared cache folder cannot
make a reader run code.

An entry is written to a temporary file in the same folder and renamed into
place (``os.replace`` is atomic on POSIX and Windows): an interrupted run
never leaves a half-written entry, and two runs writing the same entry at
once (two processes, Dask workers) each leave a complete one. A corrupt or
truncated entry fails its checksum, is logged, removed and recomputed. A
writer killed between writing and renaming leaves only a ``.<name>.*.tmp``
file, which readers never see and :meth:`Cache.sweep` removes once it is old.

A cache is recognisable: its first write leaves ``CACHEDIR.TAG`` at its root
(:data:`TAG`; the `Cache Directory Tagging <https://bford.info/cachedir/>`_
signature line, which backup tools honour, and a ``granresp`` line naming the
format), and what the cache wrote is recognisable by its name: an entry is
``<kind>/<32 hex digits>.npz`` (:data:`ENTRY_NAME`), a temporary
``<kind>/.<entry name>.*.tmp`` (:data:`TEMP_NAME`). ``granresp cache`` refuses a
folder without the tag and never removes anything else
(:mod:`granresp.workflow.maintenance`).

An entry of a stage that writes files (figures, VTU fields, fits) records the
SHA-256 of each (``put(..., files=...)``); :meth:`Cache.get` serves it only
while every one of those files is still the one it wrote.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import re
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..core import jsonio
from ..core.errors import GranrespError
from ..core.files import atomic_write_bytes, atomic_write_text
from ..core.version import __version__
from .codec import decode, encode
from .fingerprint import platform_tag

log = logging.getLogger("granresp.workflow.cache")

#: the entry format; a reader refuses any other
FORMAT = "granresp-cache-2"
SUFFIX = ".npz"
#: the file that marks a folder as a granresp cache (Cache Directory Tagging Specification 1.0)
TAG = "CACHEDIR.TAG"
#: the first line the specification requires of a tag
TAG_SIGNATURE = "Signature: 8a477f597d28d172789f06886806bc55"
#: the tag's line that says the cache is granresp's, followed by its format
TAG_LINE = "# granresp cache format: "
#: an entry's file name in its stage folder (a :func:`stage_key`: 32 hex digits)
ENTRY_NAME = re.compile(r"[0-9a-f]{32}" + re.escape(SUFFIX))
#: a writer's temporary beside an entry (:func:`granresp.core.files.atomic_write_bytes`)
TEMP_NAME = re.compile(r"\.[0-9a-f]{32}" + re.escape(SUFFIX) + r"\.[^/]*\.tmp")
#: the tag's own temporaries at the root
TAG_TEMP_NAME = re.compile(r"\." + re.escape(TAG) + r"\.[^/]*\.tmp")


class NotACacheError(GranrespError, ValueError):
    """A folder given as a cache that is not one granresp made (or not yet marked as one)."""


def tag_text() -> str:
    """The content of :data:`TAG`."""
    return (
        f"{TAG_SIGNATURE}\n"
        "# This file is a cache directory tag created by granresp: this folder holds its stage cache\n"
        "# (results it can recompute), which backup tools honouring the tag leave out.\n"
        f"{TAG_LINE}{FORMAT}\n"
        "# For information about cache directory tags, see https://bford.info/cachedir/\n"
    )


def tag_format(root) -> str | None:
    """The granresp format named by ``root``'s :data:`TAG`; ``""`` if the tag is another program's; None if none.

    A tag is valid if it begins with :data:`TAG_SIGNATURE` (the specification); it is granresp's if a
    line begins with :data:`TAG_LINE`.
    """
    try:
        text = (Path(root) / TAG).read_bytes()[:4096].decode("utf-8", "replace")
    except (FileNotFoundError, NotADirectoryError, IsADirectoryError):
        return None
    if not text.startswith(TAG_SIGNATURE):
        return None
    for line in text.splitlines():
        if line.startswith(TAG_LINE):
            return line[len(TAG_LINE) :].strip() or "?"
    return ""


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


def stage_key(kind: str, params: dict, deps=(), version: str = "") -> str:
    """Content hash (hex) of a stage's inputs: kind, parameters, dependency keys and code ``version``.

    ``version`` is the stage's code fingerprint (:func:`granresp.workflow.stages.stage_version`).
    """
    blob = json.dumps(
        {"kind": kind, "params": _canon(params), "deps": list(deps), "version": version},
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


def _checksum(tree: str, arrays: dict) -> str:
    h = hashlib.sha256(tree.encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name}:{a.dtype.str}:{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


class EntryError(ValueError):
    """A cache file that is not a valid entry (corrupt, truncated, another format, a pickle)."""


@dataclass(frozen=True)
class Entry:
    """What a cache file says about itself (:meth:`Cache.entries`)."""

    path: Path
    kind: str  #: stage kind (the folder), e.g. ``"moduli"``
    key: str
    size: int  #: bytes on disk
    mtime: float  #: seconds since the epoch
    meta: dict | None  #: the entry's JSON header; None when unreadable
    error: str | None  #: why it is not a valid entry, or None


def read_entry(raw: bytes):
    """``(value, meta)`` of an entry's bytes; raises :class:`EntryError` for anything else."""
    try:
        with np.load(io.BytesIO(raw), allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
    except Exception as exc:  # noqa: BLE001 - what numpy raises on a non-npz, a pickle, a bad zip
        if "pickle" in str(exc):
            raise EntryError("a pickle, refused: reading it would run the code it names") from None
        raise EntryError(f"not an entry ({type(exc).__name__}: {exc})") from None
    try:
        meta = json.loads(str(arrays.pop("__entry__")[()]))
    except Exception as exc:  # noqa: BLE001
        raise EntryError(f"no entry header ({type(exc).__name__})") from None
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise EntryError(f"format {meta.get('format') if isinstance(meta, dict) else None!r}, not {FORMAT!r}")
    if _checksum(meta.get("tree", ""), arrays) != meta.get("checksum"):
        raise EntryError("checksum mismatch (truncated or corrupt)")
    try:
        return decode(meta["tree"], arrays), meta
    except Exception as exc:  # noqa: BLE001
        raise EntryError(f"undecodable ({type(exc).__name__}: {exc})") from None


class Cache:
    """Stage results under ``root`` (normally ``<output>/cache``).

    Parameters
    ----------
    root : str or path-like
        The cache folder (created by the first write, which leaves :data:`TAG` in it).
    """

    def __init__(self, root):
        self.root = Path(root)
        self._tagged = False

    def mark(self) -> None:
        """Write :data:`TAG` at the root (creating it) unless a tag is there; never replaces another's tag."""
        if self._tagged:
            return
        if not (self.root / TAG).exists():  # another program's tag stays (the verbs then refuse the folder)
            atomic_write_text(self.root / TAG, tag_text())  # concurrent writers write the same text
        self._tagged = True

    def path(self, kind: str, key: str) -> Path:
        """The entry file ``<root>/<kind>/<key>.npz`` (whether or not it exists).

        Parameters
        ----------
        kind : str
            The stage kind (a ``kind:sub`` suffix is ignored).
        key : str
            The entry's key.

        Returns
        -------
        Path
            The file's path.
        """
        return self.root / kind.split(":")[0] / f"{key}{SUFFIX}"

    def has(self, kind: str, key: str) -> bool:
        """Whether a valid entry ``(kind, key)`` is there (:meth:`get`).

        Parameters
        ----------
        kind : str
            The stage kind.
        key : str
            The entry's key.

        Returns
        -------
        bool
            True for a valid entry.
        """
        return self.get(kind, key)[0]

    def get(self, kind: str, key: str, files=None):
        """``(True, value)`` for a valid entry, ``(False, None)`` if missing or corrupt (then removed).

        An entry that records files (``put(..., files=...)``) is a hit only while each of them
        exists with the SHA-256 it had when the entry was written (else it stays, to be
        overwritten by the recomputation). ``files(value)``: the files the value must have
        recorded (e.g. :func:`granresp.workflow.stages.written_files`); an entry that did not
        record one of them is not a hit either.

        Parameters
        ----------
        kind : str
            The stage kind (its folder; a ``kind:sub`` suffix is ignored).
        key : str
            The entry's key (32 hex digits).
        files : callable, optional
            ``files(value)`` -> the files the entry must have recorded.

        Returns
        -------
        hit : bool
            Whether a valid entry was read.
        value : object or None
            Its value (None on a miss).
        """
        p = self.path(kind, key)
        try:
            before = p.stat()
            raw = p.read_bytes()
        except FileNotFoundError:
            return False, None
        try:
            value, meta = read_entry(raw)
        except EntryError as exc:
            log.warning("bad cache entry %s (%s): recomputing", p, exc)
            try:
                now = p.stat()
                # only the file that was read: a concurrent writer may have renamed a good one into place
                if (now.st_ino, now.st_mtime_ns) == (before.st_ino, before.st_mtime_ns):
                    p.unlink()
            except OSError:
                pass
            return False, None
        recorded = meta.get("files") or {}
        if files is not None and any(str(f) not in recorded for f in files(value)):
            log.info("cache entry %s does not record the files it names: recomputing", p)
            return False, None
        for f, digest in recorded.items():
            if not _same_file(f, digest):
                log.info("%s is not the file cache entry %s wrote (changed or missing): recomputing", f, p)
                return False, None
        return True, value

    def stale_temporaries(self, older_than: float = 3600.0) -> list:
        """Temporaries (``.<name>.*.tmp``) older than ``older_than`` seconds: left by killed writers.

        Younger ones may belong to a run writing into the same cache right now (another
        process, a Dask worker) and are left alone.

        Parameters
        ----------
        older_than : float
            Age in seconds.

        Returns
        -------
        list of Path
            The temporaries.
        """
        if not self.root.is_dir():
            return []
        now, out = time.time(), []
        for p in self.root.glob("*/.*.tmp"):
            if not TEMP_NAME.fullmatch(p.name) or p.parent.is_symlink():  # not one of ours: left alone
                continue
            try:
                if now - p.stat().st_mtime > older_than:
                    out.append(p)
            except OSError:  # raced with its writer's rename
                pass
        return out

    def sweep(self, older_than: float = 3600.0) -> int:
        """Remove the :meth:`stale_temporaries`; returns how many went.

        Parameters
        ----------
        older_than : float
            Age in seconds (as :meth:`stale_temporaries`).

        Returns
        -------
        int
            The number removed.
        """
        n = 0
        for p in self.stale_temporaries(older_than):
            try:
                p.unlink()
                n += 1
            except OSError:  # raced with another sweep
                pass
        if n:
            log.info("removed %d stale temporary file(s) from %s", n, self.root)
        return n

    def put(self, kind: str, key: str, value, lineage: dict | None = None, files=()) -> Path:
        """Store ``value`` (data: see :mod:`.codec`) as the entry ``(kind, key)``; returns its path.

        ``lineage``: ``{stage kind: code fingerprint}`` of the stage and its upstream kinds.
        ``files``: the files the stage wrote (paths as its result names them); their SHA-256
        is recorded and checked by :meth:`get`. The first write marks the folder (:meth:`mark`).

        Parameters
        ----------
        kind : str
            The stage kind.
        key : str
            The entry's key (32 hex digits: :func:`granresp.workflow.cache.stage_key`).
        value : object
            The result (numpy arrays, numbers, strings, lists and dicts of them).
        lineage : dict, optional
            Code fingerprints of the stage and its upstream kinds.
        files : sequence of path
            Files the stage wrote.

        Returns
        -------
        Path
            The entry file.
        """
        if not ENTRY_NAME.fullmatch(key + SUFFIX):  # the cache writes only files it recognises as its own
            raise ValueError(f"a cache key is 32 hex digits (stage_key), got {key!r}")
        tree, arrays = encode(value)
        meta = {
            "format": FORMAT,
            "kind": kind,
            "key": key,
            "lineage": dict(lineage or {}),
            "platform": platform_tag(),
            "granresp": __version__,
            "created": time.time(),
            "tree": tree,
            "checksum": _checksum(tree, arrays),
        }
        if files:
            meta["files"] = {str(f): file_digest(f) for f in files}
        self.mark()
        buf = io.BytesIO()
        np.savez(buf, __entry__=np.array(jsonio.dumps(meta, indent=None)), **arrays)
        p = self.path(kind, key)
        atomic_write_bytes(p, buf.getvalue())
        return p

    def entries(self, read: bool = True):
        """Every entry file (``<kind>/<key>.npz``, :data:`ENTRY_NAME`) of the cache, as :class:`Entry`.

        Valid or not (``error``); temporaries and files the cache does not name so
        (:meth:`foreign`) are left out. ``read=False``: sizes and times only (no entry
        is opened; ``meta`` is None).

        Parameters
        ----------
        read : bool
            Open every entry (its metadata, or the error that makes it invalid).

        Yields
        ------
        Entry
            Path, kind, key, size, time, metadata and error of each entry file.
        """
        if not self.root.is_dir():
            return
        for folder in sorted(q for q in self.root.iterdir() if q.is_dir() and not q.is_symlink()):
            for p in sorted(folder.iterdir()):
                if not p.is_file() or not ENTRY_NAME.fullmatch(p.name):
                    continue
                st = p.stat()
                meta, error = None, None
                if read:
                    try:
                        meta = read_entry(p.read_bytes())[1]
                    except EntryError as exc:
                        error = str(exc)
                yield Entry(
                    path=p, kind=folder.name, key=p.stem, size=st.st_size, mtime=st.st_mtime, meta=meta, error=error
                )

    def foreign(self) -> list:
        """Everything under the root that this cache did not write: left alone by every ``granresp cache`` verb.

        Not ours: any file or folder at the root but :data:`TAG` (and its temporaries) and the stage
        folders, and anything in a stage folder that is neither an entry (:data:`ENTRY_NAME`) nor an
        entry's temporary (:data:`TEMP_NAME`). Folders inside stage folders are listed, not entered.

        Returns
        -------
        list of Path
            The files and folders that are not the cache's.
        """
        if not self.root.is_dir():
            return []
        out = []
        for q in sorted(self.root.iterdir()):
            if q.name == TAG or TAG_TEMP_NAME.fullmatch(q.name):
                continue
            if not q.is_dir() or q.is_symlink():
                out.append(q)
                continue
            for p in sorted(q.iterdir()):
                ours = p.is_file() and (ENTRY_NAME.fullmatch(p.name) or TEMP_NAME.fullmatch(p.name))
                if not ours:
                    out.append(p)
        return out


def _same_file(path, digest: str) -> bool:
    try:
        return file_digest(path) == digest
    except OSError:  # missing, unreadable
        return False

"""Atomic file writes: a temporary file in the target's folder, flushed, then renamed into place.

A reader sees either the old file or the whole new one, never a truncated one,
and an interrupted writer leaves at most a ``.<name>.*.tmp`` temporary beside
the target (:meth:`granresp.workflow.cache.Cache.sweep` removes stale ones).
A file written here has the mode a plain ``open`` would give it,
``0o666 & ~umask`` (:func:`file_mode`), not the ``0o600`` of :func:`tempfile.mkstemp`:
reports, figures and cache entries are readable by whoever the umask lets read them.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path

__all__ = ["atomic_write_bytes", "atomic_write_text", "file_mode", "temporary_beside"]


def _umask_from_proc() -> int | None:
    """The process's umask from ``/proc/self/status`` (Linux >= 4.7), or None where there is none."""
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("Umask:"):
                    return int(line.split()[1], 8)
    except (OSError, ValueError, IndexError):
        pass
    return None


def _umask_by_setting() -> int:
    # set-and-restore: not thread-safe (another thread creating a file in between would get mode 0o022
    # applied), so done once, at import, before any thread of ours runs
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


#: the umask at import: the fallback where /proc cannot tell the current one
_IMPORT_UMASK = _umask_by_setting() if _umask_from_proc() is None else None


def file_mode() -> int:
    """``0o666 & ~umask``: the mode ``open(path, "w")`` gives a new file (the current umask where it can be read).

    Returns
    -------
    int
        The permission bits, e.g. ``0o644`` under umask ``022``.
    """
    mask = _umask_from_proc()
    if mask is None:
        mask = _IMPORT_UMASK if _IMPORT_UMASK is not None else 0o022
    return 0o666 & ~mask


def _mkstemp(folder: Path, prefix: str, suffix: str) -> tuple[int, str]:
    """:func:`tempfile.mkstemp` in ``folder``, with the mode of :func:`file_mode` instead of ``0o600``."""
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=prefix, suffix=suffix)
    if hasattr(os, "fchmod"):  # POSIX; on Windows the mode bits do not apply
        try:
            os.fchmod(fd, file_mode())
        except BaseException:
            os.close(fd)
            os.unlink(tmp)
            raise
    return fd, tmp


def temporary_beside(path, suffix: str = ".tmp") -> str:
    """A new empty temporary file ``.<stem>.*<suffix>`` in ``path``'s folder (mode :func:`file_mode`), closed.

    For writers that need a path (meshio picks the format by the suffix); rename it onto ``path``
    with :func:`os.replace` once written.

    Parameters
    ----------
    path : str or path-like
        The file the temporary will replace (its folder is created if missing).
    suffix : str
        Suffix of the temporary's name.

    Returns
    -------
    str
        The temporary file's path.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _mkstemp(path.parent, f".{path.stem}.", suffix)
    os.close(fd)
    return tmp


def atomic_write_bytes(path, data: bytes) -> None:
    """Write ``data`` to ``path`` via a temporary file and an atomic rename.

    Parameters
    ----------
    path : str or path-like
        Destination (its folder is created if missing).
    data : bytes
        The file's content.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = _mkstemp(path.parent, f".{path.name}.", ".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def atomic_write_text(path, text: str) -> None:
    """Write ``text`` (UTF-8) to ``path`` atomically, as :func:`atomic_write_bytes`.

    Parameters
    ----------
    path : str or path-like
        Destination (its folder is created if missing).
    text : str
        The file's content.
    """
    atomic_write_bytes(path, text.encode())

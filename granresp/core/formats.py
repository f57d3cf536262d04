"""The registry of packing file formats by file-name suffix, which :meth:`Packing.load` and ``save`` dispatch on.

core holds the registry and no format. Each format is one module of :mod:`granresp.io`
(``.npz``: :mod:`granresp.io.npz`; LAMMPS data and dump files: :mod:`granresp.io.lammps`,
:mod:`granresp.io.lammps_dump`; extended XYZ: :mod:`granresp.io.extxyz`; GSD:
:mod:`granresp.io.gsd`) that calls :func:`register_format` when it is imported, with its name,
its suffixes, its reader and its writer: the registry holds the functions, so core never
imports io (io sits above core in the layers, ``[tool.importlinter]``) and a new format
is one io module. ``granresp/__init__.py`` imports :mod:`granresp.io`, and importing any
granresp module runs it first, so the registry is filled whenever a packing can be loaded.

Conventions
-----------
* A suffix is matched case-insensitively at the end of the file name (``x.NPZ`` is ``.npz``);
  the longest registered suffix that matches wins. Each suffix belongs to one format.
* A reader is called as ``read(path, law, *, alpha, epsilon, **law_params)`` (the keyword
  arguments of :meth:`Packing.load`) and returns a :class:`Packing`; a writer as
  ``write(path, packing)``, writing atomically to ``path`` as given.
* One format is the default (``.npz``, granresp's own): :meth:`Packing.save` writes a name that
  ends in no registered suffix in it, the default suffix appended. :meth:`Packing.load` refuses
  such a name, naming its suffix and the registered formats (:func:`reader_for`).
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import dataclass

# No ``__registrants__`` here (:mod:`granresp.workflow.fingerprint`): what a packing *file* gives
# depends on its reader, and the planner puts the reader's own fingerprint in the key of a packing
# read from a file (:func:`granresp.workflow.planner.plan`); a jammed packing, and everything
# computed from one, does not depend on the file formats, so editing one recomputes nothing else.

__all__ = ["FileFormat", "FORMATS", "register_format", "format_for", "reader_for", "writer_for", "describe_formats"]


@dataclass(frozen=True)
class FileFormat:
    """A packing file format: its name, suffixes, reader and writer.

    Attributes
    ----------
    name : str
        Short name (``"npz"``, ``"lammps-data"``), for messages and listings.
    suffixes : tuple of str
        The file-name endings it owns, lower case with the dot (``(".data", ".lmp")``).
    read : callable
        ``read(path, law=None, *, alpha=None, epsilon=None, **law_params) -> Packing``.
    write : callable or None
        ``write(path, packing) -> None``; None for a format granresp only reads.
    summary : str
        One line on what the format is (``"LAMMPS data file, atom_style sphere"``).
    default : bool
        The format :meth:`Packing.save` uses for a name that has no registered suffix.
    """

    name: str
    suffixes: tuple[str, ...]
    read: Callable
    write: Callable | None = None
    summary: str = ""
    default: bool = False


#: The registered formats by name, in the order they registered (:func:`register_format`).
FORMATS: dict[str, FileFormat] = {}


def register_format(
    name: str, suffixes, read: Callable, write: Callable | None = None, *, summary: str = "", default: bool = False
) -> FileFormat:
    """Register a packing file format (called by its module in :mod:`granresp.io` at import).

    Parameters
    ----------
    name : str
        The format's name; registering a name again replaces that format (a reloaded module).
    suffixes : iterable of str
        Its file-name endings, each starting with ``"."`` (stored lower case).
    read, write, summary, default
        As :class:`FileFormat`.

    Returns
    -------
    FileFormat

    Raises
    ------
    ValueError
        A suffix that does not start with a dot or that another format owns, no suffix, or a
        second default format.
    """
    suffixes = tuple(s.lower() for s in suffixes)
    if not suffixes or any(not s.startswith(".") or len(s) < 2 for s in suffixes):
        raise ValueError(f"file format {name!r}: suffixes must be like '.npz', got {suffixes!r}")
    others = {f.name: f for f in FORMATS.values() if f.name != name}
    for other in others.values():
        taken = sorted(set(suffixes) & set(other.suffixes))
        if taken:
            raise ValueError(f"file format {name!r}: suffix {taken[0]!r} is already the format {other.name!r}'s")
        if default and other.default:
            raise ValueError(f"file format {name!r}: {other.name!r} is already the default format")
    fmt = FileFormat(name, suffixes, read, write, summary, default)
    FORMATS[name] = fmt
    return fmt


def _suffix(path: str) -> str:
    """The file name's last suffix, lower case (``""`` for none), for messages."""
    return os.path.splitext(os.path.basename(path))[1].lower()


def format_for(path) -> FileFormat | None:
    """The registered format whose suffix ends ``path`` (the longest that does), or None.

    Parameters
    ----------
    path : str or path-like
        A file name (compared case-insensitively).

    Returns
    -------
    FileFormat or None
        ``None`` when no registered suffix ends the name.
    """
    name = os.path.basename(os.fspath(path)).lower()
    best = None
    for fmt in FORMATS.values():
        for s in fmt.suffixes:
            if name.endswith(s) and len(name) > len(s) and (best is None or len(s) > len(best[0])):
                best = (s, fmt)
    return best[1] if best else None


def describe_formats() -> str:
    """The registered formats and their suffixes, the default first, for messages.

    Returns
    -------
    str
        ``npz (.npz), lammps-data (.data, .lmp), ...``.
    """
    if not FORMATS:
        return "none (granresp.io was not imported)"
    ordered = sorted(FORMATS.values(), key=lambda f: not f.default)  # stable: then in registration order
    return ", ".join(f"{f.name} ({', '.join(f.suffixes)})" for f in ordered)


def reader_for(path) -> Callable:
    """The reader of ``path``'s format.

    Parameters
    ----------
    path : str or path-like
        The file to read.

    Returns
    -------
    callable
        The format's reader (:attr:`FileFormat.read`).

    Raises
    ------
    ValueError
        ``cannot read packing file PATH: ...`` naming the suffix (or the folder, or its lack of
        one) and the registered formats, when no format owns the name's suffix.
    """
    path = os.fspath(path)
    fmt = format_for(path)
    if fmt is not None:
        return fmt.read
    suffix = _suffix(path)
    if os.path.isdir(path):
        why = "it is a directory, not a file"
    elif suffix:
        why = f"unknown suffix {suffix!r}"
    else:
        why = "the name has no suffix to tell its format"
    raise ValueError(f"cannot read packing file {path}: {why}; the registered formats are {describe_formats()}")


def writer_for(path) -> tuple[Callable, str]:
    """The writer of ``path``'s format and the path to write.

    A name with a registered suffix is written as given in that format; any other name in the
    default format, its first suffix appended (``p`` -> ``p.npz``, ``p.v1`` -> ``p.v1.npz``).

    Parameters
    ----------
    path : str or path-like
        The file to write.

    Returns
    -------
    write : callable
        The format's writer (:attr:`FileFormat.write`).
    path : str
        The path to write (``path``, or with the default format's suffix appended).

    Raises
    ------
    ValueError
        The suffix's format has no writer, or no format is the default.
    """
    path = os.fspath(path)
    fmt = format_for(path)
    if fmt is None:
        fmt = next((f for f in FORMATS.values() if f.default), None)
        if fmt is None:
            raise ValueError(f"cannot write packing file {path}: no default file format is registered")
        path += fmt.suffixes[0]
    if fmt.write is None:
        raise ValueError(
            f"cannot write packing file {path}: granresp reads the format {fmt.name!r} but does not write it; "
            f"the registered formats are {describe_formats()}"
        )
    return fmt.write, path

"""LAMMPS data and dump files of 2D disk packings: read them as a :class:`Packing`, write them.

:func:`read_lammps` reads both kinds (told apart by their content), :func:`write_lammps_data`
writes a data file and :func:`format_lammps_dump` a dump frame's text (the dump file, with a
linear response's columns: :mod:`granresp.io.lammps_dump`). :meth:`granresp.Packing.load` and
:meth:`granresp.Packing.save` reach them by the file name's suffix (:mod:`granresp.core.formats`):
``.data`` / ``.lmp`` (format ``lammps-data``, registered here), ``.dump`` / ``.lammpstrj``
(``lammps-dump``, registered by :mod:`granresp.io.lammps_dump`).

What is read
------------
* **Data files** (the format of LAMMPS's ``read_data``/``write_data``): the first line is a title;
  the header gives ``N atoms``, ``xlo xhi``, ``ylo yhi``, optionally ``zlo zhi`` and
  ``xy xz yz``; the ``Atoms`` section must be ``atom_style sphere``
  (``id type diameter density x y z``, optionally followed by the image flags ``ix iy iz``),
  recognised from its ``Atoms # sphere`` comment or, without a comment, from its 7 or 10
  columns. Other sections are skipped. Data files carry no boundary flags: the cell is taken
  as periodic in x and y. Image flags ``ix iy`` are applied (the centre is ``x + ix a + iy b``).
* **Dump files** (``dump atom``/``dump custom``, text): ``ITEM: TIMESTEP``,
  ``ITEM: NUMBER OF ATOMS``, ``ITEM: BOX BOUNDS [xy xz yz] pp pp pp`` and ``ITEM: ATOMS``
  whose header names the columns: ``id``, a radius (``radius``, or ``diameter``) and the
  centres as unwrapped ``xu yu``, ``x y``, or scaled ``xsu ysu`` / ``xs ys`` (fractional
  coordinates of the cell, converted with it), the first of these found; ``type`` and other columns are ignored. A
  trajectory holds several frames; ``frame`` picks one (default the last, as ``ase.io.read``).
  The boundary flags of x and y must be ``pp`` (periodic). Image flag columns ``ix iy`` are
  applied to ``x y`` (or ``xs ys``) centres. ``ITEM: UNITS`` and ``ITEM: TIME`` before a
  frame's ``ITEM: TIMESTEP`` (LAMMPS's ``dump_modify units/time yes``) are accepted.

Cell and positions
------------------
LAMMPS's restricted triclinic cell has the lattice vectors ``a = (xhi - xlo, 0)`` and
``b = (xy, yhi - ylo)``: granresp's cell matrix, whose columns are the lattice vectors, is
``[[Lx, xy], [0, Ly]]`` (``box = (Lx, Ly)`` when ``xy = 0``). A dump gives the *bounds* of the
tilted box; with ``xz = yz = 0`` LAMMPS documents ``xlo = xlo_bound - min(0, xy)``,
``xhi = xhi_bound - max(0, xy)``. Positions are kept in the file's frame (the corner
``(xlo, ylo)`` of the cell is immaterial to a periodic packing; scaled coordinates are
converted to ``(xlo, ylo) + xs a + ys b``) and moved by their image flags
(``x + (Lx ix + xy iy)``, ``y + Ly iy``, in that order of float operations; any periodic
image is a valid granresp centre). Atoms are put in the order of their ids. A 3D file (``xz`` or ``yz`` tilt, or ``z``
coordinates that are not all equal) is refused, and so is LAMMPS's *general* triclinic form (``avec``/``bvec``/``cvec``,
``BOX BOUNDS abc origin``): write it in the restricted form.

Units: lengths stay in the file's unit, which becomes the packing's own length unit.

Contact law
-----------
LAMMPS has no notion of granresp's contact laws, so a file carries one only if granresp wrote
it: a data file has the header comment ``# granresp law=hertz alpha=2.5 epsilon=1.0`` (the
law's parameters as Python float reprs, exact), a dump the item ``ITEM: UNITS`` with the line
``granresp law=... alpha=... epsilon=...`` (LAMMPS's ``read_dump`` skips that item; any other
``UNITS`` value, e.g. ``lj``, carries no law). A file without one is refused unless the law
is given (``law=`` to :func:`read_lammps` / :meth:`granresp.Packing.load`, ``--law`` to
``granresp info``): nothing is guessed, as a wrong law gives a plausible but wrong pressure.
A law or parameter given that differs from the file's is refused as a conflict. Data files of
granresp 0.1.0 named the law in their title only (``... (law hertz; ...)``): that law is
read, with its parameters as given (default: the law's ``alpha``, ``epsilon = 1``).

Every problem of a file (unreadable, a missing item or section, a wrong atom count, a
non-numeric, NaN or infinite field, a missing column, a non-periodic boundary, a z tilt) is a
``ValueError`` naming the file and the line or key, raised before any packing is built.
"""

from __future__ import annotations

import gzip
import io
import math
import os
import re
import zlib

import numpy as np

from ..core.files import atomic_write_text
from ..core.formats import register_format
from ..core.packing import Packing, resolve_law
from ..core.version import __version__
from ..laws import LAWS

__all__ = [
    "LAMMPS_SUFFIXES",
    "LAMMPS_DATA_SUFFIXES",
    "LAMMPS_DUMP_SUFFIXES",
    "read_lammps",
    "read_lammps_columns",
    "write_lammps_data",
    "lammps_box",
    "format_lammps_dump",
]

#: File names ending so are LAMMPS data files for :meth:`granresp.Packing.load` and :meth:`granresp.Packing.save`
#: (the format ``lammps-data``, registered below).
LAMMPS_DATA_SUFFIXES = (".data", ".lmp")
#: ... and LAMMPS dumps (the format ``lammps-dump``, registered by :mod:`granresp.io.lammps_dump`, its writer's module).
LAMMPS_DUMP_SUFFIXES = (".dump", ".lammpstrj")
#: All LAMMPS suffixes. :func:`read_lammps` reads either kind whatever the name: it tells them apart by content.
LAMMPS_SUFFIXES = LAMMPS_DATA_SUFFIXES + LAMMPS_DUMP_SUFFIXES

_HEADER = {"atoms": 1, "atom types": 1, "xlo xhi": 2, "ylo yhi": 2, "zlo zhi": 2, "xy xz yz": 3}
_GENERAL_TRICLINIC = ("avec", "bvec", "cvec", "abc origin")
_SPHERE = ("id", "type", "diameter", "density", "x", "y", "z")  # atom_style sphere
# unwrapped first: exact, no image arithmetic (granresp's dumps carry both x y and xu yu)
_POSITION_COLUMNS = (("xu", "yu", "zu", False), ("x", "y", "z", False), ("xsu", "ysu", "zsu", True))
_POSITION_COLUMNS += (("xs", "ys", "zs", True),)
_FMT = "%.17g"  # exact round trip of float64
_LAW_TAG = "granresp"  # first word of the law header (data-file comment, dump ITEM: UNITS line)
_PREAMBLE = ("UNITS", "TIME")  # items LAMMPS writes before a frame's ITEM: TIMESTEP


# -- reading ------------------------------------------------------------------------------
def read_lammps(
    path,
    law: str | None = None,
    *,
    alpha: float | None = None,
    epsilon: float | None = None,
    frame: int = -1,
    **law_params,
):
    """Read a 2D packing from a LAMMPS data or dump file (told apart by their content).

    Parameters
    ----------
    path : str or path-like
        A LAMMPS data file (``atom_style sphere``) or a text dump (``ITEM:`` layout), optionally
        gzip-compressed. Formats, cell and position conventions: module docstring.
    law : str, optional
        The contact law's name (see :class:`granresp.Packing`). A file granresp wrote carries
        it and its parameters (module docstring, "Contact law"); leave it and them ``None`` to
        take the file's. A file without a granresp header needs ``law``.
    alpha, epsilon : float, optional
        The power laws' energy exponent and energy scale (see :class:`granresp.Packing`);
        ``None``: the file's, or for a file without a granresp header the law's default.
    frame : int
        Which frame of a dump trajectory (Python indexing: ``0`` the first, ``-1`` the last).
        Ignored for data files.
    **law_params
        The law's other parameters by name (as ``law_params`` of :class:`granresp.Packing`);
        a parameter not given: the file's, else the law's default.

    Returns
    -------
    Packing
        Positions (N, 2) and radii (N,) in the file's length unit, ordered by atom id; the cell
        ``(Lx, Ly)`` or ``[[Lx, xy], [0, Ly]]``; ``metadata`` records ``source`` (the path),
        ``format`` (``"lammps data"`` or ``"lammps dump"``) and, for dumps, ``timestep``,
        ``frame`` and ``n_frames``, for data files the ``title`` line.

    Raises
    ------
    ValueError
        Naming the file and the line or key of the problem (module docstring), no contact law
        (neither in the file nor given), a law or parameter given that contradicts the file's,
        or the packing check that failed (coincident centres, a bad contact law, ...).
    """
    path, lines = _read_lines(path)
    if _is_dump(lines):
        fields, meta, header = _parse_dump(path, lines, frame)
    else:
        fields, meta, header = _parse_data(path, lines)
    meta = {"source": path, **meta}
    chosen = resolve_law(
        f"LAMMPS file {path}", header, law=law, default=None, alpha=alpha, epsilon=epsilon, **law_params
    )
    try:
        return Packing(**fields, **chosen, metadata=meta)
    except ValueError as exc:
        raise ValueError(f"LAMMPS file {path}: {exc}") from None


def read_lammps_columns(path, *, frame: int = -1) -> dict:
    """All per-atom columns of one frame of a LAMMPS dump, ordered by atom id.

    Parameters
    ----------
    path : str or path-like
        A text LAMMPS dump (``ITEM:`` layout).
    frame : int
        Which frame (``0`` the first, ``-1`` the last).

    Returns
    -------
    dict
        Column name (as in the ``ITEM: ATOMS`` header) to a float64 array (N,), rows sorted by
        ``id``; e.g. ``ux``, ``uy``, ``dfx``, ``dfy`` of :func:`granresp.io.lammps_dump.write_lammps_dump`.

    Raises
    ------
    ValueError
        As :func:`read_lammps`; also for a data file (it has no named columns).
    """
    path, lines = _read_lines(path)
    if not _is_dump(lines):
        raise ValueError(f"LAMMPS file {path} is not a dump (no 'ITEM:' lines): its columns have no names")
    fr = _select_frame(path, _dump_frames(path, lines), frame)
    names, table, _ = _dump_table(path, fr)
    return {name: table[:, k].copy() for k, name in enumerate(names)}


def _read_lines(path):
    path = os.fspath(path)
    try:
        with open(path, "rb") as f:
            raw = f.read()
        if raw[:2] == b"\x1f\x8b":
            raw = gzip.decompress(raw)
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ValueError(f"cannot read LAMMPS file {path}: not a text file (not UTF-8)") from None
    except (OSError, EOFError, zlib.error) as exc:  # gzip.BadGzipFile is an OSError
        raise ValueError(f"cannot read LAMMPS file {path}: {exc}") from None
    lines = text.splitlines()
    if not any(s.strip() for s in lines):
        raise ValueError(f"LAMMPS file {path} is empty")
    return path, lines


def _is_dump(lines) -> bool:
    first = next(s for s in lines if s.strip())
    return first.strip().startswith("ITEM:")


def _number(tok: str, path, lineno, what) -> float:
    try:
        x = float(tok)
    except ValueError:
        raise ValueError(f"LAMMPS file {path}, line {lineno}: {what} {tok!r} is not a number") from None
    if not np.isfinite(x):
        raise ValueError(f"LAMMPS file {path}, line {lineno}: {what} is {tok!r}; it must be finite")
    return x


def _integer(tok: str, path, lineno, what) -> int:
    try:
        return int(tok)
    except ValueError:
        raise ValueError(f"LAMMPS file {path}, line {lineno}: {what} {tok!r} is not an integer") from None


def _table(path, rows, names, what):
    """Rows ``[(lineno, tokens), ...]`` as a float64 array (n, len(names)); every field finite.

    ``names`` label the columns in the messages. The conversion is one numpy call; only when it
    fails are the rows searched for the offending field.
    """
    ncol = len(names)
    counts = np.fromiter((len(t) for _, t in rows), dtype=np.int64, count=len(rows))
    bad = np.flatnonzero(counts != ncol)
    if len(bad):
        lineno, toks = rows[bad[0]]
        raise ValueError(
            f"LAMMPS file {path}, line {lineno}: {what} line has {len(toks)} fields, expected {ncol} "
            f"({' '.join(names)})"
        )
    try:
        table = np.array([t for _, t in rows], dtype=float).reshape(len(rows), ncol)
    except ValueError:
        for lineno, toks in rows:
            for name, tok in zip(names, toks):
                _number(tok, path, lineno, f"{what} field {name!r} =")
        raise  # pragma: no cover - numpy refused a row that float() accepts
    finite = np.isfinite(table)
    if not finite.all():
        r, c = np.argwhere(~finite)[0]
        lineno, toks = rows[r]
        raise ValueError(
            f"LAMMPS file {path}, line {lineno}: {what} field {names[c]!r} is {toks[c]!r}; it must be finite"
        )
    return table


def _by_id(path, table, rows, what, col=0):
    """Row order sorting the atoms by their (integral, positive, unique) ids in column ``col``."""
    ids = table[:, col]
    bad = np.flatnonzero((ids != np.round(ids)) | (ids < 1))
    if len(bad):
        lineno, toks = rows[bad[0]]
        raise ValueError(f"LAMMPS file {path}, line {lineno}: {what} atom id {toks[col]!r} is not a positive integer")
    order = np.argsort(ids, kind="stable")
    dup = np.flatnonzero(ids[order][1:] == ids[order][:-1])
    if len(dup):
        a, b = order[dup[0]], order[dup[0] + 1]
        raise ValueError(
            f"LAMMPS file {path}: atom id {int(ids[a])} appears twice (lines {rows[a][0]} and {rows[b][0]})"
        )
    return order


def _check_2d(path, z, rows, order):
    if len(z) and not np.all(z == z[0]):
        k = int(np.flatnonzero(z != z[0])[0])
        raise ValueError(
            f"LAMMPS file {path}, line {rows[order[k]][0]}: z coordinate {float(z[k])!r} differs from the "
            f"first atom's {float(z[0])!r}; granresp reads 2D packings only (all z equal)"
        )


def _radii(path, r, rows, order, name):
    bad = np.flatnonzero(r <= 0)
    if len(bad):
        lineno = rows[order[bad[0]]][0]
        raise ValueError(f"LAMMPS file {path}, line {lineno}: {name} {float(r[bad[0]])!r} is not positive")


def _cell(xlo, xhi, ylo, yhi, xy, path, where):
    lx, ly = xhi - xlo, yhi - ylo
    if not (lx > 0 and ly > 0):
        raise ValueError(
            f"LAMMPS file {path}, {where}: the box has length {lx:.6g} in x and {ly:.6g} in y; both must be positive"
        )
    return np.array([lx, ly]) if xy == 0 else np.array([[lx, xy], [0.0, ly]])


def _law_header(packing) -> str:
    """The law header line: ``granresp law=NAME`` and every parameter of the law as
    ``name=value`` in its declared order (floats as exact reprs), e.g.
    ``granresp law=hertz alpha=2.5 epsilon=1.0``."""
    params = " ".join(f"{k}={float(v)!r}" for k, v in packing.contact_law.params.items())
    return f"{_LAW_TAG} law={packing.law} {params}".rstrip()


def _parse_law_header(text: str, path, lineno) -> dict:
    """``{"law": name, parameter: value, ...}`` of a law header line (:func:`_law_header`)."""
    where = f"LAMMPS file {path}, line {lineno}: the granresp law header {text.strip()!r}"
    toks = text.split()[1:]
    kv = dict(t.split("=", 1) for t in toks if "=" in t)
    if len(kv) != len(toks) or "law" not in kv:
        raise ValueError(f"{where} must read 'granresp law=NAME' followed by the law's parameters as NAME=NUMBER")
    if kv["law"] not in LAWS:
        raise ValueError(f"{where} names an unknown contact law {kv['law']!r}; known laws: {sorted(LAWS)}")
    names = LAWS[kv["law"]].parameter_names()
    if sorted(kv) != sorted(("law", *names)):
        want = " ".join(f"{n}=NUMBER" for n in names)
        raise ValueError(f"{where} must read 'granresp law={kv['law']} {want}'")
    out = {"law": kv["law"]}
    for key in names:
        out[key] = _number(kv[key], path, lineno, f"law header {key} =")
    return out


def _images(path, flags, rows, order, what):
    """Image flags (n, 2) ``ix iy`` of the atom table (sorted), checked to be integers."""
    bad = np.flatnonzero(np.any(flags != np.round(flags), axis=1))
    if len(bad):
        lineno = rows[order[bad[0]]][0]
        raise ValueError(
            f"LAMMPS file {path}, line {lineno}: {what} image flags {flags[bad[0]].tolist()} are not integers"
        )
    return flags


def _shift(images, lx, ly, xy):
    """Lattice translation ``ix a + iy b`` of image flags (n, 2), (n, 2): elementwise, in a fixed
    order of float operations (no matmul), so that the writer can invert it exactly."""
    ix, iy = images[:, 0], images[:, 1]
    return np.column_stack([lx * ix + xy * iy, ly * iy])


def _unwrap(positions, images, box):
    c = np.asarray(box) if np.ndim(box) == 2 else np.diag(box)
    return positions + _shift(images, c[0, 0], c[1, 1], c[0, 1])


def _box_images(positions, lx, ly, xy, lo=(0.0, 0.0)):
    """Image flags (n, 2) of centres in LAMMPS's box of corner ``lo = (xlo, ylo)``, their
    lattice translations (:func:`_shift`) and ``positions - shift`` (the wrapped centres)."""
    p = np.asarray(positions, float)
    sy = (p[:, 1] - lo[1]) / ly
    images = np.column_stack([np.floor((p[:, 0] - lo[0] - xy * sy) / lx), np.floor(sy)])
    shift = _shift(images, lx, ly, xy)
    return images, shift, p - shift


def _wrap(positions, lx, ly, xy, lo=(0.0, 0.0)):
    """Centres in LAMMPS's box of corner ``lo = (xlo, ylo)`` and image flags (n, 2) with
    ``wrapped + _shift(images) == positions`` bit for bit (what :func:`_unwrap` computes).

    The wrapped centre is ``positions - shift``, moved by an ulp or two where rounding breaks
    the identity; an atom for which none works keeps its position and image 0 (LAMMPS remaps
    it). That happens when the wrapped centre is much farther from 0 than the centre, so the
    box is put about the centres (:func:`_corner`).
    """
    p = np.asarray(positions, float)
    images, shift, w = _box_images(p, lx, ly, xy, lo)
    for c in (0, 1):  # x and y are independent: w[:, c] + shift[:, c] must give p[:, c]
        ok = w[:, c] + shift[:, c] == p[:, c]
        for ulps in (1, -1, 2, -2):  # a few neighbouring floats, each vectorised over the misses
            if ok.all():
                break
            bad = np.flatnonzero(~ok)
            cand = w[bad, c]
            for _ in range(abs(ulps)):
                cand = np.nextafter(cand, np.copysign(np.inf, ulps))
            hit = cand + shift[bad, c] == p[bad, c]
            w[bad[hit], c], ok[bad[hit]] = cand[hit], True
        lost = ~ok  # no wrapped float works: keep the position itself, image 0
        w[lost], images[lost], shift[lost] = p[lost], 0.0, 0.0
    return w, images.astype(np.int64)


# the title of data files of granresp <= 0.1.0, which named the law (but not its parameters)
_OLD_TITLE = re.compile(r"^LAMMPS data file written by granresp \S+: \d+ disks in 2D \(law (\w+); ")


def _old_title_law(title: str):
    """``{"law": name}`` from the title of an older granresp data file (its parameters were not
    written: the law's own ``alpha`` and ``epsilon = 1`` unless given), else None."""
    m = _OLD_TITLE.match(title.strip())
    return {"law": m.group(1)} if m and m.group(1) in LAWS else None


# -- data files ---------------------------------------------------------------------------
def _parse_data(path, lines):
    header: dict[str, tuple[list[float], int]] = {}
    law = None
    k, n_lines = 1, len(lines)  # the first line is the title, always skipped
    while k < n_lines:
        text, _, comment = lines[k].partition("#")
        text = text.strip()
        if comment.split()[:1] == [_LAW_TAG] and not text:
            if law is not None:
                raise ValueError(f"LAMMPS file {path}, line {k + 1}: a second granresp law header")
            law = _parse_law_header(comment, path, k + 1)
        if text and text[0].isalpha():
            kw = " ".join(text.split())
            if any(kw.endswith(h) for h in (*_HEADER, *_GENERAL_TRICLINIC)):
                raise ValueError(
                    f"LAMMPS file {path}, line {k + 1}: the header line {text!r} does not start with numbers"
                )
            break  # the first section
        if text:
            toks = text.split()
            kw = next((h for h in (*_HEADER, *_GENERAL_TRICLINIC) if " ".join(toks).endswith(" " + h)), None)
            if kw in _GENERAL_TRICLINIC:
                raise ValueError(
                    f"LAMMPS file {path}, line {k + 1}: a general triclinic box ({kw!r}) is not supported; "
                    "write the file in LAMMPS's restricted triclinic form (xlo xhi, ylo yhi, xy xz yz)"
                )
            if kw is not None:
                vals = toks[: len(toks) - len(kw.split())]
                if len(vals) != _HEADER[kw]:
                    raise ValueError(
                        f"LAMMPS file {path}, line {k + 1}: header {kw!r} needs {_HEADER[kw]} value(s), got {len(vals)}"
                    )
                if kw in ("atoms", "atom types"):
                    nums = [_integer(v, path, k + 1, f"header {kw!r} value") for v in vals]
                else:
                    nums = [_number(v, path, k + 1, f"header {kw!r} value") for v in vals]
                header[kw] = (nums, k + 1)
        k += 1
    if law is None:
        law = _old_title_law(lines[0])
    for key in ("atoms", "xlo xhi", "ylo yhi"):
        if key not in header:
            raise ValueError(f"LAMMPS data file {path} lacks the header line '... {key}'")
    (n,), n_at = header["atoms"]
    if n < 1:
        raise ValueError(f"LAMMPS file {path}, line {n_at}: header 'atoms' is {n}; at least one atom is needed")
    xy = 0.0
    if "xy xz yz" in header:
        (xy, xz, yz), at = header["xy xz yz"]
        if xz != 0 or yz != 0:
            raise ValueError(
                f"LAMMPS file {path}, line {at}: z tilt xz = {xz!r}, yz = {yz!r}; a 2D cell needs xz = yz = 0"
            )
    (xlo, xhi), _ = header["xlo xhi"]
    (ylo, yhi), _ = header["ylo yhi"]
    box = _cell(xlo, xhi, ylo, yhi, xy, path, "header")

    # sections: a line starting with a letter names one; find "Atoms" and take its n lines
    atoms = None
    while k < n_lines:
        raw = lines[k]
        text = raw.split("#", 1)[0].strip()
        if text and text[0].isalpha():
            if text == "Atoms":
                if atoms is not None:
                    raise ValueError(f"LAMMPS file {path}, line {k + 1}: a second 'Atoms' section")
                style = raw.split("#", 1)[1].strip() if "#" in raw else ""
                atoms, k = _atoms_section(path, lines, k, n, style)
                continue
        k += 1
    if atoms is None:
        raise ValueError(f"LAMMPS data file {path} lacks the 'Atoms' section")
    images = atoms.pop("images")
    if images is not None:
        atoms["positions"] = _unwrap(atoms["positions"], images, box)
    return {**atoms, "box": box}, {"format": "lammps data", "title": lines[0].strip()}, law


def _atoms_section(path, lines, k, n, style):
    """The ``n`` atom lines after the ``Atoms`` header at index ``k``; returns (fields, next index)."""
    head = k + 1
    rows = []
    k += 1
    while k < len(lines) and len(rows) < n:
        text = lines[k].split("#", 1)[0].strip()
        if text and text[0].isalpha():
            break  # the next section came early
        if text:
            rows.append((k + 1, text.split()))
        k += 1
    if len(rows) < n:
        raise ValueError(
            f"LAMMPS file {path}: the Atoms section (line {head}) has {len(rows)} atom lines, "
            f"but the header says {n} atoms"
        )
    # the next non-blank line must start a section (or the file end)
    j = k
    while j < len(lines) and not lines[j].split("#", 1)[0].strip():
        j += 1
    if j < len(lines) and not lines[j].split("#", 1)[0].strip()[0].isalpha():
        raise ValueError(
            f"LAMMPS file {path}, line {j + 1}: more atom lines in the Atoms section (line {head}) "
            f"than the header's {n} atoms"
        )
    ncol = len(rows[0][1])
    if style:
        if style.split()[0] != "sphere":
            raise ValueError(
                f"LAMMPS file {path}, line {head}: atom style {style!r} is not supported; granresp reads "
                "atom_style sphere (id type diameter density x y z), which has the radius"
            )
    elif ncol not in (7, 10):
        raise ValueError(
            f"LAMMPS file {path}, line {head}: cannot tell the atom style: the Atoms section has no "
            f"'# style' comment and {ncol} columns (atom_style sphere has 7, or 10 with image flags)"
        )
    names = _SPHERE + (("ix", "iy", "iz") if ncol == 10 else ())
    if ncol not in (7, 10):
        names = _SPHERE  # let _table name the mismatch against the sphere layout
    table = _table(path, rows, names, "Atoms")
    order = _by_id(path, table, rows, "Atoms")
    t = table[order]
    _check_2d(path, t[:, 6], rows, order)
    _radii(path, t[:, 2], rows, order, "diameter")
    images = _images(path, t[:, 7:9], rows, order, "Atoms") if ncol == 10 else None
    return {"positions": t[:, 4:6], "radii": 0.5 * t[:, 2], "images": images}, k


# -- dump files ---------------------------------------------------------------------------
def _dump_frames(path, lines):
    """Split a dump into frames: a list of ``{item name: (lineno of the ITEM line, item text, body rows)}``."""
    frames = []
    cur = None
    item = None
    pending = {}  # UNITS / TIME items, which LAMMPS writes before the TIMESTEP of their frame
    for k, raw in enumerate(lines):
        s = raw.strip()
        if not s:
            continue
        if s.startswith("ITEM:"):
            name = s[5:].strip()
            key = next((w for w in ("TIMESTEP", "NUMBER OF ATOMS", "BOX BOUNDS", "ATOMS") if name.startswith(w)), name)
            if key in _PREAMBLE:
                if key in pending:
                    raise ValueError(f"LAMMPS file {path}, line {k + 1}: 'ITEM: {key}' twice before one frame")
                item = pending[key] = (k + 1, name, [])
                continue
            if key == "TIMESTEP":
                cur, pending = dict(pending), {}
                frames.append(cur)
            elif cur is None:
                raise ValueError(f"LAMMPS file {path}, line {k + 1}: the dump does not start with 'ITEM: TIMESTEP'")
            if key in cur:
                raise ValueError(f"LAMMPS file {path}, line {k + 1}: 'ITEM: {key}' twice in one frame")
            item = cur[key] = (k + 1, name, [])
        elif item is None:  # pragma: no cover - _is_dump saw an ITEM line first
            raise ValueError(f"LAMMPS file {path}, line {k + 1}: text before the first 'ITEM:' line")
        else:
            item[2].append((k + 1, s.split()))
    return frames


def _select_frame(path, frames, frame):
    if isinstance(frame, bool) or not isinstance(frame, int | np.integer):
        raise ValueError(f"frame must be an integer index, got {frame!r}")
    if not -len(frames) <= frame < len(frames):
        raise ValueError(f"LAMMPS file {path} has {len(frames)} frame(s); frame {frame} does not exist")
    fr = frames[frame]
    for key in ("TIMESTEP", "NUMBER OF ATOMS", "BOX BOUNDS", "ATOMS"):
        if key not in fr:
            start = fr["TIMESTEP"][0]
            raise ValueError(f"LAMMPS file {path}: the frame starting at line {start} lacks 'ITEM: {key}'")
    for key in ("TIMESTEP", "NUMBER OF ATOMS"):
        lineno, _, body = fr[key]
        if len(body) != 1 or len(body[0][1]) != 1:
            raise ValueError(f"LAMMPS file {path}, line {lineno}: 'ITEM: {key}' must be followed by one integer")
    return fr


def _dump_table(path, fr):
    """Column names, the atom table sorted by id (float64) and the rows in file order."""
    lineno, _, body = fr["NUMBER OF ATOMS"]
    n = _integer(body[0][1][0], path, body[0][0], "NUMBER OF ATOMS")
    head, name, rows = fr["ATOMS"]
    names = tuple(name.split()[1:])
    if not names:
        raise ValueError(f"LAMMPS file {path}, line {head}: 'ITEM: ATOMS' names no columns")
    if len(set(names)) != len(names):
        raise ValueError(f"LAMMPS file {path}, line {head}: 'ITEM: ATOMS' names a column twice ({' '.join(names)})")
    if "id" not in names:
        raise ValueError(f"LAMMPS file {path}, line {head}: 'ITEM: ATOMS' has no 'id' column ({' '.join(names)})")
    if len(rows) != n:
        raise ValueError(
            f"LAMMPS file {path}, line {head}: the frame has {len(rows)} atom lines, "
            f"but 'ITEM: NUMBER OF ATOMS' (line {lineno}) says {n}"
        )
    if n < 1:
        raise ValueError(f"LAMMPS file {path}, line {lineno}: the frame has no atoms")
    table = _table(path, rows, names, "ATOMS")
    order = _by_id(path, table, rows, "ATOMS", col=names.index("id"))
    return names, table[order], (rows, order)


def _dump_box(path, fr):
    lineno, name, body = fr["BOX BOUNDS"]
    words = name.split()[2:]
    if words[:2] == ["abc", "origin"]:
        raise ValueError(
            f"LAMMPS file {path}, line {lineno}: a general triclinic box ('BOX BOUNDS abc origin') is not "
            "supported; dump the restricted triclinic box (the default of dump atom/custom)"
        )
    tilted = words[:3] == ["xy", "xz", "yz"]
    flags = words[3:] if tilted else words
    if flags:
        if len(flags) != 3:
            raise ValueError(f"LAMMPS file {path}, line {lineno}: 'ITEM: {name}' needs 3 boundary flags")
        for axis, fl in zip("xy", flags):
            if fl != "pp":
                raise ValueError(
                    f"LAMMPS file {path}, line {lineno}: non-periodic boundary {fl!r} in {axis}; "
                    "granresp packings are periodic in x and y ('pp')"
                )
    width = 3 if tilted else 2
    if len(body) != 3:
        raise ValueError(f"LAMMPS file {path}, line {lineno}: 'ITEM: {name}' must be followed by 3 lines")
    vals = []
    for ln, toks in body:
        if len(toks) != width:
            raise ValueError(f"LAMMPS file {path}, line {ln}: a box line needs {width} numbers, got {len(toks)}")
        vals.append([_number(t, path, ln, "box bound") for t in toks])
    if tilted:
        (xlo_b, xhi_b, xy), (ylo, yhi, xz), (_, _, yz) = vals
        if xz != 0 or yz != 0:
            raise ValueError(
                f"LAMMPS file {path}, line {lineno}: z tilt xz = {xz!r}, yz = {yz!r}; a 2D cell needs xz = yz = 0"
            )
        xlo, xhi = xlo_b - min(0.0, xy), xhi_b - max(0.0, xy)
    else:
        (xlo, xhi), (ylo, yhi), _ = vals
        xy = 0.0
    return _cell(xlo, xhi, ylo, yhi, xy, path, f"line {lineno}"), np.array([xlo, ylo])


def _parse_dump(path, lines, frame):
    frames = _dump_frames(path, lines)
    fr = _select_frame(path, frames, frame)
    ts_line, _, ts_body = fr["TIMESTEP"]
    timestep = _integer(ts_body[0][1][0], path, ts_body[0][0], "TIMESTEP")
    box, origin = _dump_box(path, fr)
    names, table, (rows, order) = _dump_table(path, fr)
    head = fr["ATOMS"][0]
    col = {name: table[:, k] for k, name in enumerate(names)}
    found = next((c for c in _POSITION_COLUMNS if c[0] in col and c[1] in col), None)
    if found is None:
        raise ValueError(
            f"LAMMPS file {path}, line {head}: 'ITEM: ATOMS' has no position columns "
            f"(x y, xu yu, xs ys or xsu ysu; columns: {' '.join(names)})"
        )
    xn, yn, zn, scaled = found
    if "radius" in col:
        rname = "radius"
        radii = col["radius"]
    elif "diameter" in col:
        rname = "diameter"
        radii = 0.5 * col["diameter"]
    else:
        raise ValueError(
            f"LAMMPS file {path}, line {head}: 'ITEM: ATOMS' has no 'radius' or 'diameter' column "
            f"(columns: {' '.join(names)})"
        )
    _radii(path, col[rname], rows, order, rname)
    if zn in col:
        _check_2d(path, col[zn], rows, order)
    s = np.column_stack([col[xn], col[yn]])
    cell = np.asarray(box) if np.ndim(box) == 2 else np.diag(box)
    positions = origin + s @ cell.T if scaled else s
    if not zn.endswith("u") and "ix" in col and "iy" in col:  # wrapped centres and their images
        positions = _unwrap(
            positions, _images(path, np.column_stack([col["ix"], col["iy"]]), rows, order, "ATOMS"), box
        )
    fi = frame % len(frames)
    meta = {"format": "lammps dump", "timestep": timestep, "frame": fi, "n_frames": len(frames)}
    return {"positions": positions, "radii": radii, "box": box}, meta, _dump_law(path, frames, fi)


def _dump_law(path, frames, fi):
    """The law header of frame ``fi``'s ``ITEM: UNITS`` (else the first frame's that has one), or None."""
    for fr in (frames[fi], *frames):
        if "UNITS" in fr:
            lineno, _, body = fr["UNITS"]
            if len(body) != 1:
                raise ValueError(f"LAMMPS file {path}, line {lineno}: 'ITEM: UNITS' must be followed by one line")
            ln, toks = body[0]
            return _parse_law_header(" ".join(toks), path, ln) if toks[0] == _LAW_TAG else None
    return None


# -- writing ------------------------------------------------------------------------------
def lammps_box(packing):
    """LAMMPS's restricted triclinic box of a packing's cell: ``(Lx, Ly, xy)`` (length).

    The cell starts at the origin (``xlo = ylo = 0``); its lattice vectors are ``(Lx, 0)`` and
    ``(xy, Ly)``.

    Parameters
    ----------
    packing : Packing
        Its ``cell`` (2, 2), columns the lattice vectors, is read; nothing else.

    Returns
    -------
    tuple of float
        ``(Lx, Ly, xy)``: the cell's ``cell[0, 0]``, ``cell[1, 1]`` and tilt ``cell[0, 1]``, in the
        packing's length unit.

    Raises
    ------
    ValueError
        If the first lattice vector is not along +x or the second not in the upper half plane
        (LAMMPS's restricted form; rotate the packing first).
    """
    c = np.asarray(packing.cell, float)
    if c[1, 0] != 0.0 or not (c[0, 0] > 0 and c[1, 1] > 0):
        raise ValueError(
            f"the cell {c.tolist()} is not in LAMMPS's restricted triclinic form: the first lattice "
            "vector (first column) must lie along +x and the second have y > 0; rotate the packing first"
        )
    return float(c[0, 0]), float(c[1, 1]), float(c[0, 1])


def _xhi_bound(lx: float, xy: float) -> float:
    """``xhi_bound = Lx + max(0, xy)`` of a dump, chosen among the floats nearest it so that the
    reader's ``xhi_bound - max(0, xy)`` gives ``Lx`` back exactly (when one of them does)."""
    if xy <= 0.0:
        return lx
    b = lx + xy
    cands = [b, math.nextafter(b, math.inf), math.nextafter(b, -math.inf)]
    cands += [math.nextafter(cands[1], math.inf), math.nextafter(cands[2], -math.inf)]
    return next((c for c in cands if c - xy == lx), b)


def _corner(positions, lx, ly, xy):
    """Fractional corner of the data file's box, per lattice vector: ``-1/2`` for centres mostly
    about the origin (as :func:`granresp.jam` makes them), else ``0``. Wrapping a centre into a
    box far from it costs its last bits (``-1e-3 + L`` cannot be undone exactly)."""
    p = np.asarray(positions, float)
    sy = p[:, 1] / ly
    sx = (p[:, 0] - xy * (sy - 0.5 * (np.median(sy) < 0.25))) / lx  # x across the rows of the box
    return tuple(-0.5 if np.median(f) < 0.25 else 0.0 for f in (sx, sy))


def _bounds(corner: float, length: float):
    """``(lo, hi)`` of one box side, with ``hi - lo == length`` exactly (halving is exact)."""
    return (0.0, length) if corner == 0.0 else (-0.5 * length, 0.5 * length)


def _rows_text(table, fmts) -> str:
    buf = io.StringIO()
    np.savetxt(buf, table, fmt=fmts, delimiter=" ")
    return buf.getvalue()


def write_lammps_data(path, packing) -> None:
    """Write ``packing`` as a LAMMPS data file, ``atom_style sphere``, atomically.

    Parameters
    ----------
    path : str or path-like
        The file (written as given; ``.data`` or ``.lmp`` make :meth:`granresp.Packing.load` read it).
    packing : Packing
        Its cell must be in LAMMPS's restricted form (:func:`lammps_box`).

    Notes
    -----
    Line 2 is the law header ``# granresp law=... alpha=... epsilon=...`` (a comment to LAMMPS;
    :func:`read_lammps` takes the law from it). Atom ``i`` (0-based) gets id ``i + 1`` and type
    1; columns ``id type diameter density x y z ix iy iz`` with ``diameter = 2 R``,
    ``density = 1``, ``z = 0``, the centre wrapped into the box and its image flags (``iz =
    0``); box ``xlo xhi`` = ``0 Lx`` or ``-Lx/2 Lx/2`` (whichever holds most centres as they
    are, :func:`_corner`), the same for ``ylo yhi``, ``-0.5 0.5 zlo zhi`` and, for a tilted
    cell, ``xy 0 0 xy xz yz``. Lengths are in the packing's own unit; numbers are written with
    17 significant digits and the wrapped centre is chosen so that ``x + image shift`` gives
    the stored position back (a centre for which no float does stays unwrapped with image 0,
    which LAMMPS remaps): :func:`read_lammps` returns the same packing (positions, radii, cell,
    law), bit for bit. LAMMPS's ``read_data`` may warn about a tilt ``|xy| > Lx / 2``.
    """
    lx, ly, xy = lammps_box(packing)
    n = packing.n
    corner = _corner(packing.positions, lx, ly, xy)
    (xlo, xhi), (ylo, yhi) = (_bounds(c, length) for c, length in zip(corner, (lx, ly)))
    lines = [
        f"LAMMPS data file written by granresp {__version__}: {n} disks in 2D, lengths in the packing's unit",
        f"# {_law_header(packing)}",
        "",
        f"{n} atoms",
        "1 atom types",
        "",
        f"{_FMT % xlo} {_FMT % xhi} xlo xhi",
        f"{_FMT % ylo} {_FMT % yhi} ylo yhi",
        "-0.5 0.5 zlo zhi",
    ]
    if xy != 0.0:
        lines.append(f"{_FMT % xy} 0 0 xy xz yz")
    lines += ["", "Atoms # sphere", "", ""]
    w, img = _wrap(packing.positions, lx, ly, xy, (xlo, ylo))
    table = np.column_stack(
        [np.arange(1, n + 1), np.ones(n), 2.0 * packing.radii, np.ones(n), w, np.zeros(n), img, np.zeros(n)]
    )
    fmts = ["%d", "%d", _FMT, "%g", _FMT, _FMT, "%g", "%d", "%d", "%d"]
    text = "\n".join(lines[:-1]) + "\n" + _rows_text(table, fmts)
    atomic_write_text(path, text)


def format_lammps_dump(packing, columns: dict | None = None, timestep: int = 0) -> str:
    """One frame of a LAMMPS text dump of ``packing``, in LAMMPS's documented ``ITEM:`` layout.

    Parameters
    ----------
    packing : Packing
        Its cell must be in LAMMPS's restricted form (:func:`lammps_box`).
    columns : dict, optional
        Extra per-atom columns, name (no whitespace) to an (N,) array of finite numbers, written
        after ``id type x y z radius ix iy iz xu yu`` in their order.
    timestep : int
        The ``ITEM: TIMESTEP`` value (>= 0).

    Returns
    -------
    str
        ``ITEM: UNITS`` with the law header ``granresp law=... alpha=... epsilon=...`` (module
        docstring), ``ITEM: TIMESTEP``, ``ITEM: NUMBER OF ATOMS``, ``ITEM: BOX BOUNDS xy xz yz pp
        pp pp`` (the bounds ``xlo_bound = min(0, xy)``, ``xhi_bound = Lx + max(0, xy)``) for a
        tilted cell or ``ITEM: BOX BOUNDS pp pp pp`` otherwise, and ``ITEM: ATOMS id type x y z
        radius ix iy iz xu yu ...`` with ids ``1..N`` in particle order, type 1, ``z = 0``, the
        centres wrapped into the box (``x y``, to the nearest float) with their image flags and
        as stored (``xu yu``, unwrapped); numbers to 17 significant digits, lengths in the
        packing's own unit.

    Notes
    -----
    Positions (from ``xu yu``), radii, ``Ly`` and ``xy`` read back bit for bit. ``Lx`` of a cell tilted by
    ``xy > 0`` reads back as ``xhi_bound - xy``: ``xhi_bound`` is chosen among the floats
    nearest ``Lx + xy`` to give ``Lx`` exactly, which is possible unless ``Lx + xy`` lies in a
    higher binade than ``Lx`` (then ``Lx`` is off by at most one unit in the last place). A
    data file (:func:`write_lammps_data`) stores ``Lx`` itself.
    """
    if isinstance(timestep, bool) or not isinstance(timestep, int | np.integer) or timestep < 0:
        raise ValueError(f"timestep must be a non-negative integer, got {timestep!r}")
    lx, ly, xy = lammps_box(packing)
    n = packing.n
    columns = dict(columns or {})
    base = ("id", "type", "x", "y", "z", "radius", "ix", "iy", "iz", "xu", "yu")
    extra = []
    for name, values in columns.items():
        if not isinstance(name, str) or not name or any(ch.isspace() for ch in name) or name in base:
            raise ValueError(f"dump column name {name!r} must be a non-empty word other than {', '.join(base)}")
        v = np.asarray(values, dtype=float)
        if v.shape != (n,):
            raise ValueError(f"dump column {name!r} must have shape ({n},), got {v.shape}")
        if not np.all(np.isfinite(v)):
            raise ValueError(f"dump column {name!r} has {int(np.sum(~np.isfinite(v)))} NaN or infinite values")
        extra.append(v)
    if xy != 0.0:
        box = [
            "ITEM: BOX BOUNDS xy xz yz pp pp pp",
            f"{_FMT % min(0.0, xy)} {_FMT % _xhi_bound(lx, xy)} {_FMT % xy}",
            f"0 {_FMT % ly} 0",
            "-0.5 0.5 0",
        ]
    else:
        box = ["ITEM: BOX BOUNDS pp pp pp", f"0 {_FMT % lx}", f"0 {_FMT % ly}", "-0.5 0.5"]
    head = ["ITEM: UNITS", _law_header(packing), "ITEM: TIMESTEP", str(int(timestep)), "ITEM: NUMBER OF ATOMS", str(n)]
    head += [*box, "ITEM: ATOMS " + " ".join((*base, *columns))]
    img, _, w = _box_images(packing.positions, lx, ly, xy)  # x y in the box, for viewers
    u = packing.positions  # xu yu: the centres as stored, what read_lammps takes
    cols = [np.arange(1, n + 1), np.ones(n), w, np.zeros(n), packing.radii, img, np.zeros(n), u, *extra]
    table = np.column_stack(cols)
    fmts = ["%d", "%d", _FMT, _FMT, "%g", _FMT, "%d", "%d", "%d", _FMT, _FMT] + [_FMT] * len(extra)
    return "\n".join(head) + "\n" + _rows_text(table, fmts)


register_format(
    "lammps-data",
    LAMMPS_DATA_SUFFIXES,
    read_lammps,
    write_lammps_data,
    summary="LAMMPS data file, atom_style sphere (read_data/write_data)",
)

"""LAMMPS data and dump files of 2D disk packings: read them as a :class:`Packing`, write them.

What is read
------------
* **Data files** (the format of LAMMPS's ``read_data``/``write_data``): the first line is a title;
  the header gives ``N atoms``, ``xlo xhi``, ``ylo yhi``, optionally ``zlo zhi`` and
  ``xy xz yz``; the ``Atoms`` section must be ``atom_style sphere``
  (``id type diameter density x y z``, optionally followed by the image flags ``ix iy iz``),
  recognised from its ``Atoms # sphere`` comment or, without a comment, from its 7 or 10
  columns. Other sections are skipped. Data files carry no boundary flags: the cell is taken
  as periodic in x and y.
* **Dump files** (``dump atom``/``dump custom``, text): ``ITEM: TIMESTEP``,
  ``ITEM: NUMBER OF ATOMS``, ``ITEM: BOX BOUNDS [xy xz yz] pp pp pp`` and ``ITEM: ATOMS``
  whose header names the columns: ``id``, a radius (``radius``, or ``diameter``) and the
  centres as ``x y``, unwrapped ``xu yu`` or scaled ``xs ys`` / ``xsu ysu`` (fractional
  coordinates of the cell, converted with it); ``type`` and other columns are ignored. A
  trajectory holds several frames; ``frame`` picks one (default the last, as ``ase.io.read``).
  The boundary flags of x and y must be ``pp`` (periodic).

Cell and positions
------------------
LAMMPS's restricted triclinic cell has the lattice vectors ``a = (xhi - xlo, 0)`` and
``b = (xy, yhi - ylo)``: granresp's cell matrix, whose columns are the lattice vectors, is
``[[Lx, xy], [0, Ly]]`` (``box = (Lx, Ly)`` when ``xy = 0``). A dump gives the *bounds* of the
tilted box; with ``xz = yz = 0`` LAMMPS documents ``xlo = xlo_bound - min(0, xy)``,
``xhi = xhi_bound - max(0, xy)``. Positions are shifted by ``(xlo, ylo)`` so that the cell
starts at the origin and are otherwise kept as given (any periodic image is a valid
granresp centre; image flags are therefore ignored). Atoms are put in the order of their
ids. A 3D file (``xz`` or ``yz`` tilt, or ``z`` coordinates that are not all equal) is
refused, and so is LAMMPS's *general* triclinic form (``avec``/``bvec``/``cvec``,
``BOX BOUNDS abc origin``): write it in the restricted form.

Units: lengths stay in the file's unit, which becomes the packing's own length unit. The
contact law is not in LAMMPS files: it is given to :func:`read_lammps` (granresp's defaults).

Every problem of a file (unreadable, a missing item or section, a wrong atom count, a
non-numeric, NaN or infinite field, a missing column, a non-periodic boundary, a z tilt) is a
``ValueError`` naming the file and the line or key, raised before any packing is built.
"""

from __future__ import annotations

import gzip
import io
import math
import os
import zlib

import numpy as np

from .files import atomic_write_text
from .packing import Packing
from .version import __version__

__all__ = [
    "LAMMPS_SUFFIXES",
    "read_lammps",
    "read_lammps_columns",
    "write_lammps_data",
    "lammps_box",
    "format_lammps_dump",
]

#: File names ending so are LAMMPS files for :meth:`granresp.Packing.load`.
LAMMPS_SUFFIXES = (".data", ".lmp", ".dump", ".lammpstrj")

_HEADER = {"atoms": 1, "atom types": 1, "xlo xhi": 2, "ylo yhi": 2, "zlo zhi": 2, "xy xz yz": 3}
_GENERAL_TRICLINIC = ("avec", "bvec", "cvec", "abc origin")
_SPHERE = ("id", "type", "diameter", "density", "x", "y", "z")  # atom_style sphere
_POSITION_COLUMNS = (("x", "y", "z", False), ("xu", "yu", "zu", False), ("xs", "ys", "zs", True))
_POSITION_COLUMNS += (("xsu", "ysu", "zsu", True),)
_FMT = "%.17g"  # exact round trip of float64


# -- reading ------------------------------------------------------------------------------
def read_lammps(path, *, law: str = "ohern", alpha: float | None = None, epsilon: float = 1.0, frame: int = -1):
    """Read a 2D packing from a LAMMPS data or dump file (told apart by their content).

    Parameters
    ----------
    path : str or path-like
        A LAMMPS data file (``atom_style sphere``) or a text dump (``ITEM:`` layout), optionally
        gzip-compressed. Formats, cell and position conventions: module docstring.
    law, alpha, epsilon
        The contact law, which LAMMPS files do not carry (see :class:`granresp.Packing`;
        granresp's defaults ``"ohern"``, the law's own exponent, ``1``).
    frame : int
        Which frame of a dump trajectory (Python indexing: ``0`` the first, ``-1`` the last).
        Ignored for data files.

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
        Naming the file and the line or key of the problem (module docstring), or the packing
        check that failed (coincident centres, a bad contact law, ...).
    """
    path, lines = _read_lines(path)
    if _is_dump(lines):
        fields, meta = _parse_dump(path, lines, frame)
    else:
        fields, meta = _parse_data(path, lines)
    meta = {"source": path, **meta}
    try:
        return Packing(**fields, law=law, alpha=alpha, epsilon=epsilon, metadata=meta)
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
        ``id``; e.g. ``ux``, ``uy``, ``dfx``, ``dfy`` of :func:`granresp.response.lammps.write_lammps_dump`.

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


# -- data files ---------------------------------------------------------------------------
def _parse_data(path, lines):
    header: dict[str, tuple[list[float], int]] = {}
    k, n_lines = 1, len(lines)  # the first line is the title, always skipped
    while k < n_lines:
        text = lines[k].split("#", 1)[0].strip()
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
    atoms["positions"] = atoms["positions"] - np.array([xlo, ylo])  # the cell starts at the origin
    return {**atoms, "box": box}, {"format": "lammps data", "title": lines[0].strip()}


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
    return {"positions": t[:, 4:6], "radii": 0.5 * t[:, 2]}, k


# -- dump files ---------------------------------------------------------------------------
def _dump_frames(path, lines):
    """Split a dump into frames: a list of ``{item name: (lineno of the ITEM line, item text, body rows)}``."""
    frames = []
    cur = None
    item = None
    for k, raw in enumerate(lines):
        s = raw.strip()
        if not s:
            continue
        if s.startswith("ITEM:"):
            name = s[5:].strip()
            key = next((w for w in ("TIMESTEP", "NUMBER OF ATOMS", "BOX BOUNDS", "ATOMS") if name.startswith(w)), name)
            if key == "TIMESTEP":
                cur = {}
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
    positions = s @ cell.T if scaled else s - origin
    fi = frame % len(frames)
    meta = {"format": "lammps dump", "timestep": timestep, "frame": fi, "n_frames": len(frames)}
    return {"positions": positions, "radii": radii, "box": box}, meta


# -- writing ------------------------------------------------------------------------------
def lammps_box(packing):
    """LAMMPS's restricted triclinic box of a packing's cell: ``(Lx, Ly, xy)`` (length).

    The cell starts at the origin (``xlo = ylo = 0``); its lattice vectors are ``(Lx, 0)`` and
    ``(xy, Ly)``.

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
    Atom ``i`` (0-based) gets id ``i + 1`` and type 1; columns ``id type diameter density x y z``
    with ``diameter = 2 R``, ``density = 1``, ``z = 0``; box ``0 Lx xlo xhi``, ``0 Ly ylo yhi``,
    ``-0.5 0.5 zlo zhi`` and, for a tilted cell, ``xy 0 0 xy xz yz``. Lengths are in the packing's
    own unit; numbers are written with 17 significant digits, so :func:`read_lammps` gives back
    the same positions, radii and cell, bit for bit. Positions are written as stored (LAMMPS
    remaps atoms outside a periodic box into it). The contact law is not written (give it to
    :func:`read_lammps`). LAMMPS's ``read_data`` may warn about a tilt ``|xy| > Lx / 2``.
    """
    lx, ly, xy = lammps_box(packing)
    n = packing.n
    lines = [
        f"LAMMPS data file written by granresp {__version__}: {n} disks in 2D (law {packing.law}; "
        "lengths in the packing's unit)",
        "",
        f"{n} atoms",
        "1 atom types",
        "",
        f"0 {_FMT % lx} xlo xhi",
        f"0 {_FMT % ly} ylo yhi",
        "-0.5 0.5 zlo zhi",
    ]
    if xy != 0.0:
        lines.append(f"{_FMT % xy} 0 0 xy xz yz")
    lines += ["", "Atoms # sphere", "", ""]
    table = np.column_stack(
        [np.arange(1, n + 1), np.ones(n), 2.0 * packing.radii, np.ones(n), packing.positions, np.zeros(n)]
    )
    text = "\n".join(lines[:-1]) + "\n" + _rows_text(table, ["%d", "%d", _FMT, "%g", _FMT, _FMT, "%g"])
    atomic_write_text(path, text)


def format_lammps_dump(packing, columns: dict | None = None, timestep: int = 0) -> str:
    """One frame of a LAMMPS text dump of ``packing``, in LAMMPS's documented ``ITEM:`` layout.

    Parameters
    ----------
    packing : Packing
        Its cell must be in LAMMPS's restricted form (:func:`lammps_box`).
    columns : dict, optional
        Extra per-atom columns, name (no whitespace) to an (N,) array of finite numbers, written
        after ``id type x y z radius`` in their order.
    timestep : int
        The ``ITEM: TIMESTEP`` value (>= 0).

    Returns
    -------
    str
        ``ITEM: TIMESTEP``, ``ITEM: NUMBER OF ATOMS``, ``ITEM: BOX BOUNDS xy xz yz pp pp pp`` (the
        bounds ``xlo_bound = min(0, xy)``, ``xhi_bound = Lx + max(0, xy)``) for a tilted cell or
        ``ITEM: BOX BOUNDS pp pp pp`` otherwise, and ``ITEM: ATOMS id type x y z radius ...`` with
        ids ``1..N`` in particle order, type 1, ``z = 0``; numbers to 17 significant digits,
        lengths in the packing's own unit.

    Notes
    -----
    Positions, radii, ``Ly`` and ``xy`` read back bit for bit. ``Lx`` of a cell tilted by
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
    base = ("id", "type", "x", "y", "z", "radius")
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
    head = ["ITEM: TIMESTEP", str(int(timestep)), "ITEM: NUMBER OF ATOMS", str(n), *box]
    head.append("ITEM: ATOMS " + " ".join((*base, *columns)))
    table = np.column_stack([np.arange(1, n + 1), np.ones(n), packing.positions, np.zeros(n), packing.radii, *extra])
    fmts = ["%d", "%d", _FMT, _FMT, "%g", _FMT] + [_FMT] * len(extra)
    return "\n".join(head) + "\n" + _rows_text(table, fmts)

"""Extended XYZ files and ASE ``Atoms``: :func:`read_extxyz`, :func:`write_extxyz`, :func:`to_ase`, :func:`from_ase`.

Format ``extxyz``, suffixes ``.extxyz`` and ``.xyz``, as ASE (``ase.io.read``/``write``), OVITO
and the ``extxyz`` library define it: a frame is a line with the number of atoms ``N``, a comment
line of ``key=value`` pairs (values bare, ``"double-quoted"`` with ``\\"`` and ``\\\\`` escapes, or
``{braced}``; a key without ``=`` is ``True``), and ``N`` atom lines whose columns the
``Properties`` key names as ``name:type:count`` triples (type ``S`` string, ``R`` real, ``I``
integer, ``L`` logical; default ``species:S:1:pos:R:3``). A file holds one or more frames.

What granresp writes (:func:`write_extxyz`)::

    N
    Lattice="ax ay 0 bx by 0 0 0 c" Properties=species:S:1:pos:R:3:radius:R:1 pbc="T T F" law=hertz alpha=2.5 ...
    X x y 0 R
    ...

* ``Lattice``: the lattice vectors as rows, ``a`` and ``b`` the packing's cell (the columns of
  :attr:`granresp.Packing.cell`), ``c = (0, 0, d_max)`` (the slab one largest grain thick, so
  that the cell is not singular for the tools that invert it); ``pbc="T T F"``.
* Atoms: species ``X`` (ASE's dummy element), the centres as stored (not wrapped: any periodic
  image is a valid granresp centre) with ``z = 0``, and the ``radius`` column.
* Info fields: ``law`` (the contact law's name) and each of its parameters under its own name
  (``alpha``, ``epsilon``, ``beta``, ...), as in the ``.npz`` format; ``ase.io.read`` puts them
  in ``atoms.info``.
* Numbers with 17 significant digits: :func:`read_extxyz` gives back the positions, radii,
  cell and law bit for bit. The metadata is not written (the ``.npz`` format keeps it).

What is read (:func:`read_extxyz`): any extended XYZ frame with a ``Lattice``, a ``pos`` column
(``R:3``, or ``R:2``) and a radius column (``radius``, ``radii`` or ``diameter``, ``R:1``, any
case of these; ASE's ``Atoms.arrays["radius"]`` is written as ``radius``). ``pbc``, when given, must be true
in x and y. The cell is 2D: ``a`` and ``b`` lie in the xy plane, ``c`` along z, and every atom has
the same ``z``. A cell without tilt reads as ``box = (Lx, Ly)``. A file without ``law`` needs
``law=`` (nothing is guessed: a wrong law gives a plausible but wrong pressure); a law or
parameter given that differs from the file's is refused. Every problem is a ``ValueError``
naming the file and the line. Lengths stay in the file's unit.

ASE's ``Atoms`` (optional dependency ``ase``, ``pip install "granresp[io]"``): :func:`to_ase` and
:func:`from_ase` convert with the same conventions (``atoms.cell`` rows the lattice vectors,
``atoms.arrays["radius"]``, the law in ``atoms.info``).
"""

from __future__ import annotations

import os
import re

import numpy as np

from ..core.files import atomic_write_text
from ..core.formats import register_format
from ..core.packing import Packing, resolve_law
from ..laws import LAWS
from .optional import require

__all__ = ["EXTXYZ_SUFFIXES", "read_extxyz", "write_extxyz", "to_ase", "from_ase"]

EXTXYZ_SUFFIXES = (".extxyz", ".xyz")
_FMT = "%.17g"
_DEFAULT_PROPERTIES = "species:S:1:pos:R:3"
_RADIUS_NAMES = ("radius", "radii")
_TRUE = {"t": True, "true": True, "1": True, "f": False, "false": False, "0": False}
# key, then optionally = and a value: "double quoted" (escapes), {braced}, or a bare word
_PAIR = re.compile(r'\s*([A-Za-z_][A-Za-z0-9_\-.]*)(?:\s*=\s*("(?:[^"\\]|\\.)*"|\{[^}]*\}|[^\s"{}]+))?')


# -- reading ------------------------------------------------------------------------------
def read_extxyz(
    path,
    law: str | None = None,
    *,
    alpha: float | None = None,
    epsilon: float | None = None,
    frame: int = -1,
    **law_params,
):
    """Read a 2D periodic packing from an extended XYZ file (format: module docstring).

    Parameters
    ----------
    path : str or path-like
        The file.
    law : str, optional
        The contact law's name, for a file without ``law`` (``None``: the file's). A value that
        contradicts the file's is refused.
    alpha, epsilon : float, optional
        The power laws' energy exponent and energy scale (see :class:`granresp.Packing`);
        ``None``: the file's, else the law's default. A value that contradicts the file's is
        refused.
    frame : int
        Which frame (Python indexing: ``0`` the first, ``-1`` the last, as ``ase.io.read``).
    **law_params
        The law's other parameters by name (as ``law_params`` of :class:`granresp.Packing`);
        a parameter not given: the file's, else the law's default.

    Returns
    -------
    Packing
        Positions (N, 2) and radii (N,) in the file's length unit, in the file's atom order; the
        cell ``(Lx, Ly)`` or its (2, 2) matrix (columns the lattice vectors); ``metadata``
        records ``source``, ``format`` (``"extxyz"``), ``frame`` and ``n_frames``.

    Raises
    ------
    ValueError
        Naming the file and line: unreadable, a bad atom count or comment line, no ``Lattice``,
        no position or radius column, a non-periodic x or y, a 3D cell or atoms off one plane,
        a non-numeric or non-finite value, no contact law, or a law that contradicts the file's.
    """
    path = os.fspath(path)
    try:
        with open(path, encoding="utf-8") as f:
            lines = f.read().splitlines()
    except (OSError, UnicodeDecodeError) as exc:
        raise ValueError(f"cannot read extended XYZ file {path}: {exc}") from None
    frames = _frames(path, lines)
    if not -len(frames) <= frame < len(frames):
        raise ValueError(f"extended XYZ file {path} has {len(frames)} frame(s); frame {frame} does not exist")
    fi = frame % len(frames)
    start, n = frames[fi]
    info = _parse_comment(path, start + 2, lines[start + 1])
    fields = _frame_fields(path, start, n, info, lines)
    header = _law_info(path, start + 2, info)
    chosen = resolve_law(
        f"extended XYZ file {path}", header, law=law, default=None, alpha=alpha, epsilon=epsilon, **law_params
    )
    meta = {"source": path, "format": "extxyz", "frame": fi, "n_frames": len(frames)}
    try:
        return Packing(**fields, **chosen, metadata=meta)
    except ValueError as exc:
        raise ValueError(f"extended XYZ file {path}: {exc}") from None


def _frames(path, lines) -> list:
    """``[(first line index, N), ...]`` of the file's frames."""
    out, k = [], 0
    while k < len(lines):
        if not lines[k].strip():  # trailing blank lines end the file
            if all(not s.strip() for s in lines[k:]):
                break
            raise ValueError(f"extended XYZ file {path}, line {k + 1}: blank line where a frame's atom count belongs")
        tok = lines[k].split()
        if len(tok) != 1 or not tok[0].isdigit():
            raise ValueError(f"extended XYZ file {path}, line {k + 1}: expected the number of atoms, got {lines[k]!r}")
        n = int(tok[0])
        if k + 2 + n > len(lines):
            raise ValueError(
                f"extended XYZ file {path}, line {k + 1}: the frame announces {n} atoms but the file ends "
                f"after {max(len(lines) - k - 2, 0)}"
            )
        out.append((k, n))
        k += 2 + n
    if not out:
        raise ValueError(f"extended XYZ file {path} holds no frame (empty file)")
    return out


def _unquote(value: str) -> str:
    if value.startswith('"'):
        return re.sub(r"\\(.)", r"\1", value[1:-1])
    if value.startswith("{"):
        return value[1:-1]
    return value


def _parse_comment(path, lineno, text) -> dict:
    """The comment line's ``key=value`` pairs (keys as written; values unquoted strings, ``True`` for bare keys)."""
    out, pos = {}, 0
    while pos < len(text):
        if not text[pos:].strip():
            break
        m = _PAIR.match(text, pos)
        if m is None or m.end() == pos:
            raise ValueError(
                f"extended XYZ file {path}, line {lineno}: cannot parse the comment line at column {pos + 1}: "
                f"{text[pos : pos + 30]!r} (expected key=value pairs)"
            )
        out[m.group(1)] = True if m.group(2) is None else _unquote(m.group(2))
        pos = m.end()
    return out


def _get(info: dict, key: str):
    """``info[key]`` or None; keys are case-sensitive, as ASE reads them (``lattice=`` is not the cell)."""
    return info.get(key)


def _floats(path, lineno, text, count, what) -> np.ndarray:
    try:
        v = np.array([float(t) for t in str(text).replace(",", " ").split()])
    except ValueError:
        raise ValueError(f"extended XYZ file {path}, line {lineno}: {what} {text!r} is not {count} numbers") from None
    if v.size != count or not np.all(np.isfinite(v)):
        raise ValueError(f"extended XYZ file {path}, line {lineno}: {what} {text!r} must be {count} finite numbers")
    return v


def _properties(path, lineno, text):
    """``[(name, type, count), ...]`` of a ``Properties`` value."""
    parts = str(text).split(":")
    if len(parts) % 3:
        raise ValueError(f"extended XYZ file {path}, line {lineno}: Properties={text!r} is not name:type:count triples")
    out = []
    for name, kind, count in zip(parts[::3], parts[1::3], parts[2::3]):
        if kind.upper() not in ("S", "R", "I", "L") or not count.isdigit() or int(count) < 1:
            raise ValueError(
                f"extended XYZ file {path}, line {lineno}: Properties entry {name}:{kind}:{count} must have a type "
                "S, R, I or L and a positive count"
            )
        out.append((name, kind.upper(), int(count)))
    return out


def _frame_fields(path, start, n, info, lines) -> dict:
    lineno = start + 2
    lattice = _get(info, "Lattice")
    if lattice is None or lattice is True:
        raise ValueError(
            f"extended XYZ file {path}, line {lineno}: no Lattice: a periodic packing needs its cell "
            '(Lattice="ax ay az bx by bz cx cy cz")'
        )
    lat = _floats(path, lineno, lattice, 9, "Lattice").reshape(3, 3)
    if not _planar(lat):
        raise ValueError(
            f"extended XYZ file {path}, line {lineno}: the cell is not 2D: the first two lattice vectors must lie "
            f"in the xy plane and the third along z, got Lattice rows {lat.tolist()}"
        )
    pbc = _get(info, "pbc")
    if pbc is not None and pbc is not True:
        flags = [_TRUE.get(t.lower()) for t in str(pbc).split()]
        if len(flags) != 3 or None in flags:
            raise ValueError(f"extended XYZ file {path}, line {lineno}: pbc={pbc!r} must be three of T/F")
        if not (flags[0] and flags[1]):
            raise ValueError(
                f"extended XYZ file {path}, line {lineno}: pbc={pbc!r}: a granresp packing is periodic in x and y"
            )
    props = _properties(path, lineno, _get(info, "Properties") or _DEFAULT_PROPERTIES)
    cols, k = {}, 0
    for name, kind, count in props:
        cols[name.lower()] = (k, kind, count)
        k += count
    ncols = k
    if "pos" not in cols or cols["pos"][1] != "R" or cols["pos"][2] not in (2, 3):
        raise ValueError(f"extended XYZ file {path}, line {lineno}: Properties lacks the positions pos:R:3")
    rname = next((r for r in (*_RADIUS_NAMES, "diameter") if r in cols), None)
    if rname is None or cols[rname][1] != "R" or cols[rname][2] != 1:
        raise ValueError(
            f"extended XYZ file {path}, line {lineno}: no radius column: Properties must include radius:R:1 "
            "(or diameter:R:1); a packing needs each disk's radius"
        )
    body = lines[start + 2 : start + 2 + n]
    tokens = " ".join(body).split()
    if len(tokens) != n * ncols:
        for j, s in enumerate(body):
            if len(s.split()) != ncols:
                raise ValueError(
                    f"extended XYZ file {path}, line {start + 3 + j}: {len(s.split())} columns, "
                    f"Properties names {ncols}"
                )
    table = np.array(tokens, dtype=object).reshape(n, ncols)

    def real(name):
        k0, _, count = cols[name]
        block = table[:, k0 : k0 + count]
        try:
            v = block.astype(float)
        except ValueError:
            bad = next(j for j in range(n) if not _all_numbers(block[j]))
            raise ValueError(
                f"extended XYZ file {path}, line {start + 3 + bad}: column {name} holds a non-number {list(block[bad])}"
            ) from None
        if not np.all(np.isfinite(v)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(v), axis=1))[0])
            raise ValueError(f"extended XYZ file {path}, line {start + 3 + bad}: column {name} is NaN or infinite")
        return v

    pos = real("pos")
    if pos.shape[1] == 3 and np.any(pos[:, 2] != pos[0, 2]):
        raise ValueError(
            f"extended XYZ file {path}: the atoms are not in one plane (z from {pos[:, 2].min():.6g} to "
            f"{pos[:, 2].max():.6g}); a granresp packing is 2D"
        )
    radii = real(rname)[:, 0] * (0.5 if rname == "diameter" else 1.0)
    cell = lat[:2, :2].T  # columns the lattice vectors
    box = _box(cell)
    return {"positions": pos[:, :2].copy(), "radii": radii, "box": box}


def _planar(lat) -> bool:
    """Lattice rows ``a``, ``b`` in the xy plane and ``c`` along z: a 2D cell."""
    return lat[0, 2] == 0 and lat[1, 2] == 0 and lat[2, 0] == 0 and lat[2, 1] == 0


def _box(cell) -> np.ndarray:
    """``(Lx, Ly)`` for a cell without tilt (as the other readers give it), else the (2, 2) matrix."""
    return np.array([cell[0, 0], cell[1, 1]]) if cell[0, 1] == 0 and cell[1, 0] == 0 else cell


def _all_numbers(row) -> bool:
    try:
        [float(x) for x in row]
    except ValueError:
        return False
    return True


def _law_info(path, lineno, info) -> dict | None:
    """``{"law": name, parameter: value}`` of the comment line, or None if it names no law."""
    name = info.get("law")
    if name is None:
        return None
    if name not in LAWS:
        raise ValueError(
            f"extended XYZ file {path}, line {lineno}: law={name!r} is not a contact law; known laws: {sorted(LAWS)}"
        )
    out = {"law": name}
    for key in LAWS[name].parameter_names():
        if key in info:
            out[key] = float(_floats(path, lineno, info[key], 1, f"law parameter {key} =")[0])
    return out


# -- writing ------------------------------------------------------------------------------
def _comment(packing) -> str:
    c = np.asarray(packing.cell, float)
    thick = 2.0 * float(np.max(packing.radii))
    lattice = [c[0, 0], c[1, 0], 0.0, c[0, 1], c[1, 1], 0.0, 0.0, 0.0, thick]
    params = " ".join(f"{k}={float(v)!r}" for k, v in packing.contact_law.params.items())
    return (
        f'Lattice="{" ".join(_FMT % x for x in lattice)}" Properties=species:S:1:pos:R:3:radius:R:1 '
        f'pbc="T T F" law={packing.law} {params}'
    ).rstrip()


def write_extxyz(path, packing) -> None:
    """Write ``packing`` as a one-frame extended XYZ file at ``path`` (as given), atomically.

    Parameters
    ----------
    path : str or path-like
        The file (``.extxyz`` or ``.xyz`` make :meth:`granresp.Packing.load` read it).
    packing : Packing
        Any cell; written as the module docstring says, so that :func:`read_extxyz` and
        ``ase.io.read`` give back its positions, radii, cell and law exactly.
    """
    n = packing.n
    table = np.column_stack([packing.positions, np.zeros(n), packing.radii])
    body = "\n".join("X " + " ".join(_FMT % x for x in row) for row in table.tolist())
    atomic_write_text(path, f"{n}\n{_comment(packing)}\n{body}\n")


# -- ASE ----------------------------------------------------------------------------------
def to_ase(packing):
    """The packing as an ``ase.Atoms`` (needs ``ase``): the conventions of the module docstring.

    Parameters
    ----------
    packing : Packing

    Returns
    -------
    ase.Atoms
        Symbols ``X``, positions ``(x, y, 0)``, ``cell`` rows ``a, b, (0, 0, d_max)``,
        ``pbc = (True, True, False)``, ``arrays["radius"]`` (N,), ``info`` the law's name and parameters.
    """
    ase = require("ase", "converting a packing to ase.Atoms")
    c = np.asarray(packing.cell, float)
    cell = [[c[0, 0], c[1, 0], 0.0], [c[0, 1], c[1, 1], 0.0], [0.0, 0.0, 2.0 * float(np.max(packing.radii))]]
    atoms = ase.Atoms(
        symbols=["X"] * packing.n,
        positions=np.column_stack([packing.positions, np.zeros(packing.n)]),
        cell=cell,
        pbc=(True, True, False),
    )
    atoms.arrays["radius"] = np.array(packing.radii, dtype=float)
    atoms.info.update({"law": packing.law, **{k: float(v) for k, v in packing.contact_law.params.items()}})
    return atoms


def from_ase(atoms, law: str | None = None, *, alpha: float | None = None, epsilon: float | None = None, **law_params):
    """A :class:`Packing` of an ``ase.Atoms`` with a ``radius`` array (conventions: module docstring).

    Parameters
    ----------
    atoms : ase.Atoms
        2D periodic in x and y: cell rows ``a``, ``b`` in the xy plane, every atom at one ``z``;
        radii in ``atoms.arrays["radius"]`` (or ``"radii"``, or ``"diameter"``).
    law, alpha, epsilon, **law_params
        The contact law, for atoms whose ``info`` names none; a value that contradicts it is refused.

    Returns
    -------
    Packing

    Raises
    ------
    ValueError
        No radius array, a cell that is not 2D or not periodic in x and y, atoms off one plane,
        no law, or a law that contradicts ``atoms.info``.
    """
    src = "ase.Atoms"
    pbc = np.asarray(atoms.pbc, bool)
    if not (pbc[0] and pbc[1]):
        raise ValueError(f"{src}: pbc={pbc.tolist()}: a granresp packing is periodic in x and y")
    lat = np.asarray(atoms.cell[:], float)
    if not _planar(lat):
        raise ValueError(f"{src}: the cell is not 2D (a, b in the xy plane, c along z): {lat.tolist()}")
    name = next((r for r in (*_RADIUS_NAMES, "diameter") if r in atoms.arrays), None)
    if name is None:
        raise ValueError(f"{src} has no radius array: set atoms.arrays['radius'] (N,) to the disks' radii")
    pos = np.asarray(atoms.positions, float)
    if np.any(pos[:, 2] != pos[0, 2]):
        raise ValueError(f"{src}: the atoms are not in one plane; a granresp packing is 2D")
    radii = np.asarray(atoms.arrays[name], float).reshape(-1) * (0.5 if name == "diameter" else 1.0)
    cell = lat[:2, :2].T
    box = _box(cell)
    info = atoms.info
    header = None
    if "law" in info:
        header = {"law": str(info["law"])}
        if header["law"] not in LAWS:
            raise ValueError(f"{src}: info['law'] = {header['law']!r} is not a contact law; known: {sorted(LAWS)}")
        header.update({k: float(info[k]) for k in LAWS[header["law"]].parameter_names() if k in info})
    chosen = resolve_law(src, header, law=law, default=None, alpha=alpha, epsilon=epsilon, **law_params)
    return Packing(positions=pos[:, :2].copy(), radii=radii, box=box, **chosen, metadata={"format": "ase.Atoms"})


register_format(
    "extxyz",
    EXTXYZ_SUFFIXES,
    read_extxyz,
    write_extxyz,
    summary="extended XYZ (ASE, OVITO): Lattice, radius column, the law in the comment line",
)

"""Coarse-grained fields to files other tools read: legacy VTK, VTK XML (``.vtu``), netCDF and xarray.

:meth:`granresp.coarse.fields.Fields.save` and :meth:`~granresp.coarse.fields.Fields.to_xarray`
call the functions here. io sits below :mod:`granresp.coarse` in the layers
(``[tool.importlinter]``) and never imports it: a :class:`~granresp.coarse.fields.Fields` is read
for its attributes only (duck typing, as :mod:`granresp.io.lammps_dump` reads a response) —
``points`` ``S + (2,)``, ``stress`` and ``dstress`` ``S + (2, 2)``, ``displacement`` ``S + (2,)``,
``density`` and ``area_fraction`` ``S``, ``origin`` (2,), ``kernel``, ``width``, ``order`` and ``dA``,
with ``S = (M,)`` for explicit points and ``(ny, nx)`` for a grid (``dstress`` and
``displacement`` may be None: left out). This module is not imported by :mod:`granresp.io`'s
``__init__`` (which holds the packing formats).

Formats, by the suffix of the file name (:data:`FIELD_SUFFIXES`, matched case-insensitively):

``.vtk``
    Legacy VTK (``# vtk DataFile Version 3.0``), binary (big-endian, exact) or ASCII (17
    significant digits: exact too), read by ParaView, VisIt, VTK and :func:`meshio.read`. The
    dataset follows the points' layout (:func:`field_layout`): a grid whose points are
    axis-aligned and evenly spaced (a rectangular cell) is ``STRUCTURED_POINTS`` (ORIGIN,
    SPACING; a reader regenerates the coordinates, so they match to round-off); axis-aligned
    but uneven, ``RECTILINEAR_GRID``; any other 2D array of points (a grid of a sheared cell:
    fractional coordinates times the cell matrix) ``STRUCTURED_GRID`` with explicit points;
    explicit points (or any other shape, flattened in C order) an ``UNSTRUCTURED_GRID`` of
    ``VTK_VERTEX`` cells (meshio reads no ``POLYDATA``). Point data: ``stress`` and
    ``dstress`` as ``TENSORS`` (3 x 3, zeros in z), ``displacement`` as ``VECTORS`` (z = 0),
    ``density`` and ``area_fraction`` as ``SCALARS``; the kernel is named in the title line and
    ``width``, ``order``, ``points_origin`` (the Fields' ``origin``) and, for a grid, ``dA`` are
    ``FIELD`` data (VTK reads them for every dataset; meshio only where the dataset
    has a POINTS section: STRUCTURED_GRID and UNSTRUCTURED_GRID).
``.vtu``
    VTK XML unstructured grid written by :func:`meshio.write` (binary: zlib-compressed, exact;
    ASCII: meshio prints 12 significant digits). A grid's points are joined by quads (their
    structured connectivity, not wrapped across the periodic faces), explicit points are
    vertices. Tensors are 9-component arrays (row-major 3 x 3, which ParaView shows as
    tensors), vectors 3-component; ``width``, ``order``, ``points_origin``, ``dA`` are field data (added
    to meshio's XML, which has none) and a comment names the kernel.
``.nc``
    netCDF of :func:`fields_to_xarray`'s Dataset (:meth:`xarray.Dataset.to_netcdf`, with the
    engine xarray finds: netCDF4, h5netcdf or scipy's netCDF3); needs xarray.

Coordinates are absolute positions, ``points + origin`` (for :func:`granresp.coarse.fields.fields_around`,
the offsets plus the centre particle's position; ``origin`` is zero for
:func:`granresp.coarse.coarse_grain`), so a field file overlays the packing's own files
(a LAMMPS dump of the same packing). Values are in the packing's internal units, as the
:class:`~granresp.coarse.fields.Fields` holds them (:data:`FIELD_UNITS`; :attr:`granresp.Packing.units`
converts them to ``<d>`` and the law's stress unit).

Every file is written atomically (a temporary file beside it, renamed into place), and an
existing file of that name is replaced, as :meth:`granresp.Packing.save` does.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import meshio
import numpy as np

from ..core.files import atomic_write_bytes, temporary_beside
from .optional import require

__all__ = [
    "FIELD_SUFFIXES",
    "FIELD_UNITS",
    "field_layout",
    "vtk_bytes",
    "fields_mesh",
    "write_fields",
    "write_fields_vtk",
    "write_fields_vtu",
    "write_fields_netcdf",
    "fields_to_xarray",
]

#: the file-name suffixes :func:`write_fields` writes, and what each is
FIELD_SUFFIXES = {
    ".vtk": "legacy VTK (STRUCTURED_POINTS / RECTILINEAR_GRID / STRUCTURED_GRID / UNSTRUCTURED_GRID of vertices)",
    ".vtu": "VTK XML unstructured grid (meshio)",
    ".nc": "netCDF of the xarray Dataset (needs xarray: pip install 'granresp[io]')",
}

#: per field: its unit (the packing's internal units, as :class:`granresp.coarse.fields.Fields` holds
#: it) and a description; ``"1"`` is dimensionless (the CF convention)
FIELD_UNITS = {
    "x": ("length", "x coordinate: points + origin"),
    "y": ("length", "y coordinate: points + origin"),
    "stress": ("force / length", "static contact stress, energy convention (negative in compression)"),
    "dstress": ("force / length", "linear-response stress change, same convention"),
    "displacement": ("length", "coarse-grained displacement (NaN where no particle carries weight)"),
    "density": ("1 / length^2", "number density"),
    "area_fraction": ("1", "disk-area density"),
}

_TENSORS = ("stress", "dstress")
_VECTORS = ("displacement",)
_SCALARS = ("density", "area_fraction")
#: the xarray dimension of each field's component axes, their coordinate values ["x", "y"]
_COMPONENT_DIMS = {"stress": ("row", "column"), "dstress": ("row", "column"), "displacement": ("component",)}


# ------------------------------------------------------------------ layout
def _positions(fields) -> np.ndarray:
    """Absolute positions ``points + origin``, shape ``S + (2,)``."""
    return np.asarray(fields.points, float) + np.asarray(fields.origin, float)


def field_layout(fields) -> tuple[str, dict]:
    """How the field points are arranged: ``(kind, geometry)``.

    ``kind`` is ``"uniform"`` (a 2D array of points on an axis-aligned, evenly spaced grid:
    ``geometry`` has ``origin`` (2,) and ``spacing`` (2,), both positive spacings), ``"rectilinear"``
    (axis-aligned, uneven or of one row/column: ``x`` (nx,), ``y`` (ny,), each increasing),
    ``"structured"`` (any other 2D array of points, e.g. the grid of a sheared cell) or
    ``"points"`` (explicit points ``(M,)``, or any other shape, flattened in C order). A 2D
    array of shape ``(ny, nx)`` runs x fastest, as VTK's structured datasets do.

    Parameters
    ----------
    fields : Fields
        A :class:`granresp.coarse.fields.Fields` or any object with its attributes (duck-typed;
        module docstring): ``points`` ``S + (2,)`` and ``origin`` (2,) in the packing's length
        unit, the fields on ``S`` in the packing's internal units (:data:`FIELD_UNITS`).

    Returns
    -------
    kind : str
        ``"uniform"``, ``"rectilinear"``, ``"structured"`` or ``"points"``.
    geometry : dict
        For ``"uniform"``: ``origin`` (2,) and ``spacing`` (2,); for ``"rectilinear"``: ``x``
        (nx,) and ``y`` (ny,); empty otherwise. Float arrays of absolute positions
        (``points + origin``) and spacings in the packing's length unit.
    """
    pts = _positions(fields)
    if pts.ndim != 3:
        return "points", {}
    x, y = pts[..., 0], pts[..., 1]
    if np.all(x == x[:1, :]) and np.all(y == y[:, :1]):
        xs, ys = x[0].copy(), y[:, 0].copy()
        dx, dy = np.diff(xs), np.diff(ys)
        if np.all(dx > 0) and np.all(dy > 0):
            if len(xs) > 1 and len(ys) > 1 and _even(dx) and _even(dy):
                spacing = np.array([(xs[-1] - xs[0]) / (len(xs) - 1), (ys[-1] - ys[0]) / (len(ys) - 1)])
                return "uniform", {"origin": np.array([xs[0], ys[0]]), "spacing": spacing}
            return "rectilinear", {"x": xs, "y": ys}
    return "structured", {}


def _even(d) -> bool:
    """Steps equal to round-off (a relative 1e-9): a grid a reader may regenerate from origin and spacing."""
    return bool(np.all(np.abs(d - d.mean()) <= 1e-9 * abs(d.mean())))


def _present(fields) -> list[tuple[str, np.ndarray]]:
    """``(name, array)`` of the fields present, each flattened over the points: ``(n,)``, ``(n, 2)``, ``(n, 2, 2)``."""
    n = int(np.prod(fields.points.shape[:-1]))
    out = []
    for name in _TENSORS + _VECTORS + _SCALARS:
        a = getattr(fields, name)
        if a is None:
            continue
        tail = (2, 2) if name in _TENSORS else (2,) if name in _VECTORS else ()
        out.append((name, np.asarray(a, float).reshape((n,) + tail)))
    return out


def _as_3d(name, a) -> np.ndarray:
    """A field in VTK's 3D shapes: tensors ``(n, 3, 3)`` and vectors ``(n, 3)`` with zeros in z, scalars ``(n,)``."""
    if name in _TENSORS:
        out = np.zeros((len(a), 3, 3))
        out[:, :2, :2] = a
        return out
    if name in _VECTORS:
        out = np.zeros((len(a), 3))
        out[:, :2] = a
        return out
    return a


def _metadata(fields) -> dict:
    """The numbers of a VTK file's field data: ``width``, ``order``, ``points_origin`` (3,), ``dA`` (a grid).

    ``points_origin`` is the Fields' ``origin`` (added to its ``points`` to give the coordinates
    written). Not ``origin``: VTK's structured-points reader takes any word starting with
    ``origin`` before POINT_DATA for the dataset's ORIGIN keyword (tests/io/test_fields_vtk.py).
    """
    meta = {
        "width": np.array([float(fields.width)]),
        "order": np.array([float(fields.order)]),
        "points_origin": np.array([*np.asarray(fields.origin, float), 0.0]),
    }
    if fields.dA is not None:
        meta["dA"] = np.array([float(fields.dA)])
    return meta


def _suffix(path) -> str:
    return Path(path).suffix.lower()


# ------------------------------------------------------------------ dispatch
def write_fields(path, fields, *, binary: bool = True) -> Path:
    """Write ``fields`` to ``path`` in the format its suffix names (:data:`FIELD_SUFFIXES`); returns the path.

    Written atomically; an existing file is replaced.

    Parameters
    ----------
    path : str or path-like
        The file; its suffix (``.vtk``, ``.vtu`` or ``.nc``, any case) picks the format.
    fields : Fields
        A :class:`granresp.coarse.fields.Fields` or any object with its attributes (duck-typed;
        module docstring): ``points`` ``S + (2,)`` and ``origin`` (2,) in the packing's length
        unit, the fields on ``S`` in the packing's internal units (:data:`FIELD_UNITS`).
    binary : bool
        Binary data (exact, compact; the default) or ASCII (for ``.vtk`` and ``.vtu``; netCDF is always binary).

    Returns
    -------
    pathlib.Path
        ``path`` as a :class:`~pathlib.Path`.

    Raises
    ------
    ValueError
        A name with another suffix (the message names the supported ones).
    """
    path = Path(path)
    writers = {".vtk": write_fields_vtk, ".vtu": write_fields_vtu, ".nc": write_fields_netcdf}
    write = writers.get(_suffix(path))
    if write is None:
        supported = ", ".join(f"{s} ({what})" for s, what in FIELD_SUFFIXES.items())
        raise ValueError(
            f"cannot write fields to {str(path)!r}: unknown suffix {path.suffix!r}; supported: {supported}"
        )
    if write is write_fields_netcdf:
        write(path, fields)
    else:
        write(path, fields, binary=binary)
    return path


# ------------------------------------------------------------------ legacy VTK
def _numbers(a, binary: bool, dtype=">f8") -> bytes:
    """A data block: big-endian bytes and a newline (binary), or 17 significant digits per value, one row a line."""
    a = np.asarray(a)
    if binary:
        return np.ascontiguousarray(a, dtype=dtype).tobytes() + b"\n"
    buf = io.StringIO()
    rows = a.reshape(len(a), -1) if a.ndim else a.reshape(1, 1)
    np.savetxt(buf, rows, fmt="%d" if np.dtype(dtype).kind == "i" else "%.17g")
    return buf.getvalue().encode("ascii")


def vtk_bytes(fields, *, binary: bool = True) -> bytes:
    """The legacy VTK file of ``fields`` (module docstring), as bytes.

    Parameters
    ----------
    fields : Fields
        A :class:`granresp.coarse.fields.Fields` or any object with its attributes (duck-typed;
        module docstring): ``points`` ``S + (2,)`` and ``origin`` (2,) in the packing's length
        unit, the fields on ``S`` in the packing's internal units (:data:`FIELD_UNITS`).
    binary : bool
        Binary data (exact, compact; the default) or ASCII (17 significant digits, exact too).

    Returns
    -------
    bytes
        The whole file: header, dataset (by :func:`field_layout`), ``FIELD`` data and point data.
    """
    kind, geo = field_layout(fields)
    pts = _positions(fields)
    flat = pts.reshape(-1, 2)
    n = len(flat)
    xyz = np.column_stack([flat, np.zeros(n)])
    parts = []
    w = lambda s: parts.append(s.encode("ascii"))
    w("# vtk DataFile Version 3.0\n")
    title = (
        f"granresp coarse-grained fields: kernel={fields.kernel} width={float(fields.width)!r} "
        f"order={int(fields.order)}; stress in force/length, displacement in length (the packing's units)"
    )
    w(title[:255] + "\n")
    w("BINARY\n" if binary else "ASCII\n")
    if kind in ("uniform", "rectilinear", "structured"):
        ny, nx = pts.shape[:2]
    if kind == "uniform":
        (x0, y0), (dx, dy) = geo["origin"], geo["spacing"]
        w(f"DATASET STRUCTURED_POINTS\nDIMENSIONS {nx} {ny} 1\n")
        w(f"ORIGIN {float(x0)!r} {float(y0)!r} 0.0\nSPACING {float(dx)!r} {float(dy)!r} 1.0\n")
    elif kind == "rectilinear":
        w(f"DATASET RECTILINEAR_GRID\nDIMENSIONS {nx} {ny} 1\n")
        w(f"X_COORDINATES {nx} double\n")
        parts.append(_numbers(geo["x"], binary))
        w(f"Y_COORDINATES {ny} double\n")
        parts.append(_numbers(geo["y"], binary))
        w("Z_COORDINATES 1 double\n")
        parts.append(_numbers(np.zeros(1), binary))
    elif kind == "structured":
        w(f"DATASET STRUCTURED_GRID\nDIMENSIONS {nx} {ny} 1\n")
        w(f"POINTS {n} double\n")
        parts.append(_numbers(xyz, binary))
    else:
        w(f"DATASET UNSTRUCTURED_GRID\nPOINTS {n} double\n")
        parts.append(_numbers(xyz, binary))
        w(f"CELLS {n} {2 * n}\n")
        parts.append(_numbers(np.column_stack([np.ones(n, int), np.arange(n)]), binary, ">i4"))
        w(f"CELL_TYPES {n}\n")
        parts.append(_numbers(np.ones(n, int), binary, ">i4"))  # VTK_VERTEX
    meta = _metadata(fields)
    w(f"FIELD FieldData {len(meta)}\n")
    for name, v in meta.items():
        w(f"{name} {len(v)} 1 double\n")
        parts.append(_numbers(v.reshape(1, -1), binary))
    w(f"POINT_DATA {n}\n")
    for name, a in _present(fields):
        a = _as_3d(name, a)
        if name in _TENSORS:
            w(f"TENSORS {name} double\n")
        elif name in _VECTORS:
            w(f"VECTORS {name} double\n")
        else:
            w(f"SCALARS {name} double 1\nLOOKUP_TABLE default\n")
        parts.append(_numbers(a, binary))
    return b"".join(parts)


def write_fields_vtk(path, fields, *, binary: bool = True) -> None:
    """Write ``fields`` as a legacy VTK file (module docstring), atomically.

    Parameters
    ----------
    path : str or path-like
        The file, written as given (an existing one is replaced).
    fields : Fields
        A :class:`granresp.coarse.fields.Fields` or any object with its attributes (duck-typed;
        module docstring): ``points`` ``S + (2,)`` and ``origin`` (2,) in the packing's length
        unit, the fields on ``S`` in the packing's internal units (:data:`FIELD_UNITS`).
    binary : bool
        Binary data (exact, compact; the default) or ASCII (17 significant digits, exact too).
    """
    atomic_write_bytes(path, vtk_bytes(fields, binary=binary))


# ------------------------------------------------------------------ VTK XML (meshio)
def _quads(ny: int, nx: int) -> np.ndarray:
    """The quads joining a ``(ny, nx)`` grid's points (C order, x fastest), counter-clockwise; ``(m, 4)``."""
    k = np.arange(ny * nx).reshape(ny, nx)
    return np.stack([k[:-1, :-1], k[:-1, 1:], k[1:, 1:], k[1:, :-1]], axis=-1).reshape(-1, 4)


def fields_mesh(fields) -> meshio.Mesh:
    """``fields`` as a :class:`meshio.Mesh`: points ``(n, 3)``, quads (a grid) or vertices, point and field data.

    Tensors are ``(n, 9)`` (row-major 3 x 3, zeros in z), vectors ``(n, 3)``, scalars ``(n,)``.

    Parameters
    ----------
    fields : Fields
        A :class:`granresp.coarse.fields.Fields` or any object with its attributes (duck-typed;
        module docstring): ``points`` ``S + (2,)`` and ``origin`` (2,) in the packing's length
        unit, the fields on ``S`` in the packing's internal units (:data:`FIELD_UNITS`).

    Returns
    -------
    meshio.Mesh
        Points ``(n, 3)`` (absolute positions ``points + origin``, z = 0), ``n`` the number of
        field points; cells ``quad`` joining a grid's points (of at least 2 x 2), else
        ``vertex``; point data the fields present; field data ``width``, ``order``,
        ``points_origin`` and, for a grid, ``dA``.
    """
    kind, _ = field_layout(fields)
    pts = _positions(fields)
    flat = pts.reshape(-1, 2)
    n = len(flat)
    cells = [("vertex", np.arange(n).reshape(-1, 1))]
    if kind != "points" and min(pts.shape[:2]) > 1:
        cells = [("quad", _quads(*pts.shape[:2]))]
    data = {}
    for name, a in _present(fields):
        a = _as_3d(name, a)
        data[name] = a.reshape(n, 9) if name in _TENSORS else a
    return meshio.Mesh(
        np.column_stack([flat, np.zeros(n)]),
        cells,
        point_data=data,
        field_data=_metadata(fields),
    )


def write_fields_vtu(path, fields, *, binary: bool = True) -> None:
    """Write ``fields`` as a VTK XML unstructured grid by :func:`meshio.write` (module docstring), atomically.

    meshio writes no field data, so the grid's ``FieldData`` (``width``, ``order``,
    ``points_origin``, ``dA``; ASCII, full precision) and a comment naming the kernel are added to its XML.

    Parameters
    ----------
    path : str or path-like
        The file, written as given (an existing one is replaced).
    fields : Fields
        A :class:`granresp.coarse.fields.Fields` or any object with its attributes (duck-typed;
        module docstring): ``points`` ``S + (2,)`` and ``origin`` (2,) in the packing's length
        unit, the fields on ``S`` in the packing's internal units (:data:`FIELD_UNITS`).
    binary : bool
        Binary data (exact, compact; the default) or ASCII (meshio prints 12 significant digits).
    """
    mesh = fields_mesh(fields)

    def write(tmp):
        meshio.write(tmp, mesh, file_format="vtu", binary=binary)
        Path(tmp).write_bytes(_with_field_data(Path(tmp).read_bytes(), fields))

    _atomic(path, ".tmp.vtu", write)


def _with_field_data(xml: bytes, fields) -> bytes:
    """meshio's VTU with a ``<FieldData>`` block and a comment naming the kernel, opening ``<UnstructuredGrid>``."""
    tag = b"<UnstructuredGrid>"
    if xml.count(tag) != 1:  # pragma: no cover - meshio's layout changed: the data are whole without it
        return xml
    arrays = "".join(
        f'<DataArray type="Float64" Name="{name}" NumberOfTuples="1" NumberOfComponents="{len(v)}" format="ascii">'
        f"{' '.join(repr(float(x)) for x in v)}</DataArray>"
        for name, v in _metadata(fields).items()
    )
    comment = f"<!-- granresp coarse-grained fields: kernel={fields.kernel} -->"
    return xml.replace(tag, tag + f"\n{comment}\n<FieldData>{arrays}</FieldData>".encode("ascii"))


def _atomic(path, suffix: str, write) -> None:
    """``write(temporary path)`` beside ``path``, then rename it onto ``path`` (removed if the write fails)."""
    path = Path(path)
    tmp = temporary_beside(path, suffix)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


# ------------------------------------------------------------------ xarray, netCDF
def _xarray():
    # imported by name (granresp.io.optional): an optional library is not part of any cache key
    return require("xarray", "coarse-grained fields as an xarray Dataset (Fields.to_xarray, .nc files)")


def fields_to_xarray(fields):
    """``fields`` as an :class:`xarray.Dataset` (xarray is optional: ``pip install 'granresp[io]'``).

    Dimensions: a grid on axis-aligned points (:func:`field_layout` ``"uniform"`` or
    ``"rectilinear"``) has ``("y", "x")`` with 1D coordinates ``x`` (nx,), ``y`` (ny,); any other
    2D array of points (a sheared cell's grid) ``("iy", "ix")`` with 2D coordinates ``x``, ``y``;
    explicit points ``("point",)``; other shapes ``("i0", "i1", ...)``. Coordinates are absolute
    positions ``points + origin``. Variables ``stress``, ``dstress`` (``(..., "row", "column")``),
    ``displacement`` (``(..., "component")``; the component coordinates are ``["x", "y"]``),
    ``density`` and ``area_fraction``, each with ``units`` and ``long_name`` attributes
    (:data:`FIELD_UNITS`: the packing's internal units). Dataset attributes: ``kernel``,
    ``width``, ``order``, ``origin``, ``dA`` (a grid), ``layout`` and a note on the units.

    Parameters
    ----------
    fields : Fields
        A :class:`granresp.coarse.fields.Fields` or any object with its attributes (duck-typed;
        module docstring): ``points`` ``S + (2,)`` and ``origin`` (2,) in the packing's length
        unit, the fields on ``S`` in the packing's internal units (:data:`FIELD_UNITS`).

    Returns
    -------
    xarray.Dataset
        The fields as described above.

    Raises
    ------
    ImportError
        If xarray is not installed.
    """
    xr = _xarray()
    kind, geo = field_layout(fields)
    pts = _positions(fields)
    shape = pts.shape[:-1]
    if kind in ("uniform", "rectilinear"):
        dims = ("y", "x")
        x = geo["x"] if kind == "rectilinear" else pts[0, :, 0]
        y = geo["y"] if kind == "rectilinear" else pts[:, 0, 1]
        coords = {"x": ("x", x.copy()), "y": ("y", y.copy())}
    else:
        if kind == "structured":
            dims = ("iy", "ix")
        else:
            dims = ("point",) if len(shape) == 1 else tuple(f"i{k}" for k in range(len(shape)))
        coords = {"x": (dims, pts[..., 0].copy()), "y": (dims, pts[..., 1].copy())}
    for name in ("x", "y"):
        coords[name] = (*coords[name], _attrs(name))
    variables = {}
    for name in _TENSORS + _VECTORS + _SCALARS:
        a = getattr(fields, name)
        if a is not None:
            extra = _COMPONENT_DIMS.get(name, ())
            variables[name] = (dims + extra, np.asarray(a, float).reshape(shape + (2,) * len(extra)), _attrs(name))
    for extra in {d for name in variables for d in _COMPONENT_DIMS.get(name, ())}:
        coords[extra] = (extra, np.array(["x", "y"]))
    attrs = {
        "title": "granresp coarse-grained fields",
        "kernel": str(fields.kernel),
        "width": float(fields.width),
        "order": int(fields.order),
        "origin": np.asarray(fields.origin, float).copy(),
        "layout": kind,
        "units_note": (
            "the packing's internal units (lengths as its positions, forces as its contact law gives them); "
            "granresp.Packing.units converts them to <d> and the law's stress unit"
        ),
        "stress_convention": "energy convention: negative in compression (granresp.conventions)",
    }
    if fields.dA is not None:
        attrs["dA"] = float(fields.dA)
    return xr.Dataset(variables, coords=coords, attrs=attrs)


def _attrs(name) -> dict:
    units, what = FIELD_UNITS[name]
    return {"units": units, "long_name": what}


def write_fields_netcdf(path, fields) -> None:
    """Write :func:`fields_to_xarray` of ``fields`` as netCDF (needs xarray), atomically.

    Parameters
    ----------
    path : str or path-like
        The file, written as given (an existing one is replaced).
    fields : Fields
        A :class:`granresp.coarse.fields.Fields` or any object with its attributes (duck-typed;
        module docstring): ``points`` ``S + (2,)`` and ``origin`` (2,) in the packing's length
        unit, the fields on ``S`` in the packing's internal units (:data:`FIELD_UNITS`).
    """
    ds = fields_to_xarray(fields)
    _atomic(path, ".tmp.nc", lambda tmp: ds.to_netcdf(tmp))

"""GSD files (HOOMD-blue's schema, which freud, OVITO and mdtraj read): :func:`read_gsd`, :func:`write_gsd`.

Format ``gsd``, suffix ``.gsd``; needs the ``gsd`` library (``pip install "granresp[io]"``).

What granresp writes, one frame, in the ``hoomd`` schema:

* ``configuration/box = [Lx, Ly, 0, xy, 0, 0]`` and ``configuration/dimensions = 2``. HOOMD's box
  is centred on the origin and its ``xy`` is a *tilt factor*: the lattice vectors are
  ``a = (Lx, 0)`` and ``b = (xy Ly, Ly)``, so a granresp cell ``[[Lx, bx], [0, Ly]]`` has
  ``xy = bx / Ly``; ``freud.box.Box.from_box(box, dimensions=2).to_matrix()`` gives the cell
  back. The cell must be in this restricted form (``a`` along +x, ``b`` with y > 0), as LAMMPS's.
* ``particles/position`` ``(x, y, 0)``, wrapped into the box (fractional coordinates in
  ``[-1/2, 1/2)``), with ``particles/image`` the lattice translations that undo the wrap;
  ``particles/diameter = 2 R``; one type ``A``.
* The schema stores these as float32 (7 digits): enough for a viewer or freud, not for a
  packing near jamming (overlaps of 1e-4 <d> at p = 1e-6). So granresp also writes, as logged
  quantities that other tools ignore, ``log/granresp/position`` (N, 2) and
  ``log/granresp/radius`` (N,) as stored, ``log/granresp/cell`` (2, 2), float64, and the contact
  law: ``log/granresp/law`` (its name) and ``log/granresp/<parameter>`` for each parameter.

What is read (:func:`read_gsd`): a frame of a ``hoomd``-schema file with ``dimensions = 2``,
``xz = yz = 0`` and a ``particles/diameter`` chunk (the schema's default diameter, 1, is not a
radius the file gave: such a file is refused). With granresp's ``log/granresp/*`` chunks, the
float64 values are read, after checking that they agree with the float32 chunks to float32
rounding (a file whose particles another tool moved afterwards is refused, not read with stale
values). Without them (a file HOOMD or another tool wrote), the float32 positions, unwrapped by
``particles/image``, the diameters and the box are read and widened to float64, and the law must
be given (``law=``). Lengths stay in the file's unit.
"""

from __future__ import annotations

import os

import numpy as np

from ..core.files import temporary_beside
from ..core.formats import register_format
from ..core.packing import Packing, resolve_law
from ..laws import LAWS
from .optional import require

__all__ = ["GSD_SUFFIXES", "read_gsd", "write_gsd", "hoomd_box"]

GSD_SUFFIXES = (".gsd",)
_LOG = "granresp/"


def hoomd_box(packing) -> list:
    """HOOMD's box ``[Lx, Ly, 0, xy, 0, 0]`` of a packing's cell (``xy`` the tilt factor ``bx / Ly``).

    Parameters
    ----------
    packing : Packing
        Its ``cell`` (2, 2), columns the lattice vectors, is read; nothing else.

    Returns
    -------
    list of float
        ``[Lx, Ly, 0.0, xy, 0.0, 0.0]``: ``Lx``, ``Ly`` (the packing's length unit) and the
        dimensionless tilt factor ``xy = cell[0, 1] / Ly``, as HOOMD's ``configuration/box``.

    Raises
    ------
    ValueError
        If the first lattice vector is not along +x or the second not in the upper half plane.
    """
    c = np.asarray(packing.cell, float)
    if c[1, 0] != 0.0 or not (c[0, 0] > 0 and c[1, 1] > 0):
        raise ValueError(
            f"the cell {c.tolist()} is not in HOOMD's form: the first lattice vector (first column) must lie "
            "along +x and the second have y > 0; rotate the packing first"
        )
    return [float(c[0, 0]), float(c[1, 1]), 0.0, float(c[0, 1] / c[1, 1]), 0.0, 0.0]


def _wrap(positions, cell):
    """Centres wrapped into the origin-centred cell and the images that undo it: ``(wrapped, image)``."""
    s = np.linalg.solve(cell, np.asarray(positions, float).T).T
    image = np.floor(s + 0.5)
    return positions - image @ cell.T, image.astype(np.int32)


def write_gsd(path, packing) -> None:
    """Write ``packing`` as a one-frame GSD file (HOOMD schema) at ``path``, atomically (needs ``gsd``).

    Parameters
    ----------
    path : str or path-like
        The file (``.gsd`` makes :meth:`granresp.Packing.load` read it).
    packing : Packing
        Its cell must be in HOOMD's restricted form (:func:`hoomd_box`).
    """
    hoomd = require("gsd.hoomd", "writing GSD files")
    box = hoomd_box(packing)
    cell = np.asarray(packing.cell, float)
    wrapped, image = _wrap(packing.positions, cell)
    n = packing.n
    f = hoomd.Frame()
    f.configuration.box = box
    f.configuration.dimensions = 2
    f.particles.N = n
    f.particles.types = ["A"]
    f.particles.typeid = np.zeros(n, np.uint32)
    f.particles.position = np.column_stack([wrapped, np.zeros(n)]).astype(np.float32)
    f.particles.image = np.column_stack([image, np.zeros(n, np.int32)])
    f.particles.diameter = (2.0 * packing.radii).astype(np.float32)
    f.log[_LOG + "position"] = np.array(packing.positions, dtype=np.float64)
    f.log[_LOG + "radius"] = np.array(packing.radii, dtype=np.float64)
    f.log[_LOG + "cell"] = cell.copy()
    f.log[_LOG + "law"] = str(packing.law)
    for k, v in packing.contact_law.params.items():
        f.log[_LOG + k] = np.array([float(v)])
    path = os.fspath(path)
    tmp = temporary_beside(path, ".gsd")
    try:
        with hoomd.open(tmp, "w") as traj:
            traj.append(f)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def read_gsd(
    path,
    law: str | None = None,
    *,
    alpha: float | None = None,
    epsilon: float | None = None,
    frame: int = -1,
    **law_params,
):
    """Read a 2D packing from a GSD file (HOOMD schema; conventions: module docstring; needs ``gsd``).

    Parameters
    ----------
    path : str or path-like
        The file.
    law : str, optional
        The contact law's name, for a file without ``log/granresp/law`` (``None``: the file's);
        a value that contradicts the file's is refused.
    alpha, epsilon : float, optional
        The power laws' energy exponent and energy scale (see :class:`granresp.Packing`);
        ``None``: the file's, else the law's default. A value that contradicts the file's is
        refused.
    frame : int
        Which frame (``0`` the first, ``-1`` the last).
    **law_params
        The law's other parameters by name (as ``law_params`` of :class:`granresp.Packing`);
        a parameter not given: the file's, else the law's default.

    Returns
    -------
    Packing
        Positions (N, 2), radii (N,) and the cell in the file's length unit; ``metadata`` records
        ``source``, ``format`` (``"gsd"``), ``frame``, ``n_frames``, ``step`` and ``precision``
        (``"float64"`` from granresp's chunks, ``"float32"`` from the schema's).

    Raises
    ------
    ValueError
        Naming the file: unreadable or not GSD, no such frame, not 2D, a z tilt, no diameters,
        granresp's chunks out of step with the schema's, no contact law, or a conflicting one.
    """
    hoomd = require("gsd.hoomd", "reading GSD files")
    path = os.fspath(path)
    try:
        traj = hoomd.open(path, "r")
    except Exception as exc:  # noqa: BLE001 - the file is untrusted: gsd raises several types on bad files
        raise ValueError(f"cannot read GSD file {path}: {type(exc).__name__}: {exc}") from None
    with traj:
        nf = len(traj)
        if not -nf <= frame < nf:
            raise ValueError(f"GSD file {path} has {nf} frame(s); frame {frame} does not exist")
        fi = frame % nf
        fr = traj[fi]
        has_diameter = any(traj.file.chunk_exists(frame=j, name="particles/diameter") for j in (fi, 0))
    where = f"GSD file {path}, frame {fi}"
    if fr.configuration.dimensions != 2:
        raise ValueError(f"{where}: dimensions = {fr.configuration.dimensions}; a granresp packing is 2D")
    lx, ly, _, xy, xz, yz = (float(x) for x in fr.configuration.box)
    if xz != 0 or yz != 0:
        raise ValueError(f"{where}: the box has a z tilt (xz = {xz}, yz = {yz}); a granresp packing is 2D")
    if not has_diameter:
        raise ValueError(
            f"{where} has no particles/diameter chunk: the radii are not in the file (the schema's default "
            "diameter 1 is not a radius); write the diameters into the file"
        )
    n = int(fr.particles.N)
    pos32 = np.asarray(fr.particles.position, np.float64)
    if np.any(pos32[:, 2] != pos32[0, 2]):
        raise ValueError(f"{where}: the particles are not in one plane; a granresp packing is 2D")
    cell32 = np.array([[lx, xy * ly], [0.0, ly]])
    image = np.asarray(fr.particles.image, np.float64)[:, :2]
    radius32 = 0.5 * np.asarray(fr.particles.diameter, np.float64)
    log = {k[len(_LOG) :]: v for k, v in fr.log.items() if k.startswith(_LOG)}
    if {"position", "radius", "cell"} <= set(log):
        positions, radii, cell = (np.asarray(log[k], np.float64) for k in ("position", "radius", "cell"))
        if positions.shape != (n, 2) or radii.shape != (n,) or cell.shape != (2, 2):
            raise ValueError(f"{where}: log/granresp/ chunks have the wrong shapes for N = {n}")
        wrapped, img = _wrap(positions, cell)
        tol = 8 * np.finfo(np.float32).eps
        stale = (
            not np.allclose(cell, cell32, rtol=tol, atol=0)
            or not np.allclose(wrapped, pos32[:, :2], rtol=0, atol=tol * max(lx, ly))
            or not np.array_equal(img, image)
            or not np.allclose(radii, radius32, rtol=tol, atol=0)
        )
        if stale:
            raise ValueError(
                f"{where}: the particles or the box differ from granresp's float64 copies in log/granresp/ (another "
                "tool changed them after granresp wrote the file); delete the log/granresp/ chunks to read the "
                "schema's float32 values"
            )
        precision = "float64"
    else:
        positions, radii, cell, precision = pos32[:, :2] + image @ cell32.T, radius32, cell32, "float32"
    header = None
    if "law" in log:
        name = str(log["law"])
        if name not in LAWS:
            raise ValueError(f"{where}: log/granresp/law = {name!r} is not a contact law; known: {sorted(LAWS)}")
        header = {"law": name}
        header.update({k: float(np.asarray(log[k]).reshape(-1)[0]) for k in LAWS[name].parameter_names() if k in log})
    chosen = resolve_law(where, header, law=law, default=None, alpha=alpha, epsilon=epsilon, **law_params)
    box = np.array([cell[0, 0], cell[1, 1]]) if cell[0, 1] == 0 and cell[1, 0] == 0 else cell
    meta = {"source": path, "format": "gsd", "frame": fi, "n_frames": nf, "step": int(fr.configuration.step)}
    meta["precision"] = precision
    try:
        return Packing(positions=positions, radii=radii, box=box, **chosen, metadata=meta)
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


register_format(
    "gsd",
    GSD_SUFFIXES,
    read_gsd,
    write_gsd,
    summary="GSD, HOOMD-blue's schema (freud, OVITO); float64 copies and the law in log/granresp/",
)

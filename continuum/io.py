"""Export of solutions through meshio (VTU, XDMF, ...).

The written mesh is the straight or isoparametric geometry of the solve:
``triangle`` cells for P1 and ``triangle6`` (vertices, then the midpoints of
edges 01, 12, 20 -- VTK's quadratic-triangle order) for P2, with the
displacement at every node as point data ``displacement`` (shape (n, 3),
z = 0, as ParaView expects) and the element-centroid Cauchy stress (tension
positive) as cell data ``sigma_xx``, ``sigma_xy``, ``sigma_yy``.  Periodic
solutions are written on the unfolded (non-periodic) mesh, so nodes on
opposite sides carry equal values.
"""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np

from .analytic import stress_from_gradient
from .mesh import is_periodic, unfolded, vertex_index

__all__ = ["to_meshio", "save"]


def _nodes_and_values(sol):
    """Output node coordinates (2, n), cells (nloc, nel) and dof indices
    (2, n) of the displacement at each node."""
    mesh, basis = sol.mesh, sol.basis
    periodic = is_periodic(mesh)
    geo = unfolded(mesh)
    nv = geo.nvertices
    p = geo.doflocs[:, :nv]  # MeshTri2.p also holds the edge midpoints
    if periodic:
        vdofs = np.empty((2, nv), dtype=np.int64)
        vdofs[:, :] = basis.nodal_dofs[:, vertex_index(mesh)]
    else:
        vdofs = basis.nodal_dofs
    if sol.problem.order == 1:
        return p, geo.t, vdofs, "triangle"
    # P2: one node per (unfolded) edge
    if type(geo).__name__ == "MeshTri2":
        mid = geo.doflocs[:, nv : nv + geo.facets.shape[1]]
    else:
        mid = p[:, geo.facets].mean(axis=1)
    if periodic:
        fmap = np.empty(geo.facets.shape[1], dtype=np.int64)
        fmap[geo.t2f] = mesh.t2f  # same elements, same local edges
        fdofs = basis.facet_dofs[:, fmap]
    else:
        fdofs = basis.facet_dofs
    cells = np.vstack([geo.t, nv + geo.t2f])
    return np.hstack([p, mid]), cells, np.hstack([vdofs, fdofs]), "triangle6"


def _centroid_stress(sol):
    """Cauchy stress at each element's reference centroid, (nel, 2, 2)."""
    b = sol.basis
    X = np.full((2, 1), 1.0 / 3.0)
    grad = np.zeros((2, 2, b.mesh.nelements))
    for j in range(b.Nbfun):
        g = b.elem.gbasis(b.mapping, X, j)[0].grad[..., 0]
        grad += sol.dofs[b.element_dofs[j]] * g
    return stress_from_gradient(np.moveaxis(grad, -1, 0), sol.K, sol.G)


def to_meshio(sol):
    """Convert a :class:`~continuum.problems.Solution` to ``meshio.Mesh``.

    Parameters
    ----------
    sol : Solution
        A solution of one of the :mod:`continuum.problems`.

    Returns
    -------
    meshio.Mesh
        Nodes (z = 0), cells, point data ``displacement`` and cell data ``sigma_xx``,
        ``sigma_xy``, ``sigma_yy`` (module docstring).
    """
    x, cells, dofs, kind = _nodes_and_values(sol)
    u = sol.dofs[dofs].T  # (n, 2)
    s = _centroid_stress(sol)
    zeros = np.zeros((x.shape[1], 1))
    return meshio.Mesh(
        points=np.hstack([x.T, zeros]),
        cells=[(kind, np.ascontiguousarray(cells.T))],
        point_data={"displacement": np.hstack([u, zeros])},
        cell_data={"sigma_xx": [s[:, 0, 0]], "sigma_xy": [s[:, 0, 1]], "sigma_yy": [s[:, 1, 1]]},
    )


def save(sol, path) -> None:
    """Write ``sol`` to ``path``; the format follows the suffix.

    Parameters
    ----------
    sol : Solution
        A solution of one of the :mod:`continuum.problems`.
    path : str or path-like
        ``.vtu``, ``.xdmf``/``.xmf`` (inline XML data; meshio needs h5py for it) or
        anything else meshio knows.
    """
    path = Path(path)
    m = to_meshio(sol)
    if path.suffix.lower() in (".xdmf", ".xmf"):
        # inline XML data; meshio's XDMF writer still imports h5py
        try:
            meshio.xdmf.write(path, m, data_format="XML")
        except ModuleNotFoundError as err:
            raise ModuleNotFoundError("writing XDMF with meshio needs h5py (not installed); use .vtu") from err
    else:
        meshio.write(path, m)

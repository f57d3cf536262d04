"""Meshes for the continuum twin, graded toward the load.

* :func:`disk_mesh` / :func:`annulus_mesh`: concentric rings of nodes
  (radially graded, one node exactly at the origin for the disk),
  triangulated by Delaunay.  The outer ring lies on the circle, so the
  polygon's vertices are on the true boundary; :func:`curved` then moves the
  boundary edge midpoints onto the circle (isoparametric P2 geometry), without
  which the chord/arc gap (O(h^2)) would cap P2 at second order.
* :func:`periodic_box_mesh`: a crossed ("union jack") tensor grid, locally
  refined around the origin, made periodic with ``MeshTri1DG.periodic``.

Local element size (length) in the rings is
``h(r) = max(min_size, mesh_size * (r/R)**grading)``.
"""

from __future__ import annotations

import logging

import numpy as np
from scipy.spatial import Delaunay
from skfem import MeshTri, MeshTri1DG, MeshTri2

from . import _checks

__all__ = ["disk_mesh", "annulus_mesh", "curved", "periodic_box_mesh", "size_function"]


def size_function(mesh_size: float, radius: float, grading: float, min_size: float):
    """Return ``h(r) = max(min_size, mesh_size * (r/radius)**grading)``."""

    def h(r):
        return np.maximum(min_size, mesh_size * (np.asarray(r) / radius) ** grading)

    return h


def _ring_radii(h, r_in: float, r_out: float) -> np.ndarray:
    """Radii from ``r_out`` down to ``r_in`` spaced by about ``h(r)*sqrt(3)/2``
    (the row height of equilateral triangles), exactly hitting both ends."""
    s = np.linspace(r_in, r_out, 4001)
    # number of rows between r and r_out: integral of dr / (h sqrt(3)/2)
    dens = 1.0 / (h(s) * np.sqrt(3.0) / 2.0)
    cum = np.concatenate([[0.0], np.cumsum(0.5 * (dens[1:] + dens[:-1]) * np.diff(s))])
    n = max(1, int(round(cum[-1])))
    return np.interp(np.linspace(cum[-1], 0.0, n + 1), cum, s)


def _ring_points(radii: np.ndarray, h) -> np.ndarray:
    """Nodes on each ring, spaced by about h(r), rings rotated alternately."""
    counts = np.maximum(6, np.round(2 * np.pi * radii / h(radii))).astype(int)
    ring = np.repeat(np.arange(len(radii)), counts)
    start = np.concatenate([[0], np.cumsum(counts)[:-1]])
    k = np.arange(counts.sum()) - start[ring]
    theta = 2 * np.pi * (k + 0.5 * (ring % 2)) / counts[ring]
    return np.c_[radii[ring] * np.cos(theta), radii[ring] * np.sin(theta)]


def _defaults(radius, mesh_size, grading, min_size):
    R = _checks.positive("radius", radius)
    h = R / 10.0 if mesh_size is None else _checks.positive("mesh_size", mesh_size)
    g = _checks.real("grading", grading)
    if not 0.0 <= g <= 1.0:
        raise ValueError(f"grading must be in [0, 1], got {grading!r}")
    hmin = h / 5.0 if min_size is None else _checks.positive("min_size", min_size)
    return R, h, g, min(hmin, h)


def disk_mesh(
    radius: float, mesh_size: float | None = None, grading: float = 1.0, min_size: float | None = None
) -> MeshTri:
    """Triangulated disk centred at the origin, with a node at the origin.

    Parameters
    ----------
    radius : float
        Disk radius R (length).
    mesh_size : float, optional
        Element size at the boundary (length); default ``R/10``.
    grading : float
        Exponent in ``h(r) = mesh_size (r/R)**grading``: 0 is uniform,
        1 makes the size proportional to the distance from the centre.
    min_size : float, optional
        Element size near the centre; default ``mesh_size/5``.

    Returns
    -------
    skfem.MeshTri
        Straight-sided P1 mesh; node 0 is the origin, boundary nodes lie on
        the circle.
    """
    R, hb, g, hmin = _defaults(radius, mesh_size, grading, min_size)
    h = size_function(hb, R, g, hmin)
    radii = _ring_radii(h, 0.0, R)[:-1]  # the last "ring" is the origin
    pts = np.vstack([[0.0, 0.0], _ring_points(radii, h)])
    return _triangulate(pts)


def annulus_mesh(
    radius: float,
    inner_radius: float,
    mesh_size: float | None = None,
    grading: float = 1.0,
    min_size: float | None = None,
) -> MeshTri:
    """Triangulated annulus ``inner_radius <= r <= radius``.

    Parameters as :func:`disk_mesh`; the grading refines toward the hole.
    """
    R, hb, g, hmin = _defaults(radius, mesh_size, grading, min_size)
    a = _checks.positive("inner_radius", inner_radius)
    if not a < R:
        raise ValueError(f"inner_radius must be < radius, got {a} >= {R}")
    h = size_function(hb, R, g, hmin)
    radii = _ring_radii(h, a, R)
    pts = _ring_points(radii, h)
    m = _triangulate(pts)
    # Delaunay fills the (convex) hole: drop triangles with all nodes on it.
    on_hole = np.isclose(np.hypot(*m.p), a, rtol=1e-12, atol=0.0)
    keep = ~np.all(on_hole[m.t], axis=0)
    return MeshTri(m.p, np.ascontiguousarray(m.t[:, keep]))


def _triangulate(pts: np.ndarray) -> MeshTri:
    tri = Delaunay(pts)
    t = tri.simplices.T.astype(np.int64)
    p = pts.T
    # Co-circular ring nodes may give (near) zero-area slivers on the hull.
    x = p[:, t]
    area = 0.5 * ((x[0, 1] - x[0, 0]) * (x[1, 2] - x[1, 0]) - (x[0, 2] - x[0, 0]) * (x[1, 1] - x[1, 0]))
    scale = np.max(np.abs(p)) ** 2
    t = t[:, np.abs(area) > 1e-12 * scale]
    return MeshTri(np.ascontiguousarray(p), np.ascontiguousarray(t))


def curved(mesh: MeshTri, circles=((0.0, 0.0, None),)) -> MeshTri2:
    """Quadratic (isoparametric) copy of ``mesh`` whose boundary edge
    midpoints are moved radially onto circles.

    Parameters
    ----------
    mesh : skfem.MeshTri
    circles : sequence of (cx, cy, radius)
        Boundary facets whose two vertices lie on a circle (relative
        tolerance 1e-9) get their midpoint projected onto it; ``radius=None``
        means the largest vertex distance from the centre.
    """
    m2 = MeshTri2.from_mesh(mesh)
    facets = mesh.boundary_facets()
    doflocs = m2.doflocs.copy()
    mid = mesh.nvertices + facets  # MeshTri2 stores midpoints after vertices
    for cx, cy, rad in circles:
        c = np.array([[cx], [cy]])
        dist = np.linalg.norm(mesh.p - c, axis=0)
        rad = dist.max() if rad is None else rad
        on = np.all(np.isclose(dist[mesh.facets[:, facets]], rad, rtol=1e-9), axis=0)
        d = doflocs[:, mid[on]] - c
        doflocs[:, mid[on]] = c + rad * d / np.linalg.norm(d, axis=0)
    return MeshTri2(doflocs, m2.t)


def _crossed_grid(x: np.ndarray, y: np.ndarray) -> MeshTri:
    """Tensor grid with every cell split into four triangles at its centre,
    so the mesh is mirror symmetric about both axes through the centre."""
    nx, ny = len(x), len(y)
    X, Y = np.meshgrid(x, y, indexing="ij")
    corners = np.c_[X.ravel(), Y.ravel()]
    xc, yc = 0.5 * (x[1:] + x[:-1]), 0.5 * (y[1:] + y[:-1])
    XC, YC = np.meshgrid(xc, yc, indexing="ij")
    centres = np.c_[XC.ravel(), YC.ravel()]
    i, j = np.meshgrid(np.arange(nx - 1), np.arange(ny - 1), indexing="ij")
    i, j = i.ravel(), j.ravel()
    n00, n10 = i * ny + j, (i + 1) * ny + j
    n01, n11 = i * ny + j + 1, (i + 1) * ny + j + 1
    c = nx * ny + i * (ny - 1) + j
    t = np.hstack(
        [np.vstack([n00, n10, c]), np.vstack([n10, n11, c]), np.vstack([n11, n01, c]), np.vstack([n01, n00, c])]
    )
    return MeshTri(np.ascontiguousarray(np.vstack([corners, centres]).T), np.ascontiguousarray(t))


def periodic_box_mesh(box, mesh_size: float | None = None, levels: int = 4, refine_radius: float = 6.0) -> MeshTri1DG:
    """Periodic rectangle ``[-Lx/2, Lx/2] x [-Ly/2, Ly/2]`` refined toward the
    origin (a node).

    Parameters
    ----------
    box : (Lx, Ly)
        Side lengths (length).
    mesh_size : float, optional
        Grid spacing away from the load; default ``min(box)/16``.
    levels : int
        Number of local refinements around the origin; each halves the
        element size within ``refine_radius`` current element sizes.
    refine_radius : float
        Radius of each refined patch in units of its element size.

    Returns
    -------
    skfem.MeshTri1DG
        Periodic in both directions; :func:`unfolded` gives the underlying
        non-periodic mesh (same elements) and :func:`vertex_index` the
        periodic vertex of each of its vertices.
    """
    L = _checks.vector2("box", box)
    if not np.all(L > 0):
        raise ValueError(f"box must have positive sides, got {box!r}")
    h = L.min() / 16 if mesh_size is None else _checks.positive("mesh_size", mesh_size)
    # an even number of cells puts a grid node at the origin
    n = 2 * np.maximum(1, np.round(L / (2 * h))).astype(int)
    m = _crossed_grid(np.linspace(-L[0] / 2, L[0] / 2, n[0] + 1), np.linspace(-L[1] / 2, L[1] / 2, n[1] + 1))
    hl = L / n
    for _ in range(int(levels)):
        hl = hl / 2
        centroid = m.p[:, m.t].mean(axis=1)
        near = np.linalg.norm(centroid, axis=0) < refine_radius * hl.max()
        if not near.any():
            break
        m = m.refined(np.nonzero(near)[0])
    return _make_periodic(m, L)


def _make_periodic(m: MeshTri, L: np.ndarray) -> MeshTri1DG:
    """Identify nodes on the max sides with their partners on the min sides
    (matching by the other coordinate) and return the periodic mesh."""
    p = m.p
    partner = np.arange(p.shape[1])
    tol = 1e-9 * L.max()
    for d in (0, 1):
        o = 1 - d
        lo = np.nonzero(np.abs(p[d] + L[d] / 2) < tol)[0]
        hi = np.nonzero(np.abs(p[d] - L[d] / 2) < tol)[0]
        lo, hi = lo[np.argsort(p[o, lo])], hi[np.argsort(p[o, hi])]
        if len(lo) != len(hi) or np.any(np.abs(p[o, lo] - p[o, hi]) > tol):
            raise ValueError("opposite sides of the box are not matched; reduce levels or refine_radius")
        partner[hi] = lo
    partner = partner[partner]  # corner (max, max) -> (min, min)
    ix = np.nonzero(partner != np.arange(p.shape[1]))[0]
    # skfem logs a warning about copying its DG dof locations to C order for
    # every mesh of > 1000 vertices (harmless, and printed on stderr unasked)
    log = logging.getLogger("skfem.mesh.mesh")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        return MeshTri1DG.periodic(m, ix, partner[ix])
    finally:
        log.setLevel(level)


def is_periodic(mesh) -> bool:
    """Whether ``mesh`` identifies opposite sides (a :func:`periodic_box_mesh`)."""
    return isinstance(mesh, MeshTri1DG)


def unfolded(mesh):
    """The non-periodic mesh underneath a periodic one (same elements); ``mesh`` itself otherwise."""
    # scikit-fem keeps the unfolded mesh of MeshTri1DG.periodic() in a private attribute
    return mesh._orig if is_periodic(mesh) else mesh


def vertex_index(mesh) -> np.ndarray:
    """Periodic vertex of each vertex of :func:`unfolded` ``(mesh)``, shape ``(nvertices,)``."""
    return mesh._ix if is_periodic(mesh) else np.arange(mesh.nvertices)

"""Vectorised point evaluation of finite-element fields.

skfem's ``Basis.probes`` relies on ``Mesh.element_finder``, which quadratic
(``MeshTri2``) and periodic (``MeshTri1DG``) meshes do not provide.  Here a
k-d tree over element centroids proposes candidate elements, a vectorised
Newton iteration inverts each candidate's (affine or isoparametric)
reference map, and the first candidate containing the point wins.  The
resulting sparse operators evaluate the FE function and its gradient
*exactly* at the points (no projection or smoothing).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from scipy.spatial import cKDTree

__all__ = ["PointOperators", "PointLocator"]


@dataclass(frozen=True, eq=False)
class PointOperators:
    """Sparse evaluation operators for a fixed set of ``M`` points.

    Attributes
    ----------
    value : scipy.sparse.csr_matrix, shape (2 M, N)
        ``(value @ x).reshape(M, 2)`` is the displacement at the points.
    gradient : scipy.sparse.csr_matrix, shape (4 M, N)
        ``(gradient @ x).reshape(M, 2, 2)[m, i, k]`` is ``d u_i / d x_k``.
    cells : ndarray of int, shape (M,)
        Element containing each point.
    """

    value: csr_matrix
    gradient: csr_matrix
    cells: np.ndarray


class PointLocator:
    """Locate points in a triangular mesh and build evaluation operators.

    Parameters
    ----------
    basis : skfem.CellBasis
        Vector basis (``ElementVector`` of a Lagrange element) on ``mesh``.
    geometry : tuple (nodes, elem), optional
        ``nodes`` with shape (2, nloc, nelems) are the geometric nodes of each
        element in the order of the scalar element ``elem`` (P1 or P2) that
        defines the reference map.  Default: taken from ``basis.mesh``.
    """

    def __init__(self, basis, geometry=None):
        self.basis = basis
        if geometry is None:
            mesh = basis.mesh
            geometry = (mesh.doflocs[:, mesh.dofs.element_dofs], mesh.elem())
        self.nodes, self.gelem = geometry
        self._nloc = self.nodes.shape[1]
        self.nelems = self.nodes.shape[2]
        self._tree = cKDTree(self.nodes[:, :3].mean(axis=1).T)
        # only elements whose edge midpoints are displaced need Newton
        self._curved = np.zeros(self.nelems, dtype=bool)
        if self._nloc == 6:
            v = self.nodes[:, :3]
            mids = 0.5 * (v + v[:, [1, 2, 0]])  # skfem P2 edge order 01,12,20
            dev = np.abs(self.nodes[:, 3:] - mids).max(axis=(0, 1))
            scale = np.abs(v).max() + 1.0
            self._curved = dev > 1e-13 * scale

    def _affine(self, x: np.ndarray, cells: np.ndarray) -> np.ndarray:
        """Reference coordinates of x (2, n) for the straight triangle
        through each cell's three vertices."""
        v = self.nodes[:, :3, cells]
        e1, e2, r = v[:, 1] - v[:, 0], v[:, 2] - v[:, 0], x - v[:, 0]
        det = e1[0] * e2[1] - e1[1] * e2[0]
        return np.array([r[0] * e2[1] - r[1] * e2[0], e1[0] * r[1] - e1[1] * r[0]]) / det

    def _reference(self, x: np.ndarray, cells: np.ndarray, iters: int = 20):
        """Reference coordinates of x (2, n) in cells: exact for affine
        geometry, Newton's method for isoparametric (P2) elements."""
        X = self._affine(x, cells)
        if self._nloc == 3:
            return X
        G = self.nodes[:, :, cells]  # (2, nloc, n)
        with np.errstate(all="ignore"):
            for _ in range(iters):
                F = np.zeros_like(x)
                J = np.zeros((2, 2, x.shape[1]))  # dx_d / dX_k
                for j in range(self._nloc):
                    phi, dphi = self.gelem.lbasis(X, j)
                    F += G[:, j] * phi
                    J += G[:, j][:, None] * dphi[None]
                det = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
                r = x - F
                dX = np.array([J[1, 1] * r[0] - J[0, 1] * r[1], -J[1, 0] * r[0] + J[0, 0] * r[1]]) / det
                X = X + dX
                if not np.any(np.abs(dX) > 1e-14):
                    break
        return X

    @staticmethod
    def _violation(X: np.ndarray) -> np.ndarray:
        """How far outside the reference triangle (0 inside, inf if NaN)."""
        v = -np.minimum(np.minimum(X[0], X[1]), 1.0 - X[0] - X[1])
        return np.where(np.isfinite(v), np.maximum(v, 0.0), np.inf)

    def locate(self, points: np.ndarray, tol: float = 1e-9, snap: float = 1e-2):
        """Return the element index and reference coordinates of each point.

        Parameters
        ----------
        points : ndarray, shape (M, 2)
        tol : float
            Points whose barycentric coordinates are >= -tol are inside.
        snap : float
            Points outside every element by at most ``snap`` in barycentric
            coordinates (about ``snap`` element sizes) are assigned to the
            nearest element, whose polynomial is extrapolated.  This covers
            the sliver between a curved boundary and its P2 approximation.

        Returns
        -------
        cells : ndarray of int, shape (M,)
        X : ndarray, shape (2, M)
            Reference coordinates in the element.

        Raises
        ------
        ValueError
            If a point lies outside the mesh.
        """
        M = points.shape[0]
        cells = np.full(M, -1)
        X = np.zeros((2, M))
        best = np.full(M, np.inf)  # smallest violation seen so far
        todo = np.arange(M)
        for k in (8, 40, 200):
            k = min(k, self.nelems)
            cand = self._tree.query(points[todo], k)[1].reshape(len(todo), k)
            xs = np.repeat(points[todo], k, axis=0).T
            cflat = cand.ravel()
            Xc = self._affine(xs, cflat)
            viol = self._violation(Xc)
            if self._curved.any():
                # Newton only in curved elements where the straight triangle
                # is nearly a match
                near = (viol < 0.25) & self._curved[cflat]
                Xc[:, near] = self._reference(xs[:, near], cflat[near])
                viol[near] = self._violation(Xc[:, near])
            viol = viol.reshape(len(todo), k)
            first = viol.argmin(axis=1)
            v = viol[np.arange(len(todo)), first]
            better = v < best[todo]
            idx = (np.arange(len(todo)) * k + first)[better]
            sel = todo[better]
            best[sel] = v[better]
            cells[sel] = cflat[idx]
            X[:, sel] = Xc[:, idx]
            todo = todo[best[todo] > tol]
            if len(todo) == 0 or k == self.nelems:
                break
        bad = best > snap
        if bad.any():
            i = np.nonzero(bad)[0]
            raise ValueError(f"points outside the domain: {len(i)} of {M}, e.g. {points[i[0]].tolist()}")
        # round-off inside the element: clip; snapped points: extrapolate
        inside = best <= tol
        X[:, inside] = np.clip(X[:, inside], 0.0, 1.0)
        return cells, X

    def operators(self, points: np.ndarray) -> PointOperators:
        """Sparse value and gradient operators at ``points`` (M, 2)."""
        cells, X = self.locate(points)
        b = self.basis
        M, N = points.shape[0], b.N
        Xr = X[:, :, None]
        vals, grads = [], []
        for j in range(b.Nbfun):
            f = b.elem.gbasis(b.mapping, Xr, j, tind=cells)[0]
            vals.append(np.asarray(f)[..., 0])  # values, (2, M)
            grads.append(f.grad[..., 0])  # (2, 2, M)
        vals = np.array(vals)  # (nb, 2, M)
        grads = np.array(grads)  # (nb, 2, 2, M)
        cols = b.element_dofs[:, cells]  # (nb, M)
        m = np.arange(M)
        rows_v = 2 * m[None, None, :] + np.arange(2)[None, :, None]
        cols_v = np.broadcast_to(cols[:, None, :], vals.shape)
        value = csr_matrix(
            (vals.ravel(), (np.broadcast_to(rows_v, vals.shape).ravel(), cols_v.ravel())), shape=(2 * M, N)
        )
        rows_g = 4 * m[None, None, None, :] + 2 * np.arange(2)[None, :, None, None] + np.arange(2)[None, None, :, None]
        cols_g = np.broadcast_to(cols[:, None, None, :], grads.shape)
        gradient = csr_matrix(
            (grads.ravel(), (np.broadcast_to(rows_g, grads.shape).ravel(), cols_g.ravel())), shape=(4 * M, N)
        )
        return PointOperators(value, gradient, cells)

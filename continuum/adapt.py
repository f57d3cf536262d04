"""Adaptive refinement of the point-load disk by an error estimator.

The indicator of an element T is the edge-residual (traction jump) part of
the standard residual estimator,

    eta_T^2 = sum over interior edges E of T of  (h_E / 2) |[sigma n]|_E^2 ,

(the element residual h_T^2 |div sigma_h|^2 vanishes for P1 and is omitted
for P2, where it is dominated by the jumps near the load).  A Dirac load has
infinite energy, and the energy indicators of the rings of elements around
it do not shrink under refinement, so marking by them refines only the
load.  The error targeted here is the L2 error away from the load, so the
indicator is the L2-type one, ``h_T^2 eta_T^2`` (residual estimator of the
L2 error, as from a duality argument).  The elements with the largest
indicators that together carry a fraction ``theta`` of the total (Dörfler
marking) are refined (red-green-blue, skfem), new
boundary vertices are snapped to the circle, and the problem is solved
again.
"""

from __future__ import annotations

import numpy as np
from skfem import Functional, InteriorFacetBasis, MeshTri
from skfem.helpers import sym_grad

from . import _checks
from .mesh import disk_mesh
from .problems import PointLoadProblem

__all__ = ["traction_jump_indicator", "adaptive_point_load"]


def traction_jump_indicator(sol) -> np.ndarray:
    """Squared error indicators ``eta_T^2`` per element, shape (nelems,)
    (units of energy per thickness: force^2/modulus)."""
    basis = sol.basis
    mesh = basis.mesh
    lam, mu = sol.K - sol.G, sol.G
    fb = [InteriorFacetBasis(mesh, basis.elem, side=i, intorder=2 * sol.problem.order) for i in (0, 1)]
    w = {f"u{i}": fb[i].interpolate(sol.dofs) for i in (0, 1)}

    def sigma(u):
        e = sym_grad(u)
        return lam * (e[0, 0] + e[1, 1]) * np.eye(2)[:, :, None, None] + 2.0 * mu * e

    @Functional
    def jump(w):
        s = sigma(w["u0"]) - sigma(w["u1"])
        t = np.einsum("ij...,j...->i...", s, w.n)
        return w.h * (t[0] ** 2 + t[1] ** 2)

    eta_e = jump.elemental(fb[0], **w)
    per_facet = np.zeros(mesh.facets.shape[1])
    np.add.at(per_facet, fb[0].find, eta_e)
    return 0.5 * per_facet[mesh.t2f].sum(axis=0)


def _straight(mesh) -> MeshTri:
    """The P1 (vertex) mesh underneath a possibly quadratic mesh."""
    nv = mesh.nvertices
    return MeshTri(np.ascontiguousarray(mesh.doflocs[:, :nv]), mesh.t)


def adaptive_point_load(
    K,
    G,
    radius,
    force,
    mesh_size=None,
    order=2,
    smear=None,
    grading=1.0,
    min_size=None,
    solver="auto",
    steps=3,
    theta=0.5,
):
    """Solve, estimate, refine ``steps`` times; return the last Solution.

    Starts from :func:`continuum.mesh.disk_mesh` with the given sizes (a
    coarse ``mesh_size`` and ``grading=0`` let the estimator find the
    grading itself).  ``solution.problem`` is a :class:`PointLoadProblem`
    on the final mesh and can be reused for other (K, G, force).

    Parameters
    ----------
    K, G, radius, force, mesh_size, order, smear, grading, min_size, solver :
        As :func:`continuum.point_load`; the size arguments give the starting mesh.
    steps : int
        Refinement steps (default 3): ``steps + 1`` solves.
    theta : float
        Dörfler fraction in ``[0, 1)`` (default 0.5): the elements with the
        largest indicators that together carry this fraction are refined.

    Returns
    -------
    Solution
        The solution on the last mesh.
    """
    R = _checks.positive("radius", radius)
    theta = _checks.real("adaptive_theta", theta)
    if not 0.0 <= theta < 1.0:
        raise ValueError(f"adaptive_theta must be in [0, 1), got {theta!r}")
    h = R / 10 if mesh_size is None else _checks.positive("mesh_size", mesh_size)
    mesh = disk_mesh(R, h, grading, h / 5 if min_size is None else min_size)
    for step in range(steps + 1):
        prob = PointLoadProblem(R, order=order, smear=smear, solver=solver, mesh=mesh)
        sol = prob.solve(K, G, force)
        if step == steps:
            return sol
        m = prob.mesh
        x = m.doflocs[:, m.t[:3]]
        area = 0.5 * np.abs((x[0, 1] - x[0, 0]) * (x[1, 2] - x[1, 0]) - (x[0, 2] - x[0, 0]) * (x[1, 1] - x[1, 0]))
        eta = area * traction_jump_indicator(sol)  # h_T^2 ~ area
        # Doerfler (bulk) marking: the largest indicators carrying a
        # fraction theta of the total
        order_ = np.argsort(eta)[::-1]
        n = np.searchsorted(np.cumsum(eta[order_]), theta * eta.sum()) + 1
        marked = order_[:n]
        mesh = _straight(prob.mesh).refined(marked)
        bnd = mesh.boundary_nodes()
        p = mesh.p.copy()
        p[:, bnd] *= R / np.hypot(*p[:, bnd])
        mesh = MeshTri(p, mesh.t)

"""The three continuum twins and their reusable (cached) problem objects.

Each ``*Problem`` object builds the mesh, the basis and the two
modulus-free stiffness parts once (see :mod:`continuum.elasticity`).  Linear
elasticity makes every further solve cheap:

* ``A(K, G) = G * A(K/G, 1)``, so for a fixed ratio ``K/G`` the solution for
  a unit load is computed once and the displacement for ``(K, G, force)`` is
  ``(unit solutions @ force) / G`` (for the inflation, with a prescribed
  displacement, it does not depend on ``G`` at all);
* the unit solutions are kept per ``K/G`` in a small LRU cache
  (``ratio_cache`` entries), so repeating a ratio costs a vector scaling;
* point-evaluation operators are cached per point set, so evaluating many
  solutions at the same points (e.g. the grain positions) is a sparse
  mat-vec.

The functions :func:`continuum.point_load`, :func:`continuum.inflation` and
:func:`continuum.periodic_point_load` (:mod:`continuum.api`) keep these
objects in an LRU cache keyed by geometry and discretisation.

Sign convention: stresses are Cauchy stresses, tension positive
(``sigma = lambda tr(eps) I + 2 mu eps``, ``lambda = K - G``, ``mu = G``),
the same sign as the project's energy-convention virial stress, which is
negative in compression.
"""

from __future__ import annotations

import hashlib
import time
from collections import OrderedDict
from dataclasses import dataclass, replace

import numpy as np
from scipy.sparse import bmat, csr_matrix
from skfem import MeshTri2

from . import _checks, io
from .analytic import stress_from_gradient
from .elasticity import (
    assemble_parts,
    gaussian_load,
    rigid_body_modes,
    uniform_load,
    vector_basis,
)
from .evaluate import PointLocator, PointOperators
from .mesh import annulus_mesh, curved, disk_mesh, periodic_box_mesh, unfolded
from .solve import DIRECT_LIMIT, SolverInfo, solve_spd

__all__ = ["Solution", "PointLoadProblem", "InflationProblem", "PeriodicPointLoadProblem"]


@dataclass(frozen=True, eq=False)
class Solution:
    """A finite-element displacement field and how it was obtained.

    Attributes
    ----------
    problem : PointLoadProblem, InflationProblem or PeriodicPointLoadProblem
        The (reusable) problem that produced it.
    K, G : float
        2D bulk and shear moduli (force/length).
    dofs : ndarray, shape (N,)
        Displacement degrees of freedom (length), interleaved x, y.
    info : SolverInfo
        Degrees of freedom, solver, iterations and wall times.
    """

    problem: object
    K: float
    G: float
    dofs: np.ndarray
    info: SolverInfo

    @property
    def mesh(self):
        """The skfem mesh (``MeshTri2`` for order 2 on curved domains)."""
        return self.problem.mesh

    @property
    def basis(self):
        """The skfem vector basis of the displacement."""
        return self.problem.basis

    @property
    def ndofs(self) -> int:
        return self.info.ndofs

    def displacement(self, points) -> np.ndarray:
        """Displacement (length) at ``points``.

        Exact evaluation of the FE function.  Raises ``ValueError`` for
        points outside the domain (periodic problems wrap them instead).

        Parameters
        ----------
        points : array_like, shape (M, 2)
            Evaluation points (length).

        Returns
        -------
        ndarray, shape (M, 2)
            Displacement (length).
        """
        ops = self.problem.point_operators(points)
        return (ops.value @ self.dofs).reshape(-1, 2)

    def gradient(self, points) -> np.ndarray:
        """Displacement gradient ``[m, i, k] = d u_i / d x_k``.

        Parameters
        ----------
        points : array_like, shape (M, 2)
            Evaluation points (length).

        Returns
        -------
        ndarray, shape (M, 2, 2)
            Gradient (dimensionless).
        """
        ops = self.problem.point_operators(points)
        return (ops.gradient @ self.dofs).reshape(-1, 2, 2)

    def strain(self, points) -> np.ndarray:
        """Small strain ``sym(grad u)`` at ``points``.

        Parameters
        ----------
        points : array_like, shape (M, 2)
            Evaluation points (length).

        Returns
        -------
        ndarray, shape (M, 2, 2)
            Strain (dimensionless).
        """
        g = self.gradient(points)
        return 0.5 * (g + np.swapaxes(g, 1, 2))

    def stress(self, points) -> np.ndarray:
        """Cauchy stress (force/length) at ``points``.

        ``sigma = (K - G) tr(eps) I + 2 G eps``, tension positive: the
        project's energy convention (virial stress negative in compression).
        The FE stress is discontinuous across elements; a point on an
        element edge takes the value of one adjacent element.

        Parameters
        ----------
        points : array_like, shape (M, 2)
            Evaluation points (length).

        Returns
        -------
        ndarray, shape (M, 2, 2)
            Stress (force/length).
        """
        return stress_from_gradient(self.gradient(points), self.K, self.G)

    def to_meshio(self):
        """The solution as a ``meshio.Mesh`` (see :func:`continuum.io.to_meshio`).

        Returns
        -------
        meshio.Mesh
            Nodes, cells, displacement and element stress.
        """
        return io.to_meshio(self)

    def save(self, path) -> None:
        """Write the solution with meshio (``.vtu``, ``.xdmf``, ...).

        Parameters
        ----------
        path : str or path-like
            Output file; its suffix chooses the format (:func:`continuum.io.save`).
        """
        io.save(self, path)


class _Problem:
    """Shared machinery: basis, split stiffness, Dirichlet dofs, solves at
    fixed K/G cached, point operators cached."""

    ratio_cache = 32
    points_cache = 8

    def _setup(self, mesh, order, fixed, solver, locator_geometry=None):
        self.mesh = mesh
        self.order = order
        self.solver = solver
        self.basis = vector_basis(mesh, order)
        self.parts = assemble_parts(self.basis)
        self.locator = PointLocator(self.basis, locator_geometry)
        N = self.basis.N
        # ``fixed``: Dirichlet dofs, as an array or a function of the basis
        fixed = fixed(self.basis) if callable(fixed) else fixed
        self.fixed = np.asarray(fixed, dtype=np.int64)
        self.free = np.setdiff1d(np.arange(N), self.fixed)
        I, D = self.free, self.fixed
        self._div_II = self.parts.div_div[I][:, I]
        self._eps_II = self.parts.eps_eps[I][:, I]
        self._div_ID = self.parts.div_div[I][:, D]
        self._eps_ID = self.parts.eps_eps[I][:, D]
        self._units: OrderedDict = OrderedDict()
        self._ops: OrderedDict = OrderedDict()
        self.setup_seconds = 0.0
        self._setup_charged = False

    @property
    def ndofs(self) -> int:
        """Total number of displacement degrees of freedom."""
        return int(self.basis.N)

    def _assembly_charge(self) -> float:
        """Setup time, charged to the first solve only."""
        if self._setup_charged:
            return 0.0
        self._setup_charged = True
        return self.setup_seconds

    def _matrix(self, ratio):
        """Free-free stiffness at G = 1, K = ratio."""
        return ((ratio - 1.0) * self._div_II + self._eps_II).tocsr()

    def _unit(self, ratio: float):
        """Unit solutions at G = 1 for this K/G, cached (LRU)."""
        if ratio in self._units:
            self._units.move_to_end(ratio)
            return self._units[ratio], None
        X, info = self._compute_unit(ratio)
        self._units[ratio] = X
        if len(self._units) > self.ratio_cache:
            self._units.popitem(last=False)
        return X, info

    def _info(self, info, t_start):
        if info is None:  # rescaled from the cache
            return SolverInfo("cached", self.ndofs, len(self.free), 0, 0.0, time.perf_counter() - t_start, 0.0)
        return replace(info, ndofs=self.ndofs, nfree=len(self.free), assembly_seconds=self._assembly_charge())

    def _check_points(self, p: np.ndarray) -> np.ndarray:
        return p

    def point_operators(self, points) -> PointOperators:
        """Sparse value/gradient operators at ``points`` (M, 2), cached by
        the points' bytes (LRU of ``points_cache`` entries)."""
        p = _checks.points("points", points)
        key = hashlib.sha1(p.tobytes()).hexdigest() + str(p.shape)
        if key in self._ops:
            self._ops.move_to_end(key)
            return self._ops[key]
        ops = self.locator.operators(self._check_points(p))
        self._ops[key] = ops
        if len(self._ops) > self.points_cache:
            self._ops.popitem(last=False)
        return ops


def _rtol_check(name, r, lo=None, hi=None):
    rr = np.hypot(r[:, 0], r[:, 1])
    bad = np.zeros(len(rr), dtype=bool)
    if hi is not None:
        bad |= rr > hi * (1 + 1e-9)
    if lo is not None:
        bad |= rr < lo * (1 - 1e-9)
    if bad.any():
        i = np.nonzero(bad)[0][0]
        raise ValueError(f"{name}: {bad.sum()} point(s) outside the domain, e.g. {r[i].tolist()} (|x| = {rr[i]:.6g})")


class PointLoadProblem(_Problem):
    """Clamped disk (``u = 0`` at ``r = radius``) with a point force at the
    centre, set up once for many (K, G, force).

    Parameters
    ----------
    radius : float
        Disk radius R (length).
    mesh_size : float, optional
        Element size at the boundary (length); default ``R/10``.
    order : {1, 2}
        Lagrange order; order 2 uses isoparametric boundary elements.
    smear : float, optional
        If given, the load is a Gaussian body force whose Cartesian
        components have standard deviation ``smear`` (length), normalised so
        that its integral over the disk is exactly ``force``.  Default: an
        exact Dirac load (point evaluation of the basis at the centre node).
    grading : float
        Size exponent, ``h(r) = max(min_size, mesh_size (r/R)**grading)``.
    min_size : float, optional
        Element size at the centre; default ``mesh_size/5`` (and at most
        ``smear/3`` for a smeared load).
    solver : {"auto", "direct", "amg"}
        See :func:`continuum.solve.solve_spd`.
    mesh : skfem mesh, optional
        Use this mesh (centred disk, node at the origin) instead of building
        one; ``mesh_size``, ``grading`` and ``min_size`` are then ignored.
    """

    def __init__(
        self, radius, mesh_size=None, order=2, smear=None, grading=1.0, min_size=None, solver="auto", mesh=None
    ):
        t_init = time.perf_counter()
        self.radius = _checks.positive("radius", radius)
        order = _checks.order(order)
        self.smear = None if smear is None else _checks.positive("smear", smear)
        if mesh is None:
            h = self.radius / 10 if mesh_size is None else mesh_size
            h = _checks.positive("mesh_size", h)
            if min_size is None:
                min_size = h / 5
                if self.smear is not None:
                    min_size = min(min_size, self.smear / 3)
            mesh = disk_mesh(self.radius, h, grading, min_size)
        if order == 2 and not isinstance(mesh, MeshTri2):
            mesh = curved(mesh, ((0.0, 0.0, self.radius),))
        self._setup(mesh, order, lambda b: b.get_dofs().all(), solver)
        if self.smear is None:
            self.load = self.locator.operators(np.zeros((1, 2))).value.toarray().T
        else:
            frac = -np.expm1(-0.5 * (self.radius / self.smear) ** 2)
            self.load = gaussian_load(self.basis, self.smear, frac)
        self.setup_seconds = time.perf_counter() - t_init

    def _compute_unit(self, ratio):
        X = np.zeros((self.ndofs, 2))
        X[self.free], info = solve_spd(
            self._matrix(ratio), self.load[self.free], self.solver, rigid_body_modes(self.basis)[self.free]
        )
        return X, info

    def _check_points(self, p):
        _rtol_check("points", p, hi=self.radius)
        return p

    def solve(self, K, G, force) -> Solution:
        """Displacement for moduli ``K``, ``G`` and point ``force`` (2,).

        Units: force per unit thickness, moduli force/length, displacement
        length.  Repeated ratios ``K/G`` reuse a cached solve.

        Parameters
        ----------
        K, G : float
            2D bulk and shear moduli (force/length), both > 0.
        force : array_like, shape (2,)
            Point force per unit thickness at the centre.

        Returns
        -------
        Solution
            The FE displacement with its solver information.
        """
        t0 = time.perf_counter()
        K, G = _checks.moduli(K, G)
        F = _checks.vector2("force", force)
        U, info = self._unit(K / G)
        return Solution(self, K, G, U @ F / G, self._info(info, t0))


class InflationProblem(_Problem):
    """Clamped annulus ``inner_radius <= r <= radius`` whose hole boundary is
    displaced radially (the Lamé problem; twin of inflating one grain).

    Parameters
    ----------
    radius : float
        Outer radius (length); ``u = 0`` on the circle ``r = radius``.
    inner_radius : float
        Hole radius (length), ``< radius``.
    mesh_size : float, optional
        Element size at the outer boundary (length); default ``radius/10``.
    order : {1, 2}
        Lagrange order; order 2 uses isoparametric boundary elements.
    grading : float
        Size exponent, as for :class:`PointLoadProblem` (refining toward the hole).
    min_size : float, optional
        Element size at the hole; default ``mesh_size/5``.
    solver : {"auto", "direct", "amg"}
        See :func:`continuum.solve.solve_spd`.
    """

    def __init__(self, radius, inner_radius, mesh_size=None, order=2, grading=1.0, min_size=None, solver="auto"):
        t_init = time.perf_counter()
        self.radius = _checks.positive("radius", radius)
        self.inner_radius = _checks.positive("inner_radius", inner_radius)
        if not self.inner_radius < self.radius:
            raise ValueError(f"inner_radius must be < radius, got {inner_radius!r} >= {radius!r}")
        order = _checks.order(order)
        h = self.radius / 10 if mesh_size is None else mesh_size
        h = _checks.positive("mesh_size", h)
        mesh = annulus_mesh(self.radius, self.inner_radius, h, grading, h / 5 if min_size is None else min_size)
        if order == 2:
            mesh = curved(mesh, ((0.0, 0.0, self.radius), (0.0, 0.0, self.inner_radius)))
        self._setup(mesh, order, lambda b: b.get_dofs().all(), solver)
        r = np.hypot(*self.basis.doflocs)
        bnd = self.fixed
        self._inner = bnd[np.isclose(r[bnd], self.inner_radius, rtol=1e-9)]
        # unit radial displacement on the hole, zero on the outer circle
        x = self.basis.doflocs
        comp = np.zeros(self.ndofs, dtype=int)
        comp[self.basis.nodal_dofs[1]] = 1
        if self.basis.facet_dofs.size:
            comp[self.basis.facet_dofs[1]] = 1
        self._uD = np.zeros(self.ndofs)
        i = self._inner
        self._uD[i] = x[comp[i], i] / r[i]
        self.setup_seconds = time.perf_counter() - t_init

    def _compute_unit(self, ratio):
        D = self.fixed
        b = -(((ratio - 1.0) * self._div_ID + self._eps_ID) @ self._uD[D])
        X = self._uD.copy()
        X[self.free], info = solve_spd(self._matrix(ratio), b, self.solver, rigid_body_modes(self.basis)[self.free])
        return X, info

    def _check_points(self, p):
        _rtol_check("points", p, lo=self.inner_radius, hi=self.radius)
        return p

    def solve(self, K, G, inner_displacement) -> Solution:
        """Displacement for moduli K, G and hole displacement.

        The displacement depends on K/G only.

        Parameters
        ----------
        K, G : float
            2D bulk and shear moduli (force/length), both > 0.
        inner_displacement : float
            Radial displacement of the hole boundary (length, > 0 inflates).

        Returns
        -------
        Solution
            The FE displacement with its solver information.
        """
        t0 = time.perf_counter()
        K, G = _checks.moduli(K, G)
        U0 = _checks.real("inner_displacement", inner_displacement)
        U, info = self._unit(K / G)
        return Solution(self, K, G, U0 * U, self._info(info, t0))


class PeriodicPointLoadProblem(_Problem):
    """Periodic rectangle with a point force at the origin balanced by a
    uniform body force ``-force/(Lx Ly)``; the mean displacement is zero.

    Parameters
    ----------
    box : (Lx, Ly)
        Periodic cell ``[-Lx/2, Lx/2] x [-Ly/2, Ly/2]`` (length).
    mesh_size : float, optional
        Element size away from the load; default ``min(box)/16``.
    order : {1, 2}
    levels, refine_radius :
        Local refinement toward the load, see
        :func:`continuum.mesh.periodic_box_mesh`.
    smear : float, optional
        Gaussian load of standard deviation ``smear`` instead of a Dirac load
        (normalised over the plane; keep ``smear`` well below the box).
    solver : {"auto", "direct", "amg"}
        Direct solves use a Lagrange multiplier for the mean; AMG-CG solves
        the singular (consistent) system and removes the mean afterwards.
    """

    def __init__(self, box, mesh_size=None, order=2, levels=4, refine_radius=6.0, smear=None, solver="auto"):
        t_init = time.perf_counter()
        self.box = _checks.vector2("box", box)
        if not np.all(self.box > 0):
            raise ValueError(f"box must have positive sides, got {box!r}")
        order = _checks.order(order)
        self.smear = None if smear is None else _checks.positive("smear", smear)
        mesh = periodic_box_mesh(self.box, mesh_size, levels, refine_radius)
        orig = unfolded(mesh)
        geometry = (orig.p[:, orig.t], orig.elem())
        self._setup(mesh, order, [], solver, geometry)
        self.area = float(np.prod(self.box))
        self._mean = uniform_load(self.basis)  # (N, 2)
        if self.smear is None:
            point = self.locator.operators(np.zeros((1, 2))).value.toarray().T
        else:
            point = gaussian_load(self.basis, self.smear, 1.0)
        # the body force balances the point force: zero net load
        self.load = point - self._mean / self.area
        self.setup_seconds = time.perf_counter() - t_init

    def _compute_unit(self, ratio):
        A = self._matrix(ratio)
        method = self.solver
        if method == "auto":
            method = "direct" if A.shape[0] <= DIRECT_LIMIT else "amg"
        if method == "direct":
            C = csr_matrix(self._mean.T)
            S = bmat([[A, C.T], [C, None]]).tocsr()
            rhs = np.vstack([self.load, np.zeros((2, 2))])
            X, info = solve_spd(S, rhs, "direct")
            X = X[: self.ndofs]
        else:
            X, info = solve_spd(A, self.load, "amg", rigid_body_modes(self.basis, rotation=False), singular=True)
            # remove the mean: a constant field has all x (y) dofs equal
            m = self._mean.T @ X / self.area  # (2, 2)
            B = rigid_body_modes(self.basis, rotation=False)
            X = X - B @ m
        return X, info

    def _check_points(self, p):
        # periodic: wrap into [-L/2, L/2)
        L = self.box
        return (p + L / 2) % L - L / 2

    def solve(self, K, G, force) -> Solution:
        """Displacement for moduli K, G and point force (2,).

        Parameters
        ----------
        K, G : float
            2D bulk and shear moduli (force/length), both > 0.
        force : array_like, shape (2,)
            Point force per unit thickness at the origin (balanced by the uniform body force).

        Returns
        -------
        Solution
            The FE displacement (zero mean) with its solver information.
        """
        t0 = time.perf_counter()
        K, G = _checks.moduli(K, G)
        F = _checks.vector2("force", force)
        U, info = self._unit(K / G)
        return Solution(self, K, G, U @ F / G, self._info(info, t0))

"""The continuum twins as functions: one call, one solution.

:func:`point_load`, :func:`inflation` and :func:`periodic_point_load` keep
the problem objects of :mod:`continuum.problems` in a
:func:`functools.lru_cache` keyed by the geometry and discretisation
arguments, so calling them repeatedly with the same geometry re-uses the
mesh, the basis, the stiffness parts and the unit solutions. A fit over many
``(K, G)`` should therefore either call :func:`point_load` in a loop or hold
one :class:`~continuum.problems.PointLoadProblem` and call its ``solve``.
``point_load(..., adaptive=k)`` runs :func:`continuum.adapt.adaptive_point_load`
instead (adaptive meshes depend on ``K/G`` and are not cached).
"""

from __future__ import annotations

import functools

import numpy as np

from . import _checks
from .adapt import adaptive_point_load
from .problems import (
    InflationProblem,
    PeriodicPointLoadProblem,
    PointLoadProblem,
    Solution,
)

__all__ = ["point_load", "inflation", "periodic_point_load"]


@functools.lru_cache(maxsize=8)
def _point_load_problem(*args):
    return PointLoadProblem(*args)


@functools.lru_cache(maxsize=8)
def _inflation_problem(*args):
    return InflationProblem(*args)


@functools.lru_cache(maxsize=4)
def _periodic_problem(*args):
    return PeriodicPointLoadProblem(*args)


def _key(x):
    """Hashable, validated-later version of an argument."""
    try:
        hash(x)
        return x
    except TypeError:
        return tuple(np.asarray(x, dtype=float).ravel().tolist())


def point_load(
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
    adaptive=0,
    adaptive_theta=0.5,
) -> Solution:
    """Clamped disk with a point force at its centre.

    Parameters
    ----------
    K, G : float
        2D bulk and shear moduli (force/length), both > 0 (``K - G`` may be
        negative).
    radius : float
        Disk radius R (length); ``u = 0`` at ``r = R``.
    force : array_like, shape (2,)
        Force per unit thickness on the material at the origin.
    mesh_size, order, smear, grading, min_size, solver :
        See :class:`PointLoadProblem`.  The defaults (P2, ``mesh_size = R/10``,
        ``grading = 1``, ``min_size = mesh_size/5``) resolve the field away
        from the load and the rim to a small relative L2 error.
        (measured: validation/benchmarks/RESULTS.md, section 'Continuum: accuracy of the point_load defaults')
    adaptive : int
        Number of adaptive refinement steps driven by the (L2-weighted)
        traction-jump error estimator (:mod:`continuum.adapt`), starting
        from the mesh given by the size arguments; 0 (default) disables
        adaptivity.  Adaptive meshes depend on K/G and are not cached.
    adaptive_theta : float
        Dörfler fraction: refine the elements carrying this fraction of the
        estimated error.

    Returns
    -------
    Solution
        ``.displacement(points)``, ``.stress(points)`` (Cauchy, tension
        positive), ``.mesh``, ``.info``, ``.to_meshio()``, ``.save(path)``.
        ``.problem`` can be reused for other (K, G, force).
    """
    K, G = _checks.moduli(K, G)
    F = _checks.vector2("force", force)
    solver = _checks.solver(solver)
    adaptive = _checks.count("adaptive", adaptive)
    if adaptive:
        return adaptive_point_load(
            K, G, radius, F, mesh_size, order, smear, grading, min_size, solver, int(adaptive), adaptive_theta
        )
    prob = _point_load_problem(
        _key(radius), _key(mesh_size), _key(order), _key(smear), _key(grading), _key(min_size), solver
    )
    return prob.solve(K, G, F)


def inflation(
    K,
    G,
    radius,
    inner_radius,
    inner_displacement=None,
    mesh_size=None,
    order=2,
    grading=1.0,
    min_size=None,
    solver="auto",
) -> Solution:
    """Clamped disk with an expanding hole: the Lamé problem.

    Parameters
    ----------
    K, G : float
        2D bulk and shear moduli (force/length), both > 0.
    radius : float
        Outer radius R (length), where ``u = 0``.
    inner_radius : float
        Hole radius a < R (length), the inflated grain.
    inner_displacement : float, optional
        Prescribed radial displacement of the hole boundary (length,
        positive outward); default ``0.01 * inner_radius``.
    mesh_size, order, grading, min_size, solver :
        See :class:`InflationProblem`.

    Returns
    -------
    Solution
    """
    K, G = _checks.moduli(K, G)
    solver = _checks.solver(solver)
    a = _checks.positive("inner_radius", inner_radius)
    U = 0.01 * a if inner_displacement is None else _checks.real("inner_displacement", inner_displacement)
    prob = _inflation_problem(
        _key(radius), _key(inner_radius), _key(mesh_size), _key(order), _key(grading), _key(min_size), solver
    )
    return prob.solve(K, G, U)


def periodic_point_load(
    K, G, box, force, mesh_size=None, order=2, levels=4, refine_radius=6.0, smear=None, solver="auto"
) -> Solution:
    """Periodic rectangle with a point force at the origin balanced by a
    uniform body force; zero mean displacement.

    Parameters
    ----------
    K, G : float
        2D bulk and shear moduli (force/length), both > 0.
    box : (Lx, Ly)
        Periodic cell ``[-Lx/2, Lx/2] x [-Ly/2, Ly/2]`` (length).
    force : array_like, shape (2,)
        Point force per unit thickness at the origin; a body force
        ``-force/(Lx Ly)`` acts everywhere.
    mesh_size, order, levels, refine_radius, smear, solver :
        See :class:`PeriodicPointLoadProblem`.

    Returns
    -------
    Solution
        Points given to ``.displacement``/``.stress`` are wrapped into the
        cell.
    """
    K, G = _checks.moduli(K, G)
    F = _checks.vector2("force", force)
    solver = _checks.solver(solver)
    prob = _periodic_problem(
        _key(box), _key(mesh_size), _key(order), _key(levels), _key(refine_radius), _key(smear), solver
    )
    return prob.solve(K, G, F)

"""Continuum twin: 2D isotropic linear elasticity with scikit-fem.

Finite-element solutions of the clamped disk with a point force
(:func:`point_load`), the inflated hole (:func:`inflation`, the Lamé
problem) and the periodic cell with a balanced point force
(:func:`periodic_point_load`), with exact solutions in
:mod:`continuum.analytic` and meshio export in :mod:`continuum.io`.

Conventions: 2D bulk modulus ``K`` and shear modulus ``G`` (force/length),
Lamé ``lambda = K - G``, ``mu = G``; forces per unit thickness; stresses are
Cauchy stresses, tension positive (the project's energy convention, in which
the virial stress is negative in compression).  This package never imports
``granresp``.
"""

from . import analytic
from .api import inflation, periodic_point_load, point_load
from .problems import (
    InflationProblem,
    PeriodicPointLoadProblem,
    PointLoadProblem,
    Solution,
)
from .solve import SolverInfo

__all__ = [
    "analytic",
    "point_load",
    "inflation",
    "periodic_point_load",
    "PointLoadProblem",
    "InflationProblem",
    "PeriodicPointLoadProblem",
    "Solution",
    "SolverInfo",
]

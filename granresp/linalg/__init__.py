"""Linear algebra of a packing: the dynamical matrix, its linear systems, solvers and conditioning.

:func:`dynamical_matrix` (paper Eq. 1, with or without the prestress term),
:func:`linear_system` (rattlers and held particles removed, factorised or
AMG-preconditioned once for every load), the solver objects
(:class:`DirectSolver`, :class:`AMGSolver`) and the spectral diagnostics
(:func:`stability`).
"""

from . import conditioning, hessian, solvers, system
from .conditioning import *  # noqa: F403
from .hessian import *  # noqa: F403
from .solvers import *  # noqa: F403
from .system import *  # noqa: F403

__all__ = [*hessian.__all__, *system.__all__, *solvers.__all__, *conditioning.__all__]

"""Linear algebra of a packing: the dynamical matrix, its linear systems, solvers and conditioning.

:func:`dynamical_matrix` (paper Eq. 1, with or without the prestress term),
:func:`linear_system` (rattlers and held particles removed, factorised or
AMG-preconditioned once for every load), the solver objects
(:class:`DirectSolver`, :class:`AMGSolver`) and the spectral diagnostics
(:func:`stability`).
"""

from .conditioning import (
    DENSE_MAX_DOF,
    ShearUnstableWarning,
    Spectrum,
    StabilityReport,
    extended_precision_moduli,
    extended_precision_residual,
    spectrum,
    stability,
)
from .hessian import (
    STRAIN_BASIS,
    born_matrix,
    contact_blocks,
    dof_index,
    dynamical_matrix,
    strain_coupling,
)
from .solvers import (
    AUTO_DIRECT_MAX_DOF,
    AMGSolver,
    DirectSolver,
    SolverInfo,
    make_solver,
    nested_dissection,
    unstressed_part,
)
from .system import BALANCE_THRESHOLD, LinearSystem, check_packing, linear_system

__all__ = [
    "STRAIN_BASIS",
    "contact_blocks",
    "dynamical_matrix",
    "strain_coupling",
    "born_matrix",
    "dof_index",
    "LinearSystem",
    "linear_system",
    "check_packing",
    "BALANCE_THRESHOLD",
    "SolverInfo",
    "DirectSolver",
    "AMGSolver",
    "make_solver",
    "AUTO_DIRECT_MAX_DOF",
    "nested_dissection",
    "unstressed_part",
    "Spectrum",
    "StabilityReport",
    "spectrum",
    "stability",
    "ShearUnstableWarning",
    "extended_precision_moduli",
    "extended_precision_residual",
    "DENSE_MAX_DOF",
]

"""Coarse-graining of contact forces and displacements into continuum fields (Goldhirsch & Goldenberg 2002).

:func:`coarse_grain` evaluates the stress, its response and the displacement
and density fields on points or a grid with the kernels of :mod:`.kernels`.
"""

from .fields import DEFAULT_ORDER, Fields, coarse_grain, ensemble_average, fields_around
from .kernels import KERNELS, Kernel, make_kernel, periodic_pairs, wrap_into_cell

__all__ = [
    "Fields",
    "coarse_grain",
    "fields_around",
    "ensemble_average",
    "DEFAULT_ORDER",
    "Kernel",
    "make_kernel",
    "KERNELS",
    "periodic_pairs",
    "wrap_into_cell",
]

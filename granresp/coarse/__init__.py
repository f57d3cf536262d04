"""Coarse-graining of contact forces and displacements into continuum fields (Goldhirsch & Goldenberg 2002).

:func:`coarse_grain` evaluates the stress, its response and the displacement
and density fields on points or a grid with the kernels of :mod:`.kernels`.
"""

from . import fields, kernels
from .fields import *  # noqa: F403
from .kernels import *  # noqa: F403

__all__ = [*fields.__all__, *kernels.__all__]

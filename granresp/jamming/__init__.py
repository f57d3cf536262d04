"""Jammed packings at a target pressure: the protocol and its minimisers.

:func:`jam`, :func:`jam_series` and :func:`decompress` compress random
configurations to a target pressure at fixed or relaxing cell and balance
them to the float64 floor with FIRE, L-BFGS and a bordered Newton method
(:mod:`.minimize`).
"""

from .minimize import EnthalpyState, fire, free_rattlers, lbfgs, newton
from .protocol import BOX_MODES, decompress, jam, jam_series, ladder, make_radii

__all__ = ['jam', 'jam_series', 'decompress', 'ladder', 'make_radii', 'BOX_MODES', 'EnthalpyState', 'fire', 'lbfgs', 'newton', 'free_rattlers']

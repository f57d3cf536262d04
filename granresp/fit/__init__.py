"""Fits of the discrete response to its continuum twin: K and G from the point and inflation loads.

:func:`fit_moduli` (point force) and :func:`fit_inflation` (an inflated
grain) average coarse-grained fields over realisations and fit the
finite-element solutions of :mod:`continuum` to them; :mod:`.common` holds
what the two share (annulus, weights, clamp and twin geometry, bootstrap).
"""

from .inflation import InflationFit, fit_inflation
from .point import PointFit, fit_moduli

__all__ = ["PointFit", "fit_moduli", "InflationFit", "fit_inflation"]

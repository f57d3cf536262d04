"""Hertz's law for disks, the paper's: ``f = (4/3) E* sqrt(R*) delta^(3/2)``.

``R* = R_i R_j / (R_i + R_j)``, ``epsilon = E*`` (the effective Young modulus);
``V = (8/15) E* sqrt(R*) delta^(5/2)``, ``k = 2 E* sqrt(R*) delta^(1/2)``. Pressures and
moduli in ``E* <R>`` (``<R>`` the mean radius): the paper's "units of the elastic
constants and characteristic radius of the balls" (Ellenbroek et al., PRL 97, 258001 (2006)).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba.extending import register_jitable

from .base import Parameter
from .power import PowerLaw

__all__ = ["Hertz"]


@register_jitable
def pair_constant(ri, rj, params):
    return params[1] * np.sqrt(ri * rj / (ri + rj))


@register_jitable
def pair(delta, c, params):
    sd = np.sqrt(delta)  # zero at delta = 0: the kernels' contract
    return (4.0 / 3.0) * c * (delta * sd), (8.0 / 15.0) * c * (delta * delta * sd), 2.0 * c * sd


@dataclass(frozen=True)
class Hertz(PowerLaw):
    """Hertz's law ``f = (4/3) E* sqrt(R*) delta^(3/2)`` (module docstring); ``epsilon = E*``."""

    alpha: float = 2.5
    epsilon: float = 1.0

    name = "hertz"
    summary = "Hertz, f = (4/3) E* sqrt(R*) delta^3/2 (the paper's law)"
    parameters = (
        Parameter("alpha", 2.5, "energy exponent (5/2 by definition)", fixed=True),
        Parameter("epsilon", 1.0, "E*, the effective Young modulus (energy / length^3)", lo=0.0),
    )
    stress_label = "E* <R>"
    force_label = "E* <R> <d>"
    pair = pair
    pair_constant = pair_constant

    def pressure_unit(self, mean_radius):
        return self.epsilon * mean_radius

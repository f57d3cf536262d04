"""A power law in the absolute overlap: ``V = eps/alpha delta^alpha``.

``alpha = 2``, ``eps = k = 1`` is the van Hecke lab's harmonic law (jambashbulk).
Pressures in ``eps <d>^(alpha-2)``.
"""

from __future__ import annotations

from dataclasses import dataclass

from numba.extending import register_jitable

from .base import Parameter
from .power import PowerLaw

__all__ = ["Overlap"]


@register_jitable
def pair_constant(ri, rj, params):
    return 0.0


@register_jitable
def pair(delta, c, params):
    if delta <= 0.0:  # delta^(alpha-2) is infinite at 0 for alpha < 2
        return 0.0, 0.0, 0.0
    alpha, eps = params[0], params[1]
    return eps * delta ** (alpha - 1.0), eps / alpha * delta**alpha, eps * (alpha - 1.0) * delta ** (alpha - 2.0)


@dataclass(frozen=True)
class Overlap(PowerLaw):
    """``V = eps/alpha delta^alpha`` on the absolute overlap (module docstring)."""

    alpha: float = 2.0
    epsilon: float = 1.0

    name = "overlap"
    summary = "V = eps/alpha delta^alpha on the absolute overlap (jambashbulk's, alpha = 2)"
    parameters = (
        Parameter("alpha", 2.0, "energy exponent (2: harmonic springs of stiffness eps)", lo=1.0),
        Parameter("epsilon", 1.0, "stiffness scale eps", lo=0.0),
    )
    stress_label = "eps <d>^(alpha-2)"
    force_label = "eps <d>^(alpha-1)"
    pair = pair
    pair_constant = pair_constant

    def pressure_unit(self, mean_radius):
        return self.epsilon * (2.0 * mean_radius) ** (self.alpha - 2.0)

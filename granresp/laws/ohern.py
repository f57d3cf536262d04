"""O'Hern et al.'s law (PRE 68, 011306 (2003)), the jamming community's and jax-md's.

``V = eps/alpha (1 - r/s)^alpha = eps/alpha (delta/s)^alpha`` for ``r < s = R_i + R_j``;
``alpha = 5/2`` Hertz-like, ``alpha = 2`` harmonic. Pressures in ``eps / <d>^2``.
"""

from __future__ import annotations

from dataclasses import dataclass

from numba.extending import register_jitable

from .base import Parameter
from .power import PowerLaw

__all__ = ["OHern"]


@register_jitable
def pair_constant(ri, rj, params):
    return ri + rj


@register_jitable
def pair(delta, c, params):
    if delta <= 0.0:  # t^(alpha-2) is infinite at t = 0 for alpha < 2
        return 0.0, 0.0, 0.0
    alpha, eps = params[0], params[1]
    s = c
    t = delta / s
    return eps / s * t ** (alpha - 1.0), eps / alpha * t**alpha, eps * (alpha - 1.0) / s**2 * t ** (alpha - 2.0)


@dataclass(frozen=True)
class OHern(PowerLaw):
    """``V = eps/alpha (1 - r/s)^alpha``, ``s = R_i + R_j`` (module docstring)."""

    alpha: float = 2.5
    epsilon: float = 1.0

    name = "ohern"
    summary = "O'Hern et al. 2003, V = eps/alpha (1 - r/s)^alpha (jax-md's)"
    parameters = (
        Parameter("alpha", 2.5, "energy exponent (5/2 Hertz-like, 2 harmonic)", lo=1.0),
        Parameter("epsilon", 1.0, "energy scale eps", lo=0.0),
    )
    stress_label = "eps / <d>^2"
    force_label = "eps / <d>"
    pair = pair
    pair_constant = pair_constant

    def pressure_unit(self, mean_radius):
        return self.epsilon / (2.0 * mean_radius) ** 2

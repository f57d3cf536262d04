"""Contact laws: pair energy, force and stiffness as vectorised functions of overlap.

Every law is a frozen dataclass with three methods of the overlap
``delta = R_i + R_j - r`` (> 0 in contact) and the two radii::

    energy(delta, ri, rj)     V               (energy)
    force(delta, ri, rj)      f = -V'(r)      (> 0: repulsive)
    stiffness(delta, ri, rj)  k =  V''(r)     (> 0)

and a ``pressure_unit(mean_radius)`` giving the natural unit in which reduced
pressures are quoted. A new law (e.g. the paper's outlook asks for
non-power-law contacts) is a new dataclass with these methods, registered in
``LAWS``; nothing else in the package needs to change.

Conventions (:mod:`granresp.conventions`): ``"ohern"`` V = eps/alpha (delta/s)^alpha with
s = R_i + R_j; ``"overlap"`` V = eps/alpha delta^alpha (absolute overlap);
``"hertz"`` f = (4/3) E* sqrt(R*) delta^{3/2}, R* = R_i R_j / (R_i + R_j),
eps = E*.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["OHern", "Overlap", "Hertz", "LAWS", "make_law"]


def _pos(delta):
    # Energy, force and stiffness vanish out of contact; clip so that
    # fractional powers of negative overlaps never produce NaN.
    return np.maximum(np.asarray(delta, dtype=float), 0.0)


@dataclass(frozen=True)
class OHern:
    """O'Hern et al. (2003) law ``V = eps/alpha (1 - r/s)^alpha``, ``s = R_i + R_j``.

    Reduced pressures are in ``eps / <d>^2`` (``<d>`` the mean diameter).
    """

    alpha: float = 2.5
    epsilon: float = 1.0
    name = "ohern"

    def energy(self, delta, ri, rj):
        s = ri + rj
        return self.epsilon / self.alpha * (_pos(delta) / s) ** self.alpha

    def force(self, delta, ri, rj):
        s = ri + rj
        return self.epsilon / s * (_pos(delta) / s) ** (self.alpha - 1.0)

    def stiffness(self, delta, ri, rj):
        s = ri + rj
        return self.epsilon * (self.alpha - 1.0) / s**2 * (_pos(delta) / s) ** (self.alpha - 2.0)

    def pressure_unit(self, mean_radius):
        return self.epsilon / (2.0 * mean_radius) ** 2


@dataclass(frozen=True)
class Overlap:
    """Power law on the absolute overlap ``V = eps/alpha delta^alpha``.

    ``alpha = 2``, ``eps = 1`` is the van Hecke lab's harmonic law (jambashbulk).
    Reduced pressures are in ``eps <d>^(alpha-2)``.
    """

    alpha: float = 2.0
    epsilon: float = 1.0
    name = "overlap"

    def energy(self, delta, ri, rj):
        return self.epsilon / self.alpha * _pos(delta) ** self.alpha

    def force(self, delta, ri, rj):
        return self.epsilon * _pos(delta) ** (self.alpha - 1.0)

    def stiffness(self, delta, ri, rj):
        return self.epsilon * (self.alpha - 1.0) * _pos(delta) ** (self.alpha - 2.0)

    def pressure_unit(self, mean_radius):
        return self.epsilon * (2.0 * mean_radius) ** (self.alpha - 2.0)


@dataclass(frozen=True)
class Hertz:
    """Hertz law ``f = (4/3) E* sqrt(R*) delta^{3/2}`` (the paper's), ``eps = E*``.

    Reduced pressures are in ``E* <R>`` (``<R>`` the mean radius), the paper's
    "units of the elastic constants and characteristic radius of the balls".
    ``alpha`` is fixed at 5/2 (the energy exponent).
    """

    alpha: float = 2.5
    epsilon: float = 1.0
    name = "hertz"

    def __post_init__(self):
        if self.alpha != 2.5:
            raise ValueError(f"law 'hertz' has alpha = 2.5 by definition, got alpha={self.alpha}")

    def _c(self, ri, rj):
        return self.epsilon * np.sqrt(ri * rj / (ri + rj))

    def energy(self, delta, ri, rj):
        return (8.0 / 15.0) * self._c(ri, rj) * _pos(delta) ** 2.5

    def force(self, delta, ri, rj):
        return (4.0 / 3.0) * self._c(ri, rj) * _pos(delta) ** 1.5

    def stiffness(self, delta, ri, rj):
        return 2.0 * self._c(ri, rj) * np.sqrt(_pos(delta))

    def pressure_unit(self, mean_radius):
        return self.epsilon * mean_radius


LAWS = {"ohern": OHern, "overlap": Overlap, "hertz": Hertz}


def make_law(name: str, alpha: float | None = None, epsilon: float = 1.0):
    """Build a contact law by name (``"ohern"``, ``"overlap"``, ``"hertz"``).

    ``alpha=None`` takes the law's default (2.5 for ohern and hertz, 2 for overlap).
    """
    try:
        cls = LAWS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown contact law {name!r}; known laws: {sorted(LAWS)}") from None
    if alpha is None:
        alpha = cls.alpha
    try:
        alpha = float(alpha)
    except (TypeError, ValueError):
        raise ValueError(f"contact law exponent alpha must be a number > 1, got {alpha!r}") from None
    try:
        epsilon = float(epsilon)
    except (TypeError, ValueError):
        raise ValueError(f"contact law epsilon must be a number > 0, got {epsilon!r}") from None
    if not np.isfinite(alpha) or alpha <= 1.0:
        raise ValueError(f"contact law exponent alpha must be finite and > 1, got {alpha}")
    if not np.isfinite(epsilon) or epsilon <= 0.0:
        raise ValueError(f"contact law epsilon must be finite and > 0, got {epsilon}")
    return cls(alpha=alpha, epsilon=epsilon)

"""Load cases: global strains (compression, pure and simple shear).

Each global load is a linear symmetric strain ``e`` applied affinely to cell
and positions, followed by non-affine relaxation. Amplitudes are chosen so
that the energy density of a load of amplitude ``gamma`` is
``(1/2) M gamma^2`` with ``M`` its modulus:

* ``Compression(gamma)``: ``e = -(gamma/2) I`` (area strain ``-gamma``), M = K.
* ``PureShear(gamma)``: ``e = diag(gamma/2, -gamma/2)``, M = G_pure.
* ``SimpleShear(gamma)``: ``e_xy = e_yx = gamma/2`` (``u_x = gamma y`` up to a
  rotation), M = G_simple.
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass

import numpy as np

__all__ = ["StrainLoad", "Compression", "PureShear", "SimpleShear"]


def _amplitude(gamma):
    if isinstance(gamma, (bool, np.bool_)) or not isinstance(gamma, (numbers.Real, np.floating, np.integer)):
        raise ValueError(f"strain amplitude gamma must be a real number, got {gamma!r}")
    g = float(gamma)
    if not np.isfinite(g):
        raise ValueError(f"strain amplitude gamma must be finite, got {gamma!r}")
    return g


@dataclass(frozen=True)
class StrainLoad:
    """A global affine strain; subclasses define :meth:`strain`."""

    gamma: float = 1e-6

    def __post_init__(self):
        object.__setattr__(self, "gamma", _amplitude(self.gamma))

    def strain(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError


@dataclass(frozen=True)
class Compression(StrainLoad):
    """Isotropic compression ``e = -(gamma/2) I``."""

    def strain(self):
        return -0.5 * self.gamma * np.eye(2)


@dataclass(frozen=True)
class PureShear(StrainLoad):
    """Pure shear ``e = diag(gamma/2, -gamma/2)``."""

    def strain(self):
        return np.diag([0.5 * self.gamma, -0.5 * self.gamma])


@dataclass(frozen=True)
class SimpleShear(StrainLoad):
    """Simple shear, symmetric part ``e_xy = gamma/2``."""

    def strain(self):
        return np.array([[0.0, 0.5 * self.gamma], [0.5 * self.gamma, 0.0]])

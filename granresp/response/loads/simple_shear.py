"""Simple shear, symmetric part ``e_xy = e_yx = gamma/2`` (``u_x = gamma y`` up to a rotation); modulus G_simple."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .strain import StrainLoad

__all__ = ["SimpleShear"]


@dataclass(frozen=True)
class SimpleShear(StrainLoad, kind="simple_shear"):
    """Simple shear, symmetric part ``e_xy = gamma/2``: energy density ``(1/2) G_simple gamma^2``.

    Parameters
    ----------
    gamma : float
        Strain amplitude (dimensionless; ``u_x = gamma y`` up to a rotation), default 1e-6.
    """

    def strain(self):
        return np.array([[0.0, 0.5 * self.gamma], [0.5 * self.gamma, 0.0]])

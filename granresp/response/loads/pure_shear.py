"""Pure shear ``e = diag(gamma/2, -gamma/2)``; its modulus is G_pure."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .strain import StrainLoad

__all__ = ["PureShear"]


@dataclass(frozen=True)
class PureShear(StrainLoad, kind="pure_shear"):
    """Pure shear ``e = diag(gamma/2, -gamma/2)``: energy density ``(1/2) G_pure gamma^2``.

    Parameters
    ----------
    gamma : float
        Strain amplitude (dimensionless), default 1e-6.
    """

    def strain(self):
        return np.diag([0.5 * self.gamma, -0.5 * self.gamma])

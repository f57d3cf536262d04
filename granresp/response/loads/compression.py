"""Isotropic compression ``e = -(gamma/2) I`` (area strain ``-gamma``); its modulus is K."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .strain import StrainLoad

__all__ = ["Compression"]


@dataclass(frozen=True)
class Compression(StrainLoad, kind="compression"):
    """Isotropic compression ``e = -(gamma/2) I``: energy density ``(1/2) K gamma^2``.

    Parameters
    ----------
    gamma : float
        Strain amplitude (dimensionless; the area strain is ``-gamma``), default 1e-6.
    """

    def strain(self):
        return -0.5 * self.gamma * np.eye(2)

"""What the power laws share: ``f ∝ delta^(alpha-1)`` inverts in closed form.

Not a law itself (no ``name``): :mod:`granresp.laws.hertz`, :mod:`~granresp.laws.ohern` and
:mod:`~granresp.laws.overlap` derive from :class:`PowerLaw`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .base import Law

__all__ = ["PowerLaw"]


@dataclass(frozen=True)
class PowerLaw(Law):
    """A law ``f = a(R_i, R_j) delta^(alpha-1)``: exact inverse and stiffness slope."""

    power_law: ClassVar[bool] = True

    def overlap_at_force(self, f, ri, rj) -> float:
        d1 = 1e-2 * float(ri)
        return d1 * (f / float(self.force(d1, ri, rj))) ** (1.0 / (self.alpha - 1.0))

    def stiffness_log_slope(self, delta, ri, rj):
        return np.abs(self.alpha - 2.0) / np.asarray(delta, float)

"""The inflation of one grain by ``dR`` (length), to linear order (Fig. 3 of Ellenbroek et al., PRL 2006).

Inflation raises the overlap of each of the grain's contacts by ``dR``, so it
acts as the forces ``k dR n`` pushing each neighbour away, and ``df = k (dR -
u_par)`` on those contacts. Its net force is zero: a periodic cell needs no
balancing. ``dR = 1`` (the default) gives the response per unit radius change.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ...core import checks
from ..boundary import Boundary
from .base import local_response
from .local import PARTICLE_RANGE, LocalLoad, boundary_field, clamp_radius_field

__all__ = ["Inflation"]


@dataclass(frozen=True)
class Inflation(LocalLoad, kind="inflation"):
    """Inflation of one grain by ``dR`` (length), to linear order.

    Parameters
    ----------
    particle : int, optional
        Inflated grain (default: the non-rattler nearest the cell centre).
    dR : float
        Radius change (length); ``dR = 1`` (the default) gives the response per unit radius change.
    boundary : Boundary or {"clamped", "periodic"}
        :class:`~granresp.response.boundary.Clamped` (default) or :class:`~granresp.response.boundary.Periodic`.
    clamp_radius : float, optional
        ``R_c`` (length); default ``0.45 x`` the smaller cell height.
    """

    particle: int | None = field(default=None, metadata={"range": PARTICLE_RANGE})
    dR: float = 1.0
    boundary: Boundary | str = boundary_field()
    clamp_radius: float | None = clamp_radius_field()

    def __post_init__(self):
        object.__setattr__(self, "dR", checks.real("dR", self.dR))
        super().__post_init__()

    def overlap_change(self, packing, site) -> np.ndarray:
        """The imposed overlap change per backbone contact (M,) (length): ``dR`` on the grain's contacts.

        Parameters
        ----------
        packing : Packing
            The packing loaded.
        site : Site
            The inflated grain (:meth:`resolve`).

        Returns
        -------
        (M,) float
            Overlap change per backbone contact (length).
        """
        c = packing.backbone
        return np.where((c.i == site.index) | (c.j == site.index), self.dR, 0.0)

    def right_hand_side(self, packing, system, site, prestress):
        c = packing.backbone
        # imposed overlap change -> force k dDelta n on j, -k dDelta n on i
        fn = (c.k * self.overlap_change(packing, site))[:, None] * c.n
        b = np.zeros((packing.n, 2))
        for a in range(2):
            b[:, a] = np.bincount(c.j, fn[:, a], packing.n) - np.bincount(c.i, fn[:, a], packing.n)
        return b[system.free].ravel()

    def response(self, packing, system, site, solution, info, prestress):
        return local_response(self, packing, system, solution, info, prestress, self.overlap_change(packing, site))

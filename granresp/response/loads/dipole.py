"""A force dipole on one bond (Lerner, DeGiuli, Düring & Wyart, Soft Matter 2014, arXiv:1312.2146).

The dipole acts on one backbone contact ``(i, j)`` with unit normal ``n`` from
``i`` to ``j``: the force ``-F n`` on ``i`` and ``+F n`` on ``j`` (``F > 0``
pushes the grains apart). Its net force is zero, so a periodic cell needs no
balancing force; a clamp is centred on the bond's midpoint. In continuum
elasticity the strain of a dipole decays as ``1/r^2``, so ``r^4 C(r)`` — ``C``
the mean square bond-length change at distance ``r``
(:mod:`granresp.response.correlation`) — is flat far from it; near jamming the
non-affine near field dominates out to a length ``l_c ~ dz^(-1/2)``, the peak
of ``r^4 C(r)``, which the prestress amplifies (compare ``prestress=False``).
"""

from __future__ import annotations

import numbers
from dataclasses import dataclass, field

import numpy as np

from ...core import checks
from ..boundary import Boundary
from ..geometry import contact_midpoints, default_contact
from .base import Site, local_response
from .local import LocalLoad, boundary_field, clamp_radius_field

__all__ = ["Dipole"]


@dataclass(frozen=True)
class Dipole(LocalLoad, kind="dipole"):
    """A force dipole on one bond: ``-F n`` on grain ``i``, ``+F n`` on grain ``j``.

    Parameters
    ----------
    contact : int, optional
        Index of the loaded bond in ``packing.backbone`` (default:
        :func:`~granresp.response.geometry.default_contact`, the bond whose midpoint is nearest the cell centre).
    magnitude : float
        ``F`` (force units). Positive pushes the two grains apart: ``-F n`` on
        ``i`` and ``+F n`` on ``j``, ``n`` the contact's unit normal from ``i``
        to ``j`` (``Contacts.n``). The net force is zero.
    boundary : Boundary or {"clamped", "periodic"}
        Clamped: non-rattlers farther than ``R_c`` from the bond's midpoint are
        held; periodic: the whole cell, no balancing force.
    clamp_radius : float, optional
        ``R_c`` (length), clamped only; default :func:`~granresp.response.boundary.default_clamp_radius`;
        must be below half the smaller cell height and above the distance from
        the midpoint to both grains (they must be free).

    Notes
    -----
    The response is linear in ``F``: ``magnitude = 1`` gives the response per
    unit force. ``df = -k u_par`` on every contact (no imposed overlap), so on
    the loaded bond ``df`` is the change of the contact force that resists the
    dipole.
    """

    contact: int | None = field(default=None, metadata={"range": (lambda v: v >= 0, "a backbone contact index >= 0")})
    magnitude: float = 1.0
    boundary: Boundary | str = boundary_field()
    clamp_radius: float | None = clamp_radius_field()

    def __post_init__(self):
        if self.contact is not None:
            c = self.contact
            if isinstance(c, (bool, np.bool_)) or not isinstance(c, (numbers.Integral, np.integer)):
                raise ValueError(f"contact must be an integer index into packing.backbone, got {c!r}")
            if c < 0:
                raise ValueError(f"contact must be >= 0 (an index into packing.backbone), got {int(c)}")
            object.__setattr__(self, "contact", int(c))
        object.__setattr__(self, "magnitude", checks.real("magnitude", self.magnitude))
        super().__post_init__()

    def resolve(self, packing) -> Site:
        """The loaded bond, its clamp about the bond's midpoint.

        Parameters
        ----------
        packing : Packing
            The packing loaded.

        Returns
        -------
        Site
            The bond's index in ``packing.backbone``, the clamp radius and the held particles.

        Raises
        ------
        ValueError
            The contact is out of range of ``packing.backbone``, the clamp
            radius reaches half the smaller cell height or does not contain
            both grains; :class:`~granresp.core.errors.UnstablePackingError`
            (a ``ValueError``) if the packing has no backbone contact.
        """
        checks.packing(packing)
        c = packing.backbone
        if self.contact is None:
            b = default_contact(packing)
        elif self.contact >= len(c):
            raise ValueError(
                f"contact {self.contact} is out of range: the packing has {len(c)} backbone contacts "
                "(contact indexes packing.backbone)"
            )
        else:
            b = self.contact
        rc = self.boundary.radius_for(packing)
        if rc is not None and not 0.5 * c.r[b] < rc:
            raise ValueError(
                f"clamp_radius {rc:.4g} must exceed half the length {0.5 * c.r[b]:.4g} of bond {b}: "
                "both grains of the dipole must be free"
            )
        return Site(index=b, held=self.boundary.held_about(packing, contact_midpoints(packing, c)[b], rc), radius=rc)

    def forces(self, packing, contact: int) -> np.ndarray:
        """The applied forces (N, 2), force units: ``-F n`` on ``i``, ``+F n`` on ``j`` of backbone ``contact``.

        Parameters
        ----------
        packing : Packing
            The packing loaded.
        contact : int
            Index into ``packing.backbone``.

        Returns
        -------
        (N, 2) float
            Forces (force).
        """
        c = packing.backbone
        b = np.zeros((packing.n, 2))
        b[c.i[contact]] -= self.magnitude * c.n[contact]
        b[c.j[contact]] += self.magnitude * c.n[contact]
        return b

    def right_hand_side(self, packing, system, site, prestress):
        # zero net force: the periodic system needs no balancing force (solve would remove a net one)
        return self.forces(packing, site.index)[system.free].ravel()

    def response(self, packing, system, site, solution, info, prestress):
        return local_response(self, packing, system, solution, info, prestress)

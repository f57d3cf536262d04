"""Global strains: an affine strain of cell and positions, then the non-affine relaxation.

Each global load is a linear symmetric strain ``e`` applied affinely to cell
and positions, followed by non-affine relaxation ``u_na = -H^+ Xi e``
(:func:`granresp.linalg.hessian.strain_coupling`). Amplitudes are chosen so
that the energy density of a load of amplitude ``gamma`` is
``(1/2) M gamma^2`` with ``M`` its modulus (the loads themselves:
:mod:`.compression`, :mod:`.pure_shear`, :mod:`.simple_shear`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ...core import checks
from ...linalg.hessian import strain_coupling
from ..quasistatic import Response, strain_vector
from .base import Load, Site, build_response

__all__ = ["StrainLoad"]


@dataclass(frozen=True)
class StrainLoad(Load):
    """A global affine strain of amplitude ``gamma`` (dimensionless); subclasses define :meth:`strain`.

    Parameters
    ----------
    gamma : float
        Strain amplitude (dimensionless), default 1e-6.
    """

    gamma: float = 1e-6

    def __post_init__(self):
        object.__setattr__(self, "gamma", checks.real("strain amplitude gamma", self.gamma))

    def strain(self) -> np.ndarray:  # pragma: no cover - abstract
        """The symmetric strain ``e`` (2, 2)."""
        raise NotImplementedError

    def resolve(self, packing) -> Site:
        return Site()

    def right_hand_side(self, packing, system, site, prestress):
        Xi = strain_coupling(packing.backbone, system.dof, prestress=prestress)
        return -(Xi @ strain_vector(self.strain()))

    def response(self, packing, system, site, solution, info, prestress) -> Response:
        """``u = e x + u_na`` on the free particles; ``du`` includes the affine part ``e d``.

        Parameters
        ----------
        packing : Packing
            The packing loaded.
        system : LinearSystem
            Its linear system.
        site : Site
            Unused (a global strain acts everywhere).
        solution : ndarray
            The solved non-affine displacements of the free degrees of freedom.
        info : SolverInfo
            What the solve did.
        prestress : bool
            Whether the system keeps the prestress term.

        Returns
        -------
        Response
            With ``strain`` set and ``u_nonaffine`` the relaxation alone.
        """
        e = self.strain()
        c = packing.backbone
        una = np.zeros((packing.n, 2))
        una[system.free] = solution.reshape(-1, 2)
        u = una.copy()
        u[system.free] += packing.positions[system.free] @ e.T
        du = c.d @ e.T + una[c.j] - una[c.i]
        return build_response(self, packing, u, una, du, info, prestress, strain=e)

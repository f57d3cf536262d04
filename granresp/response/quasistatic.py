"""The quasistatic linear response of a packing: :class:`Response` and its per-contact quantities.

The loads and :func:`~granresp.response.loads.respond` are in :mod:`granresp.response.loads`.

Per-contact conventions (:mod:`granresp.conventions`): ``du = u_j - u_i`` (minimum image,
including the affine part ``e d`` of a global strain), ``u_par = du . n``,
``u_perp = du . t`` with ``t`` = ``n`` rotated by +90 degrees,
``alpha = atan2(|u_perp|, u_par)`` in ``[0, pi]`` (pi: pure compression of
the bond, pi/2: sliding as in a floppy mode), ``df = -k u_par`` plus any
imposed overlap change (inflation).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.contacts import Contacts
from ..core.reprs import one_line
from ..linalg.solvers import SolverInfo

__all__ = ["Response", "strain_vector", "contact_response"]


def strain_vector(e) -> np.ndarray:
    """Amplitudes ``(e_xx, e_yy, e_xy)`` of a symmetric 2x2 strain on ``STRAIN_BASIS``.

    Parameters
    ----------
    e : (2, 2) array_like
        A symmetric strain.

    Returns
    -------
    (3,) float
        Its amplitudes on :data:`granresp.linalg.STRAIN_BASIS`.
    """
    e = np.asarray(e, float)
    if e.shape != (2, 2) or not np.allclose(e, e.T, rtol=0, atol=1e-15 * (1 + np.abs(e).max())):
        raise ValueError(f"strain must be a symmetric 2x2 matrix, got {e.tolist()}")
    return np.array([e[0, 0], e[1, 1], 0.5 * (e[0, 1] + e[1, 0])])


@dataclass(frozen=True, eq=False)
class Response:
    """Linear response of a packing.

    Attributes
    ----------
    u : (N, 2)
        Particle displacements in the packing's particle order (length);
        zero rows for rattlers and held particles. For a global strain this
        is ``e x_i + u_na_i`` (affine part about the origin plus non-affine
        relaxation, zero mean over the free particles).
    u_nonaffine : (N, 2)
        The non-affine part alone (equal to ``u`` for local loads).
    contacts : Contacts
        The backbone contacts the per-contact arrays refer to.
    du : (M, 2)
        ``u_j - u_i`` per contact (minimum image, affine part included).
    u_par, u_perp : (M,)
        Components along ``n`` and ``t = rot90(n)``.
    alpha : (M,)
        ``atan2(|u_perp|, u_par)`` in [0, pi].
    df : (M,)
        Change of the contact force magnitude (force); positive = more compressed.
    load : object
        The load.
    strain : (2, 2) or None
        Applied affine strain (global loads).
    solver_info : SolverInfo
    prestress : bool
    """

    u: np.ndarray
    u_nonaffine: np.ndarray
    contacts: Contacts
    du: np.ndarray
    u_par: np.ndarray
    u_perp: np.ndarray
    alpha: np.ndarray
    df: np.ndarray
    load: object
    strain: np.ndarray | None
    solver_info: SolverInfo
    prestress: bool

    def __repr__(self) -> str:
        return one_line(
            "Response",
            load=type(self.load).__name__,
            N=len(self.u),
            contacts=len(self.contacts),
            max_u=float(np.abs(self.u).max()) if len(self.u) else 0.0,
            prestress=self.prestress,
            solver=self.solver_info.method,
        )


def contact_response(c: Contacts, du: np.ndarray, d_overlap=None):
    """``u_par, u_perp, alpha, df`` from per-contact relative displacements.

    Parameters
    ----------
    c : Contacts
        The contacts (normals and stiffnesses).
    du : (M, 2) float
        Relative displacements ``u_j - u_i`` (length).
    d_overlap : (M,) float, optional
        An imposed change of overlap (e.g. inflation ``dR``).

    Returns
    -------
    u_par, u_perp, alpha, df : (M,) float
        Normal and tangential relative displacement, their angle ``atan2(|u_perp|, u_par)``
        in ``[0, pi]``, and the change of contact force ``k (d_overlap - u_par)``.
    """
    t = np.column_stack([-c.n[:, 1], c.n[:, 0]])
    u_par = np.einsum("ca,ca->c", du, c.n)
    u_perp = np.einsum("ca,ca->c", du, t)
    alpha = np.arctan2(np.abs(u_perp), u_par)
    ddelta = -u_par if d_overlap is None else d_overlap - u_par
    return u_par, u_perp, alpha, c.k * ddelta

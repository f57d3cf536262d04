"""Where a local load sits: minimum-image distances, bond midpoints, the default grain and bond.

Distances are minimum-image vectors in the packing's periodic cell (length);
the default loaded grain is the non-rattler nearest the cell centre
``cell @ (1/2, 1/2)`` and the default bond the backbone contact whose midpoint
is nearest it, so that a clamp about either stays inside the cell.
"""

from __future__ import annotations

import numpy as np

from ..core.cell import fractional
from ..core.errors import UnstablePackingError

__all__ = [
    "distances_from",
    "distances_from_point",
    "contact_midpoints",
    "default_particle",
    "default_contact",
]


def distances_from(packing, particle: int) -> np.ndarray:
    """Minimum-image vectors (N, 2) from ``particle`` to every centre.

    Parameters
    ----------
    packing : Packing
        The packing.
    particle : int
        The particle's index.

    Returns
    -------
    (N, 2) float
        Vectors (length).
    """
    return distances_from_point(packing, packing.positions[particle])


def distances_from_point(packing, point, targets=None) -> np.ndarray:
    """Minimum-image vectors (K, 2) from ``point`` (2,) to ``targets`` (K, 2; default: every centre), length.

    Parameters
    ----------
    packing : Packing
        The packing (its cell).
    point : (2,) float
        The origin of the vectors (length).
    targets : (K, 2) float, optional
        End points (length); default the centres.

    Returns
    -------
    (K, 2) float
        Vectors (length).
    """
    cell = packing.cell
    d = (packing.positions if targets is None else np.asarray(targets, float)) - np.asarray(point, float)
    s = fractional(d, cell)
    return d - np.round(s) @ cell.T


def contact_midpoints(packing, contacts=None) -> np.ndarray:
    """Midpoints ``x_i + d / 2`` (M, 2) of ``contacts`` (default ``packing.backbone``), length.

    Not wrapped into the cell: compare them with :func:`distances_from_point`.

    Parameters
    ----------
    packing : Packing
        The packing.
    contacts : Contacts, optional
        The contacts; default ``packing.backbone``.

    Returns
    -------
    (M, 2) float
        Midpoints (length).
    """
    c = packing.backbone if contacts is None else contacts
    return packing.positions[c.i] + 0.5 * c.d


def default_particle(packing) -> int:
    """The non-rattler nearest the cell centre ``cell @ (1/2, 1/2)`` (minimum image).

    Raises :class:`~granresp.core.errors.UnstablePackingError` if every particle is a rattler.

    Parameters
    ----------
    packing : Packing
        The packing.

    Returns
    -------
    int
        The particle's index.
    """
    if np.all(packing.rattlers):
        raise UnstablePackingError(
            "the packing is not jammed: every particle is a rattler, so no grain can carry a local load"
        )
    d = distances_from_point(packing, packing.cell @ np.array([0.5, 0.5]))
    r2 = np.where(packing.rattlers, np.inf, (d**2).sum(axis=1))
    return int(np.argmin(r2))


def default_contact(packing) -> int:
    """The backbone contact whose midpoint is nearest the cell centre ``cell @ (1/2, 1/2)`` (minimum image).

    An index into ``packing.backbone``. Raises
    :class:`~granresp.core.errors.UnstablePackingError` (a ``ValueError``) if
    the packing has no backbone contact (every particle a rattler).

    Parameters
    ----------
    packing : Packing
        The packing.

    Returns
    -------
    int
        The contact's index.
    """
    c = packing.backbone
    if len(c) == 0:
        raise UnstablePackingError(
            "the packing is not jammed: it has no backbone contact (every particle is a rattler), "
            "so no bond can carry a force dipole"
        )
    d = distances_from_point(packing, packing.cell @ np.array([0.5, 0.5]), contact_midpoints(packing, c))
    return int(np.argmin((d**2).sum(axis=1)))

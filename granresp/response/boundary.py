"""Boundaries of a local load: :class:`Clamped` (a disk held at its rim) and :class:`Periodic` (the whole cell).

A local load (a point force, the inflation of one grain, a dipole) is applied
either

* in a **clamped disk** (:class:`Clamped`, the paper's set-up): every
  non-rattler farther than ``R_c`` (minimum-image distance) from the load's
  centre is held fixed and only the free set is solved — the discrete twin of a
  continuum disk with ``u = 0`` on ``r = R_c``. ``R_c`` defaults to
  :data:`CLAMP_FRACTION` times the smaller cell height and must stay below half
  of it, where the disk would reach its own periodic images;
* in the **periodic cell** (:class:`Periodic`): nothing is held; a load with a
  net force is balanced by the uniform opposite force ``-F / N_free`` on every
  non-rattler — the twin of a periodic cell under a uniform body force.

The boundary is an object that the layers ask (:attr:`~Clamped.held`,
:meth:`~Clamped.held_about`, :meth:`~Clamped.radius_for`); a string
(``"clamped"``, ``"periodic"``: the scene's text, the CLI, keyword arguments)
is converted once, by :func:`as_boundary`, where it enters. A boundary owns its
metadata: :data:`BOUNDARIES` maps each name to its class, and the scene schema,
the CLI choices and the report labels read it.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ..core import checks
from ..core.cell import cell_heights
from .geometry import distances_from_point

__all__ = [
    "Boundary",
    "Clamped",
    "Periodic",
    "BOUNDARIES",
    "DEFAULT_BOUNDARY",
    "as_boundary",
    "boundary_names",
    "CLAMP_FRACTION",
    "default_clamp_radius",
]

#: the default clamp radius as a fraction of the smaller cell height (the disk must stay below 0.5,
#: where it would reach its own periodic images)
CLAMP_FRACTION = 0.45


def default_clamp_radius(packing) -> float:
    """The clamp radius of a clamped local load when none is given (length).

    :data:`CLAMP_FRACTION` times the smaller of the two cell heights
    (:func:`granresp.core.cell.cell_heights`).

    Parameters
    ----------
    packing : Packing
        The packing loaded.

    Returns
    -------
    float
        ``R_c`` (length).
    """
    return CLAMP_FRACTION * float(cell_heights(packing.cell).min())


class Boundary:
    """What a local load's layers ask of its boundary (the base of :class:`Clamped` and :class:`Periodic`).

    Attributes
    ----------
    name : str
        The boundary's name in scenes, the CLI and reports.
    held : bool
        Whether it holds particles (then a load's net force needs no balancing).
    radius : float or None
        The clamp radius given (length), None for the default or a boundary without one.
    """

    name: ClassVar[str]
    held: ClassVar[bool]
    radius = None
    _registry: ClassVar[dict] = {}

    def __init_subclass__(cls, name: str | None = None, **kw):
        super().__init_subclass__(**kw)
        if name is not None:
            cls.name = name
            Boundary._registry[name] = cls

    def radius_for(self, packing) -> float | None:  # pragma: no cover - abstract
        """The clamp radius on ``packing`` (length), checked; None where nothing is clamped.

        Parameters
        ----------
        packing : Packing
            The packing loaded.

        Returns
        -------
        float or None
            ``R_c`` (length), or None.
        """
        raise NotImplementedError

    def held_about(self, packing, point, radius=None) -> np.ndarray | None:  # pragma: no cover - abstract
        """The held particles (N,) bool for a load centred on ``point`` (2,), or None (nothing held).

        Parameters
        ----------
        packing : Packing
            The packing loaded.
        point : (2,) float
            Centre of the load (length).
        radius : float, optional
            Clamp radius (length); default :meth:`radius_for`.

        Returns
        -------
        (N,) bool or None
            The held particles, or None.
        """
        raise NotImplementedError

    def __str__(self) -> str:
        return self.name


@dataclass(frozen=True)
class Clamped(Boundary, name="clamped"):
    """A disk of radius ``R_c`` about the load, held at its rim.

    Parameters
    ----------
    radius : float, optional
        ``R_c`` (length, > 0); default :func:`default_clamp_radius` of the packing loaded.
    """

    radius: float | None = None
    held: ClassVar[bool] = True

    def __post_init__(self):
        if self.radius is not None:
            object.__setattr__(self, "radius", checks.positive("clamp_radius", self.radius))

    def radius_for(self, packing) -> float:
        """``R_c`` on ``packing`` (the given radius, or the default), checked against half the smaller cell height.

        Parameters
        ----------
        packing : Packing
            The packing loaded.

        Returns
        -------
        float
            ``R_c`` (length).

        Raises
        ------
        ValueError
            ``R_c`` reaches half the smaller cell height (the disk would overlap its periodic images).
        """
        hmin = float(cell_heights(packing.cell).min())
        rc = default_clamp_radius(packing) if self.radius is None else self.radius
        if rc >= 0.5 * hmin:
            raise ValueError(
                f"clamp_radius {rc:.4g} must be below half the smaller cell height {0.5 * hmin:.4g} "
                "(the clamped disk must not overlap its periodic images)"
            )
        return rc

    def held_about(self, packing, point, radius=None) -> np.ndarray:
        """Non-rattlers farther than ``radius`` (default :meth:`radius_for`) from ``point`` (minimum image).

        Parameters
        ----------
        packing : Packing
            The packing loaded.
        point : (2,) float
            Centre of the load (length).
        radius : float, optional
            Clamp radius (length); default :meth:`radius_for`.

        Returns
        -------
        (N,) bool
            The held particles.
        """
        rc = self.radius_for(packing) if radius is None else radius
        r = np.sqrt((distances_from_point(packing, point) ** 2).sum(axis=1))
        return (r > rc) & ~packing.rattlers


@dataclass(frozen=True)
class Periodic(Boundary, name="periodic"):
    """The whole periodic cell: nothing held; a net force is balanced uniformly over the non-rattlers."""

    held: ClassVar[bool] = False

    def radius_for(self, packing) -> None:
        return None

    def held_about(self, packing, point, radius=None) -> None:
        return None


#: every boundary, by its name (the scene's ``boundary`` values)
BOUNDARIES = Boundary._registry
#: the boundary of a local load that names none (the paper's)
DEFAULT_BOUNDARY = Clamped()


def boundary_names() -> tuple[str, ...]:
    """The names a scene, the CLI or a keyword argument may give as a boundary.

    Returns
    -------
    tuple of str
        The keys of :data:`BOUNDARIES`.
    """
    return tuple(BOUNDARIES)


def as_boundary(value, clamp_radius=None) -> Boundary:
    """The boundary object of ``value``: a :class:`Boundary`, or its name (``"clamped"``, ``"periodic"``).

    Parameters
    ----------
    value : Boundary or str
    clamp_radius : float, optional
        ``R_c`` (length) of a clamped boundary given by name; with a :class:`Clamped` object it must
        agree with the object's radius.

    Returns
    -------
    Boundary
        The boundary object.

    Raises
    ------
    ValueError
        An unknown name, or a clamp radius for a boundary without a clamp (or differing from the
        object's).
    """
    if isinstance(value, str):
        cls = BOUNDARIES.get(value)
        if cls is None:
            raise ValueError(f"boundary must be one of {boundary_names()}, got {value!r}")
        if clamp_radius is not None and not cls.held:
            raise ValueError(f"clamp_radius applies to boundary='{Clamped.name}' only, got boundary={value!r}")
        return cls(radius=clamp_radius) if cls.held else cls()
    if not isinstance(value, Boundary):
        raise ValueError(f"boundary must be one of {boundary_names()} or a Boundary object, got {value!r}")
    if clamp_radius is not None:
        if not value.held:
            raise ValueError(f"clamp_radius applies to a clamped boundary only, got boundary={value!r}")
        if value.radius is None:
            return type(value)(radius=clamp_radius)
        if checks.positive("clamp_radius", clamp_radius) != value.radius:
            raise ValueError(f"clamp_radius {clamp_radius!r} differs from the radius of boundary={value!r}")
    return value

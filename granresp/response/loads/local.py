"""Local loads: a load on one grain or one bond, inside a boundary (:mod:`granresp.response.boundary`).

The fields every local load has — ``boundary`` (a :class:`~granresp.response.boundary.Boundary`
or its name) and ``clamp_radius`` (``R_c``, length; clamped only) — are
converted once, in :meth:`LocalLoad.__post_init__`, into one boundary object:
afterwards ``load.boundary`` is that object and ``load.clamp_radius`` its
radius (None: the default, :func:`~granresp.response.boundary.default_clamp_radius`).
A clamp is centred on the loaded grain, or on the midpoint of the loaded bond
(a dipole). Responses are linear in the load.
"""

from __future__ import annotations

from dataclasses import field

from ...core import checks
from ..boundary import DEFAULT_BOUNDARY, as_boundary, boundary_names
from ..geometry import default_particle
from .base import Load, Site

__all__ = ["LocalLoad", "boundary_field", "clamp_radius_field"]


def boundary_field():
    """The ``boundary`` field of a local load: a scene string with the boundaries' names as choices.

    Its scene default is None: a load that names no boundary takes ``[physics] boundary``.
    """
    return field(default=DEFAULT_BOUNDARY, metadata={"scene": "str", "scene_default": None, "choices": boundary_names})


def clamp_radius_field():
    """The ``clamp_radius`` field of a local load (length, > 0; clamped boundaries only)."""
    return field(default=None, metadata={"range": (lambda v: v > 0, "> 0 (length)")})


#: the scene's range of a particle index
PARTICLE_RANGE = (lambda v: v >= 0, "a particle index >= 0")


class LocalLoad(Load):
    """Base of the loads on one grain or bond: the boundary's conversion and the loaded grain's checks."""

    local = True

    def __post_init__(self):
        b = as_boundary(self.boundary, self.clamp_radius)
        object.__setattr__(self, "boundary", b)
        object.__setattr__(self, "clamp_radius", b.radius)
        if getattr(self, "particle", None) is not None:
            object.__setattr__(self, "particle", checks.index("particle", self.particle))

    def resolve(self, packing) -> Site:
        """The loaded grain (default: :func:`~granresp.response.geometry.default_particle`), checked, its clamp.

        Parameters
        ----------
        packing : Packing
            The packing loaded.

        Returns
        -------
        Site
            The grain's index, the clamp radius and the held particles.

        Raises
        ------
        ValueError
            The grain is out of range or a rattler, or the clamp radius reaches half the smaller cell height.
        """
        checks.packing(packing)
        p = default_particle(packing) if self.particle is None else self.particle
        if not 0 <= p < packing.n:
            raise ValueError(f"particle {p} is out of range for a packing of N = {packing.n}")
        if packing.rattlers[p]:
            raise ValueError(f"particle {p} is a rattler: a local load on it has no linear response")
        rc = self.boundary.radius_for(packing)
        return Site(index=p, held=self.boundary.held_about(packing, packing.positions[p], rc), radius=rc)

"""Local loads: a point force on one grain, and the inflation of one grain.

Boundary conditions (:mod:`granresp.conventions`):

* ``"clamped"``: non-rattlers farther than ``R_c`` (minimum-image distance,
  default ``0.45 x`` the smaller cell height) from the loaded grain are held
  fixed, and only the free set is solved — the twin of a disk with ``u = 0``
  on ``r = R_c``;
* ``"periodic"``: the point force is balanced by a uniform opposite force
  ``-F / N_free`` on every non-rattler (inflation needs no balancing) — the
  twin of a periodic cell with a uniform body force.

Inflation by ``dR`` raises the overlap of each of the grain's contacts by
``dR`` to linear order, so it acts as the forces ``k dR n`` pushing each
neighbour away, and ``df = k (dR - u_par)`` on those contacts. Responses are
linear in the load: ``dR = 1`` (the default) gives the response per unit
radius change (length), ``force = (0, -1)`` per unit force.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import checks
from ..core.cell import cell_heights, fractional
from ..core.errors import UnstablePackingError
from ..linalg.system import linear_system
from .quasistatic import Response, contact_response

__all__ = [
    "PointForce",
    "Inflation",
    "default_particle",
    "default_clamp_radius",
    "distances_from",
    "clamp_mask",
    "CLAMP_FRACTION",
]

_BOUNDARIES = ("clamped", "periodic")


def distances_from(packing, particle: int) -> np.ndarray:
    """Minimum-image vectors (N, 2) from ``particle`` to every centre."""
    cell = packing.cell
    d = packing.positions - packing.positions[particle]
    s = fractional(d, cell)
    return d - np.round(s) @ cell.T


def default_particle(packing) -> int:
    """The non-rattler nearest the cell centre ``cell @ (1/2, 1/2)`` (minimum image).

    Raises :class:`~granresp.core.errors.UnstablePackingError` if every particle is a rattler."""
    if np.all(packing.rattlers):
        raise UnstablePackingError(
            "the packing is not jammed: every particle is a rattler, so no grain can carry a local load"
        )
    cell = packing.cell
    d = packing.positions - cell @ np.array([0.5, 0.5])
    d -= np.round(fractional(d, cell)) @ cell.T
    r2 = np.where(packing.rattlers, np.inf, (d**2).sum(axis=1))
    return int(np.argmin(r2))


#: the default clamp radius as a fraction of the smaller cell height (the disk must stay below 0.5,
#: where it would reach its own periodic images)
CLAMP_FRACTION = 0.45


def default_clamp_radius(packing) -> float:
    """The clamp radius of a clamped local load when none is given (length).

    ``CLAMP_FRACTION`` times the smaller of the two cell heights
    (:func:`granresp.core.cell.cell_heights`).
    """
    return CLAMP_FRACTION * float(cell_heights(packing.cell).min())


def clamp_mask(packing, particle: int, clamp_radius) -> np.ndarray:
    """Held particles: non-rattlers farther than ``clamp_radius`` from ``particle``."""
    r = np.sqrt((distances_from(packing, particle) ** 2).sum(axis=1))
    return (r > clamp_radius) & ~packing.rattlers


def _check_fields(load):
    """Validate the fields common to the local loads (called by ``__post_init__``)."""
    set_ = lambda k, v: object.__setattr__(load, k, v)  # noqa: E731  (frozen dataclass)
    if not isinstance(load.boundary, str) or load.boundary not in _BOUNDARIES:
        raise ValueError(f"boundary must be one of {_BOUNDARIES}, got {load.boundary!r}")
    if load.particle is not None:
        set_("particle", checks.index("particle", load.particle))
    if load.clamp_radius is not None:
        if load.boundary != "clamped":
            raise ValueError(f"clamp_radius applies to boundary='clamped' only, got boundary={load.boundary!r}")
        set_("clamp_radius", checks.positive("clamp_radius", load.clamp_radius))


def _check_common(load, packing):
    checks.packing(packing)
    p = default_particle(packing) if load.particle is None else load.particle
    if not 0 <= p < packing.n:
        raise ValueError(f"particle {p} is out of range for a packing of N = {packing.n}")
    if packing.rattlers[p]:
        raise ValueError(f"particle {p} is a rattler: a local load on it has no linear response")
    held = None
    rc = None
    if load.boundary == "clamped":
        hmin = float(cell_heights(packing.cell).min())
        rc = default_clamp_radius(packing) if load.clamp_radius is None else load.clamp_radius
        if rc >= 0.5 * hmin:
            raise ValueError(
                f"clamp_radius {rc:.4g} must be below half the smaller cell height {0.5 * hmin:.4g} "
                "(the clamped disk must not overlap its periodic images)"
            )
        held = clamp_mask(packing, p, rc)
    return p, held, rc


def _finish(packing, system, sol, info, load, d_overlap, prestress):
    u = np.zeros((packing.n, 2))
    u[system.free] = sol.reshape(-1, 2)
    c = packing.backbone
    du = u[c.j] - u[c.i]
    u_par, u_perp, alpha, df = contact_response(c, du, d_overlap)
    return Response(
        u=u,
        u_nonaffine=u,
        contacts=c,
        du=du,
        u_par=u_par,
        u_perp=u_perp,
        alpha=alpha,
        df=df,
        load=load,
        strain=None,
        solver_info=info,
        prestress=bool(prestress),
    )


@dataclass(frozen=True)
class PointForce:
    """A force ``force`` (2-vector, force units) on one grain.

    Parameters
    ----------
    particle : int, optional
        Loaded grain (default: the non-rattler nearest the cell centre).
    force : (2,)
    boundary : {"clamped", "periodic"}
    clamp_radius : float, optional
        ``R_c`` (length); default ``0.45 x`` the smaller cell height.
    """

    particle: int | None = None
    force: tuple = (0.0, -1.0)
    boundary: str = "clamped"
    clamp_radius: float | None = None

    def __post_init__(self):
        try:
            f = [checks.real("force", v) for v in self.force]
        except TypeError:
            f = None
        if f is None or len(f) != 2:
            raise ValueError(f"force must be a finite 2-vector (fx, fy), got {self.force!r}")
        object.__setattr__(self, "force", tuple(f))
        _check_fields(self)

    def resolve(self, packing):
        """``(particle, held mask or None, clamp radius or None)`` for this packing."""
        return _check_common(self, packing)

    def respond(self, packing, solver="auto", prestress=True, tol=1e-10, raise_on_fail=True) -> Response:
        solver, tol = checks.solver_name(solver), checks.tolerance(tol)
        p, held, _ = self.resolve(packing)
        system = linear_system(packing, prestress=prestress, held=held, solver=solver)
        b = np.zeros((packing.n, 2))
        b[p] = self.force
        if held is None:
            b[system.free] -= np.asarray(self.force) / system.n_free  # uniform balancing force
        sol, info = system.solve(b[system.free].ravel(), tol=tol, raise_on_fail=raise_on_fail)
        return _finish(packing, system, sol, info, self, None, prestress)


@dataclass(frozen=True)
class Inflation:
    """Inflation of one grain by ``dR`` (length), to linear order.

    Parameters as for :class:`PointForce`; ``dR = 1`` gives the response per
    unit radius change.
    """

    particle: int | None = None
    dR: float = 1.0
    boundary: str = "clamped"
    clamp_radius: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "dR", checks.real("dR", self.dR))
        _check_fields(self)

    def resolve(self, packing):
        return _check_common(self, packing)

    def respond(self, packing, solver="auto", prestress=True, tol=1e-10, raise_on_fail=True) -> Response:
        solver, tol = checks.solver_name(solver), checks.tolerance(tol)
        p, held, _ = self.resolve(packing)
        system = linear_system(packing, prestress=prestress, held=held, solver=solver)
        c = packing.backbone
        mine = (c.i == p) | (c.j == p)
        d_overlap = np.where(mine, self.dR, 0.0)
        # imposed overlap change -> force k dDelta n on j, -k dDelta n on i
        fn = (c.k * d_overlap)[:, None] * c.n
        b = np.zeros((packing.n, 2))
        for a in range(2):
            b[:, a] = np.bincount(c.j, fn[:, a], packing.n) - np.bincount(c.i, fn[:, a], packing.n)
        sol, info = system.solve(b[system.free].ravel(), tol=tol, raise_on_fail=raise_on_fail)
        return _finish(packing, system, sol, info, self, d_overlap, prestress)

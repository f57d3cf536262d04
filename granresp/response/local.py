"""Local loads: a point force on one grain, the inflation of one grain, a force dipole on one bond.

Boundary conditions (:mod:`granresp.conventions`):

* ``"clamped"``: non-rattlers farther than ``R_c`` (minimum-image distance,
  default ``0.45 x`` the smaller cell height) from the loaded grain are held
  fixed, and only the free set is solved — the twin of a disk with ``u = 0``
  on ``r = R_c``;
* ``"periodic"``: the point force is balanced by a uniform opposite force
  ``-F / N_free`` on every non-rattler (inflation and the dipole need no
  balancing) — the twin of a periodic cell with a uniform body force.

The clamp of a dipole is centred on the midpoint of its bond, not on a grain.

Inflation by ``dR`` raises the overlap of each of the grain's contacts by
``dR`` to linear order, so it acts as the forces ``k dR n`` pushing each
neighbour away, and ``df = k (dR - u_par)`` on those contacts. Responses are
linear in the load: ``dR = 1`` (the default) gives the response per unit
radius change (length), ``force = (0, -1)`` per unit force.

A force dipole (:class:`Dipole`; Lerner, DeGiuli, Düring & Wyart, "Breakdown
of continuum elasticity in amorphous solids", Soft Matter (2014),
arXiv:1312.2146) acts on one backbone contact ``(i, j)`` with unit normal
``n`` from ``i`` to ``j``: the force ``-F n`` on ``i`` and ``+F n`` on ``j``
(``F > 0`` pushes the grains apart). Its net force is zero, so a periodic cell
needs no balancing force. In continuum elasticity the strain of a dipole
decays as ``1/r^2``, so ``r^4 C(r)`` — ``C`` the mean square bond-length change
at distance ``r`` (:mod:`granresp.response.correlation`) — is flat far from it;
near jamming the non-affine near field dominates out to a length
``l_c ~ dz^(-1/2)``, the peak of ``r^4 C(r)``, which the prestress amplifies
(compare ``prestress=False``).
"""

from __future__ import annotations

import numbers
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
    "Dipole",
    "default_particle",
    "default_contact",
    "default_clamp_radius",
    "distances_from",
    "distances_from_point",
    "contact_midpoints",
    "clamp_mask",
    "clamp_mask_about",
    "CLAMP_FRACTION",
]

_BOUNDARIES = ("clamped", "periodic")


def distances_from(packing, particle: int) -> np.ndarray:
    """Minimum-image vectors (N, 2) from ``particle`` to every centre."""
    return distances_from_point(packing, packing.positions[particle])


def distances_from_point(packing, point, targets=None) -> np.ndarray:
    """Minimum-image vectors (K, 2) from ``point`` (2,) to ``targets`` (K, 2; default: every centre), length."""
    cell = packing.cell
    d = (packing.positions if targets is None else np.asarray(targets, float)) - np.asarray(point, float)
    s = fractional(d, cell)
    return d - np.round(s) @ cell.T


def contact_midpoints(packing, contacts=None) -> np.ndarray:
    """Midpoints ``x_i + d / 2`` (M, 2) of ``contacts`` (default ``packing.backbone``), length.

    Not wrapped into the cell: compare them with :func:`distances_from_point`.
    """
    c = packing.backbone if contacts is None else contacts
    return packing.positions[c.i] + 0.5 * c.d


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


def default_contact(packing) -> int:
    """The backbone contact whose midpoint is nearest the cell centre ``cell @ (1/2, 1/2)`` (minimum image).

    An index into ``packing.backbone``. Raises
    :class:`~granresp.core.errors.UnstablePackingError` (a ``ValueError``) if
    the packing has no backbone contact (every particle a rattler).
    """
    c = packing.backbone
    if len(c) == 0:
        raise UnstablePackingError(
            "the packing is not jammed: it has no backbone contact (every particle is a rattler), "
            "so no bond can carry a force dipole"
        )
    d = distances_from_point(packing, packing.cell @ np.array([0.5, 0.5]), contact_midpoints(packing, c))
    return int(np.argmin((d**2).sum(axis=1)))


def clamp_mask(packing, particle: int, clamp_radius) -> np.ndarray:
    """Held particles: non-rattlers farther than ``clamp_radius`` from ``particle``."""
    return clamp_mask_about(packing, packing.positions[particle], clamp_radius)


def clamp_mask_about(packing, point, clamp_radius) -> np.ndarray:
    """Held particles: non-rattlers farther than ``clamp_radius`` from ``point`` (2,) (minimum image)."""
    r = np.sqrt((distances_from_point(packing, point) ** 2).sum(axis=1))
    return (r > clamp_radius) & ~packing.rattlers


def _check_fields(load):
    """Validate the fields common to the local loads (called by ``__post_init__``): the boundary,
    the clamp radius and, for the loads on one grain, ``particle``."""
    set_ = lambda k, v: object.__setattr__(load, k, v)  # noqa: E731  (frozen dataclass)
    if not isinstance(load.boundary, str) or load.boundary not in _BOUNDARIES:
        raise ValueError(f"boundary must be one of {_BOUNDARIES}, got {load.boundary!r}")
    if getattr(load, "particle", None) is not None:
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
        rc = _clamp_radius(load, packing)
        held = clamp_mask(packing, p, rc)
    return p, held, rc


def _clamp_radius(load, packing) -> float:
    """The load's clamp radius (or the default), checked against half the smaller cell height."""
    hmin = float(cell_heights(packing.cell).min())
    rc = default_clamp_radius(packing) if load.clamp_radius is None else load.clamp_radius
    if rc >= 0.5 * hmin:
        raise ValueError(
            f"clamp_radius {rc:.4g} must be below half the smaller cell height {0.5 * hmin:.4g} "
            "(the clamped disk must not overlap its periodic images)"
        )
    return rc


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


@dataclass(frozen=True)
class Dipole:
    """A force dipole on one bond: ``-F n`` on grain ``i``, ``+F n`` on grain ``j``.

    Lerner, DeGiuli, Düring & Wyart, Soft Matter (2014)
    (arXiv:1312.2146): the local probe whose bond-length-change profile
    (:func:`granresp.response.correlation.bond_correlation`) shows the length
    ``l_c ~ dz^(-1/2)`` below which continuum elasticity fails.

    Parameters
    ----------
    contact : int, optional
        Index of the loaded bond in ``packing.backbone`` (default:
        :func:`default_contact`, the bond whose midpoint is nearest the cell centre).
    magnitude : float
        ``F`` (force units). Positive pushes the two grains apart: ``-F n`` on
        ``i`` and ``+F n`` on ``j``, ``n`` the contact's unit normal from ``i``
        to ``j`` (``Contacts.n``). The net force is zero.
    boundary : {"clamped", "periodic"}
        ``"clamped"``: non-rattlers farther than ``R_c`` from the bond's
        midpoint are held; ``"periodic"``: the whole cell, no balancing force.
    clamp_radius : float, optional
        ``R_c`` (length), clamped only; default :func:`default_clamp_radius`;
        must be below half the smaller cell height and above the distance from
        the midpoint to both grains (they must be free).

    Notes
    -----
    The response is linear in ``F``: ``magnitude = 1`` gives the response per
    unit force. ``df = -k u_par`` on every contact (no imposed overlap), so on
    the loaded bond ``df`` is the change of the contact force that resists the
    dipole.
    """

    contact: int | None = None
    magnitude: float = 1.0
    boundary: str = "clamped"
    clamp_radius: float | None = None

    def __post_init__(self):
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  (frozen dataclass)
        if self.contact is not None:
            c = self.contact
            if isinstance(c, (bool, np.bool_)) or not isinstance(c, (numbers.Integral, np.integer)):
                raise ValueError(f"contact must be an integer index into packing.backbone, got {c!r}")
            if c < 0:
                raise ValueError(f"contact must be >= 0 (an index into packing.backbone), got {int(c)}")
            set_("contact", int(c))
        set_("magnitude", checks.real("magnitude", self.magnitude))
        _check_fields(self)

    def resolve(self, packing):
        """``(contact, held mask or None, clamp radius or None)`` for this packing.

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
        if self.boundary == "periodic":
            return b, None, None
        rc = _clamp_radius(self, packing)
        if not 0.5 * c.r[b] < rc:
            raise ValueError(
                f"clamp_radius {rc:.4g} must exceed half the length {0.5 * c.r[b]:.4g} of bond {b}: "
                "both grains of the dipole must be free"
            )
        return b, clamp_mask_about(packing, contact_midpoints(packing, c)[b], rc), rc

    def forces(self, packing, contact: int) -> np.ndarray:
        """The applied forces (N, 2), force units: ``-F n`` on ``i``, ``+F n`` on ``j`` of backbone ``contact``."""
        c = packing.backbone
        b = np.zeros((packing.n, 2))
        b[c.i[contact]] -= self.magnitude * c.n[contact]
        b[c.j[contact]] += self.magnitude * c.n[contact]
        return b

    def respond(self, packing, solver="auto", prestress=True, tol=1e-10, raise_on_fail=True) -> Response:
        """Linear response to the dipole (see :func:`granresp.response.quasistatic.respond`)."""
        solver, tol = checks.solver_name(solver), checks.tolerance(tol)
        b_idx, held, _ = self.resolve(packing)
        system = linear_system(packing, prestress=prestress, held=held, solver=solver)
        # zero net force: the periodic system needs no balancing force (solve would remove a net one)
        b = self.forces(packing, b_idx)
        sol, info = system.solve(b[system.free].ravel(), tol=tol, raise_on_fail=raise_on_fail)
        return _finish(packing, system, sol, info, self, None, prestress)

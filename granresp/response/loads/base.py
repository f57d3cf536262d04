"""The template every load follows, and the registry of loads.

A load is a frozen dataclass whose fields are its parameters. It responds
through one template, :meth:`Load.respond`:

1. **checks** — :meth:`Load.resolve` checks the load against the packing and
   says where it acts (a :class:`Site`: the loaded grain or bond, the held
   particles, the clamp radius);
2. **system** — the linear system of the packing with those particles held
   (:func:`granresp.linalg.system.linear_system`);
3. **right-hand side** — :meth:`Load.right_hand_side`, the forces on the free
   degrees of freedom (force);
4. **solve** — :meth:`granresp.linalg.system.LinearSystem.solve`;
5. **Response** — :meth:`Load.response` builds the per-contact response
   (:class:`granresp.response.quasistatic.Response`).

A load owns its metadata: subclassing ``Load`` with ``kind="name"`` registers
it in :data:`LOADS` under the name a scene's ``[[loads]] type`` gives, and the
scene schema, the planner's keys and the stage sizes are derived from the
class (:func:`~granresp.core.schema.scene_fields`): a field added to a load's dataclass is a scene
key with no other edit. A field's scene type is read from its annotation
(``float`` → a number, ``int`` → an integer, ``bool``, ``str``) or from its
metadata ``{"scene": kind}`` (e.g. ``"vec2"`` for a force); ``{"range":
(predicate, what)}`` adds a range check of given values.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from ...core import checks
from ...core.schema import SceneField, scene_fields
from ...linalg.system import linear_system
from ..quasistatic import Response, contact_response

#: the modules that fill :data:`LOADS` (discovered, not imported by name): every module of this package,
#: so that editing any load changes the cache keys of what uses the registry (:mod:`granresp.workflow.fingerprint`)
__registrants__ = ("granresp.response.loads.*",)

__all__ = ["Load", "Site", "SceneField", "LOADS", "respond", "make_load", "scene_fields", "load_names"]

#: every load, by its scene name (``[[loads]] type``); filled by subclassing :class:`Load` with ``kind=``
LOADS: dict[str, type] = {}


@dataclass(frozen=True)
class Site:
    """Where a load acts on one packing (what :meth:`Load.resolve` checked).

    Attributes
    ----------
    index : int or None
        The loaded grain (point force, inflation) or backbone contact (dipole); None for a global strain.
    held : (N,) bool or None
        Particles held fixed (a clamped boundary); None: nothing held.
    radius : float or None
        The clamp radius (length) of a clamped load; None otherwise.
    """

    index: int | None = None
    held: np.ndarray | None = None
    radius: float | None = None


class Load:
    """Base of the loads: the response template (module docstring) and the registration.

    Subclasses are frozen dataclasses that define :meth:`resolve`,
    :meth:`right_hand_side` and :meth:`response`, and name themselves in the
    registry with ``class Name(Load, kind="scene_name")``.

    Attributes
    ----------
    kind : str
        The load's name in scenes (``[[loads]] type``) and in :data:`LOADS`.
    local : bool
        A local load (acting on one grain or bond, with a boundary) rather than a global strain.
    """

    kind: ClassVar[str] = ""
    local: ClassVar[bool] = False

    def __init_subclass__(cls, kind: str | None = None, **kw):
        super().__init_subclass__(**kw)
        if kind is not None:
            if kind in LOADS and LOADS[kind].__qualname__ != cls.__qualname__:
                raise ValueError(f"load kind {kind!r} is already registered by {LOADS[kind].__qualname__}")
            cls.kind = kind
            LOADS[kind] = cls

    # ---- the template's steps (subclasses)
    def resolve(self, packing) -> Site:  # pragma: no cover - abstract
        """Check the load against ``packing``; where it acts.

        Parameters
        ----------
        packing : Packing
            The packing loaded.

        Returns
        -------
        Site
            The loaded particle or contact, the clamp radius and the held particles.
        """
        raise NotImplementedError

    def right_hand_side(self, packing, system, site: Site, prestress: bool) -> np.ndarray:  # pragma: no cover
        """Forces on the free degrees of freedom, (2 n_free,) (force), in ``system.free`` order.

        Parameters
        ----------
        packing : Packing
            The packing loaded.
        system : LinearSystem
            Its linear system (:func:`granresp.linalg.linear_system`).
        site : Site
            Where the load acts (:meth:`resolve`).
        prestress : bool
            Whether the system keeps the prestress term.

        Returns
        -------
        ndarray
            The right-hand side.
        """
        raise NotImplementedError

    def response(self, packing, system, site: Site, solution, info, prestress: bool) -> Response:  # pragma: no cover
        """The :class:`Response` of the solved displacements ``solution`` (2 n_free,).

        Parameters
        ----------
        packing : Packing
            The packing loaded.
        system : LinearSystem
            Its linear system.
        site : Site
            Where the load acts.
        solution : ndarray
            The solved displacements of the free degrees of freedom.
        info : SolverInfo
            What the solve did.
        prestress : bool
            Whether the system keeps the prestress term.

        Returns
        -------
        Response
            Displacements and per-contact response.
        """
        raise NotImplementedError

    # ---- the template
    def respond(self, packing, solver="auto", prestress=True, tol=1e-10, raise_on_fail=True) -> Response:
        """Quasistatic linear response (see :func:`granresp.response.quasistatic.respond`).

        Parameters
        ----------
        packing : Packing
            Force-balanced, jammed.
        solver : {"auto", "direct", "amg"}
            The linear solver.
        prestress : bool
            Keep the ``-(f/r) u_perp^2`` term.
        tol : float
            Relative residual required of the solve.
        raise_on_fail : bool
            ``False``: return an unconverged solve instead of raising.

        Returns
        -------
        Response
            Displacements and per-contact response.
        """
        solver, tol = checks.solver_name(solver), checks.tolerance(tol)
        checks.packing(packing)
        site = self.resolve(packing)
        system = linear_system(packing, prestress=prestress, held=site.held, solver=solver)
        rhs = self.right_hand_side(packing, system, site, prestress)
        sol, info = system.solve(rhs, tol=tol, raise_on_fail=raise_on_fail)
        return self.response(packing, system, site, sol, info, prestress)

    def held(self, packing) -> np.ndarray | None:
        """The particles this load holds on ``packing`` (N,) bool, or None: what its linear system is.

        Parameters
        ----------
        packing : Packing
            The packing loaded.

        Returns
        -------
        (N,) bool or None
            The held particles, or None (periodic).
        """
        return self.resolve(packing).held


def build_response(load, packing, u, u_nonaffine, du, info, prestress, strain=None, d_overlap=None) -> Response:
    """The :class:`Response` of displacements ``u`` (N, 2) with per-contact ``du`` (M, 2) on the backbone.

    ``u_nonaffine`` is ``u`` less the affine part of a global ``strain`` (2, 2); ``d_overlap`` (M,)
    an imposed overlap change (inflation).
    """
    c = packing.backbone
    u_par, u_perp, alpha, df = contact_response(c, du, d_overlap)
    return Response(
        u=u,
        u_nonaffine=u_nonaffine,
        contacts=c,
        du=du,
        u_par=u_par,
        u_perp=u_perp,
        alpha=alpha,
        df=df,
        load=load,
        strain=strain,
        solver_info=info,
        prestress=bool(prestress),
    )


def local_response(load, packing, system, solution, info, prestress, d_overlap=None) -> Response:
    """The :class:`Response` of a local load: ``u`` on the free particles, zero elsewhere, no affine part."""
    u = np.zeros((packing.n, 2))
    u[system.free] = solution.reshape(-1, 2)
    c = packing.backbone
    return build_response(load, packing, u, u, u[c.j] - u[c.i], info, prestress, d_overlap=d_overlap)


def load_names() -> tuple[str, ...]:
    """The load types a scene may name (``[[loads]] type``).

    Returns
    -------
    tuple of str
        The keys of :data:`LOADS`.
    """
    return tuple(LOADS)


def make_load(spec: dict):
    """The load of a scene's load table ``{"type": ..., parameters...}`` (other keys, e.g. ``name``, ignored).

    Parameters
    ----------
    spec : dict
        ``type`` (a key of :data:`LOADS`) and the load's parameters.

    Returns
    -------
    Load
        The load object.
    """
    kind = spec.get("type")
    cls = LOADS.get(kind) if isinstance(kind, str) else None
    if cls is None:
        raise ValueError(f"unknown load type {kind!r}; loads: {', '.join(LOADS)}")
    return cls(**{f.name: spec[f.name] for f in dataclasses.fields(cls) if f.name in spec})


def respond(
    packing, load, solver: str = "auto", prestress: bool = True, tol: float = 1e-10, raise_on_fail: bool = True
) -> Response:
    """Quasistatic linear response of ``packing`` to ``load``.

    Parameters
    ----------
    packing : Packing
        Force-balanced, jammed (checked; see :func:`granresp.linalg.system.check_packing`).
    load : Load
        One of :data:`LOADS` (``Compression``, ``PureShear``, ``SimpleShear``, ``PointForce``,
        ``Inflation``, ``Dipole``), or any object with ``respond(packing, solver=, prestress=, tol=,
        raise_on_fail=) -> Response``.
    solver : {"auto", "direct", "amg"}
    prestress : bool
        Keep the ``-(f/r) u_perp^2`` term of the dynamical matrix.
    tol : float
        Relative residual required of the solve.
    raise_on_fail : bool
        ``False``: return an unconverged solve (see ``solver_info``) instead of
        raising :class:`granresp.ConvergenceError` (for studies).

    Returns
    -------
    Response
        ``u`` (N, 2) in particle order (zero rows for rattlers and held particles), the per-contact
        ``u_par``, ``u_perp``, ``alpha`` and ``df`` on the backbone, and ``solver_info``.
    """
    checks.packing(packing)
    solver, tol = checks.solver_name(solver), checks.tolerance(tol)
    apply = getattr(load, "respond", None)
    if apply is None:
        names = ", ".join(cls.__name__ for cls in LOADS.values())
        raise TypeError(f"unknown load {load!r}: expected one of {names}")
    return apply(packing, solver=solver, prestress=prestress, tol=tol, raise_on_fail=raise_on_fail)

"""Load cases: global strains (compression, pure and simple shear), and the registry of all loads.

Each global load is a linear symmetric strain ``e`` applied affinely to cell
and positions, followed by non-affine relaxation. Amplitudes are chosen so
that the energy density of a load of amplitude ``gamma`` is
``(1/2) M gamma^2`` with ``M`` its modulus:

* ``Compression(gamma)``: ``e = -(gamma/2) I`` (area strain ``-gamma``), M = K.
* ``PureShear(gamma)``: ``e = diag(gamma/2, -gamma/2)``, M = G_pure.
* ``SimpleShear(gamma)``: ``e_xy = e_yx = gamma/2`` (``u_x = gamma y`` up to a
  rotation), M = G_simple.

Every load responds through its own ``respond(packing, solver, prestress,
tol, raise_on_fail) -> Response`` (the local loads are in
:mod:`granresp.response.local`); :data:`LOADS` maps the load type of a scene
to its class and :func:`make_load` builds one from a scene's load table.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..core import checks
from ..linalg.hessian import strain_coupling
from ..linalg.system import linear_system
from .local import Dipole, Inflation, PointForce
from .quasistatic import Response, contact_response, strain_vector

__all__ = ["StrainLoad", "Compression", "PureShear", "SimpleShear", "LOADS", "make_load"]


@dataclass(frozen=True)
class StrainLoad:
    """A global affine strain; subclasses define :meth:`strain`."""

    gamma: float = 1e-6

    def __post_init__(self):
        object.__setattr__(self, "gamma", checks.real("strain amplitude gamma", self.gamma))

    def strain(self) -> np.ndarray:  # pragma: no cover - abstract
        raise NotImplementedError

    def respond(self, packing, solver="auto", prestress=True, tol=1e-10, raise_on_fail=True) -> Response:
        """Affine strain of cell and positions, then the non-affine relaxation ``u_na = -H^+ Xi e``."""
        solver, tol = checks.solver_name(solver), checks.tolerance(tol)
        return _respond_strain(packing, self, solver, prestress, tol, raise_on_fail)


@dataclass(frozen=True)
class Compression(StrainLoad):
    """Isotropic compression ``e = -(gamma/2) I``."""

    def strain(self):
        return -0.5 * self.gamma * np.eye(2)


@dataclass(frozen=True)
class PureShear(StrainLoad):
    """Pure shear ``e = diag(gamma/2, -gamma/2)``."""

    def strain(self):
        return np.diag([0.5 * self.gamma, -0.5 * self.gamma])


@dataclass(frozen=True)
class SimpleShear(StrainLoad):
    """Simple shear, symmetric part ``e_xy = gamma/2``."""

    def strain(self):
        return np.array([[0.0, 0.5 * self.gamma], [0.5 * self.gamma, 0.0]])


def _respond_strain(packing, load, solver, prestress, tol, raise_on_fail):
    system = linear_system(packing, prestress=prestress, solver=solver)
    e = load.strain()
    tvec = strain_vector(e)
    c = packing.backbone
    Xi = strain_coupling(c, system.dof, prestress=prestress)
    sol, info = system.solve(-(Xi @ tvec), tol=tol, raise_on_fail=raise_on_fail)
    una = np.zeros((packing.n, 2))
    una[system.free] = sol.reshape(-1, 2)
    u = una.copy()
    u[system.free] += packing.positions[system.free] @ e.T
    du = c.d @ e.T + una[c.j] - una[c.i]
    u_par, u_perp, alpha, df = contact_response(c, du)
    return Response(
        u=u,
        u_nonaffine=una,
        contacts=c,
        du=du,
        u_par=u_par,
        u_perp=u_perp,
        alpha=alpha,
        df=df,
        load=load,
        strain=e,
        solver_info=info,
        prestress=bool(prestress),
    )


#: the load types of a scene (``[[loads]] type = ...``) and their classes
LOADS = {
    "compression": Compression,
    "pure_shear": PureShear,
    "simple_shear": SimpleShear,
    "point_force": PointForce,
    "inflation": Inflation,
    "dipole": Dipole,
}


def make_load(spec: dict):
    """The load of a scene's load table ``{"type": ..., parameters...}`` (other keys, e.g. ``name``, ignored)."""
    cls = LOADS[spec["type"]]
    return cls(**{f.name: spec[f.name] for f in dataclasses.fields(cls) if f.name in spec})

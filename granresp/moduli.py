"""Elastic moduli from the linear response to global strains.

``C_abcd = (1/A) d^2 U / de_ab de_cd`` for the linear symmetric strain
``x -> (I + e) x`` of cell and positions after non-affine relaxation
(DESIGN.md): ``C = (B - Xi^T H^+ Xi) / A`` on the basis of
:data:`granresp.hessian.STRAIN_BASIS`, with ``B`` the Born (affine) term and
``Xi`` the strain coupling. Then

    K = (Cxxxx + Cyyyy + 2 Cxxyy)/4,  G_pure = (Cxxxx + Cyyyy - 2 Cxxyy)/4,
    G_simple = Cxyxy,                 G = (G_pure + G_simple)/2.

These are derivatives of the *energy*. The stress-strain (Birch) moduli of
the prestressed solid follow from ``A(e) sigma(e) = dU/de (I + e)^T``:
``d sigma_ab = B_abcd e_cd`` with

    B_abcd = C_abcd - sigma_ab delta_cd
             + (sigma_ac delta_bd + sigma_ad delta_bc + sigma_bd delta_ac + sigma_bc delta_ad)/4

which for an isotropic prestress ``sigma = -p I`` gives
``K_phys = -A dp/dA = K + p/2`` and ``G_phys = G - p/2`` (both shears).
Units: force / length (2D moduli), like the pressure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _checks
from .hessian import STRAIN_BASIS, born_matrix, strain_coupling
from .solvers import SolverInfo
from .system import linear_system

__all__ = ["ElasticModuli", "elastic_moduli", "tensor_from_voigt", "stress_strain_tensor"]


def tensor_from_voigt(c3: np.ndarray) -> np.ndarray:
    """C_abcd (2,2,2,2) from ``c_mn = E_m : C : E_n`` on ``STRAIN_BASIS``."""
    # E_m : C : E_n = sum_abcd E_m,ab C_abcd E_n,cd; invert with the dual basis
    dual = STRAIN_BASIS.copy()
    dual[2] *= 0.5  # E_xy has two unit entries
    return np.einsum("mab,mn,ncd->abcd", dual, c3, dual)


def stress_strain_tensor(C: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Birch tensor ``B_abcd = C_abcd + sigma_ab-terms``: ``d sigma_ab = B_abcd e_cd``.

    From ``A(e) sigma(e) = (dU/de) (I + e)^T`` and the symmetry of the Cauchy stress:
    ``d sigma = C:e + (sigma e + e sigma)/2 - tr(e) sigma``.
    """
    I = np.eye(2)
    t = (np.einsum("ac,bd->abcd", sigma, I) + np.einsum("ad,bc->abcd", sigma, I)
         + np.einsum("bd,ac->abcd", sigma, I) + np.einsum("bc,ad->abcd", sigma, I)) / 4.0
    return C + t - np.einsum("ab,cd->abcd", sigma, I)


@dataclass(frozen=True, eq=False)
class ElasticModuli:
    """Elastic constants of a packing (force / length).

    Attributes
    ----------
    C : (2, 2, 2, 2)
        Relaxed elastic tensor (energy convention).
    C_affine : (2, 2, 2, 2)
        Born (affine) part.
    B : (2, 2, 2, 2)
        Stress–strain (Birch) tensor, ``d sigma_ab = B_abcd e_cd``.
    K, G, G_pure, G_simple : float
        From ``C`` (see module docstring).
    K_phys, G_phys : float
        From ``B``: ``K + p/2`` and ``G - p/2`` for isotropic prestress.
    pressure : float
        The packing's pressure (same units).
    prestress : bool
    solver_info : SolverInfo
    """

    C: np.ndarray
    C_affine: np.ndarray
    B: np.ndarray
    K: float
    G: float
    G_pure: float
    G_simple: float
    K_phys: float
    G_phys: float
    pressure: float
    prestress: bool
    solver_info: SolverInfo

    def as_dict(self) -> dict:
        return {k: float(getattr(self, k)) for k in ("K", "G", "G_pure", "G_simple", "K_phys", "G_phys", "pressure")}


def _scalars(C):
    K = (C[0, 0, 0, 0] + C[1, 1, 1, 1] + 2 * C[0, 0, 1, 1]) / 4
    Gp = (C[0, 0, 0, 0] + C[1, 1, 1, 1] - 2 * C[0, 0, 1, 1]) / 4
    Gs = C[0, 1, 0, 1]
    return float(K), float(Gp), float(Gs), float((Gp + Gs) / 2)


def elastic_moduli(packing, prestress: bool = True, solver: str = "auto", tol: float = 1e-10,
                   raise_on_fail: bool = True) -> ElasticModuli:
    """Elastic tensor and moduli of a jammed, force-balanced packing.

    Parameters
    ----------
    packing : Packing
    prestress : bool
        ``False``: the unstressed spring network (drop ``-(f/r) u_perp^2``, in
        the Born term too).
    solver : {"auto", "direct", "amg"}
        One factorisation / hierarchy serves the three strain components, and
        is cached on the packing for later loads.
    tol : float
        Relative residual of the non-affine solves.

    Examples
    --------
    >>> m = granresp.elastic_moduli(granresp.jam(256, 1e-3))   # doctest: +SKIP
    >>> m.K, m.G                                               # doctest: +SKIP
    """
    _checks.packing(packing)
    solver, tol = _checks.solver_name(solver), _checks.tolerance(tol)
    system = linear_system(packing, prestress=prestress, solver=solver)
    c = packing.backbone
    Xi = strain_coupling(c, system.dof, prestress=prestress)
    Bn = born_matrix(c, prestress=prestress)
    X, info = system.solve(Xi, tol=tol, raise_on_fail=raise_on_fail)
    relax = Xi.T @ X
    c3 = (Bn - 0.5 * (relax + relax.T)) / packing.area
    C = tensor_from_voigt(c3)
    Ca = tensor_from_voigt(Bn / packing.area)
    sigma = np.asarray(packing.stress)
    Bt = stress_strain_tensor(C, sigma)
    K, Gp, Gs, G = _scalars(C)
    Kb, Gpb, Gsb, Gb = _scalars(Bt)
    return ElasticModuli(C=C, C_affine=Ca, B=Bt, K=K, G=G, G_pure=Gp, G_simple=Gs, K_phys=Kb, G_phys=Gb,
                         pressure=packing.pressure, prestress=bool(prestress), solver_info=info)

"""Elastic moduli from the linear response to global strains.

``C_abcd = (1/A) d^2 U / de_ab de_cd`` for the linear symmetric strain
``x -> (I + e) x`` of cell and positions after non-affine relaxation
(:mod:`granresp.conventions`): ``C = (B - Xi^T H^+ Xi) / A`` on the basis of
:data:`granresp.linalg.hessian.STRAIN_BASIS`, with ``B`` the Born (affine) term and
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
Units: the packing's unit system (:attr:`granresp.Packing.units`, :mod:`granresp.core.units`):
``K``, ``G``, the tensors and ``pressure`` are in its stress unit (``E* <R>`` for Hertz,
``eps / <d>^2`` for ohern, ``eps <d>^(alpha-2)`` for overlap), the unit of
:attr:`granresp.Packing.reduced_pressure`, so ``m.K / pk.reduced_pressure`` is dimensionless
and right; :meth:`ElasticModuli.absolute` gives them in internal units (force / length).

Stability to strain. At fixed external pressure the enthalpy change under a
homogeneous strain ``e = sum_m t_m E_m`` is ``(A/2) t^T S t`` with
``S = c + p D``, ``c`` the Voigt matrix of ``C`` and ``D`` the Hessian of
``det(I + e)`` (``D_xx,yy = 1``, ``D_xy,xy = -2``); on pure and simple shear
this is ``4 (G_pure - p/2)`` and ``4 (G_simple - p/2)``. A packing made at
fixed cell shape can have ``S`` indefinite although ``H`` is positive
definite: it is unstable to shear. ``G_min`` is the smallest shear modulus
over all shear directions (stress-strain convention, ``-p/2`` included),
``stable_to_shear`` says whether ``S`` is positive definite, and
:func:`elastic_moduli` warns (:class:`granresp.linalg.conditioning.ShearUnstableWarning`)
when it is not.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass, replace

import numpy as np

from ..core import checks
from ..core.units import UnitSystem
from ..linalg.conditioning import ShearUnstableWarning
from ..linalg.hessian import STRAIN_BASIS, born_matrix, strain_coupling
from ..linalg.solvers import SolverInfo
from ..linalg.system import linear_system

__all__ = ["ElasticModuli", "elastic_moduli", "tensor_from_voigt", "stress_strain_tensor", "strain_stability"]

#: Hessian of det(I + e) on STRAIN_BASIS (the area change at second order)
_DET_HESSIAN = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -2.0]])
#: pure and simple shear on STRAIN_BASIS, both of Frobenius norm sqrt(2)
_SHEARS = np.array([[1.0, -1.0, 0.0], [0.0, 0.0, 1.0]])


def strain_stability(c3: np.ndarray, pressure: float):
    """``(G_min, S_min)``: smallest shear modulus and smallest eigenvalue of ``S`` (see module docstring).

    Parameters
    ----------
    c3 : (3, 3)
        Voigt matrix of ``C`` on ``STRAIN_BASIS`` (force / length).
    pressure : float
        External pressure (force / length).

    Returns
    -------
    G_min : float
        Smallest shear modulus over all shear directions (stress-strain convention).
    S_min : float
        Smallest eigenvalue of ``S``; > 0: stable to every homogeneous strain at this pressure.
    """
    S = c3 + pressure * _DET_HESSIAN
    G_min = float(np.linalg.eigvalsh(_SHEARS @ S @ _SHEARS.T)[0] / 4.0)
    return G_min, float(np.linalg.eigvalsh(S)[0])


def tensor_from_voigt(c3: np.ndarray) -> np.ndarray:
    """C_abcd (2,2,2,2) from ``c_mn = E_m : C : E_n`` on ``STRAIN_BASIS``.

    Parameters
    ----------
    c3 : (3, 3)
        The Voigt matrix ``c_mn``.

    Returns
    -------
    (2, 2, 2, 2) float
        The tensor, in the unit of ``c3``.
    """
    # E_m : C : E_n = sum_abcd E_m,ab C_abcd E_n,cd; invert with the dual basis
    dual = STRAIN_BASIS.copy()
    dual[2] *= 0.5  # E_xy has two unit entries
    return np.einsum("mab,mn,ncd->abcd", dual, c3, dual)


def stress_strain_tensor(C: np.ndarray, sigma: np.ndarray) -> np.ndarray:
    """Birch tensor ``B_abcd = C_abcd + sigma_ab-terms``: ``d sigma_ab = B_abcd e_cd``.

    From ``A(e) sigma(e) = (dU/de) (I + e)^T`` and the symmetry of the Cauchy stress:
    ``d sigma = C:e + (sigma e + e sigma)/2 - tr(e) sigma``.

    Parameters
    ----------
    C : (2, 2, 2, 2)
        Energy-convention elastic tensor.
    sigma : (2, 2)
        Stress, in the unit of ``C`` (energy convention).

    Returns
    -------
    (2, 2, 2, 2) float
        ``B``.
    """
    I = np.eye(2)
    t = (
        np.einsum("ac,bd->abcd", sigma, I)
        + np.einsum("ad,bc->abcd", sigma, I)
        + np.einsum("bd,ac->abcd", sigma, I)
        + np.einsum("bc,ad->abcd", sigma, I)
    ) / 4.0
    return C + t - np.einsum("ab,cd->abcd", sigma, I)


@dataclass(frozen=True, eq=False)
class ElasticModuli:
    """Elastic constants of a packing, in the stress unit of ``units`` (module docstring).

    Every modulus, tensor entry and ``pressure`` is in ``units.stress`` (``units.labels["modulus"]``:
    ``E* <R>``, ``eps / <d>^2`` or ``eps <d>^(alpha-2)``), the unit of
    :attr:`granresp.Packing.reduced_pressure`; :meth:`absolute` converts to internal units.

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
        The packing's pressure (same unit: ``packing.reduced_pressure``).
    prestress : bool
    solver_info : SolverInfo
    G_min : float
        Smallest shear modulus over all shear directions, stress-strain
        convention (``G_phys`` of the softest shear).
    stable_to_shear : bool
        The enthalpy at fixed pressure rises under every homogeneous strain
        (``S`` positive definite, module docstring). ``False`` for packings
        made at fixed cell shape that would shear spontaneously.
    units : UnitSystem or None
        The unit system of the values (the packing's); ``None`` for internal units (:meth:`absolute`).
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
    G_min: float
    stable_to_shear: bool
    units: UnitSystem | None = None

    _SCALARS = ("K", "G", "G_pure", "G_simple", "K_phys", "G_phys", "pressure")

    def as_dict(self) -> dict:
        """The scalar moduli and the pressure (in :attr:`unit`).

        Returns
        -------
        dict
            ``K``, ``G``, ``G_pure``, ``G_simple``, ``K_phys``, ``G_phys``, ``pressure``.
        """
        return {k: float(getattr(self, k)) for k in self._SCALARS}

    @property
    def unit(self) -> str:
        """Name of the unit of the moduli (``"internal"`` for :meth:`absolute` values)."""
        return self.units.labels["modulus"] if self.units is not None else "internal force/length"

    def scaled(self, factor: float, units: UnitSystem | None) -> ElasticModuli:
        """Every modulus, tensor and the pressure multiplied by ``factor``, labelled ``units``.

        Parameters
        ----------
        factor : float
            The multiplier.
        units : UnitSystem or None
            The unit system of the result (None: internal units).

        Returns
        -------
        ElasticModuli
            The scaled copy.
        """
        f = float(factor)
        arrays = {k: np.asarray(getattr(self, k)) * f for k in ("C", "C_affine", "B")}
        scalars = {k: float(getattr(self, k)) * f for k in (*self._SCALARS, "G_min")}
        return replace(self, **arrays, **scalars, units=units)

    def absolute(self) -> ElasticModuli:
        """The same moduli in internal units (force / length of the packing's own numbers; ``units=None``).

        ``m.absolute().K / pk.pressure == m.K / pk.reduced_pressure``.

        Returns
        -------
        ElasticModuli
            With ``units=None``.
        """
        return self if self.units is None else self.scaled(self.units.stress, None)

    def __repr__(self) -> str:
        return (
            f"ElasticModuli(K={self.K:.6g}, G={self.G:.6g}, G_pure={self.G_pure:.6g}, G_simple={self.G_simple:.6g}, "
            f"K_phys={self.K_phys:.6g}, G_phys={self.G_phys:.6g}, pressure={self.pressure:.6g}, "
            f"G_min={self.G_min:.6g}, stable_to_shear={self.stable_to_shear}, prestress={self.prestress}, "
            f"unit={self.unit!r})"
        )


def _scalars(C):
    K = (C[0, 0, 0, 0] + C[1, 1, 1, 1] + 2 * C[0, 0, 1, 1]) / 4
    Gp = (C[0, 0, 0, 0] + C[1, 1, 1, 1] - 2 * C[0, 0, 1, 1]) / 4
    Gs = C[0, 1, 0, 1]
    return float(K), float(Gp), float(Gs), float((Gp + Gs) / 2)


def elastic_moduli(
    packing, prestress: bool = True, solver: str = "auto", tol: float = 1e-10, raise_on_fail: bool = True
) -> ElasticModuli:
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
    raise_on_fail : bool
        ``False``: return the moduli of an unconverged solve (see ``solver_info``) instead of
        raising :class:`granresp.ConvergenceError`.

    Returns
    -------
    ElasticModuli
        ``C`` (2, 2, 2, 2), ``K``, ``G``, ``G_pure``, ``G_simple``, ``K_phys``, ``G_phys``,
        ``G_min``, ``stable_to_shear`` and ``solver_info``, in the unit of
        ``packing.reduced_pressure`` (``units``).

    Warns
    -----
    ShearUnstableWarning
        When the packing is unstable to a homogeneous strain at its pressure
        (``stable_to_shear`` False, e.g. made by compression in a fixed square
        cell); the remedy is a packing made with the cell shape free.

    Examples
    --------
    >>> m = granresp.elastic_moduli(granresp.jam(256, 1e-3))   # doctest: +SKIP
    >>> m.K, m.G, m.unit            # in the unit of pk.reduced_pressure   # doctest: +SKIP
    """
    checks.packing(packing)
    solver, tol = checks.solver_name(solver), checks.tolerance(tol)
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
    G_min, S_min = strain_stability(c3, packing.pressure)
    stable = S_min > 0.0
    if not stable:
        warnings.warn(
            f"the packing is unstable to shear at its pressure: the enthalpy falls under a homogeneous strain "
            f"(smallest shear modulus G_min = {G_min / packing.units.stress:.4g}, "
            f"K = {K / packing.units.stress:.4g} {packing.units.labels['modulus']}); such packings arise from "
            'compression at fixed cell shape — make it shear-stabilised, granresp.jam(..., box="shear") '
            "(cell shape free), instead",
            ShearUnstableWarning,
            stacklevel=2,
        )
    internal = ElasticModuli(
        C=C,
        C_affine=Ca,
        B=Bt,
        K=K,
        G=G,
        G_pure=Gp,
        G_simple=Gs,
        K_phys=Kb,
        G_phys=Gb,
        pressure=packing.pressure,
        prestress=bool(prestress),
        solver_info=info,
        G_min=G_min,
        stable_to_shear=bool(stable),
    )
    units = packing.units
    return internal.scaled(1.0 / units.stress, units)

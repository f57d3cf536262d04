"""Sound speeds of a packing's long waves and the lengths ``c / omega*`` they set with the boson peak.

The long waves a packing carries are set by its acoustic tensor ``A(q_hat)``
(:func:`~granresp.response.compliance.acoustic_tensor`: the elastic tensor ``C``
plus, with prestress, the stress terms of the rotation a long wave contains). A
plane wave ``u = e exp(i q . x)`` of small ``q`` has ``rho omega^2 e = q^2 A(q_hat) e``,
so the two acoustic branches have the slopes ``d omega / dq = sqrt(M / rho)``
with ``M`` the eigenvalues of ``A(q_hat)``: the larger ``M_L`` (the longitudinal,
or quasi-longitudinal, branch) and the smaller ``M_T`` (transverse). For an
isotropic ``C`` and stress ``-p I`` they are ``K + G`` and ``G - p/2`` (energy
convention; :func:`~granresp.response.compliance.long_wavelength_modulus` along
``q_hat`` and ``z x q_hat``). :func:`sound_speeds` averages each over
``n_directions`` angles of ``q_hat`` in ``[0, pi)`` (``M`` first, then
``c = sqrt(<M> / rho)``).

``rho`` is the mass per area of the non-rattlers: rattlers carry no load and are
not in the dynamical matrix (:func:`granresp.density_of_states`), in the same
mass convention (``"unit"``: 1 per disk, ``"area"``: ``pi R^2``,
:func:`granresp.linalg.spectra.particle_masses`).

Units. ``M_L``, ``M_T`` in the packing's stress unit (:attr:`granresp.Packing.units`,
that of :func:`~granresp.response.moduli.elastic_moduli`); the speeds in mean
diameters ``<d>`` per reduced time unit ``1/omega_0``, where ``omega_0 =
sqrt(k_mean / m_mean)`` is the frequency unit by which :func:`granresp.density_of_states`
reduces its frequencies (:func:`granresp.linalg.spectra.frequency_unit`). So a
reduced frequency ``omega / omega_0`` over a speed is an inverse length in ``<d>``,
and :func:`bulk_lengths` gives ``l = c / omega*`` in ``<d>``: the lengths of a
longitudinal and a transverse wave at the boson-peak frequency ``omega*``
(Silbert, Liu and Nagel, PRL 95, 098301 (2005): ``l_T = c_T / omega*`` diverges
towards jamming).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import checks
from ..core.errors import UnstablePackingError
from ..core.reprs import one_line
from ..core.units import UnitSystem
from ..linalg.spectra import MASS_CONVENTIONS, OmegaStar, frequency_unit, particle_masses
from .compliance import acoustic_tensor
from .moduli import ElasticModuli

__all__ = ["SoundSpeeds", "sound_speeds", "bulk_lengths", "SOUND_DIRECTIONS"]

#: directions ``q_hat`` over which the acoustic moduli are averaged (angles ``pi j / n``, ``j < n``)
SOUND_DIRECTIONS = 16


@dataclass(frozen=True)
class SoundSpeeds:
    """The long-wavelength sound speeds of a packing (module docstring).

    Attributes
    ----------
    c_L, c_T : float
        Longitudinal and transverse speeds ``sqrt(M / rho)``, in ``<d> omega_0`` (mean diameters per
        reduced time unit ``1/omega_0``).
    M_L, M_T : float
        The acoustic tensor's larger and smaller eigenvalue, averaged over the directions, in the
        packing's stress unit (:attr:`units`); ``K + G`` and ``G - p/2`` for an isotropic packing.
    density : float
        ``rho = sum of the non-rattlers' masses / cell area``, internal units (the convention's mass per
        internal length^2).
    omega_0 : float
        ``sqrt(k_mean / m_mean)``, internal ``1/time`` (:func:`granresp.linalg.spectra.frequency_unit`).
    mass : str
        ``"unit"`` or ``"area"``.
    prestress : bool
        The acoustic tensor's stress terms are in (they are with the prestressed moduli).
    n_directions : int
        Directions averaged over.
    anisotropy : float
        ``(max - min) / mean`` of the directional ``M_T`` (0 for an isotropic packing).
    units : UnitSystem
        The packing's units (of ``M_L``, ``M_T``; ``<d>`` is ``units.length``).
    """

    c_L: float
    c_T: float
    M_L: float
    M_T: float
    density: float
    omega_0: float
    mass: str
    prestress: bool
    n_directions: int
    anisotropy: float
    units: UnitSystem

    def as_dict(self) -> dict:
        """The numbers, for results files.

        Returns
        -------
        dict
            ``c_L``, ``c_T``, ``M_L``, ``M_T``, ``density``, ``omega_0``, ``anisotropy``, ``mass``, ``prestress``.
        """
        return {
            k: float(getattr(self, k)) for k in ("c_L", "c_T", "M_L", "M_T", "density", "omega_0", "anisotropy")
        } | {"mass": self.mass, "prestress": bool(self.prestress)}

    def __repr__(self) -> str:
        return one_line(
            "SoundSpeeds",
            c_L=(float(self.c_L), "<d> omega_0"),
            c_T=(float(self.c_T), "<d> omega_0"),
            M_L=(float(self.M_L), self.units.labels["modulus"]),
            M_T=(float(self.M_T), self.units.labels["modulus"]),
            mass=self.mass,
            prestress=self.prestress,
        )


def _tensor(packing, moduli, prestress):
    """The energy-convention ``C`` in internal units and its prestress flag."""
    if isinstance(moduli, ElasticModuli):
        if prestress is not None and bool(prestress) != moduli.prestress:
            raise ValueError(f"moduli were computed with prestress={moduli.prestress}, not {bool(prestress)}")
        return np.asarray(moduli.absolute().C, float), bool(moduli.prestress)
    C = np.asarray(moduli, float)
    if C.shape != (2, 2, 2, 2) or not np.all(np.isfinite(C)):
        raise TypeError(
            "moduli must be an ElasticModuli (granresp.elastic_moduli) or its finite (2, 2, 2, 2) tensor C in "
            f"the packing's stress unit, got {type(moduli).__name__} of shape {C.shape}"
        )
    if prestress is None:
        raise ValueError("with a bare tensor C, say which network it is of: prestress=True or False")
    return C * packing.units.stress, bool(prestress)


def sound_speeds(
    packing, moduli, *, mass: str = "unit", prestress: bool | None = None, n_directions: int = SOUND_DIRECTIONS
) -> SoundSpeeds:
    """Longitudinal and transverse sound speeds of ``packing`` from its elastic tensor (module docstring).

    Parameters
    ----------
    packing : Packing
    moduli : ElasticModuli or (2, 2, 2, 2) array
        :func:`granresp.elastic_moduli` of the packing (its prestress is the acoustic tensor's), or the
        energy-convention tensor ``C`` in the packing's stress unit (``ElasticModuli.C``; then give
        ``prestress``).
    mass : {"unit", "area"}
        The mass convention (as :func:`granresp.density_of_states`): of ``rho`` and ``omega_0``.
    prestress : bool, optional
        The network ``C`` is of; with an ``ElasticModuli`` it must agree with its own.
    n_directions : int
        Directions ``q_hat`` (angles ``pi j / n``) the moduli are averaged over.

    Returns
    -------
    SoundSpeeds
        ``c_L``, ``c_T`` in ``<d> omega_0``; ``M_L``, ``M_T`` in the packing's stress unit.

    Raises
    ------
    UnstablePackingError
        An acoustic modulus ``<= 0`` along some direction (a long wave there is unstable: no real
        speed), or no non-rattler.
    ValueError
        An unknown mass convention, a prestress that disagrees with the moduli's.
    """
    checks.packing(packing)
    if mass not in MASS_CONVENTIONS:
        raise ValueError(f"mass must be one of {', '.join(map(repr, MASS_CONVENTIONS))}, got {mass!r}")
    n_dir = checks.integer("n_directions", n_directions, 1)
    C, pre = _tensor(packing, moduli, prestress)
    free = ~np.asarray(packing.rattlers)
    if not free.any() or len(packing.backbone.k) == 0:
        raise UnstablePackingError("the packing has no rigid backbone (every disk a rattler): no sound")
    theta = np.pi * np.arange(n_dir) / n_dir
    q_hat = np.column_stack([np.cos(theta), np.sin(theta)])
    lam = np.linalg.eigvalsh(acoustic_tensor(C, packing.stress, q_hat, pre))  # (n, 2) ascending, internal
    if not np.all(lam > 0):
        j, b = np.unravel_index(np.argmin(lam), lam.shape)
        raise UnstablePackingError(
            f"the acoustic tensor has a modulus {lam[j, b] / packing.units.stress:.3e} "
            f"({packing.units.labels['modulus']}) <= 0 along q_hat at {np.degrees(theta[j]):.1f} deg: a long "
            "wave there is unstable (e.g. a packing unstable to shear at fixed cell), so it has no real speed"
        )
    M_T, M_L = lam.mean(axis=0)
    rho = float(particle_masses(packing, mass)[free].sum() / packing.area)
    omega_0 = frequency_unit(packing, mass)
    speed = packing.units.length * omega_0  # <d> per reduced time unit, internal length / time
    return SoundSpeeds(
        c_L=float(np.sqrt(M_L / rho) / speed),
        c_T=float(np.sqrt(M_T / rho) / speed),
        M_L=float(M_L / packing.units.stress),
        M_T=float(M_T / packing.units.stress),
        density=rho,
        omega_0=omega_0,
        mass=mass,
        prestress=pre,
        n_directions=n_dir,
        anisotropy=float(np.ptp(lam[:, 0]) / M_T),
        units=packing.units,
    )


def bulk_lengths(sound: SoundSpeeds, omega_star: OmegaStar, rtol: float = 1e-9) -> tuple[float, float]:
    """``(l_L, l_T) = (c_L / omega*, c_T / omega*)`` in mean diameters ``<d>``.

    Parameters
    ----------
    sound : SoundSpeeds
        :func:`sound_speeds` of the packing (speeds in ``<d> omega_0``).
    omega_star : OmegaStar
        :func:`granresp.omega_star` of the same packing's :func:`granresp.density_of_states` with the
        same mass convention: its reduced value ``omega* / omega_0`` is used, so both are in the one
        time unit ``1/omega_0``.
    rtol : float
        Relative tolerance on the two ``omega_0`` (the spectrum's, ``omega_star / omega_star_reduced``,
        and the speeds'): another packing or mass convention is refused.

    Returns
    -------
    (float, float)
        ``l_L``, ``l_T`` in ``<d>``.

    Raises
    ------
    ValueError
        ``omega*`` not a positive finite frequency, or the two frequency units disagree.
    """
    if not isinstance(sound, SoundSpeeds) or not isinstance(omega_star, OmegaStar):
        raise TypeError("bulk_lengths takes a SoundSpeeds (sound_speeds) and an OmegaStar (granresp.omega_star)")
    w_red = float(omega_star.omega_star_reduced)
    if not (np.isfinite(w_red) and w_red > 0):
        raise ValueError(f"omega* must be a positive finite frequency, got {w_red!r} omega_0")
    unit = float(omega_star.omega_star) / w_red
    if not abs(unit - sound.omega_0) <= rtol * sound.omega_0:
        raise ValueError(
            f"the spectrum's frequency unit omega_0 = {unit:.6g} is not the sound speeds' {sound.omega_0:.6g}: "
            f"another packing or mass convention (the speeds are in mass={sound.mass!r})"
        )
    return float(sound.c_L / w_red), float(sound.c_T / w_red)

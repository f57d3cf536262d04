"""Wavelength-resolved compliance: the moduli ``M(q)`` from sinusoidal body forces (Baumgarten, Vågberg & Tighe 2017).

Method (Baumgarten, Vågberg & Tighe, "Nonlocal elasticity near jamming in
frictionless soft spheres", PRL 118, 098001 (2017), arXiv:1608.06214). A
periodic body force of wavevector ``q`` and polarisation ``e``
(:class:`~granresp.response.loads.wave_force.WaveForce`) is applied to the
non-rattlers, and the amplitude of the displacement at that wavevector gives
the compliance — no fit. Here the force is complex, ``A e exp(i q . x_i)``
(its ``cos`` and ``sin`` parts are two real right-hand sides, balanced to zero
net force, of the one factorisation of the periodic system, and every ``q`` is
solved at once), and the Fourier amplitude of the displacement along ``e`` is

    u_hat(q) = (1 / N_free) sum_i e . (u_i^cos + i u_i^sin) exp(-i q . x_i)

per unit amplitude ``A`` (internal length / force). ``u_hat = v^H H^+ v /
N_free`` with ``v_i = e exp(i q . x_i)``: real and positive for a stable
packing (the imaginary part is round-off, kept as a check), and independent
of where the wave's nodes fall on the grains — unlike the ``cos``-only
estimate ``(2/N) sum_i u_i . e cos(q . x_i)``, which is wrong by up to a
factor 2 at the zone boundary of a crystal. The continuum twin under the body
force density ``b = A n e exp(i q . x)``, ``n = N_free / area``, has
``M q^2 u_hat = b``, so

    M(q) = n / (q^2 Re u_hat(q)).

For an isotropic solid ``M -> G`` (transverse) and ``K + G`` (longitudinal,
the 2D P-wave modulus) as ``q -> 0`` *for the unstressed network*
(``prestress=False``). The prestress (the ``-(f/r) u_perp^2`` term) enters a
long wave through the rotations it contains: with ``C`` the energy-convention
tensor of :func:`~granresp.response.moduli.elastic_moduli` and the stress
``sigma``, the long-wavelength limit along ``q_hat`` is ``M0 = 1 / (e .
A^-1 . e)`` with the acoustic tensor

    A_ik = C_ijkl q_j q_l + (3/4) (q.sigma.q) delta_ik - (1/4) sigma_ik
           - (1/4) (q_i (sigma q)_k + (sigma q)_i q_k)        (unit q)

(:func:`acoustic_tensor`; from ``u.H.u`` of a long wave ``u = e exp(i q.x)``,
whose displacement gradient ``e q^T`` is a strain plus a rotation: the rotation
costs ``-2 p theta^2`` per area in a prestressed packing and drives no
non-affine relaxation, by force balance). For isotropic ``C`` and ``sigma =
-p I``: ``M0 = G - p/2 = G_phys`` (transverse) and ``M0 = K + G = K_phys +
G_phys`` (longitudinal) — the stress–strain (Birch) moduli of
:func:`~granresp.response.moduli.elastic_moduli`, not ``G``. The triangular
crystal, whose ``M(q)`` is known exactly from its 2x2 dynamical matrix, checks
all of it (``tests/response/test_wave_force.py``).

Units: ``M``, ``M0`` in the packing's stress unit (:attr:`granresp.Packing.units`,
the unit of :func:`~granresp.response.moduli.elastic_moduli`'s ``K`` and ``G`` and
of :attr:`granresp.Packing.reduced_pressure`), ``q`` in ``1/<d>`` and wavelengths
``2 pi / |q|`` in ``<d>``; ``u_hat`` is in internal units (length per unit force,
like :func:`~granresp.response.loads.respond`'s fields). :meth:`Compliance.absolute`
gives everything in internal units.

Crossover: :func:`crossover_wavelength` is the wavelength at which ``M(q)``
leaves ``M0`` by a fraction :data:`CROSSOVER_FRACTION` (10 %), fixed before
looking at any jammed data; :func:`crossover_of` is its statistic on plain arrays
(stored results) and :func:`crossover_ensemble` the same with the bootstrap over
realisations.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..core import checks
from ..core.bootstrap import SEED, bootstrap
from ..core.reprs import one_line
from ..core.units import UnitSystem
from ..linalg.solvers import SolverInfo
from ..linalg.system import linear_system
from .loads.wave_force import (
    POLARISATIONS,
    as_wave_index,
    balanced,
    check_not_uniform,
    polarisation_vectors,
    wave_pattern,
    wavevectors,
)
from .moduli import elastic_moduli

__all__ = [
    "Compliance",
    "Crossover",
    "wave_compliance",
    "acoustic_tensor",
    "long_wavelength_modulus",
    "crossover_wavelength",
    "crossover_of",
    "crossover_ensemble",
    "shell_average",
    "axis_wavevectors",
    "harmonic_wavevectors",
    "CROSSOVER_FRACTION",
]

#: the fraction by which ``M(q)`` must leave its long-wavelength value at the crossover (fixed in
#: advance, before any jammed packing was looked at: a 10 % departure is the usual "beyond a
#: correction" threshold, well above the O(q^2) lattice corrections at the longest wavelengths)
CROSSOVER_FRACTION = 0.1

#: right-hand sides per solve call (bounds the memory of many wavevectors on large packings)
_CHUNK = 128


def axis_wavevectors(n_max: int | None = None, *, harmonics=None) -> np.ndarray:
    """The index pairs ``(n, 0), (0, n)`` along the two cell axes, (2 k, 2) int.

    ``axis_wavevectors(n_max)``: every ``n = 1 ... n_max``, i.e. ``(1, 0), (0, 1), (2, 0), (0, 2), ...,
    (n_max, 0), (0, n_max)``. ``axis_wavevectors(harmonics=(1, 2, 4, 8))``: only those ``n``, in the
    order given (:func:`harmonic_wavevectors`) — log-spaced wavelengths cost far fewer solves than all
    ``n <= n_max``. Give exactly one of the two.

    Wavelengths ``Lx / n`` and ``Ly / n`` along the two cell axes; on a square cell each pair
    ``(n, 0), (0, n)`` is one shell of :func:`crossover_wavelength`.

    Parameters
    ----------
    n_max : int, optional
        Every harmonic ``n = 1 ... n_max``.
    harmonics : sequence of int, optional
        Only these harmonics.

    Returns
    -------
    (2 k, 2) int
        The index pairs.
    """
    if (n_max is None) == (harmonics is None):
        raise ValueError("give either n_max (every n <= n_max) or harmonics (a list of n), not both or neither")
    if harmonics is not None:
        return harmonic_wavevectors(harmonics)
    n = checks.integer("n_max", n_max, 1)
    k = np.arange(1, n + 1)
    out = np.zeros((2 * n, 2), np.int64)
    out[0::2, 0] = k
    out[1::2, 1] = k
    return out


def harmonic_wavevectors(harmonics) -> np.ndarray:
    """``(n, 0), (0, n)`` for each ``n`` of ``harmonics`` (positive integers, each once), (2 k, 2) int.

    The wavelengths ``Lx / n`` and ``Ly / n``; e.g. ``harmonics=(1, 2, 4, 8, 16)`` samples a decade and a
    half of wavelengths with 10 wavevectors where ``axis_wavevectors(16)`` takes 32.

    Parameters
    ----------
    harmonics : sequence of int
        Positive integers, each once, in the order wanted.

    Returns
    -------
    (2 k, 2) int
        The index pairs.
    """
    try:
        items = list(harmonics)
    except TypeError:
        raise ValueError(f"harmonics must be a sequence of positive integers, got {harmonics!r}") from None
    if not items:
        raise ValueError("harmonics must name at least one harmonic n >= 1")
    ns = [checks.integer("harmonics", h, 1) for h in items]
    if len(set(ns)) != len(ns):
        raise ValueError(f"harmonics must name each n once, got {ns}")
    k = np.asarray(ns, np.int64)
    out = np.zeros((2 * len(k), 2), np.int64)
    out[0::2, 0] = k
    out[1::2, 1] = k
    return out


def acoustic_tensor(C, sigma, q_hat, prestress: bool = True) -> np.ndarray:
    """The long-wavelength stiffness ``A(q_hat)`` (k, 2, 2) of a periodic wave (module docstring).

    Parameters
    ----------
    C : (2, 2, 2, 2)
        Energy-convention elastic tensor (:attr:`ElasticModuli.C`, computed with the same ``prestress``).
    sigma : (2, 2)
        Stress (energy convention, negative in compression; :attr:`granresp.Packing.stress`), in the unit of ``C``.
    q_hat : (k, 2) or (2,)
        Unit wavevectors (normalised here).
    prestress : bool
        ``False``: the unstressed network, ``A_ik = C_ijkl q_j q_l`` (no stress terms).

    Returns
    -------
    (k, 2, 2)
        Symmetric; ``M0 = 1 / (e . A^-1 . e)`` is the long-wavelength modulus of polarisation ``e``
        (:func:`long_wavelength_modulus`).
    """
    q = np.atleast_2d(np.asarray(q_hat, float))
    q = q / np.linalg.norm(q, axis=1, keepdims=True)
    A = np.einsum("ijkl,nj,nl->nik", np.asarray(C, float), q, q)
    if prestress:
        s = np.asarray(sigma, float)
        sq = q @ s  # (sigma q)_k, sigma symmetric
        qsq = np.einsum("na,na->n", sq, q)
        A = (
            A
            + 0.75 * qsq[:, None, None] * np.eye(2)[None]
            - 0.25 * s[None]
            - 0.25 * (np.einsum("ni,nk->nik", q, sq) + np.einsum("ni,nk->nik", sq, q))
        )
    return A


def long_wavelength_modulus(C, sigma, q, polarisation: str, prestress: bool = True) -> np.ndarray:
    """``M0 = 1 / (e^T A(q_hat)^-1 e)`` (k,): the ``q -> 0`` limit of ``M(q)`` along each ``q_hat``.

    ``C``, ``sigma`` as :func:`acoustic_tensor` (any one unit: ``M0`` is in it); ``q`` (k, 2) wavevectors
    (only their directions matter); ``e`` as :class:`~granresp.response.loads.wave_force.WaveForce`.
    For an isotropic ``C`` and ``sigma = -p I``: ``G - p/2`` (transverse) or ``K + G`` (longitudinal);
    ``G`` and ``K + G`` with ``prestress=False``.

    Parameters
    ----------
    C : (2, 2, 2, 2)
        Energy-convention elastic tensor.
    sigma : (2, 2)
        Stress, in the unit of ``C``.
    q : (k, 2) or (2,)
        Wavevectors (only their directions matter).
    polarisation : {"transverse", "longitudinal"}
        The force's direction relative to ``q``.
    prestress : bool
        ``False``: the unstressed network.

    Returns
    -------
    (k,) float
        ``M0`` in the unit of ``C``.
    """
    q = np.atleast_2d(np.asarray(q, float))
    e = polarisation_vectors(q, polarisation)
    A = acoustic_tensor(C, sigma, q, prestress)
    return 1.0 / np.einsum("ni,nik,nk->n", e, np.linalg.inv(A), e)


@dataclass(frozen=True, eq=False)
class Compliance:
    """The response of a packing to sinusoidal body forces, one entry per wavevector (module docstring).

    Attributes
    ----------
    index : (k, 2) int
        ``(n, m)``: ``q = 2 pi B (n, m)``, ``B = inv(cell).T``.
    q : (k, 2)
        Wavevectors, ``1/<d>`` (:attr:`units`; internal inverse length after :meth:`absolute`).
    q_norm : (k,)
        ``|q|``, same unit.
    wavelength : (k,)
        ``2 pi / |q|``, ``<d>``.
    direction : (k, 2)
        Unit polarisation ``e``.
    polarisation : str
        ``"transverse"`` or ``"longitudinal"``.
    u_hat : (k,) complex
        Fourier amplitude of the displacement along ``e`` per unit force amplitude (internal length /
        internal force); the imaginary part is round-off.
    u_hat_cross : (k,) complex
        The same along the other polarisation (``z x e``): zero for an isotropic solid, the
        longitudinal–transverse coupling of an anisotropic one.
    M : (k,)
        ``n / (q^2 Re u_hat)``, the wavelength-dependent modulus, in the stress unit of :attr:`units`.
    M0 : (k,)
        Its long-wavelength limit along each ``q_hat`` from the elastic tensor
        (:func:`long_wavelength_modulus`), same unit.
    density : float
        ``n = N_free / area``, in ``1/<d>^2``.
    n_free : int
        Grains forced (the non-rattlers).
    prestress : bool
    units : UnitSystem or None
        The unit system of ``q``, ``wavelength``, ``M``, ``M0``, ``density``; None: internal units.
    solver_info : SolverInfo
        The solve of all ``2 k`` right-hand sides (its residual the largest).
    """

    index: np.ndarray
    q: np.ndarray
    q_norm: np.ndarray
    wavelength: np.ndarray
    direction: np.ndarray
    polarisation: str
    u_hat: np.ndarray
    u_hat_cross: np.ndarray
    M: np.ndarray
    M0: np.ndarray
    density: float
    n_free: int
    prestress: bool
    units: UnitSystem | None
    solver_info: SolverInfo

    @property
    def ratio(self) -> np.ndarray:
        """``M / M0`` (k,), dimensionless."""
        return self.M / self.M0

    @property
    def unit(self) -> str:
        """Name of the unit of ``M`` (``"internal"`` for :meth:`absolute` values)."""
        return self.units.labels["modulus"] if self.units is not None else "internal force/length"

    def absolute(self) -> Compliance:
        """The same in internal units: ``q`` in inverse internal length, ``M`` in internal force / length.

        Returns
        -------
        Compliance
            With ``units=None``.
        """
        u = self.units
        if u is None:
            return self
        return replace(
            self,
            q=self.q / u.length,
            q_norm=self.q_norm / u.length,
            wavelength=self.wavelength * u.length,
            M=self.M * u.stress,
            M0=self.M0 * u.stress,
            density=self.density / u.length**2,
            units=None,
        )

    def as_dict(self) -> dict:
        """The per-wavevector arrays as lists (``M``, ``M0`` in :attr:`unit`), for results files.

        Returns
        -------
        dict
            ``polarisation``, ``index``, ``wavelength``, ``q_norm``, ``M``, ``M0``, ``unit``.
        """
        return {
            "polarisation": self.polarisation,
            "index": self.index.tolist(),
            "wavelength": self.wavelength.tolist(),
            "q_norm": self.q_norm.tolist(),
            "M": self.M.tolist(),
            "M0": self.M0.tolist(),
            "unit": self.unit,
        }

    def __repr__(self) -> str:
        return one_line(
            "Compliance",
            polarisation=self.polarisation,
            k=len(self.M),
            longest=(float(self.wavelength.max()), "<d>" if self.units is not None else "internal"),
            M_longest=(float(self.M[np.argmax(self.wavelength)]), self.unit),
            M0_mean=(float(np.mean(self.M0)), self.unit),
        )


def _indices(qs) -> np.ndarray:
    arr = qs if isinstance(qs, np.ndarray) else None
    try:
        items = list(qs)
    except TypeError:
        items = None
    if items and not isinstance(items[0], (list, tuple, np.ndarray)):
        items = [items]  # one pair
    if arr is not None and arr.ndim == 1:
        items = [list(arr)]
    if not items:
        raise ValueError(f"qs must be one or more integer pairs (n, m), got {qs!r}")
    return np.array([as_wave_index(q) for q in items], np.int64).reshape(-1, 2)


def _merge(infos) -> SolverInfo:
    if len(infos) == 1:
        return infos[0]
    return SolverInfo(
        infos[0].method,
        sum(i.iterations for i in infos),
        max(i.residual for i in infos),
        sum(i.seconds for i in infos),
        all(i.converged for i in infos),
        infos[0].setup_seconds,
    )


def wave_compliance(
    packing,
    qs,
    polarisation: str = "transverse",
    *,
    prestress: bool = True,
    solver: str = "auto",
    tol: float = 1e-10,
    raise_on_fail: bool = True,
    moduli=None,
) -> Compliance:
    """Compliance and moduli ``M(q)`` of ``packing`` at the wavevectors ``qs`` (module docstring).

    One factorisation of the periodic system (:func:`~granresp.linalg.system.linear_system`,
    cached on the packing: the moduli and the loads of the same packing share it) serves every
    wavevector: the ``cos`` and ``sin`` forcings of all of them are solved as ``2 k`` right-hand
    sides.

    Parameters
    ----------
    packing : Packing
        Force-balanced and jammed (checked).
    qs : (k, 2) int, or one pair
        ``(n, m)`` of each wavevector ``q = 2 pi B (n, m)``, ``B = inv(cell).T``
        (:mod:`~granresp.response.loads.wave_force`); none ``(0, 0)``.
    polarisation : {"transverse", "longitudinal"}
    prestress : bool
        Keep the ``-(f/r) u_perp^2`` term (then ``M0`` has the stress terms of :func:`acoustic_tensor`).
    solver : {"auto", "direct", "amg"}
    tol : float
        Relative residual of the solves.
    raise_on_fail : bool
        As :func:`~granresp.response.loads.respond`.
    moduli : ElasticModuli, optional
        ``elastic_moduli(packing, prestress=prestress, solver=solver)`` if already computed (for ``M0``);
        computed here otherwise (three more right-hand sides of the same factorisation).

    Returns
    -------
    Compliance

    Raises
    ------
    ValueError
        A ``q`` that is not an integer pair, is ``(0, 0)``, or takes one value of the wave on every
        grain (a reciprocal vector of a crystal's lattice); an unknown polarisation.
    """
    checks.packing(packing)
    solver, tol = checks.solver_name(solver), checks.tolerance(tol)
    if not isinstance(polarisation, str) or polarisation not in POLARISATIONS:
        raise ValueError(f"polarisation must be one of {', '.join(map(repr, POLARISATIONS))}, got {polarisation!r}")
    index = _indices(qs)
    system = linear_system(packing, prestress=prestress, solver=solver)
    free = system.free
    nf = system.n_free
    q = wavevectors(packing, index)  # (k, 2), internal
    e = polarisation_vectors(q, polarisation)  # (k, 2)
    e_cross = np.stack([-e[:, 1], e[:, 0]], axis=1)
    k = len(q)
    u_hat = np.empty(k, complex)
    u_cross = np.empty(k, complex)
    infos = []
    per = max(_CHUNK // 2, 1)
    for lo in range(0, k, per):  # chunks of wavevectors (memory), each one multi-RHS solve
        sl = slice(lo, min(lo + per, k))
        c, s = wave_pattern(packing, free, q[sl])  # (nf, kc)
        unit = np.concatenate([c, s], axis=1)[:, None, :] * np.concatenate([e[sl], e[sl]], axis=0).T[None]
        rhs = balanced(unit)  # (nf, 2, 2 kc), zero net force
        check_not_uniform(
            np.hypot(*np.split(np.linalg.norm(rhs, axis=(0, 1)), 2)),
            np.hypot(*np.split(np.linalg.norm(unit, axis=(0, 1)), 2)),
            index[sl],
        )
        sol, info = system.solve(rhs.reshape(2 * nf, -1), tol=tol, raise_on_fail=raise_on_fail)
        infos.append(info)
        u = sol.reshape(nf, 2, -1)
        kc = c.shape[1]
        uc, us = u[:, :, :kc], u[:, :, kc:]
        for vec, out in ((e[sl], u_hat), (e_cross[sl], u_cross)):
            pc = np.einsum("iak,ka->ik", uc, vec)  # e . u^cos per grain and wavevector
            ps = np.einsum("iak,ka->ik", us, vec)
            out[sl] = ((pc * c + ps * s).sum(axis=0) + 1j * (ps * c - pc * s).sum(axis=0)) / nf
    qn = np.linalg.norm(q, axis=1)
    density = nf / packing.area
    M_int = density / (qn**2 * u_hat.real)
    if moduli is not None and moduli.prestress != bool(prestress):
        raise ValueError(f"moduli were computed with prestress={moduli.prestress}, the compliance with {prestress}")
    if moduli is None:
        moduli = elastic_moduli(packing, prestress=prestress, solver=solver, tol=tol, raise_on_fail=raise_on_fail)
    m = moduli.absolute()
    M0_int = long_wavelength_modulus(m.C, packing.stress, q, polarisation, prestress)
    units = packing.units
    return Compliance(
        index=index,
        q=q * units.length,
        q_norm=qn * units.length,
        wavelength=2.0 * np.pi / qn / units.length,
        direction=e,
        polarisation=polarisation,
        u_hat=u_hat,
        u_hat_cross=u_cross,
        M=M_int / units.stress,
        M0=M0_int / units.stress,
        density=density * units.length**2,
        n_free=nf,
        prestress=bool(prestress),
        units=units,
        solver_info=_merge(infos),
    )


@dataclass(frozen=True)
class Crossover:
    """The crossover wavelength of :func:`crossover_wavelength`.

    Attributes
    ----------
    wavelength : float
        ``lambda*`` (``<d>``, the unit of :attr:`Compliance.wavelength`); NaN when not bracketed
        by the wavelengths probed (see :func:`crossover_wavelength`).
    ci : (float, float)
        95 % bootstrap interval over realisations (NaN, NaN for one).
    fraction : float
        The departure ``|M / M0 - 1|`` that defines it.
    realisations : int
    n_finite : int
        Bootstrap replicas with a bracketed crossover.
    """

    wavelength: float
    ci: tuple
    fraction: float
    realisations: int
    n_finite: int


def _shells(q_norm, rtol=1e-6):
    """Shell label of each |q| (equal within ``rtol``), shells ordered by decreasing wavelength."""
    order = np.argsort(q_norm, kind="stable")
    qs = q_norm[order]
    new = np.r_[True, np.diff(qs) > rtol * qs[1:]]
    lab = np.empty(len(q_norm), np.int64)
    lab[order] = np.cumsum(new) - 1
    return lab


def _crossing(wavelength, deviation, fraction) -> float:
    """First crossing of ``fraction`` from the longest wavelength; NaN if none.

    Interpolated linearly in ``log deviation`` against ``log lambda`` — exact for a deviation that
    goes as a power of the wavelength (gradient elasticity: ``|M/M0 - 1| ~ (l q)^2``), which the
    log-spaced harmonics of a coarse grid would otherwise bias by several per cent, differently in
    cells of different sides — and linearly in the deviation where the shell before is at 0."""
    above = np.flatnonzero(deviation >= fraction)
    if len(above) == 0 or above[0] == 0:
        return float("nan")
    s = above[0]
    d0, d1 = deviation[s - 1], deviation[s]
    if d0 > 0:
        t = (np.log(fraction) - np.log(d0)) / (np.log(d1) - np.log(d0))
    else:
        t = (fraction - d0) / (d1 - d0)
    l0, l1 = np.log(wavelength[s - 1]), np.log(wavelength[s])
    return float(np.exp(l0 + t * (l1 - l0)))


def _fraction(fraction) -> float:
    fraction = checks.real("fraction", fraction)
    if not 0.0 < fraction < 1.0:
        raise ValueError(f"fraction must be in (0, 1), got {fraction!r}")
    return fraction


def _wavelength_ratios(wavelength, ratios):
    lam = np.asarray(wavelength, float)
    r = np.asarray(ratios, float)
    if r.ndim == 1:
        r = r[None]
    if lam.ndim != 1 or len(lam) == 0 or r.ndim != 2 or r.shape[1] != len(lam) or len(r) == 0:
        raise ValueError(
            f"need wavelength (k,) and ratios (R, k) with k >= 1 and R >= 1, got {lam.shape} and {np.shape(ratios)}"
        )
    if not np.all(np.isfinite(lam) & (lam > 0)):
        raise ValueError("wavelengths must be finite and > 0")
    return lam, r


def shell_average(wavelength, values) -> tuple:
    """Shells of equal wavelength (relative tolerance 1e-6) and the mean of ``values`` over each.

    Parameters
    ----------
    wavelength : (k,)
        Wavelengths (any one unit, e.g. ``<d>``).
    values : (k,) or (R, k)
        One value per wavelength (per row: e.g. ``M / M0`` of each realisation).

    Returns
    -------
    shell_wavelength : (s,)
        The shells' wavelengths, longest first.
    shell_mean : (s,) or (R, s)
        The mean of ``values`` over each shell (per row).
    """
    lam = np.asarray(wavelength, float)
    v = np.asarray(values, float)
    if lam.ndim != 1 or v.shape[-1:] != lam.shape or v.ndim > 2:
        raise ValueError(f"need wavelength (k,) and values (k,) or (R, k), got {lam.shape} and {v.shape}")
    lab = _shells(1.0 / lam)
    ns = int(lab.max()) + 1
    counts = np.bincount(lab, minlength=ns)
    lam_s = np.bincount(lab, lam, minlength=ns) / counts
    if v.ndim == 1:
        return lam_s, np.bincount(lab, v, minlength=ns) / counts
    return lam_s, np.array([np.bincount(lab, row, minlength=ns) / counts for row in v]).reshape(len(v), ns)


def crossover_of(wavelength, ratios, fraction: float = CROSSOVER_FRACTION) -> float:
    """The crossover wavelength of arrays: where the shell-mean ``M / M0`` first leaves 1 by ``fraction``.

    The statistic of :func:`crossover_wavelength` on plain arrays (e.g. stored results): ``ratios`` is
    averaged over the realisations, then over each shell of equal wavelength (relative tolerance 1e-6);
    from the longest wavelength down, the first shell with ``|r - 1| >= fraction`` and the one before it
    bracket ``lambda*``, interpolated log–log (exact for a power-law departure; ``_crossing``).

    Parameters
    ----------
    wavelength : (k,)
        Wavelength of each wavevector (``<d>`` for :attr:`Compliance.wavelength`; ``lambda*`` is in
        the same unit).
    ratios : (R, k) or (k,)
        ``M / M0`` of each realisation at each wavevector (dimensionless).
    fraction : float
        The departure, in (0, 1); default :data:`CROSSOVER_FRACTION`.

    Returns
    -------
    float
        ``lambda*``; NaN when not bracketed: no shell departs by ``fraction`` (the crossover lies
        below the shortest wavelength) or the longest already does (it lies beyond the cell).
    """
    lam, r = _wavelength_ratios(wavelength, ratios)
    return _crossover(lam, r, _fraction(fraction))


def _crossover(lam, ratios, fraction) -> float:
    lab = _shells(1.0 / lam)
    ns = int(lab.max()) + 1
    counts = np.bincount(lab, minlength=ns)
    lam_s = np.bincount(lab, lam, minlength=ns) / counts
    r = ratios.mean(axis=0)
    dev = np.abs(np.bincount(lab, r, minlength=ns) / counts - 1.0)
    return _crossing(lam_s, dev, fraction)


def crossover_ensemble(
    wavelength, ratios, fraction: float = CROSSOVER_FRACTION, *, n_boot: int = 200, seed=SEED
) -> Crossover:
    """:func:`crossover_of` over realisations with its bootstrap interval: :func:`crossover_wavelength` on arrays.

    Parameters
    ----------
    wavelength : (k,)
        Wavelength of each wavevector (e.g. the mean over the realisations, as
        :func:`crossover_wavelength` takes it), ``<d>``.
    ratios : (R, k)
        ``M / M0`` per realisation and wavevector.
    fraction : float
        As :func:`crossover_of`.
    n_boot : int
        Bootstrap replicas over the ``R`` realisations (:func:`granresp.core.bootstrap.bootstrap`,
        expanded percentile interval); unused for one realisation (interval NaN, NaN).
    seed : int or numpy.random.Generator
        Bootstrap seed (:mod:`granresp.core.bootstrap`).

    Returns
    -------
    Crossover
    """
    lam, r = _wavelength_ratios(wavelength, ratios)
    fraction = _fraction(fraction)

    def statistic(groups):
        return _crossover(lam, r[groups[0]], fraction)

    n = len(r)
    if n == 1:
        return Crossover(statistic([np.arange(1)]), (float("nan"), float("nan")), fraction, 1, 0)
    value, ci, n_finite = bootstrap([n], statistic, n_boot=n_boot, seed=seed)
    return Crossover(value, ci, fraction, n, n_finite)


def crossover_wavelength(
    compliance, modulus_q0=None, fraction: float = CROSSOVER_FRACTION, *, n_boot: int = 200, seed=SEED
) -> Crossover:
    """The wavelength ``lambda* = 2 pi / |q|`` at which ``M(q)`` leaves its long-wavelength value by ``fraction``.

    The wavevectors are grouped in shells of equal ``|q|`` (relative tolerance 1e-6; e.g. ``(n, 0)`` and
    ``(0, n)`` of a square cell), ``r = M / M0`` is averaged over each shell (and over the realisations),
    and from the longest wavelength down the first shell with ``|r - 1| >= fraction`` and the one before
    it bracket ``lambda*``, interpolated log–log (exact for a power-law departure). NaN when no shell departs by
    ``fraction`` (the crossover lies below the shortest wavelength probed) or the longest already does
    (it lies beyond the cell: use a larger packing). The statistic is :func:`crossover_of` (and the
    whole computation :func:`crossover_ensemble`) on the compliances' arrays.

    Parameters
    ----------
    compliance : Compliance or sequence of Compliance
        One packing, or several realisations at the same wavevector indices (e.g. one pressure).
    modulus_q0 : float or (k,) array; for several realisations a sequence of those, one per realisation; optional
        The long-wavelength value(s) ``M0`` in the unit of ``Compliance.M``; default each
        compliance's own :attr:`Compliance.M0` (from its elastic tensor, along each ``q_hat``). With
        several realisations a sequence as long as the realisations is read as one value per
        realisation, anything else as one value for all.
    fraction : float
        The departure, in (0, 1); default :data:`CROSSOVER_FRACTION` = 0.1, fixed in advance (not tuned
        on jammed data).
    n_boot : int
        Bootstrap replicas over realisations (:func:`granresp.core.bootstrap.bootstrap`, expanded
        percentile interval); unused for one packing.
    seed : int or numpy.random.Generator
        Bootstrap seed (:mod:`granresp.core.bootstrap`).

    Returns
    -------
    Crossover
    """
    comps = [compliance] if isinstance(compliance, Compliance) else list(compliance)
    if not comps or not all(isinstance(c, Compliance) for c in comps):
        raise TypeError("compliance must be a Compliance or a sequence of them (from wave_compliance)")
    fraction = _fraction(fraction)
    idx0 = comps[0].index
    if any(c.index.shape != idx0.shape or not np.array_equal(c.index, idx0) for c in comps):
        raise ValueError("every realisation needs the same wavevector indices (n, m), in the same order")
    if modulus_q0 is None:
        m0 = [c.M0 for c in comps]
    elif len(comps) > 1 and np.ndim(modulus_q0) >= 1 and len(modulus_q0) == len(comps):
        m0 = [np.broadcast_to(np.asarray(v, float), c.M.shape) for v, c in zip(modulus_q0, comps)]
    else:
        m0 = [np.broadcast_to(np.asarray(modulus_q0, float), c.M.shape) for c in comps]
    ratios = np.array([c.M / v for c, v in zip(comps, m0)])  # (R, k)
    lam = np.mean([c.wavelength for c in comps], axis=0)
    return crossover_ensemble(lam, ratios, fraction, n_boot=n_boot, seed=seed)

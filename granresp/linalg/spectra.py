"""Vibrational modes of a packing: the density of states D(omega), participation ratios, omega*.

The harmonic vibrations of a packing about its minimum have squared frequencies
``lambda = omega^2``, the eigenvalues of the mass-weighted dynamical matrix

    D = M^(-1/2) H M^(-1/2)

of the non-rattlers (:func:`granresp.linalg.hessian.dynamical_matrix`, paper Eq. 1,
with the prestress term ``-(f/r) u_perp^2`` unless ``prestress=False``).

What is counted. Rattlers are left out (their ``2 N_rattlers`` degrees of freedom
are zero modes of no interest), and so are the ``d = 2`` global translations of
the periodic cell (zero modes by symmetry; in mass-weighted coordinates the
vectors ``sqrt(m_i) e_x`` and ``sqrt(m_i) e_y``, projected out exactly). Every
method therefore describes the ``n_modes = 2 N_nr - 2`` non-trivial modes,
``N_nr = N - N_rattlers``, and the result says how many it excluded
(``n_rattlers``, ``n_translations``). Any further zero mode (a floppy mode) is
among the ``n_modes`` at ``omega = 0`` and counted in ``n_zero``. A negative
``lambda`` (a packing that is a saddle, not a minimum) has no real frequency:
it is refused with :class:`~granresp.core.errors.UnstablePackingError` (the exact
count comes from the inertia of ``D + tau I``, Sylvester's law), never turned
into a NaN.

Masses and units. ``mass="unit"``: every disk has mass 1; ``mass="area"``: mass
``pi R_i^2`` (density 1 per unit area of the packing's length unit). Frequencies
are then in ``1/time`` with the time unit ``sqrt(mass unit / stiffness unit)``,
the stiffness unit being the packing's internal force / length (what
``Contacts.k`` is in: e.g. ``eps / <d>^2`` of a packing of :func:`granresp.jam`
with O'Hern's law, where ``<d> = 1``). To compare packings of different laws and
pressures every result also gives ``omega_0 = sqrt(k_mean / m_mean)`` (mean
backbone contact stiffness ``V''``, mean non-rattler mass) and the reduced
frequencies ``omega / omega_0``.

Methods.

* ``"dense"``: LAPACK ``eigh`` of the dense ``D`` (all eigenvalues and
  eigenvectors; N up to a few thousand). The translations are moved to the top
  of the spectrum (``D + c T T^T``, ``c`` above the Gershgorin bound) and
  dropped, so they are identified exactly. Gives every frequency and its
  participation ratio ``P = (sum_i |e_i|^2)^2 / (N_nr sum_i |e_i|^4)`` (``e_i``
  the 2-vector of particle ``i`` in the normalised mass-weighted eigenvector;
  ``P ~ 1`` extended, ``P ~ 1/N_nr`` localised).
* ``"kpm"``: the kernel polynomial method (Weisse, Wellein, Alvermann and
  Fehske, Rev. Mod. Phys. 78, 275 (2006)): Chebyshev moments
  ``mu_n = < r | T_n(X) | r >`` of ``X = 2 D / lambda_b - 1`` (``lambda_b`` an
  upper bound of the spectrum from Lanczos) by the three-term recursion and a
  stochastic trace over ``n_vectors`` random Gaussian vectors (projected off
  the translations and normalised; seeded, so deterministic), with the Jackson
  kernel against Gibbs oscillations. Costs ``moments / 2`` sparse products with
  a block of vectors; memory a few vectors. The interval is pinned at ``[0, lambda_b]``:
  ``lambda = 0`` is the exact bottom of the spectrum once the translations are projected
  out and the inertia has shown no negative mode. That is what resolves low frequencies:
  the Jackson kernel's width in ``x`` is ``(pi/M) sqrt(1 - x^2)``, which at ``lambda << lambda_b``
  is ``delta omega ~ pi omega_b / (2M)``, uniform in omega. The issue's warning,
  ``delta omega ~ pi lambda_max / (2 M omega)``, is the resolution of the textbook interval with
  a margin ``eps`` below zero, ``delta omega ~ (pi omega_b / 2M) sqrt(1 + eps / omega^2)``,
  which blurs everything below ``omega ~ sqrt(eps)``. Two reconstructions of the same moments
  (``kpm_variable``):

  - ``"omega"`` (default): the "doubled" matrix ``[[0, B], [B^T, 0]]`` with ``B B^T = D`` has
    eigenvalues ``+-omega``; its upper-block trace needs only the even Chebyshev polynomials
    of ``s = omega / omega_b``, and ``T_2n(s) = T_n(2 s^2 - 1) = T_n(X)``: the moments of ``X``
    *are* the even moments in ``s``, so no ``B`` is ever formed. The density is rebuilt in ``s``
    with a Jackson kernel of order ``2M`` (resolution ``pi omega_b / (2M)`` everywhere).
  - ``"lambda"``: the textbook density in ``lambda`` (Jackson kernel of order ``M``), mapped to
    omega. On the pinned interval it is the same expansion (``rho_x dx = rho_s ds`` term by
    term) with the kernel coefficients ``g_n^(M)`` instead of ``g_2n^(2M)``, equal to ``O(1/M)``:
    the two give the same omega* to 1e-4 relative on every packing measured.
* ``"lanczos"``: the lowest ``n_low`` modes exactly (shift-invert Lanczos, ARPACK,
  on the factorisation of ``D + tau I``, which also gives the inertia), and
  KPM (``kpm_variable``) on the rest of the spectrum, its random vectors
  projected off those modes and the translations. Exact frequencies and
  participation ratios of the low modes (the Debye regime and the quasi-
  localised modes), KPM above.
* ``"auto"``: dense up to :data:`AUTO_DENSE_MAX_PARTICLES` non-rattlers, else kpm.

:func:`mode_counts` gives the exact number of modes below any frequency from the inertia of
``D - omega^2 I`` (one sparse factorisation each): the reference where dense ``eigh`` cannot go.

Accuracy and cost, measured with ``validation/benchmarks/bench_spectra.py`` (Hertz, p = 1e-2,
2 cores; the jackknife of :func:`omega_star` gives the stochastic error of each kpm result):

* dense, N = 4096: 76 s, 2.3 GB with eigenvectors; 36 s, 1.2 GB without. N = 1024: 1 s.
* kpm, N = 4e4 (M = 2048, 27 vectors): 22 s, 0.5 GB peak; against exact inertia counts the
  cumulative is within 6e-4 and omega* within 1.7 % (0.5 % with 108 vectors, 85 s).
  lanczos at N = 4e4 (256 exact modes, only up to omega*/3.6 there): 137 s, 1.3 GB.
* against dense, N = 1024, 25 seed sets (M = 1024): lanczos omega* error sd 0.5 % (max 1.3 %),
  kpm sd 2.2 % (max 8.5 %: at this N few modes set omega*, so the stochastic trace matters),
  Kolmogorov distance <= 0.003 for both; N = 4096, 3 sets: both within 0.6 %, distance <= 0.0013.
* the pinned interval against the textbook one (margin 1 % of lambda_b below 0), same vectors,
  N = 1024, M = 2048: at p = 1e-4 (omega* ~ omega_b / 100) omega* error sd 0.8 % against 6.7 %
  (max 12 %); at p = 1e-2 the same.

omega*. :func:`omega_star` is the onset of the plateau of D(omega) above the
Debye regime (Silbert, Liu and Nagel, PRL 95, 098301 (2005): omega* ~ Delta z).
Its definition is fixed in advance for any spectrum, crystal or jammed (see
:func:`omega_star`): D smoothed by a Gaussian of relative width ``smoothing``
in ``ln omega``; plateau ``D_p`` = median of that over the middle half of the
modes (between the 25 % and 75 % quantiles of omega); omega* = where D, coming
down from the plateau window, first falls below ``D_p / 2``.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np
import scipy.linalg as sla
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import reverse_cuthill_mckee

from ..core.errors import UnstablePackingError
from ..core.reprs import one_line
from .hessian import dof_index, dynamical_matrix
from .solvers import DirectSolver
from .system import check_packing

__all__ = [
    "VibrationalSpectrum",
    "OmegaStar",
    "density_of_states",
    "omega_star",
    "mode_counts",
    "particle_masses",
    "frequency_unit",
    "chebyshev_moments",
    "jackson_kernel",
    "DOS_METHODS",
    "MASS_CONVENTIONS",
    "AUTO_DENSE_MAX_PARTICLES",
]

#: the methods of :func:`density_of_states`
DOS_METHODS = ("auto", "dense", "kpm", "lanczos")
#: the mass conventions: every disk of mass 1, or mass = disk area (density 1)
MASS_CONVENTIONS = ("unit", "area")
#: ``method="auto"`` diagonalises densely up to this many non-rattlers, KPM above (measured,
#: eigenvectors included: dense 10 s against kpm 23 s at N = 2048, 72 s against 18 s at 4096)
AUTO_DENSE_MAX_PARTICLES = 2048
#: ``n_vectors=None``: enough random vectors that ``n_vectors x n_modes`` >= this (and at least 16)
KPM_SAMPLES = 2**21
#: groups of random vectors kept apart for the jackknife error of omega*
JACKKNIFE_GROUPS = 8
#: relative margin on the Lanczos estimate of the largest eigenvalue (above its residual bound)
BOUND_MARGIN = 0.01


# -------------------------------------------------------------------------- results


@dataclass(frozen=True, eq=False)
class VibrationalSpectrum:
    """Density of states of the non-trivial vibrational modes of a packing (see module docstring).

    Frequencies ``omega`` are in ``1/time`` of the packing's internal units with the
    mass convention ``mass`` (module docstring); divide by ``omega_0`` for reduced
    frequencies (:attr:`omega_reduced`).

    Attributes
    ----------
    method : str
        ``"dense"``, ``"kpm"`` or ``"lanczos"`` (the one used, ``"auto"`` resolved).
    omega : (k,) float
        Frequencies computed exactly, ascending: all ``n_modes`` (dense), the lowest
        ``n_low`` (lanczos), none (kpm).
    participation : (k,) float
        Participation ratio of each mode of ``omega`` (in ``(0, 1]``).
    omega_edges : (bins + 1,) float
        Edges of the frequency grid, ``linspace(0, omega_max, bins + 1)``.
    omega_grid : (bins,) float
        Its bin centres.
    dos : (bins,) float
        ``D(omega)``: the fraction of the ``n_modes`` modes per unit frequency in each bin
        (bin averages; dense: the histogram). ``sum(dos * diff(omega_edges))`` is the fraction
        of modes below ``omega_max`` (1 when ``omega_max`` is above the spectrum).
    cdf : (bins + 1,) float
        Fraction of the ``n_modes`` modes with frequency <= each edge.
    omega_0 : float
        ``sqrt(k_mean / m_mean)``: mean backbone contact stiffness ``V''`` over mean mass.
    omega_bound : float
        ``sqrt(lambda_b)``, the upper bound of the spectrum the method used (dense: the
        largest frequency).
    resolution : float
        Frequency resolution of the KPM kernel at the low end of the spectrum,
        ``pi omega_bound / (2M)`` (either ``kpm_variable``); 0 for dense.
    n_modes : int
        Non-trivial modes described: ``2 N_nr - 2``.
    n_rattlers : int
        Rattlers left out (with their ``2 n_rattlers`` zero modes).
    n_translations : int
        Global translations left out (2).
    n_zero : int
        Modes among ``n_modes`` with ``|lambda| <= zero_tol`` (floppy modes; -1 when not
        determined, kpm).
    zero_tol : float
        Absolute tolerance on ``lambda`` for zero and negative modes (``zero_rtol x lambda_b``).
    mass : str
        ``"unit"`` or ``"area"``.
    prestress : bool
        Whether the ``-(f/r) u_perp^2`` term is in ``D``.
    moments : (M,) float
        Chebyshev moments ``mu_n`` of ``X = 2 D / omega_bound^2 - 1`` (normalised, ``mu_0 = 1``)
        over the modes KPM describes; empty for dense.
    moment_groups : (G, M) float
        The same over each of ``G = min(JACKKNIFE_GROUPS, n_vectors)`` disjoint groups of the
        random vectors (``moments`` is their size-weighted mean): the jackknife of
        :func:`omega_star`'s stochastic error. Empty for dense.
    kpm_weight : float
        Fraction of ``n_modes`` described by the moments (1 for kpm, ``1 - n_low / n_modes``
        for lanczos, 0 for dense).
    kpm_variable : str
        ``"omega"`` or ``"lambda"`` (``""`` for dense).
    n_vectors : int
        Random vectors of the stochastic trace (0 for dense).
    seed : int
        Their seed.
    seconds : float
        Wall time of the computation.
    """

    method: str
    omega: np.ndarray
    participation: np.ndarray
    omega_edges: np.ndarray
    omega_grid: np.ndarray
    dos: np.ndarray
    cdf: np.ndarray
    omega_0: float
    omega_bound: float
    resolution: float
    n_modes: int
    n_rattlers: int
    n_translations: int
    n_zero: int
    zero_tol: float
    mass: str
    prestress: bool
    moments: np.ndarray = field(default_factory=lambda: np.zeros(0))
    moment_groups: np.ndarray = field(default_factory=lambda: np.zeros((0, 0)))
    kpm_weight: float = 0.0
    kpm_variable: str = ""
    n_vectors: int = 0
    seed: int = 0
    seconds: float = 0.0

    def __repr__(self) -> str:
        return one_line(
            "VibrationalSpectrum",
            method=self.method,
            n_modes=int(self.n_modes),
            n_rattlers=int(self.n_rattlers),
            omega_0=float(self.omega_0),
            omega_bound=float(self.omega_bound),
            bins=len(self.dos),
            mass=self.mass,
            prestress=self.prestress,
        )

    @property
    def n_excluded(self) -> int:
        """Degrees of freedom not described: ``2 n_rattlers + n_translations`` (``n_modes + n_excluded = 2N``)."""
        return 2 * int(self.n_rattlers) + int(self.n_translations)

    @property
    def omega_reduced(self) -> np.ndarray:
        """``omega / omega_0`` (dimensionless)."""
        return self.omega / self.omega_0

    @property
    def omega_grid_reduced(self) -> np.ndarray:
        """``omega_grid / omega_0`` (dimensionless)."""
        return self.omega_grid / self.omega_0

    @property
    def dos_reduced(self) -> np.ndarray:
        """``D`` per unit reduced frequency: ``dos x omega_0`` (integrates to 1 over ``omega_grid_reduced``)."""
        return self.dos * self.omega_0

    def cumulative(self, omega) -> np.ndarray:
        """Fraction of the ``n_modes`` modes with frequency <= ``omega`` (any shape, raw units).

        Exact counts for the exactly computed modes; for the KPM part the analytic
        integral of the kernel-smoothed density (no grid involved).

        Parameters
        ----------
        omega : float or ndarray
            Frequencies (raw units), any shape.

        Returns
        -------
        ndarray
            The fraction, of ``omega``'s shape.
        """
        return _cumulative(
            self.omega, self.n_modes, self.moments, self.kpm_weight, self.omega_bound, self.kpm_variable, omega
        )

    def summary(self) -> dict:
        """Plain-Python scalars, for reports.

        Returns
        -------
        dict
            Method, mode counts, ``omega_0`` and the other scalars of the spectrum.
        """
        return {
            "method": self.method,
            "n_modes": int(self.n_modes),
            "n_rattlers": int(self.n_rattlers),
            "n_translations": int(self.n_translations),
            "n_zero": int(self.n_zero),
            "omega_0": float(self.omega_0),
            "omega_bound": float(self.omega_bound),
            "resolution": float(self.resolution),
            "mass": self.mass,
            "prestress": bool(self.prestress),
            "kpm_variable": self.kpm_variable,
            "moments": len(self.moments),
            "n_vectors": int(self.n_vectors),
            "seconds": float(self.seconds),
        }


@dataclass(frozen=True)
class OmegaStar:
    """The onset frequency omega* of the plateau of D(omega) (see :func:`omega_star`).

    Attributes
    ----------
    omega_star : float
        omega* in raw frequency units (those of the spectrum).
    omega_star_reduced : float
        ``omega_star / omega_0``.
    error : float
        Standard error of ``omega_star`` from the stochastic trace (raw units): the jackknife
        over the spectrum's groups of random vectors (``moment_groups``); 0 when nothing is
        stochastic (dense). Not included: the kernel's bias (``resolution``) and the
        packing's own sample noise.
    plateau : float
        The plateau value ``D_p`` (fraction of modes per raw frequency unit).
    window : tuple of float
        The frequencies between which the plateau was taken (raw units).
    level, smoothing : float
        The definition's parameters (:func:`omega_star`).
    resolution : float
        The spectrum's frequency resolution (0 for dense).
    resolved : bool
        ``omega_star >= 5 resolution``: the method resolves D(omega) at omega*.
    """

    omega_star: float
    omega_star_reduced: float
    error: float
    plateau: float
    window: tuple
    level: float
    smoothing: float
    resolution: float
    resolved: bool


# -------------------------------------------------------------------------- KPM kernels


def jackson_kernel(n: int) -> np.ndarray:
    """Jackson damping factors ``g_k``, ``0 <= k < n`` (Weisse et al. 2006, Eq. 71).

    Parameters
    ----------
    n : int
        Number of moments, >= 1.

    Returns
    -------
    (n,) float
        The factors ``g_k``.
    """
    if n < 1:
        raise ValueError(f"the Jackson kernel needs at least one moment, got {n}")
    k = np.arange(n)
    q = np.pi / (n + 1)
    return ((n - k + 1) * np.cos(q * k) + np.sin(q * k) / np.tan(q)) / (n + 1)


def chebyshev_moments(A, vectors, n_moments: int, scale: float, shift: float = 0.0) -> np.ndarray:
    """Chebyshev moments ``v^T T_n(X) v`` of ``X = (A - shift I) / scale`` for each column ``v``.

    Parameters
    ----------
    A : sparse or dense (n, n), symmetric
        The spectrum of ``X`` must lie in ``[-1, 1]``.
    vectors : (n, R) float
        Start vectors (not normalised here).
    n_moments : int
        Moments ``n = 0 .. n_moments - 1``, from ``ceil(n_moments / 2)`` products with ``A`` by the
        doubling identities ``mu_2k = 2 <T_k|T_k> - mu_0``, ``mu_2k+1 = 2 <T_k+1|T_k> - mu_1``.
    scale, shift : float

    Returns
    -------
    (R, n_moments) float
        ``mu[r, n] = vectors[:, r] . T_n(X) vectors[:, r]``.
    """
    V = np.asarray(vectors, float)
    if V.ndim == 1:
        V = V[:, None]
    n_moments = int(n_moments)
    if n_moments < 2:
        raise ValueError(f"need at least 2 Chebyshev moments, got {n_moments}")
    n = V.shape[0]
    if sp.issparse(A):
        X = (sp.csr_matrix(A, dtype=float) - shift * sp.identity(n, format="csr")) / scale
        X2 = (2.0 * X).tocsr()
        X = X.tocsr()
    else:
        X = (np.asarray(A, float) - shift * np.eye(n)) / scale
        X2 = 2.0 * X

    def dots(a, b):
        return np.einsum("ir,ir->r", a, b)

    mu = np.zeros((V.shape[1], n_moments))
    t0 = V
    t1 = X @ V
    mu[:, 0] = dots(t0, t0)
    mu[:, 1] = dots(t1, t0)
    # with T_k and T_k+1 at hand: mu_2k and mu_2k+1
    k = 1
    while 2 * k < n_moments:
        mu[:, 2 * k] = 2.0 * dots(t1, t1) - mu[:, 0]
        if 2 * k + 1 < n_moments:
            t2 = X2 @ t1
            t2 -= t0
            mu[:, 2 * k + 1] = 2.0 * dots(t2, t1) - mu[:, 1]
            t0, t1 = t1, t2
        k += 1
    return mu


def _damped(moments, variable):
    """Kernel-damped coefficients: (orders, coefficients) of the expansion in the variable's polynomials."""
    M = len(moments)
    if variable == "lambda":
        return np.arange(M), jackson_kernel(M) * moments
    # omega: the moments of X are the even moments in s = omega/omega_b; Jackson kernel of order 2M in s
    return 2 * np.arange(M), jackson_kernel(2 * M)[0::2] * moments


def _kpm_cdf(moments, omega_b, omega, variable, chunk=4096):
    """Fraction of the KPM-described modes with frequency <= ``omega`` (analytic integral)."""
    w = np.clip(np.asarray(omega, float), 0.0, omega_b)
    flat = w.ravel()
    out = np.empty(flat.shape)
    orders, c = _damped(moments, variable)
    n = orders[1:]
    for a in range(0, len(flat), chunk):
        s = flat[a : a + chunk] / omega_b
        if variable == "lambda":
            th = np.arccos(np.clip(2.0 * s**2 - 1.0, -1.0, 1.0))
            # F(x) = c0 (1 - theta/pi) - (2/pi) sum c_n sin(n theta) / n
            out[a : a + chunk] = c[0] * (1.0 - th / np.pi) - (2.0 / np.pi) * (np.sin(np.outer(th, n)) @ (c[1:] / n))
        else:
            th = np.arccos(np.clip(s, -1.0, 1.0))
            # F(s) - F(-s) of the symmetric density in s: c0 (1 - 2 theta/pi) - (4/pi) sum c_2k sin(2k theta)/(2k)
            out[a : a + chunk] = c[0] * (1.0 - 2.0 * th / np.pi) - (4.0 / np.pi) * (
                np.sin(np.outer(th, n)) @ (c[1:] / n)
            )
    return np.clip(out, 0.0, 1.0).reshape(w.shape)


def _cumulative(omega_exact, n_modes, moments, weight, omega_b, variable, omega):
    """Exact counts of ``omega_exact`` plus ``weight`` x the KPM cumulative (see VibrationalSpectrum.cumulative)."""
    w = np.asarray(omega, float)
    out = np.zeros(w.shape)
    if len(omega_exact):
        out += np.searchsorted(omega_exact, w, side="right") / n_modes
    if weight > 0:
        out += weight * _kpm_cdf(moments, omega_b, w, variable)
    return out


def _kpm_resolution(omega_b, M):
    """Jackson-kernel frequency resolution at the low end of the spectrum, ``pi omega_b / (2M)``.

    For ``kpm_variable="omega"`` the kernel's width in ``s = omega / omega_b`` is ``pi / (2M)``
    everywhere; for ``"lambda"`` its width in ``x`` is ``(pi / M) sqrt(1 - x^2)``, which at
    ``lambda << lambda_b`` is the same in ``omega`` (``sqrt(1 - x^2) ~ 2 omega / omega_b``).
    """
    return float(np.pi * omega_b / (2 * M))


# -------------------------------------------------------------------------- the matrix


def particle_masses(packing, mass: str = "unit") -> np.ndarray:
    """The mass of every disk (N,) in the convention ``mass`` (module docstring: masses and units).

    ``"unit"``: 1 each; ``"area"``: ``pi R_i^2`` (internal length^2: density 1 per unit area).

    Parameters
    ----------
    packing : Packing
        The packing.
    mass : {"unit", "area"}
        The mass convention (:data:`MASS_CONVENTIONS`).

    Returns
    -------
    (N,) float
        The masses.
    """
    if mass not in MASS_CONVENTIONS:
        raise ValueError(f"mass must be one of {', '.join(map(repr, MASS_CONVENTIONS))}, got {mass!r}")
    if mass == "unit":
        return np.ones(packing.n)
    return np.pi * np.asarray(packing.radii, float) ** 2


def frequency_unit(packing, mass: str = "unit") -> float:
    """``omega_0 = sqrt(k_mean / m_mean)``: the frequency unit of :func:`density_of_states`'s reduced values.

    ``k_mean`` the mean contact stiffness ``V''`` of the backbone (internal force / length), ``m_mean``
    the mean mass of the non-rattlers (convention ``mass``, :func:`particle_masses`); ``omega_0`` in
    ``1/time`` of the internal units, time ``sqrt(mass / (force / length))``. The reduced time unit is
    ``1/omega_0``.

    Parameters
    ----------
    packing : Packing
        The packing.
    mass : {"unit", "area"}
        The mass convention.

    Returns
    -------
    float
        ``omega_0``.
    """
    free = ~np.asarray(packing.rattlers)
    return _omega_0(packing.backbone, particle_masses(packing, mass)[free])


def _omega_0(backbone, m_free) -> float:
    return float(np.sqrt(np.mean(backbone.k) / np.mean(m_free)))


def _weighted_matrix(packing, prestress, mass):
    """(D, w, T, omega_0): mass-weighted dynamical matrix of the non-rattlers, ``1/sqrt(m)`` per dof,
    orthonormal mass-weighted translations (2 n_dof, 2), and the frequency scale."""
    free = ~np.asarray(packing.rattlers)
    c = packing.backbone
    H = dynamical_matrix(c, dof_index(free), prestress=prestress)
    m = particle_masses(packing, mass)[free]
    w = np.repeat(1.0 / np.sqrt(m), 2)
    S = sp.diags(w)
    D = (S @ H @ S).tocsr()
    D = ((D + D.T) * 0.5).tocsr()  # exactly symmetric after the scaling's round-off
    T = np.zeros((len(w), 2))
    T[0::2, 0] = np.sqrt(m)
    T[1::2, 1] = np.sqrt(m)
    T /= np.linalg.norm(T, axis=0)
    return D, T, _omega_0(c, m)


def _upper_bound(D, seed):
    """``lambda_b >= lambda_max``: Lanczos Ritz value plus its residual bound, plus BOUND_MARGIN."""
    n = D.shape[0]
    if n <= 64:
        lam = float(np.linalg.eigvalsh(D.toarray())[-1])
        return lam * (1 + BOUND_MARGIN) if lam > 0 else 1.0
    v0 = np.random.default_rng(seed).standard_normal(n)
    theta, V = spla.eigsh(D, k=1, which="LA", tol=1e-5, v0=v0)
    v = V[:, 0]
    res = float(np.linalg.norm(D @ v - theta[0] * v))
    return (float(theta[0]) + res) * (1 + BOUND_MARGIN)


def _factorise_shifted(D, tau):
    """LDL^T of ``D + tau I`` (inertia: the eigenvalues below ``-tau``) and its inverse operator."""
    n = D.shape[0]
    lu = DirectSolver((D + tau * sp.identity(n, format="csr")).tocsc(), check_definite=False, block=2)
    return lu


def _refuse_negative(n_neg, lowest=None):
    low = "" if lowest is None else f", the lowest lambda = {lowest:.3e}"
    raise UnstablePackingError(
        f"the dynamical matrix has {n_neg} negative eigenvalue(s){low}: the packing is mechanically "
        "unstable (a saddle, not a minimum), so those modes have no real frequency; relax it first, "
        "or diagnose it with granresp.stability"
    )


def _participation(V):
    """Participation ratios of the columns of ``V`` (2 n, k): per-particle weights ``|e_i|^2``."""
    a = V[0::2] ** 2 + V[1::2] ** 2  # (n, k)
    return (a.sum(axis=0) ** 2) / (a.shape[0] * (a**2).sum(axis=0))


# -------------------------------------------------------------------------- the methods


def _dense(D, T, zero_rtol, participation):
    n = D.shape[0]
    bound = float(abs(D).sum(axis=1).max())  # Gershgorin: every eigenvalue <= bound
    c = 2.0 * bound + 1.0
    A = D.toarray()
    for r in range(0, n, 1024):  # A += c T T^T by row blocks (no second n x n array)
        A[r : r + 1024] += c * (T[r : r + 1024] @ T.T)
    if participation:
        lam, V = sla.eigh(A, overwrite_a=True, check_finite=False, driver="evd")
    else:
        lam, V = sla.eigh(A, eigvals_only=True, overwrite_a=True, check_finite=False, driver="evd"), None
    lam_t = lam[-2:]
    if not np.allclose(lam_t, c, rtol=1e-8):
        raise RuntimeError(f"the translations were not isolated at the top of the spectrum ({lam_t} vs {c})")
    lam = lam[: n - 2]
    V = None if V is None else V[:, : n - 2]
    lmax = float(max(lam[-1], 0.0)) if len(lam) else 0.0
    tau = zero_rtol * lmax
    neg = lam < -tau
    if neg.any():
        _refuse_negative(int(neg.sum()), float(lam.min()))
    omega = np.sqrt(np.clip(lam, 0.0, None))
    P = _participation(V) if V is not None else np.zeros(0)
    return omega, P, int(np.sum(np.abs(lam) <= tau)), tau, float(np.sqrt(lmax))


def _random_block(n, R, seed, Q):
    """``R`` Gaussian vectors projected off the orthonormal columns of ``Q`` and normalised."""
    V = np.random.default_rng(seed).standard_normal((n, R))
    for _ in range(2):  # twice: orthogonal to Q to round-off
        V -= Q @ (Q.T @ V)
    return V / np.linalg.norm(V, axis=0)


def _kpm_moments(D, Q, lam_b, M, R, seed):
    """Mean Chebyshev moments of ``X = 2 D / lambda_b - I`` over ``R`` random vectors off ``Q``, and
    their means over JACKKNIFE_GROUPS disjoint groups of the vectors.

    ``D`` is renumbered by reverse Cuthill-McKee first (the spectrum does not change): the
    block products then read neighbouring rows of the vectors, 2-3x faster at N = 4e4.
    """
    perm = reverse_cuthill_mckee(D, symmetric_mode=True)
    Dp = D[perm][:, perm]
    V = _random_block(D.shape[0], R, seed, Q[perm])
    mu = chebyshev_moments(Dp, V, M, scale=lam_b / 2.0, shift=lam_b / 2.0)
    groups = np.array([g.mean(axis=0) for g in np.array_split(mu, min(JACKKNIFE_GROUPS, R))])
    return mu.mean(axis=0), groups


def _lowest_modes(D, lu, T, n_low, tau):
    """The lowest ``n_low`` non-trivial eigenpairs of ``D`` by shift-invert Lanczos (sigma = -tau)."""
    n = D.shape[0]
    k = min(n_low + 2, n - 1)
    op = spla.LinearOperator((n, n), matvec=lambda x: lu.apply_inverse(np.asarray(x, float).ravel()), dtype=float)
    v0 = np.random.default_rng(0).standard_normal(n)
    _, V = spla.eigsh(D, k=k, sigma=-tau, which="LM", OPinv=op, tol=1e-10, v0=v0)
    # drop the two vectors spanning the translations, then Rayleigh-Ritz in the complement
    overlap = ((T.T @ V) ** 2).sum(axis=0)
    drop = np.argsort(overlap)[-2:]
    if not np.all(overlap[drop] > 0.5):
        raise RuntimeError(f"shift-invert Lanczos did not find the two translations (overlaps {overlap[drop]})")
    V = np.delete(V, drop, axis=1)
    V -= T @ (T.T @ V)
    Q, _ = np.linalg.qr(V)
    lam, W = np.linalg.eigh(Q.T @ (D @ Q))
    return lam, Q @ W


# -------------------------------------------------------------------------- the API


def _check_int(name, value, lo):
    if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < lo:
        raise ValueError(f"{name} must be an integer >= {lo}, got {value!r}")
    return int(value)


def density_of_states(
    packing,
    method: str = "auto",
    *,
    prestress: bool = True,
    mass: str = "unit",
    bins: int = 512,
    omega_max: float | None = None,
    moments: int = 2048,
    n_vectors: int | None = None,
    kpm_variable: str = "omega",
    n_low: int = 256,
    participation: bool = True,
    zero_rtol: float = 1e-10,
    seed: int = 0,
) -> VibrationalSpectrum:
    """Vibrational density of states ``D(omega)`` of a packing's non-trivial modes.

    The spectrum of ``M^(-1/2) H M^(-1/2)`` over the non-rattlers, with the rattlers and the two
    global translations excluded (the result counts them: ``n_rattlers``,
    ``n_translations``); ``omega = sqrt(lambda)``. See the module docstring for the methods,
    the masses and the units.

    Parameters
    ----------
    packing : Packing
        A stable, force-balanced packing (:func:`granresp.linalg.system.check_packing`).
    method : {"auto", "dense", "kpm", "lanczos"}
        ``"auto"``: dense up to :data:`AUTO_DENSE_MAX_PARTICLES` non-rattlers, else kpm.
    prestress : bool
        Include the ``-(f/r) u_perp^2`` term (paper Eq. 1).
    mass : {"unit", "area"}
        Every disk of mass 1, or of mass ``pi R^2`` (density 1 per unit area).
    bins : int
        Number of bins of the frequency grid ``[0, omega_max]``.
    omega_max : float, optional
        Top of the grid (raw frequency units); default the spectrum's upper bound
        (``omega_bound``).
    moments : int
        Chebyshev moments ``M`` (kpm, lanczos): resolution ``~ pi omega_bound / (2M)`` in
        ``omega`` (``kpm_variable="omega"``).
    n_vectors : int, optional
        Random vectors of the stochastic trace (default: ``ceil(2^21 / n_modes)``, at least 16,
        at most 1024; the statistical error of the cumulative distribution is
        ``~ sqrt(F (1 - F) / (n_vectors n_modes / 2))``).
    kpm_variable : {"omega", "lambda"}
        Reconstruction of the KPM density (module docstring).
    n_low : int
        Lowest modes computed exactly by ``method="lanczos"``.
    participation : bool
        Compute eigenvectors and participation ratios (dense; lanczos always does).
    zero_rtol : float
        ``|lambda| <= zero_rtol x lambda_max`` is a zero mode, below ``-zero_rtol x lambda_max``
        a negative one.
    seed : int
        Seed of the random vectors (the result is deterministic).

    Returns
    -------
    VibrationalSpectrum

    Raises
    ------
    ValueError
        An unknown method, mass or kpm_variable, or a non-positive bins, moments, n_vectors,
        n_low or omega_max.
    UnstablePackingError
        No rigid backbone or not force-balanced (:func:`~granresp.linalg.system.check_packing`),
        or negative eigenvalues (a saddle: no real frequencies).
    """
    if method not in DOS_METHODS:
        raise ValueError(f"method must be one of {', '.join(map(repr, DOS_METHODS))}, got {method!r}")
    if mass not in MASS_CONVENTIONS:
        raise ValueError(f"mass must be one of {', '.join(map(repr, MASS_CONVENTIONS))}, got {mass!r}")
    if kpm_variable not in ("omega", "lambda"):
        raise ValueError(f"kpm_variable must be 'omega' or 'lambda', got {kpm_variable!r}")
    bins = _check_int("bins", bins, 1)
    moments = _check_int("moments", moments, 2)
    n_low = _check_int("n_low", n_low, 1)
    if n_vectors is not None:
        n_vectors = _check_int("n_vectors", n_vectors, 1)
    if omega_max is not None and not (np.isfinite(omega_max) and omega_max > 0):
        raise ValueError(f"omega_max must be a positive frequency, got {omega_max!r}")
    if not (np.isfinite(zero_rtol) and 0 <= zero_rtol < 1):
        raise ValueError(f"zero_rtol must be in [0, 1), got {zero_rtol!r}")
    check_packing(packing)

    t0 = time.perf_counter()
    D, T, omega_0 = _weighted_matrix(packing, prestress, mass)
    n_dof = D.shape[0]
    n_modes = n_dof - 2
    if n_modes < 1:
        raise UnstablePackingError("the packing has a single non-rattler: no vibrational mode beyond the translations")
    if method == "auto":
        method = "dense" if n_dof // 2 <= AUTO_DENSE_MAX_PARTICLES else "kpm"
    common = dict(
        omega_0=omega_0,
        n_modes=n_modes,
        n_rattlers=packing.n_rattlers,
        n_translations=2,
        mass=mass,
        prestress=bool(prestress),
    )

    if method == "dense":
        omega, P, n_zero, tau, w_b = _dense(D, T, zero_rtol, participation)
        top = w_b * (1 + BOUND_MARGIN / 2) if omega_max is None else float(omega_max)
        edges = np.linspace(0.0, top, bins + 1)
        cdf = np.searchsorted(omega, edges, side="right") / n_modes
        return VibrationalSpectrum(
            method="dense",
            omega=omega,
            participation=P,
            omega_edges=edges,
            omega_grid=0.5 * (edges[1:] + edges[:-1]),
            dos=np.diff(cdf) / np.diff(edges),
            cdf=cdf,
            omega_bound=w_b,
            resolution=0.0,
            n_zero=n_zero,
            zero_tol=tau,
            seconds=time.perf_counter() - t0,
            **common,
        )

    # scalable methods: spectral bound, inertia (stability), moments
    lam_b = _upper_bound(D, seed)
    tau = zero_rtol * lam_b
    lu = _factorise_shifted(D, tau)
    if lu.n_negative:
        _refuse_negative(lu.n_negative)
    Q = T
    omega_low = np.zeros(0)
    P = np.zeros(0)
    n_zero = -1
    if method == "lanczos":
        n_low = min(n_low, n_modes - 1)
        lam, V = _lowest_modes(D, lu, T, n_low, tau)
        if np.any(lam < -tau):
            _refuse_negative(int(np.sum(lam < -tau)), float(lam.min()))
        omega_low = np.sqrt(np.clip(lam, 0.0, None))
        P = _participation(V)
        n_zero = int(np.sum(np.abs(lam) <= tau))
        Q = np.column_stack([T, V])
    del lu
    n_kpm = n_modes - len(omega_low)
    R = n_vectors if n_vectors is not None else int(np.clip(np.ceil(KPM_SAMPLES / n_kpm), 16, 1024))
    mu, groups = _kpm_moments(D, Q, lam_b, moments, R, seed)
    w_b = float(np.sqrt(lam_b))
    top = w_b if omega_max is None else float(omega_max)
    edges = np.linspace(0.0, top, bins + 1)
    weight = n_kpm / n_modes
    cdf = _cumulative(omega_low, n_modes, mu, weight, w_b, kpm_variable, edges)
    return VibrationalSpectrum(
        method=method,
        omega=omega_low,
        participation=P,
        omega_edges=edges,
        omega_grid=0.5 * (edges[1:] + edges[:-1]),
        dos=np.diff(cdf) / np.diff(edges),
        cdf=cdf,
        omega_bound=w_b,
        resolution=_kpm_resolution(w_b, moments),
        n_zero=n_zero,
        zero_tol=tau,
        moments=mu,
        moment_groups=groups,
        kpm_weight=weight,
        kpm_variable=kpm_variable,
        n_vectors=R,
        seed=int(seed),
        seconds=time.perf_counter() - t0,
        **common,
    )


def mode_counts(packing, omega, *, prestress: bool = True, mass: str = "unit") -> np.ndarray:
    """Exact numbers of non-trivial modes with frequency below each ``omega``, by Sylvester's law.

    For each ``omega`` the sparse ``D - omega^2 I`` is factorised (SuperLU in symmetric mode, no
    pivoting off the diagonal, :class:`~granresp.linalg.solvers.DirectSolver`); its negative pivots
    count the eigenvalues below ``omega^2``, less the two translations (at ``lambda = 0``). No
    eigenvector, no stochastic error: one factorisation per frequency (about 2 s at N = 4e4), so a
    check of a scalable density at sizes dense ``eigh`` cannot reach.

    Parameters
    ----------
    packing : Packing
    omega : float or array of float
        Frequencies (raw units of :func:`density_of_states` with the same ``mass``), > 0.
    prestress, mass :
        As :func:`density_of_states`.

    Returns
    -------
    int array, the shape of ``omega``
        Modes (of the ``2 N_nr - 2``) with ``omega_k < omega``; divide by ``n_modes`` for the
        cumulative distribution.
    """
    if mass not in MASS_CONVENTIONS:
        raise ValueError(f"mass must be one of {', '.join(map(repr, MASS_CONVENTIONS))}, got {mass!r}")
    w = np.asarray(omega, float)
    if not np.all(np.isfinite(w) & (w > 0)):
        raise ValueError("mode_counts needs finite frequencies omega > 0")
    check_packing(packing)
    D, _, _ = _weighted_matrix(packing, prestress, mass)
    eye = sp.identity(D.shape[0], format="csr")
    counts = [DirectSolver((D - x**2 * eye).tocsc(), check_definite=False, block=2).n_negative - 2 for x in w.ravel()]
    return np.asarray(counts, dtype=np.int64).reshape(w.shape)


# -------------------------------------------------------------------------- omega*


def _smoothed_dos_lattice(spectrum, lo, hi, smoothing):
    """``(omega, D_s)`` on the log lattice ``omega_0 e^(m h)`` (``h = smoothing / 16``) covering [lo, hi].

    ``D_s``: D(omega) smoothed by a Gaussian of standard deviation ``smoothing`` in ln(omega)
    (cut at 4 sigma), from the cumulative at the cell edges ``omega_m e^(+-h/2)`` of the lattice:
    the density in ``ln omega`` of each cell, convolved with the sampled Gaussian.
    """
    h = smoothing / 16.0  # fine enough that the lattice's placement moves omega* by < 0.2 %
    half = 64  # 4 sigma
    # anchored at omega_0 (method-independent), so that two methods sample the same lattice
    lo = spectrum.omega_0 * np.exp(h * np.floor(np.log(lo / spectrum.omega_0) / h))
    n = int(np.ceil(np.log(hi / lo) / h)) + 1
    m = np.arange(-half, n + half)
    F = spectrum.cumulative(lo * np.exp((np.append(m, m[-1] + 1) - 0.5) * h))
    g = np.diff(F) / h  # density per unit ln(omega) in each cell
    j = np.arange(-half, half + 1)
    wts = np.exp(-0.5 * (j * h / smoothing) ** 2)
    wts /= wts.sum()
    gs = np.convolve(g, wts, mode="valid")  # cells 0 .. n-1
    omega = lo * np.exp(np.arange(n) * h)
    return omega, gs / omega


def _quantile(spectrum, q):
    """Frequency below which the fraction ``q`` of modes lies."""
    if spectrum.method == "dense":
        return float(np.quantile(spectrum.omega, q))
    grid = np.linspace(0.0, spectrum.omega_bound, 2049)
    F = spectrum.cumulative(grid)
    return float(np.interp(q, np.maximum.accumulate(F), grid))


def _omega_star(spectrum, level, smoothing, q_lo, q_hi, omega_min):
    """(omega*, plateau, window lo, window hi) by the definition of :func:`omega_star`."""
    w_lo, w_hi = _quantile(spectrum, q_lo), _quantile(spectrum, q_hi)
    if not w_hi > w_lo > 0:
        raise ValueError(f"the plateau window [{w_lo:g}, {w_hi:g}] is empty: the spectrum is degenerate")
    lo = 1e-4 * spectrum.omega_bound if omega_min is None else float(omega_min)
    if not 0 < lo < w_lo:
        raise ValueError(f"omega_min must be in (0, {w_lo:g}), got {omega_min!r}")
    grid, Ds = _smoothed_dos_lattice(spectrum, lo, w_hi, smoothing)
    # the plateau: median over a uniform grid of the window (D_s interpolated in ln omega)
    uniform = np.linspace(w_lo, w_hi, 257)
    plateau = float(np.median(np.interp(np.log(uniform), np.log(grid), Ds)))
    thr = level * plateau
    # down from the window's lower edge: the first lattice point below the threshold
    start = int(np.searchsorted(grid, w_lo, side="right")) - 1
    below = np.flatnonzero(Ds[: start + 1][::-1] < thr)
    if len(below) == 0:
        raise ValueError(f"D(omega) does not fall below {level:g} x its plateau above omega = {lo:g}: omega* not found")
    b = start - int(below[0])
    if b == start:
        ws = float(grid[b])
    else:  # between grid[b] (below thr) and grid[b + 1] (at or above), linear in ln omega
        u0, u1 = np.log(grid[b]), np.log(grid[b + 1])
        t = (Ds[b + 1] - thr) / (Ds[b + 1] - Ds[b])
        ws = float(np.exp(u1 + t * (u0 - u1)))
    return ws, plateau, w_lo, w_hi


def omega_star(
    spectrum: VibrationalSpectrum,
    *,
    level: float = 0.5,
    smoothing: float = 0.1,
    window: tuple = (0.25, 0.75),
    omega_min: float | None = None,
) -> OmegaStar:
    """The onset omega* of the plateau of D(omega) above the Debye regime.

    Definition (fixed in advance, the same for a crystal and a jammed packing, for every method):

    1. ``D_s``: D(omega) smoothed by a Gaussian of standard deviation ``smoothing`` in
       ``ln omega`` (a relative resolution, so that omega* is resolved alike at every
       pressure), computed from :meth:`VibrationalSpectrum.cumulative` (exact counts for
       dense, the KPM integral otherwise).
    2. Plateau ``D_p``: the median of ``D_s`` on a uniform frequency grid over the middle
       half of the modes, between the ``window`` quantiles (25 % and 75 %) of omega. A
       quantile window needs no peak finding and sits in the plateau of a jammed packing
       and in the van Hove region of a crystal.
    3. omega*: coming down in frequency from the window's lower edge, the first frequency
       at which ``D_s`` falls below ``level x D_p`` (half), interpolated linearly in
       ``ln omega``. Scanning down from the plateau (rather than up from zero) ignores
       isolated low-frequency peaks (a degenerate phonon shell of a small cell) below the gap.

    Parameters
    ----------
    spectrum : VibrationalSpectrum
    level : float
        Fraction of the plateau (default 1/2).
    smoothing : float
        Relative width of the smoothing (default 0.1: 10 % in omega).
    window : (float, float)
        Quantiles of the mode distribution bounding the plateau window.
    omega_min : float, optional
        Lowest frequency scanned (default ``1e-4 x omega_bound``).

    Returns
    -------
    OmegaStar
        With ``error``, the stochastic error (jackknife over the groups of random vectors of a
        kpm or lanczos spectrum; raise ``n_vectors`` to shrink it), and ``resolved =
        omega_star >= 5 x spectrum.resolution``; a :class:`UserWarning` when not resolved
        (increase ``moments``).

    Raises
    ------
    ValueError
        Bad parameters, or D does not fall below ``level x D_p`` above ``omega_min``.
    """
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level!r}")
    if not (np.isfinite(smoothing) and smoothing > 0):
        raise ValueError(f"smoothing must be positive, got {smoothing!r}")
    q_lo, q_hi = (float(x) for x in window)
    if not 0 < q_lo < q_hi < 1:
        raise ValueError(f"window must be two quantiles 0 < lo < hi < 1, got {window!r}")
    ws, plateau, w_lo, w_hi = _omega_star(spectrum, level, smoothing, q_lo, q_hi, omega_min)
    error = 0.0
    G = len(spectrum.moment_groups)
    if G >= 2:  # jackknife over the groups of random vectors: the stochastic error of the trace
        sizes = np.array([len(g) for g in np.array_split(np.arange(spectrum.n_vectors), G)], float)
        total = sizes.sum() * spectrum.moments
        theta = []
        for g in range(G):
            mu = (total - sizes[g] * spectrum.moment_groups[g]) / (sizes.sum() - sizes[g])
            try:
                theta.append(_omega_star(replace(spectrum, moments=mu), level, smoothing, q_lo, q_hi, omega_min)[0])
            except ValueError:
                theta.append(np.nan)
        theta = np.asarray(theta)
        error = (
            float(np.sqrt((G - 1) / G * np.sum((theta - theta.mean()) ** 2))) if np.all(np.isfinite(theta)) else np.inf
        )
    resolved = bool(ws >= 5 * spectrum.resolution)
    if not resolved:
        warnings.warn(
            f"omega* = {ws:.3g} is below 5x the spectrum's resolution {spectrum.resolution:.3g}: increase `moments`",
            UserWarning,
            stacklevel=2,
        )
    return OmegaStar(
        omega_star=ws,
        omega_star_reduced=ws / spectrum.omega_0,
        error=error,
        plateau=plateau,
        window=(w_lo, w_hi),
        level=float(level),
        smoothing=float(smoothing),
        resolution=float(spectrum.resolution),
        resolved=resolved,
    )

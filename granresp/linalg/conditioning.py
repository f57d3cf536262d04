"""Mechanical stability and float64 precision of a packing's linear system.

:func:`stability` answers, before (or instead of) a solve: is the dynamical
matrix positive definite apart from the translations, how soft is its softest
mode, how ill-conditioned is it, and how many digits can float64 resolve for
this packing at this pressure. :func:`spectrum` does the matrix part for any
symmetric matrix (e.g. one assembled from a modified contact set).

Spectrum. With ``tau`` the zero tolerance (absolute, ``zero_rtol x lambda_max``),
the matrix ``H + tau I`` is factorised once (SuperLU, symmetric mode): the
signs of its pivots give, by Sylvester's law of inertia, the exact number of
eigenvalues below ``-tau`` (``n_negative``). The same factorisation drives
shift-invert Lanczos (ARPACK, ``sigma = -tau``) for the eigenvalues nearest
zero; those with ``|lambda| <= tau`` are zero modes (the two translations of a
periodic system, plus any floppy mode), the smallest of the rest is
``lambda_min``. ``lambda_max`` comes from plain Lanczos, ``condition =
lambda_max / lambda_min`` (the 2-norm condition number of ``H`` on the
complement of its zero modes). When there are negative modes, shift-invert
uses a pivoted LU instead (no-pivoting LDL^T gives the right inertia but is
not a stable inverse of an indefinite matrix), and the most negative
eigenvalue is the lowest found, or, when shift-invert did not reach all
``n_negative`` of them, comes from Lanczos on the low end; every eigenvalue is returned as
the Rayleigh quotient of its Ritz vector. Up to :data:`DENSE_MAX_DOF`
unknowns, ``method="auto"`` diagonalises densely instead (LAPACK, exact).

Precision floor. A Packing's centres are float64 numbers: the overlap
``delta = R_i + R_j - r`` of every contact is known to ``ulp = spacing(max |x|)``
(absolute), whatever the arithmetic. Hence

* ``balance_floor``: max net force / mean contact force that float64 centres
  can reach (:func:`granresp.core.contacts.balance_floor`),
* ``matrix_floor``: relative perturbation of ``H`` from that rounding,
  ``2 max_i sum_c (|alpha - 2| / delta_c + 1 / r_c) k_c ulp / max_i sum_c k_c + eps``
  (stiffness ``k ~ delta^(alpha-2)`` moves by ``|alpha - 2| k ulp / delta``,
  the direction ``n`` by ``ulp / r``; the row sums bound the norm of ``H``
  and of its perturbation),
* ``precision_floor = condition x matrix_floor``: the worst-case relative
  error of a float64 displacement response (first-order perturbation bound,
  the perturbation aligned with the softest mode). The changes under random
  +-1 ulp moves of the centres are orders of magnitude smaller than this bound.
  (measured: validation/benchmarks/RESULTS.md, section 'Precision floor: bound and measured changes')

Overlaps themselves are computed without loss (error-free transformations,
:func:`granresp.core.contacts.overlaps`), so the arithmetic adds nothing to these
floors; :func:`extended_precision_moduli` checks that.

:func:`extended_precision_moduli` recomputes contacts, Hessian, strain
coupling and Born term in ``np.longdouble`` from the same float64 centres and
solves by mixed-precision iterative refinement, which measures how many
digits the float64 pipeline itself loses.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..core.cell import neighbour_pairs, pair_vectors
from ..core.errors import UnstablePackingError
from ..core.reprs import one_line
from .hessian import STRAIN_BASIS, dof_index, dynamical_matrix
from .solvers import DirectSolver
from .system import BALANCE_THRESHOLD, linear_system

__all__ = [
    "Spectrum",
    "StabilityReport",
    "spectrum",
    "stability",
    "ShearUnstableWarning",
    "extended_precision_moduli",
    "extended_precision_residual",
    "DENSE_MAX_DOF",
]

EPS = float(np.finfo(float).eps)

#: ``spectrum(method="auto")`` diagonalises densely up to this many unknowns
DENSE_MAX_DOF = 400


class ShearUnstableWarning(UserWarning):
    """A packing's enthalpy decreases under some homogeneous strain (negative shear modulus).

    Packings made at fixed cell shape (e.g. compressed in a square cell) can
    be stable to every particle displacement and yet unstable to a change of
    the cell shape; their global response is not that of a solid at the
    given pressure.
    """


@dataclass(frozen=True, eq=False)
class Spectrum:
    """Low end of the spectrum of a symmetric matrix (see module docstring).

    Attributes
    ----------
    eigenvalues : (k,) float
        The computed eigenvalues nearest zero, ascending (units of the matrix,
        force / length for a dynamical matrix).
    n_dof : int
        Matrix size.
    n_trivial : int
        Zero modes expected by symmetry (2 translations in a periodic system).
    n_zero : int
        Eigenvalues with ``|lambda| <= zero_tol`` (trivial ones included).
        A lower bound if ``n_zero == len(eigenvalues)``.
    n_negative : int
        Eigenvalues below ``-zero_tol`` (exact, from the inertia).
    lambda_min : float
        Smallest eigenvalue above ``zero_tol`` (``inf`` if none was found).
    lambda_neg : float
        Most negative eigenvalue (0.0 when ``n_negative == 0``); when Lanczos
        cannot resolve a cluster of negative modes, the most negative one found.
    lambda_max : float
    condition : float
        ``lambda_max / lambda_min``.
    zero_tol : float
        Absolute zero tolerance used.
    method : str
        ``"dense"`` or ``"shift-invert"``.
    """

    eigenvalues: np.ndarray
    n_dof: int
    n_trivial: int
    n_zero: int
    n_negative: int
    lambda_min: float
    lambda_neg: float
    lambda_max: float
    condition: float
    zero_tol: float
    method: str

    @property
    def n_floppy(self) -> int:
        """Zero modes beyond the trivial ones."""
        return self.n_zero - self.n_trivial

    @property
    def positive_definite(self) -> bool:
        """No negative eigenvalue and no zero mode beyond the trivial ones."""
        return self.n_negative == 0 and self.n_floppy <= 0


def spectrum(H, n_trivial: int = 0, *, zero_rtol: float = 1e-10, k: int = 6, method: str = "auto") -> Spectrum:
    """Eigenvalues of a symmetric matrix near zero, its inertia and condition.

    Parameters
    ----------
    H : sparse or dense (n, n), symmetric
    n_trivial : int
        Number of zero modes expected by symmetry (reported, not assumed).
    zero_rtol : float
        Eigenvalues with ``|lambda| <= zero_rtol x lambda_max`` count as zero.
    k : int
        Eigenvalues computed beyond ``n_trivial`` (shift-invert); raised
        automatically while all computed ones are zero modes.
    method : {"auto", "dense", "sparse"}
        ``"dense"``: LAPACK on the full matrix (exact, O(n^3));
        ``"sparse"``: inertia + shift-invert Lanczos; ``"auto"``: dense up to
        :data:`DENSE_MAX_DOF` unknowns.

    Returns
    -------
    Spectrum
        The eigenvalues found, the inertia counts and the condition number.
    """
    H = sp.csr_matrix(H, dtype=float)
    n = H.shape[0]
    if H.shape != (n, n) or n == 0:
        raise ValueError(f"spectrum needs a non-empty square matrix, got shape {H.shape}")
    if not np.all(np.isfinite(H.data)):
        raise ValueError("spectrum: the matrix has NaN or inf entries")
    if method not in ("auto", "dense", "sparse"):
        raise ValueError(f"method must be 'auto', 'dense' or 'sparse', got {method!r}")
    if method == "dense" or (method == "auto" and n <= DENSE_MAX_DOF):
        w = np.linalg.eigvalsh(H.toarray())
        lmax = float(max(w[-1], 0.0))
        tau = zero_rtol * max(lmax, float(np.abs(w).max()))
        return _classify(w, n, n_trivial, tau, lmax, int(np.sum(w < -tau)), "dense")
    lmax = float(spla.eigsh(H, k=1, which="LA", tol=1e-6, return_eigenvectors=False)[0])
    scale = max(lmax, float(np.abs(H.diagonal()).max()))
    tau = zero_rtol * scale

    # H + tau I: its inertia counts eigenvalues < -tau, and it is regular when H has zero modes
    Hs = (H + tau * sp.identity(n, format="csr")).tocsc()
    lu = DirectSolver(Hs, check_definite=False, block=1)
    n_neg = lu.n_negative
    if n_neg:  # no-pivoting LDL^T gives the inertia but is not a stable inverse of an indefinite matrix
        plu = spla.splu(Hs)
        solve = plu.solve
    else:
        solve = lu.apply_inverse
    op = spla.LinearOperator((n, n), matvec=lambda x: solve(np.asarray(x, float).ravel()), dtype=float)
    kk = min(n_trivial + n_neg + k, n - 1)  # enough to reach past the negative modes
    while True:
        _, V = spla.eigsh(H, k=kk, sigma=-tau, which="LM", OPinv=op, tol=1e-12)
        w = np.sort(_rayleigh(H, V))
        if np.any(np.abs(w) > tau) or kk >= min(n - 1, 256):
            break
        kk = min(2 * kk, n - 1, 256)
    sp_ = _classify(w, n, n_trivial, tau, lmax, n_neg, "shift-invert")
    if n_neg and np.sum(w < -tau) < n_neg:  # not all negative modes found: the lowest by plain Lanczos
        try:
            _, V = spla.eigsh(H, k=min(2, n - 1), which="SA", tol=1e-10, ncv=min(n - 1, 40), maxiter=2000)
        except spla.ArpackNoConvergence as exc:  # clustered negative modes: keep what converged
            V = exc.eigenvectors
        wneg = _rayleigh(H, V) if V.shape[1] else []
        if len(wneg):
            sp_ = Spectrum(**{**sp_.__dict__, "lambda_neg": float(min(np.min(wneg), sp_.lambda_neg))})
    return sp_


def _rayleigh(H, V):
    """Rayleigh quotients of the columns of ``V``: error quadratic in that of the Ritz vectors."""
    return np.einsum("ik,ik->k", V, H @ V) / np.einsum("ik,ik->k", V, V)


def _classify(w, n, n_trivial, tau, lmax, n_neg, method):
    pos = w[w > tau]
    lmin = float(pos.min()) if len(pos) else float("inf")
    neg = w[w < -tau]
    return Spectrum(
        eigenvalues=np.asarray(w, float),
        n_dof=int(n),
        n_trivial=int(n_trivial),
        n_zero=int(np.sum(np.abs(w) <= tau)),
        n_negative=int(n_neg),
        lambda_min=lmin,
        lambda_neg=float(neg.min()) if len(neg) else 0.0,
        lambda_max=float(lmax),
        condition=float(lmax / lmin) if len(pos) else float("inf"),
        zero_tol=float(tau),
        method=method,
    )


@dataclass(frozen=True, eq=False)
class StabilityReport:
    """Stability and float64 precision of a packing (see module docstring).

    Attributes
    ----------
    spectrum : Spectrum
        Of the dynamical matrix of the non-rattlers (periodic, unpinned:
        ``n_trivial = 2``).
    prestress : bool
    n_rattlers, n_contacts : int
        Rattlers, and contacts of the backbone.
    relative_residual : float
        Max net force / mean contact force (float64 evaluation).
    balance_floor : float
        Its float64 floor (see :func:`granresp.core.contacts.balance_floor`).
    balanced : bool
        ``relative_residual <= max(BALANCE_THRESHOLD, 100 balance_floor)``,
        the criterion of :func:`granresp.linalg.system.check_packing`.
    min_overlap : float
        Smallest backbone overlap (length).
    ulp : float
        ``spacing(max |x|)``: the resolution of the stored centres (length).
    n_marginal : int
        Pairs of non-rattlers whose overlap or gap is below ``1e4 ulp``: whether
        they touch is decided by the last four digits of float64.
    matrix_floor : float
        Relative perturbation of ``H`` by the rounding of the centres.
    precision_floor : float
        ``condition x matrix_floor``: worst-case relative accuracy of a
        float64 displacement response of this packing.
    """

    spectrum: Spectrum
    prestress: bool
    n_rattlers: int
    n_contacts: int
    relative_residual: float
    balance_floor: float
    balanced: bool
    min_overlap: float
    ulp: float
    n_marginal: int
    matrix_floor: float
    precision_floor: float

    def __repr__(self) -> str:
        return one_line(
            "StabilityReport",
            stable=self.stable,
            balanced=self.balanced,
            relative_residual=float(self.relative_residual),
            n_negative=int(self.n_negative),
            n_floppy=int(self.n_floppy),
            n_marginal=int(self.n_marginal),
            n_rattlers=int(self.n_rattlers),
        )

    # the spectrum's headline numbers, for convenience
    lambda_min = property(lambda self: self.spectrum.lambda_min, doc="Smallest non-zero eigenvalue (force/length).")
    condition = property(lambda self: self.spectrum.condition, doc="lambda_max / lambda_min.")
    n_negative = property(lambda self: self.spectrum.n_negative, doc="Negative eigenvalues (unstable modes).")
    n_floppy = property(lambda self: self.spectrum.n_floppy, doc="Zero modes beyond the two translations.")

    @property
    def stable(self) -> bool:
        """Force-balanced, and ``H`` positive definite apart from the translations."""
        return self.balanced and self.spectrum.positive_definite

    def problems(self) -> list[str]:
        """What is wrong, one sentence each (empty for a stable packing).

        Returns
        -------
        list of str
            Not force-balanced, negative eigenvalues, floppy modes.
        """
        out = []
        if not self.balanced:
            out.append(
                f"not force-balanced: max net force / mean contact force {self.relative_residual:.2e} "
                f"(float64 floor {self.balance_floor:.1e})"
            )
        if self.spectrum.n_negative:
            out.append(
                f"{self.spectrum.n_negative} negative Hessian eigenvalue(s), the lowest "
                f"{self.spectrum.lambda_neg:.3e}: mechanically unstable (a saddle, not a minimum)"
            )
        if self.spectrum.n_floppy > 0:
            out.append(f"{self.spectrum.n_floppy} floppy mode(s) (zero eigenvalues beyond the translations): not rigid")
        return out

    def summary(self) -> dict:
        """Plain-Python scalars, for reports.

        Returns
        -------
        dict
            The spectrum's counts and extremes, the residuals and the precision floors.
        """
        s = self.spectrum
        return {
            "n_dof": s.n_dof,
            "n_zero": s.n_zero,
            "n_floppy": s.n_floppy,
            "n_negative": s.n_negative,
            "lambda_min": s.lambda_min,
            "lambda_neg": s.lambda_neg,
            "lambda_max": s.lambda_max,
            "condition": s.condition,
            "n_rattlers": self.n_rattlers,
            "n_contacts": self.n_contacts,
            "relative_residual": self.relative_residual,
            "balance_floor": self.balance_floor,
            "balanced": self.balanced,
            "min_overlap": self.min_overlap,
            "ulp": self.ulp,
            "n_marginal": self.n_marginal,
            "matrix_floor": self.matrix_floor,
            "precision_floor": self.precision_floor,
            "stable": self.stable,
        }


def stability(
    packing, prestress: bool = True, *, zero_rtol: float = 1e-10, k: int = 6, method: str = "auto"
) -> StabilityReport:
    """Diagnose a packing's linear system without solving it; never raises on instability.

    Parameters
    ----------
    packing : Packing
    prestress : bool
        Include the ``-(f/r) u_perp^2`` term (paper Eq. 1).
    zero_rtol, k, method :
        See :func:`spectrum`; ``zero_rtol`` is raised to ``10 x matrix_floor``
        when the data cannot resolve smaller eigenvalues.

    Returns
    -------
    StabilityReport
        ``report.stable`` and ``report.problems()`` say what is wrong.

    Raises
    ------
    UnstablePackingError
        Only when there is no backbone at all (every particle a rattler).
    """
    c = packing.backbone
    if len(c) == 0:
        raise UnstablePackingError("the packing is not jammed: every particle is a rattler (no rigid backbone)")
    free = ~np.asarray(packing.rattlers)
    H = dynamical_matrix(c, dof_index(free), prestress=prestress)
    x = np.asarray(packing.positions)
    ulp = float(np.spacing(np.abs(x).max()))
    dmin = float(c.delta.min())
    # |dH| per particle when every overlap moves by ulp: dk = |dk/ddelta| ulp, plus the turn of n
    slope = packing.contact_law.stiffness_log_slope(c.delta, packing.radii[c.i], packing.radii[c.j])
    dk = (slope + 1.0 / c.r) * c.k * ulp
    row = np.bincount(c.i, dk, packing.n) + np.bincount(c.j, dk, packing.n)
    lam_scale = float(np.max(np.bincount(c.i, c.k, packing.n) + np.bincount(c.j, c.k, packing.n)))
    mfloor = 2.0 * float(row.max()) / lam_scale + EPS
    spec = spectrum(H, n_trivial=2, zero_rtol=max(zero_rtol, 10.0 * mfloor), k=k, method=method)
    rel = float(packing.relative_residual)
    floor = float(packing.balance_floor)
    balanced = bool(rel <= max(BALANCE_THRESHOLD, 100.0 * floor))
    return StabilityReport(
        spectrum=spec,
        prestress=bool(prestress),
        n_rattlers=packing.n_rattlers,
        n_contacts=len(c),
        relative_residual=rel,
        balance_floor=floor,
        balanced=balanced,
        min_overlap=dmin,
        ulp=ulp,
        n_marginal=_n_marginal(packing, 1e4 * ulp),
        matrix_floor=float(mfloor),
        precision_floor=float(spec.condition * mfloor),
    )


def _n_marginal(packing, tol):

    x, R = np.asarray(packing.positions), np.asarray(packing.radii)
    i, j, s = neighbour_pairs(x, packing.cell, 2.0 * float(R.max()) + tol)
    keep = ~(packing.rattlers[i] | packing.rattlers[j])
    d = pair_vectors(x, packing.cell, i[keep], j[keep], s[keep])
    gap = np.sqrt(np.einsum("ij,ij->i", d, d)) - (R[i[keep]] + R[j[keep]])
    return int(np.sum(np.abs(gap) < tol))


# -- extended precision reference -------------------------------------------------------------


def _power_law_prefactor(packing, c):
    """``a`` with ``f = a delta^(alpha-1)``, ``k = a (alpha-1) delta^(alpha-2)`` for the backbone."""
    law, ri, rj = packing.contact_law, packing.radii[c.i], packing.radii[c.j]
    if not law.power_law:
        raise NotImplementedError(f"extended precision needs a power law in the overlap; law {packing.law!r} is not")
    a = np.asarray(law.force(np.ones(len(c)), ri, rj), float)
    check = a * c.delta ** (packing.alpha - 1.0)
    if not np.allclose(check, c.f, rtol=1e-12, atol=0):
        raise NotImplementedError(f"extended precision needs a power law in the overlap; law {packing.law!r} is not")
    return a.astype(np.longdouble)


def _ld_contacts(packing):
    """Backbone branch vectors, distances, overlaps, forces, stiffnesses in long double."""
    c = packing.backbone
    ld = np.longdouble
    x = np.asarray(packing.positions).astype(ld)
    cell = np.asarray(packing.cell).astype(ld)
    R = np.asarray(packing.radii).astype(ld)
    d = (x[c.j] - c.shift.astype(ld) @ cell.T) - x[c.i]
    r = np.sqrt(np.einsum("ij,ij->i", d, d))
    delta = (R[c.i] + R[c.j]) - r
    a = _power_law_prefactor(packing, c)
    al = ld(packing.alpha)
    f = a * delta ** (al - 1)
    k = a * (al - 1) * delta ** (al - 2)
    return c, d, r, d / r[:, None], delta, f, k


def extended_precision_residual(packing) -> float:
    """Max net force / mean contact force of the backbone, evaluated in long double.

    The float64 centres are taken as exact; the difference from
    ``packing.relative_residual`` is float64 arithmetic noise.

    Parameters
    ----------
    packing : Packing
        A force-balanced packing.

    Returns
    -------
    float
        The relative residual (dimensionless).
    """
    c, d, r, n, delta, f, k = _ld_contacts(packing)
    F = np.zeros((packing.n, 2), np.longdouble)
    np.add.at(F, c.j, f[:, None] * n)
    np.add.at(F, c.i, -f[:, None] * n)
    return float(np.sqrt((F**2).sum(axis=1)).max() / f.mean())


def extended_precision_moduli(packing, prestress: bool = True, max_refine: int = 8) -> dict:
    """Elastic constants recomputed in long double from the same float64 centres.

    Contacts, dynamical matrix, strain coupling and Born term are evaluated
    in ``np.longdouble`` (64-bit mantissa on x86-64); ``H X = Xi`` is solved
    by iterative refinement with long-double residuals and the packing's
    float64 factorisation as the approximate inverse (converges while
    ``condition x eps64 < 1``).

    Parameters
    ----------
    packing : Packing
        A force-balanced packing.
    prestress : bool
        Keep the ``-(f/r) u_perp^2`` term (as :func:`granresp.elastic_moduli`).
    max_refine : int
        Refinement steps at most.

    Returns
    -------
    dict
        ``c3`` (3, 3) Voigt matrix on ``STRAIN_BASIS`` (energy / area,
        force / length, in internal units: compare
        :meth:`granresp.response.moduli.ElasticModuli.absolute`), ``K``, ``G``,
        ``G_pure``, ``G_simple`` (floats from long double, internal units),
        ``refine_steps``, ``residual`` (long-double relative residual of the
        refined solve), ``eps`` (long double epsilon).
    """

    ld = np.longdouble
    c, d, r, n, delta, f, k = _ld_contacts(packing)
    nn = np.einsum("ca,cb->cab", n, n)
    blocks = k[:, None, None] * nn
    if prestress:
        blocks = blocks - (f / r)[:, None, None] * (np.eye(2, dtype=ld)[None] - nn)
    system = linear_system(packing, prestress=prestress, solver="direct")
    dof = system.dof
    nd = 2 * system.n_free
    bi, bj = dof[c.i], dof[c.j]
    # H @ u and Xi assembled per contact in long double (no float64 sparse matrix in between)
    E = STRAIN_BASIS.astype(ld)
    Ed = np.einsum("mab,cb->cma", E, d)
    g = np.einsum("cab,cmb->cma", blocks, Ed)  # (M, 3, 2)
    Xi = np.zeros((nd // 2, 2, 3), ld)
    np.add.at(Xi, bj, np.transpose(g, (0, 2, 1)))
    np.add.at(Xi, bi, -np.transpose(g, (0, 2, 1)))
    Xi = Xi.reshape(nd, 3)
    Bn = np.einsum("cma,cab,cnb->mn", Ed, blocks, Ed)

    def Hmul(U):
        U = U.reshape(nd // 2, 2, 3)
        du = U[bj] - U[bi]
        t = np.einsum("cab,cbm->cam", blocks, du)
        out = np.zeros_like(U)
        np.add.at(out, bj, t)
        np.add.at(out, bi, -t)
        return out.reshape(nd, 3)

    X = np.zeros((nd, 3), ld)
    rhs_norm = np.sqrt((Xi**2).sum(axis=0))
    res = np.inf
    steps = 0
    for steps in range(1, max_refine + 1):  # noqa: B007 - the count is reported after the loop
        R = Xi - Hmul(X)
        Rm = R.reshape(-1, 2, 3)
        R = (Rm - Rm.mean(axis=0)[None]).reshape(nd, 3)  # net force has no solution (translations)
        res = float((np.sqrt((R**2).sum(axis=0)) / rhs_norm).max())
        if res < 50 * float(np.finfo(ld).eps):
            break
        dX, _ = system.solve(R.astype(float), tol=1.0, raise_on_fail=False)
        X = X + dX.astype(ld)
    relax = Xi.T @ X
    c3 = (Bn - (relax + relax.T) / 2) / ld(packing.area)
    K = (c3[0, 0] + c3[1, 1] + 2 * c3[0, 1]) / 4
    Gp = (c3[0, 0] + c3[1, 1] - 2 * c3[0, 1]) / 4
    Gs = c3[2, 2] / 4
    return {
        "c3": c3,
        "K": float(K),
        "G_pure": float(Gp),
        "G_simple": float(Gs),
        "G": float((Gp + Gs) / 2),
        "refine_steps": steps,
        "residual": res,
        "eps": float(np.finfo(ld).eps),
    }

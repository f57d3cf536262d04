"""Linear solvers for the dynamical matrix: sparse direct, AMG-preconditioned CG, auto.

Every solver is built once per matrix (factorisation / AMG hierarchy) and
then solves any number of right-hand sides, returning a :class:`SolverInfo`
with each solution (method, iterations, final relative residual, seconds,
converged), in the manner of pyamg's solver objects.

The matrices handed to these solvers are symmetric and, for a stable packing,
positive definite: the caller (:mod:`granresp.system`) has already removed the
translational zero modes by pinning one particle, or the system is clamped.

* ``DirectSolver``: SuperLU in symmetric mode (symmetric fill-reducing
  ordering, no pivoting off the diagonal). For a symmetric matrix that makes
  ``U = D L^T``, so the signs of ``diag(U)`` give the inertia (Sylvester's
  law): a negative pivot proves the matrix is not positive definite, which is
  how an unstable packing is detected — for free, during the factorisation.
* ``AMGSolver``: pyamg smoothed aggregation with the translations as
  near-nullspace, as preconditioner for conjugate gradients.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .errors import ConvergenceError, UnstablePackingError

__all__ = ["SolverInfo", "DirectSolver", "AMGSolver", "make_solver", "AUTO_DIRECT_MAX_DOF"]

#: ``solver="auto"`` factorises up to this many unknowns and uses AMG above
#: (measured in validation/benchmarks/bench_linear.py: SuperLU beats AMG-CG on
#: these matrices at every size that fits comfortably in memory)
AUTO_DIRECT_MAX_DOF = 1_000_000


@dataclass(frozen=True)
class SolverInfo:
    """What a solve did.

    Attributes
    ----------
    method : str
        ``"direct"`` or ``"amg"`` (with the accelerator, e.g. ``"amg-cg"``).
    iterations : int
        Krylov iterations (0 for direct).
    residual : float
        Final relative residual ``|b - A x| / |b|`` (max over right-hand sides).
    seconds : float
        Wall time of this solve (setup time is in ``setup_seconds``).
    converged : bool
        ``residual <= tol``.
    setup_seconds : float
        Time to factorise / build the hierarchy (paid once per matrix).
    history : tuple of float
        Relative residual per iteration (iterative methods).
    """

    method: str
    iterations: int
    residual: float
    seconds: float
    converged: bool
    setup_seconds: float = 0.0
    history: tuple = field(default=(), repr=False)


def _relres(A, x, b):
    nb = np.linalg.norm(b, axis=0)
    r = np.linalg.norm(b - A @ x, axis=0)
    return float(np.max(np.where(nb > 0, r / np.where(nb > 0, nb, 1.0), r)))


class DirectSolver:
    """Sparse LU (SuperLU, symmetric mode) of a symmetric matrix, checked for definiteness.

    Parameters
    ----------
    A : sparse matrix, symmetric
    check_definite : bool
        Raise :class:`UnstablePackingError` when a pivot is negative or
        vanishes relative to the diagonal (``rcond_tol``).
    """

    method = "direct"

    def __init__(self, A, *, check_definite: bool = True, rcond_tol: float = 1e-13):
        t0 = time.perf_counter()
        self.A = sp.csc_matrix(A)
        try:
            self.lu = spla.splu(self.A, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.0,
                                options=dict(SymmetricMode=True))
        except RuntimeError as exc:  # exactly singular pivot
            raise UnstablePackingError(
                f"the dynamical matrix is singular ({exc}): the packing has a floppy mode "
                "(not rigid, or unjammed)") from None
        piv = self.lu.U.diagonal()
        self.n_negative = int(np.sum(piv < 0))
        diag = np.abs(self.A.diagonal())
        self.min_pivot_ratio = float(np.min(np.abs(piv) / np.maximum(diag[self.lu.perm_c], 1e-300))) if len(piv) else 1.0
        if check_definite:
            if self.n_negative:
                raise UnstablePackingError(
                    f"the dynamical matrix has {self.n_negative} negative eigenvalue(s): the packing is "
                    "mechanically unstable (not at an energy minimum)")
            if self.min_pivot_ratio < rcond_tol:
                raise UnstablePackingError(
                    f"the dynamical matrix is numerically singular (smallest pivot / diagonal = "
                    f"{self.min_pivot_ratio:.2e}): the packing has a floppy mode")
        self.setup_seconds = time.perf_counter() - t0

    def solve(self, b, tol: float = 1e-10, raise_on_fail: bool = True):
        """Solve ``A x = b`` for one (n,) or several (n, k) right-hand sides."""
        t0 = time.perf_counter()
        b = np.asarray(b, float)
        x = self.lu.solve(b)
        # one step of iterative refinement: cheap, and recovers digits lost to
        # the conditioning of near-jamming matrices
        x += self.lu.solve(b - self.A @ x)
        res = _relres(self.A, x, b)
        info = SolverInfo("direct", 0, res, time.perf_counter() - t0, bool(res <= tol), self.setup_seconds)
        if raise_on_fail and not info.converged:
            raise ConvergenceError(f"direct solve left relative residual {res:.2e} > tol {tol:.1e}",
                                   history=[res], info=info)
        return x, info


class AMGSolver:
    """pyamg smoothed-aggregation hierarchy used as preconditioner for CG.

    Parameters
    ----------
    A : sparse matrix, symmetric positive definite
    B : (n, m) array
        Near-nullspace candidates (the translations for a packing).
    accel : {"cg", "minres", "gmres"}
        Krylov accelerator.
    maxiter : int
    **sa_options :
        Passed on to ``pyamg.smoothed_aggregation_solver``.
    """

    def __init__(self, A, B=None, *, accel: str = "cg", maxiter: int = 2000, **sa_options):
        import pyamg

        t0 = time.perf_counter()
        self.A = sp.csr_matrix(A)
        opts = dict(strength="symmetric", smooth="energy", max_coarse=500)
        opts.update(sa_options)
        self.ml = pyamg.smoothed_aggregation_solver(self.A, B=B, symmetry="symmetric", **opts)
        self.accel = accel
        self.maxiter = maxiter
        self.method = f"amg-{accel}"
        self.setup_seconds = time.perf_counter() - t0

    def solve(self, b, tol: float = 1e-10, raise_on_fail: bool = True, x0=None):
        """Solve ``A x = b`` to relative residual ``tol`` (one or several right-hand sides)."""
        b = np.asarray(b, float)
        if b.ndim == 2:
            out = [self.solve(b[:, k], tol, raise_on_fail) for k in range(b.shape[1])]
            x = np.column_stack([o[0] for o in out])
            infos = [o[1] for o in out]
            info = SolverInfo(self.method, max(i.iterations for i in infos), max(i.residual for i in infos),
                              sum(i.seconds for i in infos), all(i.converged for i in infos), self.setup_seconds,
                              tuple(h for i in infos for h in i.history))
            return x, info
        t0 = time.perf_counter()
        res = []
        nb = np.linalg.norm(b)
        if nb == 0:
            return np.zeros_like(b), SolverInfo(self.method, 0, 0.0, 0.0, True, self.setup_seconds)
        x = self.ml.solve(b, x0=x0, tol=tol, accel=self.accel, maxiter=self.maxiter, residuals=res)
        hist = tuple(float(r) / nb for r in res)
        rel = _relres(self.A, x, b)
        info = SolverInfo(self.method, max(len(res) - 1, 0), rel, time.perf_counter() - t0,
                          bool(rel <= tol * 1.0000001), self.setup_seconds, hist)
        if raise_on_fail and not info.converged:
            raise ConvergenceError(
                f"AMG-{self.accel} missed tol {tol:.1e}: relative residual {rel:.2e} after "
                f"{info.iterations} iterations", history=hist, info=info)
        return x, info


def make_solver(A, method: str = "auto", B=None, **options):
    """Build a solver for ``A``: ``"direct"``, ``"amg"`` or ``"auto"`` (by size)."""
    if method == "auto":
        method = "direct" if A.shape[0] <= AUTO_DIRECT_MAX_DOF else "amg"
        options = {}
    if method == "direct":
        return DirectSolver(A, **options)
    if method == "amg":
        return AMGSolver(A, B, **options)
    raise ValueError(f"solver must be 'auto', 'direct' or 'amg', got {method!r}")

"""Linear solves: sparse direct for small systems, AMG-preconditioned CG
for large ones.

For elasticity, plain (scalar) smoothed aggregation converges poorly; with
the 2x2 block structure (BSR) and the rigid-body modes (translations and the
infinitesimal rotation) as near-nullspace it is mesh-independent.

Timings: OpenBLAS threads can slow small dense/vector kernels badly; set
``OPENBLAS_NUM_THREADS=1`` when timing.  The coarse level of a definite
system is solved by sparse LU rather than pyamg's dense pseudo-inverse for
the same reason (a singular, periodic system needs the pseudo-inverse).
(measured: validation/benchmarks/RESULTS.md, section 'Continuum: direct and AMG-CG solves')
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pyamg
from scipy.sparse import csr_matrix
from scipy.sparse.linalg import splu

__all__ = ["SolverInfo", "solve_spd", "DIRECT_LIMIT"]

#: systems with at most this many unknowns are factorised (method="auto")
DIRECT_LIMIT = 100_000


@dataclass(frozen=True)
class SolverInfo:
    """What a solve cost.

    Attributes
    ----------
    method : str
        ``"direct"`` (SuperLU) or ``"amg-cg"`` (pyamg smoothed aggregation
        preconditioning conjugate gradients), or ``"cached"`` when the
        solution was rescaled from an earlier solve.
    ndofs : int
        Total number of degrees of freedom (including constrained ones).
    nfree : int
        Unknowns in the solved system.
    iterations : int
        CG iterations (largest over right-hand sides); 0 for direct.
    residual : float
        Largest relative residual ``|b - A x| / |b|``.
    seconds : float
        Wall time of the solve (factorisation/setup included).
    assembly_seconds : float
        Wall time of mesh + assembly charged to this call (0 if reused).
    """

    method: str
    ndofs: int
    nfree: int
    iterations: int
    residual: float
    seconds: float
    assembly_seconds: float = 0.0


def solve_spd(
    A: csr_matrix,
    b: np.ndarray,
    method: str = "auto",
    near_nullspace: np.ndarray | None = None,
    tol: float = 1e-10,
    maxiter: int = 500,
    singular: bool = False,
) -> tuple[np.ndarray, SolverInfo]:
    """Solve ``A x = b`` for symmetric positive (semi)definite ``A``.

    Parameters
    ----------
    A : sparse matrix, shape (n, n)
        With interleaved 2D vector unknowns (needed for the AMG blocks).
    b : ndarray, shape (n,) or (n, k)
    method : {"auto", "direct", "amg"}
        ``"auto"`` factorises when ``n <= DIRECT_LIMIT``.
    near_nullspace : ndarray, shape (n, m), optional
        Rigid-body modes for smoothed aggregation (AMG only; default: pyamg's,
        the two translations of the 2x2 blocks).
    tol : float
        Relative residual for CG (default 1e-10).
    maxiter : int
        CG iteration limit (default 500); a residual above ``10 tol`` at the
        end raises ``RuntimeError``.
    singular : bool
        ``A`` is only semidefinite (periodic cell: translations are in the
        kernel) and ``b`` is consistent.  AMG then solves the coarsest level
        by pseudo-inverse instead of sparse LU.

    Returns
    -------
    x : ndarray like ``b``
    info : SolverInfo (``ndofs`` is set to ``n``; callers may replace it)
    """
    if method not in ("auto", "direct", "amg"):
        raise ValueError(f"method must be 'auto', 'direct' or 'amg', got {method!r}")
    n = A.shape[0]
    if method == "auto":
        method = "direct" if n <= DIRECT_LIMIT else "amg"
    B = b.reshape(n, -1)
    t0 = time.perf_counter()
    iters = 0
    if method == "direct":
        # minimum degree on A^T + A suits the symmetric pattern (faster than the default COLAMD on P2 disks)
        # (measured: validation/benchmarks/RESULTS.md, section 'Continuum: direct and AMG-CG solves')
        X = splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A").solve(B)
    else:
        Ab = A.tobsr(blocksize=(2, 2))
        ml = pyamg.smoothed_aggregation_solver(
            Ab,
            B=near_nullspace,
            symmetry="symmetric",
            strength=("symmetric", {"theta": 0.02}),
            improve_candidates=None,
            max_coarse=500,
            coarse_solver="pinv" if singular else "splu",
        )
        X = np.zeros_like(B)
        for j in range(B.shape[1]):
            if not np.any(B[:, j]):
                continue
            res: list[float] = []
            X[:, j] = ml.solve(B[:, j], tol=tol, accel="cg", maxiter=maxiter, residuals=res)
            iters = max(iters, len(res) - 1)
            if res[-1] > tol * res[0] * 10:
                raise RuntimeError(f"AMG-CG did not converge in {maxiter} iterations (residual {res[-1] / res[0]:.1e})")
    seconds = time.perf_counter() - t0
    nb = np.linalg.norm(B, axis=0)
    rr = np.linalg.norm(B - A @ X, axis=0) / np.where(nb > 0, nb, 1.0)
    info = SolverInfo(
        method="direct" if method == "direct" else "amg-cg",
        ndofs=n,
        nfree=n,
        iterations=iters,
        residual=float(rr.max()),
        seconds=seconds,
    )
    return X.reshape(b.shape), info

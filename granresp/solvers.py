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

__all__ = ["SolverInfo", "DirectSolver", "AMGSolver", "make_solver", "AUTO_DIRECT_MAX_DOF", "nested_dissection",
           "unstressed_part"]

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


def _node_graph(A, block: int):
    """Symmetric adjacency (CSR, no diagonal) of the ``block x block`` blocks of ``A``."""
    A = sp.csr_matrix(A)
    n = A.shape[0]
    nb = n // block
    cols = A.indices // block
    P = sp.csr_matrix((np.ones(A.nnz), cols, A.indptr), shape=(n, nb))
    G = P[0::block] if block == 1 else sum(P[a::block] for a in range(block))
    G = sp.csr_matrix(G + G.T)
    G.setdiag(0)
    G.eliminate_zeros()
    G.sort_indices()
    return G


def _levelset_nd(G, leaf: int = 64):
    """Nested dissection by breadth-first level sets (George's automatic ND), pure scipy.

    Each connected piece is cut by the middle level set of a BFS from a
    pseudo-peripheral node; parts first, separator last, recursively. For the
    planar contact networks here the separators are O(sqrt n), which is what
    gives nested dissection its O(n log n) fill in 2D.
    """
    from scipy.sparse.csgraph import breadth_first_order, connected_components, shortest_path

    def levels(sub, s):
        return shortest_path(sub, method="D", unweighted=True, indices=s)

    out = []

    def rec(nodes):
        if len(nodes) <= leaf:
            out.append(nodes)
            return
        sub = G[nodes][:, nodes]
        ncomp, lab = connected_components(sub, directed=False)
        if ncomp > 1:
            for c in range(ncomp):
                rec(nodes[lab == c])
            return
        d = levels(sub, 0)
        d = levels(sub, int(np.argmax(d)))  # pseudo-peripheral start
        d = d.astype(np.int64)
        cnt = np.bincount(d)
        cum = np.cumsum(cnt)
        L = int(np.searchsorted(cum, len(nodes) // 2))
        if L == 0 or L >= len(cnt) - 1:
            out.append(nodes[np.argsort(d, kind="stable")])
            return
        rec(nodes[d < L])
        rec(nodes[d > L])
        out.append(nodes[d == L])

    import sys

    lim = sys.getrecursionlimit()
    sys.setrecursionlimit(max(lim, 10_000))
    try:
        rec(np.arange(G.shape[0]))
    finally:
        sys.setrecursionlimit(lim)
    return np.concatenate(out) if out else np.arange(0)


def nested_dissection(A, block: int = 2, method: str = "auto"):
    """A fill-reducing symmetric permutation of ``A`` that keeps its ``block x block`` blocks together.

    Parameters
    ----------
    A : sparse (n, n), symmetric pattern
    block : int
        Degrees of freedom per node (2: x, y of a particle).
    method : {"auto", "metis", "levelset"}
        ``"metis"`` needs :mod:`pymetis` (optional dependency); ``"auto"`` uses
        it when it is installed and falls back to the pure-scipy level-set
        dissection otherwise.

    Returns
    -------
    perm : (n,) int
        ``A[perm][:, perm]`` is the reordered matrix.
    """
    n = A.shape[0]
    if n % block:
        block = 1
    G = _node_graph(A, block)
    if method in ("auto", "metis"):
        try:
            import pymetis
        except ImportError:
            if method == "metis":
                raise
            method = "levelset"
        else:
            res = pymetis.nested_dissection(adjacency=pymetis.CSRAdjacency(G.indptr, G.indices))
            nperm = np.asarray(res[0], dtype=np.int64)
    if method == "levelset":
        nperm = _levelset_nd(G)
    elif method != "auto" and method != "metis":
        raise ValueError(f"nested dissection method must be 'auto', 'metis' or 'levelset', got {method!r}")
    return (block * nperm[:, None] + np.arange(block)[None, :]).ravel()


#: ``DirectSolver(ordering="auto")`` uses nested dissection from this many unknowns
#: (below, SuperLU's MMD is as good and needs no graph work)
ND_MIN_DOF = 4000


class DirectSolver:
    """Sparse LU (SuperLU, symmetric mode) of a symmetric matrix, checked for definiteness.

    Parameters
    ----------
    A : sparse matrix, symmetric
    check_definite : bool
        Raise :class:`UnstablePackingError` when a pivot is negative or
        vanishes relative to the diagonal (``rcond_tol``).
    ordering : {"auto", "metis", "levelset", "mmd"}
        Fill-reducing ordering. ``"metis"`` / ``"levelset"``: nested
        dissection of the particle graph (:func:`nested_dissection`, the
        matrix is permuted symmetrically and factorised in natural order);
        ``"mmd"``: SuperLU's own minimum degree on ``A + A^T``. ``"auto"``:
        nested dissection (METIS when :mod:`pymetis` is installed) from
        ``ND_MIN_DOF`` unknowns, MMD below. On a tiled N = 1e5 Hertz packing
        METIS ND factorises 4x faster than MMD with 15 % less fill
        (validation/benchmarks/RESULTS.md, issue 3). A symmetric permutation
        leaves the inertia, hence the definiteness check, unchanged.
    block : int
        Unknowns per particle (keeps x, y together in the ordering).
    """

    method = "direct"

    def __init__(self, A, *, check_definite: bool = True, rcond_tol: float = 1e-13, ordering: str = "auto",
                 block: int = 2):
        t0 = time.perf_counter()
        self.A = sp.csc_matrix(A)
        n = self.A.shape[0]
        if ordering == "auto":
            ordering = "nd" if n >= ND_MIN_DOF else "mmd"
        self.ordering = ordering
        self.perm = None
        if ordering == "mmd":
            Af, spec = self.A, "MMD_AT_PLUS_A"
        elif ordering in ("nd", "metis", "levelset"):
            self.perm = nested_dissection(self.A, block=block, method="auto" if ordering == "nd" else ordering)
            Af, spec = sp.csc_matrix(sp.csr_matrix(self.A)[self.perm][:, self.perm]), "NATURAL"
        else:
            raise ValueError(f"ordering must be 'auto', 'metis', 'levelset' or 'mmd', got {ordering!r}")
        self.order_seconds = time.perf_counter() - t0
        try:
            self.lu = spla.splu(Af, permc_spec=spec, diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
        except RuntimeError as exc:  # exactly singular pivot
            raise UnstablePackingError(
                f"the dynamical matrix is singular ({exc}): the packing has a floppy mode "
                "(not rigid, or unjammed)") from None
        piv = self.lu.U.diagonal()
        self.n_negative = int(np.sum(piv < 0))
        diag = np.abs(Af.diagonal())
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
        x = self._lusolve(b)
        # one step of iterative refinement: cheap, and recovers digits lost to
        # the conditioning of near-jamming matrices
        x += self._lusolve(b - self.A @ x)
        res = _relres(self.A, x, b)
        info = SolverInfo("direct", 0, res, time.perf_counter() - t0, bool(res <= tol), self.setup_seconds)
        if raise_on_fail and not info.converged:
            raise ConvergenceError(f"direct solve left relative residual {res:.2e} > tol {tol:.1e}",
                                   history=[res], info=info)
        return x, info


    def _lusolve(self, b):
        if self.perm is None:
            return self.lu.solve(b)
        x = np.empty_like(b)
        x[self.perm] = self.lu.solve(np.ascontiguousarray(b[self.perm]))
        return x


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

"""Linear solvers for the dynamical matrix: sparse direct, AMG-preconditioned CG, auto.

Every solver is built once per matrix (factorisation / AMG hierarchy) and
then solves any number of right-hand sides, returning a :class:`SolverInfo`
with each solution (method, iterations, final relative residual, seconds,
converged), in the manner of pyamg's solver objects.

The matrices handed to these solvers are symmetric and, for a stable packing,
positive definite: the caller (:mod:`granresp.linalg.system`) has already removed the
translational zero modes by pinning one particle, or the system is clamped.

* ``DirectSolver``: SuperLU in symmetric mode (symmetric fill-reducing
  ordering, no pivoting off the diagonal). For a symmetric matrix that makes
  ``U = D L^T``, so the signs of ``diag(U)`` give the inertia (Sylvester's
  law): a negative pivot proves the matrix is not positive definite, which is
  how an unstable packing is detected — for free, during the factorisation.
  The fill-reducing ordering is METIS nested dissection of the particle
  graph when :mod:`pymetis` is installed (less fill than MMD on large
  packings), SuperLU's MMD otherwise.
  (measured: validation/benchmarks/RESULTS.md, section 'Direct solver: fill-reducing orderings')
* ``AMGSolver``: pyamg smoothed aggregation with the translations as
  near-nullspace, as preconditioner for conjugate gradients; options for the
  unstressed-network hierarchy as preconditioner and for deflating the
  lowest modes (neither pays on these matrices).
  (measured: validation/benchmarks/RESULTS.md, section 'AMG: unstressed hierarchy and deflation')
"""

from __future__ import annotations

import sys
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
import pyamg
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from scipy.sparse.csgraph import connected_components, shortest_path

from ..core.errors import ConvergenceError, UnstablePackingError

__all__ = [
    "SolverInfo",
    "DirectSolver",
    "AMGSolver",
    "make_solver",
    "AUTO_DIRECT_MAX_DOF",
    "nested_dissection",
    "coordinate_dissection",
    "unstressed_part",
    "relative_residual",
]

#: ``solver="auto"`` factorises up to this many unknowns (N ~ 1.25e6 particles)
#: and uses AMG above. The LU beats AMG-CG at every N and p measured, and AMG
#: gets relatively worse as p falls (iterations grow near jamming; the
#: factorisation does not care), so the cut-off is set by memory, not speed:
#: the largest system whose SuperLU factor (its memory per particle growing
#: like log N) fits in the memory of a workstation.
#: (measured: validation/benchmarks/RESULTS.md, section 'Direct vs AMG: the solver="auto" cut-off')
AUTO_DIRECT_MAX_DOF = 2_500_000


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


def relative_residual(A, x, b) -> float:
    """``max_k ||b_k - A x_k|| / ||b_k||`` over the columns of ``b`` (the absolute residual where ``b_k = 0``).

    Parameters
    ----------
    A : sparse or dense (n, n)
        The matrix.
    x : (n,) or (n, k) float
        Solution(s).
    b : (n,) or (n, k) float
        Right-hand side(s).

    Returns
    -------
    float
        The largest relative residual.
    """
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

    lim = sys.getrecursionlimit()
    sys.setrecursionlimit(max(lim, 10_000))
    try:
        rec(np.arange(G.shape[0]))
    finally:
        sys.setrecursionlimit(lim)
    return np.concatenate(out) if out else np.arange(0)


def coordinate_dissection(positions, G, leaf: int = 32) -> np.ndarray:
    """Nested dissection of a particle graph by coordinate bisection.

    Each piece is halved at the median of its longer coordinate extent; the
    particles of the first half that touch the second (edges of ``G``, so
    bonds across the periodic boundary count) are its separator, numbered
    after both halves, recursively down to ``leaf`` particles. Deterministic
    (a median by selection, no randomness, no BLAS).

    For jammed packings this is the ordering to factorise by where the
    positions are at hand: SuperLU's MMD spends most of its time ordering
    (N = 1e5: ~30 s of ~34 s), while this ordering takes a quarter of a
    second and the factorisation ~10x less time, for ~30 % more fill.
    (measured: validation/benchmarks/RESULTS.md, section 'Newton at N = 1e5: the ordering of the LU')

    Parameters
    ----------
    positions : (n, 2) float
        Particle coordinates (any consistent length unit; periodic images need
        not be unwrapped).
    G : sparse (n, n)
        Symmetric adjacency of the particles (diagonal ignored).
    leaf : int
        Pieces of at most this many particles are not cut further.

    Returns
    -------
    order : (n,) int
        Particle permutation: ``G[order][:, order]`` is the reordered graph.
    """
    G = sp.csr_matrix(G)
    n = G.shape[0]
    pos = np.asarray(positions, dtype=float)
    if pos.shape != (n, 2):
        raise ValueError(f"positions must have shape ({n}, 2), got {pos.shape}")
    indptr, indices = G.indptr, G.indices
    right = np.zeros(n, bool)
    is_sep = np.zeros(n, bool)
    out = []

    def rec(nodes):
        if len(nodes) <= leaf:
            out.append(nodes)
            return
        p = pos[nodes]
        axis = int(np.argmax(p.max(axis=0) - p.min(axis=0)))
        h = len(nodes) // 2
        part = np.argpartition(p[:, axis], h)
        first, second = nodes[part[:h]], nodes[part[h:]]
        right[second] = True
        cnt = indptr[first + 1] - indptr[first]
        starts = np.repeat(indptr[first] - (np.cumsum(cnt) - cnt), cnt)
        nb = indices[starts + np.arange(int(cnt.sum()))]
        touching = np.repeat(first, cnt)[right[nb]]
        right[second] = False
        is_sep[touching] = True
        sep = is_sep[first]
        is_sep[touching] = False
        rec(first[~sep])
        rec(second)
        out.append(first[sep])

    lim = sys.getrecursionlimit()
    sys.setrecursionlimit(max(lim, 10_000))
    try:
        rec(np.arange(n))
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
        ``"metis"`` needs :mod:`pymetis` (optional dependency; ``"auto"`` is
        the same). ``"levelset"``: the pure-scipy level-set dissection — kept
        for studies only: it gives more fill than SuperLU's MMD, so the direct
        solver never picks it by itself.
        (measured: validation/benchmarks/RESULTS.md, section 'Direct solver: fill-reducing orderings')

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
        import pymetis

        res = pymetis.nested_dissection(adjacency=pymetis.CSRAdjacency(G.indptr, G.indices))
        nperm = np.asarray(res[0], dtype=np.int64)
    elif method == "levelset":
        nperm = _levelset_nd(G)
    else:
        raise ValueError(f"nested dissection method must be 'auto', 'metis' or 'levelset', got {method!r}")
    return (block * nperm[:, None] + np.arange(block)[None, :]).ravel()


def _have_pymetis() -> bool:
    try:
        import pymetis  # noqa: F401
    except ImportError:
        return False
    return True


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
        vanishes relative to the diagonal (``rcond_tol``). Default True.
    rcond_tol : float
        Smallest accepted ``|pivot| / |diagonal entry|`` (default 1e-13).
    ordering : {"auto", "metis", "levelset", "mmd"} or (n,) int array
        Fill-reducing ordering: a method, or a symmetric permutation already
        made (e.g. by :func:`coordinate_dissection`, blocks kept together). ``"metis"`` / ``"levelset"``: nested
        dissection of the particle graph (:func:`nested_dissection`, the
        matrix is permuted symmetrically and factorised in natural order);
        ``"mmd"``: SuperLU's own minimum degree on ``A + A^T``. ``"auto"`` (the
        default): METIS nested dissection from ``ND_MIN_DOF`` unknowns when
        :mod:`pymetis` is installed, MMD otherwise. On large
        packings METIS ND has less fill than MMD and is not slower to factorise.
        (measured: validation/benchmarks/RESULTS.md, section 'Direct solver: fill-reducing orderings')
        A symmetric permutation leaves the inertia, hence the definiteness
        check, unchanged.
    block : int
        Unknowns per particle (keeps x, y together in the ordering; default 2).

    Attributes
    ----------
    n_negative : int
        Negative pivots, i.e. negative eigenvalues (Sylvester's law of inertia).
    min_pivot_ratio : float
        Smallest ``|pivot| / |diagonal entry|``.
    setup_seconds : float
        Ordering and factorisation time.
    """

    method = "direct"

    def __init__(
        self, A, *, check_definite: bool = True, rcond_tol: float = 1e-13, ordering: str = "auto", block: int = 2
    ):
        t0 = time.perf_counter()
        self.A = sp.csc_matrix(A)
        n = self.A.shape[0]
        self.perm = None
        if not isinstance(ordering, str):
            perm = np.asarray(ordering)
            if perm.shape != (n,) or not np.array_equal(np.sort(perm), np.arange(n)):
                raise ValueError(f"ordering must be a permutation of the {n} unknowns or a method name")
            self.perm, ordering = perm, "given"
        elif ordering == "auto":
            ordering = "metis" if n >= ND_MIN_DOF and _have_pymetis() else "mmd"
        self.ordering = ordering
        if ordering in ("metis", "levelset"):
            self.perm = nested_dissection(self.A, block=block, method=ordering)
        elif ordering != "mmd" and self.perm is None:
            raise ValueError(f"ordering must be 'auto', 'metis', 'levelset' or 'mmd', got {ordering!r}")
        if self.perm is None:
            Af, spec = self.A, "MMD_AT_PLUS_A"
        else:
            Af, spec = sp.csc_matrix(sp.csr_matrix(self.A)[self.perm][:, self.perm]), "NATURAL"
        self.order_seconds = time.perf_counter() - t0
        try:
            self.lu = spla.splu(Af, permc_spec=spec, diag_pivot_thresh=0.0, options=dict(SymmetricMode=True))
        except RuntimeError as exc:  # exactly singular pivot
            raise UnstablePackingError(
                f"the dynamical matrix is singular ({exc}): the packing has a floppy mode (not rigid, or unjammed)"
            ) from None
        piv = self.lu.U.diagonal()
        self.n_negative = int(np.sum(piv < 0))
        diag = np.abs(Af.diagonal())
        self.min_pivot_ratio = (
            float(np.min(np.abs(piv) / np.maximum(diag[self.lu.perm_c], 1e-300))) if len(piv) else 1.0
        )
        if check_definite:
            if self.n_negative:
                raise UnstablePackingError(
                    f"the dynamical matrix has {self.n_negative} negative eigenvalue(s): the packing is "
                    "mechanically unstable (not at an energy minimum)"
                )
            if self.min_pivot_ratio < rcond_tol:
                raise UnstablePackingError(
                    f"the dynamical matrix is numerically singular (smallest pivot / diagonal = "
                    f"{self.min_pivot_ratio:.2e}): the packing has a floppy mode"
                )
        self.setup_seconds = time.perf_counter() - t0

    def solve(self, b, tol: float = 1e-10, raise_on_fail: bool = True):
        """Solve ``A x = b`` for one (n,) or several (n, k) right-hand sides.

        Parameters
        ----------
        b : (n,) or (n, k) float
            Right-hand side(s).
        tol : float
            Relative residual to reach (iterative refinement: up to three steps).
        raise_on_fail : bool
            Raise :class:`~granresp.ConvergenceError` when ``tol`` is missed.

        Returns
        -------
        x : ndarray
            The solution, shaped as ``b``.
        info : SolverInfo
            Residual, convergence and timings.
        """
        t0 = time.perf_counter()
        b = np.asarray(b, float)
        x = self.apply_inverse(b)
        # iterative refinement (one step, up to three while above tol and improving): cheap, and
        # recovers digits lost to the conditioning of near-jamming matrices
        x += self.apply_inverse(b - self.A @ x)
        res = relative_residual(self.A, x, b)
        for _ in range(2):
            if res <= tol:
                break
            x1 = x + self.apply_inverse(b - self.A @ x)
            r1 = relative_residual(self.A, x1, b)
            if not r1 < res:
                break
            x, res = x1, r1
        info = SolverInfo("direct", 0, res, time.perf_counter() - t0, bool(res <= tol), self.setup_seconds)
        if raise_on_fail and not info.converged:
            raise ConvergenceError(
                f"direct solve left relative residual {res:.2e} > tol {tol:.1e}", history=[res], info=info
            )
        return x, info

    def apply_inverse(self, b):
        """One application of the factorisation, ``A^-1 b`` without refinement or residual check.

        Parameters
        ----------
        b : (n,) or (n, k) float
            Right-hand side(s).

        Returns
        -------
        ndarray
            ``A^-1 b``, shaped as ``b``.
        """
        if self.perm is None:
            return self.lu.solve(b)
        x = np.empty_like(b)
        x[self.perm] = self.lu.solve(np.ascontiguousarray(b[self.perm]))
        return x


def unstressed_part(A, block: int = 2):
    """The unstressed-network matrix hidden in a prestressed dynamical matrix.

    Every off-diagonal 2x2 block of ``H`` is ``-K_c`` with
    ``K_c = k n n^T - (f/r)(I - n n^T)``: its positive eigen-part is the spring
    term ``k n n^T`` and its negative part the prestress. Keeping only the
    positive parts of the off-diagonal blocks and rebuilding the diagonal
    blocks as minus their row sums (plus whatever the diagonal holds for
    contacts with removed degrees of freedom, left as it is) gives the
    ``prestress=False`` matrix up to those boundary terms — positive
    semi-definite, no soft prestress modes. Used as ``precond_matrix="unstressed"``.

    Parameters
    ----------
    A : sparse matrix
        A prestressed dynamical matrix.
    block : int
        Block size (2 in 2D).

    Returns
    -------
    scipy.sparse.csr_matrix
        The unstressed part.
    """
    A = sp.csr_matrix(A)
    Ab = A.tobsr(blocksize=(block, block))
    rows = np.repeat(np.arange(Ab.shape[0] // block), np.diff(Ab.indptr))
    cols = Ab.indices
    data = Ab.data.copy()
    off = rows != cols
    # -K_c = offdiag block; positive part of K_c = -(negative part of the block)
    w, V = np.linalg.eigh(0.5 * (data[off] + np.transpose(data[off], (0, 2, 1))))
    neg = np.minimum(w, 0.0)
    newoff = np.einsum("cij,cj,ckj->cik", V, neg, V)
    nb = Ab.shape[0] // block
    rowsum_old = np.zeros((nb, block, block))
    np.add.at(rowsum_old, rows[off], data[off])
    rowsum_new = np.zeros((nb, block, block))
    np.add.at(rowsum_new, rows[off], newoff)
    dg = ~off
    # old diagonal = -(old off-diagonal row sum) + boundary part; keep the boundary part
    boundary = data[dg] + rowsum_old[rows[dg]]
    data[dg] = boundary - rowsum_new[rows[dg]]
    data[off] = newoff
    return sp.bsr_matrix((data, cols, Ab.indptr), shape=A.shape).tocsr()


class _Deflated(spla.LinearOperator):
    """Balancing (A-DEF2-type) two-level preconditioner ``P^T M P + Z E^-1 Z^T``, ``P = I - A Z E^-1 Z^T``."""

    def __init__(self, A, M, Z):
        super().__init__(float, A.shape)
        self.M, self.Z = M, Z
        self.AZ = A @ Z
        self.Ei = np.linalg.inv(Z.T @ self.AZ)

    def _matvec(self, r):
        r = np.ravel(r)
        c = self.Ei @ (self.Z.T @ r)
        v = self.M @ (r - self.AZ @ c)
        return v - self.Z @ (self.Ei @ (self.AZ.T @ v)) + self.Z @ c


class AMGSolver:
    """pyamg smoothed-aggregation hierarchy used as preconditioner for CG.

    Parameters
    ----------
    A : sparse matrix, symmetric positive definite
    B : (n, m) array
        Near-nullspace candidates (the translations for a packing).
    accel : {"cg", "minres", "gmres"}
        Krylov accelerator (default ``"cg"``).
    maxiter : int
        Iteration limit of each Krylov run (default 2000).
    precond_matrix : None, "unstressed" or sparse matrix
        Build the hierarchy on this matrix instead of ``A`` (CG still solves
        ``A``). ``"unstressed"``: :func:`unstressed_part` of ``A`` (the spring
        network without the ``-(f/r)`` prestress term, whose soft modes near
        jamming are what slows AMG down). A caller that has the
        ``prestress=False`` matrix can pass it directly, e.g.
        ``linear_system(packing, solver="amg", precond_matrix=H0)`` (it must
        be on the same degrees of freedom, pinned block removed). Only the
        string form goes through :func:`granresp.linalg.system.linear_system`, whose
        cache key must be hashable; a matrix needs ``AMGSolver`` built
        directly (e.g. ``dataclasses.replace(system, solver=AMGSolver(...))``).
    deflate : int
        Number of lowest modes of ``A`` to deflate in CG (0, the default:
        none). They are found by LOBPCG preconditioned by the hierarchy
        (``deflate_maxiter`` iterations, default 20, paid once per matrix, in
        ``setup_seconds``) and enter a balancing (A-DEF2) preconditioner.
    deflate_maxiter : int
        LOBPCG iterations for the deflated modes (default 20).
    blocksize : int or None
        Build the hierarchy on the 2x2-block (BSR) form of the matrix.
    extra_candidates : (n, k) array, optional
        More near-nullspace candidates appended to ``B``, e.g. the local
        rotation field ``(-y_i, x_i)`` of the free particles (which only the
        caller knows: it needs positions). They lower the iteration count
        somewhat, at a higher operator complexity.
        (measured: validation/benchmarks/RESULTS.md, section 'AMG: local rotations as near-nullspace candidates')
        Arrays are not hashable, so this cannot go through
        ``linear_system``'s cache key either (see ``precond_matrix``).
    **sa_options :
        Passed on to ``pyamg.smoothed_aggregation_solver`` (``smooth``,
        ``strength``, ``presmoother``, ``improve_candidates``, ...); the
        defaults here are ``strength="symmetric"``, ``smooth="energy"``,
        ``max_coarse=500``.

    Notes
    -----
    Neither the unstressed hierarchy nor deflation of the exact lowest modes
    brings the iteration count near jamming down enough to pay for itself;
    the low end of the spectrum is a continuum of soft modes, not a few
    outliers. The options are kept for studies.
    (measured: validation/benchmarks/RESULTS.md, section 'AMG: unstressed hierarchy and deflation')

    The Krylov run is restarted from its own result (``AMG_RESTARTS`` times
    at most) while the true residual misses ``tol``; CG meeting negative
    curvature raises :class:`UnstablePackingError`.
    """

    def __init__(
        self,
        A,
        B=None,
        *,
        accel: str = "cg",
        maxiter: int = 2000,
        precond_matrix=None,
        deflate: int = 0,
        deflate_maxiter: int = 20,
        blocksize=None,
        extra_candidates=None,
        **sa_options,
    ):

        t0 = time.perf_counter()
        self.A = sp.csr_matrix(A)
        opts = dict(strength="symmetric", smooth="energy", max_coarse=500)
        opts.update(sa_options)
        if precond_matrix is None:
            P = self.A
        elif isinstance(precond_matrix, str):
            if precond_matrix != "unstressed":
                raise ValueError(f"precond_matrix must be a matrix or 'unstressed', got {precond_matrix!r}")
            P = unstressed_part(self.A)
        else:
            P = sp.csr_matrix(precond_matrix)
            if P.shape != self.A.shape:
                raise ValueError(f"precond_matrix has shape {P.shape}, the system {self.A.shape}")
        if extra_candidates is not None:
            extra = np.asarray(extra_candidates, float).reshape(self.A.shape[0], -1)
            B = extra if B is None else np.column_stack([np.asarray(B, float).reshape(self.A.shape[0], -1), extra])
        if blocksize:
            P = P.tobsr(blocksize=(blocksize, blocksize))
        self.ml = pyamg.smoothed_aggregation_solver(P, B=B, symmetry="symmetric", **opts)
        self.own_hierarchy = precond_matrix is None
        self.accel = accel
        self.maxiter = maxiter
        self.method = f"amg-{accel}"
        self.M = None
        if not self.own_hierarchy or deflate:
            self.M = self.ml.aspreconditioner(cycle="V")
        self.n_deflated = int(deflate)
        if deflate:
            rng = np.random.default_rng(0)
            X = rng.standard_normal((self.A.shape[0], int(deflate)))

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                _, Z = spla.lobpcg(self.A, X, M=self.M, largest=False, tol=1e-3, maxiter=deflate_maxiter)
            self.M = _Deflated(self.A, self.M, Z)
            self.method += f"-defl{int(deflate)}"
        if precond_matrix is not None:
            self.method += "-unstressed" if isinstance(precond_matrix, str) else "-precond"
        self.setup_seconds = time.perf_counter() - t0

    def _krylov(self, b, tol, x0, res):

        # pyamg's CG stops with a warning when it meets negative curvature (p.A.p <= 0): for a
        # dynamical matrix that proves an unstable packing, which must be an error, not a warning
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            if self.M is None:
                x = self.ml.solve(b, x0=x0, tol=tol, accel=self.accel, maxiter=self.maxiter, residuals=res)
            else:
                solver = getattr(pyamg.krylov, self.accel)
                x, _ = solver(self.A, b, x0=x0, tol=tol, M=self.M, maxiter=self.maxiter, residuals=res)
        for w in caught:
            if "Indefinite" in str(w.message):
                raise UnstablePackingError(
                    "the dynamical matrix is not positive definite (CG met a direction of negative curvature): "
                    "the packing is mechanically unstable; granresp.stability(packing) counts the negative modes"
                )
            warnings.warn_explicit(w.message, w.category, w.filename, w.lineno)
        return x

    def solve(self, b, tol: float = 1e-10, raise_on_fail: bool = True, x0=None):
        """Solve ``A x = b`` to relative residual ``tol`` (one or several right-hand sides).

        Parameters
        ----------
        b : (n,) or (n, k) float
            Right-hand side(s); several are solved one after the other.
        tol : float
            Relative residual to reach (true residual; restarts while it is missed).
        raise_on_fail : bool
            Raise :class:`~granresp.ConvergenceError` when ``tol`` is missed.
        x0 : (n,) float, optional
            Initial guess (one right-hand side).

        Returns
        -------
        x : ndarray
            The solution, shaped as ``b``.
        info : SolverInfo
            Iterations, residual history, convergence and timings.
        """
        b = np.asarray(b, float)
        if b.ndim == 2:
            out = [self.solve(b[:, k], tol, raise_on_fail) for k in range(b.shape[1])]
            x = np.column_stack([o[0] for o in out])
            infos = [o[1] for o in out]
            info = SolverInfo(
                self.method,
                max(i.iterations for i in infos),
                max(i.residual for i in infos),
                sum(i.seconds for i in infos),
                all(i.converged for i in infos),
                self.setup_seconds,
                tuple(h for i in infos for h in i.history),
            )
            return x, info
        t0 = time.perf_counter()
        res = []
        nb = np.linalg.norm(b)
        if nb == 0:
            return np.zeros_like(b), SolverInfo(self.method, 0, 0.0, 0.0, True, self.setup_seconds)
        x = self._krylov(b, tol, x0, res)
        rel = relative_residual(self.A, x, b)
        for _ in range(AMG_RESTARTS):
            # CG's recursive residual drifts from the true one at tight tolerances, so the true
            # residual can end just above tol; a restart from x iterates on the true residual
            # (measured: validation/benchmarks/RESULTS.md, section 'AMG-CG: recursive and true residual')
            if rel <= tol * 1.0000001:
                break
            more = []
            x = self._krylov(b, tol, x, more)
            res += more[1:]
            rel = relative_residual(self.A, x, b)
        hist = tuple(float(r) / nb for r in res)
        info = SolverInfo(
            self.method,
            max(len(res) - 1, 0),
            rel,
            time.perf_counter() - t0,
            bool(rel <= tol * 1.0000001),
            self.setup_seconds,
            hist,
        )
        if raise_on_fail and not info.converged:
            raise ConvergenceError(
                f"AMG-{self.accel} missed tol {tol:.1e}: relative residual {rel:.2e} after "
                f"{info.iterations} iterations",
                history=hist,
                info=info,
            )
        return x, info


#: restarts of the Krylov iteration from its own result while the true residual misses ``tol``
AMG_RESTARTS = 2


def make_solver(A, method: str = "auto", B=None, **options):
    """Build a solver for ``A``: ``"direct"``, ``"amg"`` or ``"auto"``.

    ``"auto"`` factorises up to ``AUTO_DIRECT_MAX_DOF`` unknowns (where the
    factorisation is both faster and fits in memory, see its comment) and
    uses AMG above; options are dropped for ``"auto"``. ``options`` go to
    :class:`DirectSolver` (``ordering``, ``check_definite``) or
    :class:`AMGSolver` (``precond_matrix``, ``deflate``, ``blocksize``, pyamg
    options) — through ``linear_system(packing, solver=..., **options)``.

    Parameters
    ----------
    A : sparse matrix
        Symmetric positive definite.
    method : {"auto", "direct", "amg"}
        The solver.
    B : (n, m) array, optional
        Near-nullspace candidates for AMG.
    **options
        Options of the solver class.

    Returns
    -------
    DirectSolver or AMGSolver
        The set-up solver (factorised, or its hierarchy built).
    """
    if method == "auto":
        method = "direct" if A.shape[0] <= AUTO_DIRECT_MAX_DOF else "amg"
        options = {}
    if method == "direct":
        return DirectSolver(A, **options)
    if method == "amg":
        return AMGSolver(A, B, **options)
    raise ValueError(f"solver must be 'auto', 'direct' or 'amg', got {method!r}")

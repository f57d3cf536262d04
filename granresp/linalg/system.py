"""The linear system of a packing: dynamical matrix on the free particles, gauge, solver.

A :class:`LinearSystem` is built once per (packing, prestress, free set,
solver) and cached on the packing, so every load of a scene reuses one
factorisation or AMG hierarchy.

Free set and gauge: rattlers are never in the system. In a periodic system
every non-rattler is free, the matrix has the two translations as zero
modes, and one particle is pinned to remove them; solutions are returned
with zero mean displacement over the free particles (the translational
gauge), and right-hand sides must carry no net force. In a clamped system
(some particles held) the matrix is definite and nothing is pinned.

Before anything is solved the packing is checked (:func:`check_packing`): it
must have a rigid backbone (at least the Maxwell count of contacts) and be
force-balanced to ``max(BALANCE_THRESHOLD, 100 x balance_floor)`` (max net
force relative to the mean contact force), since the linear response of an
unbalanced packing is not that of a minimum. The threshold sits far above
float64 round-off, both of the packings made by :func:`granresp.jam` and of
packings from long-double codes rounded to float64, and far below residuals
of order the contact forces.
(measured: validation/benchmarks/RESULTS.md, section 'Float64 force balance of jammed packings')
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core.errors import UnstablePackingError
from .hessian import dof_index, dynamical_matrix
from .solvers import SolverInfo, make_solver, relative_residual

__all__ = ["LinearSystem", "linear_system", "check_packing", "BALANCE_THRESHOLD"]

#: largest accepted max net force / mean contact force (see module docstring)
BALANCE_THRESHOLD = 1e-7


def check_packing(packing) -> None:
    """Refuse a packing whose linear response would be meaningless.

    Parameters
    ----------
    packing : Packing
        The packing to check.

    Raises
    ------
    UnstablePackingError
        No rigid backbone (all rattlers, or fewer backbone contacts than the
        Maxwell count ``2 N_nr - 2``, which leaves floppy modes), or not
        force-balanced to ``max(BALANCE_THRESHOLD, 100 balance_floor)``.
        :func:`granresp.stability` diagnoses such packings without raising.
    """
    nnr = packing.n_nonrattlers
    if nnr == 0 or len(packing.backbone) == 0:
        raise UnstablePackingError("the packing is not jammed: every particle is a rattler (no rigid backbone)")
    # Maxwell count: 2 nnr - 2 non-trivial degrees of freedom need at least as many contacts
    if len(packing.backbone) < 2 * nnr - 2:
        raise UnstablePackingError(
            f"the packing is not jammed: {len(packing.backbone)} contacts cannot hold {nnr} non-rattlers "
            f"(z = {packing.z:.4f} < z_iso = 4 - 4/N = {packing.z_iso_finite:.4f}): it has floppy modes"
        )
    rel = packing.relative_residual
    thr = max(BALANCE_THRESHOLD, 100.0 * packing.balance_floor)
    if not rel <= thr:
        raise UnstablePackingError(
            f"the packing is not force-balanced: max net force / mean contact force = {rel:.2e} exceeds "
            f"{thr:.1e}; relax it first (e.g. granresp.jam) — linear response is only defined at a minimum"
        )


@dataclass(frozen=True, eq=False)
class LinearSystem:
    """Dynamical matrix of the free particles with its solver.

    Attributes
    ----------
    free : (N,) bool
        Particles in the system (non-rattlers not held).
    dof : (N,) int
        Block index of each free particle, -1 otherwise.
    H : sparse (2 n_free, 2 n_free)
        Dynamical matrix (force / length).
    pinned : int or None
        Block index pinned to fix the translations (periodic systems), None
        when some non-rattler is held.
    keep : (2 n_free,) bool
        Degrees of freedom handed to the solver (all but the pinned block).
    solver : DirectSolver or AMGSolver
        Built on ``H`` with the pinned block removed.
    prestress : bool
        Whether ``H`` includes the ``-(f/r) u_perp^2`` term.
    """

    free: np.ndarray
    dof: np.ndarray
    H: object
    pinned: int | None
    keep: np.ndarray
    solver: object
    prestress: bool

    @property
    def n_free(self) -> int:
        """Number of free particles (the system has ``2 n_free`` unknowns before pinning)."""
        return int(self.free.sum())

    def solve(self, rhs, tol: float = 1e-10, raise_on_fail: bool = True):
        """Solve ``H u = rhs`` on the free degrees of freedom.

        Parameters
        ----------
        rhs : (2 n_free,) or (2 n_free, k)
            Forces on the free particles (x, y interleaved). In a periodic
            system their net force is removed first (it has no solution).
        tol : float
            Relative residual asked of the solver (default 1e-10).
        raise_on_fail : bool
            Raise :class:`~granresp.core.errors.ConvergenceError` when ``tol``
            is missed (else return the solution and its ``info``).

        Returns
        -------
        u : like ``rhs``
            Displacements; periodic systems in the zero-mean gauge.
        info : SolverInfo
            Its ``residual`` is recomputed on the full system (pinned block
            included) for a periodic system or several right-hand sides.

        Raises
        ------
        UnstablePackingError
            When ``rhs . u < 0`` for some right-hand side: ``H`` is not
            positive definite (the check AMG needs, as it cannot see the inertia).
        """
        rhs = np.asarray(rhs, float)
        one = rhs.ndim == 1
        b = rhs[:, None] if one else rhs
        if self.pinned is not None:
            m = b.reshape(-1, 2, b.shape[1]).mean(axis=0)
            b = (b.reshape(-1, 2, b.shape[1]) - m[None]).reshape(b.shape)
        bk = b[self.keep]
        x, info = self.solver.solve(bk, tol=tol, raise_on_fail=raise_on_fail)
        # b.u = u.H.u must be positive for a definite H (AMG cannot see the inertia)
        work = np.einsum("ik,ik->k", bk, x)
        if np.any(work < -1e-12 * np.linalg.norm(bk, axis=0) * np.linalg.norm(x, axis=0)):
            raise UnstablePackingError(
                "the dynamical matrix is not positive definite (u.H.u < 0): the packing is mechanically unstable"
            )
        u = np.zeros_like(b)
        u[self.keep] = x
        if self.pinned is not None:
            ub = u.reshape(-1, 2, b.shape[1])
            u = (ub - ub.mean(axis=0)[None]).reshape(b.shape)
        if self.pinned is not None or not one:
            info = SolverInfo(
                info.method,
                info.iterations,
                relative_residual(self.H, u, b),
                info.seconds,
                info.converged,
                info.setup_seconds,
                info.history,
            )
        return (u[:, 0] if one else u), info


def _translations(n_free):
    B = np.zeros((2 * n_free, 2))
    B[0::2, 0] = 1.0
    B[1::2, 1] = 1.0
    return B


def linear_system(packing, prestress: bool = True, held=None, solver: str = "auto", **solver_options) -> LinearSystem:
    """The (cached) linear system of ``packing``.

    Parameters
    ----------
    packing : Packing
    prestress : bool
        Include the ``-(f/r) u_perp^2`` term (paper Eq. 1).
    held : (N,) bool, optional
        Particles held fixed (clamped boundary). ``None`` (or a mask holding
        only rattlers): periodic, one particle pinned.
    solver : {"auto", "direct", "amg"}
        See :func:`granresp.linalg.solvers.make_solver`.
    **solver_options
        Passed to the solver; they are part of the cache key, so their values
        must be hashable.

    Returns
    -------
    LinearSystem
        The matrix on the free degrees of freedom and its set-up solver, cached on the packing.

    Raises
    ------
    UnstablePackingError
        From :func:`check_packing`, or from the factorisation when ``H`` is
        not positive definite.
    """
    check_packing(packing)
    free = ~np.asarray(packing.rattlers)
    held_key = None
    if held is not None:
        held = np.asarray(held, bool)
        if held.shape != (packing.n,):
            raise ValueError(f"held must be a boolean mask of shape ({packing.n},), got {held.shape}")
        free = free & ~held
        held_key = np.packbits(held).tobytes()
        if not free.any():
            raise ValueError("no particle is free: the clamp holds every non-rattler")
    key = (bool(prestress), held_key, solver, tuple(sorted(solver_options.items())))
    cache = packing.__dict__.setdefault("_linear_systems", {})
    if key in cache:
        return cache[key]
    dof = dof_index(free)
    H = dynamical_matrix(packing.backbone, dof, prestress=prestress)
    nf = int(free.sum())
    pinned = 0 if held is None or not (held & ~packing.rattlers).any() else None
    keep = np.ones(2 * nf, bool)
    if pinned is not None:
        keep[2 * pinned : 2 * pinned + 2] = False
    Hk = H[keep][:, keep]
    B = _translations(nf)[keep]
    s = make_solver(Hk, solver, B=B, **solver_options)
    system = LinearSystem(free=free, dof=dof, H=H, pinned=pinned, keep=keep, solver=s, prestress=bool(prestress))
    cache[key] = system
    return system

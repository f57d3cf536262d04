"""L-BFGS relaxation of an enthalpy state: the quasi-Newton recursion, a strong-Wolfe line search, compiled sums.

Variables are the reduced centres ``X = F^-1 x`` and the box variables times
``sqrt(N <d>^2)`` (the same mass weighting as FIRE): ``F = e^lam I`` in the
isotropic mode, ``F = [[e^a, c], [0, e^b]]`` in the shear mode (``F`` the
deformation of the cell since the call). The minimised function is
``U + p A_ref (A/A_ref - 1)``, the enthalpy less a constant, which keeps its
changes resolvable in float64 where ``p A >> U``.

The method is L-BFGS (Nocedal & Wright, *Numerical Optimization*, 2nd ed.,
Alg. 7.4 and 7.5) with ``LBFGS_MEMORY`` pairs and the scaling
``gamma = s.y / y.y``; the line search finds a step satisfying the strong
Wolfe conditions (``c1 = 1e-3``, ``c2 = 0.9``, the constants of L-BFGS-B's
``dcsrch``) by bracketing and safeguarded cubic interpolation (N&W Alg. 3.5
and 3.6). Near the float64 floor of the enthalpy, where its changes are
round-off, a step is accepted by the *approximate* Wolfe conditions of Hager
& Zhang (SIAM J. Optim. 16, 170, 2005): the slope alone, ``(2 c1 - 1) g0.d >=
g.d >= c2 g0.d``, when the enthalpy has not risen by more than its
round-off. When no acceptable step is found the memory is dropped and the
iteration restarts along the gradient; a second failure in a row ends it.

The whole iteration runs in one compiled kernel
(:mod:`granresp.jamming.compiled_lbfgs`), which returns to Python every
:data:`REPORT_EVERY` evaluations (progress, interrupts). Every sum over particles
(dot products of the recursion, forces, energy) runs in fixed blocks in a fixed
order, never in BLAS, and the 2x2 cell algebra is written out: the iterates, and
so the minimum reached, are the same bits on every machine and at every thread
count, serial or parallel.
(measured: validation/benchmarks/RESULTS.md, section 'Jamming: compiled kernels and machine independence')
"""

from __future__ import annotations

import numpy as np

from . import compiled_lbfgs as ck
from .state import EnthalpyState, RelaxResult

__all__ = ["lbfgs", "LBFGS_MEMORY", "WOLFE_C1", "WOLFE_C2", "REPORT_EVERY"]

#: L-BFGS memory (correction pairs)
LBFGS_MEMORY = 8
#: sufficient-decrease and curvature constants of the strong Wolfe conditions (the kernel's)
WOLFE_C1, WOLFE_C2 = ck._C1, ck._C2
#: evaluations between the kernel's returns to Python (at the next completed iteration)
REPORT_EVERY = 250


def lbfgs(
    state: EnthalpyState,
    *,
    ftol: float,
    ptol: float,
    max_steps: int,
    skin: float,
    progress=None,
    parallel: bool | None = None,
) -> RelaxResult:
    """Relax ``state`` in place with L-BFGS on the enthalpy.

    Stops at ``max |F| <= ftol`` (and the stress error of
    :func:`~granresp.jamming.state.stress_error` within ``ptol``), after
    ``max_steps`` evaluations, or when two line searches in a row (the second
    along the gradient, with a fresh memory) find no lower enthalpy.

    Parameters
    ----------
    state : EnthalpyState
        Relaxed in place (fixed, isotropic or shear box).
    ftol : float
        Largest net force on a particle (absolute, force).
    ptol : float
        Relative stress error.
    max_steps : int
        Enthalpy evaluations at most.
    skin : float
        Verlet-list skin (length).
    progress : callable, optional
        Called as ``progress(evaluations, max_force, stress_error)`` about every
        :data:`REPORT_EVERY` evaluations.
    parallel : bool, optional
        The threaded kernels (numba's threads) or the serial ones; default: threaded from
        :data:`~granresp.jamming.compiled_lbfgs.PARALLEL_MIN` particles (the vector algebra from
        :data:`~granresp.jamming.compiled_lbfgs.VECTOR_PARALLEL_MIN`). All give the same bits.

    Returns
    -------
    RelaxResult
        ``steps`` counts enthalpy evaluations.
    """
    st = state
    n = len(st.radii)
    if parallel is None:
        parallel = n >= ck.PARALLEL_MIN
    kernel = ck.minimiser()
    laws = st.law.compiled()
    box = 0 if st.fixed_box else (2 if st.shear else 1)
    nbox = (0, 1, 3)[box]
    X = np.ascontiguousarray(st.x, dtype=float).copy()
    radii = np.ascontiguousarray(st.radii, dtype=float)
    rmax = float(radii.max())
    sq = float(np.sqrt(n * (2.0 * float(radii.mean())) ** 2))
    cell0_ref = np.ascontiguousarray(st.cell0, dtype=float).copy()
    params = np.array(st.law.vector, dtype=float)  # writable: the kernel's signature
    nq = 2 * n + nbox
    q = np.zeros(nq)
    q[: 2 * n] = X.ravel()
    m = LBFGS_MEMORY
    work = [np.zeros(nq) for _ in range(6)]  # g, d, qt, gt, s, y
    S, Y, rho = np.zeros((m, nq)), np.zeros((m, nq)), np.zeros(m)
    ist = np.zeros(6, np.int64)
    fst = np.zeros(5)
    fst[1] = 1.0  # gamma
    nl = ck.empty_list()
    x = np.empty((n, 2))
    x_nl, cell_nl = np.empty_like(X), np.empty((2, 2))
    geo = np.zeros(2)
    # no particle (or box variable) moves by more than ~ a mean radius in one step
    step_cap = 0.5 * float(radii.mean())
    g, d, qt, gt, sb, yb = work
    while True:
        status, q, g, qt, gt, nl, cell0, scale = kernel(
            laws.pair_terms, laws.constants, X, box, sq, float(st.scale), cell0_ref, float(st.area),
            float(st.pressure), radii, params,
            float(ftol), float(ptol), int(max_steps), step_cap, float(skin), rmax, REPORT_EVERY, bool(parallel),
            bool(parallel and n >= ck.VECTOR_PARALLEL_MIN),
            q, g, d, qt, gt, sb, yb, S, Y, rho, ist, fst, x, nl, x_nl, cell_nl, geo,
        )  # fmt: skip
        if progress is not None:
            progress(int(ist[0]), float(fst[2]), float(fst[3]))
        if status != ck.CONTINUE:
            break
    st.x = x.copy()
    st.cell0 = np.array(cell0)
    st.scale = float(scale)
    fmax, perr = float(fst[2]), float(fst[3])
    return RelaxResult(
        steps=int(ist[0]),
        converged=bool(fmax <= ftol and perr <= ptol),
        max_force=fmax,
        pressure=float(fst[4]),
        neighbour_builds=int(ist[4]),
    )

"""L-BFGS relaxation of an enthalpy state (scipy's L-BFGS-B on the enthalpy, restarted while short of tolerance)."""

from __future__ import annotations

import numpy as np
import scipy.optimize as so
from threadpoolctl import threadpool_limits

from .state import EnthalpyState, RelaxResult, VerletList, forces, stress_error

__all__ = ["lbfgs", "MAX_RESTARTS", "LBFGS_MEMORY"]


def lbfgs(state: EnthalpyState, *, ftol: float, ptol: float, max_steps: int, skin: float, progress=None) -> RelaxResult:
    """Relax ``state`` in place with scipy's L-BFGS on the enthalpy.

    Variables are the reduced centres ``X = F^-1 x`` and the box variables times
    ``sqrt(N <d>^2)`` (the same mass weighting as FIRE): ``F = e^lam I`` in the
    isotropic mode, ``F = [[e^a, c], [0, e^b]]`` in the shear mode (``F`` is the
    deformation of the cell since the call). The minimised function is
    ``U + p A_ref (A/A_ref - 1)``, the enthalpy less a constant, which keeps
    its changes resolvable in float64 where ``p A >> U``. Near jamming this
    needs far fewer force evaluations than FIRE for the same residual, and
    L-BFGS-B's Wolfe line search fewer than an L-BFGS with Armijo
    backtracking, which outweighs L-BFGS-B's own work per iteration.
    (measured: validation/benchmarks/RESULTS.md, section 'L-BFGS, FIRE and line searches')

    Stops at ``max |F| <= ftol`` (and the stress error of :func:`stress_error`
    within ``ptol``), after ``max_steps`` evaluations, or when the enthalpy no
    longer decreases in float64 (then it is restarted with a fresh memory,
    at most ``MAX_RESTARTS`` times, while a run still halves the largest
    force). Memory: ``LBFGS_MEMORY`` correction pairs. Parameters as
    :func:`~granresp.jamming.fire.fire` (without ``dt0``; ``max_steps``
    counts enthalpy evaluations).

    Returns
    -------
    RelaxResult
        ``steps`` counts enthalpy evaluations.
    """

    n = len(state.radii)
    sq = np.sqrt(n * (2.0 * float(state.radii.mean())) ** 2)
    nl = VerletList(state, skin)
    x_ref, L_ref, cell0_ref = state.x.copy(), state.scale, state.cell0.copy()
    shear = state.shear
    area_ref = state.area
    count = [0]

    class _Done(Exception):
        pass

    def fg(q):
        count[0] += 1
        if shear:
            a, b, cxy = q[-3:] / sq
            F = np.array([[np.exp(a), cxy], [0.0, np.exp(b)]])
            state.cell0 = F @ cell0_ref
            state.x = q[:-3].reshape(-1, 2) @ F.T
        else:
            ex = np.exp(q[-1] / sq)
            state.scale = L_ref * ex
            state.x = q[:-1].reshape(-1, 2) * ex
        nl.update(state)
        force, energy, W = nl.evaluate(state)
        area = state.area
        # H - A_ref p as U + p A_ref (A/A_ref - 1): near jamming p A >> U, and H itself
        # would resolve changes only down to eps p A, stopping L-BFGS early
        H = energy + state.pressure * area_ref * float(np.expm1(q[-3] / sq + q[-2] / sq if shear else 2.0 * q[-1] / sq))
        if shear:
            perr = stress_error(state, W)
            # dH/dF = (p A I - W) F^-T, chained through F(a, b, c)
            G = (state.pressure * area * np.eye(2) - W) @ np.linalg.inv(F).T
            gbox = np.array([G[0, 0] * F[0, 0], G[1, 1] * F[1, 1], G[0, 1]]) / sq
            gx = -(force @ F)
        else:
            fr = float(np.trace(W))
            perr = abs(fr / (2.0 * area) / state.pressure - 1.0)
            gbox = np.array([(2.0 * state.pressure * area - fr) / sq])
            gx = -force * ex
        if count[0] % 20 == 0 or count[0] >= max_steps:
            fmax = np.sqrt((force**2).sum(axis=1)).max()
            if progress is not None:
                progress(count[0], fmax, perr)
            if (fmax <= ftol and perr <= ptol) or count[0] >= max_steps:
                raise _Done
        return H, np.r_[gx.ravel(), gbox]

    q0 = np.r_[x_ref.ravel(), np.zeros(3 if shear else 1)]
    # single-threaded BLAS: L-BFGS-B's small BLAS calls run slower with threads
    # (measured: validation/benchmarks/RESULTS.md, section 'Single-threaded BLAS in the minimisers')

    with threadpool_limits(limits=1, user_api="blas"):
        try:
            # L-BFGS-B stops when an iteration leaves H unchanged in float64 or its line
            # search fails; near jamming (a floppy network collapsing at low p) that can
            # happen long before the minimum, and a restart with a fresh memory goes on.
            # Restart while a run still halves the largest force.
            fstart = np.inf
            for _ in range(MAX_RESTARTS + 1):
                res = so.minimize(
                    fg,
                    q0,
                    jac=True,
                    method="L-BFGS-B",
                    options=dict(
                        maxiter=max_steps, maxfun=max_steps - count[0], gtol=0.0, ftol=0.0, maxcor=LBFGS_MEMORY
                    ),
                )
                # the last evaluation may have been a rejected line-search trial: go back
                # to the best point
                count[0] -= 1
                fg(res.x)
                fnow = float(np.abs(res.jac[: -3 if shear else -1]).max())
                if not fnow < 0.5 * fstart or count[0] >= max_steps:
                    break
                fstart, q0 = fnow, res.x
        except _Done:
            pass
    return _lbfgs_result(state, nl, count[0], ftol, ptol)


def _lbfgs_result(state, nl, steps, ftol, ptol):
    state.x = np.array(state.x)
    F, Fb, _, p_cur, perr = forces(state, nl)
    fmax = np.sqrt((F**2).sum(axis=1)).max()
    return RelaxResult(
        steps=steps,
        converged=bool(fmax <= ftol and perr <= ptol),
        max_force=fmax,
        pressure=p_cur,
        neighbour_builds=nl.builds,
    )


#: restarts of L-BFGS-B after it stops short of the tolerance (see :func:`lbfgs`)
MAX_RESTARTS = 5
#: L-BFGS-B memory (correction pairs)
LBFGS_MEMORY = 20

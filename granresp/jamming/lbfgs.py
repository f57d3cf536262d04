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

Every sum over particles (dot products of the recursion, forces, energy)
runs in compiled code in a fixed order (:mod:`granresp.core.compiled`), never
in BLAS, and the 2x2 cell algebra is written out: the iterates, and so the
minimum reached, are the same bits on every machine and at every thread
count.
(measured: validation/benchmarks/RESULTS.md, section 'Jamming: compiled kernels and machine independence')
"""

from __future__ import annotations

import numpy as np

from ..core import compiled
from .state import EnthalpyState, RelaxResult, VerletList, forces

__all__ = ["lbfgs", "LBFGS_MEMORY", "WOLFE_C1", "WOLFE_C2"]

#: L-BFGS memory (correction pairs)
LBFGS_MEMORY = 8
#: sufficient-decrease and curvature constants of the strong Wolfe conditions
WOLFE_C1, WOLFE_C2 = 1e-3, 0.9
#: trial steps of one line search at most
_MAX_TRIALS = 20


class _Done(Exception):
    """Raised inside an evaluation when the tolerances hold or the budget is spent."""


class _Enthalpy:
    """``q -> (H, dH/dq)`` for the reduced variables of :func:`lbfgs`, updating ``state`` in place."""

    def __init__(self, state, nl, *, ftol, ptol, max_steps, progress):
        self.state, self.nl = state, nl
        n = len(state.radii)
        self.sq = np.sqrt(n * (2.0 * float(state.radii.mean())) ** 2)
        self.x_ref, self.L_ref, self.cell0_ref = state.x.copy(), state.scale, state.cell0.copy()
        self.area_ref = state.area
        self.ftol, self.ptol, self.max_steps, self.progress = ftol, ptol, max_steps, progress
        self.count = 0
        self.fmax = np.inf
        self.perr = np.inf

    def q0(self):
        return np.r_[self.x_ref.ravel(), np.zeros(3 if self.state.shear else 1)]

    def __call__(self, q, check=True):
        """Enthalpy and gradient at ``q``; raises :class:`_Done` (``check``) when the tolerances hold
        there or the budget is spent, leaving ``state`` at ``q``."""
        st, sq = self.state, self.sq
        self.count += 1
        X = q[: len(q) - (3 if st.shear else 1)].reshape(-1, 2)
        if st.shear:
            a, b, c = q[-3] / sq, q[-2] / sq, q[-1] / sq
            ea, eb = np.exp(a), np.exp(b)
            c0 = self.cell0_ref  # F @ cell0_ref with F = [[ea, c], [0, eb]], written out
            st.cell0 = np.array(
                [[ea * c0[0, 0] + c * c0[1, 0], ea * c0[0, 1] + c * c0[1, 1]], [eb * c0[1, 0], eb * c0[1, 1]]]
            )
            x = np.empty_like(X)
            x[:, 0] = X[:, 0] * ea + X[:, 1] * c
            x[:, 1] = X[:, 1] * eb
            st.x = x
        else:
            ex = float(np.exp(q[-1] / sq))
            st.scale = self.L_ref * ex
            st.x = X * ex
        self.nl.update(st)
        force, energy, W = self.nl.evaluate(st)
        area = st.area
        p = st.pressure
        if st.shear:
            H = energy + p * self.area_ref * float(np.expm1(a + b))
            # dH/dF = (p A I - W) F^-T, chained through F(a, b, c); F^-T = [[1/ea, 0], [-c/(ea eb), 1/eb]]
            M00, M01 = p * area - W[0, 0], -W[0, 1]
            M11 = p * area - W[1, 1]
            G00 = M00 / ea - M01 * c / (ea * eb)
            G11 = M11 / eb
            G01 = M01 / eb
            g = np.empty(len(q))
            gx = g[:-3].reshape(-1, 2)
            gx[:, 0] = -force[:, 0] * ea
            gx[:, 1] = -(force[:, 0] * c + force[:, 1] * eb)
            g[-3:] = np.array([G00 * ea, G11 * eb, G01]) / sq
            S00, S01, S11 = W[0, 0] / area, W[0, 1] / area, W[1, 1] / area
            perr = max(abs(S00 - p), abs(S11 - p), abs(S01)) / p
        else:
            H = energy + p * self.area_ref * float(np.expm1(2.0 * q[-1] / sq))
            fr = W[0, 0] + W[1, 1]
            perr = abs(fr / (2.0 * area) / p - 1.0)
            g = np.empty(len(q))
            np.multiply(force.ravel(), -ex, out=g[:-1])
            g[-1] = (2.0 * p * area - fr) / sq
        self.fmax = float(np.sqrt(compiled.max_row_norm2(force)))
        self.perr = perr
        if self.progress is not None and self.count % 20 == 0:
            self.progress(self.count, self.fmax, perr)
        self.converged = self.fmax <= self.ftol and perr <= self.ptol
        if check and (self.converged or self.count >= self.max_steps):
            raise _Done
        return H, g


def _cubic_min(a, fa, ga, b, fb, gb):
    """Minimiser of the cubic through ``(a, fa, ga)`` and ``(b, fb, gb)``, or None (N&W eq. 3.59)."""
    d1 = ga + gb - 3.0 * (fa - fb) / (a - b)
    rad = d1 * d1 - ga * gb
    if not rad >= 0.0:
        return None
    d2 = np.copysign(np.sqrt(rad), b - a)
    den = gb - ga + 2.0 * d2
    if den == 0.0:
        return None
    with np.errstate(invalid="ignore", over="ignore"):  # inf trials (a stiff law far out): None below
        t = b - (b - a) * (gb + d2 - d1) / den
    return t if np.isfinite(t) else None


def _line_search(fun, q, d, H0, g0d, step, step_max):
    """A step along ``d`` with the strong (or, at round-off, approximate) Wolfe conditions.

    Returns ``(step, q_new, H, g)`` or None when no acceptable step was found
    (``fun`` may raise :class:`_Done` at any trial).
    """
    c1, c2 = WOLFE_C1, WOLFE_C2
    roundoff = 1e-13 * abs(H0) + 1e-300

    def trial(t):
        qt = q + t * d
        H, g = fun(qt)
        return qt, H, g, compiled.dot(g, d)

    def accept(t, H, gd):
        if H <= H0 + c1 * t * g0d and abs(gd) <= -c2 * g0d:
            return True
        # approximate Wolfe where H's change is round-off
        return H <= H0 + roundoff and (2.0 * c1 - 1.0) * g0d >= gd >= c2 * g0d

    lo, Hlo, glo = 0.0, H0, g0d
    best = None
    t = min(step, step_max)
    hi = None
    for _ in range(_MAX_TRIALS):
        qt, H, g, gd = trial(t)
        if not np.isfinite(H):
            hi, Hhi, ghi = t, np.inf, np.nan
        else:
            if H < (best[2] if best else H0):
                best = (t, qt, H, g)
            if accept(t, H, gd):
                return t, qt, H, g
            if H > H0 + c1 * t * g0d or H >= Hlo:
                hi, Hhi, ghi = t, H, gd
            elif gd >= 0.0:
                hi, Hhi, ghi = lo, Hlo, glo
                lo, Hlo, glo = t, H, gd
            else:
                lo, Hlo, glo = t, H, gd
        if hi is None:  # still going down: extrapolate
            if t >= step_max:
                break
            t = min(4.0 * t, step_max)
            continue
        # zoom between lo and hi: safeguarded cubic, else bisection
        w = hi - lo
        tc = _cubic_min(lo, Hlo, glo, hi, Hhi, ghi) if np.isfinite(Hhi) else None
        if tc is None or not (min(lo, hi) + 0.1 * abs(w) <= tc <= max(lo, hi) - 0.1 * abs(w)):
            tc = lo + 0.5 * w
        t = tc
    if best is not None and best[2] < H0:
        return best
    return None


def lbfgs(state: EnthalpyState, *, ftol: float, ptol: float, max_steps: int, skin: float, progress=None) -> RelaxResult:
    """Relax ``state`` in place with L-BFGS on the enthalpy.

    Stops at ``max |F| <= ftol`` (and the stress error of
    :func:`~granresp.jamming.state.stress_error` within ``ptol``), after
    ``max_steps`` evaluations, or when two line searches in a row (the second
    along the gradient, with a fresh memory) find no lower enthalpy.

    Parameters
    ----------
    state : EnthalpyState
        Relaxed in place.
    ftol : float
        Largest net force on a particle (absolute, force).
    ptol : float
        Relative stress error.
    max_steps : int
        Enthalpy evaluations at most.
    skin : float
        Verlet-list skin (length).
    progress : callable, optional
        Called as ``progress(evaluations, max_force, stress_error)`` every 20 evaluations.

    Returns
    -------
    RelaxResult
        ``steps`` counts enthalpy evaluations.
    """
    nl = VerletList(state, skin)
    fun = _Enthalpy(state, nl, ftol=ftol, ptol=ptol, max_steps=max_steps, progress=progress)
    q = fun.q0()
    m = LBFGS_MEMORY
    S = np.zeros((m, len(q)))
    Y = np.zeros((m, len(q)))
    rho = np.zeros(m)
    diag = np.ones(len(q))  # no preconditioner (a Jacobi one raised the evaluation counts)
    head, count, gamma = -1, 0, 1.0
    # no particle (or box variable) moves by more than ~ a mean radius in one step
    step_cap = 0.5 * float(state.radii.mean())
    try:
        H, g = fun(q)
        failures = 0
        while True:
            if count:
                d = compiled.lbfgs_direction(g, S, Y, rho, head, count, gamma, diag)
            else:
                d = -g
            g0d = compiled.dot(g, d)
            if not g0d < 0.0:  # not a descent direction (round-off): start afresh
                count, d = 0, -g
                g0d = compiled.dot(g, d)
                if not g0d < 0.0:
                    break
            dmax = compiled.max_abs(d)
            # a fresh memory starts with a move of 1e-2 mean radii; afterwards the unit quasi-Newton step
            step = 1.0 if count else 1e-2 * step_cap / dmax
            found = _line_search(fun, q, d, H, g0d, step, step_cap / dmax)
            if found is None:
                failures += 1
                if failures >= 2 or count == 0:
                    break
                count = 0  # drop the memory and try along the gradient
                continue
            failures = 0
            t, q_new, H_new, g_new = found
            s = q_new - q
            y = g_new - g
            sy = compiled.dot(s, y)
            if sy > 0.0:  # keeps the inverse Hessian positive definite
                head = (head + 1) % m
                S[head], Y[head], rho[head] = s, y, 1.0 / sy
                count = min(count + 1, m)
                gamma = sy / compiled.dot(y, y)
            q, H, g = q_new, H_new, g_new
    except _Done:
        if not fun.converged:  # budget spent at a trial point: back to the last iterate
            fun.count -= 1
            fun(q, check=False)
    else:
        # no lower enthalpy along the last directions: back to the last iterate
        fun.count -= 1
        fun(q, check=False)
    return _result(state, nl, fun.count, ftol, ptol)


def _result(state, nl, steps, ftol, ptol):
    state.x = np.array(state.x)
    F, Fb, _, p_cur, perr = forces(state, nl)
    fmax = float(np.sqrt(compiled.max_row_norm2(F)))
    return RelaxResult(
        steps=steps,
        converged=bool(fmax <= ftol and perr <= ptol),
        max_force=fmax,
        pressure=p_cur,
        neighbour_builds=nl.builds,
    )

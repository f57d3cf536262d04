"""The L-BFGS minimiser compiled whole: recursion, line search, neighbour list and forces in one kernel.

:func:`granresp.jamming.lbfgs.lbfgs` calls the kernel (:func:`minimiser`) once per
stretch of ``report_every`` evaluations (to show progress and let Python see an
interrupt); everything in between — the enthalpy and its gradient, the Verlet
list's rebuild test and rebuild, the two-loop recursion, the strong-Wolfe line
search and the convergence tests — runs in compiled code. The algorithm, its
variables and constants are those of :mod:`granresp.jamming.lbfgs`'s docstring.

Determinism on any number of threads. Every loop over particles, pairs or
degrees of freedom runs over fixed blocks of :data:`~granresp.laws.kernels.BLOCK`
elements (``prange`` over blocks when ``threaded``); a sum is a per-block partial
sum in a fixed order, then the partial sums in block order; a particle's net force
is gathered from its pairs in increasing pair order (the Verlet list's incidence
lists). Nothing depends on which thread runs which block, so the bits are the same
at 1 and 2 threads, threaded or not (serial below :data:`PARALLEL_MIN` particles,
where starting the threads costs more than they save). No ``fastmath``, no BLAS,
the 2x2 algebra (the cell's inverse and smallest singular value) written out: the
same bits on every machine (:mod:`granresp.core.compiled`).

Structure. The law-independent kernels are module-level functions compiled once
(``parallel=True``, a ``threaded`` argument choosing ``prange`` or ``range``); the
loop itself is a closure per law over the law's *module*, through which it calls
the law's ``pair_terms`` (:func:`granresp.laws.kernels.compile_law`), cached by
numba with :data:`SOURCE_HASH` (this file, :mod:`granresp.core.compiled` and the
laws) in its key.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numba
import numpy as np
from numba import prange, types
from numba.extending import register_jitable
from numba.np.ufunc.parallel import _launch_threads

from ..core import compiled as _core
from ..core.compiled import cell_list_search, fractional2
from ..laws import kernels as _law_kernels
from ..laws.kernels import BLOCK, scatter

__all__ = [
    "PARALLEL_MIN",
    "VECTOR_PARALLEL_MIN",
    "SOURCE_HASH",
    "CONTINUE",
    "CONVERGED",
    "BUDGET",
    "STALLED",
    "minimiser",
    "build_pairs",
    "dot",
    "direction",
    "share_cores",
]

#: from this many particles the pair terms and the net forces run on numba's threads (the same bits);
#: below, starting the threads costs more than they save
PARALLEL_MIN = 4000
#: ... and from this many the vector algebra too (recursion, dot products, the trial point): 2.2x at
#: 1e5 particles, nothing at 1e4 (measured, quiet 2-core machine)
VECTOR_PARALLEL_MIN = 50_000

#: hash of everything compiled into the kernel: part of its cache key
SOURCE_HASH = hashlib.sha256(
    b"".join(Path(m.__file__).read_bytes() for m in (_core, _law_kernels))
    + Path(__file__).read_bytes()
    + _law_kernels.SOURCE_HASH.encode()
).hexdigest()

#: the kernel's return codes: more evaluations wanted (a report is due); tolerances met;
#: evaluation budget spent; no lower enthalpy along the gradient either
CONTINUE, CONVERGED, BUDGET, STALLED = 0, 1, 2, 3

# integer state (ist) and float state (fst) slots kept between calls
_I_EVALS, _I_HEAD, _I_COUNT, _I_FAILURES, _I_BUILDS, _I_STARTED = range(6)
_F_H, _F_GAMMA, _F_FMAX, _F_PERR, _F_PCUR = range(5)

#: sufficient-decrease and curvature constants of the strong Wolfe conditions (L-BFGS-B's dcsrch)
_C1, _C2 = 1e-3, 0.9
#: trial steps of one line search at most
_MAX_TRIALS = 20

_jit = numba.njit(cache=True, nogil=True)
_pjit = numba.njit(cache=True, nogil=True, parallel=True)
assert BLOCK == 1024  # spelled out as a literal below (numba folds it)


# ----------------------------------------------------------------------------- blocked vector algebra
@register_jitable
def _nblocks(n):
    return (n + 1023) // 1024


@register_jitable
def _sum_blocks(part, nb):
    s = 0.0
    for b in range(nb):
        s += part[b]
    return s


@register_jitable
def _max_blocks(part, nb):
    m = 0.0
    for b in range(nb):
        if part[b] > m:
            m = part[b]
    return m


# Block helpers take slices and loop from 0: an index LLVM cannot prove non-negative keeps numba's
# wraparound test in every access and halves the speed of these loops (measured).
@register_jitable
def _block_dot(a, b):
    """``sum a * b`` (one block): four partial sums over the residues mod 4, combined pairwise."""
    n = a.shape[0]
    s0 = s1 = s2 = s3 = 0.0
    m = n - n % 4
    for k in range(0, m, 4):
        s0 += a[k] * b[k]
        s1 += a[k + 1] * b[k + 1]
        s2 += a[k + 2] * b[k + 2]
        s3 += a[k + 3] * b[k + 3]
    for k in range(m, n):
        s0 += a[k] * b[k]
    return (s0 + s1) + (s2 + s3)


@register_jitable
def _dot_block(a, b, blk, part):
    lo = blk * 1024
    hi = min(lo + 1024, a.shape[0])
    part[blk] = _block_dot(a[lo:hi], b[lo:hi])


@_pjit
def dot(a, b, part, threaded):
    """``sum a * b`` (flat arrays) by blocks; ``part`` scratch of one entry per block."""
    nb = _nblocks(a.shape[0])
    if threaded:
        for blk in prange(nb):
            _dot_block(a, b, blk, part)
    else:
        for blk in range(nb):
            _dot_block(a, b, blk, part)
    return _sum_blocks(part, nb)


@register_jitable
def _max_abs_block(a, blk, part):
    lo = blk * 1024
    a = a[lo : min(lo + 1024, a.shape[0])]
    m = 0.0
    for k in range(a.shape[0]):
        v = abs(a[k])
        if v > m:
            m = v
    part[blk] = m


@_pjit
def max_abs(a, part, threaded):
    """``max |a_k|`` (0 for none)."""
    nb = _nblocks(a.shape[0])
    if threaded:
        for blk in prange(nb):
            _max_abs_block(a, blk, part)
    else:
        for blk in range(nb):
            _max_abs_block(a, blk, part)
    return _max_blocks(part, nb)


@register_jitable
def _update_block(q, alpha, A, scale, B, blk, part):
    lo = blk * 1024
    hi = min(lo + 1024, q.shape[0])
    q = q[lo:hi]
    A = A[lo:hi]
    for k in range(q.shape[0]):
        q[k] = (q[k] + alpha * A[k]) * scale
    part[blk] = _block_dot(B[lo:hi], q)


@register_jitable(inline="always")
def _update_dot(q, alpha, A, scale, B, part, threaded):
    """``q = (q + alpha A) * scale`` in place, then ``B . q``: one pass (the recursion's fused step)."""
    nb = _nblocks(q.shape[0])
    if threaded:
        for blk in prange(nb):
            _update_block(q, alpha, A, scale, B, blk, part)
    else:
        for blk in range(nb):
            _update_block(q, alpha, A, scale, B, blk, part)
    return _sum_blocks(part, nb)


@_pjit
def direction(g, S, Y, rho, head, count, gamma, d, part, threaded):
    """``d = -H g`` by the two-loop recursion (Nocedal & Wright Alg. 7.4) from ``count >= 1`` pairs
    (ring buffer ``S``, ``Y`` (m, n) ending at ``head``, ``rho = 1 / y.s``), initial inverse Hessian
    ``gamma I``; each axpy fused with the next dot product."""
    m = S.shape[0]
    alpha = np.empty(m)
    # d = g, then S_head . d
    nb = _nblocks(g.shape[0])
    if threaded:
        for blk in prange(nb):
            _copy_dot_block(d, g, S[head], blk, part)
    else:
        for blk in range(nb):
            _copy_dot_block(d, g, S[head], blk, part)
    dotv = _sum_blocks(part, nb)
    for t in range(count):
        k = (head - t) % m
        a = rho[k] * dotv
        alpha[k] = a
        if t + 1 < count:
            dotv = _update_dot(d, -a, Y[k], 1.0, S[(head - t - 1) % m], part, threaded)
        else:  # last of the first loop: scale by gamma, then the first dot of the second loop
            dotv = _update_dot(d, -a, Y[k], gamma, Y[(head - count + 1) % m], part, threaded)
    for t in range(count - 1, -1, -1):
        k = (head - t) % m
        beta = rho[k] * dotv
        if t > 0:
            dotv = _update_dot(d, alpha[k] - beta, S[k], 1.0, Y[(head - t + 1) % m], part, threaded)
        else:  # the last step negates
            _update_dot(d, alpha[k] - beta, S[k], -1.0, S[k], part, threaded)


@register_jitable
def _copy_dot_block(d, g, B, blk, part):
    lo = blk * 1024
    hi = min(lo + 1024, g.shape[0])
    d = d[lo:hi]
    g = g[lo:hi]
    for k in range(d.shape[0]):
        d[k] = g[k]
    part[blk] = _block_dot(B[lo:hi], d)


@register_jitable
def _step_block(q_new, q, g_new, g, s, y, blk, part, part2):
    lo = blk * 1024
    hi = min(lo + 1024, q.shape[0])
    q_new, q, g_new, g, s, y = q_new[lo:hi], q[lo:hi], g_new[lo:hi], g[lo:hi], s[lo:hi], y[lo:hi]
    for k in range(s.shape[0]):
        s[k] = q_new[k] - q[k]
        y[k] = g_new[k] - g[k]
    part[blk] = _block_dot(s, y)
    part2[blk] = _block_dot(y, y)


@_pjit
def step_pair(q_new, q, g_new, g, s, y, part, part2, threaded):
    """``s = q_new - q``, ``y = g_new - g``; returns ``(s . y, y . y)`` (one pass)."""
    nb = _nblocks(q.shape[0])
    if threaded:
        for blk in prange(nb):
            _step_block(q_new, q, g_new, g, s, y, blk, part, part2)
    else:
        for blk in range(nb):
            _step_block(q_new, q, g_new, g, s, y, blk, part, part2)
    return _sum_blocks(part, nb), _sum_blocks(part2, nb)


@register_jitable
def _scaled_copy_block(dst, src, c, blk):
    lo = blk * 1024
    hi = min(lo + 1024, src.shape[0])
    dst = dst[lo:hi]
    src = src[lo:hi]
    for k in range(src.shape[0]):
        dst[k] = c * src[k]


@_pjit
def scaled_copy(dst, src, c, threaded):
    """``dst = c src`` (``c`` = 1 or -1: exact)."""
    nb = _nblocks(src.shape[0])
    if threaded:
        for blk in prange(nb):
            _scaled_copy_block(dst, src, c, blk)
    else:
        for blk in range(nb):
            _scaled_copy_block(dst, src, c, blk)


@register_jitable
def _gather_block(ptr, inc, fx, fy, force, blk, part):
    lo = blk * 1024
    hi = min(lo + 1024, force.shape[0])
    force = force[lo:hi]
    ptr = ptr[lo : hi + 1]
    mx = 0.0
    for p in range(force.shape[0]):
        a0 = 0.0
        a1 = 0.0
        for u in range(ptr[p], ptr[p + 1]):
            e = inc[u]
            k = e >> 1
            sg = 1.0 - 2.0 * (e & 1)  # +1 as j, -1 as i: a + (-1 * f) is a - f exactly; no branch
            a0 += sg * fx[k]
            a1 += sg * fy[k]
        force[p, 0] = a0
        force[p, 1] = a1
        v = a0 * a0 + a1 * a1
        if v > mx:
            mx = v
    part[blk] = mx


@_pjit
def gather(ptr, inc, fx, fy, force, part, threaded):
    """Net forces ``force`` (N, 2) from the pairs' forces on ``j`` (fx, fy), each particle's in
    increasing pair order (the scatter's order: the same bits); returns ``max |F|^2``."""
    nb = _nblocks(force.shape[0])
    if threaded:
        for blk in prange(nb):
            _gather_block(ptr, inc, fx, fy, force, blk, part)
    else:
        for blk in range(nb):
            _gather_block(ptr, inc, fx, fy, force, blk, part)
    return _max_blocks(part, nb)


@register_jitable
def _place_block(qt, q, t, d, x, box, A00, A01, A11, x_nl, F00, F01, F10, F11, blk, part):
    lo = blk * 1024
    hi = min(lo + 1024, x.shape[0])
    qt, q, d = qt[2 * lo : 2 * hi], q[2 * lo : 2 * hi], d[2 * lo : 2 * hi]
    x, x_nl = x[lo:hi], x_nl[lo:hi]
    mx = 0.0
    for p in range(x.shape[0]):
        q0 = q[2 * p]
        q1 = q[2 * p + 1]
        if t != 0.0:  # (d may be stale at t = 0)
            q0 += t * d[2 * p]
            q1 += t * d[2 * p + 1]
        qt[2 * p] = q0
        qt[2 * p + 1] = q1
        if box == 2:
            x0 = q0 * A00 + q1 * A01
            x1 = q1 * A11
        elif box == 1:
            x0 = q0 * A00
            x1 = q1 * A00
        else:
            x0 = q0
            x1 = q1
        x[p, 0] = x0
        x[p, 1] = x1
        u0 = x0 - (F00 * x_nl[p, 0] + F01 * x_nl[p, 1])
        u1 = x1 - (F10 * x_nl[p, 0] + F11 * x_nl[p, 1])
        v = u0 * u0 + u1 * u1
        if v > mx:
            mx = v
        elif not v <= mx:  # NaN: a centre not finite
            mx = np.inf
    part[blk] = mx


@_pjit
def place(qt, q, t, d, x, box, A00, A01, A11, x_nl, F00, F01, F10, F11, part, threaded):
    """The centres' entries of ``qt = q + t d`` and the centres ``x = A qt`` they stand for (``A`` the
    box's map: ``I``, ``e^lam I`` or ``[[e^a, c], [0, e^b]]`` by ``box`` 0, 1, 2); returns
    ``max |x - F x_nl|^2`` (``F`` the affine map since the Verlet list's build: its rebuild test), inf
    where a centre is not finite."""
    nb = _nblocks(x.shape[0])
    if threaded:
        for blk in prange(nb):
            _place_block(qt, q, t, d, x, box, A00, A01, A11, x_nl, F00, F01, F10, F11, blk, part)
    else:
        for blk in range(nb):
            _place_block(qt, q, t, d, x, box, A00, A01, A11, x_nl, F00, F01, F10, F11, blk, part)
    return _max_blocks(part, nb)


@register_jitable
def _gradient_block(force, g, d, box, A00, A01, A11, blk, part):
    lo = blk * 1024
    hi = min(lo + 1024, force.shape[0])
    force, g, d = force[lo:hi], g[2 * lo : 2 * hi], d[2 * lo : 2 * hi]
    for p in range(force.shape[0]):
        if box == 2:
            g[2 * p] = -force[p, 0] * A00
            g[2 * p + 1] = -(force[p, 0] * A01 + force[p, 1] * A11)
        elif box == 1:
            g[2 * p] = -force[p, 0] * A00
            g[2 * p + 1] = -force[p, 1] * A00
        else:
            g[2 * p] = -force[p, 0]
            g[2 * p + 1] = -force[p, 1]
    part[blk] = _block_dot(g, d)


@_pjit
def gradient(force, g, d, box, A00, A01, A11, part, threaded):
    """The centres' entries of ``g = dH/dq = -A^T f``; returns their part of ``g . d``."""
    nb = _nblocks(force.shape[0])
    if threaded:
        for blk in prange(nb):
            _gradient_block(force, g, d, box, A00, A01, A11, blk, part)
    else:
        for blk in range(nb):
            _gradient_block(force, g, d, box, A00, A01, A11, blk, part)
    return _sum_blocks(part, nb)


# ----------------------------------------------------------------------------- 2x2 algebra, written out
@register_jitable
def _smallest_singular(F00, F01, F10, F11):
    """Smallest singular value of a 2x2 matrix (closed form: no LAPACK)."""
    t = F00 * F00 + F01 * F01 + F10 * F10 + F11 * F11
    det = F00 * F11 - F01 * F10
    disc = t * t - 4.0 * det * det
    if disc < 0.0:
        disc = 0.0
    lo = 0.5 * (t - np.sqrt(disc))
    if lo < 0.0:
        lo = 0.0
    # the difference above loses digits when the two values are close: det^2 / larger is exact enough
    hi = 0.5 * (t + np.sqrt(disc))
    if hi > 0.0:
        lo = max(lo, det * det / hi)
    return np.sqrt(lo)


@register_jitable
def _cell_heights(cell):
    area = abs(cell[0, 0] * cell[1, 1] - cell[0, 1] * cell[1, 0])
    h0 = area / np.sqrt(cell[0, 1] * cell[0, 1] + cell[1, 1] * cell[1, 1])
    h1 = area / np.sqrt(cell[0, 0] * cell[0, 0] + cell[1, 0] * cell[1, 0])
    return h0, h1


# ----------------------------------------------------------------------------- neighbour list
@register_jitable
def _brute_pairs(x, cell, radii, cutoff, skin):
    """Every pair within ``cutoff`` and ``R_i + R_j + skin``, by trying the nine nearest images:
    the small cells (fewer than three cell-list bins across) whose pairs the cell list cannot give.
    Same ``(i, j, shift)`` as the cell list's for the same image (sorted by ``(i, j)``)."""
    n = x.shape[0]
    s = fractional2(x, cell)
    cut2 = cutoff * cutoff
    cap = 16 + 8 * n
    out_i = np.empty(cap, np.int64)
    out_j = np.empty(cap, np.int64)
    out_s = np.empty((cap, 2), np.int64)
    m = 0
    for i in range(n):
        for j in range(i + 1, n):
            r0 = np.floor(s[j, 0] - s[i, 0] + 0.5)
            r1 = np.floor(s[j, 1] - s[i, 1] + 0.5)
            for o0 in range(-1, 2):
                for o1 in range(-1, 2):
                    S0 = int(r0) + o0
                    S1 = int(r1) + o1
                    d0 = (x[j, 0] - (S0 * cell[0, 0] + S1 * cell[0, 1])) - x[i, 0]
                    d1 = (x[j, 1] - (S0 * cell[1, 0] + S1 * cell[1, 1])) - x[i, 1]
                    r2 = d0 * d0 + d1 * d1
                    if r2 >= cut2:
                        continue
                    lim = radii[i] + radii[j] + skin
                    if r2 >= lim * lim:
                        continue
                    if m == cap:
                        cap *= 2
                        a = np.empty(cap, np.int64)
                        b = np.empty(cap, np.int64)
                        c = np.empty((cap, 2), np.int64)
                        a[:m] = out_i[:m]
                        b[:m] = out_j[:m]
                        c[:m] = out_s[:m]
                        out_i, out_j, out_s = a, b, c
                    out_i[m] = i
                    out_j[m] = j
                    out_s[m, 0] = S0
                    out_s[m, 1] = S1
                    m += 1
    return out_i[:m].copy(), out_j[:m].copy(), out_s[:m].copy()


@register_jitable
def build_pairs(x, cell, radii, skin, rmax):
    """The Verlet list's candidate pairs ``(i, j, shift)`` and its cutoff (as ``VerletList.build``):
    within ``min(2 R_max + skin, 0.499 h_min)`` and ``R_i + R_j + skin``; the cell list where it has
    three bins across, else :func:`_brute_pairs`."""
    h0, h1 = _cell_heights(cell)
    cut = min(2.0 * rmax + skin, 0.499 * min(h0, h1))
    i, j, sh, ok = cell_list_search(x, cell, cut, radii, skin)
    if not ok:
        i, j, sh = _brute_pairs(x, cell, radii, cut, skin)
    return i, j, sh, cut


@register_jitable
def _incidence(pi, pj, n):
    """Each particle's pairs in increasing pair order: ``ptr`` (n + 1,), ``inc`` (2 m,) with
    ``inc = 2 k`` where the particle is pair ``k``'s ``j`` (force ``+f n``), ``2 k + 1`` where it is ``i``."""
    m = pi.shape[0]
    ptr = np.zeros(n + 1, np.int64)
    for k in range(m):
        ptr[pi[k] + 1] += 1
        ptr[pj[k] + 1] += 1
    for p in range(n):
        ptr[p + 1] += ptr[p]
    fill = ptr[:-1].copy()
    inc = np.empty(2 * m, np.int64)
    for k in range(m):
        i = pi[k]
        inc[fill[i]] = 2 * k + 1
        fill[i] += 1
        j = pj[k]
        inc[fill[j]] = 2 * k
        fill[j] += 1
    return ptr, inc


# ----------------------------------------------------------------------------- the kernel
def _make_minimiser(version):
    """The kernel's Python function, a closure over ``version`` (:data:`SOURCE_HASH`): numba keys a
    module-level function on its own file only, a closure on its variables too."""

    def _minimiser(pair_terms, constants, X, box, sq, L_ref, cell0_ref, area_ref, p, radii, params, ftol, ptol,
                   max_steps, step_cap, skin, rmax, report_every, threaded, vthreaded, q, g, d, qt, gt, sbuf,
                   ybuf, S, Y, rho, ist, fst, x, nl, x_nl, cell_nl, geo):  # fmt: skip
        """Run L-BFGS from the state in ``q, g, S, Y, rho, ist, fst`` until a report is due (at an
        iterate), the tolerances hold, the budget is spent or it stalls; returns ``(status, q, g, qt,
        gt, nl, cell0, scale)`` (the arrays to pass back in; ``x``, ``cell0`` and ``scale`` the final
        state's unless ``status`` is CONTINUE). ``X``, ``cell0_ref``, ``L_ref``: the reduced reference
        state; ``box`` 0 fixed, 1 isotropic, 2 shear; ``nl``, ``x_nl``, ``cell_nl``, ``geo`` the
        Verlet list (built here when ``ist`` counts no build); the rest as :func:`lbfgs.lbfgs`."""
        version  # noqa: B018 - in the cache key
        n = X.shape[0]
        nq = q.shape[0]
        mem = S.shape[0]
        pi, pj, sh, ri, rj, cp, ptr, inc = nl
        builds = ist[_I_BUILDS]
        if builds == 0:  # the first Verlet list, at the starting centres
            pi, pj, sh, cut = build_pairs(X, cell0_ref * L_ref, radii, skin, rmax)
            ri, rj, cp, ptr, inc = _pair_data(pi, pj, radii, params, constants, n)
            builds = 1
            for u in range(n):
                x_nl[u, 0] = X[u, 0]
                x_nl[u, 1] = X[u, 1]
            for a in range(2):
                for b in range(2):
                    cell_nl[a, b] = cell0_ref[a, b] * L_ref
            geo[0] = cut
            geo[1] = L_ref
        cut = geo[0]
        npair = pi.shape[0]
        cap = npair + npair // 4 + 16
        fx = np.empty(cap)
        fy = np.empty(cap)
        dxa = np.empty(cap)
        dya = np.empty(cap)
        en = np.empty(cap)
        force = np.empty((n, 2))
        part = np.empty(_nblocks(nq) + 1)
        part2 = np.empty(_nblocks(nq) + 1)
        part4 = np.empty((_nblocks(cap) + 1, 4))
        cell = np.empty((2, 2))
        cell0 = np.empty((2, 2))
        scale = L_ref

        evals = ist[_I_EVALS]
        evals0 = evals
        head = ist[_I_HEAD]
        count = ist[_I_COUNT]
        failures = ist[_I_FAILURES]
        H = fst[_F_H]
        gamma = fst[_F_GAMMA]
        status = CONTINUE

        # mode: 0 the first evaluation (at q), 1 a line-search trial, 2 the last (back at q)
        started = ist[_I_STARTED] != 0
        mode = 1 if started else 0
        new_iter = started
        t = 0.0
        g0d = 0.0
        step_max = 0.0
        lo = 0.0
        Hlo = 0.0
        glo = 0.0
        hi = 0.0
        Hhi = 0.0
        ghi = 0.0
        has_hi = False
        t_best = 0.0
        H_best = 0.0
        has_best = False
        take_best = False
        trials = 0
        fmax2 = 0.0
        perr = 0.0
        p_cur = 0.0
        while True:
            if new_iter:
                new_iter = False
                if evals - evals0 >= report_every:
                    break  # CONTINUE, at an iterate
                if count > 0:
                    direction(g, S, Y, rho, head, count, gamma, d, part, vthreaded)
                else:
                    scaled_copy(d, g, -1.0, vthreaded)
                g0d = dot(g, d, part, vthreaded)
                if not g0d < 0.0:  # not a descent direction (round-off): start afresh
                    count = 0
                    scaled_copy(d, g, -1.0, vthreaded)
                    g0d = dot(g, d, part, vthreaded)
                    if not g0d < 0.0:
                        status = STALLED
                        mode = 2
                if mode != 2:
                    dmax = max_abs(d, part, vthreaded)
                    # a fresh memory starts with a move of 1e-2 mean radii; afterwards the unit step
                    step = 1.0 if count > 0 else 1e-2 * step_cap / dmax
                    step_max = step_cap / dmax
                    t = min(step, step_max)
                    lo, Hlo, glo = 0.0, H, g0d
                    has_hi = False
                    has_best = False
                    take_best = False
                    trials = 0
                    mode = 1
            tt = t if mode == 1 else 0.0
            # ---- one evaluation at q + tt d: the box, the centres, the Verlet list, forces, H, gradient
            bq0 = 0.0
            bq1 = 0.0
            bq2 = 0.0
            for u in range(2 * n, nq):
                qt[u] = q[u] + tt * d[u] if tt != 0.0 else q[u]
            A00 = 1.0
            A01 = 0.0
            A11 = 1.0
            for a in range(2):
                for b in range(2):
                    cell0[a, b] = cell0_ref[a, b]
            scale = L_ref
            if box == 1:
                bq0 = qt[nq - 1]
                A00 = np.exp(bq0 / sq)
                A11 = A00
                scale = L_ref * A00
            elif box == 2:
                bq0 = qt[nq - 3]
                bq1 = qt[nq - 2]
                bq2 = qt[nq - 1]
                A00 = np.exp(bq0 / sq)
                A11 = np.exp(bq1 / sq)
                A01 = bq2 / sq
                c0 = cell0_ref  # F @ cell0_ref, written out
                cell0[0, 0] = A00 * c0[0, 0] + A01 * c0[1, 0]
                cell0[0, 1] = A00 * c0[0, 1] + A01 * c0[1, 1]
                cell0[1, 0] = A11 * c0[1, 0]
                cell0[1, 1] = A11 * c0[1, 1]
            for a in range(2):
                for b in range(2):
                    cell[a, b] = scale * cell0[a, b]
            if box == 2:  # F = cell cell_nl^-1 (explicit inverse) and its smallest singular value
                det = cell_nl[0, 0] * cell_nl[1, 1] - cell_nl[0, 1] * cell_nl[1, 0]
                i00 = cell_nl[1, 1] / det
                i01 = -cell_nl[0, 1] / det
                i10 = -cell_nl[1, 0] / det
                i11 = cell_nl[0, 0] / det
                F00 = cell[0, 0] * i00 + cell[0, 1] * i10
                F01 = cell[0, 0] * i01 + cell[0, 1] * i11
                F10 = cell[1, 0] * i00 + cell[1, 1] * i10
                F11 = cell[1, 0] * i01 + cell[1, 1] * i11
                ratio = _smallest_singular(F00, F01, F10, F11)
            else:
                ratio = scale / geo[1]
                F00 = ratio
                F01 = 0.0
                F10 = 0.0
                F11 = ratio
            moved = np.sqrt(place(qt, q, tt, d, x, box, A00, A01, A11, x_nl, F00, F01, F10, F11, part, vthreaded))
            finite = moved < np.inf and scale < np.inf and scale > 0.0
            if not finite and mode == 0:
                status = STALLED  # (the caller's centres are finite: not reached)
                break
            if finite:
                # a pair left out had r >= min(cut, R_i + R_j + skin) at the build; it now has
                # r >= ratio * that - 2 moved, which must stay above R_i + R_j <= 2 R_max
                rm = 2.0 * rmax
                margin = ratio * (rm + skin) - rm if ratio <= 1.0 else skin
                margin = min(margin, ratio * cut - rm)
                if not 2.0 * moved < margin:
                    pi, pj, sh, cut = build_pairs(x, cell, radii, skin, rmax)
                    npair = pi.shape[0]
                    ri, rj, cp, ptr, inc = _pair_data(pi, pj, radii, params, constants, n)
                    builds += 1
                    for u in range(n):
                        x_nl[u, 0] = x[u, 0]
                        x_nl[u, 1] = x[u, 1]
                    for a in range(2):
                        for b in range(2):
                            cell_nl[a, b] = cell[a, b]
                    geo[0] = cut
                    geo[1] = scale
                    if npair > fx.shape[0]:
                        cap = npair + npair // 4 + 16
                        fx = np.empty(cap)
                        fy = np.empty(cap)
                        dxa = np.empty(cap)
                        dya = np.empty(cap)
                        en = np.empty(cap)
                        part4 = np.empty((_nblocks(cap) + 1, 4))
                energy, w00, w01, w11 = pair_terms(
                    x, cell, pi, pj, sh, ri, rj, cp, params, fx, fy, dxa, dya, en, part4, threaded
                )
                if threaded:
                    fmax2 = gather(ptr, inc, fx, fy, force, part, True)
                else:  # the same sums in the same order: each particle's in increasing pair order
                    fmax2 = scatter(pi, pj, fx, fy, force)
                area = cell[0, 0] * cell[1, 1] - cell[0, 1] * cell[1, 0]
                p_cur = 0.5 * (w00 + w11) / area
                gd = gradient(force, gt, d, box, A00, A01, A11, part, vthreaded)
                if box == 1:
                    Ht = energy + p * area_ref * np.expm1(2.0 * bq0 / sq)
                    fr = w00 + w11
                    perr = abs(fr / (2.0 * area) / p - 1.0)
                    gt[nq - 1] = (2.0 * p * area - fr) / sq
                elif box == 2:
                    Ht = energy + p * area_ref * np.expm1(bq0 / sq + bq1 / sq)
                    # dH/dF = (p A I - W) F^-T, chained through F(a, b, c); F^-T = [[1/ea, 0], [-c/(ea eb), 1/eb]]
                    M00 = p * area - w00
                    M01 = -w01
                    M11 = p * area - w11
                    G00 = M00 / A00 - M01 * A01 / (A00 * A11)
                    G11 = M11 / A11
                    G01 = M01 / A11
                    gt[nq - 3] = G00 * A00 / sq
                    gt[nq - 2] = G11 * A11 / sq
                    gt[nq - 1] = G01 / sq
                    perr = max(abs(w00 / area - p), abs(w11 / area - p), abs(w01 / area)) / p
                else:
                    Ht = energy
                    perr = 0.0
                for u in range(2 * n, nq):
                    gd += gt[u] * d[u]
            else:  # a step to non-finite centres (an overflowing law far out): no search there, and the
                # line search takes it as an infinite enthalpy
                Ht, gd, fmax2, perr = np.inf, np.nan, np.inf, np.inf
            fmax = np.sqrt(fmax2)
            if mode == 2:  # back at q: the state to return
                H = Ht
                g, gt = gt, g
                break
            evals += 1
            if fmax <= ftol and perr <= ptol:  # converged here, at a trial point or not
                q, qt = qt, q
                g, gt = gt, g
                H = Ht
                status = CONVERGED
                break
            if evals >= max_steps:
                status = BUDGET
                if mode == 0:
                    q, qt = qt, q
                    g, gt = gt, g
                    H = Ht
                    break
                mode = 2  # back to the last iterate
                continue
            if mode == 0:
                q, qt = qt, q
                g, gt = gt, g
                H = Ht
                new_iter = True
                continue
            # ---- the line search (N&W Alg. 3.5, 3.6) at trial t
            trials += 1
            accepted = False
            if take_best:
                accepted = np.isfinite(Ht)
            elif not np.isfinite(Ht):
                hi, Hhi, ghi = t, np.inf, np.nan
                has_hi = True
            else:
                if Ht < (H_best if has_best else H):
                    t_best, H_best, has_best = t, Ht, True
                roundoff = 1e-13 * abs(H) + 1e-300
                if Ht <= H + _C1 * t * g0d and abs(gd) <= -_C2 * g0d:
                    accepted = True
                elif Ht <= H + roundoff and (2.0 * _C1 - 1.0) * g0d >= gd >= _C2 * g0d:
                    accepted = True  # approximate Wolfe where H's change is round-off
                elif Ht > H + _C1 * t * g0d or Ht >= Hlo:
                    hi, Hhi, ghi = t, Ht, gd
                    has_hi = True
                elif gd >= 0.0:
                    hi, Hhi, ghi = lo, Hlo, glo
                    has_hi = True
                    lo, Hlo, glo = t, Ht, gd
                else:
                    lo, Hlo, glo = t, Ht, gd
            if not accepted:
                give_up = trials >= _MAX_TRIALS or take_best
                if not give_up:
                    if not has_hi:  # still going down: extrapolate
                        if t >= step_max:
                            give_up = True
                        else:
                            t = min(4.0 * t, step_max)
                            continue
                    else:  # zoom between lo and hi: safeguarded cubic, else bisection
                        w = hi - lo
                        tc = lo + 0.5 * w
                        if np.isfinite(Hhi):
                            tcub = _cubic_min(lo, Hlo, glo, hi, Hhi, ghi)
                            aw = abs(w)
                            if min(lo, hi) + 0.1 * aw <= tcub <= max(lo, hi) - 0.1 * aw:
                                tc = tcub
                        t = tc
                        continue
                if has_best and H_best < H and not take_best:
                    # no step met the conditions: the lowest enthalpy seen (evaluated again: the
                    # trial's arrays are gone)
                    t = t_best
                    take_best = True
                    continue
                failures += 1
                if failures >= 2 or count == 0:
                    status = STALLED
                    mode = 2
                    continue
                count = 0  # drop the memory and try along the gradient
                new_iter = True
                continue
            # ---- accepted: the memory pair, then the new iterate
            failures = 0
            sy, yy = step_pair(qt, q, gt, g, sbuf, ybuf, part, part2, vthreaded)
            if sy > 0.0:  # keeps the inverse Hessian positive definite
                head = (head + 1) % mem
                scaled_copy(S[head], sbuf, 1.0, vthreaded)
                scaled_copy(Y[head], ybuf, 1.0, vthreaded)
                rho[head] = 1.0 / sy
                count = min(count + 1, mem)
                gamma = sy / yy
            q, qt = qt, q
            g, gt = gt, g
            H = Ht
            new_iter = True

        ist[_I_EVALS] = evals
        ist[_I_HEAD] = head
        ist[_I_COUNT] = count
        ist[_I_FAILURES] = failures
        ist[_I_BUILDS] = builds
        ist[_I_STARTED] = 1
        fst[_F_H] = H
        fst[_F_GAMMA] = gamma
        fst[_F_FMAX] = np.sqrt(fmax2)
        fst[_F_PERR] = perr
        fst[_F_PCUR] = p_cur
        return status, q, g, qt, gt, (pi, pj, sh, ri, rj, cp, ptr, inc), cell0.copy(), scale

    return _minimiser


@register_jitable
def _cubic_min(a, fa, ga, b, fb, gb):
    """Minimiser of the cubic through ``(a, fa, ga)`` and ``(b, fb, gb)``, or NaN (N&W eq. 3.59)."""
    d1 = ga + gb - 3.0 * (fa - fb) / (a - b)
    rad = d1 * d1 - ga * gb
    if not rad >= 0.0:
        return np.nan
    d2 = np.sqrt(rad)
    if b - a < 0.0:
        d2 = -d2
    den = gb - ga + 2.0 * d2
    if den == 0.0:
        return np.nan
    return b - (b - a) * (gb + d2 - d1) / den


@register_jitable
def _pair_data(pi, pj, radii, params, constants, n):
    """Per pair ``R_i``, ``R_j`` and the law's constant; the incidence lists."""
    m = pi.shape[0]
    ri = np.empty(m)
    rj = np.empty(m)
    for k in range(m):
        ri[k] = radii[pi[k]]
        rj[k] = radii[pj[k]]
    cp = constants(ri, rj, params)
    ptr, inc = _incidence(pi, pj, n)
    return ri, rj, cp, ptr, inc


_F8, _I8, _B = types.float64, types.int64, types.boolean
_A1, _A2, _I1, _I2 = _F8[::1], _F8[:, ::1], _I8[::1], _I8[:, ::1]
#: the neighbour-list tuple (i, j, shift, R_i, R_j, c, ptr, inc)
_NL = types.Tuple((_I1, _I1, _I2, _A1, _A1, _A1, _I1, _I1))
_SIGNATURE = types.Tuple((_I8, _A1, _A1, _A1, _A1, _NL, _A2, _F8))(
    types.FunctionType(_law_kernels.PAIR_TERMS_SIGNATURE),
    types.FunctionType(_law_kernels.CONSTANTS_SIGNATURE),
    _A2, _I8, _F8, _F8, _A2, _F8, _F8, _A1, _A1, _F8, _F8, _I8, _F8, _F8, _F8, _I8, _B, _B,
    _A1, _A1, _A1, _A1, _A1, _A1, _A1, _A2, _A2, _A1, _I1, _A1, _A2, _NL, _A2, _A2, _A1,
)  # fmt: skip
_KERNEL = []


def minimiser():
    """The compiled minimiser (compiled, or loaded from numba's cache, on first use): one kernel for
    every law, which it calls through ``pair_terms`` and ``constants`` (first-class functions)."""
    if not _KERNEL:
        # the kernel links the threaded kernels' code, which names the threading layer's symbols:
        # load the layer before numba's cache loads the kernel ("Symbol not found: allocate_sched")
        _launch_threads()
        fn = _make_minimiser(SOURCE_HASH)
        _KERNEL.append(numba.njit(_SIGNATURE, cache=True, nogil=True, error_model="numpy")(fn))
    return _KERNEL[0]


def share_cores(workers: int) -> None:
    """In a worker process of a pool of ``workers``: numba's threads to this process's share of the
    cores (at least 1). Threaded kernels on oversubscribed cores wait on each other at every block
    loop (measured: 100x slower recursions with one other busy process on 2 cores)."""
    numba.set_num_threads(max(1, min(numba.config.NUMBA_NUM_THREADS, (os.cpu_count() or 1) // max(1, workers))))


@_jit
def _incidence_py(pi, pj, n):
    return _incidence(pi, pj, n)


def empty_list():
    """A neighbour-list tuple with no pairs (the kernel builds the first list itself)."""
    z, f = np.zeros(0, np.int64), np.zeros(0)
    return (z, z.copy(), np.zeros((0, 2), np.int64), f, f.copy(), f.copy(), z.copy(), z.copy())

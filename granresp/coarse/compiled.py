"""Compiled (numba) kernels of :func:`granresp.coarse_grain`: the same sums as the numpy reference, in one pass.

The numpy path of :mod:`granresp.coarse.fields` builds every (field point,
source) pair as arrays, evaluates the segment weights on them and adds them up
with ``np.bincount``. These kernels do the same arithmetic pair by pair, with
nothing held but the output:

* **pair search.** On a regular grid each source (a contact's midpoint or a
  particle) visits the stencil of grid indices around it, as
  :func:`granresp.coarse.kernels.grid_pairs` does (same fractional-coordinate
  arithmetic, same order: sources in turn, then the stencil's ``x`` index, then
  its ``y`` index), but with the stencil of its own support radius
  ``R + r_c / 2`` rather than that of the longest contact. Explicit points take
  their pairs from the KD-tree of :func:`granresp.coarse.kernels.periodic_pairs`.
* **segment weights.** ``∫_0^1 phi(x - x_i - s d) ds`` by the reference's rule,
  node for node: composite Gauss–Legendre on the chord of the segment inside the
  support, ``nsub`` equal pieces (Lucy: each side of the nearest point), the
  nodes and weights passed in (:func:`granresp.coarse.fields._nodes`).
* **sums.** Each pair's weight is added into the output rows of its point at
  once, for every component (static stress and, fused, the response's stress
  change: one weight evaluation serves both). Each output element is summed in
  the order of its sources, so the result does not depend on threads (there
  are none) or chunk sizes.
* **exponential.** numba calls libm's ``exp`` one value at a time (about
  6 ns here), which would dominate the Gaussian's 12 nodes per pair. ``_exp``
  is fdlibm's ``e_exp.c`` (range reduction by ``ln 2``, a degree-5 rational
  remainder, error < 1 ulp) written branch-free so that LLVM vectorises it over
  a pair's nodes (about 1.8 ns per value); measured against ``numpy.exp`` it
  differs by at most 1 ulp on ``[-745, 0]`` (tests/coarse/test_compiled.py).
  No fastmath: every operation is rounded as written, so the values do not
  depend on the CPU's vector width.

All functions take and return float64/int64 arrays; lengths in the packing's
units, kernels in 1/length^2. ``error_model="numpy"`` lets divisions by zero give
inf/NaN as in numpy instead of raising (which would also stop vectorisation).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = [
    "GAUSSIAN",
    "LUCY",
    "exp_array",
    "grid_contact_sums",
    "pair_contact_sums",
    "grid_particle_sums",
    "pair_particle_sums",
    "finish_displacement",
    "N_MOMENTS",
]

GAUSSIAN, LUCY = 0, 1
#: columns of the particle sums: density, area fraction, then the displacement moments
#: ``Σw, Σw u_a, Σw dx_a, Σw dx_0 dx_0, Σw dx_0 dx_1, Σw dx_1 dx_1, Σw u_a dx_b`` (a, b = 0, 1)
N_MOMENTS = 14

_jit = numba.njit(cache=True, error_model="numpy")

# fdlibm e_exp.c: exp(x) = 2^k exp(r), x = k ln2 + r, |r| <= ln2/2; ln2 split so k*LN2HI is exact
_P1 = 1.66666666666666019037e-01
_P2 = -2.77777777770155933842e-03
_P3 = 6.61375632143793436117e-05
_P4 = -1.65339022054652515390e-06
_P5 = 4.13813679705723846039e-08
_LN2HI = 6.93147180369123816490e-01
_LN2LO = 1.90821492927058770002e-10
_INVLN2 = 1.44269504088896338700e00
_ROUND = 6755399441055744.0  # 1.5 * 2^52: (y + _ROUND) - _ROUND rounds y to the nearest integer
_KMIN = -1100  # 2^k for k in [_KMIN, 0]: subnormal below -1022, zero below -1074
_POW2 = np.ldexp(1.0, np.arange(_KMIN, 1))


@_jit
def _exp(x):
    """``exp(x)`` for ``x <= 0`` (float), < 1 ulp; 0 below ``-745``. Branch-free so that loops vectorise."""
    x = max(x, -760.0)
    kf = (x * _INVLN2 + _ROUND) - _ROUND
    hi = x - kf * _LN2HI
    lo = kf * _LN2LO
    r = hi - lo
    t = r * r
    c = r - t * (_P1 + t * (_P2 + t * (_P3 + t * (_P4 + t * _P5))))
    y = 1.0 - ((lo - (r * c) / (2.0 - c)) - hi)
    return y * _POW2[int(kf) - _KMIN]


@_jit
def exp_array(x):
    """``_exp`` elementwise on a 1-D array ``x <= 0`` (for the accuracy test); returns a new array."""
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = _exp(x[i])
    return out


# ------------------------------------------------------------------ segment weights
_BATCH = 512  # pairs per batch for given pairs; a grid batch is one source's stencil


@_jit
def _buffers(n):
    """Nine scratch arrays of ``n`` floats, each contiguous (rows of a 2-D array would be typed as strided)."""
    e = np.empty
    return e(n), e(n), e(n), e(n), e(n), e(n), e(n), e(n), e(n)


@_jit
def _chord(dx, dy, d0, d1, r, radius):
    """Where the segment meets the support, as ``fields._segment_weights``: ``(a, h2, t0, t1)``.

    ``a`` is the along-line coordinate of the point from the midpoint, ``h2`` its squared distance
    from the line, ``[t0, t1]`` the part of ``[-r/2, r/2]`` inside the support; ``t1 <= t0`` if none.
    """
    a = (dx * d0 + dy * d1) / r
    h2 = max(dx * dx + dy * dy - a * a, 0.0)
    chord2 = radius * radius - h2
    if not chord2 > 0.0:
        return a, h2, 0.0, 0.0
    c = np.sqrt(chord2)
    t_half = 0.5 * r
    return a, h2, max(-t_half, a - c), min(t_half, a + c)


@_jit
def _segment_weights(kind, m, a, h2, t0, t1, r, radius, kk, norm, xs, ws, g, w1, w2, w3):
    """``g[q] = ∫_0^1 phi(x - x_i - s d) ds`` (1/length^2) for the ``m`` pairs of a batch.

    Inputs per pair from :func:`_chord` and ``r`` (the contact's length); ``xs, ws`` the
    composite nodes and weights; ``w1, w2, w3`` scratch. Loops run over the pairs innermost so
    that the exponentials are evaluated four at a time; each pair's sum over the nodes is
    taken in node order.
    """
    nn = xs.size
    if kind == GAUSSIAN:
        # on the whole clipped chord: phi = norm exp(k (h^2 + (a - t)^2)) at the nodes (the
        # reference multiplies exp(k h^2) by exp(k (a - t)^2): one exponential less here)
        for q in range(m):
            g[q] = 0.0
            w1[q] = t1[q] - t0[q]  # chord length
            w2[q] = a[q] - t0[q]
        for j in range(nn):
            xj, wj = xs[j], ws[j]
            for q in range(m):
                v = w2[q] - w1[q] * xj
                g[q] += _exp(kk * (h2[q] + v * v)) * wj
        for q in range(m):
            g[q] = (norm * w1[q]) * g[q] / r[q]
        return
    # Lucy: each side of the nearest point tm, where its |x|^3 term is not smooth
    rmax2 = radius * radius * (1.0 - 1e-15)  # round-off at the clipped ends must not zero a node
    for side in range(2):
        for q in range(m):
            tm = min(max(a[q], t0[q]), t1[q])
            lo = t0[q] if side == 0 else tm
            w1[q] = lo
            w2[q] = max((tm if side == 0 else t1[q]) - lo, 0.0)  # this side's length
            w3[q] = 0.0
        for j in range(nn):
            xj, wj = xs[j], ws[j]
            for q in range(m):
                e = a[q] - (w1[q] + w2[q] * xj)
                rho = np.sqrt(min(h2[q] + e * e, rmax2)) / radius
                mm = 1.0 - rho
                w3[q] += (norm * ((1.0 + 3.0 * rho) * (mm * mm * mm))) * wj
        for q in range(m):
            g[q] = w2[q] * w3[q] if side == 0 else g[q] + w2[q] * w3[q]
    for q in range(m):
        g[q] = g[q] / r[q]


@_jit
def _flush_contacts(kind, m, a, h2, t0, t1, rr, src, pt, radius, kk, norm, xs, ws, g, w1, w2, w3, values, out):
    """Weights of a batch of pairs, added into ``out[pt[q]] += g[q] * values[src[q]]`` in batch order."""
    _segment_weights(kind, m, a, h2, t0, t1, rr, radius, kk, norm, xs, ws, g, w1, w2, w3)
    nk = values.shape[1]
    for q in range(m):
        p, c, gq = pt[q], src[q], g[q]
        for k in range(nk):
            out[p, k] += gq * values[c, k]


@_jit
def _heights(cell):
    """Distances between opposite faces (length), as ``kernels.cell_heights``."""
    area = abs(cell[0, 0] * cell[1, 1] - cell[0, 1] * cell[1, 0])
    return area / np.sqrt(cell[0, 1] ** 2 + cell[1, 1] ** 2), area / np.sqrt(cell[0, 0] ** 2 + cell[1, 0] ** 2)


@_jit
def _row_range(f2, s0, reach2, cell, nx, base0, kx):
    """Stencil columns ``[lo, hi)`` of a row that can lie within ``sqrt(reach2)`` of the source.

    ``|cell @ (f1, f2)|^2 < reach2`` is an interval of ``f1 = (ix + ½)/nx - s0``; solved with a
    slightly larger radius and widened by a column on each side, so that the exact test
    in the caller, not this bound, decides every pair.
    """
    al = cell[0, 0] ** 2 + cell[1, 0] ** 2
    be = f2 * (cell[0, 0] * cell[0, 1] + cell[1, 0] * cell[1, 1])
    ga = f2 * f2 * (cell[0, 1] ** 2 + cell[1, 1] ** 2) - reach2 * (1.0 + 1e-9)
    disc = be * be - al * ga
    if not disc >= 0.0:
        return 0, 0
    sq = np.sqrt(disc)
    lo = ((-be - sq) / al + s0) * nx - 0.5 - base0
    hi = ((-be + sq) / al + s0) * nx - 0.5 - base0
    return max(0, int(np.floor(lo)) - 1), min(kx, int(np.ceil(hi)) + 2)


@_jit
def _stencil(radius, h0, h1, nx, ny):
    """Stencil half-widths in fractional units and its size, as ``kernels.grid_pairs``."""
    b0, b1 = radius / h0, radius / h1
    return b0, b1, int(np.ceil(2.0 * b0 * nx)) + 2, int(np.ceil(2.0 * b1 * ny)) + 2


# ------------------------------------------------------------------ contact sums
@_jit
def grid_contact_sums(nx, ny, cell, frac, d, r, values, kind, radius, kk, norm, xs, ws):
    """``Σ_c values_c ∫ phi`` on the ``(ny, nx)`` grid of ``coarse_grain(grid=(nx, ny))``.

    Parameters
    ----------
    nx, ny : int
        Grid size; points at fractional ``((ix+½)/nx, (iy+½)/ny)``, flattened ``iy * nx + ix``.
    cell : (2, 2) float
        Cell matrix (columns = lattice vectors, length).
    frac : (C, 2) float
        Fractional coordinates of the contacts' midpoints, wrapped into [0, 1).
    d : (C, 2) float
        Branch vectors (length); ``r`` (C,) their lengths (> 0).
    values : (C, K) float
        Per-contact weights of the integral (e.g. ``-f r n⊗n`` flattened).
    kind, radius, kk, norm :
        Kernel (``GAUSSIAN``/``LUCY``), support radius (length), ``-1/(2 w^2)`` (1/length^2)
        and prefactor (1/length^2).
    xs, ws : (J,) float
        Composite Gauss–Legendre nodes on [0, 1] and weights.

    Returns
    -------
    (nx * ny, K) float
    """
    h0, h1 = _heights(cell)
    out = np.zeros((nx * ny, values.shape[1]))
    ncont = frac.shape[0]
    if ncont == 0:
        return out
    _, _, kx, ky = _stencil(radius + 0.5 * r.max(), h0, h1, nx, ny)
    nb = kx * ky  # the largest stencil: one contact's pairs fit in a batch
    a, h2, t0, t1, rr, g, w1, w2, w3 = _buffers(nb)
    src = np.empty(nb, np.int64)
    pt = np.empty(nb, np.int64)
    for s in range(ncont):
        rs = radius + 0.5 * r[s]  # this contact's reach: support plus half its length
        rs2 = rs * rs
        b0, b1, kx, ky = _stencil(rs, h0, h1, nx, ny)
        s0, s1 = frac[s, 0], frac[s, 1]
        base0 = int(np.floor((s0 - b0) * nx - 0.5))
        base1 = int(np.floor((s1 - b1) * ny - 0.5))
        d0, d1 = d[s, 0], d[s, 1]
        m = 0
        for oy in range(ky):  # y outer: a row of the output is contiguous in x
            iy = base1 + oy
            f2 = (iy + 0.5) / ny - s1
            row = (iy % ny) * nx
            lo, hi = _row_range(f2, s0, rs2, cell, nx, base0, kx)
            col = (base0 + lo) % nx  # wrapped column, stepped below (an integer % per pair is slow)
            for ox in range(lo, hi):
                ix = base0 + ox
                f1 = (ix + 0.5) / nx - s0
                dx = cell[0, 0] * f1 + cell[0, 1] * f2
                dy = cell[1, 0] * f1 + cell[1, 1] * f2
                p = row + col
                col = col + 1 if col + 1 < nx else 0
                if dx * dx + dy * dy >= rs2:
                    continue
                aq, hq, tq0, tq1 = _chord(dx, dy, d0, d1, r[s], radius)
                if not tq1 > tq0:
                    continue
                a[m], h2[m], t0[m], t1[m], rr[m], src[m], pt[m] = aq, hq, tq0, tq1, r[s], s, p
                m += 1
        _flush_contacts(kind, m, a, h2, t0, t1, rr, src, pt, radius, kk, norm, xs, ws, g, w1, w2, w3, values, out)
    return out


@_jit
def pair_contact_sums(npts, p, s, delta, d, r, values, kind, radius, kk, norm, xs, ws):
    """As :func:`grid_contact_sums` for given (point ``p``, contact ``s``, ``delta = x_p - y_mid``) pairs.

    Returns ``(npts, K)``; pairs are added in the order given.
    """
    out = np.zeros((npts, values.shape[1]))
    a, h2, t0, t1, rr, g, w1, w2, w3 = _buffers(_BATCH)
    src = np.empty(_BATCH, np.int64)
    pt = np.empty(_BATCH, np.int64)
    m = 0
    for q in range(p.size):
        c = s[q]
        aq, hq, tq0, tq1 = _chord(delta[q, 0], delta[q, 1], d[c, 0], d[c, 1], r[c], radius)
        if not tq1 > tq0:
            continue
        a[m], h2[m], t0[m], t1[m], rr[m], src[m], pt[m] = aq, hq, tq0, tq1, r[c], c, p[q]
        m += 1
        if m == _BATCH:
            _flush_contacts(kind, m, a, h2, t0, t1, rr, src, pt, radius, kk, norm, xs, ws, g, w1, w2, w3, values, out)
            m = 0
    _flush_contacts(kind, m, a, h2, t0, t1, rr, src, pt, radius, kk, norm, xs, ws, g, w1, w2, w3, values, out)
    return out


# ------------------------------------------------------------------ particle sums
@_jit
def _flush_particles(kind, m, r2, ddx, ddy, src, pt, radius, kk, norm, vol, u, use, g, out):
    """Kernel values of a batch of (point, particle) pairs, added into the particle sums.

    ``out`` has 2 columns (density, area fraction) or :data:`N_MOMENTS` (with the
    displacement moments of the particles where ``use``; ``dx = x_i(image) - x``).
    """
    if kind == GAUSSIAN:
        for q in range(m):
            g[q] = norm * _exp(r2[q] * kk)
    else:
        for q in range(m):
            rho = np.sqrt(r2[q]) / radius
            mm = 1.0 - rho
            g[q] = norm * ((1.0 + 3.0 * rho) * (mm * mm * mm))
    moments = out.shape[1] > 2
    for q in range(m):
        p, c, phi = pt[q], src[q], g[q]
        out[p, 0] += phi
        w = phi * vol[c]
        out[p, 1] += w
        if moments and use[c]:
            ux, uy, dx, dy = u[c, 0], u[c, 1], ddx[q], ddy[q]
            out[p, 2] += w
            out[p, 3] += w * ux
            out[p, 4] += w * uy
            out[p, 5] += w * dx
            out[p, 6] += w * dy
            out[p, 7] += w * (dx * dx)
            out[p, 8] += w * (dx * dy)
            out[p, 9] += w * (dy * dy)
            out[p, 10] += w * (ux * dx)
            out[p, 11] += w * (ux * dy)
            out[p, 12] += w * (uy * dx)
            out[p, 13] += w * (uy * dy)


@_jit
def grid_particle_sums(nx, ny, cell, frac, vol, u, use, kind, radius, kk, norm):
    """Kernel sums over particles on the grid: density, area fraction, displacement moments.

    Parameters
    ----------
    frac : (N, 2) float
        Wrapped fractional coordinates of the centres.
    vol : (N,) float
        Disk areas ``pi R_i^2`` (length^2).
    u : (N, 2) float
        Displacements (length); ``use`` (N,) bool marks those that enter the average.
        With ``u`` of shape (0, 2) only density and area fraction are summed.

    Returns
    -------
    (nx * ny, 2) or (nx * ny, N_MOMENTS) float
        Columns as :data:`N_MOMENTS` says (``dx = x_i(image) - x``).
    """
    h0, h1 = _heights(cell)
    out = np.zeros((nx * ny, N_MOMENTS if u.shape[0] > 0 else 2))
    b0, b1, kx, ky = _stencil(radius, h0, h1, nx, ny)
    r2max = radius * radius
    nb = kx * ky
    r2, ddx, ddy, g = _buffers(nb)[:4]
    src = np.empty(nb, np.int64)
    pt = np.empty(nb, np.int64)
    for s in range(frac.shape[0]):
        s0, s1 = frac[s, 0], frac[s, 1]
        base0 = int(np.floor((s0 - b0) * nx - 0.5))
        base1 = int(np.floor((s1 - b1) * ny - 0.5))
        m = 0
        for oy in range(ky):
            iy = base1 + oy
            f2 = (iy + 0.5) / ny - s1
            row = (iy % ny) * nx
            lo, hi = _row_range(f2, s0, r2max, cell, nx, base0, kx)
            col = (base0 + lo) % nx
            for ox in range(lo, hi):
                ix = base0 + ox
                f1 = (ix + 0.5) / nx - s0
                dx = cell[0, 0] * f1 + cell[0, 1] * f2
                dy = cell[1, 0] * f1 + cell[1, 1] * f2
                p = row + col
                col = col + 1 if col + 1 < nx else 0
                q2 = dx * dx + dy * dy
                if not q2 < r2max:
                    continue
                r2[m], ddx[m], ddy[m], src[m], pt[m] = q2, -dx, -dy, s, p
                m += 1
        _flush_particles(kind, m, r2, ddx, ddy, src, pt, radius, kk, norm, vol, u, use, g, out)
    return out


@_jit
def pair_particle_sums(npts, p, s, delta, vol, u, use, kind, radius, kk, norm):
    """As :func:`grid_particle_sums` for given (point ``p``, particle ``s``, ``delta = x_p - x_s``) pairs."""
    out = np.zeros((npts, N_MOMENTS if u.shape[0] > 0 else 2))
    r2max = radius * radius
    r2, ddx, ddy, g = _buffers(_BATCH)[:4]
    src = np.empty(_BATCH, np.int64)
    pt = np.empty(_BATCH, np.int64)
    m = 0
    for q in range(p.size):
        dx, dy = delta[q, 0], delta[q, 1]
        q2 = dx * dx + dy * dy
        if not q2 < r2max:
            continue
        r2[m], ddx[m], ddy[m], src[m], pt[m] = q2, -dx, -dy, s[q], p[q]
        m += 1
        if m == _BATCH:
            _flush_particles(kind, m, r2, ddx, ddy, src, pt, radius, kk, norm, vol, u, use, g, out)
            m = 0
    _flush_particles(kind, m, r2, ddx, ddy, src, pt, radius, kk, norm, vol, u, use, g, out)
    return out


# ------------------------------------------------------------------ displacement
@_jit
def finish_displacement(sums, linear):
    """The displacement (M, 2) from the particle sums, as ``fields._particle_fields`` does.

    ``linear`` False: Shepard ``Σw u / Σw``; True: the moving-least-squares value
    ``ubar - B xbar`` with ``B = cross cov^-1`` where ``cov`` is well conditioned
    (``det > 1e-12 tr^2``), else Shepard. NaN where no particle carries weight.
    """
    m = sums.shape[0]
    out = np.empty((m, 2))
    for pt in range(m):
        m0 = sums[pt, 2]
        u0 = sums[pt, 3] / m0
        u1 = sums[pt, 4] / m0
        if not linear:
            out[pt, 0] = u0
            out[pt, 1] = u1
            continue
        x0 = sums[pt, 5] / m0
        x1 = sums[pt, 6] / m0
        c00 = sums[pt, 7] / m0 - x0 * x0
        c01 = sums[pt, 8] / m0 - x0 * x1
        c10 = sums[pt, 8] / m0 - x1 * x0
        c11 = sums[pt, 9] / m0 - x1 * x1
        g00 = sums[pt, 10] / m0 - u0 * x0
        g01 = sums[pt, 11] / m0 - u0 * x1
        g10 = sums[pt, 12] / m0 - u1 * x0
        g11 = sums[pt, 13] / m0 - u1 * x1
        det = c00 * c11 - c01 * c10
        tr = c00 + c11
        i00 = i01 = i10 = i11 = 0.0
        if np.isfinite(det) and det > 1e-12 * tr * tr:
            i00, i11 = c11 / det, c00 / det
            i01, i10 = -c01 / det, -c10 / det
        b00 = g00 * i00 + g01 * i10  # B = cross @ inv: du/dx
        b01 = g00 * i01 + g01 * i11
        b10 = g10 * i00 + g11 * i10
        b11 = g10 * i01 + g11 * i11
        x0 = 0.0 if np.isnan(x0) else x0  # as np.nan_to_num: the fit's centre where m0 = 0
        x1 = 0.0 if np.isnan(x1) else x1
        out[pt, 0] = u0 - (b00 * x0 + b01 * x1)
        out[pt, 1] = u1 - (b10 * x0 + b11 * x1)
    return out

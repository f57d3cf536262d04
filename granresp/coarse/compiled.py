"""Compiled (numba) kernels of :func:`granresp.coarse_grain`: the reference's sums, without its arrays.

The numpy path of :mod:`granresp.coarse.fields` (the reference, kept for the
tests) builds every (field point, source) pair as arrays, evaluates the
segment weights on them and adds them up with ``np.bincount``: ~30 bytes and
a dozen passes over memory per pair, 460 MiB at N = 16384 on a 256^2 grid.
These kernels evaluate the same formulas source by source and hold nothing
but the output and a few scratch rows:

* **pair search.** On a regular grid each source (a contact's midpoint or a
  particle) visits the grid indices around it with the fractional-coordinate
  arithmetic of :func:`granresp.coarse.kernels.grid_pairs`, but only those of
  its own reach (``R + r_c / 2`` for a contact of length ``r_c``, ``R`` the
  kernel's support radius), and in each stencil row only the columns that the
  disk of that reach can cover (:func:`_row_range`; the exact distance test
  still decides every pair). Unwrapped stencil indices are distinct images, so
  kernels wider than the cell are handled as in the reference. Explicit points
  take their pairs from the KD-tree of
  :func:`granresp.coarse.kernels.periodic_pairs`.
* **segment weights.** ``∫_0^1 phi(x - x_i - s d) ds`` by the reference's rule,
  node for node: composite Gauss–Legendre on the chord of the segment inside
  the support, the nodes and weights passed in (``fields._nodes``, one rule for
  all contacts), the Lucy chord split at the point nearest to ``x``. A source's
  pairs are gathered in a batch first (their chords computed in one
  vectorised pass), and the loops over a batch run over the pairs innermost,
  so that LLVM evaluates four pairs' nodes at once.
* **whole segments (Gaussian).** Where the whole segment lies in the support
  (about two pairs in three at the default width and cutoff), the chord is
  the segment, its nodes do not depend on ``x``, and the node sum is exactly
  ``exp(k (h^2 + a^2)) Σ_n Q_n beta^(2n)`` with ``beta = -2 k a r`` and
  per-contact coefficients ``Q_n`` (:func:`series_coefficients`): the series
  of ``Σ_j c_j cosh(beta u_j)`` over the symmetric nodes, positive terms only,
  cut below ``2^-60`` of its sum. One exponential and ~13 multiply-adds per
  pair instead of twelve exponentials (the same rule, evaluated otherwise).
* **sums.** Each pair's weight is added to every component of its point's
  output row at once: the static stress and, fused, the response's stress
  change when the response's contacts are the packing's (one weight serves
  both). Each output element is summed serially in a fixed order (sources in
  their order), so results do not depend on the number of threads (the
  kernels run on one) and are those of the reference up to rounding: the
  order of the sums and the last bit of the exponential
  (tests/coarse/test_coarse_compiled.py bounds the difference by 1e-12 of
  each field's scale).
* **exponential.** numba calls libm's ``exp`` one value at a time (~6 ns
  here), which would dominate the Gaussian's 12 nodes per pair. :func:`_exp` is
  the algorithm of fdlibm's ``e_exp.c`` (``x = k ln2 + r``, a degree-5
  rational approximation on ``|r| <= ln2 / 2``, ``2^k`` from a table), written
  with selects instead of branches so that loops over it vectorise (~2 ns per
  value); it is within 1 ulp of ``numpy.exp`` on ``[-745, 708]`` (tested).
  The Gaussian takes one exponential per node, ``exp(k (h^2 + (a - t)^2))``,
  where the reference multiplies ``exp(k h^2)`` by ``exp(k (a - t)^2)``.

No fastmath: every floating-point operation is rounded as written (no
reassociation, no fused multiply-add), so vectorisation does not change the
values. ``error_model="numpy"`` lets divisions by zero give inf/NaN as in numpy
instead of raising, which would also stop vectorisation. All arrays are
float64 (int64 indices); lengths in the packing's units, kernels in
1/length^2. (measured: validation/benchmarks/RESULTS.md, section
'Coarse-graining: compiled kernels')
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

_jit = numba.njit(cache=True, nogil=True, error_model="numpy")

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
_KMIN = -1100  # 2^k for k in [_KMIN, 1023]: subnormal below -1022, zero below -1074
_POW2 = np.ldexp(1.0, np.arange(_KMIN, 1024))


@_jit
def _exp(x):
    """``exp(x)`` (float) within 1 ulp for ``-745 < x < 709``; 0 below, ``exp(709)`` above, NaN for NaN.

    Selects instead of branches, so that loops over it vectorise; the clamp keeps the table
    index in range whatever ``x`` (the kernels stay far inside the range).
    """
    xc = x if x > -760.0 else -760.0  # NaN -> -760: a safe index; NaN is returned below
    xc = xc if xc < 709.0 else 709.0
    kf = (xc * _INVLN2 + _ROUND) - _ROUND
    hi = xc - kf * _LN2HI
    lo = kf * _LN2LO
    r = hi - lo
    t = r * r
    c = r - t * (_P1 + t * (_P2 + t * (_P3 + t * (_P4 + t * _P5))))
    y = (1.0 - ((lo - (r * c) / (2.0 - c)) - hi)) * _POW2[int(kf) - _KMIN]
    return y if x == x else x


@_jit
def exp_array(x):
    """``_exp`` elementwise on a 1-D array (for the accuracy test); returns a new array."""
    out = np.empty_like(x)
    for i in range(x.size):
        out[i] = _exp(x[i])
    return out


# ------------------------------------------------------------------ segment weights
_BATCH = 512  # pairs per batch for given pairs; a grid batch is one source's stencil
_SERIES_MAX = 40  # most terms of the whole-segment series before the direct rule is cheaper


@_jit
def _batch(n):
    """Scratch for ``n`` pairs: floats ``(9, n)`` (rows below) and ints ``(2, n)`` (source, point).

    Float rows: 0 ``a``, 1 ``h2``, 2 ``t0``, 3 ``t1``, 4 the contact's ``r``, 5 the weight ``g``,
    6-8 scratch. (Rows of a C-contiguous 2-D array are contiguous: the loops over them vectorise.)
    """
    return np.empty((9, n)), np.empty((2, n), np.int64)


@_jit
def _push(fb, ib, m, a, h2, t0, t1, r, src, pt):
    """Append one pair to a batch holding ``m``; returns the new count."""
    fb[0, m], fb[1, m], fb[2, m], fb[3, m], fb[4, m] = a, h2, t0, t1, r
    ib[0, m], ib[1, m] = src, pt
    return m + 1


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
def _segment_weights(kind, m, fb, radius, kk, norm, xs, ws):
    """``g = ∫_0^1 phi(x - x_i - s d) ds`` (1/length^2, row 5) for the ``m`` pairs of a batch.

    The reference's rule node for node (``xs, ws`` the composite nodes on [0, 1] and weights).
    Loops run over the pairs innermost, so that four pairs' nodes are evaluated at once; each
    pair's sum over the nodes is taken in node order.
    """
    a, h2, t0, t1, r, g, w1, w2, w3 = fb[0], fb[1], fb[2], fb[3], fb[4], fb[5], fb[6], fb[7], fb[8]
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
    inv = 1.0 / radius  # a multiplication, not a division, per node: it shares the divider with sqrt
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
                rho = np.sqrt(min(h2[q] + e * e, rmax2)) * inv
                mm = 1.0 - rho
                w3[q] += (norm * ((1.0 + 3.0 * rho) * (mm * mm * mm))) * wj
        for q in range(m):
            g[q] = w2[q] * w3[q] if side == 0 else g[q] + w2[q] * w3[q]
    for q in range(m):
        g[q] = g[q] / r[q]


# ------------------------------------------------------------------ whole segments (Gaussian)
@_jit
def series_terms(kk, radius, rmax):
    """Terms of the whole-segment series (:func:`series_coefficients`), or 0 to use the direct rule.

    With ``u = x_j - 1/2`` in ``[-1/2, 1/2]`` and ``|a| < radius``, ``|beta u| <= x = -kk radius rmax``;
    the series of ``cosh`` is cut where its next term, ``x^2n / (2n)!``, is below ``2^-60`` (the
    remainder is at most a few such terms: positive terms, ratio < 1/2 from there on).
    """
    x2 = (kk * radius * rmax) ** 2
    term = 1.0
    for n in range(1, _SERIES_MAX + 1):
        term *= x2 / ((2 * n - 1) * (2 * n))
        if term < 2.0**-60 and x2 < (2 * n + 1) * (2 * n + 2) / 2:
            return n
    return 0


@_jit
def series_coefficients(r, kk, xs, ws, nq):
    """Per contact ``Q_n = Σ_j ws_j exp(k r^2 u_j^2) u_j^(2n) / (2n)!`` (1,), shape (C, nq).

    For a point whose whole segment lies in the support (the reference's chord is then the
    segment, ``t_j = r u_j`` with ``u_j = x_j - 1/2``), the node sum is exactly ::

        Σ_j ws_j exp(k (h^2 + (a - t_j)^2)) = exp(k (h^2 + a^2)) Σ_j c_j exp(beta u_j)
                                           = exp(k (h^2 + a^2)) Σ_n Q_n beta^(2n)

    with ``c_j = ws_j exp(k r^2 u_j^2)`` and ``beta = -2 k a r``: the nodes are symmetric about
    1/2, so only ``cosh(beta u_j)`` survives, whose series has positive terms only (no
    cancellation). One exponential and ``nq`` multiply-adds per pair instead of one
    exponential per node.
    """
    nn = xs.size
    out = np.zeros((r.size, nq))
    u2 = np.empty(nn)
    for j in range(nn):
        u = xs[j] - 0.5
        u2[j] = u * u
    term = np.empty(nn)
    for c in range(r.size):
        rk = kk * r[c] * r[c]
        for j in range(nn):
            term[j] = ws[j] * _exp(rk * u2[j])
        for n in range(nq):
            if n > 0:
                f = 1.0 / ((2 * n - 1) * (2 * n))
                for j in range(nn):
                    term[j] *= u2[j] * f
            acc = 0.0
            for j in range(nn):
                acc += term[j]
            out[c, n] = acc
    return out


@_jit
def _whole_weights(m, fb, ib, kk, norm, qc, one):
    """``g`` (row 5) of pairs whose whole segment lies in the support, by the series of ``qc``.

    ``one >= 0``: every pair is of contact ``one`` (a grid batch), whose coefficients are then
    scalars in the loops (a gather per pair and term otherwise).
    """
    a, h2, r, g, z, acc = fb[0], fb[1], fb[4], fb[5], fb[6], fb[7]
    src = ib[0]
    nq = qc.shape[1]
    for q in range(m):
        beta = 2.0 * kk * a[q] * r[q]
        z[q] = beta * beta
        g[q] = norm * _exp(kk * (h2[q] + a[q] * a[q]))
    if one >= 0:
        top = qc[one, nq - 1]
        for q in range(m):
            acc[q] = top
        for n in range(nq - 2, -1, -1):  # Horner, four pairs at a time
            qn = qc[one, n]
            for q in range(m):
                acc[q] = acc[q] * z[q] + qn
    else:
        for q in range(m):
            acc[q] = qc[src[q], nq - 1]
        for n in range(nq - 2, -1, -1):
            for q in range(m):
                acc[q] = acc[q] * z[q] + qc[src[q], n]
    for q in range(m):
        g[q] = g[q] * acc[q]


@_jit
def _scatter(m, fb, ib, values, out):
    """``out[pt] += g * values[src]`` for the pairs of a batch, in batch order."""
    g, src, pt = fb[5], ib[0], ib[1]
    nk = values.shape[1]
    for q in range(m):
        p, c, gq = pt[q], src[q], g[q]
        for k in range(nk):
            out[p, k] += gq * values[c, k]


@_jit
def _flush(kind, m, fb, ib, mw, fbw, ibw, radius, kk, norm, xs, ws, qc, one, values, out):
    """Weigh and add the batch (``m`` pairs) and the whole-segment batch (``mw`` pairs, see _whole_weights)."""
    _segment_weights(kind, m, fb, radius, kk, norm, xs, ws)
    _scatter(m, fb, ib, values, out)
    if mw > 0:
        _whole_weights(mw, fbw, ibw, kk, norm, qc, one)
        _scatter(mw, fbw, ibw, values, out)


@_jit
def _series_setup(kind, r, radius, kk, xs, ws):
    """``(use the series, coefficients)`` for these contacts (Gaussian only; see :func:`series_terms`)."""
    nq = series_terms(kk, radius, r.max()) if kind == GAUSSIAN and r.size > 0 else 0
    qc = series_coefficients(r, kk, xs, ws, nq) if nq > 0 else np.zeros((0, 1))
    return nq > 0, qc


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
    series, qc = _series_setup(kind, r, radius, kk, xs, ws)
    _, _, kx, ky = _stencil(radius + 0.5 * r.max(), h0, h1, nx, ny)
    fb, ib = _batch(kx * ky)  # the largest stencil: one contact's pairs fit in a batch
    fbw, ibw = _batch(kx * ky)
    fc, ic = _batch(kx * ky)  # candidates: the pairs within reach, before the chord test
    g1, o1 = _grid_fractions(nx, kx)
    g2, o2 = _grid_fractions(ny, ky)
    for s in range(ncont):
        rs = radius + 0.5 * r[s]  # this contact's reach: support plus half its length
        rs2 = rs * rs
        b0, b1, kx, ky = _stencil(rs, h0, h1, nx, ny)
        s0, s1 = frac[s, 0], frac[s, 1]
        base0 = int(np.floor((s0 - b0) * nx - 0.5))
        base1 = int(np.floor((s1 - b1) * ny - 0.5))
        nc = _candidates(cell, nx, ny, s0, s1, base0, base1, kx, ky, rs2, g1, o1, g2, o2, fc, ic)
        _chords(nc, fc, d[s, 0], d[s, 1], r[s], radius)
        # sort the pairs that meet the support into whole segments (series) and the rest
        t_half = 0.5 * r[s]
        m = mw = 0
        for q in range(nc):
            t0, t1 = fc[4, q], fc[5, q]
            if not t1 > t0:
                continue
            if series and t0 == -t_half and t1 == t_half:
                mw = _push(fbw, ibw, mw, fc[2, q], fc[3, q], t0, t1, r[s], s, ic[1, q])
            else:
                m = _push(fb, ib, m, fc[2, q], fc[3, q], t0, t1, r[s], s, ic[1, q])
        _flush(kind, m, fb, ib, mw, fbw, ibw, radius, kk, norm, xs, ws, qc, s, values, out)
    return out


@_jit
def _grid_fractions(n, k):
    """``(ix + ½) / n`` for unwrapped indices ``ix`` in ``[-o, n + o)``, and ``o``: a stencil's reach.

    The same values as computed in place (``grid_pairs``), looked up instead of divided.
    """
    o = k + 4
    out = np.empty(n + 2 * o)
    for i in range(n + 2 * o):
        out[i] = ((i - o) + 0.5) / n
    return out, o


@_jit
def _candidates(cell, nx, ny, s0, s1, base0, base1, kx, ky, reach2, g1, o1, g2, o2, fc, ic):
    """Grid points of a source's stencil closer than ``sqrt(reach2)``: ``x - y`` (rows 0, 1 of
    ``fc``) and the flat point index (row 1 of ``ic``), rows in order, then columns; returns the count.
    """
    nc = 0
    for oy in range(ky):  # y outer: a row of the output is contiguous in x
        iy = base1 + oy
        f2 = g2[iy + o2] - s1
        row = (iy % ny) * nx
        lo, hi = _row_range(f2, s0, reach2, cell, nx, base0, kx)
        col = (base0 + lo) % nx  # wrapped column, stepped below (an integer % per pair is slow)
        for ox in range(lo, hi):
            f1 = g1[base0 + ox + o1] - s0
            dx = cell[0, 0] * f1 + cell[0, 1] * f2
            dy = cell[1, 0] * f1 + cell[1, 1] * f2
            p = row + col
            col = col + 1 if col + 1 < nx else 0
            if dx * dx + dy * dy < reach2:
                fc[0, nc], fc[1, nc], ic[1, nc] = dx, dy, p
                nc += 1
    return nc


@_jit
def _chords(nc, fc, d0, d1, r, radius):
    """:func:`_chord` for ``nc`` candidates of one contact: rows 2-5 of ``fc`` are ``a, h2, t0, t1``.

    Without branches, so that it vectorises: where the line misses the support, ``c = 0`` and
    ``t1 <= t0`` (as the reference's ``hit`` mask leaves no chord).
    """
    dx, dy, a, h2, t0, t1 = fc[0], fc[1], fc[2], fc[3], fc[4], fc[5]
    t_half = 0.5 * r
    r2 = radius * radius
    for q in range(nc):
        aq = (dx[q] * d0 + dy[q] * d1) / r
        hq = max(dx[q] * dx[q] + dy[q] * dy[q] - aq * aq, 0.0)
        c = np.sqrt(max(r2 - hq, 0.0))
        a[q] = aq
        h2[q] = hq
        t0[q] = max(-t_half, aq - c)
        t1[q] = min(t_half, aq + c)


@_jit
def pair_contact_sums(npts, p, s, delta, d, r, values, kind, radius, kk, norm, xs, ws):
    """As :func:`grid_contact_sums` for given (point ``p``, contact ``s``, ``delta = x_p - y_mid``) pairs.

    Returns ``(npts, K)``; pairs are added in batches of :data:`_BATCH` in the order given
    (within a batch, those whose whole segment lies in the support last).
    """
    out = np.zeros((npts, values.shape[1]))
    series, qc = _series_setup(kind, r, radius, kk, xs, ws)
    fb, ib = _batch(_BATCH)
    fbw, ibw = _batch(_BATCH)
    m = mw = 0
    for q in range(p.size):
        c = s[q]
        rc = r[c]
        a, h2, t0, t1 = _chord(delta[q, 0], delta[q, 1], d[c, 0], d[c, 1], rc, radius)
        if not t1 > t0:
            continue
        if series and t0 == -0.5 * rc and t1 == 0.5 * rc:
            mw = _push(fbw, ibw, mw, a, h2, t0, t1, rc, c, p[q])
        else:
            m = _push(fb, ib, m, a, h2, t0, t1, rc, c, p[q])
        if m == _BATCH or mw == _BATCH:
            _flush(kind, m, fb, ib, mw, fbw, ibw, radius, kk, norm, xs, ws, qc, -1, values, out)
            m = mw = 0
    _flush(kind, m, fb, ib, mw, fbw, ibw, radius, kk, norm, xs, ws, qc, -1, values, out)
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
        inv = 1.0 / radius
        for q in range(m):
            rho = np.sqrt(r2[q]) * inv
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
    fb, _ = _batch(nb)
    r2, ddx, ddy, g = fb[0], fb[1], fb[2], fb[3]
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
    fb, _ = _batch(_BATCH)
    r2, ddx, ddy, g = fb[0], fb[1], fb[2], fb[3]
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

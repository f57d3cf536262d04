"""Compiled kernels (numba) for the pair loops: neighbour search, forces and energy.

Every kernel is ``@njit(cache=True)`` without ``fastmath`` and runs serially
in a fixed order, so its results are bitwise the same whatever the number of
threads, the BLAS build or the CPU (LLVM may vectorise, but without
``fastmath`` it neither reassociates sums nor contracts ``a * b + c`` into a
fused multiply-add: the float64 operations are those written here, in this
order). No kernel calls BLAS. The numpy functions they replace stay as the
reference (:func:`granresp.core.cell.neighbour_pairs` without ``compiled``,
``VerletList.evaluate_reference``) and the tests compare the two.

Neighbour search (:func:`cell_list_pairs`): a cell list in *fractional*
coordinates, so rectangular and sheared cells take the same path. With
``nb_a = floor(h_a / cutoff)`` bins along each lattice direction (``h_a`` the
distance between the cell's faces), a pair closer than ``cutoff`` lies in the
same or an adjacent bin; with ``nb_a >= 3`` the nine bins around a particle
are distinct, so each pair is met exactly once (from its lower index). Pairs
come out sorted by ``(i, j)``, the order of the KD-tree search they replace.

The contact laws' kernels (forces, energy, stress of the overlapping pairs) are built
from each law's one definition in :mod:`granresp.laws.kernels`.
"""

from __future__ import annotations

import numba
import numpy as np
from numba.extending import register_jitable

__all__ = [
    "cell_list_pairs",
    "cell_list_search",
    "fractional2",
    "dot",
    "max_row_norm2",
    "max_displacement2",
]

_jit = numba.njit(cache=True, nogil=True)


@_jit
def fractional2(x, cell):
    """Fractional coordinates ``s`` with ``x = cell @ s`` (N, 2), by the explicit 2x2 inverse."""
    a, b, c, d = cell[0, 0], cell[0, 1], cell[1, 0], cell[1, 1]
    det = a * d - b * c
    s = np.empty_like(x)
    for k in range(x.shape[0]):
        s[k, 0] = (d * x[k, 0] - b * x[k, 1]) / det
        s[k, 1] = (a * x[k, 1] - c * x[k, 0]) / det
    return s


@_jit
def _bins(s, nb0, nb1):
    """Wrapped bin of every particle, the cell offsets ``floor(s)``, and the bins' contents (counting sort)."""
    n = s.shape[0]
    n0 = np.empty((n, 2), np.int64)
    b = np.empty(n, np.int64)
    for k in range(n):
        f0 = np.floor(s[k, 0])
        f1 = np.floor(s[k, 1])
        w0 = s[k, 0] - f0
        w1 = s[k, 1] - f1
        i0 = min(int(w0 * nb0), nb0 - 1)
        i1 = min(int(w1 * nb1), nb1 - 1)
        n0[k, 0] = int(f0)
        n0[k, 1] = int(f1)
        b[k] = i0 * nb1 + i1
    start = np.zeros(nb0 * nb1 + 1, np.int64)
    for k in range(n):
        start[b[k] + 1] += 1
    for m in range(nb0 * nb1):
        start[m + 1] += start[m]
    fill = start[:-1].copy()
    order = np.empty(n, np.int64)
    for k in range(n):  # ascending particle index within each bin
        order[fill[b[k]]] = k
        fill[b[k]] += 1
    return n0, b, start, order


@_jit
def _wrap(a, nb):
    """Bin index ``a`` wrapped into ``[0, nb)`` and the cell offset crossed (-1, 0 or 1)."""
    if a < 0:
        return a + nb, -1
    if a >= nb:
        return a - nb, 1
    return a, 0


@_jit
def _pairs_into(x, cell, radii, cutoff, skin, nb0, nb1, n0, b, start, order, out_i, out_j, out_s):
    """Fill the output arrays; returns the pair count, or -1 if they are too short."""
    n = x.shape[0]
    cut2 = cutoff * cutoff
    m = 0
    cap = out_i.shape[0]
    js = np.empty(64, np.int64)
    ss = np.empty((64, 2), np.int64)
    for i in range(n):
        bi0 = b[i] // nb1
        bi1 = b[i] - bi0 * nb1
        cnt = 0
        for da in range(-1, 2):
            a0, o0 = _wrap(bi0 + da, nb0)
            for db in range(-1, 2):
                a1, o1 = _wrap(bi1 + db, nb1)
                bb = a0 * nb1 + a1
                for q in range(start[bb], start[bb + 1]):
                    j = order[q]
                    if j <= i:
                        continue
                    # image of j in the wrapped frame shifted by the bin offset (o0, o1):
                    # d = (x_j - cell S) - x_i with S = n0_j - n0_i - o
                    S0 = n0[j, 0] - n0[i, 0] - o0
                    S1 = n0[j, 1] - n0[i, 1] - o1
                    d0 = (x[j, 0] - (S0 * cell[0, 0] + S1 * cell[0, 1])) - x[i, 0]
                    d1 = (x[j, 1] - (S0 * cell[1, 0] + S1 * cell[1, 1])) - x[i, 1]
                    r2 = d0 * d0 + d1 * d1
                    if r2 >= cut2:
                        continue
                    if skin >= 0.0:
                        lim = radii[i] + radii[j] + skin
                        if r2 >= lim * lim:
                            continue
                    if cnt == js.shape[0]:
                        js2 = np.empty(2 * cnt, np.int64)
                        ss2 = np.empty((2 * cnt, 2), np.int64)
                        js2[:cnt] = js
                        ss2[:cnt] = ss
                        js, ss = js2, ss2
                    js[cnt] = j
                    ss[cnt, 0] = S0
                    ss[cnt, 1] = S1
                    cnt += 1
        # sort this particle's partners by j (insertion sort: a handful each)
        for u in range(1, cnt):
            jv, s0, s1 = js[u], ss[u, 0], ss[u, 1]
            v = u - 1
            while v >= 0 and js[v] > jv:
                js[v + 1] = js[v]
                ss[v + 1, 0] = ss[v, 0]
                ss[v + 1, 1] = ss[v, 1]
                v -= 1
            js[v + 1] = jv
            ss[v + 1, 0] = s0
            ss[v + 1, 1] = s1
        if m + cnt > cap:
            return -1
        for u in range(cnt):
            out_i[m] = i
            out_j[m] = js[u]
            out_s[m, 0] = ss[u, 0]
            out_s[m, 1] = ss[u, 1]
            m += 1
    return m


def cell_list_pairs(x, cell, cutoff, radii=None, skin=-1.0):
    """Pairs closer than ``cutoff`` (and, with ``skin >= 0``, than ``R_i + R_j + skin``), periodic.

    Parameters
    ----------
    x : (N, 2) float
        Centres (any image).
    cell : (2, 2) float
        Cell matrix (columns = lattice vectors).
    cutoff : float
        Search radius (length); below half the smaller cell height.
    radii : (N,) float, optional
        Needed with ``skin >= 0``.
    skin : float
        Verlet skin (length); negative: no per-pair cut.

    Returns
    -------
    (i, j, shift) with ``i < j`` sorted by ``(i, j)`` and ``d = (x_j - cell @ shift) - x_i``; or
    None when the cell has fewer than 3 bins along a direction (the caller's KD-tree path takes it).
    """
    x = np.ascontiguousarray(x, dtype=float)
    cell = np.ascontiguousarray(cell, dtype=float)
    r = np.zeros(len(x)) if radii is None else np.ascontiguousarray(radii, dtype=float)
    i, j, shift, ok = _cell_list_jit(x, cell, float(cutoff), r, float(skin))
    return (i, j, shift) if ok else None


@register_jitable
def cell_list_search(x, cell, cutoff, radii, skin):
    """:func:`cell_list_pairs` in compiled code: ``(i, j, shift, ok)``, ``ok`` False (and no pairs)
    when the cell has fewer than 3 bins along a direction."""
    area = abs(cell[0, 0] * cell[1, 1] - cell[0, 1] * cell[1, 0])
    h0 = area / np.sqrt(cell[0, 1] * cell[0, 1] + cell[1, 1] * cell[1, 1])
    h1 = area / np.sqrt(cell[0, 0] * cell[0, 0] + cell[1, 0] * cell[1, 0])
    nb0, nb1 = int(h0 // cutoff), int(h1 // cutoff)
    if nb0 < 3 or nb1 < 3:
        return np.empty(0, np.int64), np.empty(0, np.int64), np.empty((0, 2), np.int64), False
    # bins no finer than ~2 particles each: more bins only add empty visits
    n = x.shape[0]
    target = max(int(np.sqrt(n / 2.0)), 3)
    nb0, nb1 = min(nb0, target), min(nb1, target)
    s = fractional2(x, cell)
    n0, b, start, order = _bins(s, nb0, nb1)
    cap = int(1.3 * np.pi * cutoff * cutoff * (n / area) * n / 2.0) + 16
    while True:
        out_i = np.empty(cap, np.int64)
        out_j = np.empty(cap, np.int64)
        out_s = np.empty((cap, 2), np.int64)
        m = _pairs_into(x, cell, radii, cutoff, skin, nb0, nb1, n0, b, start, order, out_i, out_j, out_s)
        if m >= 0:
            return out_i[:m].copy(), out_j[:m].copy(), out_s[:m].copy(), True
        cap *= 2


@_jit
def _cell_list_jit(x, cell, cutoff, radii, skin):
    return cell_list_search(x, cell, cutoff, radii, skin)


@_jit
def max_row_norm2(F):
    """``max_k |F_k|^2`` over the rows of an (N, 2) array (0 for none)."""
    m = 0.0
    for k in range(F.shape[0]):
        v = F[k, 0] * F[k, 0] + F[k, 1] * F[k, 1]
        if v > m:
            m = v
    return m


@_jit
def dot(a, b):
    """``sum a * b`` over flat arrays in a fixed order (no BLAS: the same bits on every machine).

    Eight partial sums over the residues of the index mod 8, combined pairwise:
    one running sum would wait on the adder's latency at every term.
    """
    n = a.shape[0]
    s0 = s1 = s2 = s3 = s4 = s5 = s6 = s7 = 0.0
    m = n - n % 8
    for k in range(0, m, 8):
        s0 += a[k] * b[k]
        s1 += a[k + 1] * b[k + 1]
        s2 += a[k + 2] * b[k + 2]
        s3 += a[k + 3] * b[k + 3]
        s4 += a[k + 4] * b[k + 4]
        s5 += a[k + 5] * b[k + 5]
        s6 += a[k + 6] * b[k + 6]
        s7 += a[k + 7] * b[k + 7]
    for k in range(m, n):
        s0 += a[k] * b[k]
    return ((s0 + s1) + (s2 + s3)) + ((s4 + s5) + (s6 + s7))


@_jit
def max_displacement2(x, x_ref, F00, F01, F10, F11):
    """``max_k |x_k - F x_ref,k|^2`` (the Verlet list's rebuild test), F a 2x2 affine map."""
    m = 0.0
    for k in range(x.shape[0]):
        u0 = x[k, 0] - (F00 * x_ref[k, 0] + F01 * x_ref[k, 1])
        u1 = x[k, 1] - (F10 * x_ref[k, 0] + F11 * x_ref[k, 1])
        v = u0 * u0 + u1 * u1
        if v > m:
            m = v
    return m

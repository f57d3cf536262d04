"""Periodic cells: lattice matrices, minimum images and neighbour search.

A cell is a 2x2 matrix whose *columns* are the lattice vectors ``a1, a2``; a
rectangular box ``(Lx, Ly)`` is ``diag(Lx, Ly)``. A pair ``(i, j)`` found by the
search carries an integer image shift ``S`` such that the minimum-image vector
from ``i`` to ``j`` is ``d = (x_j - cell @ S) - x_i``. Evaluating it in that
order keeps the subtraction exact in float64 when ``x_j`` and ``cell @ S`` are
of similar size (Sterbenz), so branch vectors carry round-off of order
``eps * |d|`` rather than ``eps * L`` — which is what lets large cells reach
force balance at the float64 floor of their stored centres
(:func:`granresp.core.contacts.balance_floor`).
(measured: validation/benchmarks/RESULTS.md, section 'Float64 force balance of jammed packings')
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from . import compiled as _compiled

__all__ = [
    "as_cell",
    "cell_heights",
    "centred_images",
    "fractional",
    "neighbour_pairs",
    "pair_vectors",
    "pair_vectors_dd",
    "two_sum",
    "two_square",
]


def as_cell(box) -> np.ndarray:
    """Return the 2x2 cell matrix (columns = lattice vectors) of a box.

    Parameters
    ----------
    box : array_like, shape (2,) or (2, 2)
        ``(Lx, Ly)`` of a rectangular cell, or the cell matrix itself.

    Returns
    -------
    (2, 2) float
        The cell matrix (a copy).
    """
    b = np.asarray(box, dtype=float)
    if b.shape == (2,):
        return np.diag(b)
    if b.shape == (2, 2):
        return b.copy()
    raise ValueError(f"box must have shape (2,) or (2, 2), got {b.shape}")


def cell_heights(cell: np.ndarray) -> np.ndarray:
    """Distances between opposite cell faces, ``(h1, h2)`` (length).

    ``h1`` is measured across the faces spanned by ``a2`` (along which the
    first fractional coordinate runs), ``h2`` likewise for ``a1``.

    Parameters
    ----------
    cell : (2, 2) float
        Cell matrix, columns = lattice vectors.

    Returns
    -------
    (2,) float
        ``(h1, h2)`` (length).
    """
    area = abs(np.linalg.det(cell))
    return np.array([area / np.linalg.norm(cell[:, 1]), area / np.linalg.norm(cell[:, 0])])


def fractional(positions: np.ndarray, cell: np.ndarray) -> np.ndarray:
    """Fractional coordinates ``s`` with ``x = cell @ s``.

    Parameters
    ----------
    positions : (N, 2) float
        Points (length).
    cell : (2, 2) float
        Cell matrix, columns = lattice vectors.

    Returns
    -------
    (N, 2) float
        ``s`` (not wrapped into the cell).
    """
    return np.linalg.solve(cell, positions.T).T


def centred_images(positions, cell) -> np.ndarray:
    """The images of the centres in the cell centred on the origin (shape (N, 2)).

    Stored coordinates carry round-off ``ulp(|x|)``: halving ``max |x|``
    halves the float64 floor of force balance. The shift by whole lattice
    vectors is exact when it moves a coordinate by less than its magnitude.

    Parameters
    ----------
    positions : (N, 2) float
        Centres (length), any image.
    cell : (2, 2) float
        Cell matrix, columns = lattice vectors.

    Returns
    -------
    (N, 2) float
        The centres shifted by whole lattice vectors to fractional coordinates in ``[-1/2, 1/2)``.
    """
    s = fractional(positions, cell)
    return positions - np.floor(s + 0.5) @ cell.T


def pair_vectors(positions, cell, i, j, shift) -> np.ndarray:
    """Minimum-image vectors ``d = (x_j - cell @ S) - x_i``.

    Parameters
    ----------
    positions : (N, 2) float
        Centres (length).
    cell : (2, 2) float
        Cell matrix, columns = lattice vectors.
    i, j : (M,) int
        Pair indices.
    shift : (M, 2) int
        Image shifts ``S`` of the pairs (module docstring).

    Returns
    -------
    (M, 2) float
        Branch vectors from ``i`` to ``j`` (length).
    """
    return (positions[j] - shift @ cell.T) - positions[i]


def two_sum(a, b):
    """Error-free sum: ``a + b == s + e`` exactly (Knuth), elementwise.

    Parameters
    ----------
    a, b : float or ndarray
        Summands (broadcast together).

    Returns
    -------
    s, e : float or ndarray
        The rounded sum and its exact rounding error.
    """
    s = a + b
    bb = s - a
    return s, (a - (s - bb)) + (b - bb)


def _split(a):
    c = 134217729.0 * a  # 2^27 + 1 (Dekker)
    hi = c - (c - a)
    return hi, a - hi


def two_product(a, b):
    """Error-free product: ``a * b == p + e`` exactly (Dekker), elementwise."""
    p = a * b
    ah, al = _split(a)
    bh, bl = _split(b)
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


def two_square(a):
    """Error-free square: ``a * a == p + e`` exactly, elementwise.

    Parameters
    ----------
    a : float or ndarray
        The number(s) to square.

    Returns
    -------
    p, e : float or ndarray
        The rounded square and its exact rounding error.
    """
    p = a * a
    ah, al = _split(a)
    return p, ((ah * ah - p) + 2.0 * ah * al) + al * al


def pair_vectors_dd(positions, cell, i, j, shift):
    """Minimum-image vectors as unevaluated sums ``d = hi + lo`` (double-double), shape (M, 2) each.

    ``x_j - x_i - cell @ S`` is summed with error-free transformations, so
    ``hi`` is the correctly rounded branch vector and ``hi + lo`` carries it
    to ~1e-32 relative: the float64 centres are taken as exact. Overlaps
    ``R_i + R_j - |d|`` computed from it keep their relative precision however
    small they are (see :func:`granresp.core.contacts.overlaps`).

    Parameters
    ----------
    positions : (N, 2) float
        Centres (length), taken as exact.
    cell : (2, 2) float
        Cell matrix, columns = lattice vectors.
    i, j : (M,) int
        Pair indices.
    shift : (M, 2) int
        Image shifts ``S`` of the pairs (module docstring).

    Returns
    -------
    hi, lo : (M, 2) float
        The branch vector ``hi`` (correctly rounded) and its remainder ``lo``.
    """
    x = np.asarray(positions, float)
    S = np.asarray(shift, float)
    hi, lo = two_sum(x[j], -x[i])
    for m in range(2):  # the two lattice vectors: products exact to 1e-32 via two_product
        p, e = two_product(-S[:, m : m + 1], cell[:, m][None, :])
        hi, e2 = two_sum(hi, p)
        lo = lo + (e + e2)
    return two_sum(hi, lo)


def neighbour_pairs(positions: np.ndarray, cell: np.ndarray, cutoff: float, *, compiled: bool = True):
    """All pairs of centres closer than ``cutoff`` under periodic boundaries.

    With ``compiled`` (default) a cell list in fractional coordinates
    (:func:`granresp.core.compiled.cell_list_pairs`) where the cell is at
    least 3 cutoffs high in both directions; otherwise, and as the reference,
    a KD-tree over the particles wrapped into the cell plus the ghost images
    that lie within ``cutoff`` of a face. Both take rectangular and sheared
    cells alike and return the same pairs in the same order. Memory and time
    are linear in N.

    Parameters
    ----------
    positions : (N, 2) float
        Centres (any image; they need not lie inside the cell).
    cell : (2, 2) float
        Cell matrix, columns = lattice vectors.
    cutoff : float
        Search radius (length). Must be below half the smaller cell height,
        so that every pair has a unique minimum image.
    compiled : bool
        Use the compiled cell list where the cell allows it (default); ``False``: the
        KD-tree reference.

    Returns
    -------
    i, j : (M,) int
        Pair indices with ``i < j``.
    shift : (M, 2) int
        Image shifts (see module docstring).
    """
    n = len(positions)
    if not np.all(np.isfinite(positions)):
        # a NaN centre would index outside the compiled cell list
        bad = int(np.flatnonzero(~np.all(np.isfinite(positions), axis=1))[0])
        raise ValueError(f"non-finite particle position: particle {bad} is at {np.asarray(positions)[bad].tolist()}")
    heights = cell_heights(cell)
    if not cutoff < 0.5 * heights.min():
        raise ValueError(
            f"cell too small for the neighbour search: cutoff {cutoff:.6g} must be below half "
            f"the smaller cell height {heights.min():.6g} (use more particles or a larger cell)"
        )
    if compiled:
        found = _compiled.cell_list_pairs(positions, cell, cutoff)
        if found is not None:
            return found
    s = fractional(positions, cell)
    n0 = np.floor(s)
    w = s - n0
    buf = cutoff / heights
    pts = [w]
    owner = [np.arange(n)]
    ghost_shift = [np.zeros((n, 2))]
    for m in ((-1, -1), (-1, 0), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 0), (1, 1)):
        wm = w + np.asarray(m, float)
        sel = np.all((wm > -buf) & (wm < 1.0 + buf), axis=1)
        if sel.any():
            pts.append(wm[sel])
            owner.append(np.flatnonzero(sel))
            ghost_shift.append(np.broadcast_to(np.asarray(m, float), (sel.sum(), 2)))
    pts = np.concatenate(pts) @ cell.T
    owner = np.concatenate(owner)
    ghost_shift = np.concatenate(ghost_shift)
    ab = cKDTree(pts).query_pairs(cutoff, output_type="ndarray")
    if len(ab) == 0:
        return np.zeros(0, int), np.zeros(0, int), np.zeros((0, 2), int)
    a, b = ab[:, 0], ab[:, 1]
    a, b = np.minimum(a, b), np.maximum(a, b)
    keep = a < n  # at least one original (originals come first)
    a, b = a[keep], b[keep]
    i, j = owner[a], owner[b]
    # position of image b relative to the original of j: x_j - cell @ S
    shift = (n0[j] - n0[i] - ghost_shift[b]).astype(np.int64)
    if np.any(i == j):
        raise ValueError("cell too small: a particle overlaps its own periodic image")
    flip = i > j
    i, j = np.where(flip, j, i), np.where(flip, i, j)
    shift[flip] *= -1
    # the same pair is found from both ends when both lie near a face: dedupe on
    # one int64 key per row: a 1-D sort, much faster than np.unique(axis=0)
    # (measured: validation/benchmarks/RESULTS.md, section 'Neighbour search: de-duplicating pairs')
    lo = shift.min(axis=0)
    span = shift.max(axis=0) - lo + 1
    key = ((i * n + j) * span[0] + (shift[:, 0] - lo[0])) * span[1] + (shift[:, 1] - lo[1])
    _, first = np.unique(key, return_index=True)
    return i[first], j[first], shift[first]

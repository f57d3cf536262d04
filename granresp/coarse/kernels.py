"""Coarse-graining kernels and the periodic source-to-point pair search.

A kernel is a radial function ``phi(x)`` (1/length^2) normalised so that
``∫_R² phi = 1`` *exactly* (analytically, including any truncation). Its
*width* ``w`` is the same for every kernel: the standard deviation of one
Cartesian component, ``<x_a^2> = w^2``, so fields made with different kernels
at the same ``w`` resolve the same scale.

- ``"gaussian"``: ``phi = exp(-|x|^2 / 2w^2) / (2 pi w^2 (1 - exp(-c^2/2)))``
  for ``|x| < c w`` and 0 beyond; ``c`` (``cutoff``, default 3 widths, as in
  MercuryCG) is settable. The truncation leaves a jump of ``exp(-c^2/2)`` of the
  peak value (1.1 % at c = 3, 1e-16 at c = 8.6); the renormalisation keeps the
  integral exactly one whatever ``c``.
- ``"lucy"``: ``phi = 5/(pi R^2) (1 + 3q)(1 - q)^3``, ``q = |x|/R < 1``
  (Lucy 1977), C² and compactly supported; ``R = sqrt(56/5) w ≈ 3.347 w``
  so that its component variance is ``w^2``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..core.cell import cell_heights, fractional

__all__ = ["Kernel", "make_kernel", "KERNELS", "periodic_pairs", "wrap_into_cell"]

KERNELS = ("gaussian", "lucy")
DEFAULT_GAUSSIAN_CUTOFF = 3.0
_LUCY_RATIO = float(np.sqrt(56.0 / 5.0))  # support radius / width


@dataclass(frozen=True)
class Kernel:
    """A normalised radial kernel.

    Attributes
    ----------
    name : {"gaussian", "lucy"}
    width : float
        Component standard deviation ``w`` (length).
    radius : float
        Support radius (length): ``c w`` (Gaussian) or ``sqrt(56/5) w`` (Lucy).
    norm : float
        Prefactor (1/length^2) making ``∫ phi = 1``.
    """

    name: str
    width: float
    radius: float
    norm: float

    def of_r2(self, r2: np.ndarray) -> np.ndarray:
        """``phi`` at squared distance ``r2`` (length^2); any shape, 0 outside the support.

        Parameters
        ----------
        r2 : array_like
            Squared distances (length^2), any shape.

        Returns
        -------
        ndarray
            ``phi`` (1/length^2), the shape of ``r2``.
        """
        r2 = np.asarray(r2, dtype=float)
        inside = r2 < self.radius**2
        if self.name == "gaussian":
            out = np.exp(r2 * (-0.5 / self.width**2))
        else:
            q = np.sqrt(r2) / self.radius
            out = (1.0 + 3.0 * q) * (1.0 - q) ** 3
        return np.where(inside, self.norm * out, 0.0)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """``phi(x)`` for vectors ``x`` of shape (..., 2); returns shape (...)."""
        x = np.asarray(x, dtype=float)
        return self.of_r2(np.einsum("...a,...a->...", x, x))


def make_kernel(kernel: str = "gaussian", width: float = 1.0, cutoff: float | None = None) -> Kernel:
    """Build a :class:`Kernel`; bad input raises ``ValueError`` naming the parameter.

    Parameters
    ----------
    kernel : {"gaussian", "lucy"}
    width : float
        Component standard deviation (length), > 0.
    cutoff : float, optional
        Gaussian truncation radius in widths (default 3, must be > 0).
        Not applicable to Lucy (its support is fixed by ``width``).

    Returns
    -------
    Kernel
        Normalised so that ``phi`` integrates to one.
    """
    if not isinstance(kernel, str) or kernel.lower() not in KERNELS:
        raise ValueError(f"kernel must be one of {KERNELS}, got {kernel!r}")
    kernel = kernel.lower()
    try:
        w = float(width)
    except (TypeError, ValueError):
        raise ValueError(f"width must be a positive number (length), got {width!r}") from None
    if not (np.isfinite(w) and w > 0):
        raise ValueError(f"width must be a positive finite length, got {width!r}")
    if kernel == "gaussian":
        c = DEFAULT_GAUSSIAN_CUTOFF if cutoff is None else cutoff
        try:
            c = float(c)
        except (TypeError, ValueError):
            raise ValueError(f"cutoff must be a positive number of widths, got {cutoff!r}") from None
        if not (np.isfinite(c) and c > 0):
            raise ValueError(f"cutoff must be a positive finite number of widths, got {cutoff!r}")
        norm = 1.0 / (2.0 * np.pi * w**2 * -np.expm1(-0.5 * c**2))
        return Kernel("gaussian", w, c * w, norm)
    if cutoff is not None:
        raise ValueError("cutoff applies to the Gaussian kernel only; the Lucy support is sqrt(56/5) * width")
    radius = _LUCY_RATIO * w
    return Kernel("lucy", w, radius, 5.0 / (np.pi * radius**2))


def wrap_into_cell(positions: np.ndarray, cell: np.ndarray) -> np.ndarray:
    """Fractional coordinates of ``positions`` wrapped into ``[0, 1)^2``.

    Parameters
    ----------
    positions : (N, 2) float
        Points (length), any image.
    cell : (2, 2) float
        Cell matrix, columns = lattice vectors.

    Returns
    -------
    (N, 2) float
        Fractional coordinates in ``[0, 1)``.
    """
    s = fractional(positions, cell) % 1.0
    s[s >= 1.0] = 0.0  # x % 1 rounds up to 1.0 for tiny negative x
    return s


def periodic_pairs(points: np.ndarray, sources: np.ndarray, cell: np.ndarray, radius: float, chunk: int = 4_000_000):
    """All (point, source image) pairs closer than ``radius``, periodic in ``cell``.

    Field points are wrapped into the cell; sources are wrapped too and
    replicated as ghost images that lie within ``radius`` of the cell, for as
    many image shells as ``radius`` needs (so kernels wider than the cell are
    handled). A KD-tree over the points finds the pairs; time and memory are
    linear in (points + sources) at fixed density.

    Parameters
    ----------
    points : (P0, 2) float
        Field points (length).
    sources : (S, 2) float
        Source positions (length), e.g. particle centres.
    cell : (2, 2) float
        Cell matrix, columns = lattice vectors.
    radius : float
        Pair cutoff (length), e.g. the kernel's support radius.
    chunk : int
        Unused here (the signature matches :func:`grid_pairs`, which processes
        sources in chunks of about ``chunk`` candidates).

    Returns
    -------
    p : (P,) int
        Point index.
    s : (P,) int
        Source index (the original, not the ghost).
    delta : (P, 2) float
        ``x_p - y_s`` to the image of source ``s`` concerned (length).
    """
    h = cell_heights(cell)
    buf = radius / h
    kmax = np.ceil(buf).astype(int)
    ws = wrap_into_cell(sources, cell)
    m1, m2 = np.meshgrid(np.arange(-kmax[0], kmax[0] + 1), np.arange(-kmax[1], kmax[1] + 1), indexing="ij")
    shifts = np.column_stack([m1.ravel(), m2.ravel()]).astype(float)
    # ghosts (nshift, S, 2): keep those whose fractional coordinates are within buf of [0,1]
    g = ws[None, :, :] + shifts[:, None, :]
    keep = np.all((g > -buf) & (g < 1.0 + buf), axis=2)
    gs, gi = np.nonzero(keep)
    ghost = g[gs, gi] @ cell.T
    xp = wrap_into_cell(points, cell) @ cell.T
    tree_p = cKDTree(xp)
    tree_g = cKDTree(ghost)
    res = tree_g.sparse_distance_matrix(tree_p, radius, output_type="ndarray")
    gidx = res["i"].astype(np.int64)
    pidx = res["j"].astype(np.int64)
    delta = xp[pidx] - ghost[gidx]
    return pidx, gi[gidx], delta


def grid_pairs(nx: int, ny: int, sources: np.ndarray, cell: np.ndarray, radius: float, chunk: int = 4_000_000):
    """As :func:`periodic_pairs`, for the regular grid of ``coarse_grain(grid=(nx, ny))``.

    The grid (points at fractional ``((ix+½)/nx, (iy+½)/ny)``, flattened row-major
    from shape ``(ny, nx)``) is its own spatial index: each source's candidates are
    a fixed stencil of grid indices around it (the fractional bounding box of its
    disk, ``radius / cell height`` wide), so no tree is needed. Unwrapped stencil
    indices are distinct images, so kernels wider than the cell are handled.
    Sources are processed in chunks of about ``chunk`` candidates (bounded memory).
    """
    h = cell_heights(cell)
    b = radius / h
    n = np.array([nx, ny])
    s = wrap_into_cell(sources, cell)
    kx, ky = np.ceil(2 * b * n).astype(int) + 2
    ox, oy = np.meshgrid(np.arange(kx), np.arange(ky), indexing="ij")
    ox, oy = ox.ravel(), oy.ravel()
    base = np.floor((s - b) * n - 0.5).astype(np.int64)  # (S, 2)
    step = max(1, chunk // (kx * ky))
    r2 = radius * radius
    ps, ss, ds = [], [], []
    for lo in range(0, len(s), step):  # chunks of sources: bounded temporaries
        sl = slice(lo, lo + step)
        ix = base[sl, 0, None] + ox[None, :]
        iy = base[sl, 1, None] + oy[None, :]
        f1 = (ix + 0.5) / nx - s[sl, 0, None]
        f2 = (iy + 0.5) / ny - s[sl, 1, None]
        dx = cell[0, 0] * f1 + cell[0, 1] * f2
        dy = cell[1, 0] * f1 + cell[1, 1] * f2
        keep = dx * dx + dy * dy < r2
        src, _ = np.nonzero(keep)
        ps.append((iy[keep] % ny) * nx + ix[keep] % nx)
        ss.append(src + lo)
        ds.append(np.column_stack([dx[keep], dy[keep]]))
    if not ps:
        return np.zeros(0, np.int64), np.zeros(0, np.int64), np.zeros((0, 2))
    return np.concatenate(ps), np.concatenate(ss), np.concatenate(ds)

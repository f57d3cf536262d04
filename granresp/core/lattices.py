"""Crystals with exact answers: the triangular lattice in a commensurate periodic cell.

A triangular crystal is force-balanced by symmetry, has no rattlers and
analytic moduli, which makes it the exact check of the Hessian, the moduli,
the coarse-graining and the fits. Rows alternate (``ny`` even) so that the
rectangular cell ``(nx a, ny a sqrt(3)/2)`` is commensurate.
"""

from __future__ import annotations

import numpy as np

from ..laws.overlap import Overlap
from .packing import Packing

__all__ = ["triangular_crystal"]


def triangular_crystal(
    nx: int = 6,
    ny: int | None = None,
    a: float = 0.98,
    radius: float = 0.5,
    law: str = Overlap.name,
    alpha: float | None = 2.0,
    epsilon: float = 1.0,
    jitter: float = 0.0,
    seed: int = 0,
    metadata: dict | None = None,
) -> Packing:
    """Triangular crystal of ``nx x ny`` equal disks with lattice spacing ``a`` (length).

    Parameters
    ----------
    nx, ny : int
        Disks per row and number of rows (``ny`` defaults to ``nx``; it must be even).
    a : float
        Lattice spacing; ``a < 2 radius`` gives every disk six contacts of overlap ``2 radius - a``.
    radius, law, alpha, epsilon
        As :class:`~granresp.core.packing.Packing` (``alpha=None``: the law's default).
    jitter : float
        Standard deviation of a Gaussian displacement of every centre (length; 0: the perfect crystal).
    seed : int
        Seed of the jitter.
    metadata : dict, optional
        Stored with the packing (default ``{"protocol": "triangular crystal"}``).

    Returns
    -------
    Packing
        ``nx * ny`` disks in a rectangular cell ``(nx a, ny a sqrt(3)/2)``.
    """
    ny = nx if ny is None else ny
    if nx < 1 or ny < 2 or ny % 2:
        raise ValueError(f"crystal rows alternate: need nx >= 1 and an even ny >= 2, got nx={nx}, ny={ny}")
    ix, iy = np.meshgrid(np.arange(nx), np.arange(ny))
    x = a * (ix + 0.5 * (iy % 2)) + 0.25 * a
    y = a * np.sqrt(3) / 2 * iy + 0.1 * a
    pos = np.column_stack([x.ravel(), y.ravel()])
    if jitter:
        pos = pos + jitter * np.random.default_rng(seed).standard_normal(pos.shape)
    return Packing(
        positions=pos,
        radii=np.full(len(pos), radius),
        box=(nx * a, ny * a * np.sqrt(3) / 2),
        law=law,
        alpha=alpha,
        epsilon=epsilon,
        metadata={"protocol": "triangular crystal"} if metadata is None else metadata,
    )

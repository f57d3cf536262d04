"""Argument validation shared by the public functions.

Every check raises :class:`ValueError` whose message starts with the name
of the offending parameter, so callers (and tests) can tell what was wrong.
"""

from __future__ import annotations

import numbers

import numpy as np


def positive(name: str, value) -> float:
    """Return ``value`` as a float, or raise unless it is finite and > 0."""
    x = real(name, value)
    if not x > 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return x


def real(name: str, value) -> float:
    """Return ``value`` as a finite float (bools and strings are refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    x = float(value)
    if not np.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def moduli(K, G) -> tuple[float, float]:
    """Validate the 2D bulk and shear moduli (both strictly positive)."""
    return positive("K", K), positive("G", G)


def vector2(name: str, value) -> np.ndarray:
    """Return ``value`` as a finite float array of shape (2,)."""
    try:
        v = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a 2-vector of real numbers, got {value!r}") from None
    if v.shape != (2,):
        raise ValueError(f"{name} must be a 2-vector, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return v


def points(name: str, value) -> np.ndarray:
    """Return ``value`` as a finite float array of shape (M, 2)."""
    try:
        p = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be an (M, 2) array of coordinates") from None
    if p.ndim == 1 and p.shape == (2,):
        p = p[None, :]
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"{name} must have shape (M, 2), got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError(f"{name} must be finite")
    return p


def order(value) -> int:
    """Polynomial order of the Lagrange elements: 1 or 2."""
    if isinstance(value, (bool, np.bool_)) or value not in (1, 2):
        raise ValueError(f"order must be 1 or 2, got {value!r}")
    return int(value)


def count(name: str, value) -> int:
    """A non-negative integer (bools and floats are refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, np.integer)) or value < 0:
        raise ValueError(f"{name} must be a non-negative integer, got {value!r}")
    return int(value)


def solver(value) -> str:
    """Linear solver name: 'auto', 'direct' or 'amg'."""
    if not isinstance(value, str) or value not in ("auto", "direct", "amg"):
        raise ValueError(f"solver must be 'auto', 'direct' or 'amg', got {value!r}")
    return value

"""Argument checks shared by the public functions.

Every check raises an exception whose message starts with the name of the
offending argument (``ValueError`` for a bad value, ``TypeError`` for an
object of the wrong kind), so that a user — and the CLI, which turns
``ValueError`` into exit code 2 — learns what was wrong before any work starts.
"""

from __future__ import annotations

import numbers

import numpy as np

from .packing import Packing

SOLVERS = ("auto", "direct", "amg")


def packing(obj, name: str = "packing"):
    """``obj`` itself if it is a :class:`granresp.Packing`, else ``TypeError``."""

    if not isinstance(obj, Packing):
        hint = " (load a file with granresp.Packing.load(path))" if isinstance(obj, (str, bytes)) else ""
        raise TypeError(f"{name} must be a granresp.Packing, got {type(obj).__name__}{hint}")
    return obj


def real(name: str, value) -> float:
    """``value`` as a finite float; bools, strings and None are refused."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Real, np.floating, np.integer)):
        raise ValueError(f"{name} must be a real number, got {value!r}")
    x = float(value)
    if not np.isfinite(x):
        raise ValueError(f"{name} must be finite, got {value!r}")
    return x


def positive(name: str, value) -> float:
    """``value`` as a finite float > 0."""
    x = real(name, value)
    if not x > 0.0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    return x


def integer(name: str, value, minimum: int) -> int:
    """``value`` as a Python int ``>= minimum`` (integral types only: 1.5, True and "3" are refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, np.integer)) or value < minimum:
        raise ValueError(f"{name} must be an integer >= {minimum}, got {value!r}")
    return int(value)


def index(name: str, value) -> int:
    """``value`` as a non-negative Python int (integral types only: 1.5 and True are refused)."""
    if isinstance(value, (bool, np.bool_)) or not isinstance(value, (numbers.Integral, np.integer)):
        raise ValueError(f"{name} must be an integer particle index, got {value!r}")
    i = int(value)
    if i < 0:
        raise ValueError(f"{name} must be >= 0, got {i}")
    return i


def tolerance(tol) -> float:
    """A relative solver tolerance: finite, in (0, 1)."""
    t = real("tol", tol)
    if not 0.0 < t < 1.0:
        raise ValueError(f"tol must be a relative residual in (0, 1), got {tol!r}")
    return t


def solver_name(solver) -> str:
    """One of :data:`SOLVERS`."""
    if not isinstance(solver, str) or solver not in SOLVERS:
        raise ValueError(f"solver must be one of {', '.join(map(repr, SOLVERS))}, got {solver!r}")
    return solver

"""The one way granresp writes JSON: strict (no NaN, no infinity), numpy-aware.

``NaN`` and ``Infinity`` are not JSON (RFC 8259); Python's :mod:`json` writes them by
default, and a reader in another language then fails, or silently takes the number
for a value. Every JSON file or printout of granresp goes through :func:`dumps` (or
:func:`write`), which refuse a non-finite number with a :class:`NonFiniteJSONError`
naming where it is (``values.packings.p=1e-02/s0.moduli.K``). A value known to be
undefined is written as :func:`undefined` (``null`` plus its reason) before that.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .errors import GranrespError
from .files import atomic_write_text

__all__ = ["NonFiniteJSONError", "dumps", "write", "undefined", "finite_or_none", "nulled"]

#: why a scalar of a packing's summary (``Packing.summary``, the contacts stage) is not finite
SUMMARY_REASONS = {
    "relative_residual": "no contacts: the mean contact force is 0, so there is no relative residual",
}


class NonFiniteJSONError(GranrespError, ValueError):
    """A NaN or infinity was about to be written as JSON (which has no such numbers)."""


def _default(o):
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, Path):
        return str(o)
    if isinstance(o, tuple):
        return list(o)
    return str(o)


def _where(obj, path="") -> str | None:
    """The key path of the first non-finite number in ``obj`` (None: every number is finite)."""
    if isinstance(obj, (float, np.floating)):
        return None if math.isfinite(float(obj)) else (path or "<top level>")
    if isinstance(obj, np.ndarray):
        if obj.dtype.kind in "fc" and not np.all(np.isfinite(obj)):
            return f"{path}[{int(np.flatnonzero(~np.isfinite(obj.ravel()))[0])}]"
        return None
    if isinstance(obj, dict):
        items = obj.items()
    elif isinstance(obj, (list, tuple)):
        items = enumerate(obj)
    else:
        return None
    for k, v in items:
        sub = f"{path}[{k}]" if isinstance(k, int) else (f"{path}.{k}" if path else str(k))
        w = _where(v, sub)
        if w is not None:
            return w
    return None


def dumps(obj, indent=1, **kw) -> str:
    """``json.dumps`` with ``allow_nan=False``: numpy scalars and arrays, paths and tuples converted.

    Raises
    ------
    NonFiniteJSONError
        ``obj`` holds a NaN or an infinity (the message names its key path): convert a known-undefined
        value with :func:`undefined` first.
    """
    kw.setdefault("default", _default)
    try:
        return json.dumps(obj, indent=indent, allow_nan=False, **kw)
    except ValueError as exc:
        if "JSON compliant" not in str(exc):
            raise
        where = _where(obj)
        raise NonFiniteJSONError(
            f"refusing to write a non-finite number as JSON at {where or 'an unknown key'} (JSON has no NaN or "
            "infinity; an undefined value is written as null with its reason)"
        ) from None


def write(path, obj, indent=1, **kw) -> None:
    """Write ``obj`` as strict JSON (:func:`dumps`) to ``path`` atomically (:mod:`granresp.core.files`)."""
    atomic_write_text(path, dumps(obj, indent=indent, **kw) + "\n")


def undefined(reason: str) -> dict:
    """The JSON form of a value that does not exist: ``{"value": null, "reason": reason}``."""
    return {"value": None, "reason": str(reason)}


def finite_or_none(x):
    """``float(x)`` if it is a finite number, else ``None`` (the caller records why)."""
    try:
        v = float(x)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None


def nulled(d: dict, reasons=None) -> dict:
    """``d`` with each non-finite scalar value ``None`` and a ``<key>_reason`` beside it.

    ``reasons``: key -> reason (default :data:`SUMMARY_REASONS`); other keys get "not a finite number".
    """
    reasons = SUMMARY_REASONS if reasons is None else reasons
    out = {}
    for k, v in d.items():
        if isinstance(v, (float, np.floating)) and not math.isfinite(float(v)):
            out[k], out[f"{k}_reason"] = None, reasons.get(k, "not a finite number")
        else:
            out[k] = v
    return out

"""One-line ``repr`` of result objects: a few scalars, never an array (``print(pk)`` stays short)."""

from __future__ import annotations

import numpy as np

__all__ = ["one_line"]


def one_line(name: str, **fields) -> str:
    """``Name(key=value, ...)`` on one line.

    Floats are shown to 4 significant digits; a ``(value, unit)`` pair as ``value unit``;
    anything else by its ``repr``. Fields given as ``None`` are left out.
    """
    parts = []
    for key, value in fields.items():
        if value is None:
            continue
        unit = None
        if isinstance(value, tuple) and len(value) == 2 and isinstance(value[1], str):
            value, unit = value
        if isinstance(value, float | np.floating):
            text = f"{float(value):.4g}"
        elif isinstance(value, np.integer):
            text = str(int(value))
        else:
            text = repr(value)
        parts.append(f"{key}={text}" + (f" {unit}" if unit else ""))
    return f"{name}({', '.join(parts)})"

"""Jammed packings at a target pressure: the protocol and its minimisers.

:func:`jam`, :func:`jam_series` and :func:`decompress` compress random
configurations to a target pressure at fixed or relaxing cell and balance
them to the float64 floor with FIRE, L-BFGS and a bordered Newton method
(:mod:`.fire`, :mod:`.lbfgs`, :mod:`.newton`; the state they share in :mod:`.state`).
"""

from .fire import fire
from .lbfgs import lbfgs
from .newton import escape_saddle, free_rattlers, newton, polish
from .protocol import (
    BOX_MODES,
    MINIMIZERS,
    decompress,
    jam,
    jam_series,
    ladder,
    make_radii,
    relax,
)
from .state import EnthalpyState, NewtonResult, RelaxResult

__all__ = [
    "jam",
    "jam_series",
    "decompress",
    "ladder",
    "make_radii",
    "relax",
    "BOX_MODES",
    "MINIMIZERS",
    "EnthalpyState",
    "RelaxResult",
    "NewtonResult",
    "fire",
    "lbfgs",
    "newton",
    "polish",
    "free_rattlers",
    "escape_saddle",
]

"""Contact laws: one module per law, and the registry every other layer reads.

Each module of this package that defines a :class:`~granresp.laws.base.Law` subclass with
a ``name`` is a law; :data:`LAWS` finds them all at import (``pkgutil``), so a new law is
one new file: its formulas once (:mod:`granresp.laws.kernels`), its parameters, its units
and its labels. Files (``.npz``, the LAMMPS header), scenes, the command line, the planner's
keys, reports and :mod:`granresp.conventions` read :data:`LAWS`; nothing else names a law.

>>> from granresp.laws import make_law
>>> make_law("hertz").force(1e-3, 0.5, 0.5)          # doctest: +SKIP
"""

from __future__ import annotations

import importlib
import pkgutil

from .base import Law, Parameter

__all__ = [
    "LAWS",
    "PARAMETER_NAMES",
    "DEFAULT",
    "FILE_DEFAULT",
    "Law",
    "Parameter",
    "make_law",
    "law_names",
    "law_help",
]

#: the law of :func:`granresp.jam` and of scenes that name none: the paper's
DEFAULT = "hertz"
#: the law of an ``.npz`` packing file without the ``law`` key: the format's documented default
FILE_DEFAULT = "ohern"
# keys of the packing file a parameter may not take
_RESERVED = {"positions", "radii", "box", "law", "metadata", "law_params"}


def _discover() -> dict:
    found = {}
    for info in sorted(pkgutil.iter_modules(__path__), key=lambda m: m.name):
        mod = importlib.import_module(f"{__name__}.{info.name}")
        for obj in vars(mod).values():
            if isinstance(obj, type) and issubclass(obj, Law) and obj.name and obj.__module__ == mod.__name__:
                if obj.name in found:
                    raise RuntimeError(f"two contact laws named {obj.name!r}: {found[obj.name]} and {obj}")
                if _RESERVED & set(obj.parameter_names()):
                    raise RuntimeError(
                        f"law {obj.name!r}: parameter names {_RESERVED & set(obj.parameter_names())} are reserved"
                    )
                found[obj.name] = obj
    return found


#: law name -> its class (a frozen dataclass whose fields are its parameters)
LAWS: dict = _discover()
#: every parameter name of every law, sorted (scene keys, planner keys)
PARAMETER_NAMES: tuple = tuple(sorted({p.name for cls in LAWS.values() for p in cls.parameters}))


def law_names() -> list:
    """The registered law names, sorted.

    Returns
    -------
    list of str
        The keys of :data:`LAWS`, sorted.
    """
    return sorted(LAWS)


def law_help() -> str:
    """One line per law (name, formula, parameters with their defaults): for help texts.

    Returns
    -------
    str
        The lines joined by ``"; "``.
    """
    rows = []
    for name in law_names():
        cls = LAWS[name]
        ps = ", ".join(f"{p.name}={p.default:g}" for p in cls.parameters)
        rows.append(f"{name}: {cls.summary} ({ps})")
    return "; ".join(rows)


def make_law(name, alpha=None, epsilon=None, **params):
    """Build a contact law by name with its parameters (each law's defaults for those not given).

    ``alpha`` and ``epsilon`` may be given positionally (the power laws' two parameters);
    ``None`` means the default. A parameter the law does not have is refused, naming the
    law's parameters.

    Parameters
    ----------
    name : str or Law
        A key of :data:`LAWS`; a law object is returned as it is.
    alpha, epsilon : float, optional
        The power laws' exponent and energy scale.
    **params
        The law's other parameters by name (``beta=2.0``).

    Returns
    -------
    Law
        The law object (a frozen dataclass of its parameters).

    Raises
    ------
    ValueError
        An unknown law, or a parameter the law does not have or out of its range.
    """
    if isinstance(name, Law):
        return name
    try:
        cls = LAWS[name]
    except (KeyError, TypeError):
        raise ValueError(f"unknown contact law {name!r}; known laws: {law_names()}") from None
    given = dict(params)
    if alpha is not None:
        given["alpha"] = alpha
    if epsilon is not None:
        given["epsilon"] = epsilon
    given = {k: v for k, v in given.items() if v is not None}
    unknown = sorted(set(given) - set(cls.parameter_names()))
    if unknown:
        has = ", ".join(cls.parameter_names()) or "none"
        raise ValueError(
            f"contact law {name!r} has no parameter {', '.join(map(repr, unknown))} (its parameters: {has})"
        )
    return cls(**given)

"""Optional dependencies of the file formats, imported when a file needs them.

A format whose library is not a core dependency (GSD's ``gsd``, ASE's ``ase``) imports it here,
by name at call time, through :func:`require`: granresp works without it, and a user who reads or
writes such a file without it gets an ``ImportError`` naming the extra that installs it
(``pip install "granresp[io]"``). Imported by name, not by an ``import`` statement, on purpose:
the code fingerprint (:mod:`granresp.workflow.fingerprint`) puts the version of every library a
computation's modules import in its cache key, and a library that only moves a file's bytes must
not make the keys of every cached packing depend on whether it is installed (a packing read from a
file is keyed by the file's content).
"""

from __future__ import annotations

import importlib

__all__ = ["require"]


def require(module: str, what: str):
    """The module ``module`` (e.g. ``"gsd.hoomd"``), or an ``ImportError`` naming the ``io`` extra.

    Parameters
    ----------
    module : str
        The dotted module name.
    what : str
        What needs it, for the message (``"reading GSD files"``).

    Returns
    -------
    module
        The imported module.

    Raises
    ------
    ImportError
        ``module`` is not installed: the message names it, ``what`` and ``pip install "granresp[io]"``.
    """
    try:
        return importlib.import_module(module)
    except ImportError as exc:
        top = module.split(".")[0]
        raise ImportError(
            f'{what} needs the {top!r} package, which is not installed: pip install "granresp[io]" '
            f"(or pip install {top}); {exc}"
        ) from None

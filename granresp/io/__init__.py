"""Packing file formats, one module each, dispatched by file-name suffix.

``npz``          granresp's own archive, ``.npz`` (:mod:`.npz`; the default format)
``lammps-data``  LAMMPS data files, ``.data`` / ``.lmp`` (:mod:`.lammps`, which reads dumps too)
``lammps-dump``  LAMMPS text dumps, ``.dump`` / ``.lammpstrj``, with a response's columns (:mod:`.lammps_dump`)
``extxyz``       extended XYZ (ASE, OVITO), ``.extxyz`` / ``.xyz``, and ASE ``Atoms`` (:mod:`.extxyz`)
``gsd``          GSD files in HOOMD-blue's schema (freud, OVITO), ``.gsd`` (:mod:`.gsd`; needs ``gsd``)

Each module registers its format in :mod:`granresp.core.formats` when imported (its suffixes,
reader and writer); :meth:`granresp.Packing.load` and :meth:`granresp.Packing.save` dispatch
through that registry, so core never imports io. ``granresp/__init__.py`` imports this package,
so the registry is filled whenever granresp is. A new format is one module here, imported
below, plus its tests. io sits above core and laws and below linalg (``[tool.importlinter]``):
it never imports :mod:`granresp.response` (a response is read for its attributes only).
"""

from . import extxyz, gsd, lammps, lammps_dump, npz
from .extxyz import *  # noqa: F403
from .gsd import *  # noqa: F403
from .lammps import *  # noqa: F403
from .lammps_dump import *  # noqa: F403
from .npz import *  # noqa: F403

__all__ = [*npz.__all__, *lammps.__all__, *lammps_dump.__all__, *extxyz.__all__, *gsd.__all__]

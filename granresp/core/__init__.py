"""Core data model: the periodic cell, contact laws, contacts, rattlers and the :class:`Packing`.

Everything here is a pure function of positions, radii, cell and law; the
other layers build on it and it imports none of them. Conventions (signs,
units, the ``.npz`` file format) are in :mod:`granresp.conventions`.
"""

from .cell import (
    as_cell,
    cell_heights,
    centred_images,
    fractional,
    neighbour_pairs,
    pair_vectors,
    pair_vectors_dd,
    two_square,
    two_sum,
)
from .contacts import (
    Contacts,
    balance_floor,
    contacts_from_pairs,
    find_contacts,
    overlaps,
    residual_forces,
    virial_stress,
)
from .errors import (
    ConvergenceError,
    GranrespError,
    JammingError,
    RunInterruptedError,
    UnstablePackingError,
)
from .laws import LAWS, Hertz, OHern, Overlap, make_law
from .packing import Packing
from .rattlers import find_rattlers

__all__ = [
    "as_cell",
    "cell_heights",
    "centred_images",
    "fractional",
    "neighbour_pairs",
    "pair_vectors",
    "pair_vectors_dd",
    "two_sum",
    "two_square",
    "OHern",
    "Overlap",
    "Hertz",
    "LAWS",
    "make_law",
    "Contacts",
    "find_contacts",
    "contacts_from_pairs",
    "residual_forces",
    "virial_stress",
    "balance_floor",
    "overlaps",
    "find_rattlers",
    "Packing",
    "GranrespError",
    "JammingError",
    "ConvergenceError",
    "UnstablePackingError",
    "RunInterruptedError",
]

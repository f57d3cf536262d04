"""granresp: linear response of jammed packings of frictionless soft disks."""

from .errors import ConvergenceError, GranrespError, JammingError, UnstablePackingError
from .jamming import jam, jam_series
from .packing import Packing

__version__ = "0.1.0"
__all__ = ["Packing", "jam", "jam_series", "GranrespError", "JammingError", "ConvergenceError",
           "UnstablePackingError"]

"""granresp: linear response of jammed packings of frictionless soft disks."""

from .coarse import Fields, coarse_grain, ensemble_average, fields_around
from .errors import ConvergenceError, GranrespError, JammingError, UnstablePackingError
from .fit import PointFit, fit_moduli
from .inflation_fit import InflationFit, fit_inflation
from .jamming import decompress, jam, jam_series
from .loads import Compression, PureShear, SimpleShear
from .local import Inflation, PointForce
from .moduli import ElasticModuli, elastic_moduli
from .response import Response, respond
from .solvers import SolverInfo
from .conditioning import ShearUnstableWarning, StabilityReport, stability
from .packing import Packing
from .validate import run_validation

__version__ = "0.1.0"
__all__ = ["Packing", "jam", "jam_series", "decompress", "elastic_moduli", "ElasticModuli", "respond", "Response",
           "Compression", "PureShear", "SimpleShear", "PointForce", "Inflation", "SolverInfo", "Fields", "fit_moduli", "PointFit", "fit_inflation", "InflationFit",
           "coarse_grain", "fields_around", "ensemble_average", "GranrespError", "JammingError", "ConvergenceError",
           "UnstablePackingError", "run_validation"]
__all__ += ["stability", "StabilityReport", "ShearUnstableWarning"]

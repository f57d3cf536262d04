"""granresp: linear response of jammed packings of frictionless soft disks.

The names below are the public API; the subpackages, one per layer, hold the
rest (imports point one way, top to bottom):

``core``      cell, contact laws, contacts, rattlers, :class:`Packing` and the registry of its file formats
``io``        the file formats (``.npz``, LAMMPS, extended XYZ, GSD), chosen by suffix by :meth:`Packing.load`
``linalg``    dynamical matrix, linear systems, direct and AMG solvers, conditioning
``jamming``   :func:`jam`, :func:`jam_series`, :func:`decompress` and their minimisers
``response``  boundaries, loads (one module each), :func:`respond`, :func:`elastic_moduli`, rings, bond correlations
``coarse``    coarse-grained fields (:func:`coarse_grain`)
``fit``       K and G fitted to the continuum twin (:func:`fit_moduli`, :func:`fit_inflation`)
``plot``      figures (take an ``ax`` or return a figure; never choose a backend)
``workflow``  scenes, planner, stages, runner, cache, scene report, demo
``validate``  the validation report (:func:`granresp.validate.run_validation`)

Conventions (signs, units, strain basis, the file format) are in
:mod:`granresp.conventions`.
"""

# first: the file formats register themselves (granresp.core.formats) for Packing.load / save
from . import io  # noqa: F401
from .coarse import Fields, coarse_grain, ensemble_average, fields_around
from .core import (
    ConvergenceError,
    GranrespError,
    JammingError,
    Packing,
    UnstablePackingError,
)
from .core.version import __version__
from .fit import InflationFit, PointFit, fit_inflation, fit_moduli
from .jamming import decompress, jam, jam_series
from .linalg import ShearUnstableWarning, SolverInfo, StabilityReport, density_of_states, omega_star, stability
from .response import (
    BondCorrelation,
    Clamped,
    Compression,
    Dipole,
    ElasticModuli,
    Inflation,
    Periodic,
    PointForce,
    PureShear,
    Response,
    SimpleShear,
    SoundSpeeds,
    WaveForce,
    bond_correlation,
    bulk_lengths,
    crossover_wavelength,
    dipole_ensemble,
    elastic_moduli,
    mean_correlation,
    peak_length,
    respond,
    sound_speeds,
    wave_compliance,
)

__all__ = [
    "__version__",
    # packings
    "Packing",
    "jam",
    "jam_series",
    "decompress",
    # response
    "elastic_moduli",
    "ElasticModuli",
    "respond",
    "Response",
    "Compression",
    "PureShear",
    "SimpleShear",
    "PointForce",
    "Inflation",
    "Dipole",
    "Clamped",
    "Periodic",
    "WaveForce",
    "wave_compliance",
    "crossover_wavelength",
    "dipole_ensemble",
    "bond_correlation",
    "BondCorrelation",
    "mean_correlation",
    "peak_length",
    "SolverInfo",
    "stability",
    "StabilityReport",
    "density_of_states",
    "omega_star",
    "sound_speeds",
    "SoundSpeeds",
    "bulk_lengths",
    "ShearUnstableWarning",
    # fields and fits
    "coarse_grain",
    "fields_around",
    "ensemble_average",
    "Fields",
    "fit_moduli",
    "PointFit",
    "fit_inflation",
    "InflationFit",
    # errors
    "GranrespError",
    "JammingError",
    "ConvergenceError",
    "UnstablePackingError",
]

"""Quasistatic linear response: loads, :func:`respond`, elastic moduli and ring statistics.

Global strain loads (:class:`Compression`, :class:`PureShear`,
:class:`SimpleShear`) and local loads (:class:`PointForce`,
:class:`Inflation`, clamped or periodic), the per-contact response
(:class:`Response`), the elastic tensor (:func:`elastic_moduli`) and the
statistics of the inflation response over rings (:mod:`.rings`).
"""

from .loads import Compression, PureShear, SimpleShear, StrainLoad
from .local import Inflation, PointForce, clamp_mask, default_particle, distances_from
from .moduli import (
    ElasticModuli,
    elastic_moduli,
    strain_stability,
    stress_strain_tensor,
    tensor_from_voigt,
)
from .quasistatic import Response, contact_response, respond, strain_vector
from .rings import (
    RingStats,
    combine,
    contact_radial,
    crossover_length,
    fit_amplitude,
    plateau,
    ring_stats,
    scaling_exponent,
)

__all__ = [
    "StrainLoad",
    "Compression",
    "PureShear",
    "SimpleShear",
    "Response",
    "respond",
    "strain_vector",
    "contact_response",
    "PointForce",
    "Inflation",
    "default_particle",
    "distances_from",
    "clamp_mask",
    "ElasticModuli",
    "elastic_moduli",
    "tensor_from_voigt",
    "stress_strain_tensor",
    "strain_stability",
    "RingStats",
    "ring_stats",
    "contact_radial",
    "combine",
    "fit_amplitude",
    "plateau",
    "crossover_length",
    "scaling_exponent",
]

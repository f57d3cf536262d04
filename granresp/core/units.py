"""The one unit system of a packing: length, force, stress (= modulus = pressure) and displacement.

Every number granresp shows a user — :attr:`Packing.reduced_pressure`, the moduli of
:func:`granresp.elastic_moduli`, :func:`granresp.fit_moduli` and :func:`granresp.fit_inflation`,
``results.json``, ``report.md``, figures and the command line — is in the unit system of its
packing's contact law (:mod:`granresp.conventions`).

Lengths and displacements are in ``<d>``; each law names its stress unit (the unit of
pressures and 2D moduli) and its force unit (``stress x <d>``): ``stress_label`` and
``force_label`` of its class in :mod:`granresp.laws` (e.g. ``E* <R>`` and ``E* <R> <d>``
for ``"hertz"``, ``eps / <d>^2`` and ``eps / <d>`` for ``"ohern"``).

In 2D a stress, a pressure and an elastic modulus are all a force per length, so they
share the one unit ``stress`` (the law's :meth:`pressure_unit`, which is where it comes
from) and ``K / p`` is dimensionless wherever both are printed. ``force = stress x length``,
so that the continuum twin (:mod:`continuum`, unit-agnostic: its displacement scales as
force / modulus) given moduli in ``stress`` and a force in ``force`` returns displacements
in ``length``.

Internal units. The packing's own numbers (positions, radii, the cell, loads' forces,
``Packing.pressure``, :meth:`ElasticModuli.absolute`) are in the units the law's ``epsilon``
and the positions were given in ("absolute"). Packings made by :func:`granresp.jam` have
``<d> = 1``, so lengths and displacements read the same in both; the stress and force
scales differ (for Hertz ``E* <R> = E*/2`` and ``E* <R> <d> = E*/2`` at ``<d> = 1``).
:class:`UnitSystem` holds the size of each unit in internal units: ``value_reduced =
value_internal / unit``.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..laws import LAWS

__all__ = ["UnitSystem", "unit_labels"]


def unit_labels(law: str) -> dict:
    """Names of the units of a law (``{"length", "displacement", "stress", "pressure", "modulus", "force"}``).

    ``"?"`` for a law granresp does not know (e.g. a scene of packing files of mixed laws).

    Parameters
    ----------
    law : str
        A law's name.

    Returns
    -------
    dict
        Unit names by quantity (``{"stress": "E* <R>", "length": "<d>", ...}``).
    """
    cls = LAWS.get(law)
    if cls is None:
        return {
            "length": "<d>",
            "displacement": "<d>",
            **dict.fromkeys(("stress", "pressure", "modulus", "force"), "?"),
        }
    return cls.labels()


@dataclass(frozen=True)
class UnitSystem:
    """Units of one packing's contact law, each given by its size in internal units.

    Attributes
    ----------
    law : str
        Contact law (a name in :data:`granresp.laws.LAWS`).
    length : float
        ``<d>``, the mean diameter (internal length). Displacements share it.
    stress : float
        The law's pressure unit (``law.pressure_unit(<R>)``, internal force / length); also
        the unit of pressures and 2D elastic moduli.
    force : float
        ``stress x length`` (internal force).

    Examples
    --------
    >>> u = UnitSystem.of(make_law("hertz"), mean_radius=0.5)   # doctest: +SKIP
    >>> u.stress, u.force, u.labels["modulus"]                   # doctest: +SKIP
    (0.5, 0.5, 'E* <R>')
    """

    law: str
    length: float
    stress: float
    force: float

    @classmethod
    def of(cls, law, mean_radius: float) -> UnitSystem:
        """The unit system of a contact law object (:mod:`granresp.laws`) at mean radius ``<R>``.

        Parameters
        ----------
        law : Law
            The contact law object.
        mean_radius : float
            ``<R>`` (internal length).

        Returns
        -------
        UnitSystem
            Sizes of the units in internal units.
        """
        d = 2.0 * float(mean_radius)
        s = float(law.pressure_unit(float(mean_radius)))
        return cls(law=law.name, length=d, stress=s, force=s * d)

    @property
    def displacement(self) -> float:
        """Unit of displacements: the length unit ``<d>``."""
        return self.length

    @property
    def modulus(self) -> float:
        """Unit of 2D elastic moduli: the stress unit."""
        return self.stress

    @property
    def pressure(self) -> float:
        """Unit of pressures: the stress unit."""
        return self.stress

    @property
    def labels(self) -> dict:
        """Names of the units (:func:`unit_labels`)."""
        return unit_labels(self.law)

    def as_dict(self) -> dict:
        """The ``units`` block of ``results.json``: each unit's name, and its size in internal units.

        Returns
        -------
        dict
            ``law``, the unit names, and ``size_in_internal_units``.
        """
        lab = self.labels
        return {
            "law": self.law,
            **lab,
            "size_in_internal_units": {
                "length": self.length,
                "displacement": self.length,
                "stress": self.stress,
                "pressure": self.stress,
                "modulus": self.stress,
                "force": self.force,
            },
        }

    def __str__(self) -> str:
        lab = self.labels
        s, f = lab["stress"], lab["force"]
        return f"lengths in {lab['length']}, stresses, pressures and moduli in {s}, forces in {f}"

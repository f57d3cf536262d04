"""The contact-law base class: named parameters, the compiled kernels, units, the array API.

A law is a frozen dataclass whose fields are its parameters (floats, each a
:class:`Parameter` in :attr:`Law.parameters` with its default, its admissible
range and its meaning) and whose class attributes hold everything a layer
above needs, so that adding a law is one module (:mod:`granresp.laws`):

``name``, ``summary``
    The registry key (what files, scenes and the CLI name) and one line for help texts.
``pair``, ``pair_constant``
    The formulas, once (:mod:`granresp.laws.kernels`), from which :attr:`compiled`
    builds every kernel.
``stress_label``, ``force_label``
    The names of the law's pressure unit and force unit; :meth:`pressure_unit` gives
    the pressure unit's size in internal units at a mean radius (:class:`granresp.core.units.UnitSystem`).

Conventions (:mod:`granresp.conventions`): overlap ``delta = R_i + R_j - r`` (> 0 in
contact), force ``f = -V'(r)`` (> 0 repulsive), stiffness ``k = V''(r) = df/ddelta``.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from .kernels import compile_law

__all__ = ["Parameter", "Law", "OutOfRangeError"]


class OutOfRangeError(ValueError):
    """An overlap beyond what a law can represent in float64 (the message names the limit)."""


@dataclass(frozen=True)
class Parameter:
    """One named parameter of a law.

    ``lo < value`` (``lo <= value`` with ``closed=True``) and ``value < hi`` are required;
    ``fixed`` admits the default only (e.g. Hertz's alpha = 5/2).

    Attributes
    ----------
    name : str
        The parameter's name (a keyword of :func:`granresp.jam`, a scene key).
    default : float
        Its default value.
    doc : str
        What it is, for help texts and :mod:`granresp.conventions`.
    lo, hi : float
        The open (or, with ``closed``, half-open) range of allowed values.
    closed : bool
        ``lo`` itself is allowed.
    fixed : bool
        Only the default is allowed.
    """

    name: str
    default: float
    doc: str
    lo: float = -np.inf
    hi: float = np.inf
    closed: bool = False
    fixed: bool = False

    def check(self, law: str, value) -> float:
        """``value`` as a float, or a ValueError naming the law, the parameter and the range.

        Parameters
        ----------
        law : str
            The law's name, for messages.
        value : object
            The value given.

        Returns
        -------
        float
            The checked value.
        """
        if isinstance(value, bool):
            raise ValueError(f"contact law {law!r}: parameter {self.name!r} must be a number, got {value!r}")
        try:
            v = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"contact law {law!r}: parameter {self.name!r} must be a number, got {value!r}") from None
        if self.fixed and v != self.default:
            raise ValueError(f"law {law!r} has {self.name} = {self.default:g} by definition, got {self.name}={v:g}")
        low_ok = v >= self.lo if self.closed else v > self.lo
        if not (np.isfinite(v) and low_ok and v < self.hi):
            raise ValueError(f"contact law {law!r}: parameter {self.name!r} must be {self.range_text()}, got {v!r}")
        return v

    def range_text(self) -> str:
        """The allowed range in words, for messages.

        Returns
        -------
        str
            E.g. ``finite and > 0``, or ``= 2.5`` for a fixed parameter.
        """
        if self.fixed:
            return f"= {self.default:g}"
        lo = "" if self.lo == -np.inf else f"{'>=' if self.closed else '>'} {self.lo:g}"
        hi = "" if self.hi == np.inf else f"< {self.hi:g}"
        return "finite and " + " and ".join(t for t in (lo, hi) if t) if (lo or hi) else "finite"


@dataclass(frozen=True)
class Law:
    """Base of every contact law (module docstring); subclasses are frozen dataclasses of floats."""

    name: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    parameters: ClassVar[tuple] = ()
    stress_label: ClassVar[str] = "?"
    force_label: ClassVar[str] = "?"
    pair: ClassVar = None
    pair_constant: ClassVar = None
    #: a power law in the overlap (``f ∝ delta^(alpha-1)``, an ``alpha`` parameter): closed forms apply
    power_law: ClassVar[bool] = False
    #: None: every overlapping pair is a contact; a number (a force): a pair whose force is not
    #: above it is none (:func:`granresp.core.contacts.contacts_from_pairs`; a law without a
    #: sharp contact, such as the exponential law, sets it)
    contact_floor = None

    def __post_init__(self):
        for p in self.parameters:
            object.__setattr__(self, p.name, p.check(self.name, getattr(self, p.name)))
        v = np.array([getattr(self, p.name) for p in self.parameters], float)
        v.setflags(write=False)
        object.__setattr__(self, "_vector", v)

    def __init_subclass__(cls, **kw):
        super().__init_subclass__(**kw)
        if cls.pair is not None:
            # compiled lazily: importing the registry compiles nothing
            cls._compiled = None

    # -- parameters -------------------------------------------------------------------
    @property
    def params(self) -> dict:
        """``{name: value}`` of the law's parameters, in their declared order."""
        return {p.name: getattr(self, p.name) for p in self.parameters}

    @property
    def vector(self) -> np.ndarray:
        """The parameters as the float64 vector the kernels take (read-only)."""
        return self._vector

    @classmethod
    def parameter_names(cls) -> tuple:
        """The names of the law's parameters, in their declared order."""
        return tuple(p.name for p in cls.parameters)

    def replace(self, **changes):
        """A copy of the law with some parameters changed (checked anew).

        Parameters
        ----------
        **changes
            New parameter values by name.

        Returns
        -------
        Law
            The new law object.
        """
        return dataclasses.replace(self, **changes)

    # -- kernels ----------------------------------------------------------------------
    @classmethod
    def compiled(cls):
        """The law's kernels (:func:`granresp.laws.kernels.compile_law`), built on first use."""
        if cls.__dict__.get("_compiled") is None:
            cls._compiled = compile_law(cls.pair, cls.pair_constant, cls.name)
        return cls._compiled

    def constants(self, ri, rj) -> np.ndarray:
        """The per-pair constants ``c`` the kernels take (``pair_constant``).

        Parameters
        ----------
        ri, rj : array_like
            Radii of the pairs (broadcast together).

        Returns
        -------
        ndarray
            One constant per pair, of the radii's common shape.
        """
        ri, rj = np.broadcast_arrays(np.asarray(ri, float), np.asarray(rj, float))
        shape = ri.shape
        return (
            self.compiled()
            .constants(np.ascontiguousarray(ri.ravel()), np.ascontiguousarray(rj.ravel()), self._vector)
            .reshape(shape)
        )

    def terms(self, delta, ri, rj, check=True):
        """``(f, e, k)``: force, energy and stiffness at overlaps ``delta`` (zero where ``delta <= 0``).

        Arrays broadcast; the result has their common shape. An overlap beyond the law's
        representable range is refused (ValueError naming it); ``check=False`` returns the
        raw values (inf there) for a caller that only compares them.

        Parameters
        ----------
        delta : array_like
            Overlaps (length).
        ri, rj : array_like
            Radii of the pairs (length).
        check : bool
            Refuse overlaps beyond the law's representable range.

        Returns
        -------
        f, e, k : ndarray
            Force, energy and stiffness, of the arguments' common shape.
        """
        delta, ri, rj = np.broadcast_arrays(np.asarray(delta, float), np.asarray(ri, float), np.asarray(rj, float))
        shape = delta.shape
        d = np.ascontiguousarray(delta.ravel())
        c = self.constants(ri.ravel(), rj.ravel())
        f, e, k = np.empty(d.size), np.empty(d.size), np.empty(d.size)
        self.compiled().evaluate(d, c, self._vector, f, e, k)
        if check:
            self.check_representable(f, e, k, d)
        return f.reshape(shape), e.reshape(shape), k.reshape(shape)

    def force(self, delta, ri, rj):
        """Contact force ``f = -V'(r)`` (> 0: repulsive) at overlaps ``delta``.

        Parameters
        ----------
        delta : array_like
            Overlaps (length).
        ri, rj : array_like
            Radii of the pairs (length).

        Returns
        -------
        ndarray
            Force, of the arguments' common shape.
        """
        return self.terms(delta, ri, rj)[0]

    def energy(self, delta, ri, rj):
        """Pair energy ``V`` at overlaps ``delta``.

        Parameters
        ----------
        delta : array_like
            Overlaps (length).
        ri, rj : array_like
            Radii of the pairs (length).

        Returns
        -------
        ndarray
            Energy, of the arguments' common shape.
        """
        return self.terms(delta, ri, rj)[1]

    def stiffness(self, delta, ri, rj):
        """Contact stiffness ``k = V''(r) = df/ddelta`` at overlaps ``delta``.

        Parameters
        ----------
        delta : array_like
            Overlaps (length).
        ri, rj : array_like
            Radii of the pairs (length).

        Returns
        -------
        ndarray
            Stiffness (force / length), of the arguments' common shape.
        """
        return self.terms(delta, ri, rj)[2]

    def check_representable(self, f, e, k, delta):
        """Refuse overlaps whose terms float64 cannot represent (a law with a limited range overrides it).

        Parameters
        ----------
        f, e, k : ndarray
            Force, energy and stiffness as evaluated.
        delta : ndarray
            The overlaps they were evaluated at (for the message).

        Raises
        ------
        OutOfRangeError
            A term is not finite.
        """
        if not (np.all(np.isfinite(f)) and np.all(np.isfinite(e)) and np.all(np.isfinite(k))):
            bad = int(np.flatnonzero(~(np.isfinite(f) & np.isfinite(e) & np.isfinite(k)))[0])
            raise OutOfRangeError(
                f"contact law {self.name!r}: force, energy or stiffness not finite at overlap {delta[bad]!r}"
            )

    # -- what the jamming protocol and the error estimates ask of a law ------------------
    def ladder(self) -> tuple:
        """The laws a jam passes through on its way to this one, this one last (default: itself only).

        Returns
        -------
        tuple of Law
            The laws in the order a jam uses them.
        """
        return (self,)

    def overlap_at_force(self, f, ri, rj) -> float:
        """The overlap at which a pair of radii ``ri, rj`` carries force ``f`` (> 0), by bisection.

        Used for a typical stiffness (FIRE's time step); laws with a closed form override it.

        Parameters
        ----------
        f : float
            Force, > 0.
        ri, rj : float
            Radii of the pair (length).

        Returns
        -------
        float
            The overlap (length).
        """
        lo, hi = 0.0, float(ri + rj)
        for _ in range(200):  # bisection in the overlap: f is increasing
            mid = 0.5 * (lo + hi)
            if self.force(mid, ri, rj) < f:
                lo = mid
            else:
                hi = mid
            if hi - lo <= 1e-15 * hi:
                break
        return 0.5 * (lo + hi)

    def stiffness_log_slope(self, delta, ri, rj):
        """``|d ln k / d delta|`` (1 / length) at ``delta``: how fast a stiffness moves with its overlap.

        The conditioning estimates (:mod:`granresp.linalg.conditioning`) bound the change of the
        dynamical matrix under a one-ulp change of every overlap with it. Central difference in
        ``ln k`` (relative step 1e-4: an estimate, not a result); power laws override it exactly.

        Parameters
        ----------
        delta : array_like
            Overlaps (length), > 0.
        ri, rj : array_like
            Radii of the pairs (length).

        Returns
        -------
        ndarray
            ``|d ln k / d delta|`` (1 / length).
        """
        delta = np.asarray(delta, float)
        h = 1e-4 * delta
        kp = self.stiffness(delta + h, ri, rj)
        km = self.stiffness(delta - h, ri, rj)
        return np.abs(np.log(kp) - np.log(km)) / (2.0 * h)

    # -- units ------------------------------------------------------------------------
    def pressure_unit(self, mean_radius: float) -> float:
        """Size of the law's pressure unit (:attr:`stress_label`) in internal units at mean radius ``<R>``.

        Parameters
        ----------
        mean_radius : float
            ``<R>`` (internal length).

        Returns
        -------
        float
            The unit's size (internal force / length).
        """
        raise NotImplementedError

    @classmethod
    def labels(cls) -> dict:
        """Names of the law's units (lengths and displacements in ``<d>``)."""
        s, f = cls.stress_label, cls.force_label
        return {"length": "<d>", "displacement": "<d>", "stress": s, "pressure": s, "modulus": s, "force": f}

    def describe(self) -> str:
        """The law and every parameter's value, e.g. ``exponential (beta = 2, epsilon = 1, delta_ref = 0.02)``.

        Returns
        -------
        str
            Name and parameters.
        """
        inner = ", ".join(f"{k} = {v:.10g}" for k, v in self.params.items())
        return f"{self.name} ({inner})" if inner else self.name

    def __repr__(self) -> str:
        inner = ", ".join(f"{k}={v:g}" for k, v in self.params.items())
        return f"{type(self).__name__}({inner})"

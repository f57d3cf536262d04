"""The observables a scene may ask for: their options and the per-packing stages each one needs.

Each observable is a frozen dataclass whose fields are its options (the keys
of ``[observables.<name>]``, derived by :func:`granresp.core.schema.scene_fields`,
with their types, defaults, ranges and choices), registered in
:data:`OBSERVABLES` by subclassing :class:`Observable` with ``name=``. Its
:meth:`Observable.needs` says which per-packing stages it wants — the
planner (:func:`granresp.workflow.planner.plan`) asks every requested
observable in registry order and plans the union, so one factorisation and one
response per load serve them all. ``figure`` names the scene figure it is drawn
in (``None``: none, or written by its own stage), ``fit`` whether it is served
by the per-pressure FE fit (:func:`granresp.fit_moduli`).

A scene's options stay plain dicts (:class:`granresp.workflow.scene.Scene`):
they are what the stages' cache keys hash.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar

from ..core.schema import scene_fields
from ..linalg.spectra import DOS_METHODS, MASS_CONVENTIONS
from ..response.compliance import CROSSOVER_FRACTION
from ..response.loads.wave_force import POLARISATIONS

__all__ = ["Observable", "OBSERVABLES", "observable_names", "option_keys", "option_rules"]

#: every observable, by its scene name (``[observables] <name>``), in the order the planner asks them
OBSERVABLES: dict[str, type] = {}

_BINS = {"range": (lambda v: v >= 1, ">= 1")}
_WIDTH = {"range": (lambda v: v > 0, "> 0 (length)")}
_N_BOOT = {"range": (lambda v: v >= 0, ">= 0")}
_R_MAX = {"range": (lambda v: v > 1, "> 1 (mean diameters; the rings start at 1)")}


def _spacing(default):
    return field(default=default, metadata={"choices": lambda: ("linear", "log")})


class Observable:
    """Base of the observables: registration and the planner's question.

    Attributes
    ----------
    name : str
        The observable's key in ``[observables]``.
    figure : str or None
        The scene figure (``plot:<figure>``) it is drawn in.
    fit : bool
        Served by the per-pressure FE fit (``fe_fit`` stage) on its point-force load.
    fit_figure : bool
        The fit stage draws its comparison figure for it.
    needs_load : str or None
        The load type its ``load`` option must name (the first such load by default).
    """

    name: ClassVar[str] = ""
    figure: ClassVar[str | None] = None
    fit: ClassVar[bool] = False
    fit_figure: ClassVar[bool] = False
    needs_load: ClassVar[str | None] = None

    def __init_subclass__(cls, name: str | None = None, **kw):
        super().__init_subclass__(**kw)
        if name is not None:
            cls.name = name
            OBSERVABLES[name] = cls

    @classmethod
    def needs(cls, scene, opts: dict, want, want_response) -> None:
        """Ask for the per-packing stages: ``want(sub, why)`` and ``want_response(load name, why)``.

        Parameters
        ----------
        scene : Scene
            The scene planned.
        opts : dict
            The observable's options (its table in ``[observables]``).
        want : callable
            ``want(sub, why)``: a per-packing stage is needed.
        want_response : callable
            ``want_response(load name, why)``: the response to a load is needed.
        """


def _loads(scene, opts) -> list:
    return opts.get("loads") or scene.load_names()


@dataclass(frozen=True)
class Moduli(Observable, name="moduli"):
    """The global elastic tensor C, K and G; ``prestress_off``: those of the unstressed network."""

    prestress_off: bool = False
    figure: ClassVar[str] = "moduli"

    @classmethod
    def needs(cls, scene, opts, want, want_response):
        want("moduli", "observables.moduli")
        want("system", "moduli")
        want("contacts", "system")


@dataclass(frozen=True)
class PointFit(Observable, name="point_fit"):
    """K and G fitted by the FE continuum twin to the coarse-grained point responses, with bootstrap intervals."""

    n_bootstrap: int = field(default=50, metadata=_N_BOOT)
    width: float | None = field(default=None, metadata=_WIDTH)
    load: str | None = None
    fit: ClassVar[bool] = True
    needs_load: ClassVar[str] = "point_force"


@dataclass(frozen=True)
class Alpha(Observable, name="alpha"):
    """The distribution P(α) of the contacts' displacement angle, per load."""

    bins: int = field(default=40, metadata=_BINS)
    loads: list[str] | None = None
    figure: ClassVar[str] = "distributions"

    @classmethod
    def needs(cls, scene, opts, want, want_response):
        for ld in _loads(scene, opts):
            want_response(ld, f"observables.{cls.name}")


@dataclass(frozen=True)
class UPerp(Alpha, name="u_perp"):
    """The distribution of the transverse contact displacements u⊥, per load."""


@dataclass(frozen=True)
class DeltaZ(Observable, name="delta_z"):
    """The excess coordination Δz = z − z_iso of each packing."""

    figure: ClassVar[str] = "moduli"

    @classmethod
    def needs(cls, scene, opts, want, want_response):
        want("contacts", "observables.delta_z")


@dataclass(frozen=True)
class Rings(Observable, name="rings"):
    """Ring statistics of the force changes about an inflated grain (Fig. 3 of the paper)."""

    bins: int = field(default=12, metadata=_BINS)
    r_max: float | None = field(default=None, metadata=_R_MAX)
    spacing: str = _spacing("linear")
    load: str | None = None
    figure: ClassVar[str] = "rings"
    needs_load: ClassVar[str] = "inflation"

    @classmethod
    def needs(cls, scene, opts, want, want_response):
        want_response(opts["load"], "observables.rings")
        want(f"rings:{opts['load']}", "observables.rings")


@dataclass(frozen=True)
class BondCorrelation(Observable, name="bond_correlation"):
    """The bond-length-change profile C(r) and r⁴C(r) about each dipole (``load`` one, ``loads`` several)."""

    bins: int = field(default=24, metadata=_BINS)
    r_max: float | None = field(default=None, metadata=_R_MAX)
    spacing: str = _spacing("log")
    load: str | None = None
    loads: list[str] | None = None

    @classmethod
    def needs(cls, scene, opts, want, want_response):
        for ld in opts["loads"]:
            want_response(ld, "observables.bond_correlation")
            want(f"correlation:{ld}", "observables.bond_correlation")


@dataclass(frozen=True)
class Dipoles(Observable, name="dipoles"):
    """``n`` force dipoles spread over each periodic packing from one factorisation: pooled C(r), r⁴C and ℓ_c.

    Independent of the scene's loads (:func:`granresp.response.dipole_ensemble`); ``images``: the
    periodic images divided out through the continuum twin.
    """

    n: int = field(default=64, metadata={"range": (lambda v: v >= 1, ">= 1 (dipoles per packing)")})
    bins: int = field(default=24, metadata=_BINS)
    r_max: float | None = field(default=None, metadata=_R_MAX)
    spacing: str = _spacing("log")
    images: bool = True

    @classmethod
    def needs(cls, scene, opts, want, want_response):
        want("dipoles", "observables.dipoles")
        want("contacts", "dipoles")


def _in_unit_interval(what):
    return {"range": (lambda v: 0 < v < 1, f"in (0, 1) ({what})")}


@dataclass(frozen=True)
class DensityOfStates(Observable, name="density_of_states"):
    """The vibrational density of states D(omega) of each packing, its boson-peak frequency omega*, and
    the lengths ``c_L / omega*`` and ``c_T / omega*`` the sound speeds set with it.

    :func:`granresp.density_of_states` (``method``, ``mass``, ``moments``, ``n_vectors``, ``bins``) with the
    scene's prestress, :func:`granresp.omega_star` (``level``, ``smoothing``), and
    :func:`granresp.response.sound_speeds` / :func:`~granresp.response.bulk_lengths` from the packing's
    elastic tensor (computed in the stage).
    """

    method: str = field(default="auto", metadata={"choices": lambda: DOS_METHODS})
    mass: str = field(default="unit", metadata={"choices": lambda: MASS_CONVENTIONS})
    moments: int = field(default=2048, metadata={"range": (lambda v: v >= 16, ">= 16 (Chebyshev moments)")})
    n_vectors: int | None = field(
        default=None, metadata={"range": (lambda v: v >= 1, ">= 1 (random vectors of the trace; default: auto)")}
    )
    bins: int = field(default=512, metadata=_BINS)
    level: float = field(default=0.5, metadata=_in_unit_interval("the fraction of the plateau at omega*"))
    smoothing: float = field(
        default=0.1, metadata={"range": (lambda v: v > 0, "> 0 (relative width of the smoothing in ln omega)")}
    )

    @classmethod
    def needs(cls, scene, opts, want, want_response):
        want("density_of_states", "observables.density_of_states")
        want("contacts", "density_of_states")


def _polarisations_ok(v) -> bool:
    return set(v) <= set(POLARISATIONS) and len(set(v)) == len(v)


def _harmonics_ok(v) -> bool:
    return all(n >= 1 for n in v) and len(set(v)) == len(v)


@dataclass(frozen=True)
class WaveModuli(Observable, name="compliance"):
    """The wavelength-resolved moduli M(q) of each periodic packing under sinusoidal body forces, and the
    crossover wavelength where M / M0 leaves 1 by ``fraction`` (:func:`granresp.wave_compliance`,
    :func:`granresp.response.crossover_of`).

    Wavevectors ``(n, 0)`` and ``(0, n)`` for each of ``harmonics`` (wavelengths ``L / n``,
    :func:`granresp.response.harmonic_wavevectors`), each of ``polarisations``; ``n_bootstrap``: the
    resamples of the per-pressure crossover's interval over realisations.
    """

    polarisations: tuple = field(
        default=POLARISATIONS,
        metadata={"scene": "strs", "range": (_polarisations_ok, f"a subset of {list(POLARISATIONS)}, each once")},
    )
    harmonics: tuple = field(
        default=(1, 2, 3, 4, 6, 8, 12, 16, 24, 32),
        metadata={"scene": "ints", "range": (_harmonics_ok, "integers n >= 1 (wavelengths L / n), each once")},
    )
    fraction: float = field(default=CROSSOVER_FRACTION, metadata=_in_unit_interval("the departure of M / M0"))
    n_bootstrap: int = field(default=200, metadata={"range": (lambda v: v >= 1, ">= 1 (bootstrap resamples)")})

    @classmethod
    def needs(cls, scene, opts, want, want_response):
        want("compliance", "observables.compliance")
        want("contacts", "compliance")


@dataclass(frozen=True)
class Fields(Observable, name="fields"):
    """Coarse-grained stress and displacement fields on a grid, per load (VTU files)."""

    grid: int = field(default=24, metadata={"range": (lambda v: v >= 1, ">= 1 (grid points per side)")})
    width: float | None = field(default=None, metadata=_WIDTH)
    loads: list[str] | None = None

    @classmethod
    def needs(cls, scene, opts, want, want_response):
        for ld in _loads(scene, opts):
            want_response(ld, "observables.fields")
            want(f"coarse:{ld}", "observables.fields")


@dataclass(frozen=True)
class ForceNetwork(Observable, name="force_network"):
    """The force network and its change under each load, drawn for the first packing of each pressure."""

    loads: list[str] | None = None
    figure: ClassVar[str] = "force_network"

    @classmethod
    def needs(cls, scene, opts, want, want_response):
        for ld in _loads(scene, opts):
            want_response(ld, "observables.force_network")


@dataclass(frozen=True)
class FeComparison(PointFit, name="fe_comparison"):
    """The point fit's figure: discrete and continuum fields side by side (one fit serves both)."""

    fit_figure: ClassVar[bool] = True


def observable_names() -> tuple[str, ...]:
    """The observables a scene may request."""
    return tuple(OBSERVABLES)


def option_keys(name: str) -> dict:
    """``{option: (scene type, default)}`` of observable ``name`` (its dataclass fields)."""
    return {f.name: (f.kind, f.default) for f in scene_fields(OBSERVABLES[name])}


def option_rules(name: str) -> dict:
    """``{option: (predicate, what)}``: the range checks of observable ``name``'s options."""
    return {f.name: f.rule for f in scene_fields(OBSERVABLES[name]) if f.rule is not None}


def option_choices(name: str) -> dict:
    """``{option: allowed values}`` of observable ``name``'s options that have a fixed set."""
    return {f.name: f.choices for f in scene_fields(OBSERVABLES[name]) if f.choices is not None}

"""The packing: particles in a periodic cell with a contact law.

Files: :meth:`Packing.load` and :meth:`Packing.save` dispatch on the file-name suffix through
the format registry (:mod:`granresp.core.formats`); the formats themselves are in
:mod:`granresp.io` (``.npz``, granresp's own: :mod:`granresp.io.npz`; LAMMPS data and dump
files: :mod:`granresp.io.lammps`). :func:`packing_from_fields`, :func:`resolve_law` and
:func:`real_scalar` are what the readers share: a packing checked with messages naming its
file, the file's contact law completed by the caller's, a key's scalar checked.

The constructor has no default law: ``Packing(positions, radii, box)`` is refused, naming
``law=``, because a guessed law gives a plausible but wrong pressure (issue 28).
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from scipy.spatial import cKDTree

from ..laws import LAWS, Law, make_law
from .cell import as_cell, fractional
from .contacts import (
    Contacts,
    balance_floor,
    find_contacts,
    residual_forces,
    virial_stress,
)
from .formats import reader_for, writer_for
from .rattlers import find_rattlers
from .reprs import one_line
from .units import UnitSystem

__all__ = ["Packing", "packing_from_fields", "resolve_law", "real_scalar"]

_REQUIRED = ("positions", "radii", "box")
_MAX_IMAGE = 1e9  # largest accepted |fractional coordinate| (see _validate)


def _readonly(a):
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True, eq=False)
class Packing:
    """Disks in a periodic cell interacting through a contact law.

    Parameters
    ----------
    positions : (N, 2) float
        Particle centres (length). Any periodic image is accepted.
    radii : (N,) float
        Radii (length), > 0.
    box : (2,) or (2, 2) float
        ``(Lx, Ly)`` of a rectangular cell, or the cell matrix whose columns are
        the lattice vectors of a general (sheared) cell.
    law : str or granresp.laws.Law
        Contact law: a name in :data:`granresp.laws.LAWS`, or a law object. Required: there
        is no default, as a guessed law gives a plausible but wrong pressure
        (:func:`granresp.jam` takes the paper's Hertz law by default; a packing of one's own
        says which it has).
    alpha, epsilon : float, optional
        The power laws' energy exponent and energy scale (default: the law's own).
    metadata : dict
        Free-form provenance (protocol, seed, target pressure, version).
    law_params : dict, optional
        The law's other parameters by name (e.g. ``{"beta": 2.0}``); default the law's own.
        After construction ``law`` is the law's name, ``alpha`` / ``epsilon`` its values of
        them (None for a law without one), ``law_params`` its other parameters, and
        :attr:`contact_law` the law object.

    Notes
    -----
    Derived quantities are computed on first use and cached; the arrays are
    read-only so the cache can never go stale.
    """

    positions: np.ndarray
    radii: np.ndarray
    box: np.ndarray
    law: object = None
    alpha: float | None = None
    epsilon: float | None = None
    metadata: dict = field(default_factory=dict)
    law_params: dict = field(default_factory=dict)

    def __post_init__(self):
        self._validate(source="")

    def __repr__(self) -> str:
        """One line: N, law, reduced pressure with its unit, z, delta_z and rattlers (no arrays)."""
        head = {"N": self.n, "law": self.law}
        try:
            mech = {
                "reduced_pressure": (self.reduced_pressure, self.units.labels["pressure"]),
                "z": self.z,
                "delta_z": self.delta_z,
                "rattlers": self.n_rattlers,
            }
        except ValueError:  # e.g. a cell too small for its disks: the contacts cannot be found
            mech = {"box": np.asarray(self.box).tolist()}
        return one_line("Packing", **head, **mech)

    # -- construction and validation -------------------------------------------------
    def _validate(self, source: str):
        where = f" in {source}" if source else ""
        set_ = lambda k, v: object.__setattr__(self, k, v)  # noqa: E731  (frozen dataclass)
        for key in _REQUIRED:
            arr = _real_array(getattr(self, key), key, where)
            if not np.all(np.isfinite(arr)):
                raise ValueError(f"packing key {key!r}{where} contains NaN or inf")
            set_(key, _readonly(arr))
        pos, rad, box = self.positions, self.radii, self.box
        if pos.ndim != 2 or pos.shape[1] != 2:
            raise ValueError(f"packing key 'positions'{where} must have shape (N, 2), got {pos.shape}")
        n = pos.shape[0]
        if n < 3:
            raise ValueError(f"packing{where} has N = {n} particles; at least 3 are needed")
        if rad.shape != (n,):
            raise ValueError(f"packing key 'radii'{where} must have shape ({n},), got {rad.shape}")
        if np.any(rad <= 0):
            raise ValueError(f"packing key 'radii'{where} has {np.sum(rad <= 0)} non-positive values")
        if box.shape == (2,):
            if np.any(box <= 0):
                raise ValueError(f"packing key 'box'{where} must be positive, got {box.tolist()}")
        elif box.shape == (2, 2):
            if not np.linalg.det(box) > 0:
                raise ValueError(
                    f"packing key 'box'{where}: the cell matrix must have a positive determinant "
                    f"(columns = lattice vectors, right-handed), got det = {np.linalg.det(box):.6g}"
                )
        else:
            raise ValueError(f"packing key 'box'{where} must have shape (2,) or (2, 2), got {box.shape}")
        law = self.law
        if law is None:
            raise ValueError(
                f"packing{where} has no contact law: pass law=, one of {', '.join(sorted(LAWS))} "
                "(no default: a guessed law gives a plausible but wrong pressure)"
            )
        given = dict(self.law_params or {})
        for key in ("alpha", "epsilon"):
            if getattr(self, key) is not None:
                if key in given and not _same(given[key], getattr(self, key)):
                    raise ValueError(f"packing{where}: {key} given twice ({getattr(self, key)!r} and {given[key]!r})")
                given[key] = getattr(self, key)
        given = {k: real_scalar(v, k, where) for k, v in given.items()}
        try:
            if isinstance(law, Law):
                clash = {k: v for k, v in given.items() if k not in law.params or not _same(v, law.params[k])}
                if clash:
                    raise ValueError(f"parameters {clash} contradict the law object {law!r}")
                lawobj = law
            elif isinstance(law, str):
                lawobj = make_law(law, **given)
            else:
                raise ValueError(f"packing key 'law'{where} must be a string naming a contact law, got {law!r}")
        except (TypeError, ValueError) as exc:
            raise ValueError(f"packing contact law{where}: {exc}") from None
        params = lawobj.params
        set_("contact_law", lawobj)
        set_("law", lawobj.name)
        set_("alpha", params.get("alpha"))
        set_("epsilon", params.get("epsilon"))
        set_("law_params", {k: v for k, v in params.items() if k not in ("alpha", "epsilon")})
        # coincident centres, modulo the lattice
        with np.errstate(over="ignore", under="ignore"):
            det = np.linalg.det(self.cell)
        if not (np.isfinite(det) and det > 0):
            raise ValueError(
                f"packing key 'box'{where}: the cell area {det:.3g} is not a positive float64 (box {box.tolist()})"
            )
        s = fractional(pos, self.cell)
        far = np.abs(s).max()
        # beyond ~1e9 cells float64 resolves a centre's place in the cell to worse than 1e-7 of the cell
        if not far <= _MAX_IMAGE:
            raise ValueError(
                f"packing key 'positions'{where}: centres lie up to {far:.3g} cell lengths from the "
                "origin, too far for float64 to keep their place in the cell; wrap them into the "
                "cell first"
            )
        s %= 1.0
        s[s >= 1.0] = 0.0  # x % 1 rounds up to 1.0 for tiny negative x
        close = cKDTree(s, boxsize=1.0).query_pairs(1e-12, output_type="ndarray")
        if len(close):
            a, b = close[0]
            raise ValueError(f"packing{where} has coincident centres (particles {a} and {b})")

    @classmethod
    def load(
        cls, path, law: str | None = None, *, alpha: float | None = None, epsilon: float | None = None, **law_params
    ) -> Packing:
        """Read a packing file, in the format its suffix names (:mod:`granresp.core.formats`).

        Parameters
        ----------
        path : str or path-like
            The file. ``.npz``: granresp's own format (:mod:`granresp.io.npz`); ``.data``,
            ``.lmp``, ``.dump`` or ``.lammpstrj``: LAMMPS data or dump files
            (:func:`granresp.io.lammps.read_lammps`); ``.extxyz`` or ``.xyz``: extended XYZ
            (:func:`granresp.io.extxyz.read_extxyz`); ``.gsd``: GSD, HOOMD-blue's schema
            (:func:`granresp.io.gsd.read_gsd`, needs ``gsd``); the suffix is matched case-insensitively.
        law, alpha, epsilon, **law_params
            The contact law and its parameters, for a file that does not carry them: an
            ``.npz`` without the key (else the format's default, :data:`granresp.laws.FILE_DEFAULT`),
            a LAMMPS file granresp did not write
            (required there: LAMMPS files have no law). A value that contradicts the file's
            own is refused, never silently preferred (:func:`resolve_law`).

        Returns
        -------
        Packing

        Raises
        ------
        ValueError
            Naming the file and the problem: a suffix no format owns (the message lists the
            registered ones), unreadable, not an ``.npz``
            archive, truncated or corrupt, a required key missing, or a key of
            the wrong type, shape or value (see :class:`Packing`); no law for a
            LAMMPS file; a law given that contradicts the file's.
        """
        read = reader_for(path)
        return read(os.fspath(path), law, alpha=alpha, epsilon=epsilon, **law_params)

    def save(self, path) -> None:
        """Write the packing to ``path`` in the format its suffix names, atomically.

        ``.npz`` (and any name without a registered suffix, ``.npz`` appended): granresp's own
        format (:mod:`granresp.io.npz`); ``.data`` / ``.lmp``: a LAMMPS data file
        (:func:`granresp.io.lammps.write_lammps_data`); ``.dump`` / ``.lammpstrj``: a LAMMPS dump
        (:func:`granresp.io.lammps_dump.write_lammps_dump`); ``.extxyz`` / ``.xyz``: extended XYZ
        (:func:`granresp.io.extxyz.write_extxyz`); ``.gsd``: GSD in HOOMD-blue's schema
        (:func:`granresp.io.gsd.write_gsd`, needs ``gsd``). Every format carries the contact
        law, so :meth:`load` reads the file back without ``law=``. The file is written to a
        unique temporary file in the same folder and renamed into place, so a killed writer
        never leaves a truncated packing under ``path`` and concurrent writers cannot mix their
        bytes.

        Parameters
        ----------
        path : str or path-like
            The file; its suffix chooses the format (case-insensitively).
        """
        write, path = writer_for(path)
        write(path, self)

    def replace(self, **changes) -> Packing:
        """A copy with some fields changed (validated anew).

        Parameters
        ----------
        **changes
            New values of constructor fields by name (``positions=``, ``box=``, ``metadata=``, ...).

        Returns
        -------
        Packing
            The new packing; derived quantities are computed afresh.
        """
        kw = {name: getattr(self, name) for name in self.__dataclass_fields__}
        kw.update(changes)
        return Packing(**kw)

    # -- geometry ---------------------------------------------------------------------
    @property
    def n(self) -> int:
        """Number of particles N."""
        return len(self.radii)

    @cached_property
    def cell(self) -> np.ndarray:
        """(2, 2) cell matrix, columns = lattice vectors."""
        c = as_cell(self.box)
        c.setflags(write=False)
        return c

    @property
    def is_rectangular(self) -> bool:
        """Whether the cell is a rectangle (a diagonal cell matrix)."""
        return self.cell[0, 1] == 0.0 and self.cell[1, 0] == 0.0

    @cached_property
    def area(self) -> float:
        """Cell area A (length^2)."""
        return float(np.linalg.det(self.cell))

    @cached_property
    def packing_fraction(self) -> float:
        """Disk area over cell area (overlaps not subtracted)."""
        return float(np.pi * np.sum(self.radii**2) / self.area)

    @cached_property
    def mean_radius(self) -> float:
        return float(np.mean(self.radii))

    # -- contacts and mechanics -------------------------------------------------------
    @cached_property
    def contacts(self) -> Contacts:
        """All contacts, rattlers' included (see :class:`granresp.core.contacts.Contacts`)."""
        return find_contacts(self.positions, self.radii, self.cell, self.contact_law)

    @cached_property
    def rattlers(self) -> np.ndarray:
        """Boolean mask (N,) of rattlers (removed iteratively, see :mod:`granresp.core.rattlers`)."""
        c = self.contacts
        r = find_rattlers(c.i, c.j, c.n, self.n)
        r.setflags(write=False)
        return r

    @cached_property
    def backbone(self) -> Contacts:
        """Contacts between non-rattlers: those that enter z and the linear system."""
        c = self.contacts
        return c.select(~(self.rattlers[c.i] | self.rattlers[c.j]))

    @property
    def n_rattlers(self) -> int:
        """Number of rattlers (:attr:`rattlers`)."""
        return int(self.rattlers.sum())

    @property
    def n_nonrattlers(self) -> int:
        """Number of particles that are not rattlers, ``N_nr``."""
        return self.n - self.n_rattlers

    @cached_property
    def energy(self) -> float:
        """Total elastic energy U (energy)."""
        return float(self.contacts.energy.sum())

    @cached_property
    def stress(self) -> np.ndarray:
        """Virial stress (2, 2), energy convention: negative in compression (internal force/length;
        divide by :attr:`pressure_unit` for the packing's unit system)."""
        s = virial_stress(self.contacts, self.area)
        s.setflags(write=False)
        return s

    @cached_property
    def pressure(self) -> float:
        """2D pressure ``p = -tr(sigma)/2`` in the packing's own (internal) units, force/length; what a
        user reads is :attr:`reduced_pressure`, in the unit system of :attr:`units`."""
        return float(-0.5 * np.trace(self.stress))

    @cached_property
    def units(self) -> UnitSystem:
        """The packing's unit system (:mod:`granresp.core.units`): length ``<d>``, stress (= pressure =
        modulus) the law's pressure unit, force = stress x ``<d>``; each unit's size in internal units."""
        return UnitSystem.of(self.contact_law, self.mean_radius)

    @cached_property
    def pressure_unit(self) -> float:
        """The law's natural pressure unit in internal units (``units.stress``; its name:
        ``units.labels["pressure"]``, e.g. ``E* <R>`` for Hertz's law)."""
        return self.units.stress

    @property
    def reduced_pressure(self) -> float:
        """Pressure in the packing's unit system (:attr:`units`, ``units.labels["pressure"]``): the unit
        the moduli of :func:`granresp.elastic_moduli` are in too."""
        return self.pressure / self.pressure_unit

    @cached_property
    def forces(self) -> np.ndarray:
        """Net contact force on each particle, (N, 2) (force)."""
        f = residual_forces(self.contacts, self.n)
        f.setflags(write=False)
        return f

    @property
    def mean_contact_force(self) -> float:
        """Mean force of the backbone contacts (of all contacts if there is no backbone; 0 for none), force."""
        c = self.backbone if len(self.backbone) else self.contacts
        return float(c.f.mean()) if len(c) else 0.0

    @property
    def max_residual_force(self) -> float:
        """Largest net force on any particle (force); zero at exact balance."""
        return float(np.sqrt((self.forces**2).sum(axis=1)).max())

    @property
    def relative_residual(self) -> float:
        """``max_residual_force / mean_contact_force`` (inf without contacts)."""
        m = self.mean_contact_force
        return self.max_residual_force / m if m > 0 else np.inf

    @cached_property
    def balance_floor(self) -> float:
        """Round-off floor of :attr:`relative_residual` in float64, over the backbone (all
        contacts if there is none; see :func:`granresp.core.contacts.balance_floor`); it grows near jamming."""
        return balance_floor(self.backbone if len(self.backbone) else self.contacts, self.positions)

    @property
    def z(self) -> float:
        """Contact number ``2 N_contacts / N_nonrattlers`` over the backbone."""
        nnr = self.n_nonrattlers
        return 2.0 * len(self.backbone) / nnr if nnr else 0.0

    @property
    def z_iso(self) -> float:
        """Isostatic value 4 (2d)."""
        return 4.0

    @property
    def z_iso_finite(self) -> float:
        """Finite-size isostatic value ``4 - 4/N_nr`` (two translations are free)."""
        return 4.0 - 4.0 / max(self.n_nonrattlers, 1)

    @property
    def delta_z(self) -> float:
        """Excess contact number ``z - 4``."""
        return self.z - self.z_iso

    #: What ``granresp info`` prints under the summary (:meth:`summary`'s less obvious keys).
    SUMMARY_LEGEND = (
        "reduced_pressure: the pressure in the law's unit system (granresp.core.units), as every result;"
        " pressure: the same in internal units (the file's numbers), = reduced_pressure x pressure_unit",
        "z = 2 N_contacts / N_nonrattlers over the backbone (rattlers removed); delta_z = z - 4",
        "z_iso_finite = 4 - 4/N_nonrattlers: the isostatic z of this finite periodic packing"
        " (two free translations); a stable packing has z >= z_iso_finite",
        "relative_residual: largest net force / mean contact force; balance_floor: its float64 round-off floor",
    )

    def summary(self) -> dict:
        """Scalar state in plain Python types (for reports and ``granresp info``).

        Reduced quantities (the law's unit system, what results are quoted in) first, then the
        internal ones (the packing's own numbers). ``units`` names the unit of every dimensional
        key (``reduced_pressure_unit`` repeats the pressure's, for older readers);
        :data:`SUMMARY_LEGEND` explains ``z_iso_finite`` and the residuals.

        Returns
        -------
        dict
            ``N``, ``law``, ``reduced_pressure``, ``z``, ``delta_z``, ``n_rattlers``, residuals,
            internal ``pressure``, ``energy``, ``box`` and ``area``, and their ``units``.
        """
        red = self.units.labels["pressure"]
        return {
            "N": self.n,
            "law": self.law,
            "alpha": self.alpha,
            "epsilon": self.epsilon,
            "law_params": dict(self.contact_law.params),
            "reduced_pressure": self.reduced_pressure,
            "reduced_pressure_unit": red,
            "z": self.z,
            "delta_z": self.delta_z,
            "z_iso_finite": self.z_iso_finite,
            "n_contacts": len(self.backbone),
            "n_rattlers": self.n_rattlers,
            "packing_fraction": self.packing_fraction,
            "relative_residual": self.relative_residual,
            "balance_floor": self.balance_floor,
            "pressure": self.pressure,
            "pressure_unit": self.pressure_unit,
            "energy": self.energy,
            "max_residual_force": self.max_residual_force,
            "box": np.asarray(self.box).tolist(),
            "area": self.area,
            "units": {
                "reduced_pressure": red,
                "pressure": "internal force/length",
                "pressure_unit": f"internal force/length per {red}",
                "energy": "internal energy",
                "max_residual_force": "internal force",
                "box": "internal length",
                "area": "internal length^2",
            },
        }


def packing_from_fields(source: str, **fields) -> Packing:
    """A :class:`Packing` of the fields a file reader found, checked as the constructor checks
    them, every message naming ``source`` (``packing key 'radii' in PATH has 2 non-positive values``).

    Parameters
    ----------
    source : str
        The file, for messages.
    **fields
        The constructor's keyword arguments (``positions``, ``radii``, ``box``, ``law``,
        ``law_params``, ``metadata``, ...); a field left out takes its default.

    Returns
    -------
    Packing
        The validated packing.

    Raises
    ------
    ValueError
        As :class:`Packing`.
    """
    obj = object.__new__(Packing)
    defaults = {"alpha": None, "epsilon": None, "metadata": {}, "law_params": {}}
    for name in Packing.__dataclass_fields__:
        object.__setattr__(obj, name, fields.get(name, defaults.get(name)))
    obj._validate(source=source)
    return obj


def resolve_law(source: str, found: dict | None, *, law, default: str | None, **params) -> dict:
    """The contact law of a file: what it carries, completed by what the caller gave.

    Parameters
    ----------
    source : str
        The file, for messages (``"LAMMPS file x.data"``).
    found : dict or None
        What the file carries: ``law`` and some of its parameters (None: nothing).
    law : str or None
        What the caller gave: the law's name (None: not given).
    default : str or None
        The law of a file that names none and a caller who gave none (the ``.npz`` format's
        ``"ohern"``); None: such a file is refused.
    **params
        What the caller gave of the law's parameters (None: not given).

    Returns
    -------
    dict
        ``law`` and ``law_params`` for :class:`Packing` (a parameter left out: the law's own).

    Raises
    ------
    ValueError
        No law anywhere (``default=None``), naming ``law=`` and ``--law``; or a value given
        that differs from the file's (a conflict: which one is right cannot be known).
    """
    found = dict(found or {})
    given = {k: v for k, v in (("law", law), *params.items()) if v is not None}
    for key, value in given.items():
        if key in found and not _same(value, found[key]):
            raise ValueError(
                f"{source} has {key} = {found[key]!r}, but {key}={value!r} was given; they conflict "
                f"(drop the argument to use the file's {key}, or rewrite the file)"
            )
    out = {**given, **found}
    if "law" not in out:
        if default is None:
            raise ValueError(
                f"{source} carries no contact law: pass law=... (API) or --law (CLI); one of {', '.join(sorted(LAWS))}"
            )
        out["law"] = default
    return {"law": out["law"], "law_params": {k: v for k, v in out.items() if k != "law"}}


def _same(given, stored) -> bool:
    """A given law parameter equals the file's (names exactly, numbers as floats)."""
    if isinstance(stored, str) or isinstance(given, str):
        return given == stored
    try:
        return float(given) == float(stored)
    except (TypeError, ValueError):
        return False


def _real_array(value, key, where) -> np.ndarray:
    """``value`` as a float64 array, refusing bool, complex, string and object data by name."""
    a = value if isinstance(value, np.ndarray) else None
    if a is None:
        try:
            a = np.asarray(value)
        except (TypeError, ValueError) as exc:  # ragged nested sequences
            raise ValueError(f"packing key {key!r}{where} is not a numeric array: {exc}") from None
    if a.dtype.kind not in "iuf":
        if a.dtype.kind == "O":
            try:
                return np.asarray(a, dtype=float)
            except (TypeError, ValueError):
                pass
        raise ValueError(
            f"packing key {key!r}{where} must hold real numbers, got dtype {a.dtype}"
            + (f" (e.g. {a.flat[0]!r})" if a.size else "")
        )
    return np.asarray(a, dtype=float)


def real_scalar(value, key, where) -> float:
    """A packing key's value as a finite float (a file's or the constructor's; shared with :mod:`granresp.io`).

    ``where`` completes the messages (``" in PATH"``, or ``""``): ``packing key 'alpha' in PATH
    must be a scalar, got shape (2,)``; bool, complex, string and object data are refused by name.

    Parameters
    ----------
    value : object
        The value read (a number or a size-1 array).
    key : str
        The key's name, for messages.
    where : str
        The location for messages (``" in PATH"`` or ``""``).

    Returns
    -------
    float
        The finite value.
    """
    a = _real_array(value, key, where)
    if a.size != 1:
        raise ValueError(f"packing key {key!r}{where} must be a scalar, got shape {a.shape}")
    x = float(a.reshape(()))
    if not np.isfinite(x):
        raise ValueError(f"packing key {key!r}{where} must be finite, got {x}")
    return x

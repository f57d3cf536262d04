"""Declarative scenes: a TOML file naming packings, physics, loads and observables.

The schema is documented in ``granresp/scenes/README.md``; commented examples
ship beside it. :func:`load_scene` reads and validates a file *before any work
starts*: an unknown key, a wrong type or an impossible combination raises
:class:`SceneError` naming the file, the key path (``loads[1].dR``) and what is
allowed. ``granresp run``/``plan`` turn it into exit code 2.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

from ..core.checks import SOLVERS
from ..core.packing import Packing
from ..jamming.protocol import MIN_N
from ..laws import DEFAULT as DEFAULT_LAW
from ..laws import LAWS as LAW_CLASSES
from ..laws import PARAMETER_NAMES, law_names, make_law
from ..response.boundary import BOUNDARIES, DEFAULT_BOUNDARY, Clamped, boundary_names
from ..response.loads import LOADS, scene_fields
from .observables import OBSERVABLES, option_choices, option_keys, option_rules

LAWS = tuple(law_names())
#: every parameter of every law: each is a key of [packings] (checked against the law named there)
LAW_PARAMETERS = PARAMETER_NAMES
BOXES = ("isotropic", "shear")


class SceneError(ValueError):
    """A scene file that cannot run: ``file: key.path: what is wrong; allowed: ...``.

    Parameters
    ----------
    source : str or path-like
        The scene file.
    path : str
        The key's dotted path (``loads[0].dR``; empty for the whole file).
    message : str
        What is wrong, and what is allowed.
    """

    def __init__(self, source, path, message):
        self.source, self.path, self.message = str(source), path, message
        super().__init__(f"{source}: {path or '<top level>'}: {message}")


# ---------------------------------------------------------------- schema
# Each table: key -> (type checker name, default).  ``REQ`` marks a required key.
REQ = object()

_NUM = "number"


def _is_number(v):
    # TOML has nan and inf: a number here is always finite
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


_TYPES = {
    "str": (lambda v: isinstance(v, str), "a string"),
    "bool": (lambda v: isinstance(v, bool), "true or false"),
    "int": (lambda v: isinstance(v, int) and not isinstance(v, bool), "an integer"),
    _NUM: (_is_number, "a finite number"),
    "numbers": (
        lambda v: isinstance(v, list) and len(v) > 0 and all(map(_is_number, v)),
        "a non-empty array of finite numbers",
    ),
    "strs": (
        lambda v: isinstance(v, list) and len(v) > 0 and all(isinstance(x, str) for x in v),
        "a non-empty array of strings",
    ),
    "ints": (
        lambda v: isinstance(v, list) and len(v) > 0 and all(isinstance(x, int) and not isinstance(x, bool) for x in v),
        "a non-empty array of integers",
    ),
    "vec2": (
        lambda v: isinstance(v, list) and len(v) == 2 and all(map(_is_number, v)),
        "an array of two finite numbers",
    ),
    "poly": (
        lambda v: (isinstance(v, str) and v in ("uniform", "bidisperse")) or (_is_number(v) and 0 <= v < 1),
        '"uniform", "bidisperse" or a relative width 0 <= w < 1',
    ),
    "num_or_auto": (lambda v: _is_number(v) or v == "auto", 'a finite number or "auto"'),
    "obs": (lambda v: isinstance(v, (bool, dict)), "true/false or a table of options"),
}

SCHEMA = {
    "scene": {
        "name": ("str", "scene"),
        "output": ("str", "granresp-out"),
        "cache": ("str", ""),
        "scheduler": ("str", ""),
        "description": ("str", ""),
    },
    "packings": {
        "n": ("int", None),
        "pressures": ("numbers", None),
        "realisations": ("int", 1),
        "seed": ("int", 0),
        "law": ("str", DEFAULT_LAW),
        "polydispersity": ("poly", "uniform"),
        **{name: (_NUM, None) for name in LAW_PARAMETERS},
        "box": ("str", "isotropic"),
        "files": ("strs", None),
    },
    "physics": {
        "prestress": ("bool", True),
        "boundary": ("str", DEFAULT_BOUNDARY.name),
        "clamp_radius": ("num_or_auto", "auto"),
        "solver": ("str", "auto"),
    },
    "observables": {k: ("obs", False) for k in OBSERVABLES},  # the observables' own options: observables.py
}


def load_keys(kind: str) -> dict:
    """The keys of a ``[[loads]]`` table of type ``kind``: ``type``, ``name``, ``prestress`` and the load's fields.

    Derived from the load's class (:func:`granresp.response.loads.scene_fields`): a field added to a
    load's dataclass is a scene key, with its type, default and range, with no edit here. Every load
    may override ``[physics] prestress`` for its own response (None: not given).
    """
    keys = {"type": ("str", REQ), "name": ("str", None)}
    keys.update({f.name: (f.kind, f.default) for f in scene_fields(LOADS[kind])})
    keys["prestress"] = ("bool", None)
    return keys


def _load_rules(kind: str) -> dict:
    """``{key: (predicate, what)}``: the range checks a load's fields carry, plus the load name's."""
    rules = {"name": (lambda v: v.strip() != "", "a non-empty string")}
    rules.update({f.name: f.rule for f in scene_fields(LOADS[kind]) if f.rule is not None})
    return rules


def schema_keys() -> list[str]:
    """Every key a scene may set, as a dotted path, sorted.

    ``scene.name``, ``packings.n``, ``physics.prestress``; ``observables.<observable>`` and its
    options ``observables.<observable>.<option>``; ``loads.<type>.<key>`` for each load type;
    ``accuracy.<target or option>``. ``tests/workflow/test_schema_keys.py`` shows that each one
    changes the plan or the result (or is a documented no-op): a key added here must act.
    """
    from .precision import OPTIONS, TARGETS

    keys = [f"{t}.{k}" for t in ("scene", "packings", "physics") for k in SCHEMA[t]]
    keys += [f"observables.{o}" for o in OBSERVABLES]
    keys += [f"observables.{o}.{k}" for o in OBSERVABLES for k in option_keys(o)]
    keys += [f"loads.{t}.{k}" for t in LOADS for k in load_keys(t)]
    keys += [f"accuracy.{k}" for k in (*TARGETS, *OPTIONS)]
    return sorted(keys)


def _check_table(src, path, table, spec, allowed_note=""):
    if not isinstance(table, dict):
        raise SceneError(src, path, f"must be a table, got {type(table).__name__}")
    out = {}
    for key, value in table.items():
        kp = f"{path}.{key}" if path else key
        if key not in spec:
            raise SceneError(src, kp, f"unknown key; allowed: {', '.join(sorted(spec))}{allowed_note}")
        kind = spec[key][0]
        ok, what = _TYPES[kind]
        if not ok(value):
            raise SceneError(src, kp, f"must be {what}, got {value!r} ({type(value).__name__})")
        out[key] = value
    for key, (_kind, default) in spec.items():
        if key not in out:
            if default is REQ:
                raise SceneError(src, f"{path}.{key}" if path else key, "is required")
            out[key] = copy.deepcopy(default)
    return out


#: (table path, key) -> (predicate, what it must be); checked after the types, on given values only
_RANGES = {
    ("packings", "seed"): (lambda v: v >= 0, ">= 0 (a random seed)"),
    ("scene", "name"): (lambda v: v.strip() != "", "a non-empty string"),
    ("scene", "output"): (lambda v: v.strip() != "", "a non-empty folder name"),
}


def _check_ranges(src, path, table, kind, given, rules=None):
    for key in given:
        rule = rules.get(key) if rules is not None else _RANGES.get((kind, key))
        if rule is not None and table[key] is not None and not rule[0](table[key]):
            raise SceneError(src, f"{path}.{key}", f"must be {rule[1]}, got {table[key]!r}")


def _choice(src, path, value, allowed):
    if value not in allowed:
        raise SceneError(src, path, f"must be one of {', '.join(map(repr, allowed))}, got {value!r}")


@dataclass(frozen=True)
class Scene:
    """A validated scene (plain dicts with every default filled in).

    Attributes
    ----------
    source : str
        The scene file (for messages).
    root : Path
        Its folder: ``packings.files`` are read relative to it.
    scene, packings, physics : dict
        The ``[scene]``, ``[packings]`` and ``[physics]`` tables (``granresp/scenes/README.md``).
    loads : tuple of dict
        The ``[[loads]]`` tables.
    observables : dict
        Observable name -> its options.
    accuracy : dict
        The ``[accuracy]`` precision targets (empty: none).
    """

    source: str
    root: Path
    scene: dict
    packings: dict
    physics: dict
    loads: tuple
    observables: dict = field(default_factory=dict)
    #: precision targets (``[accuracy]``, :mod:`granresp.workflow.precision`); empty: none
    accuracy: dict = field(default_factory=dict)

    @property
    def output(self) -> Path:
        """Output folder (``scene.output``; a relative path is taken from the current folder)."""
        return Path(self.scene["output"])

    @property
    def cache_dir(self) -> Path:
        """Stage cache (``scene.cache``, default ``<output>/cache``; relative: from the current folder).

        Entries are keyed by content (stage parameters and inputs), so scenes may
        share one: a shared cache lets them reuse each other's packings, and the
        jam ladder's rungs (``jam(n, 1e-5)`` passes through ``jam(n, 1e-4)``).
        """
        return Path(self.scene["cache"]) if self.scene["cache"].strip() else self.output / "cache"

    def load_names(self, kind=None):
        """The loads' names, in order.

        Parameters
        ----------
        kind : collection of str, optional
            Only the loads of these types.

        Returns
        -------
        list of str
            The names.
        """
        return [ld["name"] for ld in self.loads if kind is None or ld["type"] in kind]

    def load(self, name) -> dict:
        """The load table named ``name``.

        Parameters
        ----------
        name : str
            A load's name.

        Returns
        -------
        dict
            Its table, defaults filled in.
        """
        return next(ld for ld in self.loads if ld["name"] == name)

    def as_dict(self) -> dict:
        """The scene's tables as a dict.

        Returns
        -------
        dict
            ``scene``, ``packings``, ``physics``, ``loads``, ``observables`` (and ``accuracy``):
            the ``scene`` block of ``results.json``.
        """
        return {
            "scene": self.scene,
            "packings": self.packings,
            "physics": self.physics,
            "loads": list(self.loads),
            "observables": self.observables,
            **({"accuracy": self.accuracy} if self.accuracy else {}),
        }

    def with_realisations(self, r: int) -> Scene:
        """The same scene with ``r`` realisations per pressure (seeds ``seed ... seed + r - 1``).

        Parameters
        ----------
        r : int
            Realisations per pressure.

        Returns
        -------
        Scene
            The changed copy.
        """
        return dataclasses.replace(self, packings={**self.packings, "realisations": int(r)})


def _check_law_parameters(src, pk):
    """The law's parameters given in [packings]: each one the named law has, each in its range."""
    cls = LAW_CLASSES[pk["law"]]
    given = {k: pk[k] for k in LAW_PARAMETERS if pk[k] is not None}
    for key, value in given.items():
        if key not in cls.parameter_names():
            has = ", ".join(cls.parameter_names())
            raise SceneError(
                src, f"packings.{key}", f"law {pk['law']!r} has no parameter {key!r} (its parameters: {has})"
            )
        try:
            make_law(pk["law"], **{key: value})
        except ValueError as exc:
            raise SceneError(src, f"packings.{key}", str(exc)) from None


def law_parameters(packings: dict) -> dict:
    """The law parameters a scene's [packings] gives (``{name: value}``, those not given left out)."""
    return {k: packings[k] for k in LAW_PARAMETERS if packings.get(k) is not None}


def parse_scene(data: dict, source="<scene>", root=".") -> Scene:
    """Validate a scene given as a dict (the parsed TOML); see :func:`load_scene`.

    Parameters
    ----------
    data : dict
        The scene's tables.
    source : str
        Its name, for messages.
    root : str or path-like
        The folder ``packings.files`` are relative to.

    Returns
    -------
    Scene
        With every default filled in.

    Raises
    ------
    SceneError
        An unknown key, a value of the wrong type or an impossible combination.
    """
    src = source
    top = {"scene", "packings", "physics", "loads", "observables", "accuracy"}
    for k in data:
        if k not in top:
            raise SceneError(src, k, f"unknown top-level key; allowed: {', '.join(sorted(top))}")
    scene = _check_table(src, "scene", data.get("scene", {}), SCHEMA["scene"])
    _check_ranges(src, "scene", scene, "scene", data.get("scene", {}))
    if "packings" not in data:
        raise SceneError(src, "packings", "is required (n + pressures, or files)")
    pk = _check_table(src, "packings", data["packings"], SCHEMA["packings"])
    _check_ranges(src, "packings", pk, "packings", data["packings"])
    phys = _check_table(src, "physics", data.get("physics", {}), SCHEMA["physics"])
    _choice(src, "packings.law", pk["law"], LAWS)
    _choice(src, "packings.box", pk["box"], BOXES)
    _check_law_parameters(src, pk)
    _choice(src, "physics.boundary", phys["boundary"], boundary_names())
    _choice(src, "physics.solver", phys["solver"], SOLVERS)
    if _is_number(phys["clamp_radius"]) and phys["clamp_radius"] <= 0:
        raise SceneError(src, "physics.clamp_radius", f'must be > 0 (length) or "auto", got {phys["clamp_radius"]!r}')
    given = {k for k in data["packings"]}
    if pk["files"] is not None:
        clash = given & {"n", "pressures", "realisations", "seed", "polydispersity", "law", "box", *LAW_PARAMETERS}
        if clash:
            raise SceneError(
                src,
                f"packings.{sorted(clash)[0]}",
                "cannot be combined with packings.files (a file fixes its own packing); "
                "give either files or n + pressures",
            )
        base = Path(root)
        for i, f in enumerate(pk["files"]):
            _check_packing_file(src, f"packings.files[{i}]", f, base)
    else:
        for k in ("n", "pressures"):
            if pk[k] is None:
                raise SceneError(src, f"packings.{k}", "is required unless packings.files is given")
        if pk["n"] < MIN_N:
            raise SceneError(src, "packings.n", f"must be >= {MIN_N} (granresp.jamming.protocol.MIN_N), got {pk['n']}")
        if any(p <= 0 for p in pk["pressures"]):
            raise SceneError(src, "packings.pressures", f"must all be > 0, got {pk['pressures']}")
        if pk["realisations"] < 1:
            raise SceneError(src, "packings.realisations", f"must be >= 1, got {pk['realisations']}")
        pk["pressures"] = [float(p) for p in pk["pressures"]]

    raw_loads = data.get("loads", [])
    if not isinstance(raw_loads, list) or not all(isinstance(x, dict) for x in raw_loads):
        raise SceneError(src, "loads", "must be an array of tables ([[loads]] entries)")
    loads, names = [], set()
    for i, ld in enumerate(raw_loads):
        kp = f"loads[{i}]"
        if "type" not in ld:
            raise SceneError(src, f"{kp}.type", f"is required; allowed: {', '.join(LOADS)}")
        if not isinstance(ld["type"], str) or ld["type"] not in LOADS:
            raise SceneError(src, f"{kp}.type", f"must be one of {', '.join(map(repr, LOADS))}, got {ld['type']!r}")
        kind = ld["type"]
        ld = _check_table(src, kp, ld, load_keys(kind), allowed_note=f" (for type {kind!r})")
        _check_ranges(src, kp, ld, "load", raw_loads[i], _load_rules(kind))
        if LOADS[kind].local:
            if ld["boundary"] is None:
                ld["boundary"] = phys["boundary"]
            _choice(src, f"{kp}.boundary", ld["boundary"], boundary_names())
            clamps = BOUNDARIES[ld["boundary"]].held
            # the scene-wide R_c is the clamped loads' default; a boundary without a clamp has none
            if ld["clamp_radius"] is None and _is_number(phys["clamp_radius"]) and clamps:
                ld["clamp_radius"] = float(phys["clamp_radius"])
            if not clamps and "clamp_radius" in raw_loads[i]:
                raise SceneError(
                    src,
                    f"{kp}.clamp_radius",
                    f"only applies with a clamped boundary, not boundary = {ld['boundary']!r}",
                )
        # a load's own prestress is kept only where it differs from [physics]: the other loads' stage
        # keys stay those of a scene without the option
        if ld["prestress"] is None or ld["prestress"] == phys["prestress"]:
            del ld["prestress"]
        if ld["name"] is None:
            ld["name"] = ld["type"] if ld["type"] not in names else f"{ld['type']}_{i}"
        if ld["name"] in names:
            raise SceneError(src, f"{kp}.name", f"duplicate load name {ld['name']!r}; load names must be unique")
        names.add(ld["name"])
        loads.append(ld)

    obs_raw = _check_table(src, "observables", data.get("observables", {}), SCHEMA["observables"])
    obs = {}
    for k, v in obs_raw.items():
        if v is False:
            continue
        given = {} if v is True else v
        obs[k] = _check_table(src, f"observables.{k}", given, option_keys(k))
        _check_ranges(src, f"observables.{k}", obs[k], "obs", given, option_rules(k))
        for key, allowed in option_choices(k).items():
            _choice(src, f"observables.{k}.{key}", obs[k][key], allowed)
    if not obs:
        raise SceneError(src, "observables", f"no observable requested; set at least one of {', '.join(OBSERVABLES)}")
    _check_combinations(src, obs, loads, phys, pk)
    _check_one_fit(src, obs, obs_raw)
    acc = _check_accuracy(src, data["accuracy"], obs, pk) if "accuracy" in data else {}
    return Scene(
        source=str(source),
        root=Path(root),
        scene=scene,
        packings=pk,
        physics=phys,
        loads=tuple(loads),
        observables=obs,
        accuracy=acc,
    )


def _check_accuracy(src, table, obs, pk) -> dict:
    """``[accuracy]``: targets (95% half-widths > 0) on observables the scene computes, and the options."""
    from .precision import OPTIONS, TARGETS

    if not isinstance(table, dict):
        raise SceneError(src, "accuracy", f"must be a table, got {type(table).__name__}")
    if not table:
        raise SceneError(src, "accuracy", f"names no target; allowed: {', '.join(TARGETS)}")
    if pk["files"] is not None:
        raise SceneError(
            src, "accuracy", "needs packings made from n + pressures (realisations are added by seed), not files"
        )
    out = {"targets": {}, "batch": pk["realisations"], "max_realisations": OPTIONS["max_realisations"]}
    for key, v in table.items():
        kp = f"accuracy.{key}"
        if key in ("batch", "max_realisations"):
            if not _TYPES["int"][0](v) or v < 1:
                raise SceneError(src, kp, f"must be an integer >= 1, got {v!r}")
            out[key] = v
            continue
        if key not in TARGETS:
            raise SceneError(src, kp, f"unknown key; allowed: {', '.join([*TARGETS, *OPTIONS])}")
        T = TARGETS[key]
        if not _is_number(v) or v <= 0:
            raise SceneError(src, kp, f"must be a finite number > 0 (a 95% half-width), got {v!r}")
        if T.relative and v >= 1:
            raise SceneError(src, kp, f"is a relative half-width: must be < 1 (e.g. 0.05 for 5 %), got {v!r}")
        if not any(o in obs for o in T.needs):
            raise SceneError(
                src, kp, f"the scene does not compute it: needs observables.{' or observables.'.join(T.needs)}"
            )
        fit = obs.get("point_fit") or obs.get("fe_comparison")
        if key.startswith("point_fit_") and fit is not None and fit["n_bootstrap"] < 1:
            raise SceneError(
                src, kp, "the fit's interval is its bootstrap's: needs observables.point_fit.n_bootstrap >= 1, got 0"
            )
        if len(pk["pressures"]) < T.min_pressures:
            raise SceneError(src, kp, f"a fit over pressures needs >= {T.min_pressures} packings.pressures")
        out["targets"][key] = float(v)
    if not out["targets"]:
        raise SceneError(src, "accuracy", f"names no target; allowed: {', '.join(TARGETS)}")
    if pk["realisations"] < 2:
        raise SceneError(
            src,
            "packings.realisations",
            "must be >= 2 with [accuracy]: the first batch's spread sets the ensemble size",
        )
    if out["max_realisations"] < pk["realisations"]:
        raise SceneError(
            src,
            "accuracy.max_realisations",
            f"must be >= packings.realisations = {pk['realisations']}, got {out['max_realisations']}",
        )
    return out


def _check_combinations(src, obs, loads, phys, pk):
    by_type = {}
    for ld in loads:
        by_type.setdefault(ld["type"], []).append(ld["name"])
    names = [ld["name"] for ld in loads]
    for k in ("alpha", "u_perp", "fields", "force_network"):
        if k in obs:
            if not loads:
                raise SceneError(src, f"observables.{k}", "needs at least one [[loads]] entry to respond to")
            for j, nm in enumerate(obs[k].get("loads") or []):
                if nm not in names:
                    raise SceneError(
                        src, f"observables.{k}.loads[{j}]", f"unknown load {nm!r}; loads: {', '.join(names)}"
                    )
    if "bond_correlation" in obs:
        _check_bond_correlation(src, obs["bond_correlation"], by_type.get("dipole", []))
    for k, cls in OBSERVABLES.items():
        kind = cls.needs_load
        if k not in obs or kind is None:
            continue
        cand = by_type.get(kind, [])
        if not cand:
            raise SceneError(src, f"observables.{k}", f"needs a [[loads]] entry of type {kind!r}")
        nm = obs[k]["load"] or cand[0]
        if nm not in cand:
            raise SceneError(src, f"observables.{k}.load", f"must name a {kind} load ({', '.join(cand)}), got {nm!r}")
        obs[k]["load"] = nm
        ld = next(x for x in loads if x["name"] == nm)
        if kind == "point_force" and "prestress" in ld:
            raise SceneError(
                src,
                f"observables.{k}",
                f"load {nm!r} sets its own prestress, but the FE fit (granresp.fit_moduli) has no prestress option",
            )
        if kind == "point_force" and not BOUNDARIES[ld["boundary"]].held and pk.get("box") == "shear":
            raise SceneError(
                src,
                f"observables.{k}",
                "a periodic point fit needs rectangular cells, but packings.box "
                f'= "shear" makes sheared ones; give load {nm!r} boundary = "{Clamped.name}"',
            )
    if pk["files"] is None and ("point_fit" in obs or "fe_comparison" in obs) and pk["pressures"] is None:
        raise SceneError(src, "packings.pressures", "required by observables.point_fit")


def _check_one_fit(src, obs, raw):
    """``point_fit`` and ``fe_comparison`` together are one fit (the ``point_fit`` options, one stage):
    an ``fe_comparison`` option that differs would be ignored, so it is refused."""
    if "point_fit" not in obs or "fe_comparison" not in obs or not isinstance(raw["fe_comparison"], dict):
        return
    for k in raw["fe_comparison"]:
        if obs["fe_comparison"][k] != obs["point_fit"][k]:
            raise SceneError(
                src,
                f"observables.fe_comparison.{k}",
                f"is {obs['fe_comparison'][k]!r} but observables.point_fit.{k} is {obs['point_fit'][k]!r}: one fit "
                "serves both (the comparison figure is drawn from the point fit); give the option in point_fit only",
            )


def _check_bond_correlation(src, opts, dipoles):
    """``observables.bond_correlation``: ``load`` (one) or ``loads`` (several) dipole loads, default every one.

    Normalised in place to ``opts["loads"]`` (a list of names) with ``opts["load"] = None``.
    """
    kp = "observables.bond_correlation"
    if not dipoles:
        raise SceneError(src, kp, "needs a [[loads]] entry of type 'dipole'")
    if opts["load"] is not None and opts["loads"] is not None:
        raise SceneError(src, f"{kp}.load", "give either load (one dipole load) or loads (several), not both")
    names = [opts["load"]] if opts["load"] is not None else opts["loads"] or list(dipoles)
    for j, nm in enumerate(names):
        if nm not in dipoles:
            where = f"{kp}.load" if opts["load"] is not None else f"{kp}.loads[{j}]"
            raise SceneError(src, where, f"must name a dipole load ({', '.join(dipoles)}), got {nm!r}")
    if len(set(names)) != len(names):
        raise SceneError(src, f"{kp}.loads", f"names a load twice: {names}")
    opts["load"], opts["loads"] = None, list(names)


def _check_packing_file(src, kp, f, base):
    """A ``packings.files`` entry must name a readable, valid packing (read now, before any work)."""

    try:
        p = Path(f) if Path(f).is_absolute() else base / f
        exists = p.is_file()
    except (OSError, ValueError) as exc:  # e.g. an embedded NUL byte
        raise SceneError(src, kp, f"not a usable file name {f!r}: {exc}") from None
    if not exists:
        raise SceneError(src, kp, f"no such packing file: {f!r}")
    try:
        Packing.load(p)
    except ValueError as exc:
        raise SceneError(src, kp, f"not a valid packing file: {exc}") from None


def load_scene(path, override=None) -> Scene:
    """Read and validate a scene TOML file; raises :class:`SceneError` (a ``ValueError``).

    ``override``: ``{table: {key: value}}`` merged into the file's tables before validation
    (e.g. ``{"packings": {"n": 64}, "scene": {"output": "out"}}``: the benchmarks and tests run
    the example scenes small).

    Parameters
    ----------
    path : str or path-like
        The scene file (TOML, UTF-8).
    override : dict, optional
        ``{table: {key: value}}`` merged into the file's tables.

    Returns
    -------
    Scene
        The validated scene, with every default filled in.
    """
    path = Path(path)
    try:
        text = path.read_bytes().decode("utf-8")
    except FileNotFoundError:
        raise SceneError(path, "", "no such scene file") from None
    except IsADirectoryError:
        raise SceneError(path, "", "is a folder, not a scene file") from None
    except OSError as exc:
        raise SceneError(path, "", f"cannot read the scene file: {exc}") from None
    except UnicodeDecodeError as exc:
        raise SceneError(path, "", f"not a text (UTF-8) file, so not a TOML scene: {exc}") from None
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise SceneError(path, "", f"not valid TOML: {exc}") from None
    except RecursionError:
        raise SceneError(path, "", "not valid TOML: nested too deeply") from None
    for table, kv in (override or {}).items():
        data[table] = {**data.get(table, {}), **kv}
    return parse_scene(data, source=str(path), root=path.parent)


#: the example and validation scenes shipped with the package (``granresp/scenes/``)
SCENES = Path(__file__).resolve().parents[1] / "scenes"


def builtin_scenes() -> list[Path]:
    """The example scenes shipped in ``granresp/scenes/``.

    Returns
    -------
    list of Path
        The ``*.toml`` files, sorted.
    """
    return sorted(SCENES.glob("*.toml"))

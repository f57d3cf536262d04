"""Planner: a scene's observables → the minimal graph of stages.

The graph runs packing → contacts → linear system → responses →
coarse-graining → FE → fits → plots, but only the stages some requested
observable needs are planned: a moduli-only scene never coarse-grains, meshes
or fits; a distributions-only scene never touches the continuum; one
factorisation per packing (the ``system`` stage) serves all its loads.

:func:`plan` returns a :class:`Plan` whose stages carry their cache keys
(content hashes of parameters, dependency keys and code version), so the
runner and ``granresp plan`` agree on what is already done.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from ..core.formats import reader_for
from .cache import file_digest, stage_key
from .fingerprint import function_fingerprint
from .labels import group_label
from .observables import OBSERVABLES
from .scene import SceneError, law_parameters
from .stages import STAGES, stage_version


@dataclass
class Stage:
    """One planned stage execution."""

    name: str  # unique, e.g. "p=1e-02/s0/response:simple_shear" (pressure labels: group_label)
    kind: str  # registry kind (STAGES)
    label: str  # unit label ("p=1e-02/s0", "p=1e-02" or "scene")
    params: dict
    deps: list  # names of stages this one needs
    why: list  # observables / stages that need it
    key: str = ""

    @property
    def sub(self) -> str:
        """``kind`` plus its load/figure qualifier (``response:simple_shear``)."""
        return self.name.rsplit("/", 1)[-1]


@dataclass
class Unit:
    """One packing of the ensemble."""

    label: str
    pressure: float | None
    seed: int | None
    file: str | None


@dataclass
class Plan:
    """The stages a scene needs (:func:`plan`), in topological order.

    Attributes
    ----------
    scene : Scene
        The scene planned.
    units : list of Unit
        Its packings: label (``p=1e-02/s0``), pressure, seed or file.
    stages : dict
        Stage name -> :class:`Stage` (kind, unit label, parameters, dependencies, why, key).
    """

    scene: object
    units: list
    stages: dict = field(default_factory=dict)  # name -> Stage, in topological order

    def kinds(self) -> set:
        """The stage kinds planned.

        Returns
        -------
        set of str
            E.g. ``{"packing", "contacts", "system", "moduli"}``.
        """
        return {s.kind for s in self.stages.values()}

    def subs(self) -> set:
        """The stage kinds with their load or figure qualifier.

        Returns
        -------
        set of str
            E.g. ``{"packing", "response:simple_shear"}``.
        """
        return {s.sub for s in self.stages.values()}

    def for_label(self, label) -> list:
        """The stages of one unit.

        Parameters
        ----------
        label : str
            A packing's label (``p=1e-02/s0``), a pressure group's (``p=1e-02``) or ``"scene"``.

        Returns
        -------
        list of Stage
            Its stages, in topological order.
        """
        return [s for s in self.stages.values() if s.label == label]

    def groups(self) -> list:
        """Pressure groups: ``(group label, pressure, [unit labels])``.

        Returns
        -------
        list of tuple
            One ``(label, pressure, unit labels)`` per pressure (or ``"files"``), in the scene's order.
        """
        out = {}
        for u in self.units:
            g = _group(u)
            out.setdefault(g, (g, u.pressure, []))[2].append(u.label)
        return list(out.values())


def _group(u: Unit) -> str:
    return group_label(u.pressure) if u.file is None else "files"


def _unique_pressures(scene) -> None:
    """Refuse pressures that are given twice or would share a label (their results would overwrite each other)."""
    seen = {}
    for p in scene.packings["pressures"]:
        g = group_label(p)
        if g in seen:
            what = "is given twice" if seen[g] == p else f"and {seen[g]!r} have one label {g!r}"
            raise SceneError(scene.source, "packings.pressures", f"{p!r} {what}: give each pressure once")
        seen[g] = p


def make_units(scene) -> list:
    pk = scene.packings
    if pk["files"] is not None:
        out = []
        for i, f in enumerate(pk["files"]):
            p = Path(f) if Path(f).is_absolute() else scene.root / f
            out.append(Unit(label=f"file{i}:{p.stem}", pressure=None, seed=None, file=str(p.resolve())))
        return out
    _unique_pressures(scene)
    return [
        Unit(label=f"{group_label(p)}/s{pk['seed'] + r}", pressure=p, seed=pk["seed"] + r, file=None)
        for p in pk["pressures"]
        for r in range(pk["realisations"])
    ]


def _physics_params(scene):
    return {"prestress": scene.physics["prestress"], "solver": scene.physics["solver"]}


def plan(scene) -> Plan:
    """The minimal stage graph for ``scene`` (see module docstring).

    Parameters
    ----------
    scene : Scene
        A validated scene (:func:`granresp.workflow.load_scene`).

    Returns
    -------
    Plan
        The stages its observables need, and why.
    """
    P = Plan(scene=scene, units=make_units(scene))
    obs = scene.observables
    phys = _physics_params(scene)
    need = {}  # per-packing sub-stage -> why

    def want(sub, why):
        need.setdefault(sub, [])
        if why not in need[sub]:
            need[sub].append(why)

    def want_response(load, why):
        want(f"response:{load}", why)
        want("system", f"response:{load}")
        want("contacts", "system")

    if scene.accuracy:
        want("contacts", "accuracy (Δz of the finite-size indicator)")
    for name, cls in OBSERVABLES.items():
        if name in obs:
            cls.needs(scene, obs[name], want, want_response)
    fits = [k for k, cls in OBSERVABLES.items() if cls.fit and k in obs]  # one fit serves them all
    fit_load = obs[fits[0]]["load"] if fits else None

    # the per-packing stages after the packing, in registry order (a per-load kind once per load)
    order = [
        sub
        for kind, sd in STAGES.items()
        if sd.scope == "packing" and sd.params is not None
        for sub in ([f"{kind}:{n}" for n in scene.load_names()] if sd.per_load else [kind])
    ]
    for u in P.units:
        if u.file is None:
            pp = {
                "n": scene.packings["n"],
                "pressure": u.pressure,
                "seed": u.seed,
                "law": scene.packings["law"],
                "polydispersity": scene.packings["polydispersity"],
                "alpha": scene.packings["alpha"],
                # the law's other parameters, only where given (the keys of scenes before them stand)
                **{k: v for k, v in law_parameters(scene.packings).items() if k != "alpha"},
            }
            if scene.packings.get("box", "isotropic") != "isotropic":  # the default is left out of the key
                pp["box"] = scene.packings["box"]
        else:
            # the file's bytes and the code of its reader (the formats are not in the stages' code)
            pp = {"file": u.file, "sha256": file_digest(u.file), "reader": function_fingerprint(reader_for(u.file))}
        why_pk = sorted(set(need) | ({f"fe_fit:{fit_load}"} if fit_load else set()))
        _add(P, Stage(f"{u.label}/packing", "packing", u.label, pp, [], why_pk or ["every stage"]))
        for sub in order:
            if sub not in need:
                continue
            kind, _, load = sub.partition(":")
            params, deps = STAGES[kind].params(scene, need, phys, load)
            _add(P, Stage(f"{u.label}/{sub}", kind, u.label, params, [f"{u.label}/{d}" for d in deps], need[sub]))
    # ensemble (per pressure) stages
    if fit_load:
        opts = dict(obs[fits[0]])
        for g, _p, labels in P.groups():
            why = [f"observables.{k}" for k in fits]
            _add(
                P,
                Stage(
                    f"{g}/fe_fit:{fit_load}",
                    "fe_fit",
                    g,
                    {
                        "load": scene.load(fit_load),
                        "opts": opts,
                        **phys,
                        "figure": any(OBSERVABLES[k].fit_figure for k in fits),
                    },
                    [f"{lb}/packing" for lb in labels],
                    why,
                ),
            )
    # scene-level figures (the fe_comparison figure is written by fe_fit, which holds the fit), each drawn
    # once from the observables that name it
    figs = {}
    for k, cls in OBSERVABLES.items():
        if k in obs and cls.figure:
            figs.setdefault(cls.figure, []).append(k)
    figs = [(f"plot:{f}", _FIGURE_DEPS[f](P, scene), f"observables.{'/'.join(ks)}") for f, ks in figs.items()]
    for name, deps, why in figs:
        _add(P, Stage(f"scene/{name}", "plot", "scene", {"figure": name, "obs": obs}, deps, [why]))
    return P


def _force_network_deps(P, scene):
    first = [lbs[0] for _g, _p, lbs in P.groups()]
    loads = scene.observables["force_network"].get("loads") or scene.load_names()
    return [f"{lb}/response:{ld}" for lb in first for ld in loads] + [f"{lb}/packing" for lb in first]


#: the stages each scene figure (an observable's ``figure``) reads
_FIGURE_DEPS = {
    "moduli": lambda P, scene: [s for s in P.stages if s.endswith(("/moduli", "/contacts"))],
    "distributions": lambda P, scene: [s for s in P.stages if "/response:" in s],
    "rings": lambda P, scene: [s for s in P.stages if "/rings:" in s],
    "force_network": _force_network_deps,
}


def _add(P: Plan, st: Stage):
    if STAGES[st.kind].writes_files:
        # where its files go is part of what it computes: two outputs sharing a cache get one entry each
        st.params = {**st.params, "output": str(Path(P.scene.output).resolve())}
    st.key = stage_key(st.sub, st.params, [P.stages[d].key for d in st.deps], stage_version(st.kind))
    st.lineage = {st.kind: stage_version(st.kind)}  # its own kind first
    for d in st.deps:
        st.lineage.update(P.stages[d].lineage)
    P.stages[st.name] = st


def _mb(b: float) -> str:
    return f"{b / 1e6:.0f} MB" if b >= 1e6 else f"{b / 1e6:.1f} MB"


def _compile_line(E) -> str:
    """numba's cache of granresp's kernels: warm, or what a first run adds once to compile them."""
    cached, total = E.kernels
    if not total:
        return "  numba cache: unknown state; a first run on this machine also compiles the kernels (once)"
    if cached == total:
        return f"  numba cache: all {total} compiled kernels cached (nothing to compile)"
    return (
        f"  numba cache: {total - cached} of {total} kernels not compiled yet: a run using them compiles them once, "
        f"~{E.compile_cpu:.0f} CPU s more (not in the figures above; later runs load them from the cache)"
    )


def describe(P: Plan, cache=None, workers: int | None = None) -> str:
    """Human-readable plan: the stages that would run, why, and what they are estimated to cost.

    ``workers``: the local worker processes the wall-time estimate is for (default: the cores, as
    ``granresp run``). Costs come from :func:`granresp.workflow.costs.estimate`.

    Parameters
    ----------
    P : Plan
        The plan (:func:`plan`).
    cache : Cache, optional
        The cache whose entries count as done (cost 0).
    workers : int, optional
        Local worker processes of the wall-time estimate.

    Returns
    -------
    str
        What ``granresp plan`` prints.
    """
    import os

    from .costs import estimate, wall

    E = estimate(P, cache)
    workers = workers or os.cpu_count() or 1
    sc = P.scene
    lines = [
        f"scene {sc.scene['name']!r} ({sc.source}) -> {sc.output.resolve()}",
        f"{len(P.units)} packing(s): " + ", ".join(u.label for u in P.units[:6]) + (" ..." if len(P.units) > 6 else ""),
    ]
    done = total = 0
    seen = {}
    for st in P.stages.values():
        tmpl = (STAGES[st.kind].scope, st.sub)
        seen.setdefault(tmpl, []).append(st)
    cur = None
    lines.append(f"  {'stage':<28} {'count':<4} {'est. CPU':>10} {'est. peak':>10}  what")
    for (scope, sub), sts in seen.items():
        if scope != cur:
            cur = scope
            lines.append({"packing": "per packing:", "pressure": "per pressure group:", "scene": "per scene:"}[scope])
        cpu = sum(E.stages[s.name].cpu for s in sts)
        mem = max(E.stages[s.name].mem for s in sts)
        cached = None
        if cache is not None and STAGES[sts[0].kind].cached:
            cached = sum(cache.has(s.sub, s.key) for s in sts)
            done += cached
        total += len(sts)
        state = "" if cached is None else f"  [cached {cached}/{len(sts)}]"
        lines.append(f"  {sub:<28} x{len(sts):<3} {cpu:>8.2f} s {_mb(mem):>10}  {STAGES[sts[0].kind].does}")
        lines.append(f"  {'':<28}      why: {', '.join(sts[0].why)}{state}")
    skipped = [k for k in STAGES if k not in P.kinds()]
    if skipped:
        lines.append("not planned (no observable needs them): " + ", ".join(skipped))
    if cache is not None:
        lines.append(f"{done} of {total} stage results already cached in {cache.root} (estimated at 0 s)")
    ref = E.factor
    lines += [
        f"estimated on this machine (calibration: {ref:.2f} x the reference machine's CPU time; cost laws of "
        "granresp/workflow/costs.json):",
        f"  CPU {E.cpu + E.startup_cpu:.1f} s in the stages still to run (with {E.startup_cpu:.1f} s per process for "
        f"loading the compiled kernels), and {E.process_cpu:.1f} s starting the process (Python and import granresp)",
        f"  wall {wall(P, E, 1):.1f} s with 1 worker, {wall(P, E, workers):.1f} s with {workers} workers, from the "
        f"command to its end (idle machine: {E.process_cpu:.1f} s process start, then packings in plan order on the "
        "first free worker, the pressure groups, the figures)",
        _compile_line(E),
        f"  peak memory {_mb(E.peak_mem())} per worker process ({_mb(E.baseline_mem)} of it the imported "
        f"package), {_mb(workers * E.peak_mem())} for {workers} workers",
    ]
    if sc.accuracy:
        acc = sc.accuracy
        top = estimate(plan(sc.with_realisations(acc["max_realisations"])), cache)
        lines += [
            "precision targets ([accuracy], 95% half-widths): "
            + ", ".join(f"{k} = {t:g}" for k, t in acc["targets"].items()),
            f"  realisations: a first batch of {sc.packings['realisations']} per pressure, then batches of "
            f"{acc['batch']} until every target is reached (the spread of each batch sets how many: ~R (h/t)^2), "
            f"at most {acc['max_realisations']}",
            f"  the estimates above are for the first batch; at max_realisations: CPU {top.cpu:.1f} s",
        ]
    return "\n".join(lines)

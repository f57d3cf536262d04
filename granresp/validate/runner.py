"""``granresp validate``: run the validation studies and write ``DIR/REPORT.md`` with the claims table.

The studies are scenes (``granresp/scenes/validate_*.toml`` with N, pressures
and realisations set by the mode), run through :func:`granresp.workflow.runner.run_scene`
— one scene per pressure, so a pressure that cannot be jammed is recorded and
reported rather than fatal — each with its output folder under ``DIR/runs/`` and
all with one stage cache, ``DIR/runs/cache``, so packings and ladder rungs are
shared between pressures. A rerun therefore recomputes nothing: every jam,
factorisation-dependent result, fit and figure is served from the cache; the
cost-of-accuracy studies (:mod:`granresp.validate.accuracy`) keep theirs in
``DIR/runs/accuracy/cache``. The claims (:mod:`granresp.validate.claims`,
:mod:`granresp.validate.statistics`) and figures (:mod:`granresp.validate.figures`) are then
recomputed from the cached results.

The modes' sizes: :mod:`granresp.validate.modes` (:data:`MODES`); wall times of each
mode: validation/benchmarks/RESULTS.md, section 'Validation modes: wall time'. The scenes:
:mod:`granresp.validate.scenes`; what is read off them: :mod:`granresp.validate.data`.
This module holds :class:`Runner` (runs a scene, records failures and keeps the packings
that could be made) and :func:`run_validation` (the whole report).

Units: Hertz packings, pressure and moduli in ``E* <R>`` — the paper's unit
(``E*`` the effective Young modulus of the contact law
``f = (4/3) E* sqrt(R*) δ^{3/2}``, ``<R>`` the mean radius), so the conversion
factor to the paper's units is 1; lengths in mean diameters ``<d>``;
displacements per unit strain ``u/γ`` in ``<d>``. Harmonic control: pressure
and moduli in units of the spring constant ``k``.
"""

from __future__ import annotations

import json
import logging
import os
import platform
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from ..core import jsonio
from ..core.errors import GranrespError, UnstablePackingError
from ..jamming.compiled_lbfgs import share_cores
from ..workflow import stages as workflow_stages
from ..workflow.cache import Cache
from ..workflow.fingerprint import function_fingerprint
from ..workflow.planner import plan
from ..workflow.runner import run_scene
from ..workflow.stages import STAGES, packing_from_state
from .accuracy import accuracy_study
from .claims import compute_claims
from .cpu import cpu_seconds, record_cpu
from .data import hertz_data, moduli_data, packings_of, stage_values
from .figures import make_figures
from .modes import MODES
from .outlook import outlook_data
from .report import write_report
from .scenes import exponential_scene, files_scene, harmonic_scene, hertz_crystal, hertz_scene
from .studies import P_MIN, statistics_study

__all__ = ["Runner", "run_validation"]

log = logging.getLogger("granresp.validate.runner")


# ---------------------------------------------------------------- running
@dataclass
class Runner:
    """Runs scenes, records what executed and which pressures failed (persisted, so reruns skip them)."""

    workers: int | None
    scheduler: str | None
    quiet: bool
    executed: list = field(default_factory=list)
    failures: dict = field(default_factory=dict)
    seconds: dict = field(default_factory=dict)

    def run(self, scene, tag: str, keep_jammed=None):
        """Run ``scene``; returns its plan, or None if it failed (now or in an earlier run).

        ``keep_jammed(files) -> scene``: if some packings could not be made, run that scene on
        the packings that were (read from this scene's cache) instead of losing the pressure.
        """

        marker = scene.output / "FAILED.json"
        if marker.exists():
            self.failures[tag] = json.loads(marker.read_text())["error"]
            return self._kept(scene, tag, keep_jammed)
        t0, c0 = time.perf_counter(), cpu_seconds()
        try:
            res = run_scene(scene, workers=self.workers, scheduler=self.scheduler, quiet=True)
        except GranrespError as exc:
            # a packing that cannot be jammed/balanced at this pressure: report it, do not retry on rerun
            msg = f"{type(exc).__name__}: {exc}"
            scene.output.mkdir(parents=True, exist_ok=True)
            jsonio.write(marker, {"error": msg})
            self.failures[tag] = msg
            log.warning("%s failed: %s", tag, msg)
            return self._kept(scene, tag, keep_jammed)
        dt = time.perf_counter() - t0
        self.seconds[tag] = dt
        record_cpu(scene.output, cpu_seconds() - c0, sum(n.endswith("/packing") for n, _ in res.executed))
        self.executed += [(f"{tag}:{n}", s) for n, s in res.executed]
        if not self.quiet:
            print(f"  {tag}: {len(res.executed)} stages executed, {dt:.1f} s", flush=True)
        return plan(scene)

    def _kept(self, scene, tag, keep_jammed):
        """The packings of a failed scene that were made (cached), as files, run by ``keep_jammed``."""

        if keep_jammed is None:
            return None
        P, cache = plan(scene), Cache(scene.cache_dir)
        stages = [st for st in P.stages.values() if st.kind == "packing"]
        # the run stopped at the first failure: jam the packings it had not reached, one by one,
        # keeping each in the scene's cache and recording those that cannot be made (not retried)
        failed_file = scene.output / "FAILED_packings.json"
        failed = json.loads(failed_file.read_text()) if failed_file.exists() else {}
        todo = [st for st in stages if st.label not in failed and not cache.has(st.sub, st.key)]

        def keep(st, ok, value):  # as each finishes: an interrupted run loses only those in flight
            if ok:
                cache.put(st.sub, st.key, value, lineage=st.lineage)
                self.executed.append((f"{tag}:{st.name}", 0.0))
            else:
                failed[st.label] = value
                jsonio.write(failed_file, failed)

        if todo:
            workers = self.workers or os.cpu_count() or 1
            if workers == 1:
                for st in todo:
                    keep(st, *_try_packing(st.params, cache.root))
            else:
                with ProcessPoolExecutor(max_workers=workers, initializer=share_cores, initargs=(workers,)) as ex:
                    futs = {ex.submit(_try_packing, st.params, cache.root): st for st in todo}
                    for fu in as_completed(futs):
                        keep(futs[fu], *fu.result())
            jsonio.write(failed_file, failed)
        files, saddles = [], {}
        prestress = bool(scene.physics.get("prestress", True))
        # the stability screen costs a factorisation a packing: done once, remembered by cache key
        screened_file = scene.output / "screened.json"
        screened = json.loads(screened_file.read_text()) if screened_file.exists() else {}
        for st in stages:
            hit, state = cache.get(st.sub, st.key)
            if hit:
                pk = packing_from_state(state)
                if st.key not in screened:
                    screened[st.key] = _not_a_minimum(pk, prestress)
                if screened[st.key]:  # a force-balanced saddle: every response of it would fail (or be wrong)
                    saddles[st.label] = screened[st.key]
                    continue
                f = scene.output / "jammed" / (st.label.replace("/", "_").replace("=", "") + ".npz")
                if not f.exists():
                    pk.save(f)
                files.append(f)
        first = self.failures[tag]
        if failed or saddles:
            parts = []
            if failed:
                parts.append(
                    f"{len(failed)} of {len(stages)} packings could not be made "
                    f"({'; '.join(f'{k}: {v[:160]}' for k, v in sorted(failed.items()))})"
                )
            if saddles:
                parts.append(
                    f"{len(saddles)} of {len(stages)} are saddles, not packings, and are left out "
                    f"({'; '.join(f'{k}: {v[:160]}' for k, v in saddles.items())})"
                )
            self.failures[tag] = "; ".join(parts) + f"; the report uses the {len(files)} others"
        else:  # the jam that stopped the ensemble run succeeded when retried alone
            self.failures[tag] = (
                f"the ensemble run stopped at: {first[:200]}; retried one by one, all "
                f"{len(files)} packings were made and are used"
            )
        jsonio.write(screened_file, screened)
        kept = dict(files=[str(f) for f in files], note=self.failures[tag])
        jsonio.write(scene.output / "kept.json", kept)
        if len(files) < 2:
            return None
        return self.run(keep_jammed(files), f"{tag} ({len(files)} jammed)")

    def kept(self, scene, tag, keep_jammed):
        """Without computing: the plan of the scene :meth:`run` made of a failed ``scene``'s usable
        packings, if all its stages are cached (else None); its note joins :attr:`failures`."""
        f = scene.output / "kept.json"
        if not f.exists():
            return None
        kept = json.loads(f.read_text())
        if len(kept["files"]) < 2:
            return None
        P = plan(keep_jammed([Path(x) for x in kept["files"]]))
        cache = Cache(P.scene.cache_dir)
        if not all(
            cache.has(st.sub, st.key) for st in P.stages.values() if st.kind != "plot" and STAGES[st.kind].cached
        ):
            return None
        self.failures[tag] = kept["note"]
        return P


def _not_a_minimum(pk, prestress: bool) -> str:
    """Why ``pk`` is no energy minimum (its dynamical matrix is not positive definite), or ""."""
    from ..linalg.system import linear_system

    try:
        linear_system(pk, prestress=prestress, solver="direct")
    except UnstablePackingError as exc:
        return f"{type(exc).__name__}: {exc}"
    finally:
        pk.__dict__.pop("_linear_systems", None)  # the factorisation is not kept
    return ""


def _try_packing(params, cache_root=None):
    """``(True, packing state)`` or ``(False, error message)`` (top-level: runs in a worker process)."""

    try:
        return True, workflow_stages.run_packing(params, cache=Cache(cache_root) if cache_root is not None else None)
    except GranrespError as exc:
        return False, f"{type(exc).__name__}: {exc}"


# ---------------------------------------------------------------- entry point
def run_validation(mode: str = "quick", out="validation/report", scheduler=None, quiet=False, workers=None) -> Path:
    """Run the validation studies of ``mode`` and write ``out/REPORT.md``; returns its path.

    Parameters
    ----------
    mode : {"smoke", "quick", "partial", "full"}
    out : path
        Output folder (created): ``REPORT.md``, ``figures/*.png|pdf``, ``claims.json``,
        ``provenance.json`` and the caches under ``runs/``.
    scheduler : str, optional
        Dask scheduler address: packings run on that cluster.
    quiet : bool
        No progress output.
    workers : int, optional
        Local processes (default: the mode's, else all cores).

    Returns
    -------
    Path
        ``out/REPORT.md``.
    """

    if mode not in MODES:
        raise ValueError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    M = MODES[mode]
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    runs = out / "runs"
    cache = runs / "cache"
    t0 = time.perf_counter()
    R = Runner(workers=workers if workers is not None else M.workers, scheduler=scheduler, quiet=quiet)
    say = (lambda *a: None) if quiet else (lambda *a: print(*a, flush=True))

    say(f"granresp validate --{mode}: main Hertz ensemble")
    split = M.n_local != M.n_global
    glob, loc = {}, {}
    for p in M.pressures:
        if split:
            fo = runs / f"hertz_global_N{M.n_global}" / f"p{p:.0e}"
            Pg = R.run(
                hertz_scene(fo, M.n_global, p, M.realisations, M.n_bootstrap, "global", M.n_ratio, cache=cache),
                f"hertz-global p={p:.0e}",
                keep_jammed=lambda fs, fo=fo, p=p: hertz_scene(
                    fo / "kept", M.n_global, p, 0, M.n_bootstrap, "global", M.n_ratio, fs, cache=cache
                ),
            )
            fo = runs / f"hertz_local_N{M.n_local}" / f"p{p:.0e}"
            Pl = R.run(
                hertz_scene(fo, M.n_local, p, M.realisations, M.n_bootstrap, "local", M.n_ratio, cache=cache),
                f"hertz-local p={p:.0e}",
                keep_jammed=lambda fs, fo=fo, p=p: hertz_scene(
                    fo / "kept", M.n_local, p, 0, M.n_bootstrap, "local", M.n_ratio, fs, cache=cache
                ),
            )
            if Pg is not None:
                glob[p] = hertz_data(Pg, local=False, glob=True)
            if Pl is not None:
                loc[p] = hertz_data(Pl, local=True, glob=False)
        else:
            folder = runs / f"hertz_N{M.n_global}" / f"p{p:.0e}"
            Pb = R.run(
                hertz_scene(folder, M.n_global, p, M.realisations, M.n_bootstrap, "both", M.n_ratio, cache=cache),
                f"hertz p={p:.0e}",
                keep_jammed=lambda fs, folder=folder, p=p: hertz_scene(
                    folder / "kept", M.n_global, p, 0, M.n_bootstrap, "both", M.n_ratio, fs, cache=cache
                ),
            )
            if Pb is not None:
                glob[p] = loc[p] = hertz_data(Pb, local=True, glob=True)

    sizes = {}
    if M.size_series:
        say("finite-size series: " + ", ".join(f"N = {n}" for n in M.size_series))
    for n in M.size_series:
        for p in (q for q in M.pressures if q >= 1e-5):
            fo = runs / f"hertz_size_N{n}" / f"p{p:.0e}"
            Ps = R.run(
                hertz_scene(fo, n, p, M.size_realisations, M.n_bootstrap, "global", M.n_ratio, cache=cache),
                f"hertz-size N={n} p={p:.0e}",
                keep_jammed=lambda fs, fo=fo, p=p, n=n: hertz_scene(
                    fo / "kept", n, p, 0, M.n_bootstrap, "global", M.n_ratio, fs, cache=cache
                ),
            )
            if Ps is not None:
                sizes.setdefault(n, {})[p] = hertz_data(Ps, local=False, glob=False)

    say("controls: harmonic law, unstressed network, crystal")
    harm = {}
    for p in M.harmonic_pressures:
        Ph = R.run(
            harmonic_scene(
                runs / f"harmonic_N{M.harmonic_n}" / f"p{p:.0e}", M.harmonic_n, p, M.harmonic_realisations, cache=cache
            ),
            f"harmonic p={p:.0e}",
        )
        if Ph is not None:
            harm[p] = moduli_data(Ph)
    # unstressed network on the very packings of the global ensemble (as files: one jam, two matrices)
    files = []
    for p, g in glob.items():
        for s, pk in enumerate(g["packings"]):
            f = runs / "packings" / f"hertz_N{pk.n}_p{p:.0e}_s{s}.npz"
            if not f.exists():
                pk.save(f)
            files.append(f)
    uns = {}
    if files:
        Pu = R.run(files_scene(runs / "unstressed", files, "unstressed", prestress=False, cache=cache), "unstressed")
        if Pu is not None:
            uns = moduli_data(Pu)
    cfiles = []
    for ov in M.crystal_overlaps:
        f = runs / "packings" / f"crystal_{M.crystal_cells}x{M.crystal_cells}_overlap{ov:.0e}.npz"
        if not f.exists():
            hertz_crystal(M.crystal_cells, ov).save(f)
        cfiles.append(f)
    Pc = R.run(files_scene(runs / "crystal", cfiles, "crystal", prestress=True, cache=cache), "crystal")
    cry = moduli_data(Pc) if Pc is not None else {}

    say("the paper's outlook (ii): the exponential law")
    outlook = {}
    for beta, refs in M.outlook_ladders:
        for u in refs:
            fo = runs / f"exponential_N{M.outlook_n}" / f"beta{beta:g}_delta_ref{u:g}"
            Po = R.run(
                exponential_scene(fo, M.outlook_n, beta, u, M.outlook_realisations, cache=cache),
                f"exponential beta={beta:g} delta_ref={u:g}",
                keep_jammed=lambda fs, fo=fo, beta=beta, u=u: exponential_scene(
                    fo / "kept", M.outlook_n, beta, u, 0, fs, cache=cache
                ),
            )
            if Po is not None:
                outlook.setdefault(beta, []).append(
                    outlook_data(packings_of(Po), list(stage_values(Po, "moduli").values()))
                )

    say("what accuracy costs in time")
    acc = accuracy_study(M, glob, loc, out / "runs" / "accuracy", R)
    say("statistics against realisations and N (subsamples of the ensembles above)")
    series = {**sizes, M.n_global: glob}
    if loc and M.n_local != M.n_global:
        series[M.n_local] = loc
    series = {n: s for n, s in series.items() if sum(p >= P_MIN for p in s) >= 2}
    stats = statistics_study(series, loc, quick=M.name == "smoke", pointfit=acc.get("pointfit_R")) if series else None

    say("claims, figures, report")
    data = dict(
        mode=M,
        glob=glob,
        loc=loc,
        sizes=sizes,
        harmonic=harm,
        unstressed=uns,
        crystal=cry,
        outlook=outlook,
        accuracy=acc,
        statistics=stats,
        failures=R.failures,
    )
    claims = compute_claims(data)
    # figures are a pure function of the cached results and the figure code: redraw them only when
    # a stage ran or that code changed, so a rerun recomputes nothing (drawing time:
    # validation/benchmarks/RESULTS.md, section 'Validation modes: wall time')
    index = out / "figures" / "figures.json"
    stamp, code = out / "figures" / "code.json", function_fingerprint(make_figures)
    same_code = stamp.exists() and json.loads(stamp.read_text()).get("make_figures") == code
    figs = json.loads(index.read_text()) if index.exists() and not R.executed and same_code else None
    if figs is None or not all(Path(f).exists() for fs in figs.values() for f in fs):
        figs = make_figures(data, out / "figures")
        jsonio.write(index, figs)
        jsonio.write(stamp, {"make_figures": code})
    seconds = time.perf_counter() - t0
    # every run that built this folder: the first one (from scratch) is the cost of the report
    old = out / "provenance.json"
    history = json.loads(old.read_text()).get("history", []) if old.exists() else []
    history.append(
        dict(
            date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
            seconds=round(seconds, 1),
            executed=len(R.executed),
            mode=mode,
        )
    )
    prov = dict(
        mode=mode,
        seconds=seconds,
        history=history,
        executed=[[n, s] for n, s in R.executed],
        failures=R.failures,
        scene_seconds=R.seconds,
        machine=f"{platform.machine()} {platform.python_version()}",
        scheduler=scheduler,
        date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
    )
    jsonio.write(out / "provenance.json", prov)
    report = write_report(out, data, claims, figs, prov)
    say(f"wrote {report} ({seconds:.0f} s, {len(R.executed)} stages executed)")
    return report

"""Execute a planned scene through the cache, on a local pool or a Dask cluster.

Per-packing stages run as one task per packing (``concurrent.futures``
process pool by default; ``dask.distributed`` via ``Client.get_executor()``
when a scheduler address is given). Within a task stages are evaluated lazily:
a stage whose cache entry is valid is read, not run, and its inputs are not
even computed. Ensemble stages (per pressure) and figures follow. Every run
records the stages it executed (:attr:`RunResult.executed`) — the hook the
tests use to check the planner and the cache.
"""

from __future__ import annotations

import logging
import os
import time
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from tqdm.auto import tqdm

from ..core.errors import RunInterruptedError
from ..jamming.compiled_lbfgs import share_cores
from . import precision
from .cache import Cache
from .fingerprint import platform_tag
from .planner import plan as make_plan
from .report import append_accuracy, unstable_summary, write_results
from .scene import SceneError
from .stages import STAGES, packing_from_state, stage_version, written_files

log = logging.getLogger("granresp.workflow.scene")


@dataclass
class RunResult:
    """What a run of a scene did and wrote (:func:`run_scene`).

    Attributes
    ----------
    output : Path
        The output folder.
    report : Path
        Its ``report.md``.
    results : dict
        The content of ``results.json`` (``values``, ``units``, ``files``, ``provenance``).
    executed : list of (str, float)
        The stages executed (name, seconds); cached ones are not listed.
    cpu : dict
        Stage name -> exclusive CPU seconds.
    """

    output: Path
    report: Path
    results: dict
    executed: list = field(default_factory=list)  # [(stage name, seconds)]
    cpu: dict = field(default_factory=dict)  # stage name -> exclusive CPU seconds (time.process_time)

    @property
    def executed_kinds(self) -> set:
        """The stage kinds executed (``{"packing", "moduli", ...}``; empty for a rerun of a finished scene)."""
        return {n.rsplit("/", 1)[-1].split(":")[0] for n, _ in self.executed}


class _Evaluator:
    """Lazy, cached evaluation of the stages of one label (packing or group)."""

    def __init__(self, P, cache: Cache, out: Path, progress=False):
        self.P, self.cache, self.out, self.progress = P, cache, out, progress
        self.mem, self.executed = {}, []
        #: exclusive CPU seconds (``time.process_time``, this process, every thread) of each executed stage:
        #: a stage's own work, not that of the inputs it computed on the way
        self.cpu = {}
        self._child_cpu = [0.0]  # CPU of the stages computed inside the one being computed (a stack)

    def get(self, name):
        if name in self.mem:
            return self.mem[name]
        st = self.P.stages[name]
        cached, writes = STAGES[st.kind].cached, STAGES[st.kind].writes_files
        if cached:
            # a file-writing stage's entry is a hit only while its files are the ones it wrote (their
            # SHA-256, checked by Cache.get) and lie in this run's output folder
            hit, value = self.cache.get(st.sub, st.key, files=written_files if writes else None)
            if hit and all(Path(f).is_relative_to(self.out) for f in written_files(value) if writes):
                self.mem[name] = value
                return value
        t0, c0 = time.perf_counter(), time.process_time()
        self._child_cpu.append(0.0)
        try:
            value = self._compute(st)
        finally:
            inner = self._child_cpu.pop()
        dt, cpu = time.perf_counter() - t0, time.process_time() - c0
        self._child_cpu[-1] += cpu
        self.cpu[name] = cpu - inner
        self.executed.append((name, dt))
        log.info("stage %s: %.2f s", name, dt)
        if cached:
            self.cache.put(st.sub, st.key, value, lineage=st.lineage, files=written_files(value) if writes else ())
        self.mem[name] = value
        return value

    def packing(self, name):

        obj = "obj:" + name
        if obj not in self.mem:
            self.mem[obj] = packing_from_state(self.get(name))
        return self.mem[obj]

    def physics(self, st) -> dict:
        """The scene's physics with the stage's own ``prestress`` and ``solver``, where it has them."""
        return {**self.P.scene.physics, **{k: st.params[k] for k in ("prestress", "solver") if k in st.params}}

    def _compute(self, st):
        return STAGES[st.kind].evaluate(self, st)


def _summaries(ev, label):
    """Small JSON-able results of one packing (read back through the cache)."""
    P = ev.P
    out = {}
    stages = P.for_label(label)
    for st in stages:
        ships = STAGES[st.kind].ships
        if ships == "summary":
            out[st.sub] = ev.get(st.name)
        elif ships is not None or len(stages) == 1:  # shipped otherwise, or a packing-only scene
            ev.get(st.name)
    return out


def run_unit(scene, label, progress=False):
    """Task: every per-packing stage of ``label`` (top-level so it pickles to workers)."""
    P = make_plan(scene)
    ev = _Evaluator(P, Cache(scene.cache_dir), scene.output, progress=progress)
    summ = _summaries(ev, label)
    # distributions need the per-contact arrays; ship only alpha and u_perp
    arrays = {}
    for st in P.for_label(label):
        if STAGES[st.kind].ships == "arrays":
            r = ev.get(st.name)
            arrays[st.sub.split(":")[1]] = (np.asarray(r.alpha), np.asarray(r.u_perp))
    return label, summ, arrays, ev.executed, ev.cpu


def run_group(scene, name):
    P = make_plan(scene)
    ev = _Evaluator(P, Cache(scene.cache_dir), scene.output)
    return name, ev.get(name), ev.executed, ev.cpu


class _Serial:
    """In-process executor (``--workers 1``)."""

    def submit(self, fn, *a, **k):
        f = Future()
        try:
            f.set_result(fn(*a, **k))
        except BaseException as exc:  # noqa: BLE001
            f.set_exception(exc)
        return f

    def shutdown(self, wait=True, cancel_futures=False):
        pass


def _executor(workers, scheduler):
    if scheduler:
        try:
            from dask.distributed import Client
        except ImportError:
            raise ValueError(
                "a Dask scheduler was given but dask.distributed is not installed; pip install 'granresp[distributed]'"
            ) from None
        client = Client(scheduler) if isinstance(scheduler, str) else Client(scheduler)
        try:
            check_cluster(client)
        except BaseException:
            client.close()
            raise
        return client.get_executor(), client
    workers = workers or os.cpu_count() or 1
    if workers == 1:
        return _Serial(), None
    return ProcessPoolExecutor(max_workers=workers, initializer=share_cores, initargs=(workers,)), None


def worker_identity() -> dict:
    """What a process's results and cache keys depend on: its BLAS platform and its stages' code versions."""
    return {"platform": platform_tag(), "code": {k: stage_version(k) for k in STAGES}}


def check_cluster(client) -> None:
    """Refuse a Dask cluster whose workers would compute other keys or other packings than the client.

    Workers plan the scene and key their results themselves, and a packing
    depends on the BLAS kernel: a worker with other code or another kernel would
    write entries the client's plan never finds, or mix packings that are not
    the same. ``client`` needs only ``run(fn) -> {worker address: fn()}``.
    """
    mine = worker_identity()
    odd = []
    for worker, theirs in sorted(client.run(worker_identity).items()):
        if theirs["platform"] != mine["platform"]:
            odd.append(f"{worker} runs on {theirs['platform']!r}")
        elif theirs["code"] != mine["code"]:
            kinds = sorted(k for k in mine["code"] if theirs["code"].get(k) != mine["code"][k])
            odd.append(f"{worker} has other code for {', '.join(kinds) or 'its stages'}")
    if odd:
        raise ValueError(
            f"the Dask cluster is not uniform with this client ({mine['platform']!r}): {'; '.join(odd)}. "
            "Its packings and cache keys would differ; run on workers with the same granresp and BLAS "
            "(e.g. the same OPENBLAS_CORETYPE everywhere)"
        )


def _worker_lost(exc) -> bool:
    """A local pool whose worker died, or Dask giving up on a task whose workers kept dying."""
    return isinstance(exc, BrokenProcessPool) or type(exc).__name__ == "KilledWorker"


def run_scene(scene, workers=None, scheduler=None, quiet=False, _interrupt_after=None) -> RunResult:
    """Run ``scene``; with an ``[accuracy]`` table, in batches until its targets are reached (see :func:`_run_once`).

    Parameters
    ----------
    scene : Scene
        A validated scene (:func:`granresp.workflow.load_scene`).
    workers : int, optional
        Local worker processes (default: all cores; 1 runs in-process).
    scheduler : str, optional
        Dask scheduler address (default: the scene's ``scene.scheduler``; empty: local pool).
    quiet : bool
        No progress output.
    _interrupt_after : int, optional
        (Tests.) Raise ``KeyboardInterrupt`` after that many packings have finished.

    Returns
    -------
    RunResult
        The output folder, report, results and the stages executed.

    Raises
    ------
    RunInterruptedError
        A worker process died; rerunning resumes from the cache.
    """
    if scene.accuracy:
        return _run_to_precision(scene, workers=workers, scheduler=scheduler, quiet=quiet)
    return _run_once(scene, workers, scheduler, quiet, _interrupt_after)


def _run_to_precision(scene, workers=None, scheduler=None, quiet=False) -> RunResult:
    """Run batches of realisations until every ``[accuracy]`` target is reached, then stop.

    The first batch is the scene's ``packings.realisations``; after each, the half-widths
    (:func:`granresp.workflow.precision.reached`) give the realisations about enough,
    ``R (h/t)^2``, rounded up to whole batches (at least one more). Earlier realisations come from
    the cache. A target that would need more than ``accuracy.max_realisations`` raises
    :class:`SceneError` naming it (the realisations run stay cached).
    """
    acc = scene.accuracy
    targets, batch, cap = acc["targets"], acc["batch"], acc["max_realisations"]
    R, history, executed, cpu = scene.packings["realisations"], [], [], {}
    t0 = time.perf_counter()
    while True:
        sc = scene.with_realisations(R)
        res = _run_once(sc, workers, scheduler, quiet)
        executed += res.executed
        cpu.update({f"R={R}:{k}": v for k, v in res.cpu.items()})
        got = precision.reached(res.results["values"], targets)
        met = precision.all_met(got)
        need, worst = precision.realisations_needed(got, R)
        history.append({"realisations": R, "cpu_seconds": float(sum(res.cpu.values())), "met": met, "reached": got})
        if not quiet:
            print(f"{scene.scene['name']}: R = {R}: " + precision.summary_line(got), flush=True)
        if met:
            break
        if need > cap:
            block = precision.block(scene, history, res.results["values"], time.perf_counter() - t0, stopped=worst)
            append_accuracy(res.output, block)
            r = got[worst]
            h = max(x["half_width"] for x in r.values())
            raise SceneError(
                scene.source,
                f"accuracy.{worst}",
                f"target {targets[worst]:g} needs about {need} realisations (half-width {h:.3g} with {R}), more than "
                f"accuracy.max_realisations = {cap}: loosen the target or raise the cap (the {R} realisations run are "
                "cached)",
            )
        R = min(precision.next_realisations(need, R, batch), cap)
    block = precision.block(scene, history, res.results["values"], time.perf_counter() - t0)
    append_accuracy(res.output, block)
    res.results["accuracy"] = block
    return RunResult(output=res.output, report=res.report, results=res.results, executed=executed, cpu=cpu)


def _run_once(scene, workers=None, scheduler=None, quiet=False, _interrupt_after=None) -> RunResult:
    """Run ``scene`` (a validated :class:`granresp.workflow.scene.Scene`); returns a :class:`RunResult`.

    Parameters
    ----------
    scene : Scene
    workers : int, optional
        Local worker processes (default: all cores; 1 runs in-process).
    scheduler : str, optional
        Dask scheduler address (default: the scene's ``scene.scheduler``; empty: local pool).
    quiet : bool
        No progress output.
    _interrupt_after : int, optional
        (Tests.) Raise ``KeyboardInterrupt`` after that many packings have finished,
        as a killed run would stop.

    Raises
    ------
    RunInterruptedError
        A worker process died (killed, out of memory). Stages finish and are
        cached one by one (atomic writes), so rerunning resumes without
        recomputing anything finished.
    """

    t0 = time.perf_counter()
    out = scene.output
    out.mkdir(parents=True, exist_ok=True)
    Cache(scene.cache_dir).sweep()  # temporaries of writers killed in an earlier run
    P = make_plan(scene)
    scheduler = scheduler or scene.scene["scheduler"] or None
    ex, client = _executor(workers, scheduler)
    executed, units, arrays, stage_cpu = [], {}, {}, {}
    done = 0
    try:
        if isinstance(ex, _Serial):  # one packing after the other, so an interrupt leaves the rest undone
            futs = []
            results = (run_unit(scene, u.label, not quiet) for u in P.units)
        else:
            futs = [ex.submit(run_unit, scene, u.label, False) for u in P.units]
            results = (f.result() for f in as_completed(futs))
        bar = tqdm(total=len(P.units), desc=f"{scene.scene['name']}: packings", disable=quiet, unit="packing")
        done = 0
        try:
            for label, summ, arr, exe, cpu in results:
                units[label], arrays[label] = summ, arr
                executed += exe
                stage_cpu.update(cpu)
                bar.update()
                done += 1
                if _interrupt_after is not None and done >= _interrupt_after:
                    for g in futs:
                        g.cancel()
                    raise KeyboardInterrupt(f"interrupted after {done} packings")
        finally:
            bar.close()
        groups = [s.name for s in P.stages.values() if STAGES[s.kind].scope == "pressure"]
        fits = {}
        for f in as_completed([ex.submit(run_group, scene, g) for g in groups]):
            name, value, exe, cpu = f.result()
            fits[name] = value
            executed += exe
            stage_cpu.update(cpu)
    except Exception as exc:  # noqa: BLE001 - only a lost worker is translated, the rest re-raised
        if not _worker_lost(exc):
            raise
        raise RunInterruptedError(
            f"a worker process died (killed, or out of memory) after {done} of {len(P.units)} packings had "
            f"finished ({type(exc).__name__}: {exc}); every finished stage is cached in {scene.cache_dir}: "
            "run the same scene again to resume",
            done=done,
            total=len(P.units),
        ) from None
    finally:
        ex.shutdown(wait=True, cancel_futures=True) if not client else None
        if client is not None:
            client.close()
    ev = _Evaluator(P, Cache(P.scene.cache_dir), out)
    figures = {}
    for st in P.stages.values():
        if STAGES[st.kind].scope == "scene":
            figures[st.sub] = ev.get(st.name)
    executed += ev.executed
    stage_cpu.update(ev.cpu)
    results, report = write_results(
        scene,
        P,
        units,
        arrays,
        fits,
        figures,
        executed,
        seconds=time.perf_counter() - t0,
        cpu=stage_cpu,
        workers=("dask " + str(scheduler)) if scheduler else (workers or os.cpu_count()),
        get=ev.get,
    )
    line = unstable_summary(results["values"], say_all_stable=False)
    if line and not quiet:
        print(line, flush=True)
    return RunResult(output=out, report=report, results=results, executed=executed, cpu=stage_cpu)

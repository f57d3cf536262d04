"""Cost model of a planned scene: estimated CPU time, wall time and peak memory.

Each stage kind has a *cost law* fitted to measured stage times
(``validation/benchmarks/bench_costs.py`` measures them and refits
``costs.json``, package data beside this module):

    cpu(v)    = c0 + c1 * prod_i v_i ** a_i        [CPU s on the reference machine]
    memory(v) = m0 + m1 * prod_i v_i ** b_i        [bytes above the process baseline]

in the stage's natural size variables ``v`` (:func:`stage_sizes`): the
packing's ``n`` and ``inv_p = 1/p`` (jamming near the jamming point slows as
``p`` falls), ``n`` for contacts, factorisation, moduli, responses, rings and bond correlations,
``n`` and ``grid`` for coarse-graining, the particles of the ensemble ``rn``
for the point fit (coarse-graining, a fixed-size FE twin on a grid of ``K/G``
and the fit), and ``size = dependencies x n`` for a figure. A stage that makes
several objects of one size and holds them all (the system stage's
factorisations, one per distinct system) states their number as ``copies``: it
costs ``copies`` times its law, in CPU and in memory. CPU time is
``time.process_time`` of the evaluating process (every thread), so a loaded,
shared machine changes it far less than the wall time.

The laws are in CPU seconds *of the machine they were fitted on* (named in
the JSON). :func:`calibration` times a fixed small workload (sparse LU, numpy
sorting and a Python loop, about 0.1 s) once per process and scales the
reference times by its ratio to the reference machine's time for the same
workload. A packing that continues a ladder rung an earlier stage of the plan
(or the cache) provides costs only the difference ``cpu(n, 1/p) - cpu(n, 1/q)``
(:func:`granresp.jamming.protocol.ladder`).

Wall time for ``k`` workers follows the runner's schedule: one task per
packing handed to the first free worker in plan order, then the per-pressure
tasks the same way, then the figures in the main process
(:func:`schedule`). Peak memory is per worker process: the baseline of an
imported granresp with its kernels plus the largest stage it runs.

The wall time a user waits for ``granresp run`` adds the start of its process
(:func:`wall`): the interpreter and ``import granresp`` (numpy, scipy, numba,
the package; ``process.cpu`` of ``costs.json``, :func:`measure_process`), a
few seconds that no stage law sees. Where numba's cache holds no compiled
kernels of granresp yet (:func:`kernel_cache`), the first run also compiles
them once (``process.compile_cpu``, :func:`measure_compile`): stated apart,
since every later run loads them from the cache.
"""

from __future__ import annotations

import functools
import heapq
import importlib
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..jamming.protocol import ladder
from .cache import stage_key
from .stages import STAGES, stage_version

#: the fitted laws (package data), refreshed by validation/benchmarks/bench_costs.py
COSTS_FILE = Path(__file__).with_name("costs.json")


@functools.cache
def cost_laws(path: str | None = None) -> dict:
    """The cost laws (``costs.json``): ``{"reference": {...}, "startup": {...}, "laws": {law: {...}}}``."""
    return json.loads(Path(path or COSTS_FILE).read_text())


# ---------------------------------------------------------------- laws
def law_value(law: dict, sizes: dict, what: str = "cpu") -> float:
    """``c0 + c1 prod v**a`` of a law's ``what`` (``"cpu"``: reference CPU s, ``"mem"``: bytes).

    Raises ``ValueError`` naming the missing size variable.
    """
    part = law[what]
    term = part["c1"]
    for v, a in zip(law["vars"], part["exps"]):
        if v not in sizes:
            raise ValueError(f"cost law over {law['vars']} needs the size variable {v!r}; got {sorted(sizes)}")
        x = float(sizes[v])
        if not np.isfinite(x) or x <= 0:
            raise ValueError(f"size variable {v} must be a finite number > 0, got {x!r}")
        term *= x**a
    return float(part["c0"] + term)


def fit_law(vars_: list, sizes: list, values, max_exponent: float = 3.0) -> dict:
    """Fit ``c0 + c1 prod v**a`` to measured ``values`` (CPU s or bytes), least squares in ``log``.

    Parameters
    ----------
    vars_ : list of str
        The law's size variables.
    sizes : list of dict
        One ``{var: value}`` per measurement.
    values : array_like
        Measured values (> 0), one per measurement.
    max_exponent : float
        Upper bound of every exponent (they are >= 0: no cost falls as a size grows).

    Returns
    -------
    dict
        ``{"c0", "c1", "exps", "rms_log"}``: ``c0, c1 >= 0``; ``rms_log`` is the root mean square of
        ``log(predicted / measured)`` over the measurements (0.1 = about 10 %).
    """
    from scipy.optimize import least_squares

    y = np.asarray(values, float)
    if y.ndim != 1 or len(y) != len(sizes) or len(y) == 0:
        raise ValueError(f"need one value per size, got {len(y)} values for {len(sizes)} sizes")
    if not np.all(np.isfinite(y)) or np.any(y <= 0):
        raise ValueError("measured values must be finite and > 0")
    X = np.log(np.array([[float(s[v]) for v in vars_] for s in sizes], float).reshape(len(y), len(vars_)))
    ly = np.log(y)

    def model(q):
        lc0, lc1, a = q[0], q[1], q[2:]
        return np.logaddexp(lc0, lc1 + X @ a)

    best = None
    for a0 in (0.5, 1.0, 1.5)[
        : 1 + int(max_exponent > 1) + int(max_exponent > 1.5)
    ]:  # a few starts: the log-sum is not convex
        q0 = np.r_[np.log(y.min()) - 1.0, np.log(y.max()) - a0 * X.max(axis=0).sum(), np.full(len(vars_), a0)]
        lo, hi = np.r_[-60, -120, [0.0] * len(vars_)], np.r_[30, 60, [max_exponent] * len(vars_)]
        r = least_squares(lambda q: model(q) - ly, np.clip(q0, lo + 1e-9, hi - 1e-9), bounds=(lo, hi))
        if best is None or r.cost < best.cost:
            best = r
    q = best.x
    return {
        "c0": float(np.exp(q[0])),
        "c1": float(np.exp(q[1])),
        "exps": [float(a) for a in q[2:]],
        "rms_log": float(np.sqrt(np.mean((model(q) - ly) ** 2))),
    }


# ---------------------------------------------------------------- calibration
def calibration_workload() -> float:
    """CPU seconds (``time.process_time``) of a fixed small workload, best of three (about 0.1 s each).

    A sparse LU of a 2D Laplacian (the factorisations), sorting 1e6 numbers (the numpy kernels) and a
    Python loop (the workflow and figure code): the mix the stages run.
    """
    import scipy.sparse as sp
    from scipy.sparse.linalg import splu

    m = 110
    T = sp.diags([-np.ones(m - 1), 2 * np.ones(m), -np.ones(m - 1)], [-1, 0, 1])
    A = (sp.kron(T, sp.eye(m)) + sp.kron(sp.eye(m), T)).tocsc()
    x = np.random.default_rng(0).random(1_000_000)
    best = np.inf
    for _ in range(3):
        c0 = time.process_time()
        splu(A).solve(np.ones(m * m))
        np.sort(x)
        s = 0
        for i in range(600_000):
            s += i % 7
        best = min(best, time.process_time() - c0)
    return float(best)


@functools.cache
def calibration() -> float:
    """This machine's speed relative to the reference: ``workload CPU s here / on the reference`` (cached).

    > 1: this machine is slower, and every reference CPU time is multiplied by it.
    """
    return calibration_workload() / cost_laws()["reference"]["calibration_cpu_s"]


# ---------------------------------------------------------------- sizes of a stage
@functools.cache
def _file_n(path: str) -> int:
    from ..core.packing import Packing

    return int(Packing.load(path).n)


def _unit_n(P, label) -> float:
    u = next(u for u in P.units if u.label == label)
    return float(P.scene.packings["n"]) if u.file is None else float(_file_n(u.file))


def stage_sizes(P, st) -> tuple[str, dict]:
    """``(law name, size variables)`` of planned stage ``st`` of plan ``P`` (see module docstring).

    Each stage kind sizes itself (:attr:`granresp.workflow.stages.StageDef.sizes`), given the
    particle number of each packing of the plan.
    """
    return STAGES[st.kind].sizes(P, st, lambda label: _unit_n(P, label))


# ---------------------------------------------------------------- estimates
@dataclass
class StageCost:
    name: str
    cpu: float  #: estimated CPU s on this machine (0 if cached)
    mem: float  #: estimated peak bytes above the process baseline
    cached: bool  #: a run would not execute it (cached, or an in-memory input of cached stages only)


@dataclass
class Estimate:
    """Estimated cost of a plan on this machine."""

    stages: dict = field(default_factory=dict)  # name -> StageCost
    factor: float = 1.0  #: calibration (this machine / reference)
    startup_cpu: float = 0.0  #: CPU s per process: loading the compiled kernels, first figure
    baseline_mem: float = 0.0  #: bytes of a worker process with granresp imported
    process_cpu: float = 0.0  #: CPU s of starting the command's process: interpreter and ``import granresp``
    compile_cpu: float = 0.0  #: CPU s of compiling the kernels numba's cache lacks (once; 0 when all are cached)
    kernels: tuple = (0, 0)  #: (kernels in numba's cache, kernels) of granresp's compiled modules

    @property
    def cpu(self) -> float:
        """Estimated CPU s of the stages still to run (excluding the per-process startup)."""
        return float(sum(s.cpu for s in self.stages.values()))

    def peak_mem(self) -> float:
        """Estimated peak bytes of one worker process (baseline + its largest stage)."""
        return self.baseline_mem + max([s.mem for s in self.stages.values() if not s.cached] or [0.0])


def _shared_rung_cost(P, st, law, done, cache) -> float:
    """CPU (reference s) of the packing ``st`` given the rungs already made (``done``) or cached."""
    p = st.params["pressure"]
    full = law_value(law, {"n": _unit_n(P, st.label), "inv_p": 1.0 / p})
    if st.params.get("box", "isotropic") != "isotropic":
        return full
    rungs = ladder(p)
    base = {k: v for k, v in st.params.items() if k != "pressure"}
    ident = json.dumps(base, sort_keys=True, default=str)
    for j in reversed(range(len(rungs) - 1)):
        q = rungs[j]
        if ladder(q) != rungs[: j + 1]:
            continue
        hit = (ident, q) in done
        if not hit and cache is not None:
            key = stage_key("packing", {**st.params, "pressure": q}, [], stage_version("packing"))
            hit = cache.has("packing", key)
        if hit:
            part = law_value(law, {"n": _unit_n(P, st.label), "inv_p": 1.0 / q})
            return max(full - part, law["cpu"]["c0"])
    return full


def _rungs_passed(st):
    if st.params.get("box", "isotropic") != "isotropic":
        return []
    base = json.dumps({k: v for k, v in st.params.items() if k != "pressure"}, sort_keys=True, default=str)
    return [(base, q) for q in ladder(st.params["pressure"])]


def estimate(P, cache=None, laws: dict | None = None, factor: float | None = None, done: set | None = None) -> Estimate:
    """Estimated CPU time and peak memory of each stage of plan ``P`` on this machine.

    Parameters
    ----------
    P : Plan
    cache : Cache, optional
        Stages already cached cost nothing (their cached flag is set).
    laws : dict, optional
        Cost laws (default: the package's ``costs.json``).
    factor : float, optional
        Calibration factor (default: :func:`calibration`, measured once per process).
    done : set, optional
        Ladder rungs made by plans estimated before this one that share its cache (updated): a
        sequence of scenes, one per pressure of the same seeds, jams each ladder once.
    """
    laws = laws or cost_laws()
    factor = calibration() if factor is None else float(factor)
    proc = laws.get("process", {})
    cached, total = kernel_cache(_plan_kernels(P))
    # compile_cpu was measured for the demo's kernels (the core ones): scaled per kernel missing
    per_kernel = proc.get("compile_cpu", 0.0) / max(kernel_cache(KERNEL_MODULES[:1])[1], 1)
    E = Estimate(
        factor=factor,
        startup_cpu=laws["startup"]["cpu"] * factor,
        baseline_mem=laws["startup"]["baseline_mem"],
        process_cpu=proc.get("cpu", 0.0) * factor,
        compile_cpu=(total - cached) * per_kernel * factor,
        kernels=(cached, total),
    )
    done = set() if done is None else done
    skip = _skipped(P, cache)
    for st in P.stages.values():
        cached = st.name in skip
        name, sizes = stage_sizes(P, st)
        copies = sizes.get("copies", 1.0)
        law = laws["laws"].get(name) or laws["laws"][st.kind if st.kind != "plot" else "plot"]
        if st.kind == "packing" and "pressure" in st.params:
            ref = _shared_rung_cost(P, st, law, done, cache)
            done.update(_rungs_passed(st))
        else:
            ref = copies * law_value(law, sizes)
        mem = copies * law_value(law, sizes, "mem")
        E.stages[st.name] = StageCost(st.name, 0.0 if cached else ref * factor, mem, cached)
    return E


def _skipped(P, cache) -> set:
    """Stages a run would not execute: cached ones, and in-memory ones (``system``) no running stage needs."""
    if cache is None:
        return set()
    users = {}
    for st in P.stages.values():
        for d in st.deps:
            users.setdefault(d, []).append(st.name)
    skip = set()
    for st in reversed(list(P.stages.values())):
        if STAGES[st.kind].cached:
            if cache.has(st.sub, st.key):
                skip.add(st.name)
        elif all(u in skip for u in users.get(st.name, [])) and users.get(st.name):
            skip.add(st.name)
    return skip


def _list_schedule(durations, k) -> float:
    """Makespan of tasks handed in order to the first free of ``k`` workers (s)."""
    if not durations:
        return 0.0
    free = [0.0] * max(int(k), 1)
    heapq.heapify(free)
    end = 0.0
    for d in durations:
        t = heapq.heappop(free) + d
        end = max(end, t)
        heapq.heappush(free, t)
    return end


def schedule(P, E: Estimate, workers: int) -> float:
    """Estimated wall seconds of ``granresp run --workers k`` (idle machine, one CPU s per wall s).

    Per-packing tasks in plan order on ``k`` workers, then per-pressure tasks, then the figures in
    the main process; with ``k > 1`` each worker process pays the startup once.
    """
    k = max(int(workers), 1)
    per_unit = {u.label: 0.0 for u in P.units}
    groups, scene = [], 0.0
    for st in P.stages.values():
        c = E.stages[st.name].cpu
        scope = STAGES[st.kind].scope
        if scope == "packing":
            per_unit[st.label] += c
        elif scope == "pressure":
            groups.append(c)
        else:
            scene += c
    start = E.startup_cpu
    return start + _list_schedule(list(per_unit.values()), k) + _list_schedule(groups, k) + scene


def wall(P, E: Estimate, workers: int) -> float:
    """Estimated wall seconds a user waits for ``granresp run --workers k``: :func:`schedule` plus
    the start of the process (``E.process_cpu``); without a cold cache's one-off compilation."""
    return E.process_cpu + schedule(P, E, workers)


# ---------------------------------------------------------------- process start and compilation
#: granresp's modules of numba kernels (``@njit(cache=True)``): every plan's, and the coarse-graining's
KERNEL_MODULES = ("granresp.core.compiled", "granresp.coarse.compiled")


def _plan_kernels(P) -> tuple:
    """The kernel modules plan ``P`` runs: the core ones always, coarse-graining's for its stages."""
    return KERNEL_MODULES if set(P.kinds()) & {"coarse", "fe_fit"} else KERNEL_MODULES[:1]


def kernel_cache(modules=KERNEL_MODULES) -> tuple:
    """``(cached, total)``: the numba kernels of ``modules``, and those with a cache entry for their current source.

    numba keeps a kernel's compiled code in an index file (``*.nbi``) beside its module (in
    ``__pycache__``, or under ``NUMBA_CACHE_DIR``), stamped with the source file's time and size;
    an entry for another source counts as missing. ``(0, 0)`` when numba's cache cannot be read.
    """
    try:
        from numba.core.dispatcher import Dispatcher

        kernels = [
            v
            for m in modules
            for v in vars(importlib.import_module(m)).values()
            if isinstance(v, Dispatcher) and hasattr(v._cache, "_cache_file")
        ]
        return sum(bool(k._cache._cache_file._load_index()) for k in kernels), len(kernels)
    except Exception:  # noqa: BLE001 - numba internals; an unknown cache state is stated, not raised
        return 0, 0


def _child_cpu(cmd, env=None) -> float:
    """CPU seconds (user + system) of a child process running ``cmd`` to its end."""
    r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    subprocess.run(cmd, env=env, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime)


def measure_process(repeats: int = 5) -> float:
    """CPU seconds of a fresh process importing the command line (``import granresp.cli``), best of ``repeats``."""
    return min(_child_cpu([sys.executable, "-c", "import granresp.cli"]) for _ in range(repeats))


def measure_compile(n: int = 32) -> float:
    """CPU seconds numba spends compiling the kernels of a first ``granresp demo --n n`` (children of this process).

    The same demo into fresh folders, once with an empty ``NUMBA_CACHE_DIR`` (every kernel it uses
    compiled) and once with the current cache (second of two runs, all loaded): the difference.
    """
    with tempfile.TemporaryDirectory() as d:

        def demo(tag, **env):
            cmd = [sys.executable, "-m", "granresp", "-q", "demo", "--n", str(n), "--out", f"{d}/{tag}"]
            return _child_cpu(cmd, env={**os.environ, **env})

        demo("prime")  # the current cache gets every kernel the demo uses
        warm = demo("warm")
        cold = demo("cold", NUMBA_CACHE_DIR=f"{d}/numba")
    return max(cold - warm, 0.0)

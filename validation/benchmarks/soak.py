"""Robustness soak of ``granresp.jam``: thousands of jams over N, p, every contact law and both box modes.

Every case is one ``granresp.jam(n, pressure, law=..., box=..., seed=...)`` whose returned packing is
checked independently of jam's own saddle test (the pivots of a sparse LU):

* the dynamical matrix of the backbone with prestress (:func:`granresp.linalg.hessian.dynamical_matrix`,
  rattlers removed, unpinned, box fixed) is diagonalised densely (``numpy.linalg.eigvalsh``): its
  negative eigenvalues, those below ``-EIG_RTOL x lambda_max`` (:data:`EIG_RTOL` = 1e-10), are
  ``n_neg_fixed``; eigenvalues within ``±EIG_RTOL x lambda_max`` are zero modes (the two translations
  are expected there, more are floppy modes: ``n_zero``);
* the box degrees of freedom the jam itself relaxed are added, as a bordered enthalpy Hessian on the
  symmetric strain basis :data:`granresp.linalg.hessian.STRAIN_BASIS` (``x -> (I + e) x``)::

      [ H      Xi / L       ]     Xi = strain_coupling,  L = sqrt(A) (strain in units of a length)
      [ Xi^T   Bh / L^2     ]     Bh = born_matrix + p A (tr E_m tr E_n - tr E_m E_n)

  (``p A det(I + e)`` is the enthalpy's box term, ``p`` the target pressure in internal units) —
  all three strains for ``box="shear"`` (the shear-stabilised packing must be a minimum of the
  enthalpy in every cell strain too), the dilation ``E_xx + E_yy`` alone for ``box="isotropic"``.
  Its eigenvalues below ``-EIG_RTOL x`` its largest are ``n_neg``: a case with ``n_neg > 0`` is a
  **saddle** (for the isotropic box this adds the dilation to ``n_neg_fixed``). As a cross-check the
  3x3 Schur complement ``S = Bh - Xi^T H_pin^-1 Xi`` (one particle pinned; the elastic tensor times
  the area) is recorded, and its eigenvalues below ``-EIG_RTOL x max|eig Bh|``; for a square-cell
  jam the shear strains are reported (``n_neg_shear_info``: a fixed-shape cell may be unstable to
  shear, which jam does not promise) but not counted as a saddle.

Cases (:func:`case`) are drawn deterministically from the case index alone, so ``--cases M`` only
says how many of the same sequence to run: law = the registry's laws in turn (index mod 4), box =
isotropic / shear in turn (index // 4 mod 2), seed = the index, N = ``16 x 64^(u^N_BIAS)`` (u uniform:
N in [16, 1024]; N_BIAS = 1, log-uniform, density ~ 1/N: most cases at small N, where jams are cheap;
:data:`N_BIAS` says what the measured times were), p log-uniform in [1e-7, 1e-1] (4 significant
digits). N below ``granresp.jamming.protocol.MIN_N`` (20) is refused by jam by design
(a ValueError naming ``n``): such cases are run (the refusal is checked) and counted as "refused by
design", not as jams. The exponential law is not a power law and has no pressure axis of its own:
its documented operating point is a pressure of order eps/<d> with contacts near ``delta_ref``
(:mod:`granresp.laws.exponential`), so, as :mod:`granresp.validate.outlook` does, it is jammed at
``outlook.PRESSURE`` = 0.1 eps/<d>, with beta one of ``outlook.LADDERS``' (1.5, 2, 3) and ``delta_ref``
log-uniform over that beta's ladder, the case's pressure draw mapped onto it (so the overlap plays
the pressure's part); its drawn pressure is kept in the record as ``p_drawn``.

Each finished case is appended as one JSON line to ``--out`` (default
``validation/benchmarks/data/soak.jsonl``) and flushed, so an interrupted soak loses at most the
cases in flight; a rerun skips the cases already there (matched by index and arguments). Jams run in
``--workers`` worker processes (default 1) that live across cases; a worker that dies (a crash) or
exceeds ``--timeout`` seconds on one case is ended and replaced, and the case recorded as ``crash`` /
``timeout``. Each worker first jams one small packing of every law (not recorded), so the kernels'
compilation is not in the first case's time. Wall and CPU time are recorded separately (``t_jam``,
``t_jam_cpu``): a niced worker on a shared machine can wait far longer than it computes. SIGTERM and
SIGHUP end a run as Ctrl-C does, saying so; the cases finished are in the file.

Usage::

    nice -n 19 python validation/benchmarks/soak.py --cases 3300          # run (resumable)
    python validation/benchmarks/soak.py --quick                          # the first 48 cases
    python validation/benchmarks/soak.py --cases 2504 --every 9 --out X   # every 9th case only (e.g. re-timing)
    python validation/benchmarks/soak.py --code DIR ...                   # granresp from DIR (a snapshot)
    python validation/benchmarks/soak.py --summary                        # markdown tables (RESULTS.md)
    python validation/benchmarks/soak.py --summary --save-failures DIR    # + each failing case's files

``--code DIR`` imports granresp from ``DIR/granresp`` (e.g. ``git archive HEAD granresp continuum | tar -x
-C DIR; git rev-parse HEAD > DIR/COMMIT``): a soak of one commit while the working tree is being edited.

``--save-failures DIR`` writes, per failing case, ``DIR/<name>.json`` (the arguments, the rerun call,
the error or the eigenvalues, the code version); for a saddle also ``DIR/<name>.npz``, the returned
packing in granresp's packing format (``Packing.save``; a rerun of the jam in summary mode, which is
bit-identical on the same machine and build), ready to become a regression packing in tests/data/;
for a JammingError ``DIR/<name>_refused_state.npz``, the state the protocol refused (re-jammed, see
:func:`save_failures`). Given to a run, saddles' packings are saved as they are found.
"""

from __future__ import annotations

import argparse
import contextlib
import hashlib
import json
import math
import os
import platform
import signal
import sys
import time
import traceback
import warnings
from collections import Counter, defaultdict, deque
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

DEFAULT_OUT = ROOT / "validation" / "benchmarks" / "data" / "soak.jsonl"

#: the sampler's identity: a record drawn by another sampler is not a done case of this one
SAMPLER = "soak-v1-logN"
N_MIN, N_MAX = 16, 1024
P_MIN, P_MAX = 1e-7, 1e-1
#: N = N_MIN (N_MAX / N_MIN)^(u^N_BIAS); 1 = log-uniform (density ~ 1/N), > 1 weights small N further.
#: Measured (a pilot of the first 240 cases, HEAD 8e69f52, this 2-core machine, niced, one worker): 0.54 s a
#: case (jam + check) at N_BIAS = 1 — 0.03 s at N < 32, 2.3 s at N = 512 … 1024 — so 3300 cases take ~30 min
#: on one core and no further weighting is needed to fit the hour
N_BIAS = 1.0
BOXES = ("isotropic", "shear")
#: relative zero tolerance of the eigenvalues: below -EIG_RTOL x lambda_max is a negative mode
EIG_RTOL = 1e-10
#: eigenvalues kept in a record (the lowest, ascending)
KEEP_EIGS = 6
QUICK_CASES = 48


# -- the sampler ---------------------------------------------------------------------------------


def _laws():
    from granresp.laws import law_names

    return law_names()


def _exponential_choices():
    from granresp.validate.outlook import LADDERS, PRESSURE

    return PRESSURE, LADDERS


def case(index: int, laws=None) -> dict:
    """The arguments of case ``index`` (deterministic; a function of the index alone)."""
    laws = _laws() if laws is None else laws
    rng = np.random.default_rng([20260101, index])
    un, up, ub = rng.random(3)
    n = int(math.floor(N_MIN * (N_MAX / N_MIN) ** (un**N_BIAS)))
    n = min(max(n, N_MIN), N_MAX)
    p = float(f"{P_MIN * (P_MAX / P_MIN) ** up:.4g}")
    law = laws[index % len(laws)]
    box = BOXES[(index // len(laws)) % len(BOXES)]
    c = {"index": int(index), "n": n, "pressure": p, "law": law, "box": box, "seed": int(index), "law_params": {}}
    if law == "exponential":
        pressure, ladders = _exponential_choices()
        beta, refs = ladders[min(int(ub * len(ladders)), len(ladders) - 1)]
        hi, lo = max(refs), min(refs)
        # the pressure draw's quantile, mapped onto the beta's delta_ref range (high p -> large overlap)
        q = math.log(p / P_MIN) / math.log(P_MAX / P_MIN)
        delta_ref = float(f"{lo * (hi / lo) ** q:.4g}")
        c.update(pressure=float(pressure), p_drawn=p, law_params={"beta": float(beta), "delta_ref": delta_ref})
    return c


def rerun_call(c: dict) -> str:
    """The ``granresp.jam`` call that reruns case ``c``."""
    extra = "".join(f", {k}={v!r}" for k, v in c["law_params"].items())
    return f"granresp.jam({c['n']}, {c['pressure']!r}, law={c['law']!r}, box={c['box']!r}, seed={c['seed']}{extra})"


def _key(c: dict) -> tuple:
    return (c["index"], c["n"], c["pressure"], c["law"], c["box"], c["seed"], json.dumps(c["law_params"], sort_keys=1))


# -- the independent stability check -------------------------------------------------------------


def _enthalpy_strain_block(c, A, pressure_abs):
    """``Bh`` (3, 3): the Born matrix plus the enthalpy's ``p A det(I + e)`` term, on STRAIN_BASIS."""
    from granresp.linalg.hessian import STRAIN_BASIS, born_matrix

    E = STRAIN_BASIS
    tr = np.trace(E, axis1=1, axis2=2)
    G = tr[:, None] * tr[None, :] - np.einsum("mab,nba->mn", E, E)
    B = born_matrix(c, prestress=True) + pressure_abs * A * G
    return 0.5 * (B + B.T)


def check_packing(pk, c: dict) -> dict:
    """The negative modes of a returned packing, from dense eigenvalues (module docstring)."""
    from granresp.linalg.hessian import dof_index, dynamical_matrix, strain_coupling

    back = pk.backbone
    free = ~np.asarray(pk.rattlers)
    dof = dof_index(free)
    H = dynamical_matrix(back, dof, prestress=True).toarray()
    H = 0.5 * (H + H.T)
    w = np.linalg.eigvalsh(H)
    lmax = float(w[-1])
    tol = EIG_RTOL * lmax
    out = {
        "n_dof": int(H.shape[0]),
        "lambda_max": lmax,
        "eig_low": w[:KEEP_EIGS].tolist(),
        "n_neg_fixed": int(np.sum(w < -tol)),
        "n_zero": int(np.sum(np.abs(w) <= tol)),
        "lambda_min_nonzero": float(w[w > tol].min()) if np.any(w > tol) else float("nan"),
    }
    # the box's own strain directions, bordered
    A = float(pk.area)
    L = math.sqrt(A)
    pressure_abs = float(c["pressure"]) * float(pk.pressure_unit)
    Xi = strain_coupling(back, dof, prestress=True)
    Bh = _enthalpy_strain_block(back, A, pressure_abs)
    V = np.eye(3) if c["box"] == "shear" else np.array([[1.0], [1.0], [0.0]]) / math.sqrt(2.0)
    Xv, Bv = Xi @ V / L, V.T @ Bh @ V / L**2
    M = np.block([[H, Xv], [Xv.T, Bv]])
    wm = np.linalg.eigvalsh(M)
    tolm = EIG_RTOL * float(wm[-1])
    out.update(
        box_dofs=int(V.shape[1]),
        eig_low_box=wm[:KEEP_EIGS].tolist(),
        n_neg=int(np.sum(wm < -tolm)),
        n_zero_box=int(np.sum(np.abs(wm) <= tolm)),
    )
    # cross-check: Schur complement on the three strains, one particle pinned (no translations)
    keep = np.ones(H.shape[0], bool)
    keep[:2] = False
    try:
        Z = np.linalg.solve(H[np.ix_(keep, keep)], Xi[keep])
        S = Bh - Xi[keep].T @ Z
        S = 0.5 * (S + S.T)
        ws = np.linalg.eigvalsh(S)
        tols = EIG_RTOL * float(np.abs(np.linalg.eigvalsh(Bh)).max())
        sv = float((V.T @ S @ V)[0, 0]) if V.shape[1] == 1 else None
        out.update(
            schur_eigs=ws.tolist(),
            n_neg_schur=int(np.sum(ws < -tols)) if c["box"] == "shear" else int(sv < -tols),
        )
        if c["box"] == "isotropic":
            out.update(schur_dilation=sv, n_neg_shear_info=int(np.sum(ws < -tols)))
    except np.linalg.LinAlgError as exc:
        out.update(schur_error=str(exc))
    return out


# -- one case, in a worker -----------------------------------------------------------------------


def _code_version() -> dict:
    """Where granresp was imported from, a hash of its sources, and the commit they are (``git``, or
    the ``COMMIT`` file of an exported snapshot, see ``--code``), with whether granresp/ differs from it."""
    import subprocess

    import granresp

    pkg = Path(granresp.__file__).resolve().parent
    h = hashlib.sha256()
    for f in sorted(pkg.rglob("*.py")):
        h.update(str(f.relative_to(pkg)).encode())
        h.update(f.read_bytes())
    info = {"granresp": str(pkg), "granresp_sources": h.hexdigest()[:16]}
    stamp = pkg.parent / "COMMIT"
    if stamp.exists():
        info["commit"] = stamp.read_text().strip()
        info["snapshot"] = True
        return info
    try:
        info["commit"] = subprocess.run(
            ["git", "-C", str(pkg), "rev-parse", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        info["granresp_dirty"] = bool(
            subprocess.run(
                ["git", "-C", str(pkg), "status", "--porcelain", "--", "."],
                capture_output=True,
                text=True,
                check=True,
            ).stdout.strip()
        )
    except (OSError, subprocess.CalledProcessError):
        pass
    return info


def _finite(x):
    """JSON-safe: non-finite floats as strings, numpy scalars and arrays as Python ones."""
    if isinstance(x, dict):
        return {str(k): _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, np.ndarray):
        return _finite(x.tolist())
    if isinstance(x, (np.integer,)):
        return int(x)
    if isinstance(x, (float, np.floating)):
        x = float(x)
        return x if math.isfinite(x) else str(x)
    return x


def packing_name(c: dict) -> str:
    return f"soak_{c['law']}_{c['box']}_N{c['n']}_p{c['pressure']:.0e}_seed{c['seed']}"


def run_case(c: dict, save_dir=None) -> dict:
    """Jam case ``c`` and check it; a record (never raises)."""
    import granresp
    from granresp.core.errors import JammingError
    from granresp.jamming.protocol import MIN_N

    rec = dict(c, sampler=SAMPLER, rerun=rerun_call(c))
    t0, cpu0 = time.perf_counter(), time.process_time()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            pk = granresp.jam(c["n"], c["pressure"], law=c["law"], box=c["box"], seed=c["seed"], **c["law_params"])
        except JammingError as exc:
            rec.update(status="jamming_error", error=f"{type(exc).__name__}: {exc}", residual=exc.residual)
            pk = None
        except ValueError as exc:
            refused = c["n"] < MIN_N and "argument 'n'" in str(exc) and type(exc) is ValueError
            rec.update(status="refused" if refused else "error", error=f"{type(exc).__name__}: {exc}")
            if not refused:
                rec["traceback"] = traceback.format_exc()
            pk = None
        except Exception as exc:  # a soak records every failure
            rec.update(status="error", error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc())
            pk = None
    # wall and CPU time: on a shared machine a niced worker's wall time can be many times its CPU time
    rec["t_jam"], rec["t_jam_cpu"] = time.perf_counter() - t0, time.process_time() - cpu0
    rec["warnings"] = sorted({f"{w.category.__name__}: {w.message}"[:300] for w in caught})
    if pk is None:
        return _finite(rec)
    meta = pk.metadata
    rec.update(
        reduced_pressure=pk.reduced_pressure,
        pressure_error=abs(pk.reduced_pressure / c["pressure"] - 1.0),
        z=pk.z,
        delta_z=pk.delta_z,
        n_rattlers=pk.n_rattlers,
        n_contacts=len(pk.backbone),
        packing_fraction=pk.packing_fraction,
        relative_residual=pk.relative_residual,
        balance_floor=pk.balance_floor,
        relax_steps=meta.get("relax_steps"),
        newton_iterations=meta.get("newton_iterations"),
        below_min_n=c["n"] < MIN_N,
    )
    if c["box"] == "shear":
        s = np.asarray(pk.stress) / pk.pressure
        rec["shear_stress_error"] = float(max(abs(s[0, 1]), 0.5 * abs(s[0, 0] - s[1, 1])))
    t1, cpu1 = time.perf_counter(), time.process_time()
    try:
        rec.update(check_packing(pk, c))
        rec["status"] = "saddle" if rec["n_neg"] > 0 else "ok"
    except Exception as exc:  # the harness's own failure, not jam's
        rec.update(status="check_error", error=f"{type(exc).__name__}: {exc}", traceback=traceback.format_exc())
    rec["t_check"], rec["t_check_cpu"] = time.perf_counter() - t1, time.process_time() - cpu1
    if rec["status"] == "saddle" and save_dir is not None:
        _save_packing(pk, c, rec, Path(save_dir))
    return _finite(rec)


def _save_packing(pk, c, rec, folder: Path):
    folder.mkdir(parents=True, exist_ok=True)
    pk.save(folder / f"{packing_name(c)}.npz")
    _save_json(rec, folder)


def _save_json(rec, folder: Path):
    folder.mkdir(parents=True, exist_ok=True)
    keep = {k: v for k, v in rec.items() if k != "traceback"}
    keep["made_by"] = "validation/benchmarks/soak.py"
    keep["machine"] = platform.platform()
    (folder / f"{packing_name(rec)}.json").write_text(json.dumps(keep, indent=1, sort_keys=True) + "\n")


def _worker(conn, save_dir, code):
    """A worker process: warm every law's kernels, then run the cases it is sent until ``None``."""
    if code:
        sys.path.insert(0, code)
    from threadpoolctl import threadpool_limits

    import granresp

    warnings.simplefilter("ignore")
    with threadpool_limits(limits=1):
        for law in _laws():
            extra = {"beta": 2.0, "delta_ref": 0.02} if law == "exponential" else {}
            for box in BOXES:
                try:
                    granresp.jam(24, 0.1 if law == "exponential" else 1e-2, law=law, box=box, seed=10**6, **extra)
                except Exception:  # a warm-up only
                    pass
        conn.send(("ready", _code_version(), os.getpid()))
        while True:
            c = conn.recv()
            if c is None:
                return
            rec = run_case(c, save_dir)
            conn.send(("done", rec))


# -- the driver ----------------------------------------------------------------------------------


def read_records(path: Path) -> list:
    """The records of ``path``; a truncated last line (an interrupted write) is skipped."""
    out = []
    if not path.exists():
        return out
    with open(path) as fh:
        for ln, line in enumerate(fh, 1):
            line = line.strip()
            if not line:
                continue
            try:
                out.append(json.loads(line))
            except json.JSONDecodeError:
                print(f"soak: {path}:{ln}: unreadable line skipped (an interrupted write?)", file=sys.stderr)
    return out


class _Slot:
    def __init__(self, ctx, save_dir, code):
        self.conn, child = ctx.Pipe()
        self.proc = ctx.Process(target=_worker, args=(child, save_dir, code), daemon=True)
        self.proc.start()
        child.close()
        self.case = None
        self.t0 = 0.0
        self.version = None

    def wait_ready(self, timeout):
        """Wait for the worker's warm-up (every law's kernels compiled, one small jam each)."""
        t0 = time.perf_counter()
        while not self.conn.poll(5.0):
            if not self.proc.is_alive():
                raise RuntimeError(f"soak: a worker died during its warm-up (exit code {self.proc.exitcode})")
            if time.perf_counter() - t0 > timeout:
                self.proc.kill()  # this worker only (our own child)
                self.proc.join()
                raise RuntimeError(
                    f"soak: a worker did not finish its warm-up within --startup-timeout {timeout:g} s "
                    "(compiling every law's kernels, one small jam per law and box; a niced worker on a busy "
                    "machine can take long)"
                )
        tag, self.version, self.pid = self.conn.recv()
        assert tag == "ready"

    def stop(self):
        try:
            self.conn.send(None)
        except (BrokenPipeError, OSError):
            pass
        self.proc.join(5)
        if self.proc.is_alive():
            self.proc.kill()  # this worker only (our own child)
            self.proc.join()


def run(args) -> int:
    import multiprocessing as mp
    import multiprocessing.connection as mpc

    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ.setdefault(var, "1")  # the workers inherit it: one core each
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    laws = _laws()
    cases = [case(i, laws) for i in range(args.start, args.start + args.cases) if i % args.every == 0]
    done = {}
    for r in read_records(out):
        if r.get("sampler") == SAMPLER and "index" in r:
            done[r["index"]] = r
    todo, stale = deque(), 0
    for c in cases:
        r = done.get(c["index"])
        if r is not None and _key(r) == _key(c):
            continue
        if r is not None:
            stale += 1
        todo.append(c)
    if stale:
        print(f"soak: {stale} recorded case(s) have other arguments than this sampler's: run again", file=sys.stderr)
    total = len(todo)
    print(f"soak: {len(cases) - total} of {len(cases)} cases already in {out}; {total} to run", file=sys.stderr)
    if not total:
        return 0
    ctx = mp.get_context("spawn")
    save_dir = str(args.save_failures) if args.save_failures else None

    def on_signal(signum, frame):  # SIGTERM / SIGHUP end Python silently otherwise: say so, resumably
        raise KeyboardInterrupt(f"signal {signal.Signals(signum).name}")

    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, on_signal)
    slots = [_Slot(ctx, save_dir, args.code) for _ in range(min(args.workers, total))]
    for s in slots:
        s.wait_ready(args.startup_timeout)
    versions = {json.dumps(s.version, sort_keys=True) for s in slots}
    print(f"soak: workers ready ({', '.join(sorted(versions))})", file=sys.stderr)
    t_start, finished, counts = time.perf_counter(), 0, Counter()
    fh = open(out, "a")

    def write(rec, slot):
        nonlocal finished
        rec["code"] = slot.version
        rec["worker_pid"] = slot.pid
        fh.write(json.dumps(rec, sort_keys=True) + "\n")
        fh.flush()
        os.fsync(fh.fileno())
        finished += 1
        counts[rec["status"]] += 1
        el = time.perf_counter() - t_start
        extra = f" neg={rec.get('n_neg')}" if "n_neg" in rec else ""
        if rec["status"] not in ("ok", "refused"):
            extra += f" :: {str(rec.get('error', rec.get('eig_low_box', '')))[:160]}"
        print(
            f"[{finished}/{total} {el / 60:.1f} min] #{rec['index']} {rec['law']} {rec['box']} N={rec['n']} "
            f"p={rec['pressure']:.3g} -> {rec['status']} {rec.get('t_jam', float('nan')):.2f}s{extra}",
            file=sys.stderr,
            flush=True,
        )

    try:
        while todo or any(s.case is not None for s in slots):
            for s in slots:
                if s.case is None and todo:
                    s.case = todo.popleft()
                    s.t0 = time.perf_counter()
                    s.conn.send(s.case)
            busy = [s for s in slots if s.case is not None]
            mpc.wait([s.conn for s in busy] + [s.proc.sentinel for s in busy], timeout=1.0)
            for k, s in enumerate(slots):
                if s.case is None:
                    continue
                gone = None
                if s.conn.poll():
                    try:
                        tag, rec = s.conn.recv()
                        write(rec, s)
                        s.case = None
                        continue
                    except (EOFError, OSError):
                        gone = "crash"
                elif not s.proc.is_alive():
                    gone = "crash"
                elif time.perf_counter() - s.t0 > args.timeout:
                    gone = "timeout"
                if gone:
                    c = s.case
                    rec = dict(c, sampler=SAMPLER, rerun=rerun_call(c), status=gone, t_jam=time.perf_counter() - s.t0)
                    rec["error"] = (
                        f"worker exit code {s.proc.exitcode}"
                        if gone == "crash"
                        else f"no result within --timeout {args.timeout:g} s (worker ended)"
                    )
                    if s.proc.is_alive():
                        s.proc.kill()  # this worker only
                    s.proc.join()
                    write(_finite(rec), s)
                    slots[k] = _Slot(ctx, save_dir, args.code)
                    slots[k].wait_ready(args.startup_timeout)
    except KeyboardInterrupt as exc:
        why = f" ({exc})" if str(exc) else ""
        print(f"soak: interrupted{why}; the finished cases are in the file, a rerun resumes", file=sys.stderr)
        for s in slots:
            if s.proc.is_alive():
                s.proc.kill()
        return 130
    finally:
        fh.close()
    for s in slots:
        s.stop()
    el = time.perf_counter() - t_start
    print(
        f"soak: {finished} cases in {el / 60:.1f} min ({finished / el * 60:.1f} cases/min): {dict(counts)}",
        file=sys.stderr,
    )
    return 0


# -- the summary ---------------------------------------------------------------------------------


def clopper_pearson(k: int, n: int, level: float = 0.95) -> tuple:
    """Exact binomial interval of the rate ``k / n``."""
    from scipy.stats import beta

    if n == 0:
        return (float("nan"), float("nan"))
    a = 1.0 - level
    lo = 0.0 if k == 0 else float(beta.ppf(a / 2, k, n - k + 1))
    hi = 1.0 if k == n else float(beta.ppf(1 - a / 2, k + 1, n - k))
    return lo, hi


FAIL = ("jamming_error", "error", "timeout", "crash", "saddle")


def _pct(x):
    return f"{100 * x:.2f}%"


def _fmt_t(ts):
    if not ts:
        return "–", "–"
    return f"{np.median(ts):.2f}", f"{np.max(ts):.1f}"


def summary(records: list) -> str:
    recs = {}
    for r in records:  # the last record of an index wins (a rerun of a stale case)
        if r.get("sampler") == SAMPLER:
            recs[r["index"]] = r
    recs = [recs[k] for k in sorted(recs)]
    L = []
    if not recs:
        return "no records\n"
    versions = Counter(json.dumps(r.get("code"), sort_keys=True) for r in recs)
    laws = sorted({r["law"] for r in recs})
    L.append(
        f"Soak of `granresp.jam`: {len(recs)} cases (indices {recs[0]['index']} … {recs[-1]['index']}), "
        f"sampler `{SAMPLER}`; saddle tolerance: eigenvalues < −{EIG_RTOL:g} × λ_max "
        "(dense `eigvalsh`; backbone, prestress; + the box's strain dofs). "
        f"Code: {'; '.join(f'{v} ({n} cases)' for v, n in versions.items())}."
    )
    L.append("")
    L.append(
        "| law | box | cases | refused (N < 20) | jams | ok | JammingError | other exception | saddles "
        "| failure rate [95%] | median t [s] | max t [s] |"
    )
    L.append("|---|---|---|---|---|---|---|---|---|---|---|---|")
    groups = defaultdict(list)
    for r in recs:
        groups[(r["law"], r["box"])].append(r)
    groups_all = [((law, box), groups[(law, box)]) for law in laws for box in BOXES if groups[(law, box)]]
    groups_all.append((("**all**", ""), recs))
    for (law, box), rs in groups_all:
        st = Counter(r["status"] for r in rs)
        jams = len(rs) - st["refused"]
        fails = sum(st[s] for s in FAIL)
        other = st["error"] + st["timeout"] + st["crash"]
        lo, hi = clopper_pearson(fails, jams)
        ts = [r["t_jam"] for r in rs if r["status"] != "refused" and isinstance(r.get("t_jam"), float)]
        med, mx = _fmt_t(ts)
        rate = f"{_pct(fails / jams)} [{_pct(lo)}, {_pct(hi)}]" if jams else "–"
        L.append(
            f"| {law} | {box} | {len(rs)} | {st['refused']} | {jams} | {st['ok']} | {st['jamming_error']} | "
            f"{other} | {st['saddle']} | {rate} | {med} | {mx} |"
        )
    L.append("")
    harness = [r for r in recs if r["status"] == "check_error"]
    if harness:
        L.append(f"Check errors of the harness itself (not jam's): {len(harness)}.")
        L.append("")
    # coverage
    jr = [r for r in recs if r["status"] != "refused"]
    ns = np.array([r["n"] for r in jr])
    L.append(
        f"Coverage of the jams: N = {ns.min()} … {ns.max()} (median {int(np.median(ns))}; "
        + ", ".join(f"{a}–{b - 1}: {int(np.sum((ns >= a) & (ns < b)))}" for a, b in _nbins())
        + "); p = "
        + f"{min(r['pressure'] for r in jr if r['law'] != 'exponential'):.3g} … "
        + f"{max(r['pressure'] for r in jr if r['law'] != 'exponential'):.3g} (power laws); exponential at p = "
        + ", ".join(sorted({f"{r['pressure']:g}" for r in jr if r["law"] == "exponential"}))
        + " eps/<d>, beta = "
        + ", ".join(sorted({f"{r['law_params']['beta']:g}" for r in jr if r["law"] == "exponential"}))
        + ", delta_ref = "
        + _range([r["law_params"]["delta_ref"] for r in jr if r["law"] == "exponential"])
        + f". Seeds distinct: {len({r['seed'] for r in recs}) == len(recs)}."
    )
    L.append("")
    # exponential by beta
    ex = [r for r in jr if r["law"] == "exponential"]
    if ex:
        L.append("Exponential law by beta (p = 0.1 eps/<d>):")
        L.append("")
        L.append("| beta | box | jams | failures | saddles | median t [s] | max t [s] |")
        L.append("|---|---|---|---|---|---|---|")
        for beta in sorted({r["law_params"]["beta"] for r in ex}):
            for box in BOXES:
                rs = [r for r in ex if r["law_params"]["beta"] == beta and r["box"] == box]
                if not rs:
                    continue
                st = Counter(r["status"] for r in rs)
                med, mx = _fmt_t([r["t_jam"] for r in rs])
                L.append(
                    f"| {beta:g} | {box} | {len(rs)} | {sum(st[s] for s in FAIL if s != 'saddle')} | "
                    f"{st['saddle']} | {med} | {mx} |"
                )
        L.append("")
    # time distribution
    L.append(
        "Per-jam time (`jam` alone; the check adds `t_check`), seconds: wall, and CPU where recorded (on a shared "
        "machine a niced worker's wall time can be many times its CPU time):"
    )
    L.append("")
    L.append("| N | jams | median | 90% | 99% | max | CPU median | CPU 90% | CPU max | check median | check max |")
    L.append("|---|---|---|---|---|---|---|---|---|---|---|")
    for a, b in [*_nbins(), (0, 10**9)]:
        rs = [r for r in jr if a <= r["n"] < b and isinstance(r.get("t_jam"), float)]
        if not rs:
            continue
        t = np.array([r["t_jam"] for r in rs])
        tc = np.array([r["t_check"] for r in rs if isinstance(r.get("t_check"), float)] or [float("nan")])
        cpu = [r["t_jam_cpu"] for r in rs if isinstance(r.get("t_jam_cpu"), float)]
        cpu_cols = f"{np.median(cpu):.2f} | {np.quantile(cpu, 0.9):.2f} | {max(cpu):.1f}" if cpu else "– | – | –"
        label = "all" if b == 10**9 else f"{a}–{b - 1}"
        L.append(
            f"| {label} | {len(rs)} | {np.median(t):.2f} | {np.quantile(t, 0.9):.2f} | {np.quantile(t, 0.99):.2f} | "
            f"{t.max():.1f} | {cpu_cols} | {np.nanmedian(tc):.3f} | {np.nanmax(tc):.2f} |"
        )
    t_all = sum(r.get("t_jam", 0.0) + r.get("t_check", 0.0) for r in recs if isinstance(r.get("t_jam"), float))
    L.append("")
    L.append(f"Sum of jam + check times: {t_all / 60:.1f} min over {len(recs)} cases.")
    L.append("")
    # stability margins of the ok cases
    ok = [r for r in jr if r["status"] in ("ok", "saddle")]
    if ok:
        rel = np.array([min(r["eig_low_box"][0], r["eig_low"][0]) / r["lambda_max"] for r in ok])
        zeros = Counter(r["n_zero"] for r in ok)
        sh = [r for r in ok if r["box"] == "isotropic" and "n_neg_shear_info" in r]
        disagree = [r for r in ok if "n_neg_schur" in r and r["n_neg_schur"] != r["n_neg"] - r["n_neg_fixed"]]
        L.append(
            f"Returned packings: lowest eigenvalue / λ_max (fixed box or with the box dofs) "
            f"{rel.min():.2e} … {rel.max():.2e}; zero modes (|λ| ≤ {EIG_RTOL:g} λ_max) per packing: "
            + ", ".join(f"{k}: {v}" for k, v in sorted(zeros.items()))
            + " (2 = the translations); square cells unstable to a shear strain (information, jam does not "
            + f"promise it): {sum(r['n_neg_shear_info'] > 0 for r in sh)} of {len(sh)}; "
            + f"Schur cross-check disagreeing with the bordered eigenvalues: {len(disagree)}."
        )
        L.append("")
    warned = Counter(w for r in recs for w in r.get("warnings", []))
    if warned:
        L.append("Warnings raised during the jams: " + "; ".join(f"{w} ({n}×)" for w, n in warned.most_common(8)))
        L.append("")
    # failing cases
    bad = [r for r in recs if r["status"] in FAIL or r["status"] == "check_error"]
    L.append(f"Failing cases ({len(bad)}):")
    L.append("")
    if bad:
        L.append("| # | status | call | t [s] | error / lowest eigenvalues |")
        L.append("|---|---|---|---|---|")
        for r in bad:
            if r["status"] == "saddle":
                what = (
                    f"n_neg = {r['n_neg']} (fixed box {r['n_neg_fixed']}); λ_low = "
                    + ", ".join(f"{x:.3g}" for x in r["eig_low_box"][:4])
                    + f"; λ_max = {r['lambda_max']:.3g}"
                )
            else:
                what = str(r.get("error", "")).replace("|", "\\|").replace("\n", " ")
            L.append(f"| {r['index']} | {r['status']} | `{r['rerun']}` | {r.get('t_jam', float('nan')):.1f} | {what} |")
    else:
        L.append("none")
    L.append("")
    return "\n".join(L)


def _nbins():
    return [(16, 20), (20, 32), (32, 64), (64, 128), (128, 256), (256, 512), (512, 1025)]


def _range(xs):
    return f"{min(xs):g} … {max(xs):g}" if xs else "–"


@contextlib.contextmanager
def _capture_packings():
    """Every Packing the jamming protocol builds inside the block (the last is the state a JammingError refused).

    A diagnostic capture for :func:`save_failures` only: ``granresp.jamming.protocol.Packing`` is wrapped in
    memory for the duration of the block and restored after it (nothing is written to granresp).
    """
    import granresp.jamming.protocol as proto

    built, orig = [], proto.Packing

    def capture(*a, **kw):
        pk = orig(*a, **kw)
        built.append(pk)
        return pk

    proto.Packing = capture
    try:
        yield built
    finally:
        proto.Packing = orig


def save_failures(records: list, folder: Path, states: bool = True) -> int:
    """Write each failing case's JSON into ``folder``, with a packing file where there is one.

    A saddle's returned packing (re-jammed if it was not saved during the run) is ``<name>.npz``. For a
    JammingError, with ``states``, the case is re-jammed and the state the protocol refused (its last
    rung's configuration, in that rung's particle order) is ``<name>_refused_state.npz``, with its dense
    check (at its own pressure) in the JSON under ``refused_state``: a file, not a seed, for a regression
    test (the same seed can give another packing on another BLAS kernel; tests/data/README.md).
    """
    import granresp
    from granresp.core.errors import JammingError

    latest = {}
    for r in records:
        if r.get("sampler") == SAMPLER:
            latest[r["index"]] = r
    n = 0
    for r in latest.values():
        if r["status"] not in FAIL and r["status"] != "check_error":
            continue
        n += 1
        c = {k: r[k] for k in ("index", "n", "pressure", "law", "box", "seed", "law_params")}
        args = (c["n"], c["pressure"])
        kw = dict(law=c["law"], box=c["box"], seed=c["seed"], **c["law_params"])
        if r["status"] == "saddle" and not (folder / f"{packing_name(c)}.npz").exists():
            pk = granresp.jam(*args, **kw)
            again = check_packing(pk, c)
            folder.mkdir(parents=True, exist_ok=True)
            pk.save(folder / f"{packing_name(c)}.npz")
            if again["n_neg"] != r["n_neg"]:
                print(f"soak: case {r['index']} re-jammed with {again['n_neg']} negative modes", file=sys.stderr)
        elif r["status"] == "jamming_error" and states:
            r = dict(r)
            with warnings.catch_warnings(), _capture_packings() as built:
                warnings.simplefilter("ignore")
                try:
                    granresp.jam(*args, **kw)
                    r["refused_state"] = {"note": "the re-jam did not fail"}
                except JammingError as exc:
                    r["refused_state"] = {"error": f"{type(exc).__name__}: {exc}"}
            if built and "error" in r["refused_state"]:
                st = built[-1]
                info = r["refused_state"]
                info.update(
                    file=f"{packing_name(c)}_refused_state.npz",
                    reduced_pressure=st.reduced_pressure,
                    n_rattlers=st.n_rattlers,
                    relative_residual=st.relative_residual,
                    balance_floor=st.balance_floor,
                )
                if len(st.backbone):
                    chk = check_packing(st, dict(c, pressure=float(st.reduced_pressure)))
                    info.update({k: chk[k] for k in ("n_neg_fixed", "n_neg", "n_zero", "eig_low", "eig_low_box")})
                    info.update(lambda_max=chk["lambda_max"], schur_eigs=chk.get("schur_eigs"))
                meta = {"made_by": "validation/benchmarks/soak.py --save-failures", "refused_by": rerun_call(c)}
                folder.mkdir(parents=True, exist_ok=True)
                st.replace(metadata=meta).save(folder / info["file"])
                r = _finite(r)
        _save_json(r, folder)
    return n


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--cases", type=int, default=3300, help="cases of the sequence to run (default 3300)")
    ap.add_argument("--start", type=int, default=0, help="first case index (default 0)")
    ap.add_argument("--quick", action="store_true", help=f"the first {QUICK_CASES} cases only")
    ap.add_argument(
        "--every",
        type=int,
        default=1,
        help="only the cases whose index is a multiple of this (a subsample; default 1); an odd number keeps every "
        "law x box (the pair is the index mod 8)",
    )
    ap.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    ap.add_argument("--timeout", type=float, default=900.0, help="seconds per case before its worker is ended")
    ap.add_argument(
        "--startup-timeout", type=float, default=3600.0, help="seconds a worker's warm-up may take (default 3600)"
    )
    ap.add_argument("--out", default=str(DEFAULT_OUT), help=f"JSON lines file (default {DEFAULT_OUT})")
    ap.add_argument("--summary", action="store_true", help="print the markdown summary of --out and exit")
    ap.add_argument(
        "--save-failures", metavar="DIR", help="write each failing case's arguments (and saddles' packings)"
    )
    ap.add_argument("--list", action="store_true", help="print the cases' arguments (JSON lines) and exit")
    ap.add_argument(
        "--code",
        metavar="DIR",
        help="import granresp from DIR/granresp instead of this repository's (e.g. a `git archive` export of a "
        "commit, with the commit id in DIR/COMMIT): a soak that must not see a working tree being edited",
    )
    args = ap.parse_args(argv)
    if args.code:
        args.code = str(Path(args.code).resolve())
        if not (Path(args.code) / "granresp" / "__init__.py").exists():
            ap.error(f"--code {args.code}: no granresp package there")
        sys.path.insert(0, args.code)
    if args.quick:
        args.cases = QUICK_CASES
    if args.workers < 1 or args.every < 1:
        ap.error("--workers and --every must be >= 1")
    if args.list:
        laws = _laws()
        for i in range(args.start, args.start + args.cases):
            print(json.dumps(case(i, laws)))
        return 0
    if args.summary:
        recs = read_records(Path(args.out))
        print(summary(recs))
        if args.save_failures:
            k = save_failures(recs, Path(args.save_failures))
            print(f"soak: {k} failing case(s) written to {args.save_failures}", file=sys.stderr)
        return 0
    return run(args)


if __name__ == "__main__":
    sys.exit(main())

"""Command line: ``granresp demo | run SCENE | plan SCENE | validate | jam | info | cache``."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import re
import sys
from pathlib import Path

from . import __version__
from .core import jsonio
from .core.errors import GranrespError
from .core.packing import Packing
from .jamming.protocol import MIN_N, jam
from .laws import DEFAULT as DEFAULT_LAW
from .laws import LAWS, law_help, law_names
from .validate.accuracy import STUDIES, study_fingerprint
from .validate.length_scales import run_lengths
from .validate.records import record_versions
from .validate.runner import run_validation
from .validate.scale import PARTS as SCALE_PARTS
from .validate.scale import run_scale
from .workflow import maintenance
from .workflow.cache import Cache
from .workflow.demo import run_demo
from .workflow.planner import describe, plan
from .workflow.runner import run_scene
from .workflow.scene import load_scene


def _cmd_demo(a):

    report = run_demo(out=a.out, n=a.n, quiet=a.quiet)
    print(report.resolve())
    return 0


#: the packing formats ``jam`` writes (:meth:`granresp.Packing.save`)
PACKING_SUFFIXES = (".npz",)


def _check_output(path, force=False) -> Path:
    """The output file of ``jam``, refused before any work if it cannot be written as asked.

    Raises ``ValueError`` (exit code 2) for a suffix other than :data:`PACKING_SUFFIXES` (for
    another name :meth:`Packing.save` would append ``.npz``, or write a LAMMPS file), a folder
    that does not exist (it would be created), a folder as the file, or an existing file without
    ``--force`` (nothing overwrites a file the program did not create).
    """
    out = Path(path)
    if out.suffix not in PACKING_SUFFIXES:
        raise ValueError(
            f"output {str(path)!r}: granresp writes packings as {' or '.join(PACKING_SUFFIXES)}; "
            f"give a file name ending in {PACKING_SUFFIXES[0]}"
        )
    if not out.parent.is_dir():
        raise ValueError(f"output {str(path)!r}: the folder {str(out.parent)!r} does not exist (create it first)")
    if out.is_dir():
        raise ValueError(f"output {str(path)!r} is a folder")
    if out.exists() and not force:
        raise ValueError(f"output {str(path)!r} exists (--force overwrites it)")
    return out


def _law_param(text):
    """``NAME=VALUE`` of ``--param`` (a law parameter; the law checks the name and the range)."""
    name, eq, value = text.partition("=")
    if not eq or not name:
        raise argparse.ArgumentTypeError(f"expected NAME=VALUE, got {text!r}")
    try:
        return name, float(value)
    except ValueError:
        raise argparse.ArgumentTypeError(f"the value of {name} must be a number, got {value!r}") from None


def _param_option(parser):
    parser.add_argument(
        "--param",
        type=_law_param,
        action="append",
        default=[],
        metavar="NAME=VALUE",
        help="a parameter of the law, by name (repeatable), e.g. --param beta=2 for the exponential law; "
        "default: the law's own",
    )


def _cmd_jam(a):

    out = _check_output(a.output, a.force)
    pk = jam(
        a.n,
        a.pressure,
        law=a.law,
        seed=a.seed,
        polydispersity=a.polydispersity,
        alpha=a.alpha,
        box=a.box,
        progress=not a.quiet,
        **dict(a.param),
    )
    pk.save(out)
    if not a.quiet:
        print(jsonio.dumps(jsonio.nulled(pk.summary())))
        print(f"wrote {out}", file=sys.stderr)  # stderr: stdout stays the JSON summary
    return 0


def _cmd_info(a):

    pk = Packing.load(a.packing, a.law, alpha=a.alpha, epsilon=a.epsilon, **dict(a.param))
    s = pk.summary()
    if a.json:
        print(jsonio.dumps(jsonio.nulled(s)))
        return 0
    units = s.pop("units")
    s.pop("reduced_pressure_unit")  # printed after reduced_pressure
    w = max(map(len, s))
    for k, v in s.items():
        text = f"{v:.10g}" if isinstance(v, float) else f"{v}"
        print(f"{k:<{w}}  {text}  ({units[k]})" if k in units else f"{k:<{w}}  {text}")
    for line in Packing.SUMMARY_LEGEND:
        print(f"# {line}")
    return 0


def _cmd_plan(a):

    sc = _with_out(load_scene(a.scene), a.out)
    print(describe(plan(sc), Cache(sc.cache_dir) if sc.cache_dir.exists() else None, workers=a.workers))
    return 0


def _with_out(sc, out):
    if out:
        sc = dataclasses.replace(sc, scene={**sc.scene, "output": str(out)})
    return sc


def _cmd_run(a):

    sc = _with_out(load_scene(a.scene), a.out)  # validated before any work starts
    res = run_scene(sc, workers=a.workers, scheduler=a.scheduler, quiet=a.quiet)
    print(res.report.resolve())
    return 0


#: measured wall and CPU seconds of whole validation runs (the cost model covers only their ensembles)
MEASURED_VALIDATION = {
    "quick": "374 s wall, 270 CPU s: `granresp validate --quick` on 2026-12-23 into an empty folder, 2 cores shared "
    "(load average 0.4 at the start, 4.5 at the end), numba cache cold; 215 s wall with the numba cache warm, "
    "quiet (validation/benchmarks/RESULTS.md, 'The suite and a user's first minutes on an AMD EPYC')",
    "smoke": "21–41 s wall over 25 seed sets (validation/benchmarks/RESULTS.md, section `validation_smoke`)",
    "full": "4740 s wall in four resumed sittings on 2026-12-13 (validation/benchmarks/RESULTS.md, "
    "'Validation modes: wall time')",
}


def _validation_scenes(M, out):
    """The ensemble scenes ``run_validation`` runs in mode ``M`` into ``out``, in its order (mirrors its loops;
    the controls on files, the accuracy and statistics studies and the figures are not scenes planned here)."""
    from .validate.scenes import harmonic_scene, hertz_scene

    runs = Path(out) / "runs"
    cache = runs / "cache"
    for p in M.pressures:
        if M.n_local != M.n_global:
            for part, n in (("global", M.n_global), ("local", M.n_local)):
                fo = runs / f"hertz_{part}_N{n}" / f"p{p:.0e}"
                yield hertz_scene(fo, n, p, M.realisations, M.n_bootstrap, part, M.n_ratio, cache=cache)
        else:
            fo = runs / f"hertz_N{M.n_global}" / f"p{p:.0e}"
            yield hertz_scene(fo, M.n_global, p, M.realisations, M.n_bootstrap, "both", M.n_ratio, cache=cache)
    for n in M.size_series:
        for p in (q for q in M.pressures if q >= 1e-5):
            fo = runs / f"hertz_size_N{n}" / f"p{p:.0e}"
            yield hertz_scene(fo, n, p, M.size_realisations, M.n_bootstrap, "global", M.n_ratio, cache=cache)
    for p in M.harmonic_pressures:
        fo = runs / f"harmonic_N{M.harmonic_n}" / f"p{p:.0e}"
        yield harmonic_scene(fo, M.harmonic_n, p, M.harmonic_realisations, cache=cache)


def validation_estimate(mode, out, workers=None) -> str:
    """What ``granresp validate --MODE --out OUT`` is estimated to cost, in words, without running it.

    The cost model (:mod:`granresp.workflow.costs`) over the mode's ensemble scenes, the stages already
    cached in ``OUT`` at 0 s and the ladders shared between pressures; the rest of the run (controls on
    files, accuracy and statistics studies, figures) is not in the model: the measured time of a whole
    run of the mode (:data:`MEASURED_VALIDATION`) is stated beside it.
    """
    import os

    from .validate.modes import MODES
    from .workflow.costs import estimate, schedule

    M = MODES[mode]
    workers = workers or M.workers or os.cpu_count() or 1
    cache_dir = Path(out) / "runs" / "cache"
    cache = Cache(cache_dir) if cache_dir.exists() else None
    done, cpu, wall_s, n, E = set(), 0.0, 0.0, 0, None
    for sc in _validation_scenes(M, out):
        P = plan(sc)
        E = estimate(P, cache, done=done)
        cpu += E.cpu + E.startup_cpu
        wall_s += schedule(P, E, workers)
        n += len(P.units)
    lines = [
        f"granresp validate --{mode} --out {out}: estimate, nothing run",
        f"  ensembles ({n} packings; cost model of granresp/workflow/costs.json, calibration {E.factor:.2f} x the "
        f"reference machine, {'stages cached in ' + str(cache_dir) + ' at 0 s' if cache else 'nothing cached yet'}): "
        f"CPU {cpu:.0f} s, wall {wall_s + E.process_cpu:.0f} s on {workers} workers (idle machine, "
        f"with {E.process_cpu:.1f} s process start)",
        "  not in the cost model: the controls on files, the accuracy and statistics studies, claims and figures",
        f"  measured for a whole --{mode} run: {MEASURED_VALIDATION.get(mode, 'no measurement recorded')}",
    ]
    cached, total = E.kernels
    if total and cached < total:
        lines.append(f"  numba: {total - cached} of {total} kernels not compiled yet: ~{E.compile_cpu:.0f} CPU s once")
    return "\n".join(lines)


def _cmd_validate(a):

    if a.plan and a.mode in ("scale", "lengths"):
        raise SystemExit(f"granresp validate: --plan estimates --quick and --full, not --{a.mode}")
    if a.packings is not None and a.mode not in ("lengths", "scale"):
        raise SystemExit("granresp validate: --packings applies to --lengths and --scale (its lengths part) only")
    if a.records is not None and a.mode not in ("lengths", "scale"):
        raise SystemExit("granresp validate: --records applies to --lengths and --scale (its lengths part) only")
    if a.mode == "lengths":
        if a.part is not None:
            raise SystemExit("granresp validate: --part applies to --scale only")
        section = run_lengths(
            "lengths",
            out=a.out,
            cache=a.cache,
            workers=a.workers,
            scheduler=a.scheduler,
            quiet=a.quiet,
            packings=a.packings,
            records=a.records,
        )
        print(section.resolve())
        return 0
    if a.mode == "scale":
        parts = None if a.part is None else [x for s in a.part for x in s.split(",") if x]
        section = run_scale(
            "scale",
            out=a.out,
            parts=parts,
            cache=a.cache,
            workers=a.workers,
            scheduler=a.scheduler,
            quiet=a.quiet,
            packings=a.packings,
            records=a.records,
        )
        print(section.resolve())
        return 0
    if a.part is not None or a.cache is not None:
        raise SystemExit("granresp validate: --part and --cache apply to --scale (and --cache to --lengths) only")
    if a.plan:
        print(validation_estimate(a.mode, a.out, a.workers))
        return 0
    report = run_validation(mode=a.mode, out=a.out, scheduler=a.scheduler, quiet=a.quiet, workers=a.workers)
    print(report.resolve())
    return 0


def _current_versions():
    # the cache's other kinds: the accuracy studies' results and the at-scale records (a record store is a cache)
    studies = {f"accuracy:{name}": study_fingerprint(name) for name in STUDIES}
    return maintenance.current_versions({**studies, **record_versions()})


def _left_alone(cache) -> None:
    for path in cache.foreign():
        print(f"left alone {path}: not ours (the cache did not write it)")


def _cmd_cache(a):
    if a.action == "adopt":
        cache, n = maintenance.adopt(a.cache)
        print(f"{cache.root} is marked as a granresp cache ({n} valid entries)")
        return 0
    cache = maintenance.open_cache(a.cache)
    if a.action == "ls":
        print(maintenance.summary(cache, _current_versions()))
        return 0
    if a.action == "du":
        sizes = {}
        for e in cache.entries(read=False):
            sizes[e.kind] = sizes.get(e.kind, 0) + e.size
        for kind in sorted(sizes):
            print(f"{maintenance.human_size(sizes[kind]):>10}  {kind}")
        print(f"{maintenance.human_size(sum(sizes.values())):>10}  total ({cache.root})")
        return 0
    if a.action == "verify":
        n, bad = maintenance.verify(cache)
        for path, why in bad:
            print(f"bad entry {path}: {why}")
        _left_alone(cache)
        print(f"{n - len(bad)} of {n} entries valid in {cache.root}")
        return 1 if bad else 0
    older = maintenance.parse_date(a.older_than) if a.older_than else None
    gone = maintenance.prune(cache, _current_versions(), older_than=older, dry_run=a.dry_run)
    for path, why in gone:
        print(f"{'would remove' if a.dry_run else 'removed'} {path}: {why}")
    _left_alone(cache)
    freed = sum(p.stat().st_size for p, _ in gone if p.exists()) if a.dry_run else None
    tail = f" ({maintenance.human_size(freed)})" if freed is not None else ""
    print(f"{len(gone)} file(s) {'to remove' if a.dry_run else 'removed'}{tail} from {cache.root}")
    return 0


def _positive_int(text):
    """argparse type: an integer >= 1 (argparse turns the ValueError into exit code 2)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return v


def _particles(text):
    """argparse type: a number of particles, an integer >= MIN_N (the fewest ``jam`` accepts)."""
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid int value: {text!r} (a number of particles >= {MIN_N})") from None
    if v < MIN_N:
        raise argparse.ArgumentTypeError(
            f"must be >= {MIN_N} particles (granresp.jamming.protocol.MIN_N: the fewest that jam at every "
            f"law and cell mode), got {text!r}"
        )
    return v


def _positive_float(text):
    """argparse type: a finite number > 0."""
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a number > 0, got {text!r}") from None
    if not (v > 0 and v != float("inf")):
        raise argparse.ArgumentTypeError(f"must be a finite number > 0, got {text!r}")
    return v


#: argparse takes "-1e-3" for an option (its own pattern has no exponent): any number is a value
_NUMBER = re.compile(r"^-(\d+\.?\d*|\.\d+)([eE][-+]?\d+)?$|^-(inf|nan)$", re.IGNORECASE)


def _numbers_are_values(parser):
    """Let ``parser`` read negative numbers in any notation as values (they then fail the type check by name)."""
    parser._negative_number_matcher = _NUMBER
    return parser


def main(argv=None) -> int:
    ap = _numbers_are_values(
        argparse.ArgumentParser(prog="granresp", description="Linear response of jammed granular packings.")
    )
    ap.add_argument("--version", action="version", version=f"granresp {__version__}")
    ap.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    ap.add_argument("-v", "--verbose", action="count", default=0, help="logging (-v info, -vv debug)")
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("demo", help="run the built-in demo and write a report")
    d.add_argument("--out", default="granresp-demo", help="output folder (default: ./granresp-demo)")
    d.add_argument(
        "--n", type=_particles, default=None, help=f"particles per packing, >= {MIN_N} (default: 256, the demo scene's)"
    )
    d.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS, help="no progress output")
    d.set_defaults(func=_cmd_demo)
    r = sub.add_parser("run", help="run a scene (TOML): only the stages its observables need, cached")
    r.add_argument("scene", help="scene file (TOML; granresp/scenes/README.md)")
    r.add_argument(
        "--out", default=None, help="output folder (default: the scene's scene.output, from the current folder)"
    )
    r.add_argument("--workers", type=_positive_int, default=None, help="local worker processes (default: cores)")
    r.add_argument(
        "--scheduler",
        default=None,
        help="Dask scheduler address (needs granresp[distributed]; default: local processes)",
    )
    r.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS, help="no progress output")
    r.set_defaults(func=_cmd_run)
    pl = sub.add_parser("plan", help="print the stages a scene would run and why, without running them")
    pl.add_argument("scene", help="scene file (TOML)")
    pl.add_argument(
        "--out", default=None, help="output folder whose cache counts as done (default: the scene's scene.output)"
    )
    pl.add_argument(
        "--workers", type=_positive_int, default=None, help="workers of the wall-time estimate (default: cores)"
    )
    pl.set_defaults(func=_cmd_plan)
    j = _numbers_are_values(sub.add_parser("jam", help="make a jammed packing and write it as .npz"))
    j.add_argument("n", type=_particles, help=f"number of particles, an integer >= {MIN_N}")
    j.add_argument(
        "pressure",
        type=_positive_float,
        help="target reduced pressure, > 0, in the law's unit ("
        + ", ".join(f"{cls.stress_label} for {name}" for name, cls in sorted(LAWS.items()))
        + ")",
    )
    j.add_argument("output", help="packing file to write, ending in .npz (its folder must exist)")
    j.add_argument(
        "--law", default=DEFAULT_LAW, choices=law_names(), help=f"contact law (default: {DEFAULT_LAW}): {law_help()}"
    )
    _param_option(j)
    j.add_argument(
        "--alpha",
        type=float,
        default=None,
        help="energy exponent of ohern/overlap, > 1 (default: the law's, 2 = harmonic; hertz is 2.5 by definition)",
    )
    j.add_argument("--seed", type=int, default=0, help="seed (>= 0) of the radii and start positions (default: 0)")
    j.add_argument(
        "--polydispersity",
        default="uniform",
        help="radii: 'uniform' (±20%% of the mean), 'bidisperse' (50:50, ratio 1:1.4) or a uniform "
        "half-width in [0, 1) (default: uniform)",
    )
    j.add_argument(
        "--box",
        default="isotropic",
        choices=["isotropic", "shear"],
        help="cell relaxation: isotropic scale only, or full shape (shear-stabilised) (default: isotropic)",
    )
    j.add_argument("--force", action="store_true", help="overwrite an existing output file (default: refuse)")
    j.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS, help="no progress output")
    j.set_defaults(func=_cmd_jam)
    v = sub.add_parser("validate", help="regenerate the validation report (claims table, figures)")
    m = v.add_mutually_exclusive_group()
    m.add_argument(
        "--quick",
        dest="mode",
        action="store_const",
        const="quick",
        help="N = 500, 5 pressures, 4 realisations (default); measured ~6 min wall on 2 shared cores "
        "(374 s, 270 CPU s, numba cache cold; 215 s warm; --plan estimates it for this machine and folder)",
    )
    m.add_argument(
        "--full",
        dest="mode",
        action="store_const",
        const="full",
        help="paper-sized: N = 1e3 global, 1e4 local, 6 pressures, 20 realisations; resumable",
    )
    m.add_argument(
        "--scale",
        dest="mode",
        action="store_const",
        const="scale",
        help="the at-scale tier (N = 4e4 lengths, 216-realisation Fig. 3a, ensembles; hours of CPU): "
        "cached outside the repository, resumable; writes OUT/scale/ and its section of OUT/REPORT.md",
    )
    m.add_argument(
        "--lengths",
        dest="mode",
        action="store_const",
        const="lengths",
        help="the length scales near jamming: bulk lengths (ω*, ℓ_L, ℓ_T, compliance crossovers, dipoles) at "
        "N = 1e4 and 4e4 beside the at-scale tier's local lengths (hours of CPU; the --scale cache, resumable); "
        "writes OUT/lengths/ and its section of OUT/REPORT.md",
    )
    v.set_defaults(mode="quick")
    v.add_argument(
        "--part",
        action="append",
        default=None,
        help=f"--scale only: compute these parts ({', '.join(SCALE_PARTS)}; repeat or comma-separate); "
        "the others are rendered from the cache as far as it holds them (default: every part)",
    )
    v.add_argument(
        "--cache",
        default=None,
        help="--scale and --lengths: the stage cache (default $XDG_CACHE_HOME/granresp/validate-scale/cache)",
    )
    v.add_argument(
        "--packings",
        default=None,
        help="--lengths, and --scale's lengths part: run on the packing files DIR/N{n}/p{p:.0e}/*.npz instead of "
        "jamming (default: jam)",
    )
    v.add_argument(
        "--records",
        default=None,
        help="--lengths, and --scale's lengths part: the per-seed record store (e.g. validation/data/scale_records): "
        "an (N, p) recorded for every realisation is read from it; the ones cached or computed are recorded there "
        "(default: none; everything from the cache)",
    )
    v.add_argument(
        "--plan",
        action="store_true",
        help="print the estimated CPU and wall time (cost model + measured runs), run nothing (not with --scale)",
    )
    v.add_argument(
        "--workers",
        type=_positive_int,
        default=None,
        help="local worker processes (default: the mode's, else all cores)",
    )
    v.add_argument("--out", default="granresp-validation", help="report folder (default: ./granresp-validation)")
    v.add_argument(
        "--scheduler",
        default=None,
        help="Dask scheduler address (needs granresp[distributed]; default: local processes)",
    )
    v.set_defaults(func=_cmd_validate)
    c = sub.add_parser("cache", help="inspect and clean a result cache: ls | verify | prune | du | adopt")
    cs = c.add_subparsers(dest="action", required=True)
    for name, what in (
        ("ls", "entries per stage kind: count, size, code versions, age"),
        ("verify", "read every entry and check its format and checksum (exit code 1 on a bad one)"),
        ("prune", "remove the entries no current code can use (files the cache did not write stay)"),
        ("du", "size per stage kind"),
        ("adopt", "mark a cache made before caches were tagged (only if every file in it is a valid entry)"),
    ):
        q = cs.add_parser(name, help=what)
        q.add_argument("cache", help="the cache folder (a scene's scene.cache, default OUTPUT/cache)")
        if name == "prune":
            q.add_argument("--older-than", default=None, metavar="DATE", help="also remove entries made before DATE")
            q.add_argument("--dry-run", action="store_true", help="list what would go, remove nothing")
    c.set_defaults(func=_cmd_cache)
    i = sub.add_parser("info", help="pressure, z, Δz, rattlers and residual of a packing file")
    i.add_argument("packing")
    i.add_argument("--json", action="store_true", help="the summary as JSON (units as separate *_unit keys)")
    i.add_argument(
        "--law",
        choices=law_names(),
        default=None,
        help="contact law of a file that carries none (a LAMMPS file granresp did not write); "
        "refused if it contradicts the file's",
    )
    i.add_argument("--alpha", type=float, default=None, help="the law's energy exponent (default: the law's)")
    i.add_argument("--epsilon", type=float, default=None, help="the law's energy scale (E* for hertz; default 1)")
    _param_option(i)
    i.set_defaults(func=_cmd_info)
    a = ap.parse_args(argv)
    if a.verbose:
        logging.basicConfig(
            level=logging.INFO if a.verbose == 1 else logging.DEBUG,
            format="%(asctime)s %(name)s %(levelname)s %(message)s",
        )
    if getattr(a, "polydispersity", None) not in (None, "uniform", "bidisperse"):
        try:
            a.polydispersity = float(a.polydispersity)
        except ValueError:
            ap.error(f"--polydispersity must be 'uniform', 'bidisperse' or a width, got {a.polydispersity!r}")

    # bad input (a file, an argument, a scene) is exit code 2 with one line, never a traceback
    try:
        return a.func(a)
    except (ValueError, OSError) as exc:
        print(f"granresp: error: {exc}", file=sys.stderr)
        return 2
    except GranrespError as exc:  # a computation that could not be completed (jamming, solver, lost worker)
        print(f"granresp: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("granresp: interrupted (finished stages are cached: rerun to resume)", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())

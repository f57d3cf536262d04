"""Command line: ``granresp demo | run SCENE | plan SCENE | validate | jam | info | cache``."""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys

from .core import jsonio
from .core.errors import GranrespError
from .core.packing import Packing
from .jamming.protocol import jam
from .validate.accuracy import STUDIES, study_fingerprint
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


def _cmd_jam(a):

    pk = jam(
        a.n,
        a.pressure,
        law=a.law,
        seed=a.seed,
        polydispersity=a.polydispersity,
        alpha=a.alpha,
        box=a.box,
        progress=not a.quiet,
    )
    pk.save(a.output)
    if not a.quiet:
        print(jsonio.dumps(jsonio.nulled(pk.summary())))
    return 0


def _cmd_info(a):

    s = Packing.load(a.packing).summary()
    if a.json:
        print(jsonio.dumps(jsonio.nulled(s)))
    else:
        w = max(map(len, s))
        for k, v in s.items():
            print(f"{k:<{w}}  {v:.10g}" if isinstance(v, float) else f"{k:<{w}}  {v}")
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


def _cmd_validate(a):

    if a.mode == "scale":
        parts = None if a.part is None else [x for s in a.part for x in s.split(",") if x]
        section = run_scale(
            "scale", out=a.out, parts=parts, cache=a.cache, workers=a.workers, scheduler=a.scheduler, quiet=a.quiet
        )
        print(section.resolve())
        return 0
    if a.part is not None or a.cache is not None:
        raise SystemExit("granresp validate: --part and --cache apply to --scale only")
    report = run_validation(mode=a.mode, out=a.out, scheduler=a.scheduler, quiet=a.quiet, workers=a.workers)
    print(report.resolve())
    return 0


def _current_versions():
    return maintenance.current_versions({f"accuracy:{name}": study_fingerprint(name) for name in STUDIES})


def _cmd_cache(a):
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
        print(f"{n - len(bad)} of {n} entries valid in {cache.root}")
        return 1 if bad else 0
    older = maintenance.parse_date(a.older_than) if a.older_than else None
    gone = maintenance.prune(cache, _current_versions(), older_than=older, dry_run=a.dry_run)
    for path, why in gone:
        print(f"{'would remove' if a.dry_run else 'removed'} {path}: {why}")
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


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(prog="granresp", description="Linear response of jammed granular packings.")
    ap.add_argument("-q", "--quiet", action="store_true", help="no progress output")
    ap.add_argument("-v", "--verbose", action="count", default=0, help="logging (-v info, -vv debug)")
    sub = ap.add_subparsers(dest="cmd", required=True)
    d = sub.add_parser("demo", help="run the built-in demo and write a report")
    d.add_argument("--out", default="granresp-demo", help="output folder (default: ./granresp-demo)")
    d.add_argument("--n", type=int, default=None, help="particles per packing (default 256)")
    d.set_defaults(func=_cmd_demo)
    r = sub.add_parser("run", help="run a scene (TOML): only the stages its observables need, cached")
    r.add_argument("scene")
    r.add_argument("--out", default=None, help="output folder (default: the scene's scene.output)")
    r.add_argument("--workers", type=_positive_int, default=None, help="local worker processes (default: cores)")
    r.add_argument("--scheduler", default=None, help="Dask scheduler address (needs granresp[distributed])")
    r.add_argument("-q", "--quiet", action="store_true", default=argparse.SUPPRESS)
    r.set_defaults(func=_cmd_run)
    pl = sub.add_parser("plan", help="print the stages a scene would run and why, without running them")
    pl.add_argument("scene")
    pl.add_argument("--out", default=None)
    pl.add_argument(
        "--workers", type=_positive_int, default=None, help="workers of the wall-time estimate (default: cores)"
    )
    pl.set_defaults(func=_cmd_plan)
    j = sub.add_parser("jam", help="make a jammed packing and write it as .npz")
    j.add_argument("n", type=int)
    j.add_argument("pressure", type=float, help="reduced pressure (E* <R> for hertz, eps/<d>^2 for ohern and overlap)")
    j.add_argument("output", help="packing file to write (.npz)")
    j.add_argument("--law", default="hertz", choices=["hertz", "ohern", "overlap"])
    j.add_argument("--alpha", type=float, default=None)
    j.add_argument("--seed", type=int, default=0)
    j.add_argument("--polydispersity", default="uniform")
    j.add_argument(
        "--box",
        default="isotropic",
        choices=["isotropic", "shear"],
        help="cell relaxation: isotropic scale only (default) or full shape (shear-stabilised)",
    )
    j.set_defaults(func=_cmd_jam)
    v = sub.add_parser("validate", help="regenerate the validation report (claims table, figures)")
    m = v.add_mutually_exclusive_group()
    m.add_argument(
        "--quick",
        dest="mode",
        action="store_const",
        const="quick",
        help="N = 500, 5 pressures, 4 realisations (default)",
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
    v.set_defaults(mode="quick")
    v.add_argument(
        "--part",
        action="append",
        default=None,
        help=f"--scale only: compute these parts ({', '.join(SCALE_PARTS)}; repeat or comma-separate); "
        "the others are rendered from the cache as far as it holds them",
    )
    v.add_argument(
        "--cache",
        default=None,
        help="--scale only: the stage cache (default $XDG_CACHE_HOME/granresp/validate-scale/cache)",
    )
    v.add_argument("--workers", type=int, default=None, help="local worker processes (default: all cores)")
    v.add_argument("--out", default="granresp-validation", help="report folder (default: ./granresp-validation)")
    v.add_argument("--scheduler", default=None, help="Dask scheduler address (needs granresp[distributed])")
    v.set_defaults(func=_cmd_validate)
    c = sub.add_parser("cache", help="inspect and clean a result cache: ls | verify | prune | du")
    cs = c.add_subparsers(dest="action", required=True)
    for name, what in (
        ("ls", "entries per stage kind: count, size, code versions, age"),
        ("verify", "read every entry and check its format and checksum (exit code 1 on a bad one)"),
        ("prune", "remove the entries no current code can use (and files that are not entries)"),
        ("du", "size per stage kind"),
    ):
        q = cs.add_parser(name, help=what)
        q.add_argument("cache", help="the cache folder (a scene's scene.cache, default OUTPUT/cache)")
        if name == "prune":
            q.add_argument("--older-than", default=None, metavar="DATE", help="also remove entries made before DATE")
            q.add_argument("--dry-run", action="store_true", help="list what would go, remove nothing")
    c.set_defaults(func=_cmd_cache)
    i = sub.add_parser("info", help="pressure, z, Δz, rattlers and residual of a packing file")
    i.add_argument("packing")
    i.add_argument("--json", action="store_true")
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

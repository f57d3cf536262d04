"""``granresp demo``: the README's main job, the built-in scene ``granresp/scenes/demo.toml``.

Jams Hertzian packings down a pressure ladder, computes their elastic
moduli, Δz and the distribution of the displacement angle α under shear and
compression, and writes ``report.md``, ``results.json`` and figures into the
output folder. Every stage is cached there, so a second run is served from
the cache. Appends the fitted scaling exponents to the report, over the packings
stable to shear (as the moduli figure fits them; the demo's packings are
shear-stabilised: all of them).
"""

from __future__ import annotations

import tomllib
from pathlib import Path

import numpy as np

from ..core import checks
from ..jamming.protocol import MIN_N
from ..response.rings import loglog_slope
from .runner import run_scene
from .scene import SCENES, parse_scene

DEMO_SCENE = SCENES / "demo.toml"


def demo_scene(out="granresp-demo", n=None, pressures=None, seeds=None):
    """The demo scene with optional overrides (a validated :class:`granresp.workflow.scene.Scene`).

    A bad override is a ValueError naming the argument (``n``: ``granresp demo --n``), not the
    built-in scene's key it would replace.

    Parameters
    ----------
    out : str or path-like
        The output folder (resolved to an absolute path; created by the run), the scene's
        ``scene.output``. Default ``granresp-demo`` in the current folder.
    n : int, optional
        Particles per packing, >= :data:`granresp.jamming.protocol.MIN_N` (20; ``granresp demo
        --n``); default the scene's 256.
    pressures : sequence of float, optional
        The pressure ladder, reduced pressures (the Hertz law's unit ``E* <R>``), each > 0;
        default the scene's ``[1e-1, 1e-2, 1e-3, 1e-4]``.
    seeds : sequence of int, optional
        Consecutive random seeds, one packing per seed and pressure (the scene's ``seed`` and
        ``realisations``); default the scene's ``0, 1``.

    Returns
    -------
    granresp.workflow.scene.Scene
        The validated scene ``granresp/scenes/demo.toml`` with the overrides given.

    Raises
    ------
    ValueError
        A bad override: ``n`` not an integer >= 20, seeds not consecutive, or a value the
        scene's validation refuses (:class:`granresp.workflow.scene.SceneError`, e.g. a
        pressure <= 0).
    """
    data = tomllib.loads(DEMO_SCENE.read_text())
    data["scene"]["output"] = str(Path(out).resolve())
    if n is not None:
        data["packings"]["n"] = checks.integer("argument 'n' (--n: particles per packing)", n, MIN_N)
    if pressures is not None:
        data["packings"]["pressures"] = [float(p) for p in pressures]
    if seeds is not None:
        seeds = [int(s) for s in seeds]
        if seeds != list(range(seeds[0], seeds[0] + len(seeds))):
            raise ValueError(f"demo seeds must be consecutive, got {seeds}")
        data["packings"]["seed"], data["packings"]["realisations"] = seeds[0], len(seeds)
    return parse_scene(data, source=str(DEMO_SCENE), root=DEMO_SCENE.parent)


def run_demo(out="granresp-demo", n=None, pressures=None, seeds=None, quiet=False, workers=None) -> Path:
    """Run the demo scene; returns the path of its ``report.md``.

    Every stage is cached in ``out``, so a second run is served from the cache. The exponents
    of K, G and Δz fitted over the packings stable to shear are appended to the report.

    Parameters
    ----------
    out : str or path-like
        The output folder (resolved to an absolute path; created by the run), the scene's
        ``scene.output``. Default ``granresp-demo`` in the current folder.
    n : int, optional
        Particles per packing, >= :data:`granresp.jamming.protocol.MIN_N` (20; ``granresp demo
        --n``); default the scene's 256.
    pressures : sequence of float, optional
        The pressure ladder, reduced pressures (the Hertz law's unit ``E* <R>``), each > 0;
        default the scene's ``[1e-1, 1e-2, 1e-3, 1e-4]``.
    seeds : sequence of int, optional
        Consecutive random seeds, one packing per seed and pressure (the scene's ``seed`` and
        ``realisations``); default the scene's ``0, 1``.
    quiet : bool
        No progress output.
    workers : int, optional
        Local worker processes (default: all cores; 1 runs in-process).

    Returns
    -------
    pathlib.Path
        The run's ``report.md`` in ``out``.
    """

    res = run_scene(demo_scene(out, n, pressures, seeds), workers=workers, quiet=quiet)
    every = list(res.results["values"]["packings"].values())
    rows = [r for r in every if r.get("stable_to_shear", True)]  # as the moduli figure's fits
    P = np.array([r["reduced_pressure"] for r in rows])
    lines = []
    fit = {
        k: loglog_slope(P, [r["moduli"][k] if k in ("K", "G") else r[k] for r in rows]) for k in ("K", "G", "delta_z")
    }
    if all(np.isfinite(list(fit.values()))):
        over = "" if len(rows) == len(every) else f" (the {len(rows)} of {len(every)} packings stable to shear)"
        lines = [
            "",
            f"Fitted exponents over this range{over}: K ~ p^{fit['K']:.2f}, G ~ p^{fit['G']:.2f}, "
            f"Δz ~ p^{fit['delta_z']:.2f} (paper: 0.38 ± 0.03, 0.70 ± 0.08, and Δz ~ p^1/3).",
        ]
    with open(res.report, "a") as fh:
        fh.write("\n".join(lines) + "\n")
    return res.report

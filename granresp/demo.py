"""``granresp demo``: the README's main job on embedded defaults.

Jams a few small Hertzian packings down a pressure ladder, computes their
elastic moduli and the distribution of the displacement angle alpha under
shear and compression, and writes ``report.md``, ``results.json`` and plots
into the output folder. Takes well under a minute on two cores.
"""

from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

DEFAULTS = dict(n=256, pressures=(1e-1, 1e-2, 1e-3, 1e-4), seeds=(0, 1), law="hertz")


def run_demo(out="granresp-demo", n=None, pressures=None, seeds=None, quiet=False) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from . import __version__
    from .jamming import jam_series
    from .loads import Compression, SimpleShear
    from .moduli import elastic_moduli
    from .response import respond

    n = n or DEFAULTS["n"]
    pressures = list(pressures or DEFAULTS["pressures"])
    seeds = list(seeds or DEFAULTS["seeds"])
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    rows, alphas = [], {p: {"shear": [], "compression": []} for p in pressures}
    for seed in seeds:
        for pk in jam_series(n, pressures, law="hertz", seed=seed, progress=not quiet):
            p = pk.metadata["target_pressure"]
            m = elastic_moduli(pk)
            rows.append(dict(seed=seed, pressure=pk.reduced_pressure, z=pk.z, delta_z=pk.delta_z,
                             n_rattlers=pk.n_rattlers, relative_residual=pk.relative_residual,
                             K=m.K / pk.pressure_unit, G=m.G / pk.pressure_unit,
                             K_phys=m.K_phys / pk.pressure_unit, G_phys=m.G_phys / pk.pressure_unit,
                             solver=m.solver_info.method))
            alphas[p]["shear"].append(respond(pk, SimpleShear(1e-6)).alpha)
            alphas[p]["compression"].append(respond(pk, Compression(1e-6)).alpha)
            if not quiet:
                print(f"seed {seed}  p = {p:.0e}  z = {pk.z:.3f}  K = {rows[-1]['K']:.4g}  G = {rows[-1]['G']:.4g}")
    P = np.array([r["pressure"] for r in rows])
    K = np.array([r["K"] for r in rows])
    G = np.array([r["G"] for r in rows])
    dz = np.array([r["delta_z"] for r in rows])
    fit = {name: float(np.polyfit(np.log(P), np.log(v), 1)[0]) for name, v in (("K", K), ("G", G), ("delta_z", dz))}

    fig, ax = plt.subplots(1, 3, figsize=(12, 3.8))
    ax[0].loglog(P, K, "s", label=f"K  (slope {fit['K']:.2f})")
    ax[0].loglog(P, G, "D", label=f"G  (slope {fit['G']:.2f})")
    ax[0].loglog(P, dz, "o", label=f"Δz (slope {fit['delta_z']:.2f})")
    ax[0].set_xlabel("p  [E* <R>]")
    ax[0].set_ylabel("K, G  [E* <R>];  Δz")
    ax[0].legend(fontsize=8)
    ax[0].set_title("moduli and Δz vs pressure")
    bins = np.linspace(0, np.pi, 41)
    for k, case in enumerate(("shear", "compression")):
        for p in pressures:
            h, e = np.histogram(np.concatenate(alphas[p][case]), bins=bins, density=True)
            ax[k + 1].plot(0.5 * (e[1:] + e[:-1]), h, label=f"p = {p:.0e}")
        ax[k + 1].set_xlabel("α = atan2(|u⊥|, u∥)")
        ax[k + 1].set_ylabel("P(α)")
        ax[k + 1].set_title(f"P(α), {case}")
        ax[k + 1].legend(fontsize=8)
    fig.tight_layout()
    for ext in ("png", "pdf"):
        fig.savefig(out / f"moduli_and_alpha.{ext}", dpi=120)
    plt.close(fig)

    seconds = time.perf_counter() - t0
    results = dict(version=__version__, law="hertz", units={"pressure": "E* <R>", "K": "E* <R>", "G": "E* <R>"},
                   conventions="energy-convention moduli C = (1/A) d2U/de de (DESIGN.md); K_phys = K + p/2, "
                               "G_phys = G - p/2 are the stress-strain moduli",
                   N=n, seeds=seeds, pressures=pressures, exponents=fit, rows=rows, seconds=seconds)
    (out / "results.json").write_text(json.dumps(results, indent=1))
    lines = [
        "# granresp demo report", "",
        f"{len(seeds)} Hertzian packings of N = {n} (radii uniform ±20%), decompressed down p = "
        f"{', '.join(f'{p:.0e}' for p in pressures)} (pressure in E* <R>), each Newton-polished; elastic "
        "moduli from the non-affine linear response to global strain (energy convention, DESIGN.md).", "",
        "![moduli and P(alpha)](moduli_and_alpha.png)", "",
        f"Fitted exponents over this range: K ~ p^{fit['K']:.2f}, G ~ p^{fit['G']:.2f}, "
        f"Δz ~ p^{fit['delta_z']:.2f} (paper: 1/3, 2/3, 1/3).", "",
        "| seed | p | z | Δz | rattlers | max net force / <f> | K | G | solver |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    lines += [f"| {r['seed']} | {r['pressure']:.3e} | {r['z']:.4f} | {r['delta_z']:.4f} | {r['n_rattlers']} | "
              f"{r['relative_residual']:.1e} | {r['K']:.5g} | {r['G']:.5g} | {r['solver']} |" for r in rows]
    lines += ["", f"granresp {__version__}; {seconds:.1f} s. Numbers: `results.json`."]
    report = out / "report.md"
    report.write_text("\n".join(lines) + "\n")
    return report

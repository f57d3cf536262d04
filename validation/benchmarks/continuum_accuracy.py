"""Accuracy vs cost of the continuum twins (issue 6).

Relative L2 error of the FE displacement (and stress) against the exact
solutions over the annulus 0.2 R <= r <= 0.9 R (Gauss-Legendre in r x
trapezoid in theta, evaluated exactly on the FE function), as a function of
element order, boundary mesh size and grading, with the wall time per solve:

* ``fresh``  -- mesh + assembly + factorisation + solve (a new geometry);
* ``new K/G`` -- reusing mesh and assembled parts, new factorisation;
* ``cached`` -- same K/G as before, rescaled by 1/G (what a fit pays).

Usage::

    python validation/benchmarks/continuum_accuracy.py [OUTDIR] [--large]
        [--append-results]

writes ``continuum_accuracy.png`` and ``continuum_accuracy.md`` to OUTDIR
(default: next to this script); ``--append-results`` appends the tables to
``RESULTS.md`` next to this script; ``--large`` adds the AMG-vs-LU
comparison on a ~260k-dof P2 disk.
"""

import os

# OpenBLAS threads make small dense/vector kernels erratic on a shared
# machine; time single-threaded unless the caller chose otherwise.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import argparse  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

import continuum  # noqa: E402
from continuum import analytic as an  # noqa: E402
from granresp.validate.accuracy import annulus_quadrature, relative_l2  # noqa: E402

HERE = Path(__file__).resolve().parent
K, G, R = 3.0, 1.0, 1.0
F = np.array([1.0, 0.5])
INNER, U0 = 0.1, 0.002


PTS, WTS = annulus_quadrature(0.2 * R, 0.9 * R)


def rel_l2(a, b):
    return relative_l2(a, b, WTS)


def timed(f, *a, **kw):
    t = time.perf_counter()
    out = f(*a, **kw)
    return out, time.perf_counter() - t


def run_point_load(order, grading, h):
    prob, t_fresh = timed(
        lambda: continuum.PointLoadProblem(R, mesh_size=h, order=order, grading=grading).solve(K, G, F)
    )
    sol = prob
    p = sol.problem
    _, t_new = timed(p.solve, 2.0 * K, G, F)  # new K/G: refactorise
    _, t_cached = timed(p.solve, 4.0 * K, 2.0 * G, F)  # same K/G as above
    u = sol.displacement(PTS)
    s = sol.stress(PTS)
    return dict(
        problem="point load",
        order=order,
        grading=grading,
        h=h,
        ndofs=sol.info.ndofs,
        method=sol.info.method,
        err_u=rel_l2(u, an.clamped_disk_displacement(K, G, R, PTS, F)),
        err_s=rel_l2(s, an.clamped_disk_stress(K, G, R, PTS, F)),
        t_fresh=t_fresh,
        t_new=t_new,
        t_cached=t_cached,
    )


def run_inflation(order, grading, h):
    sol, t_fresh = timed(
        lambda: continuum.InflationProblem(R, INNER, mesh_size=h, order=order, grading=grading).solve(K, G, U0)
    )
    p = sol.problem
    _, t_new = timed(p.solve, 2.0 * K, G, U0)
    _, t_cached = timed(p.solve, 4.0 * K, 2.0 * G, U0)
    u, s = sol.displacement(PTS), sol.stress(PTS)
    return dict(
        problem="inflation",
        order=order,
        grading=grading,
        h=h,
        ndofs=sol.info.ndofs,
        method=sol.info.method,
        err_u=rel_l2(u, an.lame_displacement(K, G, R, INNER, PTS, U0)),
        err_s=rel_l2(s, an.lame_stress(K, G, R, INNER, PTS, U0)),
        t_fresh=t_fresh,
        t_new=t_new,
        t_cached=t_cached,
    )


def rates(rows):
    """Observed order between successive mesh sizes of one series."""
    out = [float("nan")]
    for a, b in zip(rows[:-1], rows[1:]):
        out.append(np.log(a["err_u"] / b["err_u"]) / np.log(a["h"] / b["h"]))
    return out


def table(rows):
    lines = [
        "| problem | order | grading | h/R | dofs | solver | "
        "L2 err u | rate | L2 err σ | fresh [s] | new K/G [s] | "
        "cached [ms] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['problem']} | P{r['order']} | {r['grading']:g} | "
            f"1/{R / r['h']:.0f} | {r['ndofs']} | {r['method']} | "
            f"{r['err_u']:.2e} | {r['rate']:.2f} | {r['err_s']:.2e} | "
            f"{r['t_fresh']:.3f} | {r['t_new']:.3f} | "
            f"{1e3 * r['t_cached']:.2f} |"
        )
    return "\n".join(lines)


def large_comparison():
    """AMG(-CG, rigid-body near-nullspace, 2x2 BSR) vs sparse LU vs AMG
    without near-nullspace on a large P2 disk."""
    import pyamg
    from scipy.sparse.linalg import splu

    p, t_setup = timed(continuum.PointLoadProblem, R, mesh_size=R / 46, order=2)
    A = p._matrix(K / G)
    b = p.load[p.free] @ F
    lines = [f"P2 disk, h = R/46, {p.ndofs} dofs ({A.shape[0]} free), mesh + assembly {t_setup:.1f} s:", ""]
    _, t_lu = timed(lambda: splu(A.tocsc(), permc_spec="MMD_AT_PLUS_A").solve(b))
    lines.append(f"* sparse LU (SuperLU, MMD_AT_PLUS_A): {t_lu:.1f} s")
    x, info = continuum.solve.solve_spd(A, b, "amg", continuum.elasticity.rigid_body_modes(p.basis)[p.free])
    lines.append(
        f"* AMG-CG with rigid-body modes: {info.iterations} "
        f"iterations, {info.seconds:.1f} s (setup included), "
        f"relative residual {info.residual:.1e}"
    )
    ml = pyamg.smoothed_aggregation_solver(
        A.tobsr(blocksize=(2, 2)), symmetry="symmetric", improve_candidates=None, max_coarse=500, coarse_solver="splu"
    )
    res = []
    _, t = timed(ml.solve, b, tol=1e-10, accel="cg", maxiter=500, residuals=res)
    lines.append(
        f"* AMG-CG, 2x2 blocks, translations only (pyamg's default "
        f"B for BSR): {len(res) - 1} iterations, {t:.1f} s, "
        f"relative residual {res[-1] / res[0]:.1e}"
    )
    ml = pyamg.smoothed_aggregation_solver(
        A.tocsr(), symmetry="symmetric", improve_candidates=None, max_coarse=500, coarse_solver="splu"
    )
    res = []
    _, t = timed(ml.solve, b, tol=1e-10, accel="cg", maxiter=500, residuals=res)
    lines.append(
        f"* AMG-CG, scalar CSR, constant B (no elasticity "
        f"near-nullspace): {len(res) - 1} iterations, {t:.1f} s, "
        f"relative residual {res[-1] / res[0]:.1e}"
    )
    return "\n".join(lines)


def plot(rows, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 2, figsize=(11, 4.2))
    series = {}
    for r in rows:
        series.setdefault((r["problem"], r["order"], r["grading"]), []).append(r)
    for (prob, order, g), rs in series.items():
        style = "-o" if prob == "point load" else "--s"
        lab = f"{prob}, P{order}, grading {g:g}"
        ax[0].loglog([R / r["h"] for r in rs], [r["err_u"] for r in rs], style, label=lab, ms=4)
        ax[1].loglog([r["t_fresh"] for r in rs], [r["err_u"] for r in rs], style, label=lab, ms=4)
    x = np.array([4.0, 32.0])
    ax[0].loglog(x, 0.3 * (x / 4) ** -2, "k:", lw=1, label="h²")
    ax[0].loglog(x, 3e-3 * (x / 4) ** -3, "k-.", lw=1, label="h³")
    for a in ax:
        a.axhline(1e-4, color="grey", lw=0.8)
        a.set_ylabel("relative L2 error of u, 0.2R ≤ r ≤ 0.9R")
        a.grid(True, which="both", alpha=0.3)
    ax[1].axvline(0.5, color="grey", lw=0.8)
    ax[0].set_xlabel("R / h (boundary element size)")
    ax[1].set_xlabel("time per fresh solve [s] (mesh+assembly+solve)")
    ax[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("outdir", nargs="?", default=str(HERE))
    ap.add_argument("--large", action="store_true")
    ap.add_argument("--append-results", action="store_true")
    args = ap.parse_args(argv)
    out = Path(args.outdir)
    out.mkdir(parents=True, exist_ok=True)

    continuum.point_load(K, G, R, F, mesh_size=0.5)  # warm up imports
    rows = []
    plan = [
        ("point load", 1, 1.0, [4, 6, 8, 12, 16, 24, 32]),
        ("point load", 2, 1.0, [4, 6, 8, 10, 12, 16, 20]),
        ("point load", 1, 0.0, [4, 8, 16, 32]),
        ("point load", 2, 0.0, [4, 8, 16, 24]),
        ("point load", 2, 0.5, [4, 8, 10, 16]),
        ("inflation", 1, 1.0, [4, 8, 16, 32]),
        ("inflation", 2, 1.0, [4, 8, 10, 16]),
    ]
    for prob, order, g, ns in plan:
        run = run_point_load if prob == "point load" else run_inflation
        series = [run(order, g, R / n) for n in ns]
        for r, q in zip(series, rates(series)):
            r["rate"] = q
            print(
                f"{prob:10s} P{order} g={g:g} h=R/{R / r['h']:<4.0f} "
                f"dofs={r['ndofs']:7d} err_u={r['err_u']:.2e} "
                f"rate={q:5.2f} err_s={r['err_s']:.2e} "
                f"fresh={r['t_fresh']:.3f}s new={r['t_new']:.3f}s "
                f"cached={1e3 * r['t_cached']:.2f}ms",
                flush=True,
            )
        rows += series

    d = run_point_load(2, 1.0, R / 10)
    default = (
        f"Default `point_load` settings (P2, mesh_size = R/10, "
        f"grading 1, min_size = mesh_size/5): {d['ndofs']} dofs, "
        f"relative L2 error {d['err_u']:.2e} (stress "
        f"{d['err_s']:.2e}), {d['t_fresh']:.3f} s fresh, "
        f"{d['t_new']:.3f} s for a new K/G on the same mesh, "
        f"{1e3 * d['t_cached']:.2f} ms for a repeated K/G."
    )
    print(default)
    text = [
        "K = 3, G = 1, R = 1, F = (1, 0.5); inflation: a = 0.1 R, "
        "u_r(a) = 0.002.  Rates are log(e_i-1/e_i)/log(h_i-1/h_i).  "
        f"OPENBLAS_NUM_THREADS={os.environ['OPENBLAS_NUM_THREADS']}.",
        "",
        default,
        "",
        table(rows),
    ]
    if args.large:
        lc = large_comparison()
        print(lc)
        text += ["", lc]
    plot(rows, out / "continuum_accuracy.png")
    (out / "continuum_accuracy.md").write_text("\n".join(text) + "\n")
    if args.append_results:
        res = HERE / "RESULTS.md"
        with open(res, "a") as f:
            f.write(
                "\n## Continuum (issue 6)\n\n"
                "Produced by `python validation/benchmarks/"
                "continuum_accuracy.py --large --append-results` "
                "(plot: `continuum_accuracy.png`).\n\n"
            )
            f.write("\n".join(text) + "\n")
    print(f"wrote {out / 'continuum_accuracy.png'}")


if __name__ == "__main__":
    main()

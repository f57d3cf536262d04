"""Shift-invert Lanczos for the lowest mode of a stable backbone: why a large jam can stall in the escape.

:func:`granresp.jamming.newton.escape_saddle` finds the lowest eigenpair of the pinned backbone's
dynamical matrix ``H`` above ``ESCAPE_DENSE_MAX`` unknowns with ARPACK in shift-invert mode about 0,
``which="SA"`` (the smallest algebraic of ``1/w``: a negative ``w`` whenever there is one). Where
``H`` has no negative eigenvalue, the smallest algebraic ``1/w`` is ``1/w_max``, inside the dense
cluster of the stiff modes' ``1/w`` near 0, and Lanczos converges to it at a crawl; ARPACK's default
budget is ``10 n`` iterations. The polish calls the escape without a negative mode when Newton stalls
above the float64 floor, so a large jam that stalls there spends that budget (N = 1.6e5, p = 1e-4,
seed 11 of ``validation/scale_chain.py``: ~75 CPU min over two sittings, unfinished, in the eigensolve at
every look; see RESULTS.md, "Large N: the N = 1.6e5 ensemble").

This jams one packing, builds its pinned backbone's ``H`` exactly as the escape does, and times
``"LM"`` (the eigenvalue nearest 0) against ``"SA"`` with a capped ``maxiter``.

    python validation/benchmarks/escape_shift_invert.py [--n 4096] [--p 1e-3] [--maxiter 2000 20000]
"""

from __future__ import annotations

import argparse
import time

import numpy as np
import scipy.sparse.linalg as spla

import granresp
from granresp.core.rattlers import find_rattlers
from granresp.jamming.newton import _pinned_backbone
from granresp.linalg.hessian import dof_index, dynamical_matrix


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--n", type=int, default=4096)
    ap.add_argument("--p", type=float, default=1e-3)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--maxiter", type=int, nargs="+", default=[2000, 20000])
    a = ap.parse_args(argv)
    P = granresp.jam(a.n, a.p, seed=a.seed)
    c = P.contacts
    back, pin = _pinned_backbone(c, find_rattlers(c.i, c.j, c.n, a.n))
    H = dynamical_matrix(back, dof_index(pin)).tocsc()
    v0 = np.ones(H.shape[0])
    w_max = spla.eigsh(H, k=1, which="LA", return_eigenvectors=False)[0]
    print(f"N = {a.n}, p = {a.p:g}, seed {a.seed}: {H.shape[0]} unknowns, largest eigenvalue {w_max:.4g}")
    for which, maxiter in [("LM", None)] + [("SA", m) for m in a.maxiter]:
        t = time.process_time()
        try:
            w = spla.eigsh(H, k=1, sigma=0.0, which=which, v0=v0, maxiter=maxiter, return_eigenvectors=False)
            got = f"eigenvalue {w[0]:.4g}"
        except spla.ArpackNoConvergence:
            got = "no convergence"
        print(f"  shift-invert about 0, which={which}, maxiter={maxiter}: {got}, {time.process_time() - t:.1f} CPU s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

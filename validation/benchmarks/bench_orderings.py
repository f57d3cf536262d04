"""Fill-reducing orderings of Newton's LU: SuperLU's own against nested dissection, on one packing.

Run by hand (not a test)::

    granresp jam 100000 1e-2 pk.npz
    python validation/benchmarks/bench_orderings.py pk.npz

Builds the backbone's dynamical matrix with one particle pinned (as ``jamming.newton`` does) and
prints, per ordering, the CPU seconds of ordering and factorisation (``splu`` with threshold
pivoting 0.01 in symmetric mode, as Newton's), the factor's non-zeros per unknown, and the residual
of one solve. Results: validation/benchmarks/RESULTS.md, 'Newton at N = 1e5: the ordering of the LU'.
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from granresp.core.packing import Packing
from granresp.linalg.hessian import dof_index, dynamical_matrix
from granresp.linalg.solvers import _node_graph, coordinate_dissection, nested_dissection


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("packing")
    ap.add_argument("--skip", default="", help="comma-separated orderings to leave out (e.g. mmd,colamd)")
    a = ap.parse_args(argv)
    pk = Packing.load(a.packing)
    free = ~np.asarray(pk.rattlers)
    free[np.flatnonzero(free)[0]] = False  # one particle pinned: the translations
    H = dynamical_matrix(pk.backbone, dof_index(free)).tocsr()
    n = H.shape[0]
    print(f"N = {len(free)}, {n} unknowns, {H.nnz} non-zeros", flush=True)
    pos = np.asarray(pk.positions)[free] % np.asarray(pk.box)

    def coordinate():
        order = coordinate_dissection(pos, _node_graph(H, 2))
        return (2 * order[:, None] + np.arange(2)).ravel()

    cases = {
        "mmd": (None, "MMD_AT_PLUS_A"),
        "colamd": (None, "COLAMD"),
        "levelset": (lambda: nested_dissection(H, 2, "levelset"), "NATURAL"),
        "coordinate": (coordinate, "NATURAL"),
    }
    b = np.random.default_rng(0).standard_normal(n)
    for name, (order, spec) in cases.items():
        if name in a.skip.split(","):
            continue
        t0 = time.process_time()
        perm = order() if order else None
        t1 = time.process_time()
        A = sp.csc_matrix(H[perm][:, perm]) if perm is not None else H.tocsc()
        lu = spla.splu(A, permc_spec=spec, diag_pivot_thresh=0.01, options=dict(SymmetricMode=True))
        t2 = time.process_time()
        x = lu.solve(b[perm] if perm is not None else b)
        r = np.abs(A @ x - (b[perm] if perm is not None else b)).max() / np.abs(b).max()
        print(
            f"{name:10s} order {t1 - t0:6.2f} s  factorise {t2 - t1:6.2f} s  "
            f"fill {(lu.L.nnz + lu.U.nnz) / n:5.0f} per unknown  residual {r:.1e}",
            flush=True,
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())

"""Jam the exponential law at N = 1e3, p = 0.1 for one beta over several delta_ref (JSON lines on stdout).

The first measurement of Δz ~ δ^(β/2) (validation/data/exponential_dz_*.jsonl, fitted by
exponential_dz_fit.py); the report's rows are granresp.validate.outlook's.

Usage: python validation/exponential_dz_study.py BETA U1,U2,... SEEDS
"""

import json
import sys
import time
import warnings

import numpy as np

import granresp


def record(n: int, beta: float, u: float, seed: int) -> dict:
    """One jam at p = 0.1 eps/<d>: Δz, the mean backbone overlap δ/(R_i + R_j), the balance, or the error."""
    t = time.perf_counter()
    try:
        p = granresp.jam(n, 0.1, law="exponential", beta=beta, delta_ref=u, seed=seed)
    except Exception as e:  # a failed jam is a result of the survey
        err = f"{type(e).__name__}: {e}"[:170]
        return dict(beta=beta, u=u, seed=seed, t=round(time.perf_counter() - t, 1), err=err)
    c = p.backbone
    uu = c.delta / (p.radii[c.i] + p.radii[c.j])
    return dict(
        beta=beta,
        u=u,
        seed=seed,
        t=round(time.perf_counter() - t, 1),
        dz=p.delta_z,
        umean=float(np.mean(uu)),
        resid=p.relative_residual,
        floor=p.balance_floor,
        nr=p.n_rattlers,
    )


if __name__ == "__main__":
    warnings.simplefilter("ignore")
    beta = float(sys.argv[1])
    for u in (float(x) for x in sys.argv[2].split(",")):
        for seed in range(int(sys.argv[3])):
            print(json.dumps(record(1000, beta, u, seed)), flush=True)

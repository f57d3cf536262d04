"""Jam the exponential law at N = 1e3, p = 0.1 for one beta over several delta_ref (JSON lines on stdout).

Usage: python validation/exponential_dz_study.py BETA U1,U2,... SEEDS
"""

import json
import sys
import time
import warnings

import numpy as np

import granresp

warnings.simplefilter("ignore")
beta = float(sys.argv[1])
us = [float(u) for u in sys.argv[2].split(",")]
seeds = range(int(sys.argv[3]))
for u in us:
    for seed in seeds:
        t = time.perf_counter()
        try:
            p = granresp.jam(1000, 0.1, law="exponential", beta=beta, delta_ref=u, seed=seed)
            c = p.backbone
            uu = c.delta / (p.radii[c.i] + p.radii[c.j])
            print(
                json.dumps(
                    dict(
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
                ),
                flush=True,
            )
        except Exception as e:
            print(
                json.dumps(
                    dict(
                        beta=beta,
                        u=u,
                        seed=seed,
                        t=round(time.perf_counter() - t, 1),
                        err=type(e).__name__ + ": " + str(e)[:150],
                    )
                ),
                flush=True,
            )

"""Survey: jam the exponential law at N = 1e3 over beta and delta_ref, seed by seed (JSON lines).

Usage: python validation/exponential_jam_survey.py N SEEDS  (writes to stdout)
"""

import json
import sys
import time
import warnings

import numpy as np

import granresp

warnings.simplefilter("ignore")
n = int(sys.argv[1])
seeds = range(int(sys.argv[2]))
cases = [(1.5, 1e-3), (1.5, 1e-4), (2.0, 1e-2), (2.0, 3e-3), (3.0, 0.05), (3.0, 0.02)]
for beta, u in cases:
    for seed in seeds:
        t = time.perf_counter()
        try:
            p = granresp.jam(n, 0.1, law="exponential", beta=beta, delta_ref=u, seed=seed)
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

"""Survey: jam the exponential law over beta and delta_ref, seed by seed (JSON lines on stdout).

Usage: python validation/exponential_jam_survey.py N SEEDS
"""

import json
import sys
import warnings

from exponential_dz_study import record

CASES = [(1.5, 1e-3), (1.5, 1e-4), (2.0, 1e-2), (2.0, 3e-3), (3.0, 0.05), (3.0, 0.02)]

if __name__ == "__main__":
    warnings.simplefilter("ignore")
    for beta, u in CASES:
        for seed in range(int(sys.argv[2])):
            print(json.dumps(record(int(sys.argv[1]), beta, u, seed)), flush=True)

"""Reference values of the scaled upper incomplete gamma function for negative ``a`` (mpmath).

Writes ``tests/data/incgamma_reference.npz`` once; ``tests/laws/test_incgamma.py``
compares ``granresp.laws.incgamma.scaled_upper_gamma`` against it. The function is

    S(a, x) = e^x x^(-a) Gamma(a, x),   a < 0, x > 0,

evaluated with ``mpmath.gammainc(a, x)`` (the upper incomplete gamma) at 40
significant digits, for the float64 values of ``a`` and ``x`` exactly as stored,
and rounded once, to nearest, to float64. As a check of mpmath itself, every
tenth point is recomputed at 60 digits and must agree with the 40-digit value
to 1e-30 relative.

Grid: ``a`` in {-2, -1, -0.5, -1/3, -0.25, -3, -0.05, -4.5} (the integer and
half-integer exponents of the law f ~ exp(-(delta/d0)^(1-beta)) and a few
awkward ones) plus 6 draws uniform in (-5, -0.02) (seed 20060601); ``x`` 200
points log-spaced from 1e-3 to 1e4. Arrays: ``a`` (na,), ``x`` (nx,), ``S``
(na, nx), all float64.

Usage::

    python validation/incgamma_reference.py [--out tests/data/incgamma_reference.npz]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mpmath
import numpy as np
from mpmath.libmp import round_nearest, to_float

FIXED_A = (-2.0, -1.0, -0.5, -1.0 / 3.0, -0.25, -3.0, -0.05, -4.5)
SEED = 20060601
N_RANDOM = 6
N_X = 200


def grid():
    """The ``a`` and ``x`` values of the reference grid (float64)."""
    rng = np.random.default_rng(SEED)
    a = np.concatenate([FIXED_A, rng.uniform(-5.0, -0.02, N_RANDOM)])
    x = np.logspace(-3.0, 4.0, N_X)
    return a, x


def scaled_upper_gamma_mp(a, x, dps):
    """``S(a, x) = e^x x^(-a) Gamma(a, x)`` as an mpf at ``dps`` digits, for float64 ``a``, ``x`` taken exactly."""
    with mpmath.workdps(dps):
        am, xm = mpmath.mpf(float(a)), mpmath.mpf(float(x))
        return mpmath.exp(xm) * xm ** (-am) * mpmath.gammainc(am, xm)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    default = Path(__file__).resolve().parents[1] / "tests" / "data" / "incgamma_reference.npz"
    parser.add_argument("--out", type=Path, default=default)
    args = parser.parse_args(argv)

    a, x = grid()
    S = np.empty((a.size, x.size))
    worst = 0.0
    for i, ai in enumerate(a):
        for j, xj in enumerate(x):
            v40 = scaled_upper_gamma_mp(ai, xj, 40)
            if (i * x.size + j) % 10 == 0:
                with mpmath.workdps(60):
                    v60 = scaled_upper_gamma_mp(ai, xj, 60)
                    worst = max(worst, float(abs(v40 / v60 - 1)))
            S[i, j] = to_float(v40._mpf_, rnd=round_nearest)  # one rounding, to nearest
    if not worst < 1e-30:
        raise RuntimeError(f"mpmath at 40 digits differs from 60 digits by {worst:.1e} relative")
    if not (np.all(np.isfinite(S)) and np.all(S > 0)):
        raise RuntimeError("a reference value is not finite and positive")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(args.out, a=a, x=x, S=S)
    print(f"{args.out}: {a.size} x {x.size} values, 40 vs 60 digits within {worst:.1e} relative")


if __name__ == "__main__":
    main()

"""The scaled upper incomplete gamma function for negative first argument, compiled, float64-accurate.

The contact law ``f(delta) ~ exp(-x)``, ``x = (delta/d0)**(1 - beta)``, ``beta > 1``
(Ellenbroek et al., PRL 97, 258001 (2006), outlook (ii)) has the pair energy
``V = d0 Gamma(a, x) / (beta - 1)`` with ``a = -1/(beta - 1) < 0``. Its forces are
rescaled by a huge constant ``e**x_ref``, so what the law needs is the *scaled*
function

.. math::

    S(a, x) = e^x x^{-a} \\Gamma(a, x)
            = \\int_0^\\infty e^{a u - x (e^u - 1)} \\, du,
    \\qquad a < 0,\\ x > 0,

which falls from ``S(a, 0+) = -1/a`` to ``S ~ 1/x`` as ``x -> inf``. The integral
follows from ``Gamma(a, x) = int_x^inf t**(a-1) e**-t dt`` with ``t = x e**u``
(DLMF §8.6 has it with ``t = x (1 + s)``).
``a`` may be any negative real, integers included (there ``Gamma(-n, x) =
x**-n E_{n+1}(x)``, DLMF §8.4; neither method below singles them out).

Neither textbook route serves here: scipy's ``gammaincc`` needs ``a > 0``, the
upward recurrence ``Gamma(a, x) = (Gamma(a+1, x) - x**a e**-x)/a`` (DLMF §8.8)
cancels catastrophically at large ``x``, and the series of ``gamma(a, x)``
(DLMF §8.7, via ``Gamma(a, x) = Gamma(a) - gamma(a, x)``) breaks down at and near
integer ``a``. Two methods are used instead, split at ``x = X_SWITCH`` (= 8):

``x >= X_SWITCH``: the Legendre continued fraction (DLMF 8.9.2), in the even
(contracted) form of Numerical Recipes §6.2,

.. math::

    S(a, x) = \\cfrac{1}{x + 1 - a - \\cfrac{1 (1 - a)}{x + 3 - a - \\cfrac{2 (2 - a)}{x + 5 - a - \\cdots}}},

evaluated forward by the modified Lentz method (Numerical Recipes §5.2; the
routine ``gcf`` of §6.2 without its prefactor ``e**-x x**a``, which is what the
scaling removes). It stops when a Lentz factor satisfies ``|Delta_n - 1| <=
2**-52``, i.e. the product no longer moves by more than an ulp, and gives NaN
after 1000 terms (never reached for ``x >= X_SWITCH``). It converges for every
``a`` once ``x`` is not small: 17 to 20 terms at ``x = 8``, 8 to 10 at ``x =
30``, 3 at ``x = 1e4``. Below ``x ~ 2`` it needs ``~ 90/x`` terms (unless ``-a``
is large) and its rounding errors grow with their number (9e-15 relative at
``x = 1``, up to 1e-13 over [0.1, 1), 3e-13 at ``x = 1e-2``), hence the switch.

``x < X_SWITCH``: Gauss-Legendre quadrature of the integral above. Its integrand
is entire, positive, decays like ``e**(a u)`` and then double-exponentially once
``x e**u`` exceeds a few, and is bounded by ``e**(a u + x)`` in the strip
``|Im u| < pi/2``. It is cut at the ``U`` where the exponent reaches ``-T``,
``T = 40`` (two Newton steps from the right on the concave exponent, so ``U``
is never short of the root); the neglected tail is below ``e**-T (x + 1 - a) /
(-a + x e**U)`` relative to ``S`` (``S > 1/(x + 1 - a)``), i.e. < 1e-16.
``[0, U]`` is split into equal panels of length at most ``min(1, 8/(x - a))``,
each integrated by the 12-point Gauss-Legendre rule: 12 points integrate
``e**(-k u)`` over a panel with ``k L <= 8`` to 5e-17 relative, ``k = x - a`` is
the integrand's decay rate at ``u = 0``, and where it decays faster it is
already smaller by as much. In the first panel the exponent is formed with
``expm1(u)`` (near ``u = 0``, ``x (e**u - 1)`` computed as ``e**u - 1`` would
carry an absolute error ``x eps``: 1.3e-15 instead of 4.4e-16 on the reference
grid), in the others from ``e**centre e**(+-du)``, one exponential per node.
The nodes and weights are the 40-digit values rounded to float64 (numpy's
``leggauss`` weights are off by up to 9e-15 at 12 points, which showed in the
results). Cost: ``ceil(U/L)`` panels with ``U ~ min(T/(-a), log(1 + T/x))``:
11 at ``x = 1e-3``, 2 to 4 for ``x`` of order 1, about 5 when ``-a`` is large;
``x -> 0`` with ``a -> 0`` costs ``log(T/x)`` panels (700 at ``x = 1e-300``).

Switch point, measured against mpmath on 17 ``a`` in [-100, -1e-8] and 120
``x`` log-spaced over [0.1, 40]: the continued fraction's largest relative
error over ``x >= X`` is 9.1e-15, 4.6e-15, 2.9e-15, 1.9e-15, 1.6e-15, 1.3e-15
for ``X`` = 1, 2, 4, 6, 8, 10, and 1.3e-15 over [16, 40] (its level at large
``x``; on the reference grid at most 6 ulp over [20, 100] and 4 ulp over
[1e3, 1e4]); the quadrature's is 6.7e-16 over [0.1, 8) and 4.4e-16 over [8, 40]. Per call (compiled loop, loaded 2-core
machine) the quadrature takes 0.4-0.6 us at ``x`` from 1 to 8 and 1.1 us at
``x = 1e-3``, the continued fraction 0.6 us at ``x = 1``, 0.33 at 2, 0.2 at 4,
0.1 at 8, 0.05 at 30 and 0.02 at 1e4. ``X_SWITCH = 8``: there the continued
fraction is 4x faster than the quadrature and within 25% of its large-``x``
error level, which sets the overall bound anyway.

Accuracy (``tests/laws/test_incgamma.py`` against ``tests/data/
incgamma_reference.npz``: 14 ``a`` in (-5, -0.02), -1, -2, -3 and -1/3 among
them, 200 ``x`` log-spaced over [1e-3, 1e4], mpmath at 40 digits, correctly
rounded): max relative error 1.33e-15 (continued fraction, at ``a = -3``,
``x = 12``; 8 ulp at most anywhere); 4.4e-16 (2 ulp) for ``x < X_SWITCH``;
6.7e-16 to 1.33e-15 per ``a``. The two sides of the switch agree to 9e-16 and the two methods to 2e-15
over [4, 16]. Checked beyond the grid: ``a`` from -1e-300 to -1e6 and ``x``
from 1e-300 (:data:`X_MIN`; smaller ``x`` is refused) to 1e300, relative
error <= 1e-15; ``a`` down to -1e307 gives ``S = 1/(x + 1 - a)`` to the ulp,
while ``x - a`` stays finite.

Kernels are ``@njit(cache=True, nogil=True)`` without ``fastmath`` (no
reassociation, no FMA contraction: the float64 operations are those written).

References
----------
W. H. Press, S. A. Teukolsky, W. T. Vetterling, B. P. Flannery, *Numerical
Recipes*, 3rd ed. (Cambridge, 2007), §5.2 (modified Lentz), §6.2 (``gcf``), §4.6
(Gauss-Legendre).

NIST Digital Library of Mathematical Functions, https://dlmf.nist.gov/, §8.2
(definitions), §8.4 (special values, integer ``a``: ``Gamma(-n, x) = x**-n
E_{n+1}(x)``, with §8.19 for ``E_p``), §8.6 (integral representations), §8.9
(continued fractions: 8.9.2).
"""

from __future__ import annotations

import numba
import numpy as np

__all__ = ["X_MIN", "X_SWITCH", "scaled_upper_gamma", "scaled_upper_gamma_array"]

#: ``x`` at and above which the continued fraction is used, below it the quadrature
X_SWITCH = 8.0
#: smallest ``x`` taken: below ~2e-307 the quadrature's cut ``log(1 + T/x)`` and ``e**U`` overflow
X_MIN = 1e-300

# the integrand is cut where its exponent reaches -_T (e**-40 = 4e-18)
_T = 40.0
# panels: at most this long, and short enough that (x - a) * length <= _KL
_PANEL = 1.0
_KL = 8.0
# the continued fraction stops when a Lentz factor is within one ulp of 1
_CF_EPS = 2.0**-52
_CF_MAX_TERMS = 1000
_TINY = 1e-300

# 12-point Gauss-Legendre rule on [-1, 1], positive half (the rule is symmetric);
# 40-digit values (Newton on P_12 in mpmath) rounded to nearest float64
_GL_NODES = np.array(
    [
        0.1252334085114689,
        0.3678314989981802,
        0.5873179542866175,
        0.7699026741943047,
        0.9041172563704749,
        0.9815606342467192,
    ]
)
_GL_WEIGHTS = np.array(
    [
        0.24914704581340277,
        0.2334925365383548,
        0.20316742672306592,
        0.16007832854334622,
        0.10693932599531843,
        0.04717533638651183,
    ]
)

_jit = numba.njit(cache=True, nogil=True)


@_jit
def _continued_fraction(a, x):
    """``S(a, x)`` by the Legendre continued fraction (modified Lentz); NaN if it does not converge."""
    b = x + 1.0 - a
    c = 1.0 / _TINY
    d = 1.0 / b
    h = d
    for n in range(1, _CF_MAX_TERMS + 1):
        an = -n * (n - a)
        b += 2.0
        d = an * d + b
        if abs(d) < _TINY:  # Lentz's guard against a zero denominator
            d = _TINY
        c = b + an / c
        if abs(c) < _TINY:
            c = _TINY
        d = 1.0 / d
        delta = d * c
        h *= delta
        if abs(delta - 1.0) <= _CF_EPS:
            return h
    return np.nan


@_jit
def _quadrature(a, x):
    """``S(a, x) = int_0^inf exp(a u - x (e^u - 1)) du`` by panelled 12-point Gauss-Legendre."""
    # the cut U: the exponent g(U) = T + a U - x expm1(U) is concave and decreasing; each
    # term alone reaches -T at its bound, so g(U0) <= 0 and Newton steps stay right of the root
    U = min(_T / -a, np.log1p(_T / x))
    for _ in range(2):
        g = _T + a * U - x * np.expm1(U)
        U -= g / (a - x * np.exp(U))
    length = min(_PANEL, _KL / (x - a))
    npanel = int(np.ceil(U / length))
    half = 0.5 * U / npanel
    nk = _GL_NODES.size
    ep = np.empty(nk)
    em = np.empty(nk)
    # first panel: expm1, since near u = 0 the product e**c e**du - 1 would carry an absolute
    # error ~ eps into x (e**u - 1) (x up to 8, where the integrand weighs most)
    total = 0.0
    for k in range(nk):
        du = half * _GL_NODES[k]
        ep[k] = np.exp(du)
        em[k] = 1.0 / ep[k]
        lo = half - du
        hi = half + du
        total += _GL_WEIGHTS[k] * (np.exp(a * lo - x * np.expm1(lo)) + np.exp(a * hi - x * np.expm1(hi)))
    # further panels: e**u = e**centre e**(+-du), one exp per node; there either u >= 1, so
    # e**u - 1 > 0.6 e**u, or the panel is 8/(x - a) long and the integrand has fallen by e**-8
    for p in range(1, npanel):
        centre = (2 * p + 1) * half
        ec = np.exp(centre)
        s = 0.0
        for k in range(nk):
            du = half * _GL_NODES[k]
            lo = np.exp(a * (centre - du) - x * (ec * em[k] - 1.0))
            hi = np.exp(a * (centre + du) - x * (ec * ep[k] - 1.0))
            s += _GL_WEIGHTS[k] * (lo + hi)
        total += s
    return half * total


@_jit
def scaled_upper_gamma(a, x):
    """Scaled upper incomplete gamma function ``S(a, x) = e^x x^(-a) Gamma(a, x)`` for ``a < 0``.

    Parameters
    ----------
    a : float
        First argument, negative (integers included).
    x : float
        Second argument, positive and finite, at least :data:`X_MIN` (1e-300).

    Returns
    -------
    float
        ``S(a, x)``, relative error below 2e-15 (module docstring); NaN when
        ``a >= 0``, ``x < X_MIN`` (``x <= 0`` included) or either is not finite (no
        exception in a kernel: :func:`scaled_upper_gamma_array` checks its input
        and raises).
    """
    if not (a < 0.0 and x >= X_MIN and np.isfinite(a) and np.isfinite(x)):
        return np.nan
    if x >= X_SWITCH:
        return _continued_fraction(a, x)
    return _quadrature(a, x)


@_jit
def _scaled_upper_gamma_flat(a, x, out):
    for i in range(x.size):
        out[i] = scaled_upper_gamma(a, x[i])


def scaled_upper_gamma_array(a, x):
    """``S(a, x) = e^x x^(-a) Gamma(a, x)`` over an array of ``x`` for one ``a < 0``.

    Parameters
    ----------
    a : float
        First argument: a finite negative real scalar.
    x : array_like
        Second argument: finite, positive, at least :data:`X_MIN` = 1e-300 (any shape).

    Returns
    -------
    numpy.ndarray
        ``S(a, x)``, float64, of the shape of ``x`` (0-d for a scalar ``x``).

    Raises
    ------
    ValueError
        If ``a`` is not a real scalar, is not finite or is not negative; if ``x`` is
        not real, or has an entry that is not finite, not positive, or positive but
        below ``X_MIN``.
    """
    if np.ndim(a) != 0 or np.iscomplexobj(a):
        raise ValueError(f"a must be a real scalar, got {a!r}")
    a = float(a)
    if not np.isfinite(a):
        raise ValueError(f"a must be finite, got {a}")
    if not a < 0.0:
        raise ValueError(f"a must be negative (the law's a = -1/(beta - 1)), got {a}")
    if np.iscomplexobj(x):
        raise ValueError("x must be real")
    x = np.asarray(x, dtype=np.float64)
    flat = np.ascontiguousarray(x).reshape(-1)
    bad = ~np.isfinite(flat)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"x must be finite: x.flat[{i}] = {flat[i]} ({int(bad.sum())} non-finite entries)")
    bad = flat <= 0.0
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"x must be positive: x.flat[{i}] = {flat[i]} ({int(bad.sum())} entries <= 0)")
    bad = flat < X_MIN
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(
            f"x below X_MIN = {X_MIN:g} is outside the kernel's range: x.flat[{i}] = {flat[i]} "
            f"({int(bad.sum())} entries)"
        )
    out = np.empty(flat.size)
    _scaled_upper_gamma_flat(a, flat, out)
    return out.reshape(x.shape)

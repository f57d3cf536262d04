"""The scaled upper incomplete gamma function S(a, x) = e^x x^-a Gamma(a, x), a < 0.

Against mpmath's values (tests/data/incgamma_reference.npz, written by
validation/incgamma_reference.py), its large-x asymptote, the agreement of its
two methods at and around the switch, and the derivative of Gamma(a, x).
"""

import ast
from pathlib import Path

import numpy as np
import pytest

from granresp.laws import incgamma
from granresp.laws.incgamma import X_SWITCH, scaled_upper_gamma, scaled_upper_gamma_array

REFERENCE = Path(__file__).resolve().parents[1] / "data" / "incgamma_reference.npz"

# Bounds on the relative error against the reference: measured 1.33e-15 overall (the continued
# fraction, x >= X_SWITCH, 8 ulp at most) and 4.4e-16 below the switch (the quadrature, 2 ulp).
# Each bound is ~1.5-2x the measurement, room for a libm whose exp/expm1 round otherwise in an
# ulp or two, and still 10x below the 2e-14 the contact law asks for.
BOUND = 2e-15
BOUND_QUADRATURE = 1e-15


@pytest.fixture(scope="module")
def reference():
    with np.load(REFERENCE) as f:
        return f["a"], f["x"], f["S"]


def test_reference_grid_is_the_documented_one(reference):
    a, x, S = reference
    for want in (-2.0, -1.0, -0.5, -1.0 / 3.0, -0.25, -3.0, -0.05, -4.5):
        assert want in a
    assert a.size == 14 and np.all((a > -5.0) & (a < 0.0))
    assert x.size == 200 and x[0] == 1e-3 and x[-1] == 1e4
    assert S.shape == (a.size, x.size) and S.dtype == np.float64
    assert np.all(np.isfinite(S) & (S > 0))


def test_kernel_matches_mpmath_on_the_reference_grid(reference):
    a, x, S = reference
    got = np.array([[scaled_upper_gamma(ai, xj) for xj in x] for ai in a])
    err = np.abs(got / S - 1.0)
    worst = {float(ai): float(e) for ai, e in zip(a, err.max(axis=1))}
    assert err.max() <= BOUND, worst
    below = x < X_SWITCH
    assert below.any() and (~below).any()  # the grid crosses the switch
    assert err[:, below].max() <= BOUND_QUADRATURE, err[:, below].max(axis=1)


def test_array_wrapper_equals_the_kernel_and_keeps_the_shape(reference):
    a, x, _ = reference
    for ai in a[:3]:
        want = np.array([scaled_upper_gamma(ai, xj) for xj in x])
        np.testing.assert_array_equal(scaled_upper_gamma_array(ai, x), want)
        grid = x.reshape(20, 10)
        assert scaled_upper_gamma_array(ai, grid).shape == (20, 10)
        np.testing.assert_array_equal(scaled_upper_gamma_array(ai, grid).ravel(), want)
    scalar = scaled_upper_gamma_array(-1, 2.5)  # an integer a is a real scalar too
    assert scalar.shape == () and scalar == scaled_upper_gamma(-1.0, 2.5)
    assert scaled_upper_gamma_array(-0.5, np.empty(0)).shape == (0,)


@pytest.mark.parametrize(
    ("a", "x", "match"),
    [
        (0.0, 1.0, "a must be negative"),
        (1.5, 1.0, "a must be negative"),
        (np.nan, 1.0, "a must be finite"),
        (-np.inf, 1.0, "a must be finite"),
        (np.inf, 1.0, "a must be finite"),
        (np.array([-1.0, -2.0]), 1.0, "a must be a real scalar"),
        (-1.0 + 0.5j, 1.0, "a must be a real scalar"),
        (-1.0, [1.0, np.nan], r"x must be finite: x.flat\[1\]"),
        (-1.0, [np.inf, 2.0, -np.inf], r"x must be finite: x.flat\[0\] = inf \(2 non-finite"),
        (-1.0, [1.0, 0.0], r"x must be positive: x.flat\[1\] = 0.0"),
        (-1.0, -3.0, "x must be positive"),
        (-1.0, [1.0, 1e-301, 5e-324], r"x below X_MIN = 1e-300 .*x.flat\[1\] = 1e-301 \(2 entries\)"),
        (-1.0, [1.0 + 1.0j], "x must be real"),
    ],
)
def test_array_wrapper_refuses_bad_input(a, x, match):
    with pytest.raises(ValueError, match=match):
        scaled_upper_gamma_array(a, x)


@pytest.mark.parametrize(
    ("a", "x"),
    [
        (0.0, 1.0),
        (0.5, 1.0),
        (-1.0, 0.0),
        (-1.0, -2.0),
        (np.nan, 1.0),
        (-1.0, np.nan),
        (-1.0, np.inf),
        (-np.inf, 1.0),
        (-0.01, 1e-301),
    ],
)
def test_kernel_returns_nan_outside_its_domain(a, x):
    assert np.isnan(scaled_upper_gamma(a, x))


# S(a, X_MIN) from mpmath at 40 digits (as validation/incgamma_reference.py computes it): near a = 0
# it grows like log(1/x), elsewhere it is -1/a to double precision
AT_X_MIN = {-1e-300: 690.1983122333122, -0.02: 49.99994940263221, -0.5: 2.0, -1.0: 1.0, -5.0: 0.2}


@pytest.mark.parametrize("a", sorted(AT_X_MIN))
def test_tiny_x_down_to_x_min(a):
    assert scaled_upper_gamma(a, incgamma.X_MIN) == pytest.approx(AT_X_MIN[a], rel=1e-15)
    assert np.isnan(scaled_upper_gamma(a, 0.5 * incgamma.X_MIN))


@pytest.mark.parametrize("a", [-0.05, -1.0 / 3.0, -1.0, -2.0, -4.5, -40.0])
def test_large_x_asymptote(a):
    # S ~ (1/x) sum_k (a-1)(a-2)...(a-k) / x^k (DLMF 8.11.2): x S -> 1
    # (at x >= 1e7 the next term is below 1e-16 for these a); the continued fraction's few ulp
    x = np.array([1e7, 1e8, 1e12, 1e100])
    xS = x * scaled_upper_gamma_array(a, x)
    series = 1.0 + (a - 1.0) / x + (a - 1.0) * (a - 2.0) / x**2
    np.testing.assert_allclose(xS, series, rtol=1e-15, atol=0)
    assert abs(xS[-1] - 1.0) <= 2.3e-16


@pytest.mark.parametrize("a", [-0.02, -0.05, -0.25, -1.0 / 3.0, -0.5, -1.0, -2.0, -3.0, -4.5, -20.0])
def test_continuous_across_the_switch(a):
    below = np.nextafter(X_SWITCH, 0.0)
    s_below, s_at = scaled_upper_gamma(a, below), scaled_upper_gamma(a, X_SWITCH)
    # the true step over one ulp of x is ~1e-16 relative; what is left is the two methods' errors
    assert abs(s_below / s_at - 1.0) <= 2e-15
    # and the two methods agree on either side, not only at the point
    for x in np.linspace(0.5 * X_SWITCH, 2.0 * X_SWITCH, 13):
        q, cf = incgamma._quadrature(a, x), incgamma._continued_fraction(a, x)
        assert abs(q / cf - 1.0) <= 3e-15, (x, q, cf)


@pytest.mark.parametrize("a", [-2.0, -1.0 / 3.0, -0.5, -3.7])
@pytest.mark.parametrize("x", [1e-3, 0.3, 2.0, X_SWITCH * (1.0 - 1e-3), X_SWITCH * (1.0 + 1e-3), 50.0])
def test_derivative_of_gamma(a, x):
    # Gamma(a, x) = x^a e^-x S; d/dx Gamma(a, x) = -x^(a-1) e^-x. Central difference, divided by
    # x^(a-1) e^-x so that nothing overflows: x [(1 + h/x)^a e^-h S(x + h) - (1 - h/x)^a e^h S(x - h)] / 2h = -1
    h = 1e-5 * min(x, 1.0)  # truncation ~ h^2 (a/x - 1)^3 / 6, rounding ~ 1e-15 x / h: both <= 1e-8
    up = (1.0 + h / x) ** a * np.exp(-h) * scaled_upper_gamma(a, x + h)
    down = (1.0 - h / x) ** a * np.exp(h) * scaled_upper_gamma(a, x - h)
    assert x * (up - down) / (2.0 * h) == pytest.approx(-1.0, rel=1e-7)


def test_gauss_legendre_literals():
    t = np.concatenate([-incgamma._GL_NODES[::-1], incgamma._GL_NODES])
    w = np.concatenate([incgamma._GL_WEIGHTS[::-1], incgamma._GL_WEIGHTS])
    assert np.all(np.diff(t) > 0)
    # the roots of P_12, and exact for every polynomial of degree <= 23
    np.testing.assert_allclose(np.polynomial.legendre.legval(t, [0] * 12 + [1]), 0.0, atol=2e-15)
    for k in range(24):
        exact = 2.0 / (k + 1) if k % 2 == 0 else 0.0
        assert np.dot(w, t**k) == pytest.approx(exact, rel=3e-16, abs=3e-16)


def test_module_imports_only_numpy_and_numba():
    tree = ast.parse(Path(incgamma.__file__).read_text())
    imported = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            imported |= {alias.name.split(".")[0] for alias in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module != "__future__":
            imported.add((node.module or "").split(".")[0])
    assert imported <= {"numpy", "numba"}, imported

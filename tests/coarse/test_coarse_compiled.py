"""The compiled coarse-graining kernels agree with the numpy reference to round-off.

``coarse_grain`` runs the numba kernels of ``granresp.coarse.compiled``; the numpy path of
``granresp.coarse.fields`` (``_coarse_grain(..., engine="numpy")``) is the reference. Both
evaluate the same Gauss–Legendre rule node for node and differ only in rounding (the order of
the sums, the vectorised exponential's last bit), so every field must agree to 1e-12 of its
largest value, for both kernels, grids and explicit points, rectangular and sheared cells.
"""

import types

import ensembles as E
import numpy as np
import pytest

import granresp
from granresp.coarse import compiled
from granresp.coarse.fields import _coarse_grain, coarse_grain

RTOL = 1e-12  # relative to the field's largest absolute value


@pytest.fixture(scope="module")
def rect(seed_set):
    return granresp.jam(64, 1e-2, law="hertz", seed=E.seeds([0], seed_set)[0])


@pytest.fixture(scope="module")
def sheared(reference_dir):
    return granresp.Packing.load(reference_dir / "jambashbulk_overlap_N64_P1e-2.npz")


def _response(pk, contacts=None, seed=0):
    """A random stand-in with the attributes coarse_grain reads (on the backbone by default)."""
    rng = np.random.default_rng(seed)
    c = pk.backbone if contacts is None else contacts
    return types.SimpleNamespace(
        u=rng.normal(size=(pk.n, 2)), contacts=c, df=rng.normal(size=len(c)), du=rng.normal(size=(len(c), 2))
    )


def _both(pk, response=None, points=None, grid=None, width=None, kernel="gaussian", **kw):
    kw = {"order": None, "cutoff": None, "displacement": "linear", **kw}
    args = (pk, response, points, grid, width, kernel)
    return _coarse_grain(*args, engine="compiled", **kw), _coarse_grain(*args, engine="numpy", **kw)


def _assert_close(a, b, names=("stress", "dstress", "displacement", "density", "area_fraction")):
    for name in names:
        x, y = getattr(a, name), getattr(b, name)
        if y is None:
            assert x is None, name
            continue
        assert x.shape == y.shape, name
        nan = np.isnan(y)
        assert np.array_equal(np.isnan(x), nan), name  # no weight: NaN on both paths
        scale = np.abs(y[~nan]).max()
        assert np.abs(x[~nan] - y[~nan]).max() <= RTOL * scale, (name, np.abs(x[~nan] - y[~nan]).max() / scale)


@pytest.mark.parametrize("which", ["rect", "sheared"])
@pytest.mark.parametrize("kernel", ["gaussian", "lucy"])
@pytest.mark.parametrize("displacement", ["linear", "shepard"])
def test_grid_agrees_with_reference(request, which, kernel, displacement):
    pk = request.getfixturevalue(which)
    r = _response(pk)
    for grid in (None, (24, 17)):
        a, b = _both(pk, r, grid=grid, kernel=kernel, displacement=displacement)
        _assert_close(a, b)


@pytest.mark.parametrize("which", ["rect", "sheared"])
@pytest.mark.parametrize("kernel", ["gaussian", "lucy"])
@pytest.mark.parametrize("displacement", ["linear", "shepard"])
def test_points_agree_with_reference(request, which, kernel, displacement):
    pk = request.getfixturevalue(which)
    L = np.sqrt(pk.area)
    # other periodic images too, and points far from every grain (NaN displacement) with a narrow kernel
    pts = np.random.default_rng(2).uniform(-0.5 * L, 1.5 * L, size=(700, 2))
    a, b = _both(pk, _response(pk), points=pts, kernel=kernel, displacement=displacement)
    _assert_close(a, b)
    a, b = _both(pk, _response(pk), points=pts, width=0.3 * pk.mean_radius, kernel=kernel, displacement=displacement)
    assert np.isnan(b.displacement).any()
    assert np.array_equal(np.isnan(a.displacement), np.isnan(b.displacement))
    # with one or two grains under the kernel the linear fit's covariance is round-off, and
    # whether it passes the conditioning test is decided by rounding on either path
    names = ("stress", "dstress", "density", "area_fraction") + (("displacement",) if displacement == "shepard" else ())
    _assert_close(a, b, names)


@pytest.mark.parametrize("kernel,cutoff", [("gaussian", 9.0), ("lucy", None)])
def test_kernel_wider_than_the_cell(sheared, kernel, cutoff):
    # the stencil wraps around the cell several times: distinct images of one source at one point
    L = np.sqrt(sheared.area)
    a, b = _both(sheared, _response(sheared), grid=(9, 7), width=0.8 * L, kernel=kernel, cutoff=cutoff)
    _assert_close(a, b)


@pytest.mark.parametrize("order", [1, 3, 10])
def test_orders_and_widths(rect, order):
    for width in (0.4, 2.5):  # one and several pieces per side of the composite rule
        a, b = _both(rect, _response(rect), grid=20, width=width * 2 * rect.mean_radius, order=order, kernel="lucy")
        _assert_close(a, b)
        a, b = _both(rect, _response(rect), grid=20, width=width * 2 * rect.mean_radius, order=order, cutoff=5.0)
        _assert_close(a, b)


def test_response_on_other_contacts(rect):
    """Fused (response contacts among the packing's) and separate passes agree with the reference."""
    c = rect.contacts
    for rc in (c, rect.backbone, c.select(np.arange(len(c))[::-1])):  # all, a subset, permuted
        a, b = _both(rect, _response(rect, rc), grid=16)
        _assert_close(a, b)
    # contacts that are not the packing's (moved by a round-off): computed in a pass of their own
    other = c.select(np.ones(len(c), bool))
    other = type(c)(**{**{k: getattr(other, k) for k in other.__dataclass_fields__}, "r": c.r * (1 + 2e-16)})
    a, b = _both(rect, _response(rect, other), grid=16)
    _assert_close(a, b)
    empty = c.select(np.zeros(len(c), bool))
    a, b = _both(rect, _response(rect, empty), grid=16)
    assert np.all(a.dstress == 0) and np.all(b.dstress == 0)


def test_compiled_is_the_default(sheared):
    r = _response(sheared)
    f = coarse_grain(sheared, r, grid=12, kernel="lucy", displacement="shepard")
    g, _ = _both(sheared, r, grid=12, kernel="lucy", displacement="shepard")
    for name in ("stress", "dstress", "displacement", "density", "area_fraction"):
        assert np.array_equal(getattr(f, name), getattr(g, name))


def test_conservation_on_a_fine_grid(sheared):
    # ∫ sigma = A * stress and ∫ density = N, by the compiled default (checked at length in test_coarse)
    F = coarse_grain(sheared, grid=48, cutoff=8.0, order=10)
    got = (F.stress * F.dA).sum(axis=(0, 1))
    want = sheared.area * sheared.stress
    assert np.abs(got - want).max() < 1e-10 * np.abs(want).max()
    assert abs((F.density * F.dA).sum() - sheared.n) < 1e-12 * sheared.n


def test_exp_within_one_ulp():
    # the kernels' exponential (fdlibm's algorithm, vectorisable) against numpy's
    small = np.geomspace(1e-300, 1.0, 1000)
    x = np.concatenate([np.linspace(-745, 708, 800_001), small, -small, [0.0, -760.0, -1e4]])
    got, want = compiled.exp_array(x), np.exp(x)
    normal = want > 2.3e-308
    assert np.all(np.abs(got[normal] - want[normal]) <= 1.0 * np.spacing(want[normal]))
    assert np.all(np.abs(got[~normal] - want[~normal]) <= 2.0**-1074 * 4)  # subnormal and underflow to 0
    assert np.isnan(compiled.exp_array(np.array([np.nan]))[0])


@pytest.mark.parametrize("cutoff", [1.0, 3.0, 8.0, 16.0])
@pytest.mark.parametrize("order,nsub", [(1, 1), (3, 2), (6, 1), (6, 2), (10, 3)])
def test_whole_segment_series_is_the_node_sum(cutoff, order, nsub):
    """Where the segment lies in the support, the series of the Gaussian's node sum is the sum itself."""
    from granresp.coarse.fields import _nodes

    rng = np.random.default_rng(int(10 * cutoff) + order)
    w = 0.8
    radius, kk = cutoff * w, -0.5 / w**2
    norm = 1.0 / (2 * np.pi * w**2)
    xs, ws = _nodes(order, nsub)
    m = 400
    r = rng.uniform(0.05, min(2.0, cutoff) * w, m)
    a = rng.uniform(-1, 1, m) * np.maximum(radius - r / 2, 0)  # both ends within the support
    h2 = rng.uniform(0, 1, m) * np.maximum(radius**2 - (np.abs(a) + r / 2) ** 2, 0)
    nq = compiled.series_terms(kk, radius, r.max())
    assert 0 < nq <= 40
    qc = compiled.series_coefficients(r, kk, xs, ws, nq)
    fb, ib = compiled._batch(m)
    fb[0], fb[1], fb[2], fb[3], fb[4] = a, h2, -r / 2, r / 2, r
    ib[0] = np.arange(m)
    compiled._segment_weights(compiled.GAUSSIAN, m, fb, radius, kk, norm, xs, ws)
    direct = fb[5].copy()
    compiled._whole_weights(m, fb, ib, kk, norm, qc, -1)
    assert np.abs(fb[5] - direct).max() <= 1e-14 * np.abs(direct).max()
    assert np.all(np.abs(fb[5] - direct) <= 1e-13 * direct)  # pair by pair, relative

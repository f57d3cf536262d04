"""Coarse-graining: exact cell integrals, kernels, affine reproduction, covariance, quadrature."""

import types

import ensembles as E
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.special import erf

import granresp
from granresp.coarse.fields import DEFAULT_ORDER, coarse_grain, ensemble_average, fields_around
from granresp.coarse.kernels import make_kernel
from granresp.core.lattices import triangular_crystal


@pytest.fixture(scope="module")
def rect(seed_set):
    return granresp.jam(64, 1e-2, law="hertz", seed=E.seeds([0], seed_set)[0])


@pytest.fixture(scope="module")
def sheared(reference_dir):
    return granresp.Packing.load(reference_dir / "jambashbulk_overlap_N64_P1e-2.npz")


def _rel(a, b):
    return np.abs(a - b).max() / np.abs(b).max()


def _integral(F):
    return (F.stress * F.dA).sum(axis=(0, 1))


# ---------------------------------------------------------------- cell integral = A sigma_virial
# A uniform grid over a periodic cell is spectrally accurate for the smooth Gaussian; the
# truncation jump (exp(-c^2/2) of the peak) would spoil that, so the exactness check uses
# c = 8 (jump 1e-14). The C^2 Lucy field converges algebraically: the grids below suffice
# for the (line-smoothed) stress; its density converges more slowly and is checked loosely.
# The Lucy stress's quadrature error depends on where the grains sit on the grid: over 25 seed
# sets of the N = 64 packing log10 of it is -10.29 +- 0.39 (max -9.55) at width 1, grid 96, and
# -10.73 +- 0.29 (max -10.25) at width 2, grid 64; 3e-9 sits >= 4.6 sigma above both (1e-10, the
# old bound, failed for about one seed set in three)
LUCY_TOL = 3e-9


@pytest.mark.parametrize("which", ["rect", "sheared"])
@pytest.mark.parametrize(
    "kernel,width,grid", [("gaussian", 0.5, 24), ("gaussian", 1.0, 16), ("gaussian", 2.0, 12), ("lucy", 2.0, 64)]
)
def test_cell_integral_equals_virial(request, which, kernel, width, grid):
    pk = request.getfixturevalue(which)
    cutoff = 8.0 if kernel == "gaussian" else None
    F = coarse_grain(pk, grid=grid, width=width * 2 * pk.mean_radius, kernel=kernel, cutoff=cutoff, order=10)
    assert _rel(_integral(F), pk.area * pk.stress) < (1e-10 if kernel == "gaussian" else LUCY_TOL)
    tol = 1e-12 if kernel == "gaussian" else 1e-7
    assert abs((F.density * F.dA).sum() - pk.n) < tol * pk.n


def test_cell_integral_lucy_narrow(rect):
    F = coarse_grain(rect, grid=96, kernel="lucy", order=10)
    assert _rel(_integral(F), rect.area * rect.stress) < LUCY_TOL


def test_cell_integral_default_cutoff(rect):
    # the truncated Gaussian integrates to one exactly; only the grid quadrature of its jump errs
    F = coarse_grain(rect, grid=96)
    assert _rel(_integral(F), rect.area * rect.stress) < 1e-5


# ---------------------------------------------------------------- kernels
@pytest.mark.parametrize("kernel,cutoff", [("gaussian", None), ("gaussian", 2.0), ("gaussian", 9.0), ("lucy", None)])
@pytest.mark.parametrize("width", [0.3, 1.0, 2.5])
def test_kernel_normalised(kernel, cutoff, width):
    k = make_kernel(kernel, width, cutoff)
    norm = quad(lambda r: 2 * np.pi * r * k.of_r2(r * r), 0, k.radius, epsabs=0, epsrel=1e-13, limit=200)[0]
    assert abs(norm - 1) < 1e-12
    assert k.of_r2(np.array([k.radius**2 * 1.0001])) == 0
    if cutoff is None:  # component variance is width^2 (Lucy exactly; Gaussian up to its truncation)
        var = quad(lambda r: np.pi * r**3 * k.of_r2(r * r), 0, k.radius, epsabs=0, epsrel=1e-13, limit=200)[0]
        assert abs(var / width**2 - 1) < (1e-12 if kernel == "lucy" else 0.2)


# ---------------------------------------------------------------- line integral vs closed form
def test_gaussian_line_integral_closed_form(rect):
    from granresp.coarse.fields import _segment_weights

    rng = np.random.default_rng(1)
    kern = make_kernel("gaussian", 0.7, 3.0)
    d = rng.normal(size=(2000, 2))
    r = np.linalg.norm(d, axis=1)
    delta = rng.uniform(-3, 3, size=(2000, 2))
    g = _segment_weights(kern, delta, d, r, DEFAULT_ORDER)
    a = np.einsum("pa,pa->p", delta, d) / r
    h2 = np.einsum("pa,pa->p", delta, delta) - a * a
    c = np.sqrt(np.maximum(kern.radius**2 - h2, 0))
    t0, t1 = np.maximum(-r / 2, a - c), np.minimum(r / 2, a + c)
    s2w = np.sqrt(2) * kern.width
    exact = np.where(
        t1 > t0,
        kern.norm * np.exp(-h2 / s2w**2) * np.sqrt(np.pi) / 2 * s2w * (erf((t1 - a) / s2w) - erf((t0 - a) / s2w)) / r,
        0,
    )
    assert np.abs(g - exact).max() < 1e-12 * kern.norm


# ---------------------------------------------------------------- quadrature convergence
@pytest.mark.parametrize("which", ["rect", "sheared"])
@pytest.mark.parametrize("kernel", ["gaussian", "lucy"])
@pytest.mark.parametrize("width", [0.5, 1.0])
def test_order_converges(request, which, kernel, width):
    pk = request.getfixturevalue(which)
    w = width * 2 * pk.mean_radius
    base = coarse_grain(pk, grid=20, width=w, kernel=kernel).stress
    for order in (DEFAULT_ORDER + 2, DEFAULT_ORDER + 8):
        assert _rel(coarse_grain(pk, grid=20, width=w, kernel=kernel, order=order).stress, base) < 1e-8


# ---------------------------------------------------------------- covariance, wide kernel
@pytest.mark.parametrize("kernel", ["gaussian", "lucy"])
def test_translation_covariance(sheared, kernel):
    rng = np.random.default_rng(3)
    shift = np.array([3.3, -7.1])
    moved = sheared.replace(positions=sheared.positions + shift)
    pts = rng.uniform(-10, 30, size=(300, 2))
    u = rng.normal(size=(sheared.n, 2))
    c = sheared.backbone
    resp = types.SimpleNamespace(u=u, contacts=c, df=rng.normal(size=len(c)), du=rng.normal(size=(len(c), 2)))
    resp2 = types.SimpleNamespace(u=u, contacts=moved.backbone, df=resp.df, du=resp.du)
    assert np.array_equal(moved.backbone.i, c.i) and np.array_equal(moved.backbone.j, c.j)
    a = coarse_grain(sheared, resp, points=pts, kernel=kernel)
    b = coarse_grain(moved, resp2, points=pts + shift, kernel=kernel)
    for name in ("stress", "dstress", "displacement", "density"):
        assert _rel(getattr(b, name), getattr(a, name)) < 1e-10, name


def test_wide_kernel_gives_virial(rect):
    L = np.sqrt(rect.area)
    pts = np.random.default_rng(0).uniform(0, L, size=(5, 2))
    F = coarse_grain(rect, points=pts, width=L, cutoff=9.0)  # periodic sum is uniform to ~exp(-2 pi^2)
    assert _rel(F.stress, np.broadcast_to(rect.stress, F.stress.shape)) < 1e-7
    assert np.allclose(F.density, rect.n / rect.area, rtol=1e-7)
    F = coarse_grain(rect, points=pts, width=3 * L, kernel="lucy")
    assert _rel(F.stress, np.broadcast_to(rect.stress, F.stress.shape)) < 1e-3


# ---------------------------------------------------------------- displacement field
@pytest.fixture(scope="module")
def crystal():
    return triangular_crystal(nx=20, ny=20, jitter=0.005, seed=2)


def _resp(pk, u):
    c = pk.backbone
    return types.SimpleNamespace(u=u, contacts=c, df=np.zeros(len(c)), du=u[c.j] - u[c.i])


def _bulk_points(pk, margin, m=200, seed=0):
    lo = pk.positions.min(axis=0) + margin
    hi = pk.positions.max(axis=0) - margin
    return np.random.default_rng(seed).uniform(lo, hi, size=(m, 2))


@pytest.mark.parametrize("kernel", ["gaussian", "lucy"])
def test_affine_displacement_reproduced_in_bulk(crystal, kernel):
    E, b = np.array([[0.3, -0.7], [0.2, 0.5]]), np.array([0.1, -0.4])
    u = crystal.positions @ E.T + b
    k = make_kernel(kernel, 0.6)
    pts = _bulk_points(crystal, k.radius + 0.1)
    F = coarse_grain(crystal, _resp(crystal, u), points=pts, width=0.6, kernel=kernel)
    assert np.abs(F.displacement - (pts @ E.T + b)).max() < 1e-12


def test_shepard_displacement(crystal):
    E = np.array([[0.3, -0.7], [0.2, 0.5]])
    # a translation is reproduced everywhere, images included
    pts = np.random.default_rng(1).uniform(-5, 25, size=(100, 2))
    t = np.array([0.25, -1.5])
    F = coarse_grain(crystal, _resp(crystal, np.tile(t, (crystal.n, 1))), points=pts, displacement="shepard")
    assert np.abs(F.displacement - t).max() < 1e-13
    # an affine field gives E times the kernel-weighted centroid (brute force)
    k = make_kernel("gaussian", 1.0)
    pts = _bulk_points(crystal, k.radius + 0.1, m=20)
    F = coarse_grain(crystal, _resp(crystal, crystal.positions @ E.T), points=pts, displacement="shepard")
    w = k(pts[:, None, :] - crystal.positions[None]) * np.pi * crystal.radii**2
    xbar = (w @ crystal.positions) / w.sum(axis=1)[:, None]
    assert np.abs(F.displacement - xbar @ E.T).max() < 1e-12
    assert np.abs(F.displacement - pts @ E.T).max() > 1e-6  # not the affine field itself


# ---------------------------------------------------------------- response stress
def test_dstress_cell_integral_matches_finite_difference(rect):
    """∫ dsigma = d/d(eps) Σ(-f r n n) for an affine deformation of positions and cell."""
    eps = np.array([[0.3, 0.4], [-0.1, -0.2]])
    c = rect.backbone
    du = c.d @ eps.T
    df = -c.k * np.einsum("ca,ca->c", du, c.n)
    resp = types.SimpleNamespace(u=rect.positions @ eps.T, contacts=c, df=df, du=du)
    F = coarse_grain(rect, resp, grid=16, cutoff=8.0, order=10)
    got = (F.dstress * F.dA).sum(axis=(0, 1))

    # the backbone alone: a rattler sits 1e-9 <R> from its cage, and a strain of 1e-6 closes that
    # gap on one side (a kink the linear response rightly leaves out: 6e-6 off, 2 seed sets in 40)
    keep = ~np.asarray(rect.rattlers)
    core = rect.replace(positions=rect.positions[keep], radii=rect.radii[keep])

    def virial(h):
        m = np.eye(2) + h * eps
        pk = core.replace(positions=core.positions @ m.T, box=m @ core.cell)
        return pk.area * pk.stress

    # Richardson-extrapolated central differences, the step below the smallest overlap's scale
    # (over 40 seed sets the error is then 10^(-9.3 +- 0.2), max 10^-9.0)
    h = min(1e-6, 1e-2 * float(c.delta.min()))

    def central(s):
        return (virial(s) - virial(-s)) / (2 * s)

    want = (4.0 * central(h / 2) - central(h)) / 3.0
    assert _rel(got, want) < 1e-6


def test_dstress_is_linear_in_df_and_matches_static(rect):
    c = rect.contacts
    resp = types.SimpleNamespace(u=np.zeros((rect.n, 2)), contacts=c, df=c.f.copy(), du=np.zeros((len(c), 2)))
    F = coarse_grain(rect, resp, grid=16)
    assert _rel(F.dstress, F.stress) < 1e-13  # df = f, dd = 0: the static formula


# ---------------------------------------------------------------- shapes, alignment, ensembles
def test_grid_shapes(sheared):
    F = coarse_grain(sheared, grid=(12, 7))
    assert F.stress.shape == (7, 12, 2, 2) and F.density.shape == (7, 12) and F.x.shape == (7, 12)
    assert F.dstress is None and F.displacement is None
    assert abs(F.dA * 84 - sheared.area) < 1e-12


def test_fields_around_and_ensemble(rect, crystal):
    offs = np.stack(np.meshgrid(np.linspace(-2, 2, 5), np.linspace(-2, 2, 4)), axis=-1)  # (4, 5, 2)
    rng = np.random.default_rng(0)
    members = []
    for pk, k in ((rect, 3), (rect, 10), (crystal, 7)):
        u = rng.normal(size=(pk.n, 2))
        r = _resp(pk, u)
        F = fields_around(pk, r, k, offs)
        G = coarse_grain(pk, r, points=offs.reshape(-1, 2) + pk.positions[k])
        assert F.stress.shape == (4, 5, 2, 2) and np.array_equal(F.points, offs)
        assert np.array_equal(F.stress.reshape(-1, 2, 2), G.stress)
        assert np.array_equal(F.origin, pk.positions[k])
        members.append(F)
    mean, err = ensemble_average(members)
    a = np.stack([m.dstress for m in members])
    assert np.allclose(mean.dstress, a.mean(0), rtol=1e-14)
    assert np.allclose(err.dstress, a.std(0, ddof=1) / np.sqrt(3), rtol=1e-14)
    assert np.array_equal(mean.points, offs)
    with pytest.raises(ValueError, match="same points"):
        ensemble_average([members[0], coarse_grain(rect, points=np.zeros((20, 2)))])


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    "kw,match",
    [
        (dict(kernel="tophat"), "kernel"),
        (dict(width=0.0), "width"),
        (dict(width=-1.0), "width"),
        (dict(width=np.nan), "width"),
        (dict(points=np.zeros((3, 3))), "points"),
        (dict(points=np.array([[0.0, np.nan]])), "points"),
        (dict(order=0), "order"),
        (dict(order=2.5), "order"),
        (dict(grid=(0, 4)), "grid"),
        (dict(grid=4, points=np.zeros((2, 2))), "points or grid"),
        (dict(cutoff=-1.0), "cutoff"),
        (dict(kernel="lucy", cutoff=3.0), "cutoff"),
        (dict(displacement="cubic"), "displacement"),
    ],
)
def test_bad_input(rect, kw, match):
    with pytest.raises(ValueError, match=match):
        coarse_grain(rect, **{"grid": 4, **kw} if "points" not in kw else kw)


def test_bad_response(rect):
    c = rect.backbone
    bad = types.SimpleNamespace(u=np.zeros((rect.n, 3)), contacts=c, df=np.zeros(len(c)), du=np.zeros((len(c), 2)))
    with pytest.raises(ValueError, match="response.u"):
        coarse_grain(rect, bad, grid=4)
    bad = types.SimpleNamespace(
        u=np.zeros((rect.n, 2)), contacts=c, df=np.full(len(c), np.nan), du=np.zeros((len(c), 2))
    )
    with pytest.raises(ValueError, match="response.df"):
        coarse_grain(rect, bad, grid=4)
    with pytest.raises(ValueError, match="response must have"):
        coarse_grain(rect, object(), grid=4)

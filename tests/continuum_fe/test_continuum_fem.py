"""Finite-element twins against the exact solutions, periodic cell checks,
argument validation, caching and meshio round trip."""

import numpy as np
import pytest
from numpy.polynomial.legendre import leggauss

import continuum
from continuum import analytic as an

K, G, R = 3.0, 1.0, 1.0
F = np.array([1.0, 0.5])


def annulus_quadrature(r0, r1, nr=24, nt=128):
    """Gauss-Legendre in r, trapezoid in theta: points (M, 2), weights."""
    x, w = leggauss(nr)
    r = 0.5 * (r1 - r0) * x + 0.5 * (r1 + r0)
    th = 2 * np.pi * np.arange(nt) / nt
    pts = np.stack([np.outer(r, np.cos(th)), np.outer(r, np.sin(th))], -1).reshape(-1, 2)
    wts = np.repeat(0.5 * (r1 - r0) * w * r, nt) * 2 * np.pi / nt
    return pts, wts


PTS, WTS = annulus_quadrature(0.2 * R, 0.9 * R)


def rel_l2(a, b):
    d = (a - b).reshape(len(WTS), -1)
    return np.sqrt(WTS @ (d**2).sum(1) / (WTS @ (b.reshape(len(WTS), -1) ** 2).sum(1)))


def point_load_error(**kw):
    s = continuum.point_load(K, G, R, F, **kw)
    return rel_l2(s.displacement(PTS), an.clamped_disk_displacement(K, G, R, PTS, F)), s


# ---------------------------------------------------------------- accuracy


def test_point_load_default_matches_exact():
    err, s = point_load_error()
    assert err <= 1e-3
    serr = rel_l2(s.stress(PTS), an.clamped_disk_stress(K, G, R, PTS, F))
    assert serr <= 1e-2
    assert s.info.ndofs > 0 and s.info.seconds >= 0


@pytest.mark.parametrize("KG", [(0.6, 1.0), (10.0, 1.0)])
def test_point_load_other_moduli(KG):
    k, g = KG
    s = continuum.point_load(k, g, R, F)
    ue = an.clamped_disk_displacement(k, g, R, PTS, F)
    assert rel_l2(s.displacement(PTS), ue) <= 1e-3


def test_inflation_default_matches_exact():
    a, U = 0.1 * R, 0.002
    s = continuum.inflation(K, G, R, a, U)
    ue = an.lame_displacement(K, G, R, a, PTS, U)
    assert rel_l2(s.displacement(PTS), ue) <= 1e-3
    se = an.lame_stress(K, G, R, a, PTS, U)
    assert rel_l2(s.stress(PTS), se) <= 1e-2


@pytest.mark.parametrize("order,expected,hs", [(1, 2.0, (0.2, 0.1)), (2, 3.0, (0.25, 0.125))])
def test_point_load_convergence_rate(order, expected, hs):
    e = [point_load_error(mesh_size=h, order=order)[0] for h in hs]
    rate = np.log(e[0] / e[1]) / np.log(hs[0] / hs[1])
    assert abs(rate - expected) < 0.4, (e, rate)


@pytest.mark.parametrize("order,expected,hs", [(1, 2.0, (0.2, 0.1)), (2, 3.0, (0.25, 0.125))])
def test_inflation_convergence_rate(order, expected, hs):
    a, U = 0.1, 0.002
    ue = an.lame_displacement(K, G, R, a, PTS, U)
    e = [rel_l2(continuum.inflation(K, G, R, a, U, mesh_size=h, order=order).displacement(PTS), ue) for h in hs]
    rate = np.log(e[0] / e[1]) / np.log(hs[0] / hs[1])
    assert abs(rate - expected) < 0.4, (e, rate)


def test_smeared_load_approaches_point_load():
    s = continuum.point_load(K, G, R, F, smear=0.01 * R)
    ue = an.clamped_disk_displacement(K, G, R, PTS, F)
    assert rel_l2(s.displacement(PTS), ue) <= 2e-3
    # total applied force is exactly F
    load = s.problem.load
    comp = np.zeros(s.basis.N, dtype=int)
    comp[s.basis.nodal_dofs[1]] = 1
    comp[s.basis.facet_dofs[1]] = 1
    assert np.allclose([load[comp == 0, 0].sum(), load[comp == 1, 1].sum()], 1.0, rtol=1e-6)


def test_adaptive_refinement_reduces_error():
    e0, _ = point_load_error(mesh_size=0.2, grading=0.0, order=1)
    e1, s = point_load_error(mesh_size=0.2, grading=0.0, order=1, adaptive=5)
    assert e1 < 0.5 * e0
    assert s.info.ndofs > 222


def test_amg_matches_direct():
    p = continuum.PointLoadProblem(R, mesh_size=0.2, solver="amg")
    q = continuum.PointLoadProblem(R, mesh_size=0.2, solver="direct")
    a, b = p.solve(K, G, F), q.solve(K, G, F)
    assert a.info.method == "amg-cg" and 0 < a.info.iterations < 100
    assert np.allclose(a.dofs, b.dofs, rtol=0, atol=1e-7 * np.abs(b.dofs).max())


# ---------------------------------------------------------------- reuse


def test_rescaling_by_G_and_cache():
    p = continuum.PointLoadProblem(R, mesh_size=0.2)
    s1 = p.solve(3.0, 1.0, F)
    s2 = p.solve(6.0, 2.0, 2 * F)  # same K/G: cached, scaled by F/G
    assert s2.info.method == "cached"
    assert np.allclose(s2.dofs, s1.dofs)
    s3 = p.solve(6.0, 2.0, [0.0, 1.0])
    assert np.allclose(s3.dofs, (s1.dofs - p.solve(3.0, 1.0, [1.0, 0.0]).dofs) / 0.5 / 2.0)
    # the module-level function re-uses the problem object
    a = continuum.point_load(K, G, R, F, mesh_size=0.3)
    b = continuum.point_load(2 * K, 2 * G, R, F, mesh_size=0.3)
    assert a.problem is b.problem and b.info.method == "cached"
    assert np.allclose(b.dofs, a.dofs / 2)


# ---------------------------------------------------------------- periodic


@pytest.fixture(scope="module")
def periodic():
    return continuum.periodic_point_load(K, G, (1.0, 0.8), (1.0, 0.0))


def test_periodic_zero_net_force_and_mean(periodic):
    s = periodic
    p = s.problem
    comp = np.zeros(s.basis.N, dtype=int)
    comp[s.basis.nodal_dofs[1]] = 1
    comp[s.basis.facet_dofs[1]] = 1
    # net load (point force + body force) and net internal force vanish
    load = p.load[:, 0]
    Au = p.parts.matrix(K, G) @ s.dofs
    for c in (0, 1):
        assert abs(load[comp == c].sum()) < 1e-12
        assert abs(Au[comp == c].sum()) < 1e-9
    # the FE solution is in equilibrium with the balanced load
    assert np.allclose(Au, load / G * 1.0, atol=1e-9)
    assert np.allclose(p._mean.T @ s.dofs / p.area, 0.0, atol=1e-14)


def test_periodic_reflection_symmetry(periodic):
    rng = np.random.default_rng(3)
    x = rng.uniform(-0.5, 0.5, (400, 2)) * [1.0, 0.8]
    x = x[np.hypot(*x.T) > 0.05]
    u = periodic.displacement(x)
    ux = periodic.displacement(x * [-1, 1])
    uy = periodic.displacement(x * [1, -1])
    tol = 1e-10 * np.abs(u).max()
    # force along x: u_x even and u_y odd in both x and y
    assert np.allclose(ux, u * [1, -1], atol=tol)
    assert np.allclose(uy, u * [1, -1], atol=tol)


def test_periodic_is_periodic_and_kelvin_near_load(periodic):
    y = np.linspace(-0.4, 0.4, 9)
    a = periodic.displacement(np.c_[np.full(9, -0.5), y])
    b = periodic.displacement(np.c_[np.full(9, 0.5 - 1e-15), y])
    assert np.allclose(a, b, atol=1e-12)
    # near the load the Kelvin singularity dominates: differences of u
    # between two near points match Kelvin
    p, q = np.array([[0.02, 0.0]]), np.array([[0.06, 0.03]])
    d = periodic.displacement(p) - periodic.displacement(q)
    dk = an.kelvin_displacement(K, G, p, (1, 0)) - an.kelvin_displacement(K, G, q, (1, 0))
    assert np.allclose(d, dk, rtol=0.03, atol=0.03 * np.abs(dk).max())


# ---------------------------------------------------------------- errors


@pytest.mark.parametrize(
    "name,value",
    [
        ("K", 0.0),
        ("K", -1.0),
        ("K", np.nan),
        ("G", 0.0),
        ("G", -2.0),
        ("G", np.inf),
        ("radius", 0.0),
        ("radius", -1.0),
        ("radius", np.nan),
        ("force", [1.0]),
        ("force", [1.0, 2.0, 3.0]),
        ("force", "up"),
        ("force", [np.inf, 0.0]),
        ("mesh_size", -0.1),
        ("order", 3),
        ("smear", 0.0),
    ],
)
def test_point_load_bad_parameters(name, value):
    args = dict(K=K, G=G, radius=R, force=F)
    args[name] = value
    with pytest.raises(ValueError, match=name):
        continuum.point_load(**args)


@pytest.mark.parametrize(
    "name,value",
    [
        ("K", -1.0),
        ("G", np.nan),
        ("radius", 0.0),
        ("inner_radius", 0.0),
        ("inner_radius", 2.0),
        ("inner_displacement", np.nan),
    ],
)
def test_inflation_bad_parameters(name, value):
    args = dict(K=K, G=G, radius=R, inner_radius=0.1, inner_displacement=0.001)
    args[name] = value
    with pytest.raises(ValueError, match=name):
        continuum.inflation(**args)


@pytest.mark.parametrize(
    "name,value", [("K", 0.0), ("G", -1.0), ("box", (1.0, -1.0)), ("box", 1.0), ("force", (1.0, 2.0, 0.0))]
)
def test_periodic_bad_parameters(name, value):
    args = dict(K=K, G=G, box=(1.0, 1.0), force=(1.0, 0.0))
    args[name] = value
    with pytest.raises(ValueError, match=name):
        continuum.periodic_point_load(**args)


def test_points_outside_raise():
    s = continuum.point_load(K, G, R, F, mesh_size=0.3)
    with pytest.raises(ValueError, match="points"):
        s.displacement([[1.01, 0.0]])
    with pytest.raises(ValueError, match="points"):
        s.stress(np.zeros((3, 3)))
    # the exact boundary counts as inside although P2 only approximates the
    # arc (points in the sliver are extrapolated from the nearest element)
    th = np.linspace(0, 2 * np.pi, 50)
    u = s.displacement(np.c_[np.cos(th), np.sin(th)])
    scale = np.abs(s.displacement([[0.5, 0.0]])).max()
    assert np.abs(u).max() < 1e-4 * scale


# ---------------------------------------------------------------- io


@pytest.mark.parametrize("order", [1, 2])
def test_meshio_round_trip(tmp_path, order):
    import meshio

    s = continuum.point_load(K, G, R, F, mesh_size=0.3, order=order)
    path = tmp_path / "sol.vtu"
    s.save(path)
    m = meshio.read(path)
    ref = s.to_meshio()
    assert m.cells[0].type == ("triangle" if order == 1 else "triangle6")
    assert np.allclose(m.points, ref.points)
    assert np.array_equal(m.cells[0].data, ref.cells[0].data)
    u = m.point_data["displacement"][:, :2]
    assert np.allclose(u, s.displacement(m.points[:, :2]), atol=1e-13)
    for c in ("sigma_xx", "sigma_xy", "sigma_yy"):
        assert np.allclose(m.cell_data[c][0], ref.cell_data[c][0])


def test_meshio_periodic_export(tmp_path):
    import meshio

    s = continuum.periodic_point_load(K, G, (1.0, 1.0), (0.0, 1.0), mesh_size=0.25, levels=1)
    s.save(tmp_path / "p.vtu")
    m = meshio.read(tmp_path / "p.vtu")
    u = m.point_data["displacement"][:, :2]
    assert np.allclose(u, s.displacement(m.points[:, :2]), atol=1e-13)


def test_periodic_amg_matches_direct():
    args = (K, G, (1.0, 1.0), (0.3, 1.0))
    a = continuum.periodic_point_load(*args, mesh_size=0.125, levels=2, solver="amg")
    b = continuum.periodic_point_load(*args, mesh_size=0.125, levels=2, solver="direct")
    assert a.info.method == "amg-cg"
    assert np.allclose(a.dofs, b.dofs, rtol=0, atol=1e-7 * np.abs(b.dofs).max())


def test_inflation_amg_matches_direct():
    a = continuum.inflation(K, G, R, 0.2, 0.01, mesh_size=0.25, solver="amg")
    b = continuum.inflation(K, G, R, 0.2, 0.01, mesh_size=0.25, solver="direct")
    assert np.allclose(a.dofs, b.dofs, rtol=0, atol=1e-9)

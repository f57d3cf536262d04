import numpy as np
import pytest

import continuum
import granresp
from granresp.core.lattices import triangular_crystal
from granresp.fit.inflation import fit_lame_fields, lame_basis
from granresp.fit.point import annulus_offsets


def test_lame_basis_is_the_continuum_lame_solution():
    K, G, R, a, U = 2.0, 0.5, 9.0, 0.5, 0.01
    off = annulus_offsets(2.0, 8.0, 0.7)
    B = continuum.analytic.lame_coefficient(R, a, U)
    u1, sG, sK = lame_basis(off, R)
    np.testing.assert_allclose(B * u1, continuum.analytic.lame_displacement(K, G, R, a, off, U), rtol=1e-12)
    np.testing.assert_allclose(
        B * G * sG + B * K * sK, continuum.analytic.lame_stress(K, G, R, a, off, U), rtol=1e-12, atol=1e-15
    )


def test_synthetic_lame_fields_are_fitted_back_within_the_noise():
    K, G, R, a, U, p = 3.0, 0.7, 10.0, 0.5, 0.02, 0.05
    off = annulus_offsets(2.0, 8.0, 0.5)
    u0 = continuum.analytic.lame_displacement(K, G, R, a, off, U).reshape(-1)
    # the coarse-grained stress is the Cauchy stress less p tr(eps) I (no kernel advection)
    B = continuum.analytic.lame_coefficient(R, a, U)
    s0 = (continuum.analytic.lame_stress(K, G, R, a, off, U) - p * (-2 * B / R**2) * np.eye(2)).reshape(-1)
    exact = fit_lame_fields(np.stack([s0, s0]), np.stack([u0, u0]), off, R, p, n_bootstrap=0)
    assert exact["K_phys"] == pytest.approx(K, rel=1e-10) and exact["G_phys"] == pytest.approx(G, rel=1e-10)
    assert exact["B"] == pytest.approx(B, rel=1e-10) and exact["K"] == pytest.approx(K - p / 2, rel=1e-10)
    rng = np.random.default_rng(1)
    n, noise = 16, 0.1
    S = s0 + noise * np.abs(s0).mean() * rng.standard_normal((n, s0.size))
    Uu = u0 + noise * np.abs(u0).mean() * rng.standard_normal((n, u0.size))
    res = fit_lame_fields(S, Uu, off, R, p, n_bootstrap=200)
    assert res["K_ci"][0] <= K - p / 2 <= res["K_ci"][1] and res["G_ci"][0] <= G + p / 2 <= res["G_ci"][1]
    assert res["B_ci"][0] <= B <= res["B_ci"][1]
    assert res["G"] == pytest.approx(G + p / 2, rel=0.03)


@pytest.mark.parametrize("a, law", [(0.99, "hertz"), (0.9, "overlap")])
def test_crystal_inflation_fit_matches_analytic_moduli(a, law):
    # a = 0.9 harmonic: p/G = 0.5, so the prestress corrections are large
    pk = triangular_crystal(30, 30, a=a, radius=0.5, law=law, alpha=2.5 if law == "hertz" else 2.0)
    m = granresp.elastic_moduli(pk)
    f = granresp.fit_inflation(pk, dR=0.01)
    assert f.K == pytest.approx(m.K, rel=0.05) and f.G == pytest.approx(m.G, rel=0.05)
    assert f.residual["displacement"] < 0.03 and f.B > 0 and f.realisations == 1
    # the response is linear in dR
    g = granresp.fit_inflation(pk, dR=1.0)
    assert g.G == pytest.approx(f.G, rel=1e-9) and g.B == pytest.approx(f.B, rel=1e-9)
    np.testing.assert_allclose(g.fit_displacement, 100 * f.fit_displacement, rtol=1e-8)
    # the FE twin at the fitted values reproduces the fitted (analytic) fields
    fe = f.continuum()
    tr = np.trace(fe.strain(f.offsets), axis1=1, axis2=2)
    fe_s = fe.stress(f.offsets) - f.pressure * tr[:, None, None] * np.eye(2)
    assert np.abs(fe_s - f.fit_stress).max() < 0.02 * np.abs(f.fit_stress).max()


def test_inflation_fit_bad_arguments():
    pk = triangular_crystal(12, 12, a=0.99)
    with pytest.raises(ValueError, match="annulus"):
        granresp.fit_inflation(pk)
    big = triangular_crystal(30, 30, a=0.99)
    with pytest.raises(ValueError, match="dR"):
        granresp.fit_inflation(big, dR=0.0)
    with pytest.raises(ValueError, match="boundary_offset"):
        granresp.fit_inflation(big, boundary_offset=-1.0)
    with pytest.raises(ValueError, match="dR"):
        granresp.fit_inflation(big, dR="big")
    with pytest.raises(ValueError, match="n_bootstrap"):
        granresp.fit_inflation(big, n_bootstrap=-1)
    with pytest.raises(TypeError, match="packings"):
        granresp.fit_inflation([big, "p.npz"])
    off = annulus_offsets(2.0, 5.0, 0.5)
    with pytest.raises(ValueError, match="offsets"):
        fit_lame_fields(np.zeros((2, 5)), np.zeros((2, 3)), off, 8.0, 0.0)
    with pytest.raises(ValueError, match="NaN"):
        fit_lame_fields(np.full((2, 4 * len(off)), np.nan), np.zeros((2, 2 * len(off))), off, 8.0, 0.0)


def test_inflation_fit_figures_and_vtu(tmp_path):
    import meshio

    from granresp.plot.figures import fit_comparison_figure, save_figure, save_fit_vtu, single_vs_ensemble_figure

    f = granresp.fit_inflation(triangular_crystal(30, 30, a=0.99), dR=0.01)
    assert f.ratio == pytest.approx(f.K_phys / f.G_phys) and f.boundary == "clamped"
    files = save_figure(fit_comparison_figure(f), tmp_path / "cmp.png")
    files += save_figure(single_vs_ensemble_figure(f, f), tmp_path / "sve.png")
    assert all(p.stat().st_size > 0 for p in files)
    fe_vtu, cg_vtu = save_fit_vtu(f, tmp_path / "vtu")
    assert fe_vtu.name == "fe_inflation.vtu"
    m = meshio.read(cg_vtu)
    np.testing.assert_allclose(m.point_data["dstress_xy"], f.mean.dstress[:, 0, 1])
    assert len(meshio.read(fe_vtu).points) > 100

import ensembles as E
import numpy as np
import pytest

import continuum
import granresp
from granresp.core.lattices import triangular_crystal
from granresp.fit.point import annulus_offsets, fit_fields, fit_moduli

K0, G0, F0 = 3.0, 0.7, np.array([0.0, -1.0])


def _clamped_fields():
    """Exact smeared point-load fields of a clamped disk (R_c = 8, w = 1) on an annulus 2 <= r <= 6."""
    off = annulus_offsets(2.0, 6.0, 0.5)
    prob = continuum.PointLoadProblem(8.0, smear=1.0)
    sol = prob.solve(K0, G0, F0)
    return off, prob, sol.stress(off).reshape(-1), sol.displacement(off).reshape(-1)


def test_synthetic_fields_are_fitted_back_within_the_noise():
    K, G, F = K0, G0, F0
    off, prob, s0, u0 = _clamped_fields()
    rng = np.random.default_rng(0)
    n, noise = 12, 0.05
    S = s0 + noise * np.abs(s0).mean() * rng.standard_normal((n, s0.size))
    U = u0 + noise * np.abs(u0).mean() * rng.standard_normal((n, u0.size))
    res = fit_fields(S, U, off, prob, F, pressure=0.0, n_bootstrap=100)
    assert res["K_ci"][0] <= K <= res["K_ci"][1] and res["G_ci"][0] <= G <= res["G_ci"][1]
    assert res["K"] == pytest.approx(K, rel=0.03) and res["G"] == pytest.approx(G, rel=0.03)
    # a correct model leaves the misfit that the noise of the mean alone leaves
    for f in ("stress", "displacement"):
        assert res["residual"][f] == pytest.approx(res["residual"][f"{f}_noise"], rel=0.2)
    # noiseless data: exact recovery up to the ratio spline
    exact = fit_fields(np.stack([s0, s0]), np.stack([u0, u0]), off, prob, F, pressure=0.0, n_bootstrap=0)
    assert exact["K"] == pytest.approx(K, rel=1e-3) and exact["G"] == pytest.approx(G, rel=1e-3)


def test_misfit_interval_covers_the_model_error_of_an_infinite_ensemble():
    """A model error of known size plus noise: the misfit's interval covers the noiseless misfit."""
    F = F0
    off, prob, s0, u0 = _clamped_fields()
    rng = np.random.default_rng(3)
    # a smooth deviation no (K, G) can absorb: the data of "an infinite ensemble"
    bump = np.exp(-np.sum((off - [3.0, 1.0]) ** 2, axis=1) / 2.0)
    s_true = s0 + 0.15 * np.abs(s0).max() * np.repeat(bump, 4)
    u_true = u0 + 0.15 * np.abs(u0).max() * np.repeat(bump, 2)
    inf = fit_fields(np.stack([s_true, s_true]), np.stack([u_true, u_true]), off, prob, F, pressure=0.0, n_bootstrap=0)[
        "residual"
    ]
    n, noise = 16, 0.15
    S = s_true + noise * np.abs(s0).mean() * rng.standard_normal((n, s0.size))
    U = u_true + noise * np.abs(u0).mean() * rng.standard_normal((n, u0.size))
    r = fit_fields(S, U, off, prob, F, pressure=0.0, n_bootstrap=200)["residual"]
    for f in ("stress", "displacement"):
        assert r[f] > inf[f] > 0.05  # noise raises the misfit of a finite ensemble
        assert r[f"{f}_ci_lo"] <= inf[f] <= r[f"{f}_ci_hi"], (f, inf[f], r)
        assert r[f"{f}_ci_hi"] - r[f"{f}_ci_lo"] < inf[f]  # and says something
    one = fit_fields(S[:1], U[:1], off, prob, F, pressure=0.0, n_bootstrap=50)["residual"]
    assert np.isnan(one["stress_ci_lo"]) and np.isnan(one["displacement_ci_hi"])


@pytest.mark.parametrize("a, law", [(0.99, "hertz"), (0.9, "overlap")])
def test_crystal_point_fit_matches_analytic_moduli(a, law):
    pk = triangular_crystal(30, 30, a=a, radius=0.5, law=law, alpha=2.5 if law == "hertz" else 2.0)
    m = granresp.elastic_moduli(pk)
    f = fit_moduli(pk, n_bootstrap=0)
    assert f.K == pytest.approx(m.K, rel=0.05) and f.G == pytest.approx(m.G, rel=0.05)
    assert f.pressure == pytest.approx(pk.reduced_pressure) and f.units == pk.units
    assert f.K_phys == pytest.approx(f.K + f.pressure / 2) and f.realisations == 1
    assert np.all(np.isnan(f.K_ci))
    assert f.residual["displacement"] < 0.05


def test_crystal_periodic_point_fit_matches_analytic_moduli():
    # harmonic, p/G = 0.5: the prestress terms are large
    pk = triangular_crystal(30, 30, a=0.9, radius=0.5, law="overlap", alpha=2.0)
    m = granresp.elastic_moduli(pk)
    f = fit_moduli(pk, n_bootstrap=0, boundary="periodic")
    assert f.boundary == "periodic" and np.isnan(f.clamp_radius)
    assert f.K == pytest.approx(m.K, rel=0.02) and f.G == pytest.approx(m.G, rel=0.02)
    assert f.residual["displacement"] < 0.02


@pytest.mark.ensemble
def test_small_jammed_ensemble_agrees_with_global_moduli(seed_set):
    # periodic geometry: no pinned rim (see the next test). 16 packings, N = 1000, p = 1e-2.
    # Over seed sets G_fit / G = 1.04 ± 0.08 and K_fit / K = 1.0 ± 0.24 (under prescribed forces
    # K enters only through 1 - nu ~ 2G/K, so it is weakly determined); the bounds sit >= 3.5 σ
    # out (RESULTS.md, point_fit_periodic). With 8 packings G's spread was 0.054 and the old
    # 15% bound sat 2 σ from the mean: the test failed on a machine whose BLAS made other packings.
    stat = E.POINT_FIT_PERIODIC
    stat.check(stat.compute(seed_set))


@pytest.mark.ensemble
def test_clamped_rim_stiffens_the_shear_response_near_jamming(seed_set):
    # the pinned grains beyond R_c stiffen the disk (module docstring of granresp.fit.point): on the same
    # packings the clamped fit's G exceeds the periodic fit's (the previous test's, cached), by
    # 29% ± 8% over seed sets; K, fixed by the clamp's uniform compression, comes out 11% ± 3%
    # above the global K (RESULTS.md, point_fit_clamped)
    stat = E.POINT_FIT_CLAMPED
    stat.check(stat.compute(seed_set))


def test_bad_arguments():
    pk = triangular_crystal(12, 12, a=0.99)
    with pytest.raises(ValueError, match="annulus"):
        fit_moduli(pk)
    with pytest.raises(ValueError, match="force"):
        fit_moduli(pk, force=(0.0, 0.0))
    with pytest.raises(ValueError, match="fields"):
        fit_moduli(pk, fields=("strain",))
    with pytest.raises(ValueError, match="boundary"):
        fit_moduli(pk, boundary="free")
    with pytest.raises(ValueError, match="clamp_radius"):
        fit_moduli(triangular_crystal(30, 30, a=0.99), boundary="periodic", clamp_radius=5.0)


def test_comparison_figure_and_vtu_export(tmp_path):
    import meshio

    from granresp.plot.figures import fit_comparison_figure, save_figure, save_fit_vtu

    pk = triangular_crystal(24, 24, a=0.99, radius=0.5)
    f = fit_moduli(pk, n_bootstrap=0, n_ratio=9)
    files = save_figure(fit_comparison_figure(f), tmp_path / "cmp.png")
    assert all(p.stat().st_size > 1000 for p in files)
    fe, cg = save_fit_vtu(f, tmp_path / "vtu")
    m = meshio.read(cg)
    assert np.allclose(m.point_data["dstress_xy"], f.mean.dstress[:, 0, 1])
    assert len(meshio.read(fe).points) > 100


def test_expanded_bootstrap_interval_has_its_coverage():
    # the plain percentile bootstrap of a mean over n = 8 samples under-covers (~88%)
    from granresp.fit.point import expanded_percentiles

    rng = np.random.default_rng(0)
    n, trials = 8, 1000
    x = rng.standard_normal((trials, n))
    idx = rng.integers(0, n, (trials, 400, n))
    boot = np.take_along_axis(x[:, None, :], idx, axis=2).mean(axis=2)
    cover = lambda q: np.mean((np.percentile(boot, q[0], axis=1) <= 0) & (np.percentile(boot, q[1], axis=1) >= 0))  # noqa: E731
    plain, expanded = cover((2.5, 97.5)), cover(expanded_percentiles(n))
    assert plain < 0.92 and 0.92 <= expanded <= 0.98
    assert np.all(np.isnan(expanded_percentiles(1)))

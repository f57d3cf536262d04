import numpy as np
import pytest

import granresp
from granresp.hessian import dof_index, dynamical_matrix
from granresp.jamming import BALANCE_TOL, make_radii

PRESSURES = [1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6]


@pytest.fixture(scope="module")
def hertz_series():
    return granresp.jam_series(96, PRESSURES, law="hertz", seed=5)


@pytest.mark.parametrize("k", range(len(PRESSURES)))
def test_jam_series_acceptance(hertz_series, k):
    p = hertz_series[k]
    target = PRESSURES[k]
    assert p.law == "hertz" and p.metadata["target_pressure"] == target
    assert abs(p.reduced_pressure / target - 1) <= 1e-6
    assert p.relative_residual <= BALANCE_TOL
    # no rattler carries force
    c = p.contacts
    assert not np.any(p.rattlers[c.i] | p.rattlers[c.j])
    assert p.z > 4.0 - 4.0 / p.n_nonrattlers  # at least isostatic (finite size)


@pytest.mark.parametrize("k", [0, 3, 5])
def test_hessian_psd_with_only_translational_zero_modes(hertz_series, k):
    p = hertz_series[k]
    H = dynamical_matrix(p.backbone, dof_index(~p.rattlers)).toarray()
    w = np.linalg.eigvalsh(H)
    scale = np.median(np.abs(w))
    assert np.all(w > -1e-10 * scale)
    assert np.sum(np.abs(w) < 1e-10 * scale) == 2  # the two translations only


def test_pressure_ordering_and_delta_z_decreases(hertz_series):
    dz = [p.delta_z for p in hertz_series]
    assert all(a > b for a, b in zip(dz, dz[1:]))


@pytest.mark.parametrize("law, alpha", [
    ("ohern", 2.5), ("ohern", 2.0), ("overlap", 2.5),
    pytest.param("overlap", 2.0, marks=pytest.mark.xfail(
        reason="known: Newton stalls at ~1e-6 on harmonic contacts that open at delta -> 0 "
               "(the energy is only C1 there); tracked in the foundation issue note", strict=False)),
])
def test_jam_other_laws(law, alpha):
    p = granresp.jam(64, 1e-3, law=law, alpha=alpha, seed=1)
    assert p.law == law and p.alpha == alpha
    assert abs(p.reduced_pressure / 1e-3 - 1) <= 1e-6 and p.relative_residual <= BALANCE_TOL


def test_bidisperse_and_reproducible():
    a = granresp.jam(64, 1e-2, seed=3, polydispersity="bidisperse")
    b = granresp.jam(64, 1e-2, seed=3, polydispersity="bidisperse")
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.box, b.box)
    assert sorted(set(np.round(a.radii / a.radii.min(), 12))) == [1.0, 1.4]
    c = granresp.jam(64, 1e-2, seed=4, polydispersity="bidisperse")
    assert not np.array_equal(a.positions, c.positions)


def test_radii_uniform_polydispersity():
    r = make_radii(10_000, "uniform", 0.2, rng=0)
    assert r.mean() == pytest.approx(0.5)
    assert r.min() >= 0.8 * 0.5 * 0.99 and r.max() <= 1.2 * 0.5 * 1.01


@pytest.mark.parametrize("kw, match", [
    (dict(n=64, pressure=0.0), "pressure"),
    (dict(n=64, pressure=-1e-3), "pressure"),
    (dict(n=64, pressure=np.nan), "pressure"),
    (dict(n=4, pressure=1e-3), "n must be"),
    (dict(n=64, pressure=1e-3, law="nope"), "unknown contact law"),
    (dict(n=64, pressure=1e-3, polydispersity="tridisperse"), "polydispersity"),
])
def test_jam_bad_arguments(kw, match):
    with pytest.raises(ValueError, match=match):
        granresp.jam(**kw)


def test_budget_exhausted_raises_with_residual():
    with pytest.raises(granresp.JammingError) as exc:
        granresp.jam(64, 1e-2, seed=0, max_steps=20)
    assert np.isfinite(exc.value.residual) and exc.value.residual > BALANCE_TOL
    assert "residual" in str(exc.value)

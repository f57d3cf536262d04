"""The exact solutions in continuum.analytic satisfy their own equations.

Checked numerically (central differences): stress = C : grad u, Navier's
equations div(sigma) = 0 away from the load, the boundary conditions, and
that the traction on any circle balances the point force.
"""

import numpy as np
import pytest

from continuum import analytic as an

K, G, R, A = 3.0, 1.0, 2.0, 0.3
F = np.array([0.7, -0.3])
PTS = np.array([[0.5, 0.4], [-1.1, 0.3], [0.2, -1.5], [-0.6, -0.9]])

CASES = {
    "clamped": (lambda p: an.clamped_disk_displacement(K, G, R, p, F), lambda p: an.clamped_disk_stress(K, G, R, p, F)),
    "kelvin": (lambda p: an.kelvin_displacement(K, G, p, F), lambda p: an.kelvin_stress(K, G, p, F)),
    "lame": (lambda p: an.lame_displacement(K, G, R, A, p, 0.01), lambda p: an.lame_stress(K, G, R, A, p, 0.01)),
}


def _fd_grad(f, p, h=1e-5):
    return np.stack([(f(p + h * e) - f(p - h * e)) / (2 * h) for e in np.eye(2)], axis=-1)


def _circle(rho, n=2000):
    th = 2 * np.pi * np.arange(n) / n
    nrm = np.c_[np.cos(th), np.sin(th)]
    return rho * nrm, nrm, 2 * np.pi * rho / n


@pytest.mark.parametrize("name", CASES)
def test_stress_is_hooke_of_displacement(name):
    u, s = CASES[name]
    sig = an.stress_from_gradient(_fd_grad(u, PTS), K, G)
    assert np.allclose(sig, s(PTS), rtol=1e-7, atol=1e-9)


@pytest.mark.parametrize("name", CASES)
def test_navier_equations(name):
    _, s = CASES[name]
    div = sum((s(PTS + 1e-5 * e)[:, :, k] - s(PTS - 1e-5 * e)[:, :, k]) / 2e-5 for k, e in enumerate(np.eye(2)))
    assert np.abs(div).max() < 1e-7 * np.abs(s(PTS)).max()


@pytest.mark.parametrize("name", ["clamped", "kelvin"])
@pytest.mark.parametrize("rho", [0.05, 0.5, 1.7])
def test_traction_balances_point_force(name, rho):
    _, s = CASES[name]
    x, nrm, ds = _circle(rho)
    # force of the outside on the inner disk equals -F
    t = np.einsum("mij,mj->i", s(x), nrm) * ds
    assert np.allclose(t, -F, rtol=0, atol=1e-12)


def test_clamped_disk_vanishes_on_boundary():
    x, _, _ = _circle(R, 64)
    assert np.abs(an.clamped_disk_displacement(K, G, R, x, F)).max() < 1e-15


def test_clamped_disk_is_kelvin_near_the_load():
    """The regular correction is O(1): far smaller than ln r at tiny r."""
    x = np.array([[1e-6, 0.0]])
    d = an.clamped_disk_displacement(K, G, R, x, F) - an.kelvin_displacement(K, G, x, F, r0=R)
    c = 1 / (4 * np.pi * G * (K + G))
    # constant: C (lambda+mu)[-c F] with c = (3 lam + 5 mu)/(2(lam + 3 mu))
    lam, mu = K - G, G
    cc = (3 * lam + 5 * mu) / (2 * (lam + 3 * mu))
    assert np.allclose(d, -c * (lam + mu) * cc * F, atol=1e-9)


def test_lame_boundary_values_and_traction_free_of_net_force():
    x, nrm, ds = _circle(A, 64)
    u = an.lame_displacement(K, G, R, A, x, 0.01)
    assert np.allclose(u, 0.01 * nrm, atol=1e-15)
    assert np.abs(an.lame_displacement(K, G, R, A, R * nrm, 0.01)).max() < 1e-16
    # radial stress on the hole: sigma_rr = -2B(K/R^2 + G/a^2) < 0 (pushes)
    srr = np.einsum("mi,mij,mj->m", nrm, an.lame_stress(K, G, R, A, x, 0.01), nrm)
    assert np.all(srr < 0)


def test_negative_lambda_is_allowed():
    """2D: K < G (lambda < 0) is physical as long as K, G > 0."""
    s = an.clamped_disk_stress(0.5, 1.0, R, PTS, F)
    assert np.all(np.isfinite(s))


@pytest.mark.parametrize(
    "bad",
    [
        dict(K=0.0),
        dict(G=-1.0),
        dict(K=np.nan),
        dict(G=np.inf),
        dict(radius=0.0),
        dict(force=[1.0, 2.0, 3.0]),
        dict(force=[np.nan, 0.0]),
    ],
)
def test_analytic_bad_parameters(bad):
    args = dict(K=K, G=G, radius=R, force=F)
    args.update(bad)
    name = next(iter(bad))
    with pytest.raises(ValueError, match=name):
        an.clamped_disk_displacement(args["K"], args["G"], args["radius"], PTS, args["force"])


# ---------------------------------------------------------------- force dipoles
def test_the_point_dipole_strain_is_the_limit_of_two_kelvin_forces():
    """+n/a at +a n/2 and -n/a at -a n/2 (unit moment) from the Kelvin gradient; a = 1e-4: O(a^2)."""
    from continuum.analytic import _kelvin_parts, dipole_bond_strain

    K, G, a = 2.0, 0.7, 1e-4
    rng = np.random.default_rng(0)
    x = rng.uniform(-5, 5, (12, 2))
    n = np.array([np.cos(0.4), np.sin(0.4)])
    m = rng.normal(size=(12, 2))
    m /= np.linalg.norm(m, axis=1)[:, None]

    def grad(p, F):
        return _kelvin_parts(K - G, G, p, F, (p**2).sum(axis=1))[1]

    g = grad(x - 0.5 * a * n, n / a) + grad(x + 0.5 * a * n, -n / a)
    np.testing.assert_allclose(dipole_bond_strain(K, G, x, n, m), np.einsum("mi,mik,mk->m", m, g, m), rtol=1e-6)


def test_the_periodic_dipole_is_the_fourier_series_of_the_cell():
    """Table of the images (+ the dipole's own strain) against the cell's Fourier series
    ``(1/A) sum_{q != 0} g(q) e^{iqx}``, Gaussian-cut at sigma and extrapolated to sigma -> 0 (an
    independent computation: no image sum, zero mean strain built in); a sheared cell."""
    from continuum.analytic import dipole_bond_strain, periodic_dipole_images

    K, G = 2.0, 0.7
    lam, mu = K - G, G
    cell = np.array([[20.0, 3.0], [0.0, 16.0]])
    n = np.array([np.cos(0.4), np.sin(0.4)])
    rng = np.random.default_rng(2)
    pts = rng.uniform(-0.45, 0.45, (6, 2)) @ cell.T
    pts = pts[np.linalg.norm(pts, axis=1) > 3.0]
    m = rng.normal(size=(len(pts), 2))
    m /= np.linalg.norm(m, axis=1)[:, None]
    B = 2 * np.pi * np.linalg.inv(cell).T
    A = abs(np.linalg.det(cell))

    def fourier(p, mm, sig):
        nq = int(14 / sig / (2 * np.pi / 16)) + 2
        ii, jj = np.meshgrid(np.arange(-nq, nq + 1), np.arange(-nq, nq + 1), indexing="ij")
        ij = np.stack([ii.ravel(), jj.ravel()], 1).astype(float)
        ij = ij[np.any(ij != 0, axis=1)]
        q = ij @ B.T
        qn = np.linalg.norm(q, axis=1)
        qh = q / qn[:, None]
        N, M = np.outer(n, n), np.outer(mm, mm)
        g = np.einsum("ta,ab,tb->t", qh, N @ M, qh) / mu - np.einsum("ta,ab,tb->t", qh, N, qh) * np.einsum(
            "ta,ab,tb->t", qh, M, qh
        ) * (1 / mu - 1 / (lam + 2 * mu))
        return float((g * np.exp(-(qn**2) * sig**2 / 2) * np.cos(q @ p)).sum() / A)

    ref = np.array([(4 * fourier(p, mm, 0.25) - fourier(p, mm, 0.5)) / 3 for p, mm in zip(pts, m)])
    got = dipole_bond_strain(K, G, pts, n, m) + periodic_dipole_images(K, G, cell, grid=64)(pts, n, m)
    scale = np.abs(ref).max()
    np.testing.assert_allclose(got, ref, atol=5e-3 * scale)
    assert scale > 1e-4  # the comparison is of a field, not of zeros

import ensembles as E
import numpy as np
import pytest

import granresp
from granresp.jamming.newton import polish
from granresp.jamming.protocol import BALANCE_TOL, FLOOR_FACTOR, make_radii
from granresp.linalg.hessian import STRAIN_BASIS, dof_index, dynamical_matrix

PRESSURES = list(E.HERTZ_LADDER)


@pytest.fixture(scope="module")
def hertz_series(seed_set):
    return E.hertz_series(seed_set)


@pytest.mark.ensemble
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


@pytest.mark.ensemble
@pytest.mark.parametrize("k", [0, 3, 5])
def test_hessian_psd_with_only_translational_zero_modes(hertz_series, k):
    p = hertz_series[k]
    H = dynamical_matrix(p.backbone, dof_index(~p.rattlers)).toarray()
    w = np.linalg.eigvalsh(H)
    scale = np.median(np.abs(w))
    assert np.all(w > -1e-10 * scale)
    assert np.sum(np.abs(w) < 1e-10 * scale) == 2  # the two translations only


@pytest.mark.ensemble
def test_pressure_ordering_and_delta_z_decreases(seed_set):
    # each decade down to 1e-4 loses contacts, and so do 1e-3 … 1e-6 together (at N = 96 a single
    # decade below 1e-4 loses 1-2 contacts, or none); the spectra of the previous test keep their
    # distance from its 1e-10 cut-off (RESULTS.md, hertz_ladder)
    stat = E.HERTZ_LADDER_STAT
    stat.check(stat.compute(seed_set))


# ("overlap", 2.0) with seed 1 used to stall at 5e-7: a Newton step that brought a
# backbone particle into contact with a (not yet moved) rattler was vetoed by that
# contact's force, which is not part of the enthalpy being minimised
@pytest.mark.parametrize("law, alpha", [("ohern", 2.5), ("ohern", 2.0), ("overlap", 2.5), ("overlap", 2.0)])
def test_jam_other_laws(law, alpha):
    p = granresp.jam(64, 1e-3, law=law, alpha=alpha, seed=1)
    assert p.law == law and p.alpha == alpha
    assert abs(p.reduced_pressure / 1e-3 - 1) <= 1e-12 and p.relative_residual <= BALANCE_TOL


def _acceptable(pk):
    """The acceptance bound of jam: max(1e-10, 5 x float64 floor)."""
    return max(BALANCE_TOL, FLOOR_FACTOR * pk.balance_floor)


HARMONIC = list(E.HARMONIC_LADDER)


@pytest.fixture(scope="module")
def harmonic_series(seed_set):
    # seed 1 (seed set 0) is the one whose Newton stalled before the rattler fix
    return E.harmonic_series(seed_set)


@pytest.mark.ensemble
def test_harmonic_spectra_keep_their_margin(seed_set):
    stat = E.HARMONIC_LADDER_STAT
    stat.check(stat.compute(seed_set))


@pytest.mark.ensemble
@pytest.mark.parametrize("k", range(len(HARMONIC)))
def test_harmonic_series_acceptance_down_to_1e_7(harmonic_series, k):
    pk = harmonic_series[k]
    # harmonic contacts keep k = 1 as p -> 0 while f ~ p, so the float64 floor rises
    # as 1/p (~1e-8 at p = 1e-7): the balance is held to the floor, and the pressure,
    # a sum of overlaps ~1e-7 computed from centres stored to ~4e-16, to that too
    assert pk.relative_residual <= _acceptable(pk)
    assert abs(pk.reduced_pressure / HARMONIC[k] - 1) <= max(1e-12, pk.balance_floor)
    c = pk.contacts
    assert not np.any(pk.rattlers[c.i] | pk.rattlers[c.j])
    H = dynamical_matrix(pk.backbone, dof_index(~pk.rattlers)).toarray()
    w = np.linalg.eigvalsh(H)
    assert np.all(w > -1e-10 * np.median(np.abs(w))) and np.sum(np.abs(w) < 1e-10 * np.median(np.abs(w))) == 2


# --- shear-stabilised jamming: the cell shape is free ----------------------------------


def _voigt(T):
    """T_abcd -> 3x3 on STRAIN_BASIS (xx, yy, symmetric xy)."""
    return np.einsum("mab,abcd,ncd->mn", STRAIN_BASIS, T, STRAIN_BASIS)


_moduli = E.quiet_moduli  # fixed-shape packings may be flagged as shear-unstable


def _enthalpy_second_difference(pk, F, pressure):
    """(H(+) + H(-) - 2 H(0)) / A for the cell deformation F(+-gamma), by finite strain:
    the box is deformed affinely and the particles re-polished in the fixed new cell."""
    H0 = pk.energy + pressure * pk.area
    out = 0.0
    for sign in (1.0, -1.0):
        Fm = F(sign)
        q = granresp.Packing(
            positions=pk.positions @ Fm.T,
            radii=pk.radii,
            box=Fm @ pk.cell,
            law=pk.law,
            alpha=pk.alpha,
            epsilon=pk.epsilon,
        )
        q = polish(q, fixed_box=True)
        out += q.energy + pressure * q.area - H0
    return out / pk.area


@pytest.fixture(scope="module")
def fixed_and_free_shape(seed_set):
    """Packings made by compression at fixed (square) cell shape whose shear modulus is
    negative (N = 64, Hertz, p = 3e-2), each with its shear-stabilised twin from the same
    seed. Searched among the seeds of the set rather than hard-coded, so that the test does
    not depend on the minimiser's trajectory (RESULTS.md, negative_G_64: the hit rate; at
    N = 256 it was one seed in 45, too rare to find in every set)."""
    search = E.SEARCHES["negative_G_64"]
    found = {}
    for k, seed in enumerate(E.seeds(range(search.search), seed_set)):
        pk = granresp.jam(search.n, search.p, seed=seed, **search.jam_kw)
        m = _moduli(pk)
        for name in ("G_simple", "G_pure"):
            if name not in found and getattr(m, name) < -0.05 * m.K:
                found[name] = (seed, pk)
        if len(found) == 2 or (found and k >= 40):
            break
    assert found, f"no fixed-shape packing with G < -0.05 K among {search.search} seeds of seed set {seed_set}"
    return {
        name: (pk, granresp.jam(search.n, search.p, seed=seed, box="shear", **search.jam_kw))
        for name, (seed, pk) in found.items()
    }


@pytest.mark.ensemble
def test_shear_stabilised_packing_is_stable_where_fixed_shape_is_not(fixed_and_free_shape):
    for name, (fixed, free) in fixed_and_free_shape.items():
        mf, ms = _moduli(fixed), _moduli(free)
        assert getattr(mf, name) < -0.05 * mf.K
        # the fixed square cell carries a residual shear stress; the free one none
        sf = fixed.stress / fixed.pressure
        assert max(abs(sf[0, 1]), abs(sf[0, 0] - sf[1, 1])) > 1e-3
        assert free.metadata["box"] == "shear" and free.box.shape == (2, 2) and free.cell[1, 0] == 0.0
        s = free.stress / free.pressure
        assert abs(s[0, 1]) <= 1e-12 and abs(s[0, 0] - s[1, 1]) <= 1e-12
        assert abs(free.reduced_pressure / 3e-2 - 1) <= 1e-12 and free.relative_residual <= BALANCE_TOL
        assert ms.G_pure > 0 and ms.G_simple > 0 and ms.K > 0
        assert np.all(np.linalg.eigvalsh(_voigt(ms.C)) > 0)
        # stable at its pressure: the stress-strain (Birch) tensor is positive definite too
        assert np.all(np.linalg.eigvalsh(_voigt(ms.B)) > 0)
        assert np.linalg.eigvalsh(_voigt(mf.B)).min() < 0


@pytest.mark.ensemble
def test_shear_stability_by_finite_strain(fixed_and_free_shape):
    """Independent of the linear response: the enthalpy H = U + pA under a finite
    volume-preserving strain rises for the shear-stabilised packing and falls for the
    fixed-shape one, by the amounts the moduli predict."""
    # 1e-6: the enthalpy along the unstable direction is anharmonic on a strain scale of a few 1e-6
    # (one seed set in 20: -0.113 at 1e-5, -0.1441 at 1e-6 against 4 G_pure - 2p = -0.1441); the
    # round-off of H(+) + H(-) - 2 H(0) is then ~3e-5 of it
    g = 1e-6
    pure = lambda s: np.diag([1.0 + s * g, 1.0 - s * g])  # noqa: E731
    simple = lambda s: np.array([[1.0, s * g], [0.0, 1.0]])  # noqa: E731
    for name, (fixed, free) in fixed_and_free_shape.items():
        for pk in (fixed, free):
            m = _moduli(pk).absolute()  # the enthalpy differences are in internal units
            p = pk.pressure
            d_pure = _enthalpy_second_difference(pk, pure, p) / g**2
            d_simple = _enthalpy_second_difference(pk, simple, p) / g**2
            # H(+)+H(-)-2H(0) = A g^2 (4 G_pure - 2p) and A g^2 (G_simple - p/2 - (s_xx - s_yy)/2):
            # the stress does work on the second-order parts of the area (pure shear) and of
            # the stretch U = sqrt(F^T F) = I + g E_xy/2 + g^2 diag(-1/8, 3/8) (simple shear)
            sig = pk.stress
            assert d_pure == pytest.approx(4.0 * m.G_pure - 2.0 * p, rel=1e-3, abs=1e-4 * m.K)
            assert d_simple == pytest.approx(
                m.G_simple - 0.5 * p - 0.5 * (sig[0, 0] - sig[1, 1]), rel=1e-3, abs=1e-4 * m.K
            )
            if pk is free:
                assert d_pure > 0 and d_simple > 0
            else:
                assert (d_simple if name == "G_simple" else d_pure) < 0


@pytest.mark.parametrize(
    "law, alpha, minimizer", [("hertz", None, "lbfgs"), ("overlap", 2.0, "lbfgs"), ("hertz", None, "fire")]
)
def test_shear_stabilised_ladder_near_jamming(law, alpha, minimizer):
    ps = [1e-2, 1e-4, 1e-6] if minimizer == "lbfgs" else [1e-2, 1e-4]
    series = granresp.jam_series(48, ps, law=law, alpha=alpha, seed=2, box="shear", minimizer=minimizer)
    for pk, target in zip(series, ps):
        assert pk.relative_residual <= _acceptable(pk)
        s = pk.stress / (target * pk.pressure_unit)
        err = max(abs(s[0, 1]), abs(s[0, 0] - s[1, 1]) / 2, abs(np.trace(s) / 2 + 1))
        assert err <= max(1e-12, pk.balance_floor)
        assert not np.any(pk.rattlers[pk.contacts.i] | pk.rattlers[pk.contacts.j])
    again = granresp.jam_series(48, ps[:1], law=law, alpha=alpha, seed=2, box="shear", minimizer=minimizer)
    assert np.array_equal(again[0].positions, series[0].positions) and np.array_equal(again[0].box, series[0].box)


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


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(n=64, pressure=0.0), "'pressure'"),
        (dict(n=64, pressure=-1e-3), "'pressure'"),
        (dict(n=64, pressure=np.nan), "'pressure'"),
        (dict(n=64, pressure=np.inf), "'pressure'"),
        (dict(n=64, pressure="high"), "'pressure'"),
        (dict(n=64, pressure=[1e-3, 1e-4]), "'pressure'"),
        (dict(n=1, pressure=1e-3), "'n'"),
        (dict(n=64.5, pressure=1e-3), "'n'"),
        (dict(n="64", pressure=1e-3), "'n'"),
        (dict(n=True, pressure=1e-3), "'n'"),
        (dict(n=4, pressure=1e-3), "'n'.*>= 20"),
        (dict(n=64, pressure=1e-3, law="nope"), "unknown contact law"),
        (dict(n=64, pressure=1e-3, law=None), "'law'"),
        (dict(n=64, pressure=1e-3, law="ohern", alpha=1.0), "alpha"),
        (dict(n=64, pressure=1e-3, law="ohern", alpha=np.nan), "alpha"),
        (dict(n=64, pressure=1e-3, law="ohern", alpha="two"), "'alpha'"),
        (dict(n=64, pressure=1e-3, law="hertz", alpha=2.0), "alpha"),
        (dict(n=64, pressure=1e-3, epsilon=0.0), "epsilon"),
        (dict(n=64, pressure=1e-3, epsilon="one"), "epsilon"),
        (dict(n=64, pressure=1e-3, polydispersity="tridisperse"), "'polydispersity'"),
        (dict(n=64, pressure=1e-3, polydispersity=1.5), "'polydispersity'"),
        (dict(n=64, pressure=1e-3, polydispersity=-0.1), "'polydispersity'"),
        (dict(n=64, pressure=1e-3, polydispersity=np.nan), "'polydispersity'"),
        (dict(n=64, pressure=1e-3, seed=-1), "'seed'"),
        (dict(n=64, pressure=1e-3, seed=1.5), "'seed'"),
        (dict(n=64, pressure=1e-3, seed="0"), "'seed'"),
        (dict(n=64, pressure=1e-3, box="sheared"), "'box'"),
        (dict(n=64, pressure=1e-3, box=None), "'box'"),
        (dict(n=64, pressure=1e-3, minimizer="newton"), "'minimizer'"),
        (dict(n=64, pressure=1e-3, phi0=0.0), "'phi0'"),
        (dict(n=64, pressure=1e-3, max_steps=0), "'max_steps'"),
        (dict(n=64, pressure=1e-3, start_pressure=-1.0), "'start_pressure'"),
    ],
)
def test_jam_bad_arguments(kw, match):
    with pytest.raises(ValueError, match=match):
        granresp.jam(**kw)


@pytest.mark.parametrize(
    "kw, match",
    [
        (dict(n=64, pressures=[]), "'pressure'"),
        (dict(n=64, pressures=[1e-2, 0.0]), "'pressure'"),
        (dict(n=64, pressures=[1e-2, np.nan]), "'pressure'"),
        (dict(n=0, pressures=[1e-2]), "'n'"),
        (dict(n=64, pressures=[1e-2], box="square"), "'box'"),
        (dict(n=64, pressures=[1e-2], seed=None), "'seed'"),
    ],
)
def test_jam_series_bad_arguments(kw, match):
    with pytest.raises(ValueError, match=match):
        granresp.jam_series(**kw)


def test_tiny_n_jams():
    # the smallest cell with unique contact images: Delta z ~ 2/N is the finite-size limit
    from granresp.jamming.protocol import MIN_N

    pk = granresp.jam(MIN_N, 1e-2, seed=0)
    assert pk.relative_residual <= BALANCE_TOL and abs(pk.reduced_pressure / 1e-2 - 1) <= 1e-12
    assert pk.z >= 4.0 - 4.0 / pk.n_nonrattlers


def test_budget_exhausted_raises_with_residual():
    with pytest.raises(granresp.JammingError) as exc:
        granresp.jam(64, 1e-2, seed=0, max_steps=20)
    assert np.isfinite(exc.value.residual) and exc.value.residual > BALANCE_TOL
    assert "residual" in str(exc.value)


def test_ladder_rungs_are_exact_decades():
    from granresp.jamming.protocol import ladder

    assert ladder(1e-6) == [1e-3, 1e-4, 1e-5, 1e-6]
    assert ladder(3e-5) == [3e-3, 3e-4, 3e-5]
    assert ladder(1e-3) == [1e-3] and ladder(0.05) == [0.05]
    for p in (1e-7, 2.5e-6, 1e-4):  # every rung is the start of its own ladder
        rungs = ladder(p)
        assert all(ladder(q) == rungs[: k + 1] for k, q in enumerate(rungs))
    with pytest.raises(ValueError, match="pressure"):
        ladder(-1.0)


def test_decompress_continues_a_jam_bit_identically():
    from granresp.jamming.protocol import decompress

    hi = granresp.jam(64, 1e-3, seed=5)
    lo = granresp.jam(64, 1e-5, seed=5)
    mid, got = decompress(hi, [1e-4, 1e-5])
    assert np.array_equal(got.positions, lo.positions) and np.array_equal(got.box, lo.box)
    assert np.array_equal(mid.positions, granresp.jam(64, 1e-4, seed=5).positions)
    assert abs(got.reduced_pressure / 1e-5 - 1) < 1e-6 and got.metadata["seed"] == 5
    with pytest.raises(ValueError, match="goes down"):
        decompress(hi, [1e-2])
    with pytest.raises(ValueError, match="protocol"):
        decompress(hi.replace(metadata={}), [1e-4])
    with pytest.raises(ValueError, match="Packing"):
        decompress("hi", [1e-4])
    sheared = granresp.jam(64, 1e-3, seed=5, box="shear")
    s = decompress(sheared, [1e-4])[0]  # a valid shear-stabilised packing, cell as found
    assert abs(s.reduced_pressure / 1e-4 - 1) < 1e-6 and s.metadata["box"] == "shear"


def test_newton_roundoff_tests_both_reach_the_floor():
    """The max-norm round-off test (jam's last resort) polishes as far as the 2-norm one."""
    from granresp.jamming.newton import newton
    from granresp.jamming.state import EnthalpyState

    pk = granresp.jam(128, 1e-4, seed=2)
    rng = np.random.default_rng(0)
    for test in ("l2", "max"):
        st = EnthalpyState(
            x=np.array(pk.positions) + 1e-7 * rng.standard_normal((pk.n, 2)),
            scale=float(pk.box[0]),
            cell0=np.eye(2),
            radii=np.array(pk.radii),
            law=pk.contact_law,
            pressure=pk.pressure,
        )
        info = newton(st, roundoff_test=test)
        assert info.converged and info.residual <= 10 * info.floor, (test, info)
        assert info.history[0] > 1e3 * info.residual  # it did polish
    with pytest.raises(ValueError, match="roundoff_test"):
        newton(st, roundoff_test="l1")
    with pytest.raises(ValueError, match="pinched"):
        newton(st, pinched="ignore")
    st = EnthalpyState(
        x=np.array(pk.positions) + 1e-7 * rng.standard_normal((pk.n, 2)),
        scale=float(pk.box[0]),
        cell0=np.eye(2),
        radii=np.array(pk.radii),
        law=pk.contact_law,
        pressure=pk.pressure,
    )
    info = newton(st, roundoff_test="max", pinched="backbone")  # jam's last resort on an ordinary packing
    assert info.converged and info.residual <= 10 * info.floor


def test_packing_bytes_do_not_depend_on_the_thread_count():
    """Same machine, same build: 1 and 2 BLAS/OpenMP threads give the same bytes (docs/guide/reproducibility.rst)."""
    import os
    import subprocess
    import sys

    code = (
        "import hashlib, granresp; pk = granresp.jam(500, 1e-2, seed=3); "
        "s = granresp.jam(64, 1e-4, seed=4, box='shear'); "
        "print(hashlib.sha256(pk.positions.tobytes() + pk.box.tobytes() + s.positions.tobytes()"
        " + s.box.tobytes()).hexdigest())"
    )
    out = {}
    for threads in ("1", "2"):
        env = dict(os.environ, OPENBLAS_NUM_THREADS=threads, OMP_NUM_THREADS=threads, MKL_NUM_THREADS=threads)
        run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300)
        assert run.returncode == 0, run.stderr
        out[threads] = run.stdout.strip().splitlines()[-1]
    assert len(out["1"]) == 64 and out["1"] == out["2"]


def _square_saddle(n=6, a=0.98):
    """A compressed square lattice (harmonic): balanced by symmetry, but a saddle (its rows slide)."""
    ix, iy = np.meshgrid(np.arange(n), np.arange(n))
    pos = a * np.column_stack([ix.ravel(), iy.ravel()]) + 0.2
    return granresp.Packing(positions=pos, radii=np.full(n * n, 0.5), box=(n * a, n * a), law="overlap", alpha=2)


def _state(pk):
    from granresp.jamming.state import EnthalpyState

    return EnthalpyState(
        x=np.array(pk.positions),
        scale=float(pk.box[0]),
        cell0=np.eye(2),
        radii=np.array(pk.radii),
        law=pk.contact_law,
        pressure=pk.pressure,
    )


def test_escape_saddle_steps_down_the_negative_mode():
    """A compressed square lattice (harmonic) is balanced by symmetry but a saddle: its exact
    negative modes (tests/hard, the square lattice) are followed downhill; a stable packing has
    none, and is left as it was."""
    from granresp.jamming.newton import escape_saddle, negative_modes

    sq = _square_saddle()
    assert sq.relative_residual < 1e-12 and granresp.stability(sq).n_negative > 0
    for pk, saddle in ((sq, True), (granresp.jam(64, 1e-3, seed=1), False)):
        st = _state(pk)
        x0 = st.x.copy()
        # the count jam's acceptance uses: the saddle's negative modes, none for the packing
        assert (negative_modes(st) > 0) is saddle
        assert escape_saddle(st) is saddle
        moved = pk.replace(positions=st.x)
        if saddle:
            assert moved.energy < pk.energy and np.abs(st.x - x0).max() > 1e-6
        else:
            assert np.array_equal(st.x, x0)


def test_escape_saddle_finds_a_negative_mode_behind_positive_ones_nearer_zero():
    """The N = 1e4 saddle jam once returned (tests/data/README.md): its one negative eigenvalue is not
    among the four nearest zero, so a Lanczos search for those missed it; the escape must find it
    and go downhill."""
    from pathlib import Path

    from granresp.jamming.newton import ESCAPE_DENSE_MAX, escape_saddle, negative_modes

    pk = granresp.Packing.load(Path(__file__).parents[1] / "data" / "saddle_hertz_N10000_p1e-3.npz")
    assert 2 * pk.n > ESCAPE_DENSE_MAX  # the sparse (Lanczos) branch
    st = _state(pk)
    assert pk.relative_residual < 1e-10 and negative_modes(st) == 1
    assert escape_saddle(st)
    assert pk.replace(positions=st.x).energy < pk.energy


def _shear_state(pk):
    from granresp.jamming.state import EnthalpyState

    return EnthalpyState(
        x=np.array(pk.positions),
        scale=1.0,
        cell0=np.array(pk.box, float),
        radii=np.array(pk.radii),
        law=pk.contact_law,
        pressure=pk.metadata["target_pressure"] * pk.pressure_unit,
        shear=True,
    )


def _bordered_eigenvalues(pk, pressure_abs, shear=True):
    """Dense eigenvalues of the backbone's dynamical matrix, and of the enthalpy Hessian bordered by
    the box's strains (the three symmetric ones, or the dilation alone; as
    validation/benchmarks/soak.py checks): an independent count of the negative modes."""
    from granresp.linalg.hessian import STRAIN_BASIS, born_matrix, dof_index, dynamical_matrix, strain_coupling

    back = pk.backbone
    dof = dof_index(~np.asarray(pk.rattlers))
    H = dynamical_matrix(back, dof, prestress=True).toarray()
    L2 = float(pk.area)
    tr = np.trace(STRAIN_BASIS, axis1=1, axis2=2)
    G = tr[:, None] * tr[None, :] - np.einsum("mab,nba->mn", STRAIN_BASIS, STRAIN_BASIS)
    B = born_matrix(back, prestress=True) + pressure_abs * L2 * G
    V = np.eye(3) if shear else np.array([[1.0], [1.0], [0.0]]) / np.sqrt(2.0)
    Xi = strain_coupling(back, dof, prestress=True) @ V
    B = V.T @ B @ V
    M = np.block([[H, Xi / np.sqrt(L2)], [Xi.T / np.sqrt(L2), B / L2]])
    return np.linalg.eigvalsh(0.5 * (H + H.T)), np.linalg.eigvalsh(0.5 * (M + M.T))


def _negative(w):
    return int(np.sum(w < -1e-10 * w[-1]))


@pytest.mark.parametrize("name", ["saddle_shear_hertz_N662_p2.201e-7", "saddle_shear_overlap_N810_p3.258e-7"])
def test_a_shear_saddle_in_the_cell_strains_is_counted_and_escaped(name):
    """Two packings jam(box="shear") once returned (tests/data/README.md): stable at fixed cell, but
    the enthalpy falls along a strain of the cell. jam's count must include the strains (the dense
    bordered Hessian is the independent count), and the escape must lower the enthalpy along one."""
    from pathlib import Path

    from granresp.jamming.newton import escape_saddle, negative_modes

    pk = granresp.Packing.load(Path(__file__).parents[1] / "data" / f"{name}.npz")
    st = _shear_state(pk)
    w_fixed, w_box = _bordered_eigenvalues(pk, st.pressure)
    assert _negative(w_fixed) == 0 and _negative(w_box) == 1
    assert negative_modes(st) == 1
    U0, A0 = pk.energy, st.area
    assert escape_saddle(st)
    moved = pk.replace(positions=st.x, box=st.cell)
    assert moved.energy - U0 + st.pressure * (st.area - A0) < 0.0


@pytest.mark.parametrize(
    "call",
    [
        dict(n=662, pressure=2.201e-07, law="hertz", box="shear", seed=261),  # the strain saddle above
        dict(n=799, pressure=7.975e-07, law="overlap", box="isotropic", seed=803),  # soak: escapes failed
    ],
)
def test_jam_escapes_the_soaks_saddles(call):
    """Cases of the soak (validation/benchmarks/soak.py) that jam returned as saddles (a strain of the
    shear cell) or refused after three escapes that found no lower step (a harmonic contact opening
    within 1e-5 radii, and a cubic term of the wrong sign): now minima in every variable of the box."""
    call = dict(call)  # the parametrised dict is pytest's
    pk = granresp.jam(call.pop("n"), call.pop("pressure"), **call)
    shear = call["box"] == "shear"
    w_fixed, w_box = _bordered_eigenvalues(pk, pk.metadata["target_pressure"] * pk.pressure_unit, shear)
    assert _negative(w_fixed) == 0 and _negative(w_box) == 0


def test_jam_never_returns_a_saddle(monkeypatch):
    """A balanced saddle whose negative mode cannot be escaped is an error naming it, not a packing."""
    import granresp.jamming.protocol as J

    sq = _square_saddle()
    monkeypatch.setattr(J, "escape_saddle", lambda state: False)
    with pytest.raises(granresp.JammingError, match="saddle of the enthalpy"):
        J._polish(
            _state(sq),
            sq.contact_law,
            sq.reduced_pressure,
            max_steps=10_000,
            progress=None,
            label="",
            protocol={},
            minimizer="lbfgs",
        )


def test_progress_counts_rungs_not_the_step_budget(capsys):
    """The bar's total is the ladder (2 rungs to 1e-4), not the step budget (its postfix redraws at tqdm's rate)."""
    granresp.jam(32, 1e-4, seed=0, progress=True)
    err = capsys.readouterr().err
    assert "0/2 [" in err and "rung" in err
    assert "200000" not in err


def test_a_rung_does_not_depend_on_the_last_bits_of_the_polish():
    """Newton's polish may differ in the last bits between BLAS kernels; the next rung must not.

    One ulp on every centre and on the cell (what another machine's sparse LU leaves) changes
    nothing after the rounding every rung starts from (``snap``): the continuation is the same
    bytes. Without it the first-order trajectory amplifies the ulp into another packing.
    """
    from granresp.jamming.protocol import SNAP_GRID, decompress

    hi = granresp.jam(200, 1e-3, seed=11)
    rng = np.random.default_rng(0)
    x = hi.positions
    nudged = hi.replace(
        positions=x + rng.choice([-1.0, 1.0], x.shape) * np.spacing(np.abs(x)), box=hi.box * (1 + 2**-52)
    )
    # a straddle of a rounding boundary is possible but has probability ~ 400 ulp / grid ~ 1e-7
    assert np.abs(np.round(x / SNAP_GRID) - x / SNAP_GRID).max() < 0.5 - 1e-6
    a = decompress(hi, [1e-4, 1e-5])
    b = decompress(nudged, [1e-4, 1e-5])
    for p, q in zip(a, b):
        assert np.array_equal(p.positions, q.positions) and np.array_equal(p.box, q.box)
    assert not np.array_equal(a[0].positions, hi.positions)


def test_newton_ordered_by_coordinate_dissection_reaches_the_minimum_mmd_reaches(monkeypatch):
    """Large jams order Newton's LU by coordinate nested dissection (not MMD): same minimum, same acceptance."""
    import sys

    newton_mod = sys.modules["granresp.jamming.newton"]
    mmd = granresp.jam(400, 1e-3, seed=3)
    calls = []
    dissect = newton_mod.coordinate_dissection
    monkeypatch.setattr(newton_mod, "coordinate_dissection", lambda *a, **k: calls.append(1) or dissect(*a, **k))
    monkeypatch.setattr(newton_mod, "NEWTON_ND_MIN", 0)
    nd = granresp.jam(400, 1e-3, seed=3)
    assert calls  # the ordering was used
    assert nd.relative_residual <= max(1e-10, 5 * nd.balance_floor)
    assert abs(nd.reduced_pressure / 1e-3 - 1) < 1e-6
    back = ~mmd.rattlers
    assert np.array_equal(back, ~nd.rattlers)
    assert np.abs(mmd.positions - nd.positions)[back].max() < 1e-12


def test_newton_by_amg_cg_reaches_the_minimum_the_sparse_lu_reaches(monkeypatch):
    """Large jams (above NEWTON_DIRECT_MAX unknowns) polish by AMG-preconditioned CG: same minimum, same acceptance."""
    import sys

    newton_mod = sys.modules["granresp.jamming.newton"]
    direct = granresp.jam(400, 1e-3, seed=3)
    monkeypatch.setattr(newton_mod, "NEWTON_DIRECT_MAX", 0)
    amg = granresp.jam(400, 1e-3, seed=3)
    assert amg.relative_residual <= max(1e-10, 5 * amg.balance_floor)
    assert abs(amg.reduced_pressure / 1e-3 - 1) < 1e-6
    back = ~direct.rattlers
    assert np.array_equal(back, ~amg.rattlers)
    assert np.abs(direct.positions - amg.positions)[back].max() < 1e-12

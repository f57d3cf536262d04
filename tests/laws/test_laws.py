"""Every registered contact law against itself and against independent computations.

The formulas of a law are written once (:mod:`granresp.laws.kernels`); what can still be
wrong is the formula itself: ``f = dV/ddelta`` and ``k = df/ddelta`` are checked by
Richardson-extrapolated central differences at random overlaps, for every law in the
registry (a new law is tested by being registered), and the exponential law's energy
against an adaptive quadrature of its force.
"""

import numpy as np
import pytest
from scipy import integrate

import granresp
from granresp import Packing
from granresp.laws import LAWS, PARAMETER_NAMES, Law, law_names, make_law
from granresp.laws.base import OutOfRangeError
from granresp.laws.exponential import X_OVERFLOW

# each law at its defaults and at a second parameter set
CASES = [(name, {}) for name in law_names()] + [
    ("ohern", {"alpha": 2.0}),
    ("overlap", {"alpha": 2.5, "epsilon": 3.0}),
    ("hertz", {"epsilon": 2.0}),
    ("exponential", {"beta": 1.5, "delta_ref": 1e-3}),
    ("exponential", {"beta": 3.0, "delta_ref": 0.05}),
]


def _overlaps(law, rng, m=40):
    """Relative overlaps u = delta / (R_i + R_j) where the law is well inside its range."""
    if law.name == "exponential":
        return law.delta_ref * rng.uniform(0.7, 1.3, m)
    return 10.0 ** rng.uniform(-6, -1, m)


def _richardson(fun, x, h):
    d1 = (fun(x + h) - fun(x - h)) / (2 * h)
    d2 = (fun(x + h / 2) - fun(x - h / 2)) / h
    return (4 * d2 - d1) / 3


@pytest.mark.parametrize("name,params", CASES)
def test_force_is_minus_the_energy_slope_and_stiffness_the_force_slope(name, params):
    law = make_law(name, **params)
    rng = np.random.default_rng(7)
    ri, rj = rng.uniform(0.4, 0.6, 40), rng.uniform(0.4, 0.6, 40)
    delta = _overlaps(law, rng) * (ri + rj)
    f, _, k = law.terms(delta, ri, rj)
    assert np.all(f > 0) and np.all(k > 0)
    # a step that resolves the law's own scale of variation (k/f is 1/length)
    h = 1e-3 * np.minimum(delta, f / k)
    dV = _richardson(lambda d: law.energy(d, ri, rj), delta, h)
    df = _richardson(lambda d: law.force(d, ri, rj), delta, h)
    np.testing.assert_allclose(dV, f, rtol=2e-7)
    np.testing.assert_allclose(df, k, rtol=2e-7)


@pytest.mark.parametrize("name,params", CASES)
def test_zero_out_of_contact_and_at_touching(name, params):
    law = make_law(name, **params)
    f, e, k = law.terms(np.array([-0.1, 0.0]), 0.5, 0.5)
    assert np.all(f == 0) and np.all(e == 0) and np.all(k == 0)


@pytest.mark.parametrize("name,params", CASES)
def test_compiled_minimiser_kernel_agrees_with_the_array_api(name, params):
    """The first-order stages' kernel (pair loop) and the contacts' evaluation, one definition."""
    law = make_law(name, **params)
    rng = np.random.default_rng(3)
    m = 30
    ri, rj = rng.uniform(0.4, 0.6, m), rng.uniform(0.4, 0.6, m)
    u = _overlaps(law, rng, m)
    r = (ri + rj) * (1 - u)
    theta = rng.uniform(0, 2 * np.pi, m)
    # pairs (2k, 2k+1): particle 2k at the origin side, 2k+1 at distance r
    x = np.zeros((2 * m, 2))
    x[1::2] = r[:, None] * np.column_stack([np.cos(theta), np.sin(theta)])
    x += 10.0 * np.arange(2 * m)[:, None] // 2  # pairs far apart in a big cell
    cell = np.eye(2) * 1e4
    pi, pj = np.arange(0, 2 * m, 2), np.arange(1, 2 * m, 2)
    shift = np.zeros((m, 2), np.int64)
    force, energy, W = law.compiled().pair_forces(x, cell, pi, pj, shift, ri, rj, law.constants(ri, rj), law.vector)
    d = x[pj] - x[pi]
    rr = np.sqrt((d**2).sum(1))
    f, e, _ = law.terms(ri + rj - rr, ri, rj)
    np.testing.assert_allclose(force[pj], (f / rr)[:, None] * d, rtol=1e-13)
    np.testing.assert_allclose(energy, e.sum(), rtol=1e-13)


@pytest.mark.parametrize(
    "beta,uref",
    [(1.5, 1e-3), (2.0, 1e-2), (3.0, 0.05), (2.0, 0.3)],
)
def test_exponential_energy_is_the_integral_of_its_force(beta, uref):
    law = make_law("exponential", beta=beta, delta_ref=uref)
    for u in (0.85 * uref, uref, 1.15 * uref):
        # the force decays as exp(-x): below the overlap where x is 60 more than at u it is
        # e^-60 of its value at u, and the integral from 0 to there is smaller still
        lo = (u ** (1.0 - beta) + 60.0) ** (1.0 / (1.0 - beta))
        f = lambda t: float(law.force(t, 0.5, 0.5))  # noqa: E731
        want, err = integrate.quad(f, lo, u, epsrel=1e-13, epsabs=0.0, limit=400)
        assert abs(err) < 1e-12 * want
        assert law.energy(u, 0.5, 0.5) == pytest.approx(want, rel=1e-12)


def test_exponential_refuses_overlaps_it_cannot_represent():
    law = make_law("exponential", beta=2.0, delta_ref=1e-3)
    assert law.u_max == pytest.approx((law.x_ref - X_OVERFLOW) ** -1.0)
    law.force(0.99 * law.u_max, 0.5, 0.5)  # inside: a number
    with pytest.raises(OutOfRangeError, match="u_max"):  # a ValueError
        law.force(1.01 * law.u_max, 0.5, 0.5)


def test_a_jam_that_strays_beyond_the_laws_range_fails_as_a_jam(monkeypatch):
    """Not a bare ValueError out of a jam (an ensemble run would stop on it instead of recording it)."""
    import sys

    from granresp.core.errors import JammingError

    P = sys.modules["granresp.jamming.protocol"]
    law = make_law("exponential", beta=2.0, delta_ref=1e-2)

    def strays(*a, **k):
        law.force(1.01 * law.u_max, 0.5, 0.5)

    monkeypatch.setattr(P, "_polish_in_range", strays)
    with pytest.raises(JammingError, match="could not jam at p = 0.1: the minimisation reached .* u_max"):
        granresp.jam(64, 0.1, law="exponential", beta=2.0, delta_ref=1e-2, seed=0)


def test_exponential_ladder_ends_at_the_law_and_stays_representable():
    for beta in (1.5, 2.0, 3.0):
        law = make_law("exponential", beta=beta, delta_ref=5e-3)
        rungs = law.ladder()
        assert rungs[-1] == law and rungs[0].x_ref <= 100.0
        xs = [q.x_ref for q in rungs]
        assert all(b > a for a, b in zip(xs, xs[1:]))
        assert all(b / a <= 2.0 + 1e-9 for a, b in zip(xs, xs[1:]))


def test_registry_refuses_unknown_laws_and_parameters():
    with pytest.raises(ValueError, match="known laws"):
        make_law("hookean")
    with pytest.raises(ValueError, match="no parameter 'beta'.*alpha, epsilon"):
        make_law("hertz", beta=2.0)
    with pytest.raises(ValueError, match="beta"):
        make_law("exponential", beta=1.0)
    with pytest.raises(ValueError, match="alpha = 2.5 by definition"):
        make_law("hertz", alpha=2.0)
    assert set(PARAMETER_NAMES) >= {"alpha", "epsilon", "beta", "delta_ref"}
    assert all(issubclass(cls, Law) and cls.name == name for name, cls in LAWS.items())


@pytest.mark.parametrize("name,params", CASES)
def test_every_law_round_trips_through_the_packing_file(name, params, tmp_path):
    law = make_law(name, **params)
    rng = np.random.default_rng(0)
    pk = Packing(positions=rng.uniform(0, 4, (9, 2)), radii=np.full(9, 0.5), box=(4.0, 4.0), law=law)
    pk.save(tmp_path / "p.npz")
    back = Packing.load(tmp_path / "p.npz")
    assert back.contact_law == law and back.law == name
    with np.load(tmp_path / "p.npz") as z:
        assert {k for k in z.files} >= set(law.params)  # each parameter under its name


_LOAD = """
import json
import sys
import numpy as np
from granresp.laws import make_law
r = np.full(3, 0.5)
envs = {}
for name in sys.argv[1:]:
    law = make_law(name)
    c = law.constants(r, r)  # returns an array: boxed with its compiled Environment's dtype
    x = np.array([[0.0, 0.0], [0.99, 0.0]])
    force, energy, W = law.compiled().pair_forces(
        x, 4 * np.eye(2), np.array([0]), np.array([1]), np.zeros((1, 2)), r[:1], r[:1], c[:1], law.vector
    )
    f = law.force(1.0 - 0.99, 0.5, 0.5)  # the overlap the kernel forms
    assert force[1, 0] == f and force[0, 0] == -f, (name, force, f)
    k = law.compiled()
    envs[name] = [o.fndesc.env_name for d in (k.constants, k.pair_terms) for o in d.overloads.values()]
print(json.dumps(envs))
"""


def test_kernels_of_laws_compiled_in_different_processes_load_together_from_the_cache(tmp_path):
    """Each law's kernels compiled (and cached) by its own process, then all loaded in a third.

    numba names a compiled closure by its qualified name and a per-process counter, so without the
    law's name in it two laws' kernels from two processes shared symbol names and the second one
    loaded found a freed Environment ("'descr' is NULL"; granresp.laws.kernels._renamed)."""
    import json
    import os
    import subprocess
    import sys

    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba")}
    names = ["hertz", "overlap"]  # the pair that collided (each compile in a fresh process costs ~5 s)
    run = lambda *laws: subprocess.run(  # noqa: E731
        [sys.executable, "-c", _LOAD, *laws], env=env, capture_output=True, text=True, timeout=600
    )
    for name in names:  # each law compiled first, alone, in a fresh process
        r = run(name)
        assert r.returncode == 0, r.stderr[-2000:]
    for order in (names, names[::-1]):  # then both from the cache, in either order
        r = run(*order)
        assert r.returncode == 0, r.stderr[-2000:]
        envs = json.loads(r.stdout)
        owner = {}
        for name, es in envs.items():
            assert es, name
            for e in es:  # no two laws share a compiled Environment
                assert owner.setdefault(e, name) == name, (e, owner[e], name)


def test_the_laws_source_hash_sees_code_not_prose(tmp_path):
    """SOURCE_HASH (in every cache key and numba's) hashes the laws' syntax trees without docstrings:
    a docstring or comment edit keeps it, a changed formula does not."""
    from granresp.laws.kernels import _code_bytes

    base = 'def f(x):\n    """Force."""\n    return 2.0 * x  # linear\n'
    prose = 'def f(x):\n    """Force, in E* <R>.\n\n    More words.\n    """\n    return 2.0 * x  # a spring\n'
    code = 'def f(x):\n    """Force."""\n    return 3.0 * x  # linear\n'
    paths = {}
    for name, text in (("base", base), ("prose", prose), ("code", code)):
        paths[name] = tmp_path / f"{name}.py"
        paths[name].write_text('"""A law."""\n' + text)
    assert _code_bytes(paths["base"]) == _code_bytes(paths["prose"])
    assert _code_bytes(paths["base"]) != _code_bytes(paths["code"])

"""The solver layer: orderings, inertia check, AMG options, convergence errors (fast)."""

import ensembles as E
import numpy as np
import pytest
import scipy.sparse as sp
import scipy.sparse.linalg as spla

import granresp
from granresp.core.errors import ConvergenceError, UnstablePackingError
from granresp.linalg.hessian import dof_index, dynamical_matrix
from granresp.linalg.solvers import (
    AMGSolver,
    DirectSolver,
    _node_graph,
    coordinate_dissection,
    make_solver,
    nested_dissection,
    unstressed_part,
)
from granresp.linalg.system import _translations


@pytest.fixture(scope="module")
def matrices(seed_set):
    pk = granresp.jam(128, 1e-3, law="hertz", seed=E.seeds([5], seed_set)[0])
    free = ~np.asarray(pk.rattlers)
    dof = dof_index(free)
    H = dynamical_matrix(pk.backbone, dof, prestress=True)
    H0 = dynamical_matrix(pk.backbone, dof, prestress=False)
    keep = np.ones(H.shape[0], bool)
    keep[:2] = False
    B = _translations(int(free.sum()))[keep]
    rhs = np.random.default_rng(0).standard_normal((int(keep.sum()), 3))
    return dict(H=H, H0=H0, Hk=H[keep][:, keep].tocsr(), H0k=H0[keep][:, keep].tocsr(), B=B, rhs=rhs)


def _have_pymetis():
    try:
        import pymetis  # noqa: F401
    except ImportError:
        return False
    return True


@pytest.mark.parametrize(
    "ordering",
    [
        "auto",
        "mmd",
        "levelset",
        pytest.param("metis", marks=pytest.mark.skipif(not _have_pymetis(), reason="pymetis not installed")),
    ],
)
def test_direct_orderings_agree(matrices, ordering):
    A, b = matrices["Hk"], matrices["rhs"]
    ref = np.linalg.solve(A.toarray(), b)
    s = DirectSolver(A, ordering=ordering)
    x, info = s.solve(b, tol=1e-12)
    assert info.converged and info.method == "direct" and info.iterations == 0
    assert np.abs(x - ref).max() <= 1e-9 * np.abs(ref).max()


@pytest.fixture(scope="module")
def packing_1000(seed_set):
    pk = granresp.jam(1000, 1e-3, seed=E.seeds([2], seed_set)[0])
    free = ~np.asarray(pk.rattlers)
    H = dynamical_matrix(pk.backbone, dof_index(free)).tocsr()
    return pk, free, H


def _fill(A, spec):
    return spla.splu(sp.csc_matrix(A), permc_spec=spec, diag_pivot_thresh=0.0, options=dict(SymmetricMode=True)).L.nnz


def test_coordinate_dissection_is_a_fill_reducing_permutation(packing_1000):
    """A permutation of the particles whose LU fill is nested-dissection-like.

    Six seeds (N = 1000, p = 1e-3): fill 1.60-1.70x SuperLU's MMD and 0.21-0.25x that of a random order
    (validation/benchmarks/RESULTS.md, 'Newton at N = 1e5: the ordering of the LU'); the bounds leave room.
    """
    pk, free, H = packing_1000
    pos = np.asarray(pk.positions)[free] % np.asarray(pk.box)
    order = coordinate_dissection(pos, _node_graph(H, 2))
    assert np.array_equal(np.sort(order), np.arange(H.shape[0] // 2))
    perm = (2 * order[:, None] + np.arange(2)).ravel()
    rand = np.random.default_rng(0).permutation(len(order))
    rperm = (2 * rand[:, None] + np.arange(2)).ravel()
    f_nd = _fill(H[perm][:, perm], "NATURAL")
    assert f_nd < 0.4 * _fill(H[rperm][:, rperm], "NATURAL")
    assert f_nd < 2.5 * _fill(H, "MMD_AT_PLUS_A")
    with pytest.raises(ValueError, match="positions must have shape"):
        coordinate_dissection(pos[:-1], _node_graph(H, 2))


def test_direct_solver_takes_a_given_ordering(packing_1000):
    """A permutation handed to DirectSolver: same solution and inertia as MMD; a non-permutation is refused."""
    pk, free, H = packing_1000
    keep = np.ones(H.shape[0], bool)
    keep[:2] = False  # pin one particle (the translations)
    A = H[keep][:, keep].tocsr()
    perm = np.random.default_rng(1).permutation(A.shape[0])
    b = np.random.default_rng(2).standard_normal(A.shape[0])
    given, mmd = DirectSolver(A, ordering=perm), DirectSolver(A, ordering="mmd")
    assert given.ordering == "given" and given.n_negative == mmd.n_negative == 0
    x, _ = given.solve(b, tol=1e-12)
    y, _ = mmd.solve(b, tol=1e-12)
    assert np.abs(x - y).max() <= 1e-9 * np.abs(y).max()
    bad = perm.copy()
    bad[0] = bad[1]
    with pytest.raises(ValueError, match="permutation"):
        DirectSolver(A, ordering=bad)


def test_nested_dissection_is_a_block_permutation(matrices):
    perm = nested_dissection(matrices["Hk"], method="levelset")
    n = matrices["Hk"].shape[0]
    assert np.array_equal(np.sort(perm), np.arange(n))
    assert np.all(perm[0::2] % 2 == 0) and np.all(perm[1::2] == perm[0::2] + 1)


@pytest.mark.parametrize("ordering", ["mmd", "levelset"])
def test_direct_detects_indefinite(matrices, ordering):
    A = matrices["Hk"] - 2 * sp.eye(matrices["Hk"].shape[0]) * float(
        np.sort(np.linalg.eigvalsh(matrices["Hk"].toarray()))[0]
    )
    with pytest.raises(UnstablePackingError, match="negative"):
        DirectSolver(A.tocsr(), ordering=ordering)


def test_unstressed_part_recovers_spring_network(matrices):
    H, H0 = matrices["H"], matrices["H0"]
    assert abs(unstressed_part(H) - H0).max() <= 1e-12 * abs(H0).max()


@pytest.mark.parametrize(
    "opts", [{}, {"precond_matrix": "unstressed"}, {"deflate": 4}, {"blocksize": 2}, {"smooth": "jacobi"}]
)
def test_amg_variants_agree_with_direct(matrices, opts):
    A, b, B = matrices["Hk"], matrices["rhs"], matrices["B"]
    ref, _ = DirectSolver(A).solve(b)
    x, info = AMGSolver(A, B, max_coarse=20, **opts).solve(b, tol=1e-10)
    assert info.converged and info.method.startswith("amg-cg") and info.iterations > 0
    assert np.abs(x - ref).max() <= 1e-6 * np.abs(ref).max()


def test_amg_extra_candidates(matrices):
    A, b, B = matrices["Hk"], matrices["rhs"][:, 0], matrices["B"]
    rng = np.random.default_rng(1)
    s = AMGSolver(A, B, max_coarse=20, extra_candidates=rng.standard_normal(A.shape[0]))
    assert s.ml.levels[0].B.shape[1] == 3
    x, info = s.solve(b, tol=1e-9)
    assert info.converged


def test_amg_precond_matrix_given(matrices):
    A, b, B = matrices["Hk"], matrices["rhs"][:, 0], matrices["B"]
    x, info = AMGSolver(A, B, precond_matrix=matrices["H0k"], max_coarse=20).solve(b, tol=1e-9)
    assert info.converged and info.method.endswith("-precond")
    with pytest.raises(ValueError, match="shape"):
        AMGSolver(A, B, precond_matrix=matrices["H0"])
    with pytest.raises(ValueError, match="unstressed"):
        AMGSolver(A, B, precond_matrix="stressed")


def test_amg_missed_tolerance_raises_with_history(matrices):
    A, b, B = matrices["Hk"], matrices["rhs"][:, 0], matrices["B"]
    s = AMGSolver(A, B, maxiter=3, max_coarse=20)
    with pytest.raises(ConvergenceError) as exc:
        s.solve(b, tol=1e-12)
    assert len(exc.value.history) >= 2 and exc.value.info.converged is False
    x, info = s.solve(b, tol=1e-12, raise_on_fail=False)
    assert not info.converged and info.residual > 1e-12


def test_amg_restarts_while_the_true_residual_misses_tol(matrices, monkeypatch):
    """A Krylov result whose true residual misses tol (recursive-residual drift, simulated here by
    spoiling the first result) is improved by restarting from it, not reported as a failure."""
    A, b, B = matrices["Hk"], matrices["rhs"][:, 0], matrices["B"]
    s = AMGSolver(A, B, max_coarse=20)
    exact, _ = s.solve(b, tol=1e-12)
    calls = []
    orig = s._krylov

    def drifting(b_, tol, x0, res):
        x = orig(b_, tol, x0, res)
        calls.append(x0 is None)
        return x + 1e-9 * np.abs(x).max() if len(calls) == 1 else x

    monkeypatch.setattr(s, "_krylov", drifting)
    x, info = s.solve(b, tol=1e-12)
    assert info.converged and info.residual <= 1e-12 and calls == [True, False]
    assert np.abs(x - exact).max() <= 1e-6 * np.abs(exact).max()


def test_make_solver_auto_and_bad_input(matrices):
    assert isinstance(make_solver(matrices["Hk"], "auto", B=matrices["B"]), DirectSolver)
    with pytest.raises(ValueError, match="solver must be"):
        make_solver(matrices["Hk"], "cholesky")
    with pytest.raises(ValueError, match="ordering"):
        DirectSolver(matrices["Hk"], ordering="amd")

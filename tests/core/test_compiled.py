"""The compiled pair kernels against their numpy references, and their machine independence.

The cell list must return the KD-tree search's pairs in its order (so every
downstream sum is unchanged); forces, energy and virial must agree with the
numpy evaluation to round-off for every law and for sheared cells; the L-BFGS
recursion with numpy's. The jam itself must give the same bytes at 1 and 2
threads and under numba's generic CPU target (no vector-width or FMA
dependence).
"""

import hashlib
import os
import subprocess
import sys

import numpy as np
import pytest

import granresp
from granresp.core import compiled
from granresp.core.cell import neighbour_pairs
from granresp.jamming.state import EnthalpyState, VerletList
from granresp.laws import make_law

CELLS = {
    "square": np.diag([30.0, 30.0]),
    "rectangle": np.diag([24.0, 41.0]),
    "sheared": np.array([[30.0, 11.0], [0.0, 27.0]]),
    "sheared_negative": np.array([[28.0, -13.0], [0.0, 25.0]]),
}


@pytest.mark.parametrize("name", sorted(CELLS))
def test_cell_list_returns_the_kd_tree_pairs_in_order(name):
    cell = CELLS[name]
    rng = np.random.default_rng(3)
    x = rng.uniform(-40.0, 70.0, (1500, 2))  # images far outside the cell too
    for cutoff in (1.0, 2.3, 5.0):
        ref = neighbour_pairs(x, cell, cutoff, compiled=False)
        got = compiled.cell_list_pairs(x, cell, cutoff)
        assert got is not None
        assert len(ref[0]) > 100
        for a, b in zip(ref, got):
            np.testing.assert_array_equal(a, b)


def test_cell_list_declines_cells_too_small_for_three_bins():
    x = np.random.default_rng(0).uniform(0, 5, (20, 2))
    assert compiled.cell_list_pairs(x, np.diag([5.0, 5.0]), 2.0) is None
    # the public search still answers, by the KD-tree
    i, j, s = neighbour_pairs(x, np.diag([5.0, 5.0]), 2.0)
    ref = neighbour_pairs(x, np.diag([5.0, 5.0]), 2.0, compiled=False)
    assert all(np.array_equal(a, b) for a, b in zip((i, j, s), ref))


@pytest.mark.parametrize("law", ["hertz", "ohern", "overlap"])
@pytest.mark.parametrize("name", ["square", "sheared"])
def test_compiled_forces_agree_with_numpy_to_round_off(law, name):
    pk = granresp.jam(300, 1e-2, seed=4, law=law)
    cell0 = CELLS[name] / 30.0
    # map the packing onto the other cell shape and squeeze it a little: overlaps of every size
    x = pk.positions @ (0.99 * cell0).T  # the same fractional coordinates in the cell 0.99 L cell0
    state = EnthalpyState(
        x=x, scale=0.99 * pk.cell[0, 0], cell0=cell0, radii=pk.radii, law=make_law(law), pressure=1.0, shear=True
    )
    nl = VerletList(state, 0.3)
    f1, e1, w1 = nl.evaluate(state)
    f2, e2, w2 = nl.evaluate_reference(state)
    fscale = np.abs(f2).max()
    assert fscale > 0 and e2 > 0
    np.testing.assert_allclose(f1, f2, rtol=0, atol=1e-13 * fscale)  # measured: <= 2.3e-15
    assert abs(e1 - e2) <= 1e-13 * e2
    np.testing.assert_allclose(w1, w2, rtol=0, atol=1e-13 * np.abs(w2).max())


def test_lbfgs_recursion_and_dot_agree_with_numpy():
    rng = np.random.default_rng(0)
    n, m = 2001, 8
    S = rng.normal(size=(m, n))
    Y = S + 0.1 * rng.normal(size=(m, n))
    rho = 1.0 / np.einsum("ij,ij->i", S, Y)
    g = rng.normal(size=n)
    diag = rng.uniform(0.5, 2.0, n)
    assert abs(compiled.dot(S[0], Y[1]) - float(np.sum(S[0] * Y[1]))) <= 1e-12 * np.abs(S[0] * Y[1]).sum()
    for count, head in [(0, -1), (1, 0), (3, 2), (8, 5)]:
        q = g.copy()
        alpha = np.zeros(m)
        for t in range(count):
            k = (head - t) % m
            alpha[k] = rho[k] * S[k] @ q
            q -= alpha[k] * Y[k]
        q *= 0.7 * diag
        for t in range(count - 1, -1, -1):
            k = (head - t) % m
            q += (alpha[k] - rho[k] * Y[k] @ q) * S[k]
        got = compiled.lbfgs_direction(g, S, Y, rho, head, count, 0.7, diag)
        np.testing.assert_allclose(got, -q, rtol=0, atol=1e-13 * np.abs(q).max())


_SCRIPT = """
import hashlib, granresp
pk = granresp.jam(200, 1e-4, seed=7)
sh = granresp.jam(64, 1e-3, seed=2, box="shear", law="ohern")
h = hashlib.sha256(pk.positions.tobytes() + pk.cell.tobytes() + sh.positions.tobytes() + sh.cell.tobytes())
print(h.hexdigest())
"""


def _digest(env_extra):
    env = dict(os.environ)
    env.update(env_extra)
    out = subprocess.run([sys.executable, "-c", _SCRIPT], env=env, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr
    return out.stdout.strip().splitlines()[-1]


def test_jam_gives_the_same_bytes_at_one_and_two_threads_and_on_numbas_generic_cpu(tmp_path):
    pk = granresp.jam(200, 1e-4, seed=7)
    sh = granresp.jam(64, 1e-3, seed=2, box="shear", law="ohern")
    here = hashlib.sha256(pk.positions.tobytes() + pk.cell.tobytes() + sh.positions.tobytes() + sh.cell.tobytes())
    threads = {k: "1" for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")}
    assert _digest(threads) == here.hexdigest()
    threads2 = {k: "2" for k in threads}
    assert _digest(threads2) == here.hexdigest()
    # kernels compiled afresh for a CPU without AVX or FMA (its own numba cache)
    generic = {"NUMBA_CPU_NAME": "generic", "NUMBA_CACHE_DIR": str(tmp_path / "numba-generic")}
    assert _digest(generic) == here.hexdigest()

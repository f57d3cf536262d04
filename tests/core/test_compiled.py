"""The compiled pair kernels against their numpy references, and their machine independence.

The cell list must return the KD-tree search's pairs in its order (so every
downstream sum is unchanged); forces, energy and virial must agree with the
numpy evaluation to round-off for every law and for sheared cells; the L-BFGS
recursion with numpy's; the threaded kernels the serial ones' bits. The jam
itself must give the same bytes at 1 and 2 threads (BLAS's and numba's), threaded
or serial, and under numba's generic CPU target (no vector-width or FMA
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
from granresp.jamming import compiled_lbfgs as ck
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


def test_lbfgs_recursion_and_dot_agree_with_numpy_threaded_or_not_bit_for_bit():
    rng = np.random.default_rng(0)
    n, m = 5001, 8  # several blocks, the last one partial
    S = rng.normal(size=(m, n))
    Y = S + 0.1 * rng.normal(size=(m, n))
    rho = 1.0 / np.einsum("ij,ij->i", S, Y)
    g = rng.normal(size=n)
    part = np.empty(n // 1024 + 2)
    for threaded in (False, True):
        got = ck.dot(S[0], Y[1], part, threaded)
        assert abs(got - float(np.sum(S[0] * Y[1]))) <= 1e-12 * np.abs(S[0] * Y[1]).sum()
        assert got == ck.dot(S[0], Y[1], part, not threaded)
    assert compiled.dot(S[0], Y[1]) == pytest.approx(float(np.sum(S[0] * Y[1])), rel=1e-12)
    for count, head in [(1, 0), (3, 2), (8, 5)]:
        q = g.copy()
        alpha = np.zeros(m)
        for t in range(count):
            k = (head - t) % m
            alpha[k] = rho[k] * S[k] @ q
            q -= alpha[k] * Y[k]
        q *= 0.7
        for t in range(count - 1, -1, -1):
            k = (head - t) % m
            q += (alpha[k] - rho[k] * Y[k] @ q) * S[k]
        out = {}
        for threaded in (False, True):
            out[threaded] = np.empty(n)
            ck.direction(g, S, Y, rho, head, count, 0.7, out[threaded], part, threaded)
        np.testing.assert_allclose(out[False], -q, rtol=0, atol=1e-13 * np.abs(q).max())
        assert out[False].tobytes() == out[True].tobytes()


def test_pair_terms_threaded_or_not_and_gather_or_scatter_give_the_same_bits():
    rng = np.random.default_rng(3)
    n = 3000
    cell = np.array([[60.0, 7.0], [0.0, 55.0]])
    x = rng.uniform(0, 1, (n, 2)) @ cell.T
    radii = rng.uniform(0.5, 0.7, n)
    law = make_law("hertz")
    kern = law.compiled()
    i, j, shift = compiled.cell_list_pairs(x, cell, 2 * radii.max() + 0.2, radii, 0.2)
    ri, rj = radii[i], radii[j]
    c = law.constants(ri, rj)
    params = np.array(law.vector)
    m = len(i)
    res = {}
    for threaded in (False, True):
        fx, fy, dx, dy, en = (np.empty(m) for _ in range(5))
        part = np.empty((m // 1024 + 2, 4))
        sums = kern.pair_terms(x, cell, i, j, shift, ri, rj, c, params, fx, fy, dx, dy, en, part, threaded)
        res[threaded] = (np.array(sums).tobytes(), fx.tobytes(), fy.tobytes())
        assert np.count_nonzero(fx) > 0.2 * m  # a dense enough sample: many overlaps
    assert res[False] == res[True]
    fx = np.frombuffer(res[False][1])
    fy = np.frombuffer(res[False][2])
    ptr, inc = ck._incidence_py(i, j, n)
    force = np.empty((n, 2))
    part = np.empty(n // 1024 + 2)
    for threaded in (False, True):
        fmax2 = ck.gather(ptr, inc, fx, fy, force, part, threaded)
        ref, _, _ = kern.pair_forces(x, cell, i, j, shift, ri, rj, c, law.vector)  # the serial scatter
        assert force.tobytes() == ref.tobytes()
        assert fmax2 == float(np.max(np.einsum("ij,ij->i", ref, ref)))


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


_SMALL = """
import hashlib, os, granresp
from granresp.jamming import compiled_lbfgs as ck
# the threaded kernels at small N
ck.PARALLEL_MIN = int(os.environ.get("TEST_PARALLEL_MIN", ck.PARALLEL_MIN))
ck.VECTOR_PARALLEL_MIN = int(os.environ.get("TEST_PARALLEL_MIN", ck.VECTOR_PARALLEL_MIN))
pk = granresp.jam(48, 1e-3, seed=3)
sh = granresp.jam(32, 1e-3, seed=2, box="shear", law="ohern")
h = hashlib.sha256(pk.positions.tobytes() + pk.cell.tobytes() + sh.positions.tobytes() + sh.cell.tobytes())
print(h.hexdigest())
"""


def test_threaded_minimiser_gives_the_serial_bytes_at_one_and_two_threads():
    """The threaded kernels (numba's threads, forced at small N) give the serial kernels' bytes.

    Small jams: threads that start a block loop every few microseconds wait on each other when the
    other core is busy (another test), which at this N costs ~100x; ``OMP_WAIT_POLICY=PASSIVE`` (the
    threads sleep instead of spinning) keeps that bounded and changes no result."""

    def digest(extra):
        env = dict(os.environ, OMP_WAIT_POLICY="PASSIVE", **extra)
        out = subprocess.run([sys.executable, "-c", _SMALL], env=env, capture_output=True, text=True, timeout=600)
        assert out.returncode == 0, out.stderr
        return out.stdout.strip().splitlines()[-1]

    serial = digest({})
    for n in ("1", "2"):
        assert digest({"TEST_PARALLEL_MIN": "0", "NUMBA_NUM_THREADS": n}) == serial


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

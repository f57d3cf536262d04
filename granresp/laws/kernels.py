"""Compiled kernels built from a law's one scalar definition.

A law module (:mod:`granresp.laws.hertz`, ...) writes its formulas once, as two
scalar functions decorated with :func:`numba.extending.register_jitable` (so they
are plain Python *and* callable from compiled code)::

    pair_constant(ri, rj, params) -> c          per pair, once per neighbour-list build
    pair(delta, c, params) -> (f, e, k)         force -V'(r) (> 0 repulsive), energy, stiffness V''(r)

and ``pair(0, c, params)`` must be ``(0, 0, 0)``: the kernels clip overlaps at zero
instead of branching, so that LLVM vectorises the pair loop.

(``delta = R_i + R_j - r > 0``; ``params`` the law's float64 parameter vector in
the order of its :attr:`~granresp.laws.base.Law.parameters`). :func:`compile_law`
lifts them to the kernels every other layer uses — the first-order minimisers'
net forces, energy and stress (:func:`pair_forces`) and the array evaluation
behind :meth:`Law.force` / ``.stiffness`` / ``.energy`` — so no formula is written
twice (the numpy reference of the minimisers, ``VerletList.evaluate_reference``,
calls the array evaluation of the same definition).

Caching. Each kernel is a closure over the law's functions, compiled with
``cache=True``. numba keys a cached closure on its bytecode and the pickle of
its closure variables; a ``register_jitable`` function pickles by name, so the
key also holds the hash of the source of every module in this folder
(:data:`SOURCE_HASH`): editing a law's formulas (or this file) recompiles, and
nothing stale is ever loaded. Every kernel is serial, in a fixed order, without
``fastmath`` (:mod:`granresp.core.compiled`): the same bits on every machine.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

import numba
import numpy as np

__all__ = ["SOURCE_HASH", "CompiledLaw", "compile_law"]

#: hash of the sources of this folder (the laws, their numerics, these kernels): part of every cache key
SOURCE_HASH = hashlib.sha256(b"".join(p.read_bytes() for p in sorted(Path(__file__).parent.glob("*.py")))).hexdigest()

_jit = numba.njit(cache=True, nogil=True)
# numpy's error model: division by zero gives inf instead of raising, which keeps loops free of checks
_jit_numpy_errors = numba.njit(cache=True, nogil=True, error_model="numpy")


class CompiledLaw:
    """The kernels of one law (attributes are compiled functions; see :func:`compile_law`)."""

    def __init__(self, constants, evaluate, pair_forces):
        self.constants = constants
        self.evaluate = evaluate
        self.pair_forces = pair_forces


def _renamed(fn, tag: str):
    """``fn`` with ``tag`` appended to its name: numba names a compiled function's symbols (and its
    Environment, which holds the dtype a returned array is boxed with) by qualified name and a
    per-process counter, so two laws' closures compiled in different processes can share a symbol
    name — a process that then loads both from the cache resolves one to the other's freed
    Environment ("In 'NRT_adapt_ndarray_to_python', 'descr' is NULL", measured: the overlap law's
    ``constants`` after Hertz's). The law's name in every qualified name keeps them apart."""
    tag = "".join(ch if ch.isalnum() else "_" for ch in tag)
    fn.__name__ = f"{fn.__name__}_{tag}"
    fn.__qualname__ = f"{fn.__qualname__}_{tag}"
    return fn


def compile_law(pair, pair_constant, name: str) -> CompiledLaw:
    """Kernels of the law whose scalar formulas are ``pair`` and ``pair_constant`` (module docstring).

    Returns
    -------
    CompiledLaw
        ``constants(ri, rj, params) -> c (m,)``; ``evaluate(delta, c, params, f, e, k)`` fills
        the three (m,) arrays (zero where ``delta <= 0``); ``pair_forces(x, cell, pi, pj, shift,
        ri, rj, c, params) -> (force (N, 2), energy, W (2, 2))`` over the overlapping candidate
        pairs (``W = sum f r n n``; the force on ``j`` is ``+f n``, branch vectors
        ``(x_j - cell S) - x_i`` as :func:`granresp.core.cell.pair_vectors`). ``name``: the
        law's, in every kernel's name (:func:`_renamed`).
    """
    version = SOURCE_HASH

    def jit(fn):
        return _jit(_renamed(fn, name))

    def jit_numpy_errors(fn):
        return _jit_numpy_errors(_renamed(fn, name))

    @jit
    def constants(ri, rj, params):
        version  # noqa: B018 - the sources' hash, in the cache key (module docstring)
        out = np.empty(ri.shape[0])
        for k in range(ri.shape[0]):
            out[k] = pair_constant(ri[k], rj[k], params)
        return out

    @jit_numpy_errors
    def evaluate(delta, c, params, f, e, k):
        version  # noqa: B018
        for m in range(delta.shape[0]):
            f[m], e[m], k[m] = pair(max(delta[m], 0.0), c[m], params)

    @jit_numpy_errors
    def _terms(x, cell, pi, pj, shift, ri, rj, c, params, fx, fy, en):
        # per pair: the force on j and the energy; no scatter, so LLVM may vectorise it
        # (sqrt and / are correctly rounded in every vector width: the bits do not change)
        version  # noqa: B018
        c00, c01, c10, c11 = cell[0, 0], cell[0, 1], cell[1, 0], cell[1, 1]
        for k in range(pi.shape[0]):
            i = pi[k]
            j = pj[k]
            s0 = shift[k, 0]
            s1 = shift[k, 1]
            d0 = (x[j, 0] - (s0 * c00 + s1 * c01)) - x[i, 0]
            d1 = (x[j, 1] - (s0 * c10 + s1 * c11)) - x[i, 1]
            r = np.sqrt(d0 * d0 + d1 * d1)
            # no branch (pair(0) is zero by contract): LLVM vectorises the loop
            f, e, _ = pair(max(ri[k] + rj[k] - r, 0.0), c[k], params)
            g = f / r
            fx[k] = g * d0
            fy[k] = g * d1
            en[k] = e

    @jit
    def pair_forces(x, cell, pi, pj, shift, ri, rj, c, params):
        version  # noqa: B018
        n = x.shape[0]
        m = pi.shape[0]
        fx = np.empty(m)
        fy = np.empty(m)
        en = np.empty(m)
        _terms(x, cell, pi, pj, shift, ri, rj, c, params, fx, fy, en)
        force = np.zeros((n, 2))
        energy = 0.0
        w00 = 0.0
        w01 = 0.0
        w11 = 0.0
        c00, c01, c10, c11 = cell[0, 0], cell[0, 1], cell[1, 0], cell[1, 1]
        for k in range(m):
            i = pi[k]
            j = pj[k]
            f0 = fx[k]
            f1 = fy[k]
            force[j, 0] += f0
            force[j, 1] += f1
            force[i, 0] -= f0
            force[i, 1] -= f1
            energy += en[k]
            s0 = shift[k, 0]
            s1 = shift[k, 1]
            d0 = (x[j, 0] - (s0 * c00 + s1 * c01)) - x[i, 0]
            d1 = (x[j, 1] - (s0 * c10 + s1 * c11)) - x[i, 1]
            w00 += f0 * d0
            w01 += 0.5 * (f0 * d1 + f1 * d0)
            w11 += f1 * d1
        W = np.empty((2, 2))
        W[0, 0] = w00
        W[0, 1] = w01
        W[1, 0] = w01
        W[1, 1] = w11
        return force, energy, W

    return CompiledLaw(constants, evaluate, pair_forces)

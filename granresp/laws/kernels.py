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
key also holds the hash of the code of every module in this folder
(:data:`SOURCE_HASH`, their syntax trees without docstrings): editing a law's formulas (or this
file) recompiles, and nothing stale is ever loaded; editing its prose changes no key. A kernel
shared by every law (the minimiser,
:func:`_pair_forces`) calls a law's ``pair_terms`` and ``constants`` as first-class
functions (numba's ``types.FunctionType``, by :data:`PAIR_TERMS_SIGNATURE` and
:data:`CONSTANTS_SIGNATURE`): compiled once for all laws, and cached — a closure
over a dispatcher, or a dispatcher passed as an ordinary argument, would be compiled
again in every process (a dispatcher pickles, and is typed, with a per-process id).

Determinism. Every kernel runs in a fixed order without ``fastmath``
(:mod:`granresp.core.compiled`). The pair terms (:func:`compile_law`'s
``pair_terms``) run over fixed blocks of :data:`BLOCK` pairs, on numba's threads when
asked (``threaded``), each block's sums in pair order, then the blocks' in block
order: the same bits on every machine and at every thread count.
"""

from __future__ import annotations

import ast
import hashlib
from pathlib import Path

import numba
import numpy as np
from numba import prange, types
from numba.extending import register_jitable
from numba.np.ufunc.parallel import _launch_threads

__all__ = [
    "SOURCE_HASH",
    "BLOCK",
    "PAIR_TERMS_SIGNATURE",
    "CONSTANTS_SIGNATURE",
    "CompiledLaw",
    "compile_law",
    "scatter",
]


def _code_bytes(path: Path) -> bytes:
    """A module's syntax tree without its docstrings (comments are not in it): its code, not its prose."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for n in ast.walk(tree):
        body = getattr(n, "body", None)
        if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body:
            if isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                if isinstance(body[0].value.value, str):
                    n.body = body[1:] or [ast.Pass()]
    return ast.dump(tree, include_attributes=False).encode()


#: hash of the code of this folder (the laws, their numerics, these kernels; docstrings and comments
#: left out, as :mod:`granresp.workflow.fingerprint` leaves them): part of every cache key
SOURCE_HASH = hashlib.sha256(b"".join(_code_bytes(p) for p in sorted(Path(__file__).parent.glob("*.py")))).hexdigest()

#: pairs (or particles, degrees of freedom) per block of a blocked loop and its sums
BLOCK = 1024

_F8, _A1, _A2 = types.float64, types.float64[::1], types.float64[:, ::1]
_I1, _I2 = types.int64[::1], types.int64[:, ::1]
#: ``pair_terms(x, cell, pi, pj, shift, ri, rj, c, params, fx, fy, dx, dy, en, part, threaded)``: the
#: signature other kernels call it by, as a first-class function (the same for every law)
PAIR_TERMS_SIGNATURE = types.UniTuple(_F8, 4)(
    _A2, _A2, _I1, _I1, _I2, _A1, _A1, _A1, _A1, _A1, _A1, _A1, _A1, _A1, _A2, types.boolean
)
#: ``constants(ri, rj, params) -> c``
CONSTANTS_SIGNATURE = _A1(_A1, _A1, _A1)

_jit = numba.njit(cache=True, nogil=True)
# numpy's error model: division by zero gives inf instead of raising, which keeps loops free of checks
_jit_numpy_errors = numba.njit(cache=True, nogil=True, error_model="numpy")


class CompiledLaw:
    """The kernels of one law (attributes are compiled functions; see :func:`compile_law`)."""

    def __init__(self, constants, evaluate, pair_terms, pair_forces):
        self.constants = constants
        self.evaluate = evaluate
        self.pair_terms = pair_terms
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


@register_jitable
def scatter(pi, pj, fx, fy, force):
    """Net forces ``force`` (N, 2) from the pairs' forces on ``j`` (fx, fy), pair by pair: each
    particle's sum in increasing pair order (as the threaded gather of
    :mod:`granresp.jamming.compiled_lbfgs`: the same operations in the same order, the same bits);
    returns ``max |F|^2``."""
    for p in range(force.shape[0]):
        force[p, 0] = 0.0
        force[p, 1] = 0.0
    for k in range(pi.shape[0]):
        i = pi[k]
        j = pj[k]
        force[j, 0] += fx[k]
        force[j, 1] += fy[k]
        force[i, 0] -= fx[k]
        force[i, 1] -= fy[k]
    mx = 0.0
    for p in range(force.shape[0]):
        v = force[p, 0] * force[p, 0] + force[p, 1] * force[p, 1]
        if v > mx:
            mx = v
    return mx


def _pair_forces_py(pair_terms, x, cell, pi, pj, shift, ri, rj, c, params):
    """Net forces (N, 2), energy and ``W`` (2, 2) of the candidate pairs, by the law's ``pair_terms``;
    each particle's forces summed in pair order (as the minimiser's gather: the same bits)."""
    n = x.shape[0]
    m = pi.shape[0]
    fx = np.empty(m)
    fy = np.empty(m)
    dx = np.empty(m)
    dy = np.empty(m)
    en = np.empty(m)
    part = np.empty(((m + 1023) // 1024, 4))
    energy, w00, w01, w11 = pair_terms(x, cell, pi, pj, shift, ri, rj, c, params, fx, fy, dx, dy, en, part, False)
    force = np.empty((n, 2))
    scatter(pi, pj, fx, fy, force)
    W = np.empty((2, 2))
    W[0, 0] = w00
    W[0, 1] = w01
    W[1, 0] = w01
    W[1, 1] = w11
    return force, energy, W


_PAIR_FORCES_SIGNATURE = types.Tuple((_A2, _F8, _A2))(
    types.FunctionType(PAIR_TERMS_SIGNATURE), _A2, _A2, _I1, _I1, _I2, _A1, _A1, _A1, _A1
)
_PAIR_FORCES = []


def _pair_forces(*args):
    """:func:`_pair_forces_py`, compiled (or loaded from the cache) on first use."""
    if not _PAIR_FORCES:
        _launch_threads()  # before the cache loads code naming its symbols (as the minimiser's)
        _PAIR_FORCES.append(numba.njit(_PAIR_FORCES_SIGNATURE, cache=True, nogil=True)(_pair_forces_py))
    return _PAIR_FORCES[0](*args)


def compile_law(pair, pair_constant, name: str) -> CompiledLaw:
    """Kernels of the law whose scalar formulas are ``pair`` and ``pair_constant`` (module docstring).

    Parameters
    ----------
    pair, pair_constant : register_jitable functions
        The law's scalar definition.
    name : str
        The law's, in every kernel's name (:func:`_renamed`).

    Returns
    -------
    CompiledLaw
        ``constants(ri, rj, params) -> c (m,)``; ``evaluate(delta, c, params, f, e, k)`` fills
        the three (m,) arrays (zero where ``delta <= 0``); ``pair_terms(x, cell, pi, pj, shift, ri,
        rj, c, params, fx, fy, dx, dy, en, part, threaded) -> (energy, W00, W01, W11)`` fills, per
        candidate pair, the force on ``j`` (``+f n``; zero where they do not overlap), its branch
        vector ``(x_j - cell S) - x_i`` (dx, dy; as :func:`granresp.core.cell.pair_vectors`) and its
        energy (en), and sums energy
        and ``W = sum f r n n`` by blocks (``part`` (>= blocks, 4) scratch; ``threaded``: over
        numba's threads; the same bits either way); ``pair_forces(x, cell, pi,
        pj, shift, ri, rj, c, params) -> (force (N, 2), energy, W (2, 2))``, the net forces summed
        in pair order.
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

    def block(x, cell, pi, pj, shift, ri, rj, c, params, fx, fy, dx, dy, en, blk, part):
        lo = blk * 1024
        hi = min(lo + 1024, pi.shape[0])
        # slices indexed from 0: numba's wraparound test drops out of the loop (measured 2x)
        pi, pj, shift, ri, rj, c = pi[lo:hi], pj[lo:hi], shift[lo:hi], ri[lo:hi], rj[lo:hi], c[lo:hi]
        fx, fy, dx, dy, en = fx[lo:hi], fy[lo:hi], dx[lo:hi], dy[lo:hi], en[lo:hi]
        c00, c01, c10, c11 = cell[0, 0], cell[0, 1], cell[1, 0], cell[1, 1]
        for k in range(hi - lo):  # no branch (pair(0) is zero by contract), no sum: LLVM vectorises it
            i = pi[k]
            j = pj[k]
            s0 = shift[k, 0]
            s1 = shift[k, 1]
            d0 = (x[j, 0] - (s0 * c00 + s1 * c01)) - x[i, 0]
            d1 = (x[j, 1] - (s0 * c10 + s1 * c11)) - x[i, 1]
            r = np.sqrt(d0 * d0 + d1 * d1)
            f, e, _ = pair(max(ri[k] + rj[k] - r, 0.0), c[k], params)
            g = f / r
            fx[k] = g * d0
            fy[k] = g * d1
            dx[k] = d0
            dy[k] = d1
            en[k] = e
        es = 0.0
        w00 = 0.0
        w01 = 0.0
        w11 = 0.0
        for k in range(hi - lo):  # the block's sums, in pair order
            es += en[k]
            w00 += fx[k] * dx[k]
            w01 += 0.5 * (fx[k] * dy[k] + fy[k] * dx[k])
            w11 += fy[k] * dy[k]
        part[blk, 0] = es
        part[blk, 1] = w00
        part[blk, 2] = w01
        part[blk, 3] = w11

    # the law's name in the helper's name too: its symbols would otherwise be one law's in every
    # law's cached code (the collision of _renamed's docstring)
    block = register_jitable(_renamed(block, name))

    def pair_terms(x, cell, pi, pj, shift, ri, rj, c, params, fx, fy, dx, dy, en, part, threaded):
        version  # noqa: B018
        nb = (pi.shape[0] + 1023) // 1024  # BLOCK
        if threaded:
            for blk in prange(nb):
                block(x, cell, pi, pj, shift, ri, rj, c, params, fx, fy, dx, dy, en, blk, part)
        else:
            for blk in range(nb):
                block(x, cell, pi, pj, shift, ri, rj, c, params, fx, fy, dx, dy, en, blk, part)
        es = 0.0
        w00 = 0.0
        w01 = 0.0
        w11 = 0.0
        for blk in range(nb):
            es += part[blk, 0]
            w00 += part[blk, 1]
            w01 += part[blk, 2]
            w11 += part[blk, 3]
        return es, w00, w01, w11

    _launch_threads()
    pair_terms = numba.njit(PAIR_TERMS_SIGNATURE, cache=True, nogil=True, parallel=True, error_model="numpy")(
        _renamed(pair_terms, name)
    )
    constants.compile(CONSTANTS_SIGNATURE)  # the signature the minimiser calls it by

    def pair_forces(x, cell, pi, pj, shift, ri, rj, c, params):
        f8 = lambda a: np.require(a, np.float64, ("C", "W"))  # noqa: E731 - the signature's types
        i8 = lambda a: np.require(a, np.int64, ("C", "W"))  # noqa: E731
        return _pair_forces(pair_terms, f8(x), f8(cell), i8(pi), i8(pj), i8(shift), f8(ri), f8(rj), f8(c), f8(params))

    return CompiledLaw(constants, evaluate, pair_terms, pair_forces)

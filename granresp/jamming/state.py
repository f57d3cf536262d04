"""The state of an enthalpy minimisation at fixed pressure, its forces and its results.

The state is ``(x, cell)``: particle centres and the periodic cell, ``cell =
scale * cell0``. The enthalpy is ``H = U + p A``. Three box modes:

- *fixed* (``fixed_box=True``): energy minimisation in a fixed cell;
- *isotropic* (default): the scale is free; a change ``dlam`` scales cell and
  positions affinely, with generalised force ``-dH/dlam = 2A (p_cur - p)``;
- *shear* (``shear=True``): the whole cell shape is free (3 parameters of an
  upper-triangular cell: ``xx``, ``yy``, ``xy``); the generalised forces are
  ``-A (sigma + p I)_ab``, so the minimum has ``sigma = -p I`` exactly (no
  residual shear stress or normal-stress difference) and is stable to every
  strain of the cell (shear-stabilised packings).

Box variables act through increments ``x -> (I + e) x`` with ``e`` in a small
basis (:func:`box_basis`): ``I`` for the isotropic mode; ``E_xx``, ``E_yy``
and the upper-triangular ``E_xy' = [[0, 1], [0, 0]]`` for the shear mode. The
gradient is ``dH/de_m = (p A I - W) : E_m`` with ``W = sum_c f r n n``.
A Verlet list with a skin (:class:`VerletList`) keeps the force evaluation of
the first-order minimisers at O(N) without a KD-tree per step.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..core import compiled
from ..core.cell import cell_heights, neighbour_pairs, pair_vectors
from ..core.contacts import Contacts, contacts_from_pairs

__all__ = ["EnthalpyState", "RelaxResult", "NewtonResult", "reduce_cell", "box_basis", "VerletList", "forces"]


@dataclass
class EnthalpyState:
    """Mutable working state of a minimisation (not part of the public data model).

    Attributes
    ----------
    x : (N, 2) float
        Centres (internal length).
    scale : float
        The cell is ``scale * cell0``.
    cell0 : (2, 2) float
        Reference cell matrix.
    radii : (N,) float
        Radii.
    law : Law
        The contact law.
    pressure : float
        Target pressure, absolute units (force / length).
    fixed_box : bool
        True: energy minimisation in a fixed cell (``pressure`` unused).
    shear : bool
        True: the cell shape is free too (``cell0`` must be upper triangular).
    """

    x: np.ndarray  # (N, 2) centres
    scale: float  # cell = scale * cell0
    cell0: np.ndarray  # (2, 2)
    radii: np.ndarray  # (N,)
    law: object
    pressure: float  # target, absolute units (force / length)
    fixed_box: bool = False  # True: energy minimisation in a fixed cell (pressure unused)
    shear: bool = False  # True: the cell shape is free too (cell0 must be upper triangular)

    @property
    def cell(self):
        """The current cell matrix ``scale * cell0``."""
        return self.scale * self.cell0

    @property
    def area(self):
        """The current cell area (length^2)."""
        c = self.cell  # explicitly, not LAPACK: the same bits on every machine
        return float(c[0, 0] * c[1, 1] - c[0, 1] * c[1, 0])


_E_ISO = np.eye(2)[None]
_E_SHEAR = np.array([[[1.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [0.0, 0.0]]])


def box_basis(state) -> np.ndarray:
    """The box's strain directions ``E_m`` (m, 2, 2): none, ``I``, or xx, yy and upper xy."""
    if state.fixed_box:
        return np.zeros((0, 2, 2))
    return _E_SHEAR if state.shear else _E_ISO


def virial_sum(c) -> np.ndarray:
    """``W = sum_c f r n n`` (2, 2), force x length; the stress is ``-W / A``."""
    return np.einsum("c,ca,cb->ab", c.f * c.r, c.n, c.n)


def box_gradient(state, W) -> np.ndarray:
    """``dH/de_m = (p A I - W) : E_m`` (m,), energy."""
    M = state.pressure * state.area * np.eye(2) - W
    return np.einsum("mab,ab->m", box_basis(state), M)


def stress_error(state, W) -> float:
    """Relative error of the stress the box mode controls (0 for a fixed box).

    Isotropic: ``|p_cur / p - 1|``; shear: ``max_ab |W_ab / A - p delta_ab| / p``
    (pressure error, residual shear stress and normal-stress difference).
    """
    if state.fixed_box:
        return 0.0
    S = W / state.area
    if state.shear:
        return float(np.abs(S - state.pressure * np.eye(2)).max() / state.pressure)
    return abs(0.5 * np.trace(S) / state.pressure - 1.0)


def reduce_cell(state) -> None:
    """Shift the second lattice vector by a whole multiple of the first so the cell
    stays close to rectangular (the same lattice; positions need no change).

    A shear-stabilised cell drifts in shape; without this a large accumulated
    shear would shrink the cell height below the neighbour-search cutoff.
    """
    c0 = state.cell0
    m = np.round(c0[0, 1] / c0[0, 0])
    if m != 0.0:
        c0 = c0.copy()
        c0[:, 1] -= m * c0[:, 0]
        state.cell0 = c0


class VerletList:
    """Candidate pairs within ``2 R_max + skin``, rebuilt when particles have moved."""

    def __init__(self, state: EnthalpyState, skin: float):
        self.skin = skin
        self.rmax = float(state.radii.max())
        self.build(state)

    def build(self, state):
        cut = 2.0 * self.rmax + self.skin
        cut = min(cut, 0.499 * cell_heights(state.cell).min())
        # a pair is kept only within R_i + R_j + skin (the search used the largest radii):
        # fewer candidates, and the rebuild criterion below holds for every pair
        found = compiled.cell_list_pairs(state.x, state.cell, cut, state.radii, self.skin)
        if found is None:  # fewer than 3 cell-list bins across: the KD-tree search
            i, j, shift = neighbour_pairs(state.x, state.cell, cut)
            d = pair_vectors(state.x, state.cell, i, j, shift)
            keep = np.einsum("ij,ij->i", d, d) < (state.radii[i] + state.radii[j] + self.skin) ** 2
            found = i[keep], j[keep], shift[keep]
        self.i, self.j, self.shift = found
        self.shift_f = self.shift.astype(float)
        self.ri, self.rj = state.radii[self.i], state.radii[self.j]
        s = self.ri + self.rj
        self.s, self.s2 = s, s * s
        self.cp = state.law.constants(self.ri, self.rj)  # per-pair constants of the law's kernel
        self.cut = cut
        self.x_ref = state.x.copy()
        self.scale_ref = state.scale
        self.cell_ref = state.cell.copy()
        self.builds = getattr(self, "builds", 0) + 1

    def update(self, state):
        if state.shear:
            # affine part F of the deformation since the build; pair distances shrink by
            # at most its smallest singular value
            F = state.cell @ np.linalg.inv(self.cell_ref)
            ratio = float(np.linalg.svd(F, compute_uv=False).min())
        else:
            ratio = state.scale / self.scale_ref
            F = np.diag([ratio, ratio])
        moved = np.sqrt(compiled.max_displacement2(state.x, self.x_ref, F[0, 0], F[0, 1], F[1, 0], F[1, 1]))
        # a pair left out had r >= min(cut, R_i + R_j + skin) at the build; at this update
        # it has r >= ratio * that - 2 * moved, which must stay above R_i + R_j <= 2 R_max
        # (a shrinking cell hurts the largest pairs, a growing one helps all)
        rm = 2.0 * self.rmax
        margin = ratio * (rm + self.skin) - rm if ratio <= 1.0 else self.skin
        margin = min(margin, ratio * self.cut - rm)
        if 2.0 * moved >= margin:
            self.build(state)

    def contacts(self, state) -> Contacts:
        return contacts_from_pairs(state.x, state.radii, state.cell, state.law, self.i, self.j, self.shift)

    def evaluate(self, state):
        """Net forces (N, 2), energy and ``W = sum f r n n`` (2, 2) of the overlapping pairs.

        The first-order stages' kernel, compiled
        (``pair_forces`` of :func:`granresp.laws.kernels.compile_law`): the same branch vectors as
        :func:`granresp.core.cell.pair_vectors` (``(x_j - cell S) - x_i``, so the
        same round-off), summed in the pairs' order, so the result is the same on
        every machine. :meth:`evaluate_reference` is the numpy version.
        """
        law = state.law
        return law.compiled().pair_forces(
            np.ascontiguousarray(state.x),
            np.ascontiguousarray(state.cell),
            self.i,
            self.j,
            self.shift,
            self.ri,
            self.rj,
            self.cp,
            law.vector,
        )

    def evaluate_reference(self, state):
        """:meth:`evaluate` in numpy (bincount sums; agrees with it to round-off).

        (measured: validation/benchmarks/RESULTS.md, section 'First-order force kernel')
        """
        x, cell = state.x, state.cell
        if cell[0, 1] == 0.0 and cell[1, 0] == 0.0:
            off = self.shift_f * np.diag(cell)
        else:
            off = self.shift_f[:, :1] * cell[:, 0] + self.shift_f[:, 1:] * cell[:, 1]
        d = (x[self.j] - off) - x[self.i]
        r2 = d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]
        sel = np.flatnonzero(r2 < self.s2)
        d, r = d[sel], np.sqrt(r2[sel])
        ri, rj = self.ri[sel], self.rj[sel]
        delta = self.s[sel] - r
        f, e, _ = state.law.terms(delta, ri, rj)
        energy = float(e.sum())
        fd = (f / r)[:, None] * d  # f n
        n = len(x)
        i, j = self.i[sel], self.j[sel]
        force = np.empty((n, 2))
        for a in range(2):  # two components, not a loop over particles
            force[:, a] = np.bincount(j, fd[:, a], n) - np.bincount(i, fd[:, a], n)
        # einsum, not BLAS dot products: threaded BLAS makes this small product slow
        # (measured: validation/benchmarks/RESULTS.md, section 'Single-threaded BLAS in the minimisers')
        W = np.einsum("ca,cb->ab", fd, d)
        W = 0.5 * (W + W.T)
        return force, energy, W


def forces(state, nl):
    """Particle forces (N,2), box forces (m,) on the box variables, the energy,
    current pressure and relative stress error (:func:`stress_error`)."""
    F, energy, W = nl.evaluate(state)
    p_cur = 0.5 * float(np.trace(W)) / state.area
    return F, -box_gradient(state, W), energy, p_cur, stress_error(state, W)


def apply_box(state, E, de):
    """Deform cell and positions by ``x -> (I + sum_m de_m E_m) x`` (shear mode)."""
    Finc = np.eye(2) + np.einsum("m,mab->ab", de, E)
    state.x = state.x @ Finc.T
    state.cell0 = Finc @ state.cell0


@dataclass(frozen=True)
class RelaxResult:
    """What a first-order minimiser reports.

    Returned by :func:`~granresp.jamming.fire.fire` and :func:`~granresp.jamming.lbfgs.lbfgs`.

    Attributes
    ----------
    steps : int
        MD steps (FIRE) or enthalpy evaluations (L-BFGS).
    converged : bool
        Max force <= ftol and relative pressure (stress) error <= ptol.
    max_force : float
        Largest net force on a particle (force).
    pressure : float
        Pressure of the final state (absolute units).
    neighbour_builds : int
        Verlet-list rebuilds.
    """

    steps: int  #: MD steps (FIRE) or enthalpy evaluations (L-BFGS)
    converged: bool  #: max force <= ftol and relative pressure (stress) error <= ptol
    max_force: float  #: largest net force on a particle (force)
    pressure: float  #: pressure of the final state (absolute units)
    neighbour_builds: int  #: Verlet-list rebuilds


@dataclass(frozen=True)
class NewtonResult:
    """What :func:`~granresp.jamming.newton.newton` reports.

    Attributes
    ----------
    converged : bool
        Newton's own test: residual <= max(rtol, 1.5 x floor) during the iteration (and the
        rattlers freed at its end), or residual <= max(rtol, 10 x floor) at its end.
    iterations : int
        Newton iterations taken.
    residual : float
        Max net force on a non-rattler / mean contact force.
    floor : float
        Float64 round-off floor of that residual.
    history : list of float
        Residual after each iteration.
    seconds : float
        Wall time.
    """

    #: Newton's own test: residual <= max(rtol, 1.5 x floor) during the iteration (and the
    #: rattlers freed at its end), or residual <= max(rtol, 10 x floor) at its end
    converged: bool
    iterations: int
    residual: float  #: max net force on a non-rattler / mean contact force
    floor: float  #: float64 round-off floor of that residual
    history: list  #: residual after each iteration
    seconds: float  #: wall time

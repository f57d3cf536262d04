"""Enthalpy minimisation at fixed pressure: FIRE or L-BFGS, then Newton–Raphson polishing.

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
basis (:func:`_box_basis`): ``I`` for the isotropic mode; ``E_xx``, ``E_yy``
and the upper-triangular ``E_xy' = [[0, 1], [0, 0]]`` for the shear mode. The
gradient is ``dH/de_m = (p A I - W) : E_m`` with ``W = sum_c f r n n``.

FIRE (Bitzek et al. 2006, with the FIRE 2.0 restart of Guénolé et al. 2020)
works in mass-weighted coordinates: particles have unit mass and each box
variable the mass ``N <d>^2``, which puts the box's vibration frequency
(stiffness ~ sum k r^2) among the particles' (~ z k). A Verlet list with a
skin keeps the force evaluation at O(N) without a KD-tree per step.

Newton–Raphson then solves, on the non-rattlers, the bordered system for the
linear parametrisation ``X = (I + e) x + y``::

    [ H    C ] [y]     [g_y]      C[:, m] = d^2U/dy de_m  (contact blocks K_c E_m d)
    [ C^T  B ] [e] = - [g_e],     B_mn = sum_c (E_m d)^T K_c (E_n d)
                                        + p A (tr E_m tr E_n - tr E_m E_n)

with one particle pinned (translations), a sparse LU of ``H`` per step (the
few box variables by Schur complement) and a Levenberg–Marquardt damping;
contacts and rattlers are re-detected each step, and rattlers are moved out of
their overlaps so that they carry no force. Contacts that touch a rattler are
left out of a trial step's enthalpy: the rattler will move out of the way, so
such a contact must not veto the step (with harmonic contacts, whose stiffness
does not vanish at zero overlap, it used to stall Newton at ~1e-6).

Where the first-order stage comes to rest beside a saddle, the damped Newton
steps find no descent direction; :func:`escape_saddle` then steps down the
lowest (negative) mode of the dynamical matrix, and the caller relaxes again.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.optimize as so
import scipy.sparse as sp
import scipy.sparse.linalg as spla
from threadpoolctl import threadpool_limits

from ..core.cell import cell_heights, centred_images, neighbour_pairs, pair_vectors
from ..core.contacts import (
    Contacts,
    balance_floor,
    contacts_from_pairs,
    find_contacts,
    residual_forces,
)
from ..core.errors import JammingError
from ..core.packing import Packing
from ..core.rattlers import find_rattlers
from ..linalg.hessian import contact_blocks, dof_index, dynamical_matrix

__all__ = ["EnthalpyState", "fire", "lbfgs", "newton", "free_rattlers"]


@dataclass
class EnthalpyState:
    """Mutable working state of a minimisation (not part of the public data model)."""

    x: np.ndarray          # (N, 2) centres
    scale: float           # cell = scale * cell0
    cell0: np.ndarray      # (2, 2)
    radii: np.ndarray      # (N,)
    law: object
    pressure: float        # target, absolute units (force / length)
    fixed_box: bool = False  # True: energy minimisation in a fixed cell (pressure unused)
    shear: bool = False    # True: the cell shape is free too (cell0 must be upper triangular)

    @property
    def cell(self):
        return self.scale * self.cell0

    @property
    def area(self):
        return float(np.linalg.det(self.cell))


_E_ISO = np.eye(2)[None]
_E_SHEAR = np.array([[[1.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [0.0, 0.0]]])


def _box_basis(state) -> np.ndarray:
    """The box's strain directions ``E_m`` (m, 2, 2): none, ``I``, or xx, yy and upper xy."""
    if state.fixed_box:
        return np.zeros((0, 2, 2))
    return _E_SHEAR if state.shear else _E_ISO


def _virial_sum(c) -> np.ndarray:
    """``W = sum_c f r n n`` (2, 2), force x length; the stress is ``-W / A``."""
    return np.einsum("c,ca,cb->ab", c.f * c.r, c.n, c.n)


def _box_gradient(state, W) -> np.ndarray:
    """``dH/de_m = (p A I - W) : E_m`` (m,), energy."""
    M = state.pressure * state.area * np.eye(2) - W
    return np.einsum("mab,ab->m", _box_basis(state), M)


def _stress_error(state, W) -> float:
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


class _VerletList:
    """Candidate pairs within ``2 R_max + skin``, rebuilt when particles have moved."""

    def __init__(self, state: EnthalpyState, skin: float):
        self.skin = skin
        self.rmax = float(state.radii.max())
        self.build(state)

    def build(self, state):
        cut = 2.0 * self.rmax + self.skin
        cut = min(cut, 0.499 * cell_heights(state.cell).min())
        i, j, shift = neighbour_pairs(state.x, state.cell, cut)
        # keep a pair only within R_i + R_j + skin (the search used the largest radii):
        # fewer candidates, and the rebuild criterion below holds for every pair
        d = pair_vectors(state.x, state.cell, i, j, shift)
        keep = np.einsum("ij,ij->i", d, d) < (state.radii[i] + state.radii[j] + self.skin) ** 2
        self.i, self.j, self.shift = i[keep], j[keep], shift[keep]
        self.shift_f = self.shift.astype(float)
        self.ri, self.rj = state.radii[self.i], state.radii[self.j]
        s = self.ri + self.rj
        self.s, self.s2 = s, s * s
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
            moved = np.sqrt(((state.x - self.x_ref @ F.T) ** 2).sum(axis=1)).max()
        else:
            ratio = state.scale / self.scale_ref
            moved = np.sqrt(((state.x - self.x_ref * ratio) ** 2).sum(axis=1)).max()
        # a pair left out had r >= min(cut, R_i + R_j + skin) at the build; it now has
        # r >= ratio * that - 2 * moved, which must stay above R_i + R_j <= 2 R_max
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

        The first-order stages' kernel: the same branch vectors as
        :func:`granresp.core.cell.pair_vectors` (``(x_j - cell S) - x_i``, so the same
        round-off), with the image offsets formed from float shifts and without
        stiffnesses or a :class:`Contacts` record (~2x faster per evaluation).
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
        law = state.law
        f = law.force(delta, ri, rj)
        energy = float(law.energy(delta, ri, rj).sum())
        fd = (f / r)[:, None] * d  # f n
        n = len(x)
        i, j = self.i[sel], self.j[sel]
        force = np.empty((n, 2))
        for a in range(2):  # two components, not a loop over particles
            force[:, a] = np.bincount(j, fd[:, a], n) - np.bincount(i, fd[:, a], n)
        # einsum, not BLAS dot products: on a busy machine threaded BLAS made this
        # evaluation 10x slower (measured at N = 1e4: 24 ms against 2 ms)
        W = np.einsum("ca,cb->ab", fd, d)
        W = 0.5 * (W + W.T)
        return force, energy, W


def _forces(state, nl):
    """Particle forces (N,2), box forces (m,) on the box variables, the energy,
    current pressure and relative stress error (:func:`_stress_error`)."""
    F, energy, W = nl.evaluate(state)
    p_cur = 0.5 * float(np.trace(W)) / state.area
    return F, -_box_gradient(state, W), energy, p_cur, _stress_error(state, W)


def _apply_box(state, E, de):
    """Deform cell and positions by ``x -> (I + sum_m de_m E_m) x`` (shear mode)."""
    Finc = np.eye(2) + np.einsum("m,mab->ab", de, E)
    state.x = state.x @ Finc.T
    state.cell0 = Finc @ state.cell0


def fire(state: EnthalpyState, *, ftol: float, ptol: float, max_steps: int, dt0: float,
         skin: float, progress=None) -> dict:
    """Relax ``state`` in place with FIRE until ``max |F| <= ftol`` and ``|p/p0 - 1| <= ptol``.

    Returns a dict with ``steps``, ``converged``, ``max_force``, ``pressure``.
    """
    n = len(state.radii)
    mbox = n * (2.0 * float(state.radii.mean())) ** 2
    sq = np.sqrt(mbox)
    nl = _VerletList(state, skin)
    E = _box_basis(state)
    v = np.zeros((n, 2))
    vb = np.zeros(len(E))  # velocities of zeta = sqrt(mbox) * (box variables)
    dt, dtmax, dtmin = dt0, 10.0 * dt0, 0.02 * dt0
    alpha0, alpha = 0.1, 0.1
    n_pos, n_delay = 0, 20
    F, Fb, _, p_cur, perr = _forces(state, nl)
    Fb /= sq
    fmax = np.inf
    for step in range(1, max_steps + 1):
        P = np.vdot(F, v) + np.vdot(Fb, vb)
        if P > 0.0:
            n_pos += 1
            if n_pos > n_delay:
                dt = min(dt * 1.1, dtmax)
                alpha *= 0.99
        else:
            n_pos = 0
            dt = max(dt * 0.5, dtmin)
            alpha = alpha0
            # FIRE 2.0: step back half a step before stopping
            state.x -= 0.5 * dt * v
            if state.shear:
                _apply_box(state, E, -0.5 * dt * vb / sq)
            else:
                state.scale *= float(np.exp(-0.5 * dt * vb[0] / sq))
            v[:] = 0.0
            vb[:] = 0.0
        v += dt * F
        vb += dt * Fb
        vnorm = np.sqrt(np.vdot(v, v) + np.vdot(vb, vb))
        fnorm = np.sqrt(np.vdot(F, F) + np.vdot(Fb, Fb))
        if fnorm > 0.0:
            v = (1.0 - alpha) * v + alpha * (vnorm / fnorm) * F
            vb = (1.0 - alpha) * vb + alpha * (vnorm / fnorm) * Fb
        if state.shear:
            _apply_box(state, E, dt * vb / sq)
        else:
            ex = float(np.exp(dt * vb[0] / sq))
            state.x *= ex
            state.scale *= ex
        state.x += dt * v
        nl.update(state)
        F, Fb, _, p_cur, perr = _forces(state, nl)
        Fb /= sq
        if step % 20 == 0:
            fmax = np.sqrt((F**2).sum(axis=1)).max()
            if progress is not None:
                progress(step, fmax, perr)
            if fmax <= ftol and perr <= ptol:
                return {"steps": step, "converged": True, "max_force": fmax, "pressure": p_cur,
                        "neighbour_builds": nl.builds}
    fmax = np.sqrt((F**2).sum(axis=1)).max()
    return {"steps": max_steps, "converged": False, "max_force": fmax, "pressure": p_cur,
            "neighbour_builds": nl.builds}


def lbfgs(state: EnthalpyState, *, ftol: float, ptol: float, max_steps: int, skin: float,
          progress=None) -> dict:
    """Relax ``state`` in place with scipy's L-BFGS on the enthalpy.

    Variables are the reduced centres ``X = F^-1 x`` and the box variables times
    ``sqrt(N <d>^2)`` (the same mass weighting as FIRE): ``F = e^lam I`` in the
    isotropic mode, ``F = [[e^a, c], [0, e^b]]`` in the shear mode (``F`` is the
    deformation of the cell since the call). Near jamming this needs ~10-20x fewer
    force evaluations than FIRE for the same residual (measured: N = 1000,
    p = 1e-3 -> 1e-4, 3.6e3 evaluations against 9.1e4 FIRE steps). Stops at
    ``max |F| <= ftol`` (and the stress error of :func:`_stress_error` within
    ``ptol``) or when the enthalpy no longer decreases in float64 (then it is
    restarted with a fresh memory while that still halves the largest force).
    A hand-written L-BFGS with an Armijo line search was tried: 3x more
    evaluations than L-BFGS-B's Wolfe line search at N = 3000, so it lost
    despite L-BFGS-B's ~1 ms of own work per iteration.
    """

    n = len(state.radii)
    sq = np.sqrt(n * (2.0 * float(state.radii.mean())) ** 2)
    nl = _VerletList(state, skin)
    x_ref, L_ref, cell0_ref = state.x.copy(), state.scale, state.cell0.copy()
    shear = state.shear
    area_ref = state.area
    count = [0]

    class _Done(Exception):
        pass

    def fg(q):
        count[0] += 1
        if shear:
            a, b, cxy = q[-3:] / sq
            F = np.array([[np.exp(a), cxy], [0.0, np.exp(b)]])
            state.cell0 = F @ cell0_ref
            state.x = q[:-3].reshape(-1, 2) @ F.T
        else:
            ex = np.exp(q[-1] / sq)
            state.scale = L_ref * ex
            state.x = q[:-1].reshape(-1, 2) * ex
        nl.update(state)
        force, energy, W = nl.evaluate(state)
        area = state.area
        # H - A_ref p as U + p A_ref (A/A_ref - 1): near jamming p A >> U, and H itself
        # would resolve changes only down to eps p A, stopping L-BFGS early
        H = energy + state.pressure * area_ref * float(np.expm1(q[-3] / sq + q[-2] / sq if shear
                                                                               else 2.0 * q[-1] / sq))
        if shear:
            perr = _stress_error(state, W)
            # dH/dF = (p A I - W) F^-T, chained through F(a, b, c)
            G = (state.pressure * area * np.eye(2) - W) @ np.linalg.inv(F).T
            gbox = np.array([G[0, 0] * F[0, 0], G[1, 1] * F[1, 1], G[0, 1]]) / sq
            gx = -(force @ F)
        else:
            fr = float(np.trace(W))
            perr = abs(fr / (2.0 * area) / state.pressure - 1.0)
            gbox = np.array([(2.0 * state.pressure * area - fr) / sq])
            gx = -force * ex
        if count[0] % 20 == 0 or count[0] >= max_steps:
            fmax = np.sqrt((force**2).sum(axis=1)).max()
            if progress is not None:
                progress(count[0], fmax, perr)
            if (fmax <= ftol and perr <= ptol) or count[0] >= max_steps:
                raise _Done
        return H, np.r_[gx.ravel(), gbox]

    q0 = np.r_[x_ref.ravel(), np.zeros(3 if shear else 1)]
    # L-BFGS-B's small BLAS calls run 20x slower with threads on a busy 2-core
    # machine (measured: 0.14 s vs 0.007 s per iteration at N = 1e4)

    with threadpool_limits(limits=1, user_api="blas"):
        try:
            # L-BFGS-B stops when an iteration leaves H unchanged in float64 or its line
            # search fails; near jamming (a floppy network collapsing at low p) that can
            # happen long before the minimum, and a restart with a fresh memory goes on.
            # Restart while a run still halves the largest force.
            fstart = np.inf
            for _ in range(MAX_RESTARTS + 1):
                res = so.minimize(fg, q0, jac=True, method="L-BFGS-B",
                                  options=dict(maxiter=max_steps, maxfun=max_steps - count[0], gtol=0.0,
                                               ftol=0.0, maxcor=LBFGS_MEMORY))
                # the last evaluation may have been a rejected line-search trial: go back
                # to the best point
                count[0] -= 1
                fg(res.x)
                fnow = float(np.abs(res.jac[:-3 if shear else -1]).max())
                if not fnow < 0.5 * fstart or count[0] >= max_steps:
                    break
                fstart, q0 = fnow, res.x
        except _Done:
            pass
    return _lbfgs_result(state, nl, count[0], ftol, ptol)


def _lbfgs_result(state, nl, steps, ftol, ptol):
    state.x = np.array(state.x)
    F, Fb, _, p_cur, perr = _forces(state, nl)
    fmax = np.sqrt((F**2).sum(axis=1)).max()
    return {"steps": steps, "converged": bool(fmax <= ftol and perr <= ptol), "max_force": fmax,
            "pressure": p_cur, "neighbour_builds": nl.builds}


#: restarts of L-BFGS-B after it stops short of the tolerance (see :func:`lbfgs`)
MAX_RESTARTS = 5
#: L-BFGS-B memory (correction pairs)
LBFGS_MEMORY = 20


class _RattlersStuck(Exception):
    """Rattlers could not be freed: the state is not near a minimum yet."""


def free_rattlers(state: EnthalpyState, c: Contacts, rattler: np.ndarray, max_passes: int = 200) -> Contacts:
    """Move rattlers (mask) out of every overlap, in place, so they carry no force.

    Raises ``_RattlersStuck`` (with the positions restored) if they are still
    overlapping after ``max_passes``.
    Each pass moves every rattler so as to clear its overlaps plus a margin of
    1e-9 <R> (least squares over its contacts); non-rattlers do not move. Returns the
    contacts after the moves (searched afresh).
    """
    n = len(state.radii)
    margin = 1e-9 * float(state.radii.mean())
    law = state.law
    rng = np.random.default_rng(12345)  # fixed: jam stays reproducible
    rmean = float(state.radii.mean())
    x_start = state.x.copy()
    for pass_ in range(max_passes):
        touch = rattler[c.i] | rattler[c.j]
        if not touch.any():
            return c
        cc = c.select(touch)
        # per rattler, the least-squares move with n_c . dx = -(delta_c + margin) for
        # every overlapping neighbour (u_c the unit vector towards it): one step
        # clears a wedge of two contacts, which a sum of pushes only approaches
        own = np.r_[cc.i, cc.j]
        towards = np.r_[cc.n, -cc.n]
        need = np.r_[cc.delta, cc.delta] + margin
        sel = rattler[own]
        own, towards, need = own[sel], towards[sel], need[sel]
        A = np.zeros((n, 2, 2))
        b = np.zeros((n, 2))
        for a_ in range(2):
            b[:, a_] = -np.bincount(own, need * towards[:, a_], n)
            for b_ in range(2):
                A[:, a_, b_] = np.bincount(own, towards[:, a_] * towards[:, b_], n)
        movers = np.unique(own)
        Am = A[movers] + 1e-9 * np.eye(2)[None]
        dx = np.zeros((n, 2))
        dx[movers] = np.linalg.solve(Am, b[movers][..., None])[..., 0]
        worst = np.zeros(n)
        np.maximum.at(worst, own, need)
        # a rattler squeezed between opposite neighbours gets a move that clears
        # neither; a sideways kick lets it roll out of the (unstable) pinch
        lim = 100.0 * worst  # clears a pinch up to ~0.6 deg from collinear in one move
        big = np.sqrt((dx**2).sum(axis=1)) > lim
        dx[big] *= (lim[big] / np.sqrt((dx[big] ** 2).sum(axis=1)))[:, None]
        stuck = np.zeros(n, bool)
        stuck[movers] = np.abs(np.linalg.det(A[movers])) < 1e-6 * np.trace(A[movers], axis1=1, axis2=2) ** 2
        stuck &= np.bincount(own, minlength=n) > 1
        dx[stuck] += rng.normal(size=(int(stuck.sum()), 2)) * worst[stuck, None]
        # one still overlapping after several passes is pinched between a contact and
        # a neighbour closer than the overlap (the moves then alternate): sideways,
        # a move s relieves only ~ s^2 / R, so kick it by ~ sqrt(overlap R)
        if pass_ >= 20 and pass_ % 10 == 0:  # rarely: the moves settle between kicks
            late = np.zeros(n, bool)
            late[movers] = True
            dx[late] += rng.normal(size=(int(late.sum()), 2)) * np.sqrt(worst[late] * rmean)[:, None]
        state.x += dx
        c = find_contacts(state.x, state.radii, state.cell, law)
    state.x = x_start  # leave the state as it was: the caller relaxes further
    raise _RattlersStuck


def _unpin(c, rattler, n):
    """``rattler`` without the rattlers that overlap two or more neighbours (pinched ones)."""
    touch = rattler[c.i] | rattler[c.j]
    ends = np.r_[c.i[touch], c.j[touch]]
    counts = np.bincount(ends, minlength=n)
    return rattler & ~(counts >= 2)


def _all_contacts(state):
    return find_contacts(state.x, state.radii, state.cell, state.law)


def _gradient(state, c):
    """Gradient of H: particle part (N,2), box part (m,), and ``W`` (:func:`_virial_sum`)."""
    n = len(state.radii)
    W = _virial_sum(c)
    return -residual_forces(c, n), _box_gradient(state, W), W


def _balance_floor(state, c):
    return balance_floor(c, state.x) if len(c) else 0.0


def _relative_residual(state, c, g, W):
    """max net force / mean contact force, or the relative stress error if larger."""
    if not len(c) or not len(g):
        return np.inf
    fres = np.sqrt((g**2).sum(axis=1)).max() / float(c.f.mean())
    return max(fres, _stress_error(state, W))


def _box_hessian(c, dof, E, pA):
    """Box blocks of the bordered Hessian for strain directions ``E`` (m, 2, 2).

    Returns the coupling ``C`` (2 n_dof, m), ``d^2 U / dy de_m`` (+K_c E_m d at
    j, -K_c E_m d at i), and ``B`` (m, m), ``sum_c (E_m d)^T K_c (E_n d)`` plus
    ``p A d^2 det(I + e) / de_m de_n``.
    """
    m = len(E)
    n_dof = int(dof.max()) + 1
    blocks = contact_blocks(c)
    Ed = np.einsum("mab,cb->cma", E, c.d)
    kEd = np.einsum("cab,cmb->cma", blocks, Ed)
    C = np.zeros((2 * n_dof, m))
    for end, sign in ((c.j, 1.0), (c.i, -1.0)):
        b = dof[end]
        ok = b >= 0
        for a in range(2):
            for k in range(m):
                C[:, k] += np.bincount(2 * b[ok] + a, sign * kEd[ok, k, a], minlength=2 * n_dof)
    trE = np.trace(E, axis1=1, axis2=2)
    B = np.einsum("cma,cna->mn", Ed, kEd)
    B += pA * (trE[:, None] * trE[None, :] - np.einsum("mab,nba->mn", E, E))
    return C, 0.5 * (B + B.T)


def _bordered_solve(H, C, B, grad, mu, mbox):
    """Solve ``[[H + mu I, C], [C^T, B + mu mbox I]] [y; e] = -grad`` by the Schur
    complement on the few box variables.

    The box columns ``C`` are dense (every particle couples to the strain), and
    bordering ``H`` with them costs a dense row in the LU (14e6 factor entries at
    N = 1e4, 4 s per factorisation); instead ``H + mu I`` alone is factorised
    with a symmetric fill-reducing ordering and solved for ``1 + m`` right-hand sides.
    """
    nh = H.shape[0]
    Hd = (H + mu * sp.identity(nh, format="csr")).tocsc() if mu else H.tocsc()
    lu = spla.splu(Hd, permc_spec="MMD_AT_PLUS_A", diag_pivot_thresh=0.01, options=dict(SymmetricMode=True))
    gy, ge = grad[:nh], grad[nh:]
    z0 = lu.solve(gy)
    if not len(ge):
        return -z0
    Z = lu.solve(np.ascontiguousarray(C))
    S = B + mu * mbox * np.eye(len(ge)) - C.T @ Z
    e = np.linalg.solve(S, C.T @ z0 - ge)
    return np.r_[-z0 - Z @ e, e]


#: largest number of particle unknowns whose lowest mode :func:`escape_saddle` finds densely
ESCAPE_DENSE_MAX = 4000


def escape_saddle(state: EnthalpyState) -> bool:
    """Step ``state`` (in place) down the negative-curvature mode of a saddle; False if it is none.

    L-BFGS can come to rest next to a saddle of the enthalpy (a Hessian with one small
    negative eigenvalue; validation/benchmarks/RESULTS.md, jamming robustness), where the damped
    Newton steps of :func:`newton` find no descent direction and the residual stalls far above
    the float64 floor.
    The lowest eigenvector of the backbone's dynamical matrix (one particle pinned against
    the translations; box fixed) is followed downhill, with the sign that does not raise
    the energy to first order, over the step (largest particle move from 1e-1 down to 1e-5
    mean radii) that lowers the energy most. At fixed box the enthalpy changes by the
    energy alone, so the comparison is free of the ``p A`` round-off. Deterministic.
    """
    n = len(state.radii)
    c = _all_contacts(state)
    rattler = find_rattlers(c.i, c.j, c.n, n)
    back = c.select(~(rattler[c.i] | rattler[c.j]))
    if rattler.all() or not len(back):
        return False
    free_pin = ~rattler
    free_pin[np.flatnonzero(free_pin)[0]] = False
    H = dynamical_matrix(back, dof_index(free_pin))
    scale = float(np.abs(H.diagonal()).max())
    try:
        if H.shape[0] <= ESCAPE_DENSE_MAX:
            w, V = np.linalg.eigh(H.toarray())
        else:
            w, V = spla.eigsh(H.tocsc(), k=4, sigma=0.0, which="LM", v0=np.ones(H.shape[0]))
    except (RuntimeError, ValueError, np.linalg.LinAlgError, spla.ArpackError):
        return False
    k = int(np.argmin(w))
    if not w[k] < -1e-10 * scale:
        return False
    y = np.zeros((n, 2))
    y[free_pin] = V[:, k].reshape(-1, 2)
    y /= np.sqrt((y**2).sum(axis=1)).max()
    g = -residual_forces(c, n)
    if np.vdot(g, y) > 0.0:
        y = -y
    x0 = state.x.copy()
    U0 = best_u = float(c.energy.sum())
    best_t = 0.0
    for t in float(state.radii.mean()) * np.geomspace(1e-1, 1e-5, 17):
        state.x = x0 + t * y
        u = float(_all_contacts(state).energy.sum())
        if u < best_u:
            best_u, best_t = u, t
    state.x = x0 + best_t * y
    return best_u < U0


def newton(state: EnthalpyState, *, rtol: float = 1e-15, max_iter: int = 50, roundoff_test: str = "l2",
           pinched: str = "stop") -> dict:
    """Polish ``state`` in place by Newton–Raphson on the enthalpy.

    Each step solves the bordered system on the current non-rattlers, damped
    Levenberg–Marquardt style until the step satisfies Armijo's condition on
    the enthalpy (the damping relaxes again after each success, so the final
    steps are pure Newton); once the predicted decrease falls below the
    enthalpy's round-off, a step is accepted only if it lowers the gradient
    norm, and the iteration ends when that no longer happens (the float64
    floor) or the relative residual reaches ``rtol``. The box variables are
    those of the state's mode (fixed, isotropic scale, or the full shape).

    Returns a dict with ``converged`` (False: the step was not a descent
    direction, or the line search failed far from the round-off floor — the
    caller should relax further), ``iterations``, ``residual`` (max net force
    over mean contact force, or relative stress error), ``history``,
    ``seconds``.

    ``roundoff_test`` decides the round-off steps: ``"l2"`` accepts a step that
    lowers the gradient's 2-norm, ``"max"`` one that lowers the relative
    residual (the max-norm the acceptance of ``jam`` uses). At the float64 floor
    the 2-norm over 1e4 particles is round-off noise, and a step that fixes the
    one unbalanced particle near a barely-closed Hertz contact can raise it (a
    seed of N = 1e4 at p = 1e-3: 2.9e-10 -> 6.9e-12 by the max-norm, +8% by the
    2-norm); ``jam`` retries with ``"max"`` when the default leaves it unbalanced.

    ``pinched`` decides what happens when rattlers cannot be moved out of their
    overlaps (a rattler pinched between nearly opposite neighbours, or a chain of
    two such): ``"stop"`` ends the iteration (the caller relaxes further);
    ``"backbone"`` keeps every rattler with two or more overlaps in the system
    Newton solves, so the damped steps move it with the rest (the chain buckles
    out). ``jam`` uses ``"backbone"`` only as a last resort (N = 1e4, p = 1e-6,
    seed 9: a two-particle chain at 178-181 degrees left L-BFGS at 6.5e-5).
    """
    if roundoff_test not in ("l2", "max"):
        raise ValueError(f"roundoff_test must be 'l2' or 'max', got {roundoff_test!r}")
    if pinched not in ("stop", "backbone"):
        raise ValueError(f"pinched must be 'stop' or 'backbone', got {pinched!r}")
    t0 = time.perf_counter()
    n = len(state.radii)
    state.x = centred_images(state.x, state.cell)  # halves the float64 floor (exact shift)
    c = _all_contacts(state)
    history = []
    converged = False
    it = 0
    mbox = n * (2.0 * float(state.radii.mean())) ** 2
    mu, mu0 = 0.0, 1e-8 * float(np.median(c.k)) if len(c) else 0.0
    E = _box_basis(state)
    nbox = len(E)
    for it in range(1, max_iter + 1):
        rattler = find_rattlers(c.i, c.j, c.n, n)
        try:
            c = free_rattlers(state, c, rattler)
        except _RattlersStuck:
            if pinched == "stop":
                break  # not near a minimum yet: the caller relaxes further
            rattler = _unpin(c, rattler, n)
            try:
                c = free_rattlers(state, c, rattler)
            except _RattlersStuck:
                break
        g, gb, W = _gradient(state, c)
        history.append(_relative_residual(state, c, g[~rattler], W))
        if history[-1] <= max(rtol, 1.5 * _balance_floor(state, c)):
            converged = True
            break
        back = c.select(~(rattler[c.i] | rattler[c.j]))
        if rattler.all() or len(back) == 0:
            break  # no rigid backbone (yet): not converged
        free = ~rattler
        free_pin = free.copy()
        free_pin[np.flatnonzero(free)[0]] = False  # pin one particle: translations
        dof = dof_index(free_pin)
        H = dynamical_matrix(back, dof)
        area = state.area
        grad = np.r_[g[free_pin].ravel(), gb]
        if nbox:
            Cb, Bb = _box_hessian(back, dof, E, state.pressure * area)
        else:
            Cb, Bb = np.zeros((H.shape[0], 0)), np.zeros((0, 0))
        # Levenberg–Marquardt damping (mass-weighted like FIRE): near jamming the
        # gradient lies mostly in a few soft, anharmonic modes along which the
        # full Newton step overshoots; damping shortens those components while
        # the stiff ones still converge quadratically.
        x0, s0, c00 = state.x.copy(), state.scale, state.cell0.copy()
        # enthalpy changes as dU + p dA: the p A term itself (>> U near jamming)
        # would drown the decrease in round-off
        U0, A0 = float(c.energy.sum()), state.area
        gnorm0 = float(np.vdot(grad, grad))
        accepted = False
        for attempt in range(40):
            try:
                sol = _bordered_solve(H, Cb, Bb, grad, mu, mbox)
            except RuntimeError:  # exactly singular: floppy backbone
                sol = np.full_like(grad, np.nan)
            decrease = -float(grad @ sol)
            if not np.all(np.isfinite(sol)) or decrease <= 0.0:
                mu = max(4.0 * mu, mu0)
                continue
            roundoff = decrease < 1e3 * np.finfo(float).eps * U0
            y = np.zeros((n, 2))
            y[free_pin] = sol[: 2 * int(free_pin.sum())].reshape(-1, 2)
            e = np.einsum("m,mab->ab", sol[len(sol) - nbox:], E)  # box strain increment
            if state.shear:
                state.x = x0 @ (np.eye(2) + e).T + y
                state.cell0 = (np.eye(2) + e) @ c00
            else:
                lam = e[0, 0]
                state.x = (1.0 + lam) * x0 + y
                state.scale = s0 * (1.0 + lam)
            # rattlers stay put in the trial, and a backbone particle may touch one; those
            # contacts are not part of the enthalpy the step minimises (the rattler moves
            # out of the way at the next iteration), so they must not veto the step
            c_try = _all_contacts(state)
            c_try = c_try.select(~(rattler[c_try.i] | rattler[c_try.j]))
            if roundoff:
                g2, gb2, W2 = _gradient(state, c_try)
                if roundoff_test == "max":
                    accepted = _relative_residual(state, c_try, g2[~rattler], W2) < history[-1]
                else:
                    accepted = float(np.vdot(g2[free_pin], g2[free_pin]) + np.vdot(gb2, gb2)) < gnorm0
            else:
                # A/A0 - 1 = det(I + e) - 1 = tr e + det e, free of cancellation
                dA = A0 * (np.trace(e) + np.linalg.det(e))
                dH = float(c_try.energy.sum()) - U0 + state.pressure * dA
                accepted = dH <= -1e-4 * decrease
            if accepted or (roundoff and attempt >= 3):
                break
            mu = max(4.0 * mu, mu0)
        if not accepted:
            state.x, state.scale, state.cell0 = x0, s0, c00
            break
        # all contacts again (c_try lacks those touching rattlers, which must be seen
        # to move the rattlers out, or to notice that one is now held in place)
        c = _all_contacts(state)
        mu = mu / 8.0 if mu > 8.0 * mu0 else 0.0
    c = _all_contacts(state)
    rattler = find_rattlers(c.i, c.j, c.n, n)
    try:
        c = free_rattlers(state, c, rattler)
    except _RattlersStuck:
        converged = False
        if pinched == "backbone":
            rattler = _unpin(c, rattler, n)
    g, gb, W = _gradient(state, c)
    res = _relative_residual(state, c, g[~rattler], W)
    floor = _balance_floor(state, c)
    return {"converged": converged or res <= max(rtol, 10.0 * floor), "iterations": it,
            "residual": res, "floor": floor, "history": history, "seconds": time.perf_counter() - t0}


def polish(packing, *, fixed_box: bool = True, shear: bool = False, pressure: float | None = None,
           rtol: float = 1e-15):
    """Newton-polish a packing that is already near a minimum; returns a new Packing.

    ``fixed_box=True`` minimises the energy in the packing's own cell (e.g.
    after applying a finite strain); ``False`` minimises the enthalpy at
    ``pressure`` (absolute units; default the packing's current pressure) with
    the cell scale free, and with ``shear=True`` the whole cell shape free (the
    cell must then be upper triangular, ``cell[1, 0] == 0``, as rectangular
    cells and those made by ``jam(..., box="shear")`` are).
    """

    cell = np.array(packing.cell)
    if shear and not fixed_box and cell[1, 0] != 0.0:
        raise ValueError("polish(shear=True) needs an upper-triangular cell (cell[1, 0] == 0), "
                         f"got cell {cell.tolist()}")
    p = float(packing.pressure) if pressure is None else float(pressure)
    state = EnthalpyState(x=np.array(packing.positions), scale=1.0, cell0=cell,
                          radii=np.array(packing.radii), law=packing.contact_law,
                          pressure=p, fixed_box=fixed_box, shear=bool(shear and not fixed_box))
    info = newton(state, rtol=rtol)
    if not info["converged"]:
        raise JammingError("Newton polishing did not converge (is the packing near a minimum?)",
                           residual=info["residual"])
    rect = state.cell[0, 1] == 0.0 and state.cell[1, 0] == 0.0
    box = np.diag(state.cell).copy() if np.asarray(packing.box).shape == (2,) and rect else state.cell
    return Packing(positions=state.x, radii=packing.radii, box=box, law=packing.law, alpha=packing.alpha,
                   epsilon=packing.epsilon, metadata=dict(packing.metadata))

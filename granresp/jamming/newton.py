"""Newton–Raphson polishing of an enthalpy state to the float64 floor, and the escape from saddles.

Newton–Raphson solves, on the non-rattlers, the bordered system for the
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
does not vanish at zero overlap, Newton would otherwise stall far above the
float64 floor).

Called by ``jam`` right after a first-order stage that reached its tolerance, Newton gives up
(``give_up``) when its residual grows tenfold: the state is not yet in a minimum's basin, the
Hessian is indefinite there, and the first-order stage goes on more cheaply than the damped steps
wander (at N = 1e5 each retry is a factorisation of seconds).

Where the first-order stage comes to rest beside a saddle, the damped Newton
steps find no descent direction; :func:`escape_saddle` then steps down the
lowest (negative) mode of the dynamical matrix, and the caller relaxes again.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ..core.cell import centred_images, neighbour_pairs, pair_vectors
from ..core.contacts import Contacts, balance_floor, find_contacts, residual_forces
from ..core.errors import JammingError, UnstablePackingError
from ..core.packing import Packing
from ..core.rattlers import find_rattlers
from ..linalg.hessian import contact_blocks, dof_index, dynamical_matrix
from ..linalg.solvers import AMGSolver, DirectSolver, coordinate_dissection
from .state import (
    EnthalpyState,
    NewtonResult,
    box_basis,
    box_gradient,
    stress_error,
    virial_sum,
)

__all__ = [
    "newton",
    "polish",
    "free_rattlers",
    "escape_saddle",
    "negative_modes",
    "ESCAPE_DENSE_MAX",
    "NEWTON_DIRECT_MAX",
]


class _RattlersStuck(Exception):
    """Rattlers could not be freed: the state is not near a minimum yet."""


class _Neighbourhood:
    """Contacts of the moving rattlers only: ``find_contacts`` on them and their neighbours.

    A pass of :func:`free_rattlers` needs the contacts that touch a rattler, and after the first
    pass only a few rattlers (the pinched ones) still move; searching the whole packing at each
    pass cost 0.27 s at N = 1e5 (200 passes when a rattler stays pinched). ``core`` are the
    rattlers that may move; the subset holds them and every particle within ``2 R_max + margin``
    of one, and is rebuilt when a core particle has moved ``margin / 2`` since, or a rattler
    outside the core would move. Since only core rattlers move, every contact that touches a
    moving rattler lies in the subset; the contacts come in the same order as from the whole
    packing (pairs sorted by index, the subset in increasing index), so the passes make the same
    moves bit for bit.
    """

    def __init__(self, state, margin):
        self.state, self.margin = state, margin
        self.core = np.zeros(len(state.radii), bool)
        self.sub = None

    def build(self, add):
        """Add the particles ``add`` (indices) to the core and search their neighbourhood afresh."""
        st = self.state
        self.core[add] = True
        i, j, _ = neighbour_pairs(st.x, st.cell, 2.0 * float(st.radii.max()) + self.margin)
        near = self.core[i] | self.core[j]
        mask = self.core.copy()
        mask[i[near]] = mask[j[near]] = True
        self.sub = np.flatnonzero(mask)
        self.x_built = st.x[self.core].copy()

    def contacts(self):
        st = self.state
        if (np.sqrt(((st.x[self.core] - self.x_built) ** 2).sum(axis=1)) > 0.5 * self.margin).any():
            self.build(np.zeros(0, int))
        c = find_contacts(st.x[self.sub], st.radii[self.sub], st.cell, st.law)
        return dataclasses.replace(c, i=self.sub[c.i], j=self.sub[c.j])


def free_rattlers(state: EnthalpyState, c: Contacts, rattler: np.ndarray, max_passes: int = 200) -> Contacts:
    """Move rattlers (mask) out of every overlap, in place, so they carry no force.

    Raises ``_RattlersStuck`` (with the positions restored) if they are still
    overlapping after ``max_passes``.
    Each pass moves every rattler so as to clear its overlaps plus a margin of
    1e-9 <R> (least squares over its contacts); non-rattlers do not move. Returns the
    contacts after the moves (searched afresh in the whole packing; during the passes only
    around the moving rattlers, :class:`_Neighbourhood`).

    Parameters
    ----------
    state : EnthalpyState
        The configuration; its rattlers are moved in place.
    c : Contacts
        The state's contacts.
    rattler : (N,) bool
        Which particles are rattlers.
    max_passes : int
        Passes at most before giving up.

    Returns
    -------
    Contacts
        The contacts after the moves.
    """
    if state.law.contact_floor is not None:
        return _relax_rattlers(state, c, rattler, max_passes)
    n = len(state.radii)
    margin = 1e-9 * float(state.radii.mean())
    law = state.law
    rng = np.random.default_rng(12345)  # fixed: jam stays reproducible
    rmean = float(state.radii.mean())
    x_start = state.x.copy()
    near = _Neighbourhood(state, 0.25 * rmean)
    for pass_ in range(max_passes):
        while True:
            touch = rattler[c.i] | rattler[c.j]
            if not touch.any():
                if near.sub is None:
                    return c
                c = find_contacts(state.x, state.radii, state.cell, law)
                touch = rattler[c.i] | rattler[c.j]
                if not touch.any():
                    return c
                near.sub = None  # not expected (the subset holds every such contact): search everything
            cc = c.select(touch)
            # per rattler, the least-squares move with n_c . dx = -(delta_c + margin) for
            # every overlapping neighbour (u_c the unit vector towards it): one step
            # clears a wedge of two contacts, which a sum of pushes only approaches
            own = np.r_[cc.i, cc.j]
            towards = np.r_[cc.n, -cc.n]
            need = np.r_[cc.delta, cc.delta] + margin
            sel = rattler[own]
            own, towards, need = own[sel], towards[sel], need[sel]
            movers = np.unique(own)
            if near.sub is None or near.core[movers].all():
                break
            near.build(movers)  # a rattler outside the core would move: its whole neighbourhood first
            c = near.contacts()
        A = np.zeros((n, 2, 2))
        b = np.zeros((n, 2))
        for a_ in range(2):
            b[:, a_] = -np.bincount(own, need * towards[:, a_], n)
            for b_ in range(2):
                A[:, a_, b_] = np.bincount(own, towards[:, a_] * towards[:, b_], n)
        Am = A[movers] + 1e-9 * np.eye(2)[None]
        dx = np.zeros((n, 2))
        # 2x2 solves written out (Cramer), not LAPACK: the same bits on every machine
        det = Am[:, 0, 0] * Am[:, 1, 1] - Am[:, 0, 1] * Am[:, 1, 0]
        bm = b[movers]
        dx[movers, 0] = (Am[:, 1, 1] * bm[:, 0] - Am[:, 0, 1] * bm[:, 1]) / det
        dx[movers, 1] = (Am[:, 0, 0] * bm[:, 1] - Am[:, 1, 0] * bm[:, 0]) / det
        worst = np.zeros(n)
        np.maximum.at(worst, own, need)
        # a rattler squeezed between opposite neighbours gets a move that clears
        # neither; a sideways kick lets it roll out of the (unstable) pinch
        lim = 100.0 * worst  # clears a pinch up to ~0.6 deg from collinear in one move
        big = np.sqrt((dx**2).sum(axis=1)) > lim
        dx[big] *= (lim[big] / np.sqrt((dx[big] ** 2).sum(axis=1)))[:, None]
        stuck = np.zeros(n, bool)
        Ar = A[movers]
        stuck[movers] = (
            np.abs(Ar[:, 0, 0] * Ar[:, 1, 1] - Ar[:, 0, 1] * Ar[:, 1, 0]) < 1e-6 * (Ar[:, 0, 0] + Ar[:, 1, 1]) ** 2
        )
        stuck &= np.bincount(own, minlength=n) > 1
        dx[stuck] += rng.normal(size=(int(stuck.sum()), 2)) * worst[stuck, None]
        # one still overlapping after several passes is pinched between a contact and
        # a neighbour closer than the overlap (the moves then alternate): sideways,
        # a move s relieves only ~ s^2 / R, so kick it by ~ sqrt(overlap R)
        if pass_ >= 20 and pass_ % 10 == 0:  # rarely: the moves settle between kicks
            late = np.zeros(n, bool)
            late[movers] = True
            dx[late] += rng.normal(size=(int(late.sum()), 2)) * np.sqrt(worst[late] * rmean)[:, None]
        if near.sub is None:
            near.build(movers)
        state.x += dx
        c = near.contacts()
    state.x = x_start  # leave the state as it was: the caller relaxes further
    raise _RattlersStuck


def _relax_rattlers(state, c, rattler, max_passes):
    """:func:`free_rattlers` for a law without a sharp contact (``law.contact_floor`` set).

    Such a law's rattler need not leave every overlap (its cage may overlap it everywhere
    at forces of ``1e-40``): it is free once its forces are below the floor, i.e. once its
    contacts are no contacts. Each pass moves every rattler by the Newton step of its own
    2x2 problem, its neighbours held (``dx = K^-1 F``, ``K = sum k n n``, ``F`` its net
    force), toward the balance point of its cage, where forces that decay as fast as the
    law's drop below the floor — or, in a cage that holds it from several sides, balance to
    within the floor (the caller then counts its contacts again). ``K`` and ``F`` sum over
    every overlapping pair, those below the floor too: counted with the floor, a rattler
    whose cage holds it near the floor from three sides saw a different set of contacts at
    each pass and jumped between them (measured: beta = 1.5, delta_ref = 2.5e-3, N = 1e3,
    seed 0, the floor then at 1e-14 eps — forces 1e-14 … 7e-14 eps cycling for 200 passes). Raises ``_RattlersStuck``
    (positions restored) if neither holds after ``max_passes``.
    """
    n = len(state.radii)
    law = state.law
    x_start = state.x.copy()
    every = find_contacts(state.x, state.radii, state.cell, law, below_floor=True)
    unpinched = 0
    for pass_ in range(max_passes):
        touch = rattler[c.i] | rattler[c.j]
        if not touch.any():
            return c
        # pairs whose force underflowed to 0 hold nothing (and would give a rattler K = 0)
        cc = every.select((rattler[every.i] | rattler[every.j]) & (every.k > 0.0))
        fn = cc.f[:, None] * cc.n  # the force on j; -fn on i
        F = np.zeros((n, 2))
        K = np.zeros((n, 2, 2))
        kk = cc.k[:, None, None] * np.einsum("ca,cb->cab", cc.n, cc.n)
        for a_ in range(2):
            F[:, a_] = np.bincount(cc.j, fn[:, a_], n) - np.bincount(cc.i, fn[:, a_], n)
            for b_ in range(2):
                K[:, a_, b_] = np.bincount(cc.i, kk[:, a_, b_], n) + np.bincount(cc.j, kk[:, a_, b_], n)
        movers = np.flatnonzero(rattler & (np.bincount(np.r_[cc.i, cc.j], minlength=n) > 0))
        # K and F scaled by K's trace (dx = K^-1 F does not change): pairs far below the floor
        # have stiffnesses near the underflow, whose 2x2 determinant would be 0 and the step 0/0
        tr = np.trace(K[movers], axis1=1, axis2=2)[:, None, None]
        Km = K[movers] / tr + 1e-12 * np.eye(2)[None]
        Fm = F[movers] / tr[:, :, 0]
        # 2x2 solves written out (Cramer), not LAPACK: the same bits on every machine
        det = Km[:, 0, 0] * Km[:, 1, 1] - Km[:, 0, 1] * Km[:, 1, 0]
        if np.sqrt((F[movers] ** 2).sum(axis=1)).max() <= law.contact_floor:
            # balanced in its cage (forces above the floor from two or more sides): the
            # caller counts its contacts again, and one held by three joins the backbone. One held
            # by two nearly opposite contacts above the floor is pinched — a saddle, unstable
            # sideways by its prestress, which K lacks — and would be left carrying force
            # (measured: the soak's jam(60, 0.1, law='exponential', box='shear', seed=1876,
            # beta=3.0, delta_ref=0.0358), a rattler at 1.0e-11 eps from both sides, 180.2 deg
            # apart): slid out sideways first, a few times at most
            held = np.zeros(n, bool)
            touch = rattler[c.i] | rattler[c.j]
            held[c.i[touch]] = held[c.j[touch]] = True
            sel = held[movers] & rattler[movers]
            if unpinched == UNPINCH_BALANCED or not sel.any():
                return c
            unpinched += 1
            x_before = state.x.copy()
            # pinched whatever K's sideways stiffness: pairs below the floor can give it one (2.6% of
            # K's trace in that case) while the two contacts above it are what hold the rattler
            _unpinch(state, cc, movers[sel], Km[sel], det[sel], soft=1.0)
            if np.array_equal(state.x, x_before):
                return c
            every = find_contacts(state.x, state.radii, state.cell, law, below_floor=True)
            c = every.select(every.f > law.contact_floor)
            continue
        dx = np.empty((len(movers), 2))
        dx[:, 0] = (Km[:, 1, 1] * Fm[:, 0] - Km[:, 0, 1] * Fm[:, 1]) / det
        dx[:, 1] = (Km[:, 0, 0] * Fm[:, 1] - Km[:, 1, 0] * Fm[:, 0]) / det
        # no step longer than the rattler's largest overlap, which is all it can need to leave the
        # floor: near a pinch K has no stiffness sideways (its regularisation alone), and a small
        # sideways force then gave steps of u ~ 0.5 into its neighbours (forces ~1e85 eps;
        # measured: beta = 2, delta_ref = 5e-3, N = 1e3, seed 7)
        reach = np.zeros(n)
        np.maximum.at(reach, np.r_[cc.i, cc.j], np.r_[cc.delta, cc.delta])
        step = np.hypot(dx[:, 0], dx[:, 1])
        lost = ~np.isfinite(step)  # a singular 2x2 problem: no move rather than a NaN centre
        dx[lost], step[lost] = 0.0, 0.0
        cap = reach[movers]
        long = step > cap
        dx[long] *= (cap[long] / step[long])[:, None]
        # two rattlers in contact each step as if the other were held: halve both steps so the
        # pair does not overshoot back and forth
        both = rattler[cc.i] & rattler[cc.j]
        shared = np.zeros(n, bool)
        shared[cc.i[both]] = True
        shared[cc.j[both]] = True
        dx[shared[movers]] *= 0.5
        x = state.x.copy()
        x[movers] += dx
        state.x = x
        if pass_ % 10 == 9:
            _unpinch(state, cc, movers, Km, det)
        every = find_contacts(state.x, state.radii, state.cell, law, below_floor=True)
        c = every.select(every.f > law.contact_floor)  # the contacts, as find_contacts counts them
    state.x = x_start
    raise _RattlersStuck


#: times :func:`_relax_rattlers` slides rattlers pinched in a balanced cage out sideways
UNPINCH_BALANCED = 3


def _rattler_energy(state, who) -> np.ndarray:
    """Pair energy of each particle in ``who`` (indices) with its neighbours, unchecked (inf beyond the range)."""
    n = len(state.radii)
    i, j, shift = neighbour_pairs(state.x, state.cell, 2.0 * float(state.radii.max()))
    mask = np.zeros(n, bool)
    mask[who] = True
    sel = mask[i] | mask[j]
    i, j, shift = i[sel], j[sel], shift[sel]
    d = pair_vectors(state.x, state.cell, i, j, shift)
    delta = state.radii[i] + state.radii[j] - np.sqrt(np.einsum("ij,ij->i", d, d))
    with np.errstate(over="ignore", invalid="ignore"):
        e = state.law.terms(delta, state.radii[i], state.radii[j], check=False)[1]
        out = np.bincount(i, e, n) + np.bincount(j, e, n)
    return out[who]


def _unpinch(state, cc, movers, Km, det, soft=1e-3):
    """Slide rattlers pinched between opposite neighbours sideways, where that lowers their energy.

    Balanced between two opposite contacts, a rattler of a law without a sharp contact stays (its
    2x2 ``K`` has no stiffness sideways, and the prestress that makes the pinch unstable is not in
    it). A sideways move ``y`` relieves both overlaps by ``~ y^2 / (2 R)``: tried along the soft
    direction with the overlap change that brings the forces to the floor, both signs, halved
    until the rattler's own energy falls (never into an overlap beyond the law's range). Pinched:
    ``K``'s lower eigenvalue below ``soft`` times its trace (1 tries every mover in ``movers``).
    """
    law = state.law
    tr = Km[:, 0, 0] + Km[:, 1, 1]
    lam_lo = 0.5 * tr - np.sqrt(np.maximum(0.25 * tr * tr - det, 0.0))
    pinched = lam_lo < soft * tr
    if not pinched.any():
        return
    who = movers[pinched]
    n = len(state.radii)
    need = cc.delta - law.overlap_at_force(law.contact_floor, state.radii[cc.i], state.radii[cc.j])
    worst = np.zeros(n)
    np.maximum.at(worst, np.r_[cc.i, cc.j], np.r_[need, need])
    kp = Km[pinched]
    lo = lam_lo[pinched]
    # the soft eigenvector of each 2x2 K (the other form where the first is degenerate)
    v = np.column_stack([kp[:, 0, 1], lo - kp[:, 0, 0]])
    flat = np.hypot(v[:, 0], v[:, 1]) <= 1e-12 * tr[pinched]
    v[flat] = np.column_stack([lo[flat] - kp[flat, 1, 1], kp[flat, 1, 0]])
    v /= np.maximum(np.hypot(v[:, 0], v[:, 1]), 1e-300)[:, None]
    y = np.sqrt(2.0 * float(state.radii.mean()) * np.maximum(worst[who], 0.0))
    e0 = _rattler_energy(state, who)
    x_orig = state.x.copy()
    todo = np.ones(len(who), bool)
    for _ in range(8):
        for sign in (1.0, -1.0):
            if not todo.any():
                return
            x0 = state.x
            trial = x0.copy()
            trial[who[todo]] += (sign * y[todo])[:, None] * v[todo]
            state.x = trial
            e1 = _rattler_energy(state, who)
            ok = todo & np.isfinite(e1) & (e1 < e0)
            back = todo & ~ok
            trial[who[back]] = x0[who[back]]
            state.x = trial
            # two pinched rattlers in contact are judged beside each other's trial moves: where one is
            # taken back, the other's accepted move may no longer lower its energy (measured: the soak's
            # jam(352, 0.1, law='exponential', box='shear', seed=572, beta=2.0, delta_ref=0.009443),
            # rattlers 198 and 199 left overlapping at 2.7e30 eps): back to where it started, until none is
            while True:
                moved = ~todo | ok
                e2 = _rattler_energy(state, who)
                bad = moved & ~(np.isfinite(e2) & (e2 < e0)) & np.any(state.x[who] != x_orig[who], axis=1)
                if not bad.any():
                    break
                trial = state.x.copy()
                trial[who[bad]] = x_orig[who[bad]]
                state.x = trial
                ok &= ~bad
                todo |= bad
            todo &= ~ok
        y = 0.5 * y


def _unpin(c, rattler, n):
    """``rattler`` without the rattlers that overlap two or more neighbours (pinched ones)."""
    touch = rattler[c.i] | rattler[c.j]
    ends = np.r_[c.i[touch], c.j[touch]]
    counts = np.bincount(ends, minlength=n)
    return rattler & ~(counts >= 2)


def _all_contacts(state):
    return find_contacts(state.x, state.radii, state.cell, state.law)


def _gradient(state, c):
    """Gradient of H: particle part (N,2), box part (m,), and ``W`` (:func:`virial_sum`)."""
    n = len(state.radii)
    W = virial_sum(c)
    return -residual_forces(c, n), box_gradient(state, W), W


def _balance_floor(state, c):
    return balance_floor(c, state.x) if len(c) else 0.0


def _relative_residual(state, c, g, W):
    """max net force / mean contact force, or the relative stress error if larger."""
    if not len(c) or not len(g):
        return np.inf
    fres = np.sqrt((g**2).sum(axis=1)).max() / float(c.f.mean())
    return max(fres, stress_error(state, W))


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


#: above this many particle unknowns Newton's steps are solved by AMG-preconditioned CG instead of a
#: sparse LU (whose fill at N = 1e6 particles would need ~9 GB)
NEWTON_DIRECT_MAX = 400_000
#: ``jam``'s Newton gives up (and restores its starting state) when the residual has grown this many times
#: (measured: validation/benchmarks/RESULTS.md, section 'Newton at N = 1e5: the ordering of the LU')
NEWTON_GROWTH = 10.0
#: relative residual of Newton's AMG-CG solves
NEWTON_AMG_TOL = 1e-10


#: from this many particle unknowns the LU is ordered by coordinate bisection instead of SuperLU's MMD
#: (measured: validation/benchmarks/RESULTS.md, section 'Newton at N = 1e5: the ordering of the LU')
NEWTON_ND_MIN = 20_000


def _ordering(state, back, dof):
    """Unknowns' permutation for the LU of the backbone's ``H`` (blocks kept together), or None for MMD.

    Coordinate nested dissection (:func:`granresp.linalg.solvers.coordinate_dissection`) of the
    backbone's contact graph, from ``NEWTON_ND_MIN`` unknowns; positions in the cell's fractional
    coordinates scaled by its side lengths (exact for rectangular cells, and only an ordering otherwise).
    """
    nb = int(dof.max()) + 1
    if 2 * nb < NEWTON_ND_MIN or 2 * nb > NEWTON_DIRECT_MAX:
        return None
    ok = (dof[back.i] >= 0) & (dof[back.j] >= 0)
    a, b = dof[back.i][ok], dof[back.j][ok]
    G = sp.csr_matrix((np.ones(2 * len(a)), (np.r_[a, b], np.r_[b, a])), shape=(nb, nb))
    cell = state.cell
    (a00, a01), (a10, a11) = cell
    x = state.x[dof >= 0]
    det = a00 * a11 - a01 * a10  # the 2x2 inverse written out: no LAPACK, the same order everywhere
    frac = np.c_[a11 * x[:, 0] - a01 * x[:, 1], a00 * x[:, 1] - a10 * x[:, 0]] / det % 1.0
    order = coordinate_dissection(frac * np.sqrt((cell**2).sum(axis=0)), G)
    return (2 * order[:, None] + np.arange(2)[None, :]).ravel()


def _factorise(Hd, order=None):
    """``solve(b)`` for ``b`` of shape (n,) or (n, k): SuperLU, or pyamg-preconditioned CG above ``NEWTON_DIRECT_MAX``.

    ``order``: the LU's symmetric permutation (:func:`_ordering`), or None for SuperLU's MMD.
    Raises RuntimeError where the matrix is singular (LU) or CG meets negative curvature, which the
    caller answers with more damping.
    """
    if Hd.shape[0] <= NEWTON_DIRECT_MAX:
        opts = dict(diag_pivot_thresh=0.01, options=dict(SymmetricMode=True))
        if order is None:
            return spla.splu(Hd.tocsc(), permc_spec="MMD_AT_PLUS_A", **opts).solve
        lu = spla.splu(sp.csr_matrix(Hd)[order][:, order].tocsc(), permc_spec="NATURAL", **opts)

        def solve_ordered(b):
            x = np.empty_like(b)
            x[order] = lu.solve(np.ascontiguousarray(b[order]))
            return x

        return solve_ordered
    nb = Hd.shape[0] // 2
    translations = np.zeros((2 * nb, 2))
    translations[0::2, 0] = translations[1::2, 1] = 1.0
    amg = AMGSolver(Hd.tocsr(), B=translations)

    def solve(b):
        try:
            x, _ = amg.solve(b, tol=NEWTON_AMG_TOL, raise_on_fail=False)
        except UnstablePackingError as exc:  # negative curvature: not a descent step
            raise RuntimeError(str(exc)) from None
        return x

    return solve


def _bordered_solve(H, C, B, grad, mu, mbox, order=None):
    """Solve ``[[H + mu I, C], [C^T, B + mu mbox I]] [y; e] = -grad`` by the Schur
    complement on the few box variables.

    The box columns ``C`` are dense (every particle couples to the strain), and
    bordering ``H`` with them costs a dense row and column in the LU; instead
    ``H + mu I`` alone is factorised (SuperLU, symmetric mode, MMD on
    ``A^T + A`` or, from ``NEWTON_ND_MIN`` unknowns, coordinate nested dissection;
    AMG-CG above ``NEWTON_DIRECT_MAX`` unknowns) and solved for
    ``1 + m`` right-hand sides.
    (measured: validation/benchmarks/RESULTS.md, section 'Newton: bordered LU and Schur complement')
    """
    nh = H.shape[0]
    Hd = (H + mu * sp.identity(nh, format="csr")) if mu else H
    solve = _factorise(Hd, order)
    gy, ge = grad[:nh], grad[nh:]
    z0 = solve(gy)
    if not len(ge):
        return -z0
    Z = solve(np.ascontiguousarray(C))
    S = B + mu * mbox * np.eye(len(ge)) - C.T @ Z
    e = np.linalg.solve(S, C.T @ z0 - ge)
    return np.r_[-z0 - Z @ e, e]


def _pinned_backbone(c, rattler):
    """``(backbone contacts, free_pin)`` with one non-rattler pinned (the translations), or None without a backbone."""
    back = c.select(~(rattler[c.i] | rattler[c.j]))
    if rattler.all() or not len(back):
        return None
    free_pin = ~rattler
    free_pin[np.flatnonzero(free_pin)[0]] = False
    return back, free_pin


#: a Schur-complement eigenvalue of the cell strains counts as negative below this fraction of the
#: largest eigenvalue of their own block ``B`` (the soak's tolerance, validation/benchmarks/soak.py)
STRAIN_NEGATIVE_RTOL = 1e-10


def _strain_schur(state, back, dof, solver):
    """``(S, Z, E, b)``: Schur complement ``B - C^T H^-1 C`` (m, m) of the state's box strains, ``Z = H^-1 C``.

    ``H`` is the pinned backbone's dynamical matrix (``solver`` its factorisation), ``C`` and ``B``
    the box blocks of the bordered Hessian (:func:`_box_hessian`) on :func:`box_basis`. ``S`` is
    the enthalpy's curvature along each strain with the particles relaxed (the elastic tensor times
    the area, less the ``p A`` of the box term); by Haynsworth's inertia additivity the bordered
    Hessian has ``n_negative(H) + n_negative(S)`` negative eigenvalues. ``E`` is the basis,
    ``b = max |eig B|`` the scale of the tolerance. None for a fixed box.
    """
    E = box_basis(state)
    if not len(E):
        return None
    C, B = _box_hessian(back, dof, E, state.pressure * state.area)
    Z, _ = solver.solve(C, raise_on_fail=False)
    S = B - C.T @ Z
    return 0.5 * (S + S.T), Z, E, float(np.abs(np.linalg.eigvalsh(B)).max())


def _factorised_backbone(state):
    """``(contacts, back, free_pin, dof, DirectSolver of H)`` of the pinned backbone, or None.

    None without a backbone, above ``NEWTON_DIRECT_MAX`` unknowns (no factorisation is made), or
    where ``H`` is exactly singular (a floppy mode, which no escape can follow).
    """
    c = _all_contacts(state)
    found = _pinned_backbone(c, find_rattlers(c.i, c.j, c.n, len(state.radii)))
    if found is None:
        return None
    back, free_pin = found
    if 2 * int(free_pin.sum()) > NEWTON_DIRECT_MAX:
        return None
    try:
        dof = dof_index(free_pin)
        order = _ordering(state, back, dof)
        H = dynamical_matrix(back, dof)
        solver = DirectSolver(H, check_definite=False, ordering="auto" if order is None else order)
    except UnstablePackingError:
        return None
    return c, back, free_pin, dof, solver


def negative_modes(state: EnthalpyState) -> int:
    """Negative eigenvalues of the enthalpy's Hessian in the state's own variables (one particle pinned).

    The particles' part is the backbone's dynamical matrix (box fixed), counted from the pivots of
    a sparse LU without pivoting (Sylvester's law of inertia, as
    :class:`granresp.linalg.solvers.DirectSolver`). Where the box is free (the isotropic scale,
    or the three strains of a shear-stabilised cell) the cell strains are added by Haynsworth's
    inertia additivity: the negative eigenvalues of the Schur complement ``S = B - C^T H^-1 C``
    (:func:`_strain_schur`) below ``-STRAIN_NEGATIVE_RTOL x max |eig B|``. A shear cell can be
    stable at fixed shape and still slide under a strain of its own: a saddle of the enthalpy
    (measured: validation/benchmarks/RESULTS.md, section 'Saddles of the free cell and pinched rattlers').
    0 without a backbone, and 0 (not checked) above ``NEWTON_DIRECT_MAX`` unknowns, where no
    factorisation is made, or where ``H`` is exactly singular. A force-balanced state with a
    negative mode is a saddle of the enthalpy, not a packing.
    """
    found = _factorised_backbone(state)
    if found is None:
        return 0
    _, back, _, dof, solver = found
    negative = solver.n_negative
    strain = _strain_schur(state, back, dof, solver)
    if strain is not None:
        S, _, _, bscale = strain
        negative += int(np.sum(np.linalg.eigvalsh(S) < -STRAIN_NEGATIVE_RTOL * bscale))
    return negative


#: largest number of particle unknowns whose lowest mode :func:`escape_saddle` finds densely
ESCAPE_DENSE_MAX = 4000


def escape_saddle(state: EnthalpyState) -> bool:
    """Step ``state`` (in place) down the negative-curvature mode of a saddle; False if it is none.

    L-BFGS can come to rest next to a saddle of the enthalpy (a Hessian with one small
    negative eigenvalue; validation/benchmarks/RESULTS.md, 'Jamming and contact detection'), where
    the damped Newton steps of :func:`newton` find no descent direction and the residual stalls far
    above the float64 floor.
    The lowest eigenvector of the backbone's dynamical matrix (one particle pinned against
    the translations; box fixed) is followed, oriented so that it does not raise the energy to
    first order, over the step that lowers the energy most among 58: largest particle move from
    1e-1 down to 1e-8 mean radii, 29 evenly spaced in log, forwards and backwards (at a balanced
    state the first-order term is round-off and the cubic one can outweigh the curvature along
    one sign; :func:`_escape_steps`). At fixed box the
    enthalpy changes by the energy alone, so the comparison is free of the ``p A`` round-off.
    Deterministic. Up to ``ESCAPE_DENSE_MAX`` unknowns the lowest mode is found densely
    (LAPACK), above by shift-invert Lanczos (ARPACK), for the smallest algebraic ``1/w``: a
    negative eigenvalue whenever there is one, however many positive ones lie nearer 0.

    Where the particles are stable at fixed box but the free box is not (a negative eigenvalue of
    the strains' Schur complement, :func:`negative_modes`), the step follows that strain ``v``
    with the particles' relaxed response ``y = -H^-1 C v`` (a direction of negative curvature of
    the whole bordered Hessian: its quotient is ``v^T S v / |(y, v)|^2``), scaled so that the
    largest change of a backbone contact's separation is the step, and judged by the enthalpy
    change ``dU + p dA`` with ``dA = A (tr e + det e)`` (free of the ``p A`` cancellation).

    Parameters
    ----------
    state : EnthalpyState
        The configuration, moved in place when a step is taken.

    Returns
    -------
    bool
        True if the state was moved to a lower enthalpy; False (state unchanged) when
        there is no backbone, no negative mode, or no step lowers it.
    """
    n = len(state.radii)
    c = _all_contacts(state)
    found = _pinned_backbone(c, find_rattlers(c.i, c.j, c.n, n))
    if found is None:
        return False
    back, free_pin = found
    H = dynamical_matrix(back, dof_index(free_pin))
    scale = float(np.abs(H.diagonal()).max())
    try:
        if H.shape[0] <= ESCAPE_DENSE_MAX:
            w, V = np.linalg.eigh(H.toarray())
        else:
            # shift-invert about 0 maps each eigenvalue w to 1/w, so a negative w is the smallest
            # algebraic: "SA", not "LM" (the k eigenvalues nearest 0 can all be positive, the negative
            # one farther: N = 1e4, p = 1e-3 had -2.0e-5 behind 7.6e-7, 9.6e-7, 1.3e-5, 1.6e-5)
            w, V = spla.eigsh(H.tocsc(), k=1, sigma=0.0, which="SA", v0=np.ones(H.shape[0]))
    except (RuntimeError, ValueError, np.linalg.LinAlgError, spla.ArpackError):
        return False
    k = int(np.argmin(w))
    if not w[k] < -1e-10 * scale:
        return _escape_strain(state)
    y = np.zeros((n, 2))
    y[free_pin] = V[:, k].reshape(-1, 2)
    y /= np.sqrt((y**2).sum(axis=1)).max()
    g = -residual_forces(c, n)
    if np.vdot(g, y) > 0.0:
        y = -y
    x0 = state.x.copy()
    U0 = best_u = float(c.energy.sum())
    best_t = 0.0
    for t in _escape_steps(state):
        state.x = x0 + t * y
        u = float(_all_contacts(state).energy.sum())
        if u < best_u:
            best_u, best_t = u, t
    state.x = x0 + best_t * y
    return best_u < U0


def _escape_steps(state):
    """The escape's trial steps (length): 1e-1 down to 1e-8 mean radii, 4 per decade, then the
    same negated. Both signs, because the first-order term along a mode at a balanced state is
    round-off and the cubic term decides: along one sign of a soft strain mode it outweighs the
    negative curvature at every step of 1e-5 radii and more (the soak's shear saddle
    ``jam(662, 2.201e-07, law='hertz', box='shear', seed=261)``), along the other it adds to it.
    Steps that small, because a harmonic contact opening or closing (its stiffness jumps at zero
    overlap) leaves the curvature negative only within ~1e-5 radii of the saddle (the soak's
    ``jam(810, 3.258e-07, law='overlap', box='shear', seed=2191)``: decrease at 6e-6 radii, none
    at 2e-5)."""
    t = float(state.radii.mean()) * np.geomspace(1e-1, 1e-8, 29)
    return np.r_[t, -t]


def _strained(state, x0, s0, c00, e, y):
    """Set ``state`` to ``X = (I + e) x0 + y`` with the cell ``(I + e)`` times its own (the box's mode)."""
    if state.shear:
        state.x = x0 @ (np.eye(2) + e).T + y
        state.cell0 = (np.eye(2) + e) @ c00
    else:
        lam = e[0, 0]
        state.x = (1.0 + lam) * x0 + y
        state.scale = s0 * (1.0 + lam)


def _escape_strain(state) -> bool:
    """:func:`escape_saddle` along a negative strain of the free box (its docstring); False if none."""
    found = _factorised_backbone(state)
    if found is None:
        return False
    c, back, free_pin, dof, solver = found
    strain = _strain_schur(state, back, dof, solver)
    if strain is None:
        return False
    S, Z, E, bscale = strain
    w, V = np.linalg.eigh(S)
    if not w[0] < -STRAIN_NEGATIVE_RTOL * bscale:
        return False
    n = len(state.radii)
    v = V[:, 0]
    y = np.zeros((n, 2))
    y[free_pin] = -(Z @ v).reshape(-1, 2)
    e = np.einsum("m,mab->ab", v, E)
    # the largest change of a backbone contact's separation: affine e d plus y_j - y_i
    stretch = float(np.sqrt(((back.d @ e.T + y[back.j] - y[back.i]) ** 2).sum(axis=1)).max())
    y, v, e = y / stretch, v / stretch, e / stretch
    g, gb, _ = _gradient(state, c)
    if np.vdot(g, y) + np.vdot(gb, v) > 0.0:
        y, v, e = -y, -v, -e
    x0, s0, c00, A0 = state.x.copy(), state.scale, state.cell0.copy(), state.area
    U0 = float(c.energy.sum())
    best_dh, best_t = 0.0, 0.0
    for t in _escape_steps(state):
        _strained(state, x0, s0, c00, t * e, t * y)
        te = t * e
        dh = float(_all_contacts(state).energy.sum()) - U0 + state.pressure * A0 * (np.trace(te) + np.linalg.det(te))
        if dh < best_dh:
            best_dh, best_t = dh, t
    _strained(state, x0, s0, c00, best_t * e, best_t * y)
    if best_t == 0.0:
        state.x, state.scale, state.cell0 = x0, s0, c00
    return best_dh < 0.0


def newton(
    state: EnthalpyState,
    *,
    rtol: float = 1e-15,
    max_iter: int = 50,
    roundoff_test: str = "l2",
    pinched: str = "stop",
    give_up: float = np.inf,
) -> NewtonResult:
    """Polish ``state`` in place by Newton–Raphson on the enthalpy.

    Each step solves the bordered system on the current non-rattlers, damped
    Levenberg–Marquardt style until the step satisfies Armijo's condition on
    the enthalpy (the damping relaxes again after each success, so the final
    steps are pure Newton); once the predicted decrease falls below the
    enthalpy's round-off, a step is accepted only if it passes
    ``roundoff_test``, and the iteration ends when that no longer happens
    (the float64 floor) or the relative residual reaches
    ``max(rtol, 1.5 x balance floor)``. The box variables are those of the
    state's mode (fixed, isotropic scale, or the full shape).

    Parameters
    ----------
    state : EnthalpyState
        Polished in place.
    rtol : float
        Target relative residual (default 1e-15, i.e. the float64 floor decides).
    max_iter : int
        Newton iterations at most (default 50).
    roundoff_test : {"l2", "max"}
        How round-off steps are judged: ``"l2"`` (default) accepts a step that
        lowers the gradient's 2-norm, ``"max"`` one that lowers the relative
        residual (the max-norm the acceptance of ``jam`` uses). At the float64
        floor the 2-norm over many particles is round-off noise, and a step
        that fixes the one unbalanced particle near a barely-closed Hertz
        contact can raise it; ``jam`` retries with ``"max"`` when the default
        leaves the packing unbalanced.
        (measured: validation/benchmarks/RESULTS.md, section 'Newton: round-off steps judged by the max-norm')
    pinched : {"stop", "backbone"}
        What happens when rattlers cannot be moved out of their overlaps (a
        rattler pinched between nearly opposite neighbours, or a chain of two
        such): ``"stop"`` (default) ends the iteration (the caller relaxes
        further); ``"backbone"`` keeps every rattler with two or more overlaps
        in the system Newton solves, so the damped steps move it with the rest
        (the chain buckles out). ``jam`` uses ``"backbone"`` only as a last resort.
        (measured: validation/benchmarks/RESULTS.md, section 'Newton: pinched rattler chains')
    give_up : float
        Stop when the residual has grown this many times its start, with the backbone given back
        as it was (default inf: never). ``jam`` passes ``NEWTON_GROWTH`` where its first-order
        stage can still go on (it converged to its tolerance); there the damped steps of an
        indefinite Hessian only wander. Where the first-order stage stalled, Newton's wandering
        is what finds the minimum, so it is left to wander.

    Returns
    -------
    NewtonResult
        ``converged`` (False: the step was not a descent direction, or the line
        search failed far from the round-off floor — the caller should relax
        further), ``iterations``, ``residual`` (max net force on a non-rattler
        over mean contact force, or the relative stress error if larger),
        ``floor`` (its float64 floor), ``history``, ``seconds``.
    """
    if roundoff_test not in ("l2", "max"):
        raise ValueError(f"roundoff_test must be 'l2' or 'max', got {roundoff_test!r}")
    if pinched not in ("stop", "backbone"):
        raise ValueError(f"pinched must be 'stop' or 'backbone', got {pinched!r}")
    t0 = time.perf_counter()
    n = len(state.radii)
    state.x = centred_images(state.x, state.cell)  # halves the float64 floor (exact shift)
    c = _all_contacts(state)
    entry = state.x.copy(), state.scale, state.cell0.copy()
    history = []
    converged = False
    it = 0
    mbox = n * (2.0 * float(state.radii.mean())) ** 2
    mu, mu0 = 0.0, 1e-8 * float(np.median(c.k)) if len(c) else 0.0
    E = box_basis(state)
    nbox = len(E)
    for it in range(1, max_iter + 1):  # noqa: B007 - the count is reported after the loop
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
        if len(history) > 1 and history[-1] > give_up * history[0]:
            # not in the basin of a minimum yet (H indefinite there): the damped steps wander
            # uphill in the residual; back to where the first-order stage stopped, which goes on
            state.x, state.scale, state.cell0 = entry
            break
        found = _pinned_backbone(c, rattler)
        if found is None:
            break  # no rigid backbone (yet): not converged
        back, free_pin = found
        dof = dof_index(free_pin)
        H = dynamical_matrix(back, dof)
        order = _ordering(state, back, dof)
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
                sol = _bordered_solve(H, Cb, Bb, grad, mu, mbox, order)
            except RuntimeError:  # exactly singular: floppy backbone
                sol = np.full_like(grad, np.nan)
            decrease = -float(grad @ sol)
            if not np.all(np.isfinite(sol)) or decrease <= 0.0:
                mu = max(4.0 * mu, mu0)
                continue
            roundoff = decrease < 1e3 * np.finfo(float).eps * U0
            y = np.zeros((n, 2))
            y[free_pin] = sol[: 2 * int(free_pin.sum())].reshape(-1, 2)
            e = np.einsum("m,mab->ab", sol[len(sol) - nbox :], E)  # box strain increment
            _strained(state, x0, s0, c00, e, y)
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
        # to move the rattlers out, or to notice a rattler that the step has caged)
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
    return NewtonResult(
        converged=bool(converged or res <= max(rtol, 10.0 * floor)),
        iterations=it,
        residual=res,
        floor=floor,
        history=history,
        seconds=time.perf_counter() - t0,
    )


def polish(packing, *, fixed_box: bool = True, shear: bool = False, pressure: float | None = None, rtol: float = 1e-15):
    """Newton-polish a packing that is already near a minimum; returns a new Packing.

    ``fixed_box=True`` minimises the energy in the packing's own cell (e.g.
    after applying a finite strain); ``False`` minimises the enthalpy at
    ``pressure`` (absolute units; default the packing's current pressure) with
    the cell scale free, and with ``shear=True`` the whole cell shape free (the
    cell must then be upper triangular, ``cell[1, 0] == 0``, as rectangular
    cells and those made by ``jam(..., box="shear")`` are).

    Parameters
    ----------
    packing : Packing
        The packing to polish (not modified).
    fixed_box : bool
        Keep the cell (minimise the energy) or let it relax (minimise the enthalpy).
    shear : bool
        With ``fixed_box=False``: the whole cell shape free, not only its scale.
    pressure : float, optional
        Target pressure of the enthalpy (internal units); default the packing's.
    rtol : float
        Target relative residual (as :func:`newton`).

    Returns
    -------
    Packing
        The polished packing.

    Raises
    ------
    JammingError
        Newton did not converge.
    """

    cell = np.array(packing.cell)
    if shear and not fixed_box and cell[1, 0] != 0.0:
        raise ValueError(
            f"polish(shear=True) needs an upper-triangular cell (cell[1, 0] == 0), got cell {cell.tolist()}"
        )
    p = float(packing.pressure) if pressure is None else float(pressure)
    state = EnthalpyState(
        x=np.array(packing.positions),
        scale=1.0,
        cell0=cell,
        radii=np.array(packing.radii),
        law=packing.contact_law,
        pressure=p,
        fixed_box=fixed_box,
        shear=bool(shear and not fixed_box),
    )
    info = newton(state, rtol=rtol)
    if not info.converged:
        raise JammingError("Newton polishing did not converge (is the packing near a minimum?)", residual=info.residual)
    rect = state.cell[0, 1] == 0.0 and state.cell[1, 0] == 0.0
    box = np.diag(state.cell).copy() if np.asarray(packing.box).shape == (2,) and rect else state.cell
    return Packing(
        positions=state.x,
        radii=packing.radii,
        box=box,
        law=packing.contact_law,
        metadata=dict(packing.metadata),
    )

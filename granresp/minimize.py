"""Enthalpy minimisation at fixed pressure: FIRE, then Newton–Raphson polishing.

The state is ``(x, scale)``: particle centres and an isotropic scale of a
fixed reference cell ``cell0`` (cell = scale * cell0). The enthalpy is
``H = U + p A``; a change ``dlam`` of the box variable scales cell and
positions affinely, so its generalised force is ``-dH/dlam = 2A (p_cur - p)``.

FIRE (Bitzek et al. 2006, with the FIRE 2.0 restart of Guénolé et al. 2020)
works in mass-weighted coordinates: particles have unit mass and the box
variable the mass ``N <d>^2``, which puts the box's vibration frequency
(stiffness ~ sum k r^2) among the particles' (~ z k). A Verlet list with a
skin keeps the force evaluation at O(N) without a KD-tree per step.

Newton–Raphson then solves, on the non-rattlers, the bordered system for the
linear parametrisation ``X = (1 + lam) x + y``::

    [ H    c ] [y  ]     [g_y]      c_j = +k r n,  c_i = -k r n
    [ c^T  h ] [lam] = - [g_l],     h  = sum k r^2 + 2 p A

with one particle pinned (translations), a sparse LU per step and a
Levenberg–Marquardt damping; contacts and rattlers are
re-detected each step, and rattlers are moved out of their overlaps so that
they carry no force.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .cell import cell_heights, centred_images, neighbour_pairs
from .contacts import Contacts, balance_floor, contacts_from_pairs, find_contacts, residual_forces
from .errors import JammingError
from .hessian import dof_index, dynamical_matrix, strain_coupling
from .rattlers import find_rattlers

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

    @property
    def cell(self):
        return self.scale * self.cell0

    @property
    def area(self):
        return float(np.linalg.det(self.cell))


class _VerletList:
    """Candidate pairs within ``2 R_max + skin``, rebuilt when particles have moved."""

    def __init__(self, state: EnthalpyState, skin: float):
        self.skin = skin
        self.rmax = float(state.radii.max())
        self.build(state)

    def build(self, state):
        cut = 2.0 * self.rmax + self.skin
        cut = min(cut, 0.499 * cell_heights(state.cell).min())
        self.i, self.j, self.shift = neighbour_pairs(state.x, state.cell, cut)
        self.cut = cut
        self.x_ref = state.x.copy()
        self.scale_ref = state.scale
        self.builds = getattr(self, "builds", 0) + 1

    def update(self, state):
        ratio = state.scale / self.scale_ref
        moved = np.sqrt(((state.x - self.x_ref * ratio) ** 2).sum(axis=1)).max()
        # a pair's distance changes by at most 2*moved plus the affine change of the cutoff
        margin = self.cut * ratio - 2.0 * self.rmax
        if 2.0 * moved >= margin or ratio < 1.0 and self.cut * ratio < 2.0 * self.rmax:
            self.build(state)

    def contacts(self, state) -> Contacts:
        return contacts_from_pairs(state.x, state.radii, state.cell, state.law, self.i, self.j, self.shift)


def _forces(state, nl):
    """Particle forces (N,2), box force on lam, the contacts, current pressure."""
    c = nl.contacts(state)
    F = residual_forces(c, len(state.radii))
    area = state.area
    p_cur = float(np.sum(c.f * c.r)) / (2.0 * area)
    return F, 2.0 * area * (p_cur - state.pressure), c, p_cur


def fire(state: EnthalpyState, *, ftol: float, ptol: float, max_steps: int, dt0: float,
         skin: float, progress=None) -> dict:
    """Relax ``state`` in place with FIRE until ``max |F| <= ftol`` and ``|p/p0 - 1| <= ptol``.

    Returns a dict with ``steps``, ``converged``, ``max_force``, ``pressure``.
    """
    n = len(state.radii)
    mbox = n * (2.0 * float(state.radii.mean())) ** 2
    sq = np.sqrt(mbox)
    nl = _VerletList(state, skin)
    v = np.zeros((n, 2))
    vb = 0.0  # velocity of zeta = sqrt(mbox) * lam
    dt, dtmax, dtmin = dt0, 10.0 * dt0, 0.02 * dt0
    alpha0, alpha = 0.1, 0.1
    n_pos, n_delay = 0, 20
    F, Fb, c, p_cur = _forces(state, nl)
    Fb /= sq
    fmax = np.inf
    for step in range(1, max_steps + 1):
        P = np.vdot(F, v) + Fb * vb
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
            state.scale *= np.exp(-0.5 * dt * vb / sq)
            v[:] = 0.0
            vb = 0.0
        v += dt * F
        vb += dt * Fb
        vnorm = np.sqrt(np.vdot(v, v) + vb * vb)
        fnorm = np.sqrt(np.vdot(F, F) + Fb * Fb)
        if fnorm > 0.0:
            v = (1.0 - alpha) * v + alpha * (vnorm / fnorm) * F
            vb = (1.0 - alpha) * vb + alpha * (vnorm / fnorm) * Fb
        dlam = dt * vb / sq
        ex = np.exp(dlam)
        state.x *= ex
        state.x += dt * v
        state.scale *= ex
        nl.update(state)
        F, Fb, c, p_cur = _forces(state, nl)
        Fb /= sq
        if step % 20 == 0:
            fmax = np.sqrt((F**2).sum(axis=1)).max()
            perr = abs(p_cur / state.pressure - 1.0)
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

    Variables are the reduced centres ``x e^-lam`` and ``zeta = sqrt(N <d>^2) lam``
    (the same mass weighting as FIRE). Near jamming this needs ~10-20x fewer
    force evaluations than FIRE for the same residual (measured: N = 1000,
    p = 1e-3 -> 1e-4, 3.6e3 evaluations against 9.1e4 FIRE steps). Stops at
    ``max |F| <= ftol`` (and the pressure within ``ptol``) or when the
    enthalpy no longer decreases in float64.
    """
    import scipy.optimize as so

    n = len(state.radii)
    sq = np.sqrt(n * (2.0 * float(state.radii.mean())) ** 2)
    nl = _VerletList(state, skin)
    x_ref, L_ref = state.x.copy(), state.scale
    count = [0]

    class _Done(Exception):
        pass

    def fg(q):
        count[0] += 1
        ex = np.exp(q[-1] / sq)
        state.scale = L_ref * ex
        state.x = q[:-1].reshape(-1, 2) * ex
        nl.update(state)
        c = nl.contacts(state)
        F = residual_forces(c, n)
        area = state.area
        fr = float(np.sum(c.f * c.r))
        H = float(c.energy.sum()) + state.pressure * area
        if count[0] % 20 == 0 or count[0] >= max_steps:
            fmax = np.sqrt((F**2).sum(axis=1)).max()
            perr = abs(fr / (2.0 * area) / state.pressure - 1.0)
            if progress is not None:
                progress(count[0], fmax, perr)
            if (fmax <= ftol and perr <= ptol) or count[0] >= max_steps:
                raise _Done
        return H, np.r_[(-F * ex).ravel(), (2.0 * state.pressure * area - fr) / sq]

    q0 = np.r_[x_ref.ravel(), 0.0]
    # L-BFGS-B's small BLAS calls run 20x slower with threads on a busy 2-core
    # machine (measured: 0.14 s vs 0.007 s per iteration at N = 1e4)
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        try:
            so.minimize(fg, q0, jac=True, method="L-BFGS-B",
                        options=dict(maxiter=max_steps, maxfun=max_steps, gtol=0.0, ftol=0.0, maxcor=20))
        except _Done:
            pass
    state.x = np.array(state.x)
    F, Fb, c, p_cur = _forces(state, nl)
    fmax = np.sqrt((F**2).sum(axis=1)).max()
    perr = abs(p_cur / state.pressure - 1.0)
    return {"steps": count[0], "converged": bool(fmax <= ftol and perr <= ptol), "max_force": fmax,
            "pressure": p_cur, "neighbour_builds": nl.builds}


class _RattlersStuck(Exception):
    """Rattlers could not be freed: the state is not near a minimum yet."""


def free_rattlers(state: EnthalpyState, c: Contacts, rattler: np.ndarray, max_passes: int = 200) -> Contacts:
    """Move rattlers (mask) out of every overlap, in place, so they carry no force.

    Raises ``_RattlersStuck`` if they are still overlapping after ``max_passes``.
    Each pass moves every rattler so as to clear its overlaps plus a margin of
    1e-9 <R> (least squares over its contacts); non-rattlers do not move. Returns the
    contacts after the moves (searched afresh).
    """
    n = len(state.radii)
    margin = 1e-9 * float(state.radii.mean())
    law = state.law
    rng = np.random.default_rng(12345)  # fixed: jam stays reproducible
    for _ in range(max_passes):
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
        lim = 10.0 * worst
        big = np.sqrt((dx**2).sum(axis=1)) > lim
        dx[big] *= (lim[big] / np.sqrt((dx[big] ** 2).sum(axis=1)))[:, None]
        stuck = np.zeros(n, bool)
        stuck[movers] = np.abs(np.linalg.det(A[movers])) < 1e-6 * np.trace(A[movers], axis1=1, axis2=2) ** 2
        stuck &= np.bincount(own, minlength=n) > 1
        dx[stuck] += rng.normal(size=(int(stuck.sum()), 2)) * worst[stuck, None]
        state.x += dx
        c = find_contacts(state.x, state.radii, state.cell, law)
    raise _RattlersStuck


def _all_contacts(state):
    return find_contacts(state.x, state.radii, state.cell, state.law)


def _gradient(state, c):
    """Gradient of H: particle part (N,2) and box part (scalar), and the pressure."""
    n = len(state.radii)
    area = state.area
    p_cur = float(np.sum(c.f * c.r)) / (2.0 * area)
    gb = 0.0 if state.fixed_box else 2.0 * area * (state.pressure - p_cur)
    return -residual_forces(c, n), gb, p_cur


def _balance_floor(state, c):
    return balance_floor(c, state.x) if len(c) else 0.0


def _relative_residual(state, c, g, gb):
    """max net force / mean contact force, or the relative pressure error if larger."""
    if not len(c) or not len(g):
        return np.inf
    fres = np.sqrt((g**2).sum(axis=1)).max() / float(c.f.mean())
    if state.fixed_box:
        return fres
    p_cur = state.pressure - gb / (2.0 * state.area)
    return max(fres, abs(p_cur / state.pressure - 1.0))


def newton(state: EnthalpyState, *, rtol: float = 1e-15, max_iter: int = 50) -> dict:
    """Polish ``state`` in place by Newton–Raphson on the enthalpy.

    Each step solves the bordered system on the current non-rattlers, damped
    Levenberg–Marquardt style until the step satisfies Armijo's condition on
    the enthalpy (the damping relaxes again after each success, so the final
    steps are pure Newton); once the predicted decrease falls below the
    enthalpy's round-off, a step is accepted only if it lowers the gradient
    norm, and the iteration ends when that no longer happens (the float64
    floor) or the relative residual reaches ``rtol``.

    Returns a dict with ``converged`` (False: the step was not a descent
    direction, or the line search failed far from the round-off floor — the
    caller should relax further), ``iterations``, ``residual`` (max net force
    over mean contact force, or relative pressure error), ``history``,
    ``seconds``.
    """
    t0 = time.perf_counter()
    n = len(state.radii)
    state.x = centred_images(state.x, state.cell)  # halves the float64 floor (exact shift)
    c = _all_contacts(state)
    history = []
    converged = False
    it = 0
    mbox = n * (2.0 * float(state.radii.mean())) ** 2
    mu, mu0 = 0.0, 1e-8 * float(np.median(c.k)) if len(c) else 0.0
    for it in range(1, max_iter + 1):
        rattler = find_rattlers(c.i, c.j, c.n, n)
        try:
            c = free_rattlers(state, c, rattler)
        except _RattlersStuck:
            break  # not near a minimum yet: the caller relaxes further
        g, gb, _ = _gradient(state, c)
        history.append(_relative_residual(state, c, g[~rattler], gb))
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
        # coupling to the isotropic box strain: K_c d = k r n per contact
        cvec = strain_coupling(back, dof) @ np.array([1.0, 1.0, 0.0])
        h = float(np.sum(back.k * back.r**2)) + 2.0 * state.pressure * area
        if state.fixed_box:
            A = H.tocsc()
            grad = g[free_pin].ravel()
        else:
            A = sp.bmat([[H, sp.csr_matrix(cvec[:, None])], [sp.csr_matrix(cvec[None, :]), sp.csr_matrix([[h]])]],
                        format="csc")
            grad = np.r_[g[free_pin].ravel(), gb]
        # Levenberg–Marquardt damping (mass-weighted like FIRE): near jamming the
        # gradient lies mostly in a few soft, anharmonic modes along which the
        # full Newton step overshoots; damping shortens those components while
        # the stiff ones still converge quadratically.
        damp = np.ones(A.shape[0])
        if not state.fixed_box:
            damp[-1] = mbox
        x0, s0 = state.x.copy(), state.scale
        # enthalpy changes as dU + p dA: the p A term itself (>> U near jamming)
        # would drown the decrease in round-off
        U0, A0 = float(c.energy.sum()), state.area
        gnorm0 = float(np.vdot(grad, grad))
        accepted = False
        for attempt in range(40):
            try:
                sol = spla.splu((A + sp.diags(mu * damp)).tocsc()).solve(-grad)
            except RuntimeError:  # exactly singular: floppy backbone
                sol = np.full_like(grad, np.nan)
            decrease = -float(grad @ sol)
            if not np.all(np.isfinite(sol)) or decrease <= 0.0:
                mu = max(4.0 * mu, mu0)
                continue
            roundoff = decrease < 1e3 * np.finfo(float).eps * U0
            y = np.zeros((n, 2))
            y[free_pin] = sol[: 2 * int(free_pin.sum())].reshape(-1, 2)
            lam = 0.0 if state.fixed_box else sol[-1]
            state.x = (1.0 + lam) * x0 + y
            state.scale = s0 * (1.0 + lam)
            # rattlers stay put in the trial, and a backbone particle may touch one; those
            # contacts are not part of the enthalpy the step minimises (the rattler moves
            # out of the way at the next iteration), so they must not veto the step
            c_try = _all_contacts(state)
            c_try = c_try.select(~(rattler[c_try.i] | rattler[c_try.j]))
            if roundoff:
                g2, gb2, _ = _gradient(state, c_try)
                accepted = float(np.vdot(g2[free_pin], g2[free_pin]) + gb2**2) < gnorm0
            else:
                dH = float(c_try.energy.sum()) - U0 + state.pressure * A0 * ((1.0 + lam) ** 2 - 1.0)
                accepted = dH <= -1e-4 * decrease
            if accepted or (roundoff and attempt >= 3):
                break
            mu = max(4.0 * mu, mu0)
        if not accepted:
            state.x, state.scale = x0, s0
            break
        c = c_try
        mu = mu / 8.0 if mu > 8.0 * mu0 else 0.0
    c = _all_contacts(state)
    rattler = find_rattlers(c.i, c.j, c.n, n)
    try:
        c = free_rattlers(state, c, rattler)
    except _RattlersStuck:
        converged = False
    g, gb, _ = _gradient(state, c)
    res = _relative_residual(state, c, g[~rattler], gb)
    return {"converged": converged or res <= max(rtol, 10.0 * _balance_floor(state, c)), "iterations": it, "residual": res, "history": history,
            "seconds": time.perf_counter() - t0}


def polish(packing, *, fixed_box: bool = True, rtol: float = 1e-15):
    """Newton-polish a packing that is already near a minimum; returns a new Packing.

    ``fixed_box=True`` minimises the energy in the packing's own cell (e.g.
    after applying a finite strain); ``False`` minimises the enthalpy at the
    packing's current pressure with the cell scale free.
    """
    from .packing import Packing

    state = EnthalpyState(x=np.array(packing.positions), scale=1.0, cell0=np.array(packing.cell),
                          radii=np.array(packing.radii), law=packing.contact_law,
                          pressure=float(packing.pressure), fixed_box=fixed_box)
    info = newton(state, rtol=rtol)
    if not info["converged"]:
        raise JammingError("Newton polishing did not converge (is the packing near a minimum?)",
                           residual=info["residual"])
    box = state.cell if np.asarray(packing.box).shape == (2, 2) else np.diag(state.cell).copy()
    return Packing(positions=state.x, radii=packing.radii, box=box, law=packing.law, alpha=packing.alpha,
                   epsilon=packing.epsilon, metadata=dict(packing.metadata))

"""FIRE relaxation of an enthalpy state (Bitzek et al. 2006, with the FIRE 2.0 restart of Guénolé et al. 2020).

Its dot products are the compiled fixed-order sums of :mod:`granresp.core.compiled`, not BLAS,
so the trajectory is the same on every machine.

FIRE works in mass-weighted coordinates: particles have unit mass and each box
variable the mass ``N <d>^2``, which puts the box's vibration frequency
(stiffness ~ sum k r^2) among the particles' (~ z k).
"""

from __future__ import annotations

import numpy as np

from ..core import compiled
from .state import EnthalpyState, RelaxResult, VerletList, apply_box, box_basis, forces

__all__ = ["fire"]


def _dot(a, b):
    return compiled.dot(np.ravel(a), np.ravel(b))


def fire(
    state: EnthalpyState, *, ftol: float, ptol: float, max_steps: int, dt0: float, skin: float, progress=None
) -> RelaxResult:
    """Relax ``state`` in place with FIRE until ``max |F| <= ftol`` and the stress error is within ``ptol``.

    Parameters
    ----------
    state : EnthalpyState
        Relaxed in place (centres, and the box variables of its mode).
    ftol : float
        Largest net force on a particle (absolute, force).
    ptol : float
        Relative stress error (:func:`~granresp.jamming.state.stress_error`):
        ``|p/p0 - 1|`` in the isotropic mode.
    max_steps : int
        MD step budget.
    dt0 : float
        Initial time step; FIRE keeps it within ``[0.02 dt0, 10 dt0]``
        (x 1.1 per step after more than 20 consecutive downhill steps, halved on an uphill one).
    skin : float
        Verlet-list skin (length).
    progress : callable, optional
        Called as ``progress(step, max_force, stress_error)`` every 20 steps.

    Returns
    -------
    RelaxResult
        ``steps``, ``converged``, ``max_force``, ``pressure``, ``neighbour_builds``.
        Convergence is tested every 20 steps.
    """
    n = len(state.radii)
    mbox = n * (2.0 * float(state.radii.mean())) ** 2
    sq = np.sqrt(mbox)
    nl = VerletList(state, skin)
    E = box_basis(state)
    v = np.zeros((n, 2))
    vb = np.zeros(len(E))  # velocities of zeta = sqrt(mbox) * (box variables)
    dt, dtmax, dtmin = dt0, 10.0 * dt0, 0.02 * dt0
    alpha0, alpha = 0.1, 0.1
    n_pos, n_delay = 0, 20
    F, Fb, _, p_cur, perr = forces(state, nl)
    Fb /= sq
    fmax = np.inf
    for step in range(1, max_steps + 1):
        P = _dot(F, v) + _dot(Fb, vb)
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
                apply_box(state, E, -0.5 * dt * vb / sq)
            else:
                state.scale *= float(np.exp(-0.5 * dt * vb[0] / sq))
            v[:] = 0.0
            vb[:] = 0.0
        v += dt * F
        vb += dt * Fb
        vnorm = np.sqrt(_dot(v, v) + _dot(vb, vb))
        fnorm = np.sqrt(_dot(F, F) + _dot(Fb, Fb))
        if fnorm > 0.0:
            v = (1.0 - alpha) * v + alpha * (vnorm / fnorm) * F
            vb = (1.0 - alpha) * vb + alpha * (vnorm / fnorm) * Fb
        if state.shear:
            apply_box(state, E, dt * vb / sq)
        else:
            ex = float(np.exp(dt * vb[0] / sq))
            state.x *= ex
            state.scale *= ex
        state.x += dt * v
        nl.update(state)
        F, Fb, _, p_cur, perr = forces(state, nl)
        Fb /= sq
        if step % 20 == 0:
            fmax = float(np.sqrt(compiled.max_row_norm2(F)))
            if progress is not None:
                progress(step, fmax, perr)
            if fmax <= ftol and perr <= ptol:
                return RelaxResult(
                    steps=step, converged=True, max_force=fmax, pressure=p_cur, neighbour_builds=nl.builds
                )
    fmax = float(np.sqrt(compiled.max_row_norm2(F)))
    return RelaxResult(steps=max_steps, converged=False, max_force=fmax, pressure=p_cur, neighbour_builds=nl.builds)

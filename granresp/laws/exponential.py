"""A non-power-law contact, the paper's outlook (ii): ``f ∝ exp(-(delta/s)^(1-beta))``, ``beta > 1``.

Ellenbroek et al. (PRL 97, 258001 (2006)) close by asking "what happens for non-power-law
contact interactions such as f ∼ exp(−δ^(1−β)) with β > 1? Our analysis suggests
Δz ∼ δ^(β/2)": here ``k/f = (beta - 1) x / delta`` with ``x = u^(1-beta)``, ``u = delta/s``,
so the ratio ``f/(k delta) = u^beta / (beta - 1)`` that the paper's argument sets equal
to ``Δz^2`` is a power of the overlap again.

Law (``s = R_i + R_j``, ``u = delta / s`` the relative overlap, ``x = u^(1-beta)``)::

    f = eps exp(x_ref - x),          x_ref = delta_ref^(1-beta)
    k = df/ddelta = f (beta - 1) x / delta
    V = int_0^delta f = eps s e^x_ref Gamma(a, x) / (beta - 1),   a = -1/(beta - 1) < 0
      = f delta S(a, x) / (beta - 1),                        S = e^x x^-a Gamma(a, x)

(``x^a = u``). ``S`` is the scaled upper incomplete gamma function of
:mod:`granresp.laws.incgamma` (a continued fraction, or a quadrature below
``x = 8``; ~1e-15 relative), so the energy never forms ``e^-x`` alone.

Scale. The force scale of ``exp(-x)`` is arbitrary, and unscaled it is useless:
at ``u = 1e-3`` and ``beta = 2`` a force is ``e^-1000``, and squared forces
underflow in the minimisers' dot products already at ``x ≈ 354``. The law is
therefore scaled to a reference overlap ``delta_ref`` (relative, like ``u``):
a contact at ``u = delta_ref`` carries the force ``eps``. :func:`granresp.jam`
at a pressure of order ``eps / <d>`` then gives contacts near ``delta_ref``, so
the jamming ladder runs in the typical overlap, not in decades of ``p``
(:meth:`Exponential.ladder`: the reference rescaled by factors of 2 in ``x_ref``).

Representable range. ``exp(x_ref - x)`` overflows for ``x_ref - x > 709``, and its
square (in the minimisers' dot products) for ``x_ref - x > 354`` (overlaps far *above*
the reference): an overlap beyond ``x_ref - x = 354`` (:data:`X_OVERFLOW`) is refused
with an error naming the limit ``u_max``, never returned as inf. Below the reference the force
underflows smoothly, and there is no sharp contact: the contact criterion
(:attr:`Exponential.contact_floor`) counts a pair as a contact only if its force exceeds
``1e-12 eps`` (:data:`CONTACT_FLOOR`), 1/100 of the force balance a jam demands
(1e-10 of the mean contact force, typical forces being ``~eps`` at a pressure of order
``eps / <d>``). A weaker pair cannot be told from no contact by that force balance — a
contact ``1e-300`` weaker than its neighbours is invisible to it, and so is one
``1e-13`` weaker — and its stiffness is as small (``k/f = (beta - 1) x / delta`` grows only
as a power of the overlap), so it changes the dynamical matrix by ~1e-12 relative. Without
the criterion a particle would be held by pairs
carrying ``1e-46 eps``: a "rattler" whose cage overlaps it everywhere, which no move can
free (measured: jams at beta = 2 and 3 stalled so, with the float64 round-off
``2^-53 eps`` as the floor). The criterion is a fixed force, not one relative to the
packing's mean, so a pair is a contact or not whatever subset of the packing is searched. Overlaps
then need not vanish: a rattler may overlap a neighbour by a finite ``delta`` at a
force of ``1e-46``, as a real soft sphere would. The law's condition number ``d ln f / d ln delta =
(beta - 1) x`` is intrinsic: an overlap known to ``eps_u`` relative gives the
force to ``(beta - 1) x eps_u``.

Units: pressures and moduli in ``eps / <d>`` (a force per length; ``eps`` is a
force), forces in ``eps``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba.extending import register_jitable

from .base import Law, OutOfRangeError, Parameter
from .incgamma import scaled_upper_gamma

__all__ = ["Exponential"]

#: largest ``x_ref - x`` refused nowhere: ``e^354`` is about the largest force whose square (the
#: minimisers' dot products) float64 still represents (e^709.78 is the largest double)
X_OVERFLOW = 354.0
#: the jamming ladder starts from a reference with ``x_ref <= X_START`` (random starts have
#: ``u ~ 0.1``: forces at most ~e^30 times the target's) and doubles ``x_ref`` per rung
X_START = 100.0
#: ... and with overlaps no smaller than U_START: one rung does not shrink the random start's
#: overlaps (~0.1-0.3) by more than ~10x (measured: beta = 1.5 at delta_ref = 1e-4 from a single
#: rung at x_ref = 100 never formed a backbone in 200 000 L-BFGS steps, 4 of 4 seeds at N = 1e3)
U_START = 0.02
X_RATIO = 2.0
#: a pair whose force is not above this times ``eps`` is no contact: 1/100 of the force balance
#: a jam demands (``granresp.jamming.protocol.BALANCE_TOL`` = 1e-10 of the mean contact force).
#: Not lower: at 1e-14, backbones kept contacts of 1.2e-14 eps whose stiffnesses made the
#: dynamical matrix numerically singular (smallest pivot / diagonal 5.3e-14; measured: beta = 2,
#: delta_ref = 1e-2, N = 1e3, seed 6 of 10 — none of 10 at 1e-12)
CONTACT_FLOOR = 1e-12


@register_jitable
def pair_constant(ri, rj, params):
    return ri + rj


@register_jitable
def pair(delta, c, params):
    if delta <= 0.0:
        return 0.0, 0.0, 0.0
    beta, eps, uref = params[0], params[1], params[2]
    x = (delta / c) ** (1.0 - beta)
    f = eps * np.exp(uref ** (1.0 - beta) - x)
    k = f * (beta - 1.0) * x / delta
    e = f * delta * scaled_upper_gamma(-1.0 / (beta - 1.0), x) / (beta - 1.0)
    return f, e, k


@dataclass(frozen=True)
class Exponential(Law):
    """``f = eps exp(delta_ref^(1-beta) - (delta/s)^(1-beta))`` (module docstring)."""

    beta: float = 2.0
    epsilon: float = 1.0
    delta_ref: float = 1e-2

    name = "exponential"
    summary = "f = eps exp(delta_ref^(1-beta) - (delta/s)^(1-beta)), the paper's outlook (ii)"
    parameters = (
        Parameter("beta", 2.0, "the exponent, f ~ exp(-u^(1-beta)), > 1", lo=1.0),
        Parameter("epsilon", 1.0, "the force at the reference overlap", lo=0.0),
        Parameter("delta_ref", 1e-2, "the reference relative overlap delta/(R_i + R_j)", lo=0.0, hi=1.0),
    )
    stress_label = "eps / <d>"
    force_label = "eps"
    pair = pair
    pair_constant = pair_constant

    @property
    def contact_floor(self) -> float:
        """``CONTACT_FLOOR eps``: a pair carrying less is no contact (module docstring)."""
        return CONTACT_FLOOR * self.epsilon

    @property
    def x_ref(self) -> float:
        return self.delta_ref ** (1.0 - self.beta)

    @property
    def u_max(self) -> float:
        """The largest relative overlap the law accepts (``x_ref - x <= X_OVERFLOW``)."""
        x = self.x_ref - X_OVERFLOW
        return np.inf if x <= 0.0 else x ** (1.0 / (1.0 - self.beta))

    def check_representable(self, f, e, k, delta):
        ok = np.isfinite(f) & np.isfinite(e) & np.isfinite(k) & (f <= self.epsilon * np.exp(X_OVERFLOW))
        if np.all(ok):
            return
        bad = int(np.flatnonzero(~ok)[0])
        raise OutOfRangeError(
            f"contact law 'exponential' (beta = {self.beta:g}, delta_ref = {self.delta_ref:g}): the overlap "
            f"{delta[bad]:.6g} is beyond the representable range — forces exp(x_ref - x) (and their squares) "
            "overflow float64 above "
            f"delta/(R_i + R_j) = u_max = {self.u_max:.6g}; rescale the law (a larger delta_ref)"
        )

    def overlap_at_force(self, f, ri, rj):
        """The overlap carrying force ``f`` (arrays broadcast; closed form)."""
        x = self.x_ref - np.log(np.asarray(f, float) / self.epsilon)
        u = np.where(x > 0.0, np.maximum(x, 1e-300) ** (1.0 / (1.0 - self.beta)), 1.0)
        return u * (np.asarray(ri, float) + np.asarray(rj, float))

    def stiffness_log_slope(self, delta, ri, rj):
        delta = np.asarray(delta, float)
        x = (delta / (np.asarray(ri, float) + np.asarray(rj, float))) ** (1.0 - self.beta)
        return np.abs((self.beta - 1.0) * x - self.beta) / delta

    def ladder(self) -> tuple:
        """The laws a jam passes through to this one: ``x_ref`` up by factors of 2 from at most
        ``min(X_START, U_START^(1-beta))``.

        Each rung is this law rescaled (``delta_ref`` rounded to 12 digits, so a rung is a
        law a user would type); the configuration of one rung, dilated to the next one's
        pressure, starts the next, with forces within ``~e^(±6)`` of each other
        (``(beta - 1) 2^(beta/(beta-1))`` in ``x``).
        """
        xs = [self.x_ref]
        start = min(X_START, U_START ** (1.0 - self.beta))
        while xs[-1] > start:
            xs.append(xs[-1] / X_RATIO)
        rungs = [float(f"{x ** (1.0 / (1.0 - self.beta)):.12g}") for x in reversed(xs[1:])]
        return tuple(self.replace(delta_ref=u) for u in rungs) + (self,)

    def pressure_unit(self, mean_radius):
        return self.epsilon / (2.0 * mean_radius)

"""Jammed packings at a target pressure: ``jam`` and ``jam_series``.

Protocol: random centres in a square cell at packing fraction ``phi0``,
enthalpy ``U + pA`` minimised with the cell scale free (L-BFGS or FIRE), then
Newton–Raphson polishing with the sparse Hessian to round-off force balance.
Low pressures are reached down a ladder of decades from ``start_pressure``,
one configuration decompressed rung by rung (each rung relaxed and polished),
which is both faster and closer to how pressure series are made than
compressing a gas directly to a tiny pressure.

Units: radii are normalised to mean diameter ``<d> = 1``; pressures given to
and reported by these functions are *reduced*, in the law's natural unit
(``E* <R>`` for ``"hertz"``, ``eps/<d>^2`` for ``"ohern"``,
``eps <d>^(alpha-2)`` for ``"overlap"``) — see ``Packing.reduced_pressure``.
"""

from __future__ import annotations

import time

import numpy as np

from .errors import JammingError
from .laws import make_law
from .minimize import EnthalpyState, fire, lbfgs, newton
from .packing import Packing

__all__ = ["jam", "jam_series", "make_radii"]

#: acceptance: relative pressure error, and max net force / mean contact force; the
#: latter is raised to ``FLOOR_FACTOR x Packing.balance_floor`` where float64 cannot do
#: better (small overlaps in large cells, e.g. N = 1e4 at p = 1e-6)
PRESSURE_TOL = 1e-6
BALANCE_TOL = 1e-10
FLOOR_FACTOR = 5.0
#: the first-order stage (L-BFGS or FIRE) hands over to Newton at this relative residual
FIRE_FTOL = 1e-5


def make_radii(n: int, polydispersity="uniform", width: float = 0.2, rng=None) -> np.ndarray:
    """Radii normalised to mean diameter 1.

    Parameters
    ----------
    polydispersity : {"uniform", "bidisperse"} or float
        ``"uniform"``: radii uniform in ``[1 - width, 1 + width]`` times the mean
        (the paper's kind); a float is taken as that ``width``.
        ``"bidisperse"``: 50:50 mixture with radius ratio 1:1.4.
    """
    rng = np.random.default_rng(rng)
    if isinstance(polydispersity, (int, float)) and not isinstance(polydispersity, bool):
        width, polydispersity = float(polydispersity), "uniform"
    if polydispersity == "uniform":
        if not 0.0 <= width < 1.0:
            raise ValueError(f"polydispersity width must be in [0, 1), got {width}")
        r = rng.uniform(1.0 - width, 1.0 + width, n)
    elif polydispersity == "bidisperse":
        r = np.where(rng.permutation(n) < n // 2, 1.0, 1.4)
    else:
        raise ValueError(f"polydispersity must be 'uniform', 'bidisperse' or a width, got {polydispersity!r}")
    return r * (0.5 / r.mean())


def _typical_stiffness(law, radii, pressure_abs):
    """Stiffness of a contact carrying the typical force at this pressure (sets FIRE's dt)."""
    R = float(radii.mean())
    f = 0.75 * pressure_abs * 2.0 * R  # f ~ p <d> in 2D at phi ~ 0.85, z ~ 4
    d1 = 1e-2 * R
    delta = d1 * (f / float(law.force(d1, R, R))) ** (1.0 / (law.alpha - 1.0))
    return float(law.stiffness(delta, R, R))


def _relax(state, law, *, ftol, max_steps, progress, label, minimizer):
    kt = _typical_stiffness(law, state.radii, state.pressure)
    ftyp = 0.75 * state.pressure * 2.0 * float(state.radii.mean())
    bar = None
    if progress:
        from tqdm.auto import tqdm

        bar = tqdm(total=max_steps, desc=label, leave=False, unit="step")

        def cb(step, fmax, perr):
            bar.n = step
            bar.set_postfix(F=f"{fmax / ftyp:.1e}", dp=f"{perr:.1e}", refresh=False)
            bar.update(0)
    else:
        cb = None
    try:
        skin = 0.3 * float(state.radii.mean())
        if minimizer == "lbfgs":
            info = lbfgs(state, ftol=ftol * ftyp, ptol=ftol, max_steps=max_steps, skin=skin, progress=cb)
        else:
            info = fire(state, ftol=ftol * ftyp, ptol=ftol, max_steps=max_steps, dt0=0.1 / np.sqrt(kt),
                        skin=skin, progress=cb)
    finally:
        if bar is not None:
            bar.close()
    return info


def _polish(state, law, target, *, max_steps, progress, label, protocol, minimizer):
    t0 = time.perf_counter()
    # The first-order stage hands over to Newton; if Newton is not yet in the basin of a
    # minimum, it goes on to a 100x tighter residual and Newton tries again.
    ftol, steps = FIRE_FTOL, 0
    while True:
        finfo = _relax(state, law, ftol=ftol, max_steps=max_steps - steps, progress=progress, label=label,
                       minimizer=minimizer)
        steps += finfo["steps"]
        ninfo = newton(state)
        if ninfo["converged"] or ftol < 1e-13 or steps >= max_steps:
            break
        ftol *= 1e-2
    finfo["steps"] = steps
    cell = state.cell
    box = np.diag(cell).copy() if cell[0, 1] == 0.0 and cell[1, 0] == 0.0 else cell
    packing = Packing(positions=state.x, radii=state.radii, box=box, law=law.name, alpha=law.alpha,
                      epsilon=law.epsilon)
    perr = abs(packing.reduced_pressure / target - 1.0)
    rel = packing.relative_residual
    floor = packing.balance_floor
    tol = max(BALANCE_TOL, FLOOR_FACTOR * floor) if np.isfinite(floor) else BALANCE_TOL
    if not len(packing.backbone):
        raise JammingError(f"could not jam at p = {target:g}: no rigid backbone formed (all particles "
                           f"are rattlers; the first-order stage took {finfo['steps']} steps)", residual=perr)
    if not (perr <= PRESSURE_TOL and rel <= tol):
        raise JammingError(
            f"could not balance the packing at p = {target:g}: relative pressure error {perr:.2e} "
            f"(tolerance {PRESSURE_TOL:g}), max net force / mean contact force {rel:.2e} "
            f"(tolerance {tol:.2g}); {minimizer} took {finfo['steps']} evaluations "
            f"(converged={finfo['converged']}), Newton {ninfo['iterations']} iterations",
            residual=max(perr, rel),
        )
    rattler_force = packing.contacts.f[packing.rattlers[packing.contacts.i] | packing.rattlers[packing.contacts.j]]
    if rattler_force.size and rattler_force.max() > 0:
        raise JammingError("a rattler still carries force after polishing", residual=float(rattler_force.max()))
    meta = dict(protocol)
    meta.update(target_pressure=target, relax_steps=finfo["steps"], newton_iterations=ninfo["iterations"],
                relative_residual=rel, balance_floor=packing.balance_floor, seconds=time.perf_counter() - t0)
    return packing.replace(metadata=meta)


def _check_args(n, pressures):
    if int(n) != n or n < 16:
        raise ValueError(f"n must be an integer >= 16 (periodic cell must hold a neighbourhood), got {n}")
    p = np.asarray(pressures, dtype=float)
    if p.size == 0:
        raise ValueError("no target pressure given")
    if not np.all(np.isfinite(p)) or np.any(p <= 0):
        raise ValueError(f"target pressures must be finite and > 0, got {p.tolist()}")
    return p


def jam_series(n: int, pressures, law: str = "hertz", seed: int = 0, polydispersity="uniform",
               alpha: float | None = None, epsilon: float = 1.0, phi0: float = 0.9,
               max_steps: int = 200_000, minimizer: str = "lbfgs", progress: bool = False) -> list[Packing]:
    """One configuration decompressed down a ladder of pressures, every rung polished.

    Parameters
    ----------
    n : int
        Number of particles (>= 16).
    pressures : sequence of float
        Target reduced pressures (any order; they are visited from the highest
        down, and returned in the order given).
    law, alpha, epsilon :
        Contact law (see :mod:`granresp.laws`).
    seed : int
        Seed of radii and initial positions: the same seed gives the same packings.
    polydispersity : {"uniform", "bidisperse"} or float
        See :func:`make_radii`.
    phi0 : float
        Packing fraction of the random start.
    max_steps : int
        Force-evaluation budget per rung of the first-order stage.
    minimizer : {"lbfgs", "fire"}
        First-order stage before Newton (L-BFGS is ~10x cheaper near jamming).

    Returns
    -------
    list of Packing, one per pressure, each with ``|p/p_target - 1| <= 1e-6``
    and ``max net force <= 1e-10 x mean contact force``.

    Raises
    ------
    JammingError
        When a rung cannot be balanced (carries the residual reached).
    """
    p = _check_args(n, pressures)
    n = int(n)
    if minimizer not in ("lbfgs", "fire"):
        raise ValueError(f"minimizer must be 'lbfgs' or 'fire', got {minimizer!r}")
    lawobj = make_law(law, alpha, epsilon)
    rng = np.random.default_rng(seed)
    radii = make_radii(n, polydispersity, rng=rng)
    L = np.sqrt(np.pi * np.sum(radii**2) / phi0)
    state = EnthalpyState(x=rng.uniform(0.0, L, (n, 2)), scale=L, cell0=np.eye(2), radii=radii,
                          law=lawobj, pressure=0.0)
    unit = lawobj.pressure_unit(float(radii.mean()))
    protocol = {"protocol": "granresp.jam_series", "seed": seed, "polydispersity": str(polydispersity),
                "phi0": phi0, "law": law}
    order = np.argsort(-p)
    out = [None] * len(p)
    for k in order:
        state.pressure = float(p[k]) * unit
        out[k] = _polish(state, lawobj, float(p[k]), max_steps=max_steps, progress=progress,
                         label=f"jam p={p[k]:.1e}", protocol=protocol, minimizer=minimizer)
    return out


def jam(n: int, pressure: float, law: str = "hertz", seed: int = 0, polydispersity="uniform",
        alpha: float | None = None, epsilon: float = 1.0, start_pressure: float = 1e-2,
        phi0: float = 0.9, max_steps: int = 200_000, minimizer: str = "lbfgs", progress: bool = False) -> Packing:
    """A jammed packing at a target reduced pressure.

    Below ``start_pressure`` the packing is made at ``start_pressure`` and
    decompressed by decades (see :func:`jam_series`); only the last rung is
    returned. Other parameters as for :func:`jam_series`.

    Examples
    --------
    >>> import granresp
    >>> p = granresp.jam(64, 1e-3, law="hertz", seed=1)
    >>> abs(p.reduced_pressure / 1e-3 - 1) < 1e-6
    True
    """
    p = float(_check_args(n, [pressure])[0])
    ladder = [p]
    if p < start_pressure:
        k = int(np.floor(np.log10(start_pressure / p) - 1e-9))
        ladder = [p * 10.0**m for m in range(k, 0, -1)] + [p]
    series = jam_series(n, ladder, law=law, seed=seed, polydispersity=polydispersity, alpha=alpha,
                        epsilon=epsilon, phi0=phi0, max_steps=max_steps, minimizer=minimizer, progress=progress)
    return series[-1]

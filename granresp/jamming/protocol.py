"""Jammed packings at a target pressure: ``jam`` and ``jam_series``.

Protocol: random centres in a square cell at packing fraction ``phi0``,
enthalpy ``U + pA`` minimised with the cell scale free (L-BFGS or FIRE, on
the compiled kernels of :mod:`granresp.core.compiled`), then
Newton–Raphson polishing with the sparse Hessian to round-off force balance
(where that stalls beside a saddle of the enthalpy, or balances the saddle
itself — a negative mode of the fixed-box dynamical matrix, counted from the
pivots of its sparse LU, or of the free cell's strains with the particles
relaxed, their Schur complement — a step down its negative mode and a new
relaxation; taken only then).
With ``box="shear"`` the whole cell shape is free as well (xx, yy and xy of
an upper-triangular cell), so the packing ends with ``sigma = -p I`` to
round-off and is stable to every strain of the cell: a *shear-stabilised*
packing (Dagois-Bohy et al., PRL 109, 095703, 2012). A fixed-shape cell can
instead leave a packing whose shear modulus is negative (it would shear
spontaneously if the cell let it).
Low pressures are reached down a ladder of decades (:func:`ladder`: from the
highest decade of the target below ``start_pressure``), one configuration
decompressed rung by rung (each rung relaxed and polished), which is both
faster and closer to how pressure series are made than compressing a gas
directly to a tiny pressure.

Units: radii are normalised to mean diameter ``<d> = 1``; pressures given to
and reported by these functions are *reduced*, in the law's natural unit
(``E* <R>`` for ``"hertz"``, ``eps/<d>^2`` for ``"ohern"``,
``eps <d>^(alpha-2)`` for ``"overlap"``) — see ``Packing.reduced_pressure``.
"""

from __future__ import annotations

import numbers
import time

import numpy as np
from threadpoolctl import threadpool_limits
from tqdm.auto import tqdm

from ..core import checks, compiled
from ..core.cell import neighbour_pairs, pair_vectors
from ..core.errors import JammingError
from ..core.packing import Packing
from ..laws import DEFAULT, Law, make_law
from ..laws.base import OutOfRangeError
from .fire import fire
from .lbfgs import lbfgs
from .newton import NEWTON_GROWTH, escape_saddle, negative_modes, newton
from .state import EnthalpyState, reduce_cell

__all__ = [
    "jam",
    "jam_series",
    "decompress",
    "ladder",
    "make_radii",
    "relax",
    "snap",
    "spatial_order",
    "BOX_MODES",
    "MINIMIZERS",
]

#: the cell's degrees of freedom during jamming: "isotropic" = the scale of a square
#: cell (shape fixed), "shear" = the whole shape (shear-stabilised)
BOX_MODES = ("isotropic", "shear")

#: the fewest particles :func:`jam` accepts (the CLI and the scenes use it too). The random start
#: must give every contact a unique periodic image: cell side L > 2 R_max / 0.499 with
#: L^2 = pi sum R^2 / phi0, i.e. R_max^2 / sum R^2 < 0.499^2 pi / (4 phi0) = 0.217 at phi0 = 0.9.
#: For the default radii (uniform ±20%) the worst draw (one radius at 1.2 x, the others at 0.8 x)
#: meets it from N = 10 (bidisperse: N >= 7), and a fixed-shape cell then jams at every law. A
#: shear-stabilised cell (box="shear") at high pressure can shear below the neighbour search's
#: limit (cell height > 2 x cutoff) when N is small: measured at p = 0.1 over 12 seeds, 3 laws and
#: both radius kinds, 20 of 60 failed at N = 10, 1 of 72 at N = 16, none of 240 at N = 20. Wider
#: radius distributions or a denser start can need more (:func:`jam_series` then says so).
MIN_N = 20

#: acceptance: relative pressure error, and max net force / mean contact force; the
#: latter is raised to ``FLOOR_FACTOR x Packing.balance_floor`` where float64 cannot do
#: better (small overlaps in large cells)
#: (measured: validation/benchmarks/RESULTS.md, section 'Float64 force balance of jammed packings')
PRESSURE_TOL = 1e-6
BALANCE_TOL = 1e-10
FLOOR_FACTOR = 5.0
#: the first-order stage (L-BFGS or FIRE) hands over to Newton at this relative residual
#: (measured: validation/benchmarks/RESULTS.md, section 'Jamming: compiled kernels and machine independence')
FIRE_FTOL = 1e-4
#: times a jam that stalls beside a saddle, or balances one, steps down its negative mode (only where
#: it would otherwise fail or return a saddle)
SADDLE_ESCAPES = 3
#: every rung starts from its configuration rounded to this grid (length, in <d>; a power of 2, so
#: the rounding is exact): see :func:`snap`
SNAP_GRID = 2.0**-20


def spatial_order(x, cell) -> np.ndarray:
    """A permutation (N,) putting the centres in boustrophedon order over bins of ~4 particles.

    Neighbours in space become neighbours in memory, which halves the pair
    loops' time at N = 1e5 and cuts it 3.5x at N = 1e6 (the centres of random
    order miss the caches). Computed from fractional coordinates formed
    explicitly (no BLAS), so it is the same on every machine; ties keep the
    index order.
    (measured: validation/benchmarks/RESULTS.md, section 'Jamming: compiled kernels and machine independence')
    """
    n = len(x)
    s = compiled.fractional2(np.ascontiguousarray(x, dtype=float), np.ascontiguousarray(cell, dtype=float))
    s = s - np.floor(s)
    nb = max(int(np.sqrt(n / 4.0)), 1)
    b0 = np.minimum((s[:, 0] * nb).astype(np.int64), nb - 1)
    b1 = np.minimum((s[:, 1] * nb).astype(np.int64), nb - 1)
    return np.argsort(b1 * nb + np.where(b1 % 2 == 1, nb - 1 - b0, b0), kind="stable")


def snap(state) -> None:
    """Round the centres and the cell of ``state`` to multiples of :data:`SNAP_GRID` (in place).

    What decides *which* minimum a rung reaches (the first-order stage) is
    compiled code summing in a fixed order, the same bits on every machine;
    Newton's polish, whose sparse LU calls BLAS, is not: its result differs
    between BLAS kernels in the last bits (~1e-15 <d>). A rung that started
    from those bits would amplify them into another packing down the ladder.
    Rounded to the grid, the polished packings of two machines give the same
    start unless a coordinate lies within their difference of a rounding
    boundary (a chance of ~ 2N x 1e-15 / 1e-6 per rung). The move, <= 5e-7
    <d>, is far below the change of the overlaps over a decade of pressure
    that the rung relaxes anyway.
    """
    q = 1.0 / SNAP_GRID
    state.x = np.round(state.x * q) / q
    if state.shear:
        state.cell0 = np.round(state.cell0 * state.scale * q) / q
        state.scale = 1.0
    else:
        state.scale = float(np.round(state.scale * q) / q)


def make_radii(n: int, polydispersity="uniform", width: float = 0.2, rng=None) -> np.ndarray:
    """Radii normalised to mean diameter 1.

    Parameters
    ----------
    n : int
        Number of particles.
    polydispersity : {"uniform", "bidisperse"} or float
        ``"uniform"`` (default): radii uniform in ``[1 - width, 1 + width]``
        times the mean (the paper's kind); a float is taken as that ``width``.
        ``"bidisperse"``: 50:50 mixture (``n // 2`` small) with radius ratio 1:1.4.
    width : float
        Half-width of the uniform distribution, in ``[0, 1)`` (default 0.2).
    rng : numpy Generator, int or None
        Passed to :func:`numpy.random.default_rng`.

    Returns
    -------
    (n,) float
        Radii with mean 0.5.
    """
    width = _check_polydispersity(polydispersity, width)
    rng = np.random.default_rng(rng)
    if width is None:
        r = np.where(rng.permutation(n) < n // 2, 1.0, 1.4)
    else:
        r = rng.uniform(1.0 - width, 1.0 + width, n)
    return r * (0.5 / r.mean())


def _check_polydispersity(polydispersity, width=0.2):
    """The uniform width, or None for "bidisperse"; ValueError naming the argument."""
    if isinstance(polydispersity, numbers.Real) and not isinstance(polydispersity, bool):
        width, polydispersity = float(polydispersity), "uniform"
    if isinstance(polydispersity, str) and polydispersity == "bidisperse":
        return None
    if not (isinstance(polydispersity, str) and polydispersity == "uniform"):
        raise ValueError(
            f"argument 'polydispersity' must be 'uniform', 'bidisperse' or a width in [0, 1), got {polydispersity!r}"
        )
    if not (isinstance(width, numbers.Real) and 0.0 <= float(width) < 1.0):
        raise ValueError(
            f"argument 'polydispersity': the width of the uniform radius distribution must be in [0, 1), got {width!r}"
        )
    return float(width)


def _typical_stiffness(law, radii, pressure_abs):
    """Stiffness of a contact carrying the typical force at this pressure (sets FIRE's dt)."""
    R = float(radii.mean())
    f = 0.75 * pressure_abs * 2.0 * R  # f ~ p <d> in 2D at phi ~ 0.85, z ~ 4
    return float(law.stiffness(law.overlap_at_force(f, R, R), R, R))


def _lbfgs(state, law, **kw):
    return lbfgs(state, **kw)


def _fire(state, law, **kw):
    # time step from the stiffest typical contact: 1/10 of its period
    return fire(state, dt0=0.1 / np.sqrt(_typical_stiffness(law, state.radii, state.pressure)), **kw)


#: the first-order minimisers of ``jam(..., minimizer=...)``: ``(state, law, *, ftol, ptol, max_steps, skin,
#: progress) -> RelaxResult``
MINIMIZERS = {"lbfgs": _lbfgs, "fire": _fire}


def relax(state, law, *, ftol, max_steps, progress, label, minimizer):
    """First-order relaxation of ``state`` in place (FIRE or L-BFGS) to ``ftol`` × the typical contact force.

    ``ftol`` is relative: forces to ``ftol`` times ``(3/4) p <d>`` and the
    pressure to a relative ``ftol``. ``progress``: None/False, or a tqdm bar
    (the caller's bar over the rungs) whose postfix shows ``label``, the
    largest net force relative to the typical contact force against its
    tolerance, and the relative pressure error. Returns the minimiser's result.

    Parameters
    ----------
    state : EnthalpyState
        The configuration, relaxed in place.
    law : Law
        The contact law.
    ftol : float
        Relative force (and pressure) tolerance.
    max_steps : int
        Force-evaluation budget.
    progress : tqdm bar or None or False
        Where to show the progress.
    label : str
        Shown in the progress bar's postfix (the rung).
    minimizer : {"lbfgs", "fire"}
        A key of :data:`MINIMIZERS`.

    Returns
    -------
    RelaxResult
        Steps, convergence, largest net force and pressure reached.
    """
    ftyp = 0.75 * state.pressure * 2.0 * float(state.radii.mean())
    cb = None
    if progress:
        bar = progress

        def cb(step, fmax, perr):
            bar.set_postfix_str(f"{label}: force {fmax / ftyp:.1e} -> {ftol:.0e}, pressure {perr:.1e}", refresh=False)
            bar.update(0)  # redraws at tqdm's own rate

    skin = 0.3 * float(state.radii.mean())
    return MINIMIZERS[minimizer](state, law, ftol=ftol * ftyp, ptol=ftol, max_steps=max_steps, skin=skin, progress=cb)


def _polish(state, law, target, **kw):
    """:func:`_polish_in_range`; a jam that strays beyond the law's representable overlaps fails as a jam."""
    try:
        return _polish_in_range(state, law, target, **kw)
    except OutOfRangeError as exc:
        raise JammingError(f"could not jam at p = {target:g}: the minimisation reached {exc}") from None


def _polish_in_range(state, law, target, *, max_steps, progress, label, protocol, minimizer):
    t0 = time.perf_counter()
    # The first-order stage hands over to Newton; if Newton is not yet in the basin of a
    # minimum, it goes on to a 100x tighter residual and Newton tries again.

    ftol, steps = FIRE_FTOL, 0
    # single-threaded BLAS: its small calls (dot products, SuperLU's kernels) run slower with threads
    # (measured: validation/benchmarks/RESULTS.md, section 'Single-threaded BLAS in the minimisers')
    with threadpool_limits(limits=1, user_api="blas"):
        while True:
            if state.shear:
                reduce_cell(state)
            finfo = relax(
                state, law, ftol=ftol, max_steps=max_steps - steps, progress=progress, label=label, minimizer=minimizer
            )
            steps += finfo.steps
            # where the first-order stage reached its tolerance and can go on, a Newton that loses
            # ground hands back at once; where it stalled, Newton is left to wander to the minimum
            ninfo = newton(state, give_up=NEWTON_GROWTH if finfo.converged else np.inf)
            # "converged" by Newton's own (looser) test is not enough: go on until the
            # acceptance below holds
            good = ninfo.residual <= max(BALANCE_TOL, FLOOR_FACTOR * ninfo.floor)
            if (ninfo.converged and good) or ftol < 1e-13 or steps >= max_steps:
                break
            ftol *= 1e-2
        if not good and steps < max_steps and ninfo.residual < 1e-3:
            # last resort, never taken by a jam that balances without it (so those stay
            # bit-identical), nor when the budget is spent or the state is far from a
            # minimum: round-off steps judged by the max-norm residual itself, and
            # rattlers pinched in a chain solved with the backbone instead of stopping Newton
            ninfo = newton(state, roundoff_test="max", pinched="backbone")
            good = ninfo.residual <= max(BALANCE_TOL, FLOOR_FACTOR * ninfo.floor)
        escapes = 0
        while True:
            # L-BFGS came to rest beside a saddle (Newton finds no descent direction), or Newton
            # balanced the saddle itself (a force-balanced state with a negative mode): down its
            # negative mode, then relax and polish as before
            negative = negative_modes(state) if good else 0
            if (good and not negative) or steps >= max_steps or escapes == SADDLE_ESCAPES:
                break
            if not escape_saddle(state):
                break
            escapes += 1
            finfo = relax(
                state,
                law,
                ftol=FIRE_FTOL,
                max_steps=max_steps - steps,
                progress=progress,
                label=label,
                minimizer=minimizer,
            )
            steps += finfo.steps
            ninfo = newton(state)
            if ninfo.residual > max(BALANCE_TOL, FLOOR_FACTOR * ninfo.floor):
                ninfo = newton(state, roundoff_test="max", pinched="backbone")
            good = ninfo.residual <= max(BALANCE_TOL, FLOOR_FACTOR * ninfo.floor)
    cell = state.cell
    box = np.diag(cell).copy() if cell[0, 1] == 0.0 and cell[1, 0] == 0.0 else cell
    packing = Packing(positions=state.x, radii=state.radii, box=box, law=law)
    perr = abs(packing.reduced_pressure / target - 1.0)
    if state.shear:
        # residual shear stress and normal-stress difference, relative to p
        sig = packing.stress / state.pressure
        perr = max(perr, abs(sig[0, 1]), abs(sig[1, 0]), 0.5 * abs(sig[0, 0] - sig[1, 1]))
    rel = packing.relative_residual
    floor = packing.balance_floor
    tol = max(BALANCE_TOL, FLOOR_FACTOR * floor) if np.isfinite(floor) else BALANCE_TOL
    if not len(packing.backbone):
        raise JammingError(
            f"could not jam at p = {target:g}: no rigid backbone formed (all particles "
            f"are rattlers; the first-order stage took {steps} steps)",
            residual=perr,
        )
    if not (perr <= PRESSURE_TOL and rel <= tol):
        what = "stress error (pressure, shear, normal difference)" if state.shear else "pressure error"
        raise JammingError(
            f"could not balance the packing at p = {target:g}: relative {what} {perr:.2e} "
            f"(tolerance {PRESSURE_TOL:g}), max net force / mean contact force {rel:.2e} "
            f"(tolerance {tol:.2g}); {minimizer} took {steps} evaluations "
            f"(converged={finfo.converged}), Newton {ninfo.iterations} iterations",
            residual=max(perr, rel),
        )
    if negative:
        raise JammingError(
            f"could not jam at p = {target:g}: the balanced state is a saddle of the enthalpy, not a "
            f"packing ({negative} negative mode(s) of its Hessian (particles and free cell strains) left "
            f"after {escapes} escape(s) down them)",
            residual=rel,
        )
    rattler_force = packing.contacts.f[packing.rattlers[packing.contacts.i] | packing.rattlers[packing.contacts.j]]
    # a law with a sharp contact frees its rattlers exactly; one without (law.contact_floor) may
    # leave a caged rattler forces within the balance tolerance, as invisible as any residual force
    allowed = 0.0 if law.contact_floor is None else tol * float(np.mean(packing.backbone.f))
    if rattler_force.size and rattler_force.max() > allowed:
        c = packing.contacts
        on = packing.rattlers[c.i] | packing.rattlers[c.j]
        k = int(np.argmax(np.where(on, c.f, -np.inf)))
        who = int(c.i[k]) if packing.rattlers[c.i[k]] else int(c.j[k])
        held = int(np.sum((c.i == who) | (c.j == who)))
        raise JammingError(
            f"a rattler still carries force after polishing: particle {who}, {held} contact(s), force "
            f"{c.f[k]:.3g} (allowed {allowed:.3g}: {'none' if law.contact_floor is None else 'the balance tolerance'})",
            residual=float(rattler_force.max()),
        )
    meta = dict(protocol)
    meta.update(
        target_pressure=target,
        relax_steps=steps,
        newton_iterations=ninfo.iterations,
        relative_residual=rel,
        balance_floor=packing.balance_floor,
        seconds=time.perf_counter() - t0,
    )
    return packing.replace(metadata=meta)


def _positive(name, value):
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"argument {name!r} must be a finite number > 0, got {value!r}") from None
    if isinstance(value, bool) or not (np.isfinite(v) and v > 0.0):
        raise ValueError(f"argument {name!r} must be a finite number > 0, got {value!r}")
    return v


def _check_args(n, pressures, *, law, alpha, epsilon, seed, polydispersity, box, minimizer, phi0, max_steps, **params):
    """Validate the arguments of jam/jam_series; one ValueError naming the argument.

    Returns ``(n, pressures as a float array, the law object)``.
    """
    checks.integer("argument 'n' (number of particles)", n, MIN_N)
    try:
        p = np.asarray(pressures, dtype=float).ravel()
    except (TypeError, ValueError):
        raise ValueError(f"argument 'pressure' must be finite numbers > 0, got {pressures!r}") from None
    if p.size == 0:
        raise ValueError("argument 'pressure': no target pressure given")
    if not np.all(np.isfinite(p)) or np.any(p <= 0):
        raise ValueError(f"argument 'pressure': target pressures must be finite and > 0, got {p.tolist()}")
    if not isinstance(law, (str, Law)):
        raise ValueError(f"argument 'law' must be a law name, got {law!r}")
    if alpha is not None and (isinstance(alpha, bool) or not isinstance(alpha, numbers.Real)):
        raise ValueError(f"argument 'alpha' must be a number > 1 (or None for the law's default), got {alpha!r}")
    if isinstance(law, Law):
        if alpha is not None or epsilon is not None or params:
            raise ValueError("argument 'law': give a law object or a law's name with its parameters, not both")
        lawobj = law
    else:
        lawobj = make_law(law, alpha, epsilon, **params)  # ValueErrors naming law and parameter
    checks.integer("argument 'seed'", seed, 0)
    _check_polydispersity(polydispersity)
    if box not in BOX_MODES:
        raise ValueError(f"argument 'box' must be one of {BOX_MODES}, got {box!r}")
    if minimizer not in MINIMIZERS:
        raise ValueError(f"argument 'minimizer' must be one of {', '.join(map(repr, MINIMIZERS))}, got {minimizer!r}")
    _positive("phi0", phi0)
    checks.integer("argument 'max_steps'", max_steps, 1)
    return int(n), p, lawobj


def jam_series(
    n: int,
    pressures,
    law: str = DEFAULT,
    seed: int = 0,
    polydispersity="uniform",
    alpha: float | None = None,
    epsilon: float | None = None,
    phi0: float = 0.9,
    max_steps: int = 200_000,
    minimizer: str = "lbfgs",
    box: str = "isotropic",
    progress: bool = False,
    **law_params,
) -> list[Packing]:
    """One configuration decompressed down a ladder of pressures, every rung polished.

    Parameters
    ----------
    n : int
        Number of particles, >= :data:`MIN_N` (20: the fewest at which every law and both
        cell modes jam the default radii; wider radius distributions can need more).
    pressures : sequence of float
        Target reduced pressures (any order; they are visited from the highest
        down, and returned in the order given).
    law : str or Law
        Contact law: a name in :data:`granresp.laws.LAWS` (default the paper's Hertz law) or a
        law object.
    seed : int
        Seed (>= 0) of radii and initial positions: the same seed gives the same packings
        (see :func:`jam`, "Reproducibility").
    polydispersity : {"uniform", "bidisperse"} or float
        See :func:`make_radii`.
    alpha, epsilon : float, optional
        The power laws' exponent and energy scale (default the law's own).
    phi0 : float
        Packing fraction of the random start (default 0.9).
    max_steps : int
        Force-evaluation budget per rung of the first-order stage (default 200 000).
    minimizer : {"lbfgs", "fire"}
        First-order stage before Newton (default ``"lbfgs"``: far fewer force evaluations near jamming).
        (measured: validation/benchmarks/RESULTS.md, section 'L-BFGS, FIRE and line searches')
    box : {"isotropic", "shear"}
        ``"isotropic"``: a square cell whose scale is free (shape fixed).
        ``"shear"``: the whole cell shape is free (shear-stabilised packings:
        ``sigma = -p I`` to round-off, stable to every strain of the cell); the
        cell is then a general upper-triangular 2x2 matrix. Default ``"isotropic"``.
    progress : bool
        Show one progress bar over the rungs (tqdm), with the current rung's pressure and its force
        residual against the tolerance.
    **law_params
        The law's other parameters by name (each defaults to the law's own), e.g.
        ``law="exponential", beta=2.0``. A parameter the law does not have is refused.

    Returns
    -------
    list of Packing
        One per pressure, each with ``|p/p_target - 1| <= 1e-6``
        and ``max net force <= max(1e-10, 5 x float64 floor) x mean contact force``.

    Raises
    ------
    ValueError
        For a bad argument (the message names it).
    JammingError
        When a rung cannot be balanced (carries the residual reached).
    """
    n, p, lawobj = _check_args(
        n,
        pressures,
        law=law,
        alpha=alpha,
        epsilon=epsilon,
        seed=seed,
        polydispersity=polydispersity,
        box=box,
        minimizer=minimizer,
        phi0=phi0,
        max_steps=max_steps,
        **law_params,
    )
    rng = np.random.default_rng(seed)
    radii = make_radii(n, polydispersity, rng=rng)
    L = np.sqrt(np.pi * np.sum(radii**2) / phi0)
    if not 2.0 * float(radii.max()) < 0.499 * L:
        raise ValueError(
            f"argument 'n': {n} particles make a periodic cell of side {L:.3g} <d>, too small "
            f"for every contact to have a unique periodic image (the side must exceed "
            f"2 R_max / 0.499 = {2.0 * radii.max() / 0.499:.3g} <d>); use more particles"
        )
    state = EnthalpyState(
        x=rng.uniform(0.0, L, (n, 2)),
        scale=L,
        cell0=np.eye(2),
        radii=radii,
        law=lawobj.ladder()[0],
        pressure=0.0,
        shear=box == "shear",
    )
    protocol = {
        "protocol": "granresp.jam_series",
        "seed": seed,
        "polydispersity": str(polydispersity),
        "phi0": phi0,
        "law": lawobj.name,
        "box": box,
    }
    return _descend(state, lawobj, p, protocol, max_steps=max_steps, minimizer=minimizer, progress=progress)


def _descend(state, lawobj, p, protocol, *, max_steps, minimizer, progress):
    """Polish ``state`` at each pressure of ``p``, highest first; packings in the order of ``p``.

    ``progress``: one bar over the rungs, its postfix the current rung's residual against its tolerance.
    """
    order = np.argsort(-p, kind="stable")
    out = [None] * len(p)
    # the law's own ladder first (a law rescaled to its typical overlap, e.g. the exponential
    # law's reference), at the highest pressure and not returned; then the pressures
    pre = lawobj.ladder()[:-1] if state.law != lawobj else ()  # a continued packing has its law already
    rungs = [(q, int(order[0]), False) for q in pre] + [(lawobj, int(k), True) for k in order]
    bar = tqdm(total=len(rungs), desc=f"jam N={len(state.radii)}", unit="rung", leave=False) if progress else None
    try:
        for law_k, k, keep in rungs:
            changed = law_k != state.law
            state.law = law_k
            state.pressure = float(p[k]) * law_k.pressure_unit(float(state.radii.mean()))
            if changed:
                _dilate_to_pressure(state)
            snap(state)
            # the rung works on the particles in space-filling order (cache locality of the
            # pair loops); the packing and the state between rungs keep the seed's order
            perm = spatial_order(state.x, state.cell)
            inv = np.argsort(perm)
            state.x, state.radii = state.x[perm], state.radii[perm]
            pk = _polish(
                state,
                law_k,
                float(p[k]),
                max_steps=max_steps,
                progress=bar,
                label=f"p={p[k]:.1e}" if keep else f"{law_k!r}",
                protocol=protocol,
                minimizer=minimizer,
            )
            state.x, state.radii = state.x[inv], state.radii[inv]
            if keep:
                out[k] = pk.replace(positions=pk.positions[inv], radii=pk.radii[inv])
            if bar is not None:
                bar.update(1)
    finally:
        if bar is not None:
            bar.close()
    return out


def _dilate_to_pressure(state) -> None:
    """Dilate cell and centres uniformly (``x -> lam x``, ``lam >= 1``) until the contacts' pressure
    under ``state.law`` is ``state.pressure`` (bisection on ``lam``; in place).

    A rung that changes the law (:meth:`granresp.laws.base.Law.ladder`) starts where the
    old law balanced: under the new, stiffer scale its forces are far above the target.
    The affine dilation brings the mean back, so the minimiser starts with forces of the
    target's order instead of ``e^(x_ref' - x_ref)`` times them.
    """
    i, j, shift = neighbour_pairs(state.x, state.cell, 2.0 * float(state.radii.max()))
    d = pair_vectors(state.x, state.cell, i, j, shift)
    r = np.sqrt(np.einsum("ij,ij->i", d, d))
    s = state.radii[i] + state.radii[j]
    keep = r < s
    r, s, ri, rj = r[keep], s[keep], state.radii[i[keep]], state.radii[j[keep]]
    if not len(r):
        return
    area = state.area

    def pressure(lam):
        # unchecked: an overlap beyond the new law's range gives inf, i.e. "too high"
        f = state.law.terms(np.maximum(s - lam * r, 0.0), ri, rj, check=False)[0]
        with np.errstate(over="ignore", invalid="ignore"):
            return float(np.sum(f * lam * r)) / (2.0 * lam * lam * area)

    if pressure(1.0) <= state.pressure:
        return
    lo, hi = 1.0, float(np.max(s / r))  # p(hi) = 0: every overlap gone
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if pressure(mid) > state.pressure:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-12 * hi:
            break
    lam = 0.5 * (lo + hi)
    state.x = state.x * lam
    state.scale = state.scale * lam


def ladder(pressure: float, start_pressure: float = 1e-2) -> list[float]:
    """The rungs :func:`jam` walks to reach ``pressure``: decades down from below ``start_pressure``.

    Every rung is rounded to 12 significant digits, so a rung is the very
    pressure a user would type (``1e-4``, not ``9.999999999999999e-05``) and
    ``ladder(q) == ladder(p)[:k + 1]`` for the k-th rung ``q`` of ``ladder(p)``:
    ``jam(n, q, seed=s)`` is the packing ``jam(n, p, seed=s)`` passes through
    (what lets a cache share the rungs between pressures, see :func:`decompress`).

    Parameters
    ----------
    pressure : float
        Target reduced pressure, > 0.
    start_pressure : float
        Pressures at or above it are made directly (a one-rung ladder).

    Returns
    -------
    list of float
        The rungs, descending, ending at ``pressure``.

    Examples
    --------
    >>> ladder(1e-6)
    [0.001, 0.0001, 1e-05, 1e-06]
    >>> ladder(0.05)
    [0.05]
    """
    p = _positive("pressure", pressure)
    start_pressure = _positive("start_pressure", start_pressure)
    if p >= start_pressure:
        return [p]
    k = int(np.floor(np.log10(start_pressure / p) - 1e-9))
    return [float(f"{p * 10.0**m:.12g}") for m in range(k, 0, -1)] + [p]


def decompress(
    packing: Packing, pressures, max_steps: int = 200_000, minimizer: str = "lbfgs", progress: bool = False
) -> list[Packing]:
    """Continue a packing made by :func:`jam` / :func:`jam_series` down to lower pressures.

    The configuration is relaxed and polished at each target, highest first,
    exactly as the rungs of :func:`jam_series`: for a square-cell (``box =
    "isotropic"``) packing the result is bit-identical to the rung
    :func:`jam_series` would have reached from the same seed, e.g.
    ``decompress(jam(n, 1e-3, seed=s), [1e-4])[0]`` equals
    ``jam(n, 1e-4, seed=s)`` to the last bit (positions and cell).
    Shear-stabilised packings are continued with their cell as found (a
    valid packing, not the bit-identical rung: their working cell scale is
    not stored).

    Parameters
    ----------
    packing : Packing
        A jammed packing whose ``metadata["protocol"]`` is ``"granresp.jam_series"``.
    pressures : sequence of float
        Reduced target pressures, each below the packing's own target.
    max_steps, minimizer, progress :
        As for :func:`jam_series`.

    Returns
    -------
    list of Packing, in the order of ``pressures``.

    Raises
    ------
    ValueError
        If the packing was not made by ``jam`` (unknown protocol) or a target
        is not below its pressure.
    JammingError
        When a rung cannot be balanced.
    """
    if not isinstance(packing, Packing):
        raise ValueError(f"argument 'packing' must be a Packing, got {type(packing).__name__}")
    meta = dict(packing.metadata)
    if meta.get("protocol") != "granresp.jam_series":
        raise ValueError(
            f"argument 'packing': decompress continues packings made by granresp.jam "
            f"(metadata protocol 'granresp.jam_series'), this one has protocol "
            f"{meta.get('protocol')!r}"
        )
    box = meta.get("box", "isotropic")
    n, p, lawobj = _check_args(
        packing.n,
        pressures,
        law=packing.contact_law,
        alpha=None,
        epsilon=None,
        seed=int(meta.get("seed", 0)),
        polydispersity=meta.get("polydispersity", "uniform"),
        box=box,
        minimizer=minimizer,
        phi0=float(meta.get("phi0", 0.9)),
        max_steps=max_steps,
    )
    top = float(meta.get("target_pressure", packing.reduced_pressure))
    if np.any(p >= top):
        raise ValueError(
            f"argument 'pressures': decompress goes down from the packing's pressure {top:g}, got {p.tolist()}"
        )
    cell = np.asarray(packing.box, dtype=float)
    if box == "shear":
        scale, cell0 = 1.0, (np.diag(cell) if cell.shape == (2,) else cell.copy())
    else:
        scale, cell0 = float(cell[0]), np.eye(2)
    state = EnthalpyState(
        x=np.array(packing.positions, dtype=float),
        scale=scale,
        cell0=cell0,
        radii=np.array(packing.radii, dtype=float),
        law=lawobj,
        pressure=0.0,
        shear=box == "shear",
    )
    protocol = {k: meta[k] for k in ("protocol", "seed", "polydispersity", "phi0", "law", "box") if k in meta}
    return _descend(state, lawobj, p, protocol, max_steps=max_steps, minimizer=minimizer, progress=progress)


def jam(
    n: int,
    pressure: float,
    law: str = DEFAULT,
    seed: int = 0,
    polydispersity="uniform",
    alpha: float | None = None,
    epsilon: float | None = None,
    start_pressure: float = 1e-2,
    phi0: float = 0.9,
    max_steps: int = 200_000,
    minimizer: str = "lbfgs",
    box: str = "isotropic",
    progress: bool = False,
    **law_params,
) -> Packing:
    """A jammed packing at a target reduced pressure.

    Below ``start_pressure`` the packing is made at the highest decade of
    ``pressure`` under ``start_pressure`` and decompressed by decades (the rungs
    are :func:`ladder`, see :func:`jam_series`); only the last rung is
    returned, and :func:`decompress` continues it bit-identically. Other
    parameters as for :func:`jam_series` (``box="shear"`` gives a
    shear-stabilised packing).

    Reproducibility: the same arguments give the same packing, bit for bit,
    on the same machine and library build, whatever the number of BLAS,
    OpenMP or numba threads. On another machine (another BLAS kernel, e.g.
    OpenBLAS's Haswell vs SkylakeX, or another CPU) they give the same
    minimum: what decides it — the first-order stage's trajectory — is
    compiled code summing in a fixed order without BLAS
    (:mod:`granresp.core.compiled`), and every rung starts from its
    configuration rounded to a grid (:func:`snap`), which absorbs the
    last-bit differences of Newton's BLAS-based polish. The polish itself
    then differs by round-off: measured for Hertz (to 1e-5), O'Hern (to
    1e-5) and harmonic (to 1e-6) ladders, the same contacts and rattlers with centres within
    1.4e-14 <d>. A later rung can start elsewhere only if a coordinate lies
    within that round-off of a rounding boundary (~2N x 1e-14 / 1e-6 a rung).
    (measured: validation/benchmarks/RESULTS.md, section 'Jamming: compiled kernels and machine independence')

    Parameters
    ----------
    n : int
        Number of particles, >= :data:`MIN_N`.
    pressure : float
        Target reduced pressure (> 0), in the law's unit (``E* <R>`` for Hertz;
        :mod:`granresp.conventions`).
    law : str or Law
        Contact law: a name in :data:`granresp.laws.LAWS` (default the paper's Hertz law) or a
        law object.
    seed : int
        Seed (>= 0) of radii and initial positions.
    polydispersity : {"uniform", "bidisperse"} or float
        See :func:`make_radii`.
    alpha, epsilon : float, optional
        The power laws' exponent and energy scale (default the law's own).
    start_pressure : float
        Pressures below it are reached down the ladder of decades (:func:`ladder`).
    phi0 : float
        Packing fraction of the random start (default 0.9).
    max_steps : int
        Force-evaluation budget per rung of the first-order stage (default 200 000).
    minimizer : {"lbfgs", "fire"}
        First-order stage before Newton (as :func:`jam_series`).
    box : {"isotropic", "shear"}
        Cell relaxation: scale only, or the whole shape (shear-stabilised; as :func:`jam_series`).
    progress : bool
        Show a progress bar over the rungs.
    **law_params
        The law's other parameters by name, e.g. ``law="exponential", beta=2.0, delta_ref=0.01``.

    Returns
    -------
    Packing
        Force-balanced to the float64 floor, with ``|p/p_target - 1| <= 1e-6``.

    Raises
    ------
    ValueError
        For a bad argument (the message names it).
    JammingError
        When a rung cannot be balanced (carries the residual reached).

    Examples
    --------
    >>> import granresp
    >>> p = granresp.jam(64, 1e-3, law="hertz", seed=1)
    >>> abs(p.reduced_pressure / 1e-3 - 1) < 1e-6
    True
    """
    if np.ndim(pressure) != 0:
        raise ValueError(f"argument 'pressure' must be one number (use jam_series for several), got {pressure!r}")
    p = _positive("pressure", pressure)
    start_pressure = _positive("start_pressure", start_pressure)
    rungs = ladder(p, start_pressure)
    series = jam_series(
        n,
        rungs,
        law=law,
        seed=seed,
        polydispersity=polydispersity,
        alpha=alpha,
        epsilon=epsilon,
        phi0=phi0,
        max_steps=max_steps,
        minimizer=minimizer,
        box=box,
        progress=progress,
        **law_params,
    )
    return series[-1]

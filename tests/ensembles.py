"""The statistics behind the ``ensemble`` tests, each a function of a *seed set*.

A seed's packing is a function of the machine's BLAS kernel as well as of the seed
(docs/guide/reproducibility.rst), so on another machine every test that draws on jammed
packings sees another sample of the statistic it thresholds. The tests therefore do
not threshold "the numbers of seed 3": each statistic here is computed from seed set
``k`` — the seeds ``base + SEED_STRIDE * k`` — and its bounds sit where the measured
distribution over many seed sets puts them (``validation/ensemble_thresholds.py``
measures it over seed sets 0 … 24 and writes the quantiles, the mean, σ and each
bound's margin in σ to ``validation/benchmarks/RESULTS.md``).

``python -m pytest -m ensemble --seed-set K`` runs the ensemble tests on seed set K:
what a machine with other kernels sees (seed set 0 is the default).

Two kinds of statistic:

* a *value* (a fitted modulus ratio, a convergence ratio, a floor): the bounds sit
  ≥ 3.5 σ and beyond the measured extremes from the distribution;
* a *search* (the first seed whose packing has a property, e.g. a shear-unstable
  fixed cell): the test scans ``search`` seeds, set from the measured hit rate so
  that no seed set comes up empty (the miss probability is in RESULTS.md).

Each statistic names its *injections*: a wrong piece of physics (prestress dropped,
the clamp removed, a wrong modulus convention) under which its bounds must fail;
the validation script runs them and reports that they do.
"""

from __future__ import annotations

import contextlib
import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

import granresp

SEED_STRIDE = 1000


def seeds(base, seed_set: int) -> list[int]:
    """The seeds of ``base`` moved to seed set ``seed_set`` (disjoint for every set below 1000/len)."""
    return [int(s) + SEED_STRIDE * int(seed_set) for s in base]


@dataclass(frozen=True)
class Bound:
    """``lo <= values[key] <= hi`` (either side may be open)."""

    key: str
    lo: float = -math.inf
    hi: float = math.inf

    def holds(self, value: float) -> bool:
        return bool(np.isfinite(value) and self.lo <= value <= self.hi)

    def __str__(self):
        if math.isinf(self.lo):
            return f"{self.key} <= {self.hi:g}"
        if math.isinf(self.hi):
            return f"{self.key} >= {self.lo:g}"
        return f"{self.lo:g} <= {self.key} <= {self.hi:g}"


@dataclass(frozen=True)
class Statistic:
    """A statistic of the packings of one seed set, with the bounds a test puts on it.

    ``compute(seed_set, **knobs) -> dict[str, float]``; ``injections`` maps the name of a
    wrong piece of physics to the knobs under which ``compute`` commits it.
    """

    name: str
    test: str
    compute: Callable[..., dict]
    bounds: tuple[Bound, ...]
    injections: dict = field(default_factory=dict)
    search: int | None = None  # for searches: how many seeds the test scans

    def failures(self, values: dict) -> list[str]:
        return [
            f"{b} fails: {b.key} = {values.get(b.key)!r}"
            for b in self.bounds
            if not b.holds(values.get(b.key, math.nan))
        ]

    def check(self, values: dict):
        bad = self.failures(values)
        assert not bad, f"{self.name}: " + "; ".join(bad) + f" (values {values})"


REGISTRY: dict[str, Statistic] = {}


def register(stat: Statistic) -> Statistic:
    REGISTRY[stat.name] = stat
    return stat


def quiet_moduli(pk, **kw):
    with warnings.catch_warnings():  # fixed-shape packings may be flagged as shear-unstable
        warnings.simplefilter("ignore")
        return granresp.elastic_moduli(pk, **kw)


def first_seed(pred, seed_set: int, search: int, jam) -> tuple[int, object]:
    """(index, packing) of the first of ``search`` seeds of the set whose packing has ``pred``; (-1, None)."""
    for k, s in enumerate(seeds(range(search), seed_set)):
        pk = jam(s)
        if pred(pk):
            return k, pk
    return -1, None


# -------------------------------------------------------------------------------- point fits

FIT_N, FIT_P, FIT_REALISATIONS = 1000, 1e-2, 16


@lru_cache(maxsize=1)
def fit_ensemble(seed_set: int):
    """16 Hertzian packings, N = 1000, p = 1e-2, with their mean global K and G."""
    pks = [granresp.jam(FIT_N, FIT_P, law="hertz", seed=s) for s in seeds(range(FIT_REALISATIONS), seed_set)]
    ms = [granresp.elastic_moduli(p) for p in pks]
    return pks, float(np.mean([m.K for m in ms])), float(np.mean([m.G for m in ms]))


@contextlib.contextmanager
def _patched(obj, name, value):
    orig = getattr(obj, name)
    setattr(obj, name, value)
    try:
        yield
    finally:
        setattr(obj, name, orig)


@lru_cache(maxsize=4)
def _point_fit(seed_set, boundary, twin_factor=1.0):
    """Point fit of the seed set's ensemble over global K, G; ``twin_factor`` != 1 scales the
    twin's moduli (2: the factor-2 energy convention U = C e e instead of C e e / 2)."""
    from continuum.problems import PeriodicPointLoadProblem, PointLoadProblem

    pks, K, G = fit_ensemble(seed_set)
    with contextlib.ExitStack() as stack:
        for cls in (PointLoadProblem, PeriodicPointLoadProblem):
            orig = cls.solve
            stack.enter_context(
                _patched(cls, "solve", lambda self, k, g, f, _o=orig: _o(self, twin_factor * k, twin_factor * g, f))
            )
        f = granresp.fit_moduli(pks, n_bootstrap=100, boundary=boundary)
    return {
        "K_ratio": f.K / K,
        "G_ratio": f.G / G,
        "K_lo_ratio": f.K_ci[0] / K,
        "K_hi_ratio": f.K_ci[1] / K,
        "G_lo_ratio": f.G_ci[0] / G,
        "G_hi_ratio": f.G_ci[1] / G,
    }


POINT_FIT_PERIODIC = register(
    Statistic(
        "point_fit_periodic",
        "tests/fit/test_point_fit.py::test_small_jammed_ensemble_agrees_with_global_moduli",
        lambda k, **kw: _point_fit(k, "periodic", **kw),
        (Bound("K_ratio", 0.15, 2.0), Bound("G_ratio", 0.75, 1.35)),
        {"twin stiffness with the factor-2 energy convention": dict(twin_factor=2.0)},
    )
)


def _clamped_fit(seed_set, boundary="clamped"):
    """The clamped fit of the ensemble, and ``rim_ratio``: its G over the periodic fit's G on the
    same packings (paired, so the realisation noise common to both cancels: the ratio scatters
    by 0.08 over seed sets where G_fit / G does by 0.10). ``boundary`` (an injected error):
    "periodic" removes the clamp."""
    out = dict(_point_fit(seed_set, boundary))
    out["rim_ratio"] = out["G_ratio"] / _point_fit(seed_set, "periodic")["G_ratio"]
    return out


POINT_FIT_CLAMPED = register(
    Statistic(
        "point_fit_clamped",
        "tests/fit/test_point_fit.py::test_clamped_rim_stiffens_the_shear_response_near_jamming",
        _clamped_fit,
        (Bound("K_ratio", 0.9, 1.3), Bound("rim_ratio", lo=1.005)),
        {"the clamp removed (the load balanced periodically)": dict(boundary="periodic")},
    )
)


# ------------------------------------------------------------------------ local response


def _clamp_errors(seed_set, ignore_clamp_radius=False):
    """Near-load contact-force change of clamped disks of growing R_c against the periodic cell."""
    from granresp.response import PointForce, default_particle, distances_from

    pk = granresp.jam(1600, 1e-2, law="hertz", seed=seeds([3], seed_set)[0])
    p = default_particle(pk)
    rp = granresp.respond(pk, PointForce(particle=p, boundary="periodic"))
    c = pk.backbone
    d = np.sqrt((distances_from(pk, p) ** 2).sum(axis=1))
    near = d[c.i] < 2.0
    L = float(pk.box[0])
    err = []
    for f in (0.1, 0.2, 0.3, 0.45):
        rc = None if ignore_clamp_radius else f * L
        r = granresp.respond(pk, PointForce(particle=p, boundary="clamped", clamp_radius=rc))
        err.append(np.linalg.norm(r.df[near] - rp.df[near]) / np.linalg.norm(rp.df[near]))
    return {
        "max_step_ratio": max(b / a for a, b in zip(err, err[1:])),
        "last_over_first": err[-1] / err[0],
        "err_first": err[0],
    }


CLAMP_CONVERGENCE = register(
    Statistic(
        "clamp_convergence",
        "tests/response/test_local.py::test_clamped_and_periodic_agree_near_the_load",
        _clamp_errors,
        (Bound("max_step_ratio", hi=1.0), Bound("last_over_first", hi=0.6)),
        {"clamp radius ignored (the default R_c every time)": dict(ignore_clamp_radius=True)},
    )
)


RING_REALISATIONS = 16


def _ring_values(seed_set, dR=1.0):
    """Inflation of the default grain of 16 packings (N = 400, p = 1e-2), rings combined:
    the amplitude A of ``<df_r> = A / r^2 + C`` and the plateau of ``h r^2 / A``.

    The sign of A is an ensemble property: one packing's A is negative for one seed in six
    (its mean is ~1 σ of the packing-to-packing spread), 8 combined sit 2.7 σ above zero,
    16 combined 3.7 σ (RESULTS.md, ring_amplitude)."""
    from granresp.response import Inflation, default_particle
    from granresp.response.rings import combine, fit_amplitude, plateau, ring_stats

    stats = []
    for s in seeds(range(7, 7 + RING_REALISATIONS), seed_set):
        pk = granresp.jam(400, 1e-2, law="hertz", seed=s)
        p = default_particle(pk)
        stats.append(ring_stats(pk, granresp.respond(pk, Inflation(particle=p, dR=dR)), p, np.linspace(0.5, 8.0, 16)))
    st = combine(stats)
    A, _ = fit_amplitude(st, 1.5, 7.0)
    return {"amplitude": A, "plateau": plateau(st, A, 3.0, 7.0)}


RING_AMPLITUDE = register(
    Statistic(
        "ring_amplitude",
        "tests/response/test_local.py::test_inflation_pushes_the_rings_outward",
        lambda k, dR=1.0: _ring_values(k, dR=dR),
        (Bound("amplitude", lo=0.0),),
        {"the inflation's sign flipped (dR < 0 read as growth)": dict(dR=-1.0)},
    )
)


# ----------------------------------------------------------- wavelength-resolved compliance

WAVE_N, WAVE_P, WAVE_REALISATIONS = 512, 1e-2, 8


@lru_cache(maxsize=1)
def wave_ensemble(seed_set: int):
    """8 shear-stabilised Hertzian packings (N = 512, p = 1e-2) with their moduli (cell shape free:
    fixed-shape packings at this N are often strongly anisotropic, one in 30 has a long-wave M0 5x off)."""
    pks = [
        granresp.jam(WAVE_N, WAVE_P, law="hertz", seed=s, box="shear")
        for s in seeds(range(WAVE_REALISATIONS), seed_set)
    ]
    return pks, [quiet_moduli(p) for p in pks]


def _cos_only_moduli(pk, idx, polarisation):
    """An injected error: M(q) from the cos forcing alone with the Fourier amplitude
    ``(1/N) sum u.e cos(q.x)`` (the normalisation of the full complex transform, half the cos one's)."""
    from granresp.response.loads import WaveForce, respond

    free = ~pk.rattlers
    out = []
    for q in idx:
        load = WaveForce(q=tuple(q), polarisation=polarisation)
        r = respond(pk, load)
        qv, e = load.wavevector(pk), load.direction(pk)
        u_hat = np.mean((r.u[free] @ e) * np.cos(pk.positions[free] @ qv))
        out.append(free.sum() / pk.area / (qv @ qv * u_hat) / pk.units.stress)
    return np.array(out)


def _wave_smallest_q(seed_set, fourier="complex"):
    """M(q) at the two longest wavelengths of the cell, q = (1, 0) and (0, 1), over the ensemble:
    transverse against G_phys = G - p/2, longitudinal against K + G (the long-wave limits of an
    isotropic prestressed solid, granresp.response.compliance), each the mean over the 8 packings."""
    from granresp.response.compliance import wave_compliance

    pks, ms = wave_ensemble(seed_set)
    idx = np.array([(1, 0), (0, 1)])
    out = {"T_over_G_phys": [], "L_over_K_plus_G": []}
    for pk, m in zip(pks, ms):
        for pol, key, iso in (
            ("transverse", "T_over_G_phys", m.G_phys),
            ("longitudinal", "L_over_K_plus_G", m.K + m.G),
        ):
            M = wave_compliance(pk, idx, pol, moduli=m).M if fourier == "complex" else _cos_only_moduli(pk, idx, pol)
            out[key].append(float(M.mean() / iso))
    return {k: float(np.mean(v)) for k, v in out.items()}


WAVE_SMALLEST_Q = register(
    Statistic(
        "wave_smallest_q",
        "tests/response/test_wave_force.py::test_jammed_moduli_at_the_longest_wavelengths",
        _wave_smallest_q,
        (Bound("T_over_G_phys", 0.8, 1.25), Bound("L_over_K_plus_G", 0.915, 0.985)),
        {"Fourier amplitude of the cos forcing normalised by 1/N, not 2/N": dict(fourier="cos_over_N")},
    )
)


def _wave_replica(seed_set, bare=False):
    """A 16 x 1 replica of one packing (N = 256, p = 1e-2, cell shape free): M(q) at q = (1, 0), the
    wavelength 16 L, against the long-wave limit M0 of the packing's own elastic tensor and stress
    (the acoustic tensor of granresp.response.compliance). ``bare`` (an injected error): M0 without
    the stress terms of the acoustic tensor (``C q q`` alone)."""
    from granresp.response.compliance import long_wavelength_modulus, wave_compliance

    pk = granresp.jam(256, 1e-2, law="hertz", seed=seeds([5], seed_set)[0], box="shear")
    m = quiet_moduli(pk).absolute()
    dev1, dev16 = [], []
    for pol in ("transverse", "longitudinal"):
        c1, c16 = wave_compliance(pk, [(1, 0)], pol), wave_compliance(tile(pk, 16, 1), [(1, 0)], pol)
        # q = 2 pi inv(cell).T (1, 0): normal to the second lattice vector, the same for the replica
        M0 = long_wavelength_modulus(m.C, pk.stress, c1.q, pol, prestress=not bare)[0] / pk.units.stress
        dev1.append(abs(c1.M[0] / M0 - 1))
        dev16.append(abs(c16.M[0] / M0 - 1))
    return {"log_max_dev_16": math.log10(max(dev16)), "log_max_dev_1": math.log10(max(dev1))}


WAVE_REPLICA = register(
    Statistic(
        "wave_replica",
        "tests/response/test_wave_force.py::test_a_replica_of_a_jammed_packing_tends_to_its_acoustic_tensor",
        _wave_replica,
        (Bound("log_max_dev_16", hi=-1.8),),
        {"the stress terms of the acoustic tensor dropped": dict(bare=True)},
    )
)


# ------------------------------------------------------------------------------- jamming

HERTZ_LADDER = (1e-1, 1e-2, 1e-3, 1e-4, 1e-5, 1e-6)


@lru_cache(maxsize=1)
def hertz_series(seed_set: int):
    """jam_series(96, 1e-1 … 1e-6, Hertz) of the seed set (seed 5 in set 0)."""
    return tuple(granresp.jam_series(96, list(HERTZ_LADDER), law="hertz", seed=seeds([5], seed_set)[0]))


def spectrum_margins(pk, overlap_cutoff=0.0):
    """log10(lowest non-trivial |w| / median |w|) and log10(largest trivial |w| / median |w|) of H.

    ``overlap_cutoff`` (an injected error): contacts whose overlap is below it (length) are
    missed, as by a contact search with an absolute tolerance."""
    from granresp.linalg.hessian import dof_index, dynamical_matrix

    c = pk.backbone
    H = dynamical_matrix(c.select(c.delta > overlap_cutoff), dof_index(~pk.rattlers))
    w = np.linalg.eigvalsh(H.toarray())
    scale = np.median(np.abs(w))
    return math.log10(abs(w[2]) / scale), math.log10(max(abs(w[0]), abs(w[1]), 1e-300) / scale)


def _series_values(seed_set, stop_at=None):
    """Δz down the ladder, as contacts lost (N Δ(Δz) / 2), and the spectra's margins.

    At N = 96 a decade below 1e-4 loses only a few contacts (1e-5 → 1e-6: 1.6 ± 1.3, and
    Δz can rise as rattlers rejoin), so single decades are tested down to 1e-4 and the
    rest as 1e-3 → 1e-6. ``stop_at`` (an injected error): the ladder stops at that pressure
    and every lower target is the packing jammed there."""
    series = hertz_series(seed_set)
    if stop_at is not None:
        k = HERTZ_LADDER.index(stop_at)
        series = series[: k + 1] + (series[k],) * (len(series) - k - 1)
    dz = [p.delta_z * p.n / 2 for p in series]
    lo, triv = zip(*(spectrum_margins(series[k]) for k in (0, 3, 5)))
    return {
        "lost_per_decade_to_1e-4": min(a - b for a, b in zip(dz[:4], dz[1:4])),
        "lost_1e-3_to_1e-6": dz[2] - dz[5],
        "log_lowest_mode": min(lo),
        "log_trivial_mode": max(triv),
    }


HERTZ_LADDER_STAT = register(
    Statistic(
        "hertz_ladder",
        "tests/jamming/test_jam.py::test_pressure_ordering_and_delta_z_decreases",
        _series_values,
        (
            Bound("lost_per_decade_to_1e-4", lo=0.5),
            Bound("lost_1e-3_to_1e-6", lo=0.5),
            Bound("log_lowest_mode", lo=-10.0),
            Bound("log_trivial_mode", hi=-10.0),
        ),
        {"the ladder stops at 1e-2 (lower targets not reached)": dict(stop_at=1e-2)},
    )
)


HARMONIC_LADDER = (1e-3, 1e-5, 1e-7)


@lru_cache(maxsize=1)
def harmonic_series(seed_set: int):
    """jam_series(64, 1e-3 … 1e-7, absolute-overlap harmonic) of the seed set (seed 1 in set 0)."""
    return tuple(granresp.jam_series(64, list(HARMONIC_LADDER), law="overlap", alpha=2.0, seed=seeds([1], seed_set)[0]))


def _harmonic_values(seed_set, overlap_cutoff=0.0):
    lo, triv = zip(*(spectrum_margins(p, overlap_cutoff) for p in harmonic_series(seed_set)))
    return {"log_lowest_mode": min(lo), "log_trivial_mode": max(triv)}


HARMONIC_LADDER_STAT = register(
    Statistic(
        "harmonic_ladder",
        "tests/jamming/test_jam.py::test_harmonic_series_acceptance_down_to_1e_7",
        _harmonic_values,
        (Bound("log_lowest_mode", lo=-10.0), Bound("log_trivial_mode", hi=-10.0)),
        {"contacts with overlaps below 1e-6 <d> missed": dict(overlap_cutoff=1e-6)},
    )
)


# ------------------------------------------------------------------------- global moduli


def _amg_direct(seed_set, tol=1e-12):
    p = granresp.jam(400, 1e-6, law="hertz", seed=seeds([2], seed_set)[0])
    d = quiet_moduli(p, solver="direct")
    a = quiet_moduli(p, solver="amg", tol=tol)
    return {
        "log_rel_diff": math.log10(max(abs(a.K / d.K - 1), abs(a.G / d.G - 1), 1e-17)),
        "converged": float(a.solver_info.converged),
    }


AMG_DIRECT = register(
    Statistic(
        "amg_direct",
        "tests/response/test_moduli.py::test_amg_agrees_with_direct_near_jamming",
        _amg_direct,
        (Bound("log_rel_diff", hi=-8.0), Bound("converged", lo=1.0)),
        {"AMG stopped at tol = 1e-6": dict(tol=1e-6)},
    )
)


@lru_cache(maxsize=1)
def moduli_packing(seed_set: int):
    """jam(128, 1e-3, Hertz) of the seed set (seed 11 in set 0): the packing of tests/response/test_moduli.py."""
    return granresp.jam(128, 1e-3, law="hertz", seed=seeds([11], seed_set)[0])


STRAINS = (
    np.diag([1.0, 1.0]),
    np.diag([1.0, -1.0]),
    np.array([[0.0, 1.0], [1.0, 0.0]]),
    np.array([[0.3, -0.7], [-0.7, 0.2]]),
)


def finite_strain_amplitude(pk) -> float:
    """The strain of the finite-strain check: 1e-6, or less where a contact is barely closed.

    The strain moves contacts by ~ strain x L; once that is a fair fraction of the smallest
    overlap, the Hertz force of that contact (~ delta^3/2) is no longer linear over the
    step (N = 128, p = 1e-3, one seed set in 25: delta_min = 2.7e-5 <d> against 1e-6 L =
    1.1e-5 <d> gave a 1e-4 error in simple shear). So the strain stays below 1e-2 delta_min / L."""
    return min(1e-6, 1e-2 * float(pk.backbone.delta.min()) / math.sqrt(pk.area))


def finite_strain_error(pk, e, prestress=True, eps=None):
    """max |d sigma/d e (finite strain, re-minimised) - B e| / max |B e|.

    The derivative is the Richardson extrapolation ``(4 D(eps/2) - D(eps)) / 3`` of the
    central differences ``D``: near jamming the O(eps^2) remainder of one central
    difference is amplified by the soft modes (it reached 5e-6 relative at eps ~ 1e-7 for
    one seed set in 25), and the extrapolation removes it, leaving O(eps^4) and round-off."""
    from granresp.jamming.newton import polish

    eps = finite_strain_amplitude(pk) if eps is None else eps
    m = granresp.elastic_moduli(pk, prestress=prestress).absolute()  # the stresses below are in internal units

    def central(h):
        sig = []
        for s in (+h, -h):
            F = np.eye(2) + s * e
            q = granresp.Packing(
                positions=pk.positions @ F.T,
                radii=pk.radii,
                box=F @ pk.cell,
                law=pk.law,
                alpha=pk.alpha,
                epsilon=pk.epsilon,
            )
            sig.append(polish(q).stress)
        return (sig[0] - sig[1]) / (2 * h)

    dsig = (4.0 * central(eps / 2) - central(eps)) / 3.0
    pred = np.einsum("abcd,cd->ab", m.B, e)
    return float(np.abs(dsig - pred).max() / np.abs(pred).max())


def _finite_strain(seed_set, prestress=True):
    pk = moduli_packing(seed_set)
    return {"log_max_rel_error": math.log10(max(finite_strain_error(pk, e, prestress) for e in STRAINS))}


FINITE_STRAIN = register(
    Statistic(
        "finite_strain",
        "tests/response/test_moduli.py::test_finite_strain_matches_stress_strain_tensor",
        _finite_strain,
        (Bound("log_max_rel_error", hi=-5.0),),
        {"prestress dropped from the linear response": dict(prestress=False)},
    )
)


# -------------------------------------------------------------------- near jamming (hard)

NEAR_JAMMING = (("hertz", 1e-6, 64), ("hertz", 1e-7, 128), ("overlap", 1e-7, 64))


def near_jamming_packing(law, p, n, seed_set):
    return granresp.jam(n, p, law=law, seed=seeds([0], seed_set)[0])


def _floors(seed_set, float32=False):
    from granresp.linalg.conditioning import stability

    out = {}
    for law, p, n in NEAR_JAMMING:
        pk = near_jamming_packing(law, p, n, seed_set)
        if float32:  # centres stored in single precision: the overlaps lose their digits
            pk = pk.replace(positions=np.asarray(pk.positions, np.float32).astype(np.float64))
        rep = stability(pk)
        tag = f"{law}_{p:.0e}_{n}"
        out[f"log_overlap_ulps_{tag}"] = math.log10(rep.min_overlap / rep.ulp) if rep.min_overlap > 0 else -math.inf
        out[f"log_precision_floor_{tag}"] = math.log10(rep.precision_floor)
    return out


NEAR_JAMMING_FLOORS = register(
    Statistic(
        "near_jamming_floors",
        "tests/linalg/test_hard_cases.py::test_near_jamming_is_solved_to_the_float64_floor",
        _floors,
        tuple(
            b
            for law, p, n in NEAR_JAMMING
            for b in (
                Bound(f"log_overlap_ulps_{law}_{p:.0e}_{n}", lo=3.0),
                Bound(f"log_precision_floor_{law}_{p:.0e}_{n}", hi=-3.0),
            )
        ),
        {"centres stored in float32": dict(float32=True)},
    )
)


# ------------------------------------------------------------------- vibrational spectra

DOS_N, DOS_P, DOS_MOMENTS = 1024, 1e-2, 1024


@lru_cache(maxsize=1)
def dos_packing(seed_set: int):
    """jam(1024, 1e-2, Hertz) of the seed set (seed 0 in set 0): the packing of tests/linalg/test_spectra.py."""
    return granresp.jam(DOS_N, DOS_P, law="hertz", seed=seeds([0], seed_set)[0])


@lru_cache(maxsize=1)
def dos_dense(seed_set: int):
    """The dense spectrum (with participation ratios) of :func:`dos_packing`."""
    from granresp.linalg.spectra import density_of_states

    return density_of_states(dos_packing(seed_set), "dense")


def dos_comparison(seed_set, prestress=True):
    """The scalable densities of states of the seed set's packing against dense ``eigh``: relative
    error of omega* and Kolmogorov distance of the cumulative distributions.

    lanczos (the 256 lowest modes exact, KPM above with 256 vectors): omega* within 3 %. kpm (its
    default sample, ``n_vectors x n_modes >= 2^21``, the statistical weight of N = 4e4): its omega*
    error is stochastic (sd 2.2 % at N = 1024, heavy-tailed), so it is held against its own
    jackknife error, ``z = |error| / max(jackknife, 0.75 %)`` (3 % when the jackknife is smaller
    than 0.75 %). ``prestress`` (an injected error): False drops the ``-(f/r)`` term from the
    scalable side only."""
    from granresp.linalg.spectra import density_of_states, omega_star

    pk = dos_packing(seed_set)
    dense = dos_dense(seed_set)
    w_ref = omega_star(dense).omega_star
    w = dense.omega
    hi, lo = np.arange(1, len(w) + 1) / len(w), np.arange(len(w)) / len(w)
    out = {}
    for method, kw in (("kpm", {}), ("lanczos", dict(n_vectors=256))):
        s = density_of_states(pk, method, moments=DOS_MOMENTS, prestress=prestress, **kw)
        F = s.cumulative(w)
        o = omega_star(s)
        out[f"omega_star_error_{method}"] = o.omega_star / w_ref - 1.0
        out[f"jackknife_{method}"] = o.error / w_ref
        out[f"ks_{method}"] = float(max(np.abs(F - hi).max(), np.abs(F - lo).max()))
    out["z_kpm"] = abs(out["omega_star_error_kpm"]) / max(out["jackknife_kpm"], 0.0075)
    return out


DOS_SCALABLE = register(
    Statistic(
        "dos_scalable",
        "tests/linalg/test_spectra.py::test_scalable_dos_matches_dense_on_a_jammed_packing",
        dos_comparison,
        (
            Bound("omega_star_error_lanczos", -0.03, 0.03),
            Bound("ks_lanczos", hi=0.01),
            Bound("ks_kpm", hi=0.01),
            Bound("z_kpm", hi=5.0),
        ),
        {"the prestress term -(f/r) dropped from the scalable side": dict(prestress=False)},
    )
)


# ------------------------------------------------------------------------------ searches
# Tests that need a packing with a property scan the seeds of their set for the first
# that has it; "search" is how many they scan (RESULTS.md: the hit rate per seed).


@dataclass(frozen=True)
class Search:
    """The first seed of a set whose ``jam(n, p, seed, **jam_kw)`` satisfies ``pred``, among ``search``."""

    pred: Callable
    n: int
    p: float
    search: int
    jam_kw: dict = field(default_factory=dict)

    def find(self, seed_set: int):
        """(index in the set, packing); (-1, None) if no seed of the ``search`` has the property."""
        return first_seed(
            self.pred, seed_set, self.search, lambda s: granresp.jam(self.n, self.p, seed=s, **self.jam_kw)
        )

    def packing(self, seed_set: int):
        """The packing the test needs; AssertionError (naming the hit rate's source) if none."""
        k, pk = self.find(seed_set)
        assert pk is not None, (
            f"no seed among the {self.search} of seed set {seed_set} gives "
            f"jam({self.n}, {self.p:g}, {self.jam_kw}) with {self.pred.__name__} "
            "(RESULTS.md gives the measured hit rate)"
        )
        return pk


SEARCHES: dict[str, Search] = {}


def search_statistic(name, test, search: Search):
    SEARCHES[name] = search
    return register(
        Statistic(
            name,
            test,
            lambda k: {"first_hit": float(search.find(k)[0])},
            (Bound("first_hit", lo=0.0),),
            search=search.search,
        )
    )


def tile(pk, kx, ky):
    """The ``kx x ky`` periodic replica of ``pk`` (the same infinite packing)."""
    cell = np.asarray(pk.cell)
    sh = [a * cell[:, 0] + b * cell[:, 1] for a in range(kx) for b in range(ky)]
    pos = np.concatenate([pk.positions + s for s in sh])
    box = np.column_stack([kx * cell[:, 0], ky * cell[:, 1]])
    return granresp.Packing(
        positions=pos, radii=np.tile(pk.radii, kx * ky), box=box, law=pk.law, alpha=pk.alpha, epsilon=pk.epsilon
    )


def acoustic_min(m, q):
    """Smallest eigenvalue of ``A_ik = C_ijkl q_j q_l - p delta_ik`` (unit q)."""
    A = np.einsum("ijkl,j,l->ik", m.C, q, q) - m.pressure * np.eye(2)
    return float(np.linalg.eigvalsh(A)[0])


def shear_unstable(pk):
    # G_min < 0, not just "not stable_to_shear" (which a bulk-shear coupling can make False
    # with every shear modulus positive: one seed set in 40)
    return quiet_moduli(pk).G_min < 0


def negative_fixed_shape_G(pk):
    m = quiet_moduli(pk)
    return min(m.G_simple, m.G_pure) < -0.05 * m.K


def solid(pk):
    """Stable to shear, positive acoustic tensor along x and y, and its 1 x 8 replica stable
    (a positive A(q) at k -> 0 does not keep the replica's finite wavelengths stable: 1 seed set in 40)."""
    m = quiet_moduli(pk)
    return (
        m.stable_to_shear
        and min(acoustic_min(m, q) for q in np.eye(2)) > 0
        and granresp.stability(tile(pk, 1, 8)).stable
    )


def acoustically_soft(pk):
    """A(q) indefinite along x or y, and the 8-fold replica along the softer one a saddle."""
    m = quiet_moduli(pk)
    q = min(np.eye(2), key=lambda q: acoustic_min(m, q))
    if acoustic_min(m, q) >= 0:
        return False
    return granresp.stability(tile(pk, 1, 8) if q[1] == 1 else tile(pk, 8, 1)).n_negative > 0


def isostatic_plus_one(pk):
    return len(pk.backbone) == 2 * pk.n_nonrattlers - 1


def two_rattlers(pk):
    return pk.n_rattlers >= 2


def has_rattlers(pk):
    return pk.n_rattlers > 0


def no_rattlers(pk):
    return pk.n_rattlers == 0


HARD = "tests/linalg/test_hard_cases.py::"
search_statistic(
    "shear_unstable_64",
    HARD + "test_shear_unstable_fixed_box_packing_is_flagged",
    Search(shear_unstable, 64, 3e-2, 80, dict(law="hertz")),
)
search_statistic(
    "negative_G_64", "tests/jamming/test_jam.py::fixed_and_free_shape", Search(negative_fixed_shape_G, 64, 3e-2, 250)
)
search_statistic("two_rattlers_hertz_1e-6", HARD + "hertz_1e6", Search(two_rattlers, 64, 1e-6, 20, dict(law="hertz")))
search_statistic(
    "two_rattlers_overlap_1e-3",
    HARD + "test_contacts_with_round_off_overlaps",
    Search(two_rattlers, 64, 1e-3, 30, dict(law="overlap")),
)
search_statistic("isostatic_plus_one_20", HARD + "tiny", Search(isostatic_plus_one, 20, 1e-4, 40, dict(law="hertz")))
search_statistic(
    "solid_64",
    HARD + "test_elongated_and_strongly_sheared_cells_give_the_same_solid",
    Search(solid, 64, 3e-2, 20, dict(law="hertz")),
)
search_statistic(
    "acoustically_soft_64",
    HARD + "test_replica_with_a_negative_acoustic_tensor_is_a_saddle",
    Search(acoustically_soft, 64, 1e-6, 20, dict(law="hertz")),
)
search_statistic(
    "rattlers_128",
    "tests/response/test_moduli.py::test_rattlers_removed_by_hand_change_nothing",
    Search(has_rattlers, 128, 1e-3, 20, dict(law="hertz")),
)
search_statistic(
    "no_rattlers_32", "tests/test_properties.py::hertz", Search(no_rattlers, 32, 1e-2, 12, dict(law="hertz"))
)


def bound(stat: str, key: str) -> Bound:
    """The bound that statistic ``stat`` puts on ``key``."""
    return next(b for b in REGISTRY[stat].bounds if b.key == key)


# ---------------------------------------------------------------------- validation smoke


def smoke_validation(seed_set: int, out):
    """``granresp validate --smoke`` into ``out`` with every jammed ensemble drawn from seed set ``seed_set``.

    Returns (report path, wall seconds). Seed set 0 is the mode's own seeds (0, 1, …)."""
    import time

    import granresp.validate.scenes as VS
    from granresp.validate.runner import run_validation

    orig = VS._scene

    def seeded(data, name):
        if "files" not in data.get("packings", {}):
            data["packings"]["seed"] = seeds([0], seed_set)[0]
        return orig(data, name)

    t0 = time.perf_counter()
    with _patched(VS, "_scene", seeded):
        report = run_validation("smoke", out=out, quiet=True)
    return report, time.perf_counter() - t0


def smoke_defects(out) -> dict:
    """Claims of a smoke report whose value is not finite, or whose interval is not a finite [lo, hi]."""
    import json
    from pathlib import Path

    claims = json.loads((Path(out) / "claims.json").read_text())
    bad_value = [c["key"] for c in claims if not math.isfinite(c["value"])]
    bad_ci = [
        c["key"]
        for c in claims
        if c["key"] != "fig3a_residual"
        and not (math.isfinite(c["ci"][0]) and math.isfinite(c["ci"][1]) and c["ci"][0] <= c["ci"][1])
    ]
    return {"nonfinite_values": bad_value, "bad_intervals": bad_ci, "claims": [c["key"] for c in claims]}


def _smoke_values(seed_set, lose_crossover=False):
    """``lose_crossover`` (an injected error): the ring crossover length is never found (NaN)."""
    import tempfile

    import granresp.response.rings as R

    nan = (lambda *a, **k: math.nan) if lose_crossover else R.crossover_length
    with tempfile.TemporaryDirectory() as tmp, _patched(R, "crossover_length", nan):
        _, wall = smoke_validation(seed_set, tmp)
        d = smoke_defects(tmp)
    return {
        "defects": float(len(d["nonfinite_values"]) + len(d["bad_intervals"])),
        "claims": float(len(d["claims"])),
        "wall_seconds": wall,
    }


SMOKE = register(
    Statistic(
        "validation_smoke",
        "tests/validate/test_validate.py::test_smoke_report_has_every_claim_with_finite_numbers",
        _smoke_values,
        (Bound("defects", hi=0.0), Bound("claims", lo=30.0, hi=30.0), Bound("wall_seconds", hi=180.0)),
        {"the ring crossover length lost (NaN)": dict(lose_crossover=True)},
    )
)

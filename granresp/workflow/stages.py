"""Stage functions of a scene: each a plain function of its inputs' results.

The registry :data:`STAGES` holds every stage kind: its scope (``packing``:
once per packing; ``pressure``: once per pressure over its realisations;
``scene``: once), whether its result is cached on disk, what it does, what
the runner ships of it, and the function that evaluates it. An evaluator
``(ev, stage) -> result`` reads its inputs through the runner's lazy
evaluator ``ev`` (``ev.get(name)``, ``ev.packing(name)``,
``ev.physics(stage)``, ``ev.out``, ``ev.cache``) and calls the plain
``run_*`` function of those inputs. The
planner (:mod:`granresp.workflow.planner`) picks the stages a scene's observables need;
the runner (:mod:`granresp.workflow.runner`) executes them lazily through the cache.
"""

from __future__ import annotations

import functools
import hashlib
import os
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import meshio
import numpy as np

from ..coarse.fields import coarse_grain
from ..core.errors import ConvergenceError, UnstablePackingError
from ..core.files import temporary_beside
from ..core.packing import Packing
from ..fit.point import fit_moduli
from ..jamming.protocol import decompress, jam_series, ladder
from ..laws import PARAMETER_NAMES
from ..laws.kernels import SOURCE_HASH as LAWS_SOURCE_HASH
from ..linalg.conditioning import ShearUnstableWarning
from ..linalg.spectra import AUTO_DENSE_MAX_PARTICLES, KPM_SAMPLES, density_of_states, omega_star
from ..linalg.system import linear_system
from ..plot.figures import fit_comparison_figure, save_figure, save_fit_vtu
from ..response import default_particle
from ..response.compliance import crossover_of, harmonic_wavevectors, wave_compliance
from ..response.correlation import bond_correlation, peak_length
from ..response.dipoles import dipole_ensemble
from ..response.loads import LOADS, make_load, respond
from ..response.loads.wave_force import wavevectors
from ..response.moduli import elastic_moduli
from ..response.rings import ring_stats
from ..response.sound import bulk_lengths, sound_speeds
from .cache import stage_key
from .figures import FIGURES
from .fingerprint import function_fingerprint
from .scene import SceneError

#: module-level names of this module that are the cache's machinery, not a stage's computation
_NOT_CODE = frozenset({"STAGES", "StageDef", "stage_version", "stage_fingerprint"})


@functools.cache
def stage_fingerprint(kind: str) -> str:
    """Fingerprint of the code a stage kind runs (:mod:`granresp.workflow.fingerprint`).

    Its evaluator and everything that names, plus the rebuilding of the packing
    from its stored state, which every stage reads, plus the sources of the contact laws
    (:data:`granresp.laws.kernels.SOURCE_HASH`): editing any law recomputes every stage.
    """
    # the laws reach the stages as objects (method calls the name graph does not follow): the
    # sources of every law, their numerics and kernels, in every key
    parts = (
        function_fingerprint(STAGES[kind].evaluate, _NOT_CODE),
        function_fingerprint(packing_from_state),
        LAWS_SOURCE_HASH,
    )
    return hashlib.sha256(" ".join(parts).encode()).hexdigest()[:24]


def stage_version(kind: str) -> str:
    """The code version in a stage's cache key: its fingerprint, plus the stage's revision if > 1.

    A revision forces a recomputation that no code change shows (e.g. a changed external input).
    """
    rev = STAGES[kind].revision
    return stage_fingerprint(kind) if rev == 1 else f"{stage_fingerprint(kind)}+r{rev}"


# ------------------------------------------------------------------ helpers
def packing_to_state(pk) -> dict:
    return dict(
        positions=np.asarray(pk.positions),
        radii=np.asarray(pk.radii),
        box=np.asarray(pk.box),
        law=pk.law,
        alpha=pk.alpha,
        epsilon=pk.epsilon,
        law_params=dict(pk.law_params),
        metadata=dict(pk.metadata),
    )


def packing_from_state(state: dict):

    return Packing(**state)


# ------------------------------------------------------------------ stage functions
def run_packing(params: dict, progress=False, cache=None):
    """The packing of ``params`` (a file, or ``jam``), sharing ladder rungs through ``cache``.

    ``jam(n, p)`` walks the rungs :func:`granresp.jamming.protocol.ladder` ``(p)``, and
    each rung is the packing ``jam`` makes at that pressure. With a cache,
    the deepest rung already cached is continued (:func:`decompress`,
    bit-identical to jamming from scratch) and the rungs passed on the way
    are cached under their own keys, so an ensemble over decades of pressure
    costs one ladder per seed. Square cells only (a shear-stabilised cell's
    continuation is valid but not bit-identical, so it is not shared).
    """

    if params.get("file"):
        return packing_to_state(Packing.load(params["file"]))
    rungs = ladder(params["pressure"])
    box = params.get("box", "isotropic")

    def key(q):  # as the planner keys a packing stage
        return stage_key("packing", {**params, "pressure": q}, [], stage_version("packing"))

    # a rung is shared only if it is the packing jam makes at its own pressure
    shared = (
        [j for j in range(len(rungs) - 1) if ladder(rungs[j]) == rungs[: j + 1]]
        if cache is not None and box == "isotropic"
        else []
    )
    start, found = None, None
    for j in reversed(shared):
        hit, found = cache.get("packing", key(rungs[j]))
        if hit:
            start = j
            break
    if start is not None:
        series = decompress(packing_from_state(found), rungs[start + 1 :], progress=progress)
        done = rungs[start + 1 :]
    else:
        series = jam_series(
            params["n"],
            rungs,
            law=params["law"],
            seed=params["seed"],
            polydispersity=params["polydispersity"],
            alpha=params["alpha"],
            box=box,
            progress=progress,
            **{k: params[k] for k in PARAMETER_NAMES if k in params and k != "alpha"},
        )
        done = rungs
    for q, pk in zip(done[:-1], series[:-1]):
        j = rungs.index(q)
        if j in shared and not cache.has("packing", key(q)):
            cache.put("packing", key(q), packing_to_state(pk), lineage={"packing": stage_version("packing")})
    return packing_to_state(series[-1])


def run_contacts(pk) -> dict:
    s = pk.summary()
    return {
        k: s[k]
        for k in (
            "N",
            "law",
            "law_params",
            "pressure",
            "pressure_unit",
            "reduced_pressure",
            "packing_fraction",
            "n_contacts",
            "n_rattlers",
            "z",
            "delta_z",
            "z_iso_finite",
            "relative_residual",
            "balance_floor",
        )
    }


def run_system(pk, physics: dict, loads=(), moduli=True, moduli_prestress=None):
    """Factorise once each distinct system the packing's loads need (cached on the packing).

    A system is a (prestress, held set) pair. Global loads and the moduli share
    the free system; periodic local loads too; a clamped local load holds the
    particles beyond ``R_c`` and so has its own. A load with its own
    ``prestress`` (differing from ``physics``) needs the system of that prestress, and so do
    the moduli with ``moduli_prestress`` (``observables.moduli.prestress_off``; None: ``physics``'s).
    """

    systems, out = [], []

    def add(prestress, held):
        for p, h in systems:
            if p == prestress and (h is None) == (held is None) and (h is None or np.array_equal(h, held)):
                return
        systems.append((prestress, held))

    if moduli:
        add(bool(physics["prestress"] if moduli_prestress is None else moduli_prestress), None)
    for ld in loads:
        held = make_load(ld).held(pk)  # a global load and an unclamped local one hold none
        add(bool(ld.get("prestress", physics["prestress"])), held)
    for prestress, held in systems:
        out.append(linear_system(pk, prestress=prestress, held=held, solver=physics["solver"]))
    return out


def run_moduli(pk, physics: dict) -> dict:
    """Moduli in the law's unit; a packing unstable to shear is recorded (``stable_to_shear``), not warned about.

    ``physics["prestress"]``: the moduli's own (False with ``observables.moduli.prestress_off``: the
    unstressed network's, :func:`granresp.elastic_moduli` ``prestress=False``), recorded as ``prestress``.
    """
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ShearUnstableWarning)  # the report counts them in one line
        m = elastic_moduli(pk, prestress=physics["prestress"], solver=physics["solver"])
    info = m.solver_info
    # elastic_moduli already reports in the packing's unit system (pk.units), the unit of reduced_pressure
    return {
        "reduced": m.as_dict(),
        "C": np.asarray(m.C).tolist(),
        "solver_info": _info(info),
        "stable_to_shear": bool(m.stable_to_shear),
        "G_min": float(m.G_min),
        "unit": m.unit,
        "prestress": bool(m.prestress),
    }


def _info(info) -> dict:
    out = {}
    for k in ("method", "iterations", "residual", "seconds", "converged", "setup_seconds"):
        v = getattr(info, k, None)
        out[k] = v.item() if isinstance(v, np.generic) else v
    return out


def run_response(pk, ld: dict, physics: dict):

    return respond(pk, make_load(ld), solver=physics["solver"], prestress=physics["prestress"])


def ring_edges(n: int, opts: dict) -> np.ndarray:
    """Ring edges in units of the mean diameter (the same for every realisation).

    From 1 to ``r_max`` (default ``0.4 sqrt(N)``), ``bins`` rings equally wide
    (``spacing = "linear"``) or equally wide in ``log r`` (``"log"``: resolves the
    rise of ``h r^2`` over the first few diameters, Fig. 3b of the paper is log-log).
    """
    r_max = float(opts.get("r_max") or 0.4 * np.sqrt(n))
    if opts.get("spacing", "linear") == "log":
        return np.geomspace(1.0, r_max, int(opts["bins"]) + 1)
    return np.linspace(1.0, r_max, int(opts["bins"]) + 1)


def run_rings(pk, resp, opts: dict) -> dict:

    edges_d = ring_edges(pk.n, opts)
    particle = _loaded_particle(pk, resp)
    s = ring_stats(pk, resp, particle, edges_d * 2 * pk.mean_radius)
    return dict(edges=edges_d, count=s.count, sum=s.sum, sumsq=s.sumsq, delta_z=s.delta_z, realisations=1)


def run_correlation(pk, resp, opts: dict) -> dict:
    """The bond-length-change profile of one dipole response (:func:`granresp.response.correlation.bond_correlation`).

    ``edges`` in mean diameters (:func:`ring_edges`: from 1 to ``r_max``,
    default ``0.4 sqrt(N)``, the same for every realisation so that they
    average; bonds beyond the clamp or half the cell are left out), ``count``,
    ``C`` (dimensionless), ``r`` (``<d>``) and ``r4C`` (``<d>^4``) per bin, and
    ``peak_length`` (``<d>``, NaN if no bin is populated).
    """
    edges = ring_edges(pk.n, {"bins": opts["bins"], "spacing": opts["spacing"], "r_max": opts.get("r_max")})
    bc = bond_correlation(pk, resp, edges)
    try:
        peak = peak_length(bc.r, bc.r4C, bc.count)
    except ValueError:
        peak = float("nan")
    return dict(edges=bc.edges, count=bc.count, C=bc.C, r=bc.r, r4C=bc.r4C, peak_length=peak)


def run_dipoles(pk, opts: dict, physics: dict) -> dict:
    """``opts["n"]`` dipoles over the cell from one factorisation (:func:`granresp.response.dipole_ensemble`).

    ``edges`` as :func:`ring_edges` (the same for every realisation, so that they pool), capped at
    half the smaller cell height; per bin ``count``, ``C``, ``r`` (``<d>``), ``r4C`` and
    ``C_stderr`` over the dipoles; ``peak_length`` (``<d>``, NaN if no bin is populated) and, with
    ``images``, ``image_factor``, ``C_corrected`` and ``peak_length_corrected``.
    """
    edges = ring_edges(pk.n, {"bins": opts["bins"], "spacing": opts["spacing"], "r_max": opts.get("r_max")})
    e = dipole_ensemble(
        pk,
        n=int(opts["n"]),
        edges=edges,
        prestress=physics["prestress"],
        solver=physics["solver"],
        images=bool(opts["images"]),
    )
    m = e.mean
    out = dict(edges=m.edges, count=m.count, C=m.C, r=m.r, r4C=m.r4C, C_stderr=e.C_stderr)
    out.update(peak_length=e.peak_length, peak_lengths=e.peak_lengths, dipoles=e.n)
    if opts["images"]:
        out.update(
            image_factor=e.image_factor, C_corrected=e.corrected.C, peak_length_corrected=e.peak_length_corrected
        )
    return out


def run_density_of_states(pk, opts: dict, physics: dict) -> dict:
    """D(omega), omega* and the lengths ``c / omega*`` of one packing (:func:`granresp.density_of_states`).

    The sound speeds (:func:`granresp.response.sound_speeds`) from :func:`granresp.elastic_moduli` with
    the scene's prestress and solver, computed here (not read from the ``moduli`` stage, which raises
    on an unstable packing: this stage records it). Frequencies reduced by ``omega_0`` (raw ``1/time``,
    :func:`granresp.linalg.spectra.frequency_unit`): ``omega_grid_reduced`` (bin centres),
    ``dos_reduced`` (fraction of the modes per unit reduced frequency), ``omega_star_reduced`` and its
    stochastic error, ``resolution_reduced``, ``plateau`` (of ``dos_reduced``); ``c_L``, ``c_T`` in
    ``<d> omega_0``, ``M_L``, ``M_T`` in the packing's stress unit, ``density`` internal,
    ``length_L``, ``length_T`` in ``<d>``; ``seconds`` the spectrum's wall time. A packing that is
    a saddle (:class:`~granresp.core.errors.UnstablePackingError`), an omega* that cannot be found
    (``ValueError``) or a long wave with no real speed leaves the quantities it makes undefined NaN
    and says why in ``refusal`` (None when every one is defined).
    """
    nan = float("nan")
    prestress = bool(physics["prestress"])
    out = dict(
        omega_grid_reduced=np.zeros(0),
        dos_reduced=np.zeros(0),
        omega_star_reduced=nan,
        omega_star_error_reduced=nan,
        omega_star_resolved=False,
        resolution_reduced=nan,
        plateau=nan,
        omega_0=nan,
        n_modes=2 * pk.n_nonrattlers - 2,
        n_rattlers=pk.n_rattlers,
        n_translations=2,
        n_zero=-1,
        method=opts["method"],
        mass=opts["mass"],
        prestress=prestress,
        c_L=nan,
        c_T=nan,
        M_L=nan,
        M_T=nan,
        density=nan,
        length_L=nan,
        length_T=nan,
        seconds=0.0,
    )
    refusals = []
    spec = star = sound = None
    try:
        spec = density_of_states(
            pk,
            opts["method"],
            prestress=prestress,
            mass=opts["mass"],
            bins=int(opts["bins"]),
            moments=int(opts["moments"]),
            n_vectors=None if opts["n_vectors"] is None else int(opts["n_vectors"]),
            participation=False,  # not stored: dense eigh without eigenvectors, half the time and memory
        )
    except UnstablePackingError as exc:
        refusals.append(f"no density of states: {exc}")
    if spec is not None:
        w0 = spec.omega_0
        out.update(
            omega_grid_reduced=spec.omega_grid_reduced,
            dos_reduced=spec.dos_reduced,
            resolution_reduced=spec.resolution / w0,
            omega_0=w0,
            n_modes=int(spec.n_modes),
            n_rattlers=int(spec.n_rattlers),
            n_translations=int(spec.n_translations),
            n_zero=int(spec.n_zero),
            method=spec.method,
            seconds=float(spec.seconds),
        )
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", UserWarning)  # an unresolved omega* is recorded (omega_star_resolved)
                star = omega_star(spec, level=float(opts["level"]), smoothing=float(opts["smoothing"]))
        except ValueError as exc:
            refusals.append(f"no omega*: {exc}")
    if star is not None:
        out.update(
            omega_star_reduced=star.omega_star_reduced,
            omega_star_error_reduced=star.error / spec.omega_0,
            omega_star_resolved=bool(star.resolved),
            plateau=star.plateau * spec.omega_0,
        )
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ShearUnstableWarning)  # a negative acoustic modulus is refused below
            m = elastic_moduli(pk, prestress=prestress, solver=physics["solver"])
        sound = sound_speeds(pk, m, mass=opts["mass"])
    except UnstablePackingError as exc:
        refusals.append(f"no sound speeds: {exc}")
    if sound is not None:
        out.update({k: getattr(sound, k) for k in ("c_L", "c_T", "M_L", "M_T", "density")})
        if spec is None:
            out["omega_0"] = sound.omega_0
    if sound is not None and star is not None:
        out["length_L"], out["length_T"] = bulk_lengths(sound, star)
    out["refusal"] = "; ".join(refusals) or None
    return out


#: the compliance solves' target relative residual, and the ceiling above which a solve is refused
COMPLIANCE_TOL, COMPLIANCE_RESIDUAL_CEILING = 1e-10, 1e-8

#: the shortest wavelength (mean diameters) a compliance harmonic may have: a few grains
MIN_WAVELENGTH = 2.0


def compliance_wavevectors(pk, harmonics, source="<scene>", label="") -> np.ndarray:
    """``(n, 0), (0, n)`` of each harmonic, refusing any whose wavelength is below :data:`MIN_WAVELENGTH`.

    Raises :class:`~granresp.workflow.scene.SceneError` naming ``observables.compliance.harmonics``,
    the packing's periods ``2 pi / |q(1, 0)|``, ``2 pi / |q(0, 1)|`` (its sides, for a rectangular cell)
    and the harmonics refused: never dropped silently.
    """
    idx = harmonic_wavevectors(harmonics)
    lam = 2.0 * np.pi / np.linalg.norm(wavevectors(pk, idx), axis=1) / pk.units.length
    period = 2.0 * np.pi / np.linalg.norm(wavevectors(pk, [[1, 0], [0, 1]]), axis=1) / pk.units.length
    short = sorted({int(n) for n, w in zip(np.abs(idx).max(axis=1), lam) if w < MIN_WAVELENGTH})
    if short:
        n_max = int(np.floor(period.min() / MIN_WAVELENGTH))
        raise SceneError(
            source,
            "observables.compliance.harmonics",
            f"harmonics {short} have wavelengths L / n below {MIN_WAVELENGTH:g} <d> on packing {label or '?'}: "
            f"its cell's periods are L = {period[0]:.4g} x {period[1]:.4g} <d>, so n <= {n_max}; drop those "
            "harmonics or use larger packings",
        )
    return idx


def run_compliance(pk, opts: dict, physics: dict, source="<scene>", label="") -> dict:
    """M(q) of one periodic packing at the scene's harmonics, per polarisation (:func:`granresp.wave_compliance`).

    ``polarisations``: ``{polarisation: Compliance.as_dict() + ratio (M / M0) + crossover_wavelength}``
    (wavelengths and the crossover in ``<d>``, ``M``, ``M0`` in the packing's stress unit, NaN crossover
    when not bracketed, :func:`granresp.response.crossover_of` with ``opts["fraction"]``); ``harmonics``,
    ``fraction``, ``prestress``, ``periods`` (``<d>``), ``n_free`` and the largest solver ``residual``.
    One factorisation and one elastic tensor (for ``M0``) serve every wavevector and polarisation.
    """
    idx = compliance_wavevectors(pk, opts["harmonics"], source, label)
    prestress, solver = bool(physics["prestress"]), physics["solver"]
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ShearUnstableWarning)  # the moduli observable reports it, not this stage
        m = elastic_moduli(pk, prestress=prestress, solver=solver)
    pols, residual, n_free = {}, 0.0, 0
    for pol in opts["polarisations"]:
        # the long waves of a packing near jamming are its softest response: a direct solve's residual
        # floor, ~eps ||A|| ||x|| / ||b||, reaches the 1e-10 target at p = 1e-6 (1.4e-10 measured, N = 1e4);
        # such a solve is kept with its residual recorded, a residual above the ceiling refused
        c = wave_compliance(
            pk, idx, pol, prestress=prestress, solver=solver, moduli=m, tol=COMPLIANCE_TOL, raise_on_fail=False
        )
        if not c.solver_info.residual <= COMPLIANCE_RESIDUAL_CEILING:
            raise ConvergenceError(
                f"compliance ({pol}) of packing {label or '?'}: relative residual {c.solver_info.residual:.2e} "
                f"above {COMPLIANCE_RESIDUAL_CEILING:.0e}",
                history=[c.solver_info.residual],
                info=c.solver_info,
            )
        ratio = c.ratio
        pols[pol] = {
            **c.as_dict(),
            "ratio": ratio.tolist(),
            "crossover_wavelength": crossover_of(c.wavelength, ratio, float(opts["fraction"])),
        }
        residual, n_free = max(residual, float(c.solver_info.residual)), int(c.n_free)
    period = 2.0 * np.pi / np.linalg.norm(wavevectors(pk, [[1, 0], [0, 1]]), axis=1) / pk.units.length
    return {
        "polarisations": pols,
        "harmonics": [int(n) for n in opts["harmonics"]],
        "fraction": float(opts["fraction"]),
        "prestress": prestress,
        "periods": period.tolist(),
        "n_free": n_free,
        "residual": residual,
        "converged": bool(residual <= COMPLIANCE_TOL),
    }


def _loaded_particle(pk, resp):

    p = getattr(resp.load, "particle", None)
    return default_particle(pk) if p is None else p


def run_coarse(pk, resp, opts: dict, path) -> dict:

    f = coarse_grain(pk, resp, grid=int(opts["grid"]), width=opts["width"])
    ny, nx = f.shape[:2]
    pts = np.column_stack([np.asarray(f.points).reshape(-1, 2), np.zeros(nx * ny)]) if hasattr(f, "points") else None
    if pts is None:
        X, Y = np.meshgrid(f.x, f.y)
        pts = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    data = {}
    for name in ("stress", "dstress"):
        a = getattr(f, name, None)
        if a is not None:
            a = np.asarray(a).reshape(-1, 2, 2)
            for c, (i, j) in {"xx": (0, 0), "yy": (1, 1), "xy": (0, 1)}.items():
                data[f"{name}_{c}"] = a[:, i, j]
    if getattr(f, "displacement", None) is not None:
        u = np.asarray(f.displacement).reshape(-1, 2)
        data["displacement"] = np.column_stack([u, np.zeros(len(u))])
    if getattr(f, "density", None) is not None:
        data["density"] = np.asarray(f.density).ravel()
    path = Path(path)
    # a temporary of its own (two runs writing one field at once do not share it), with the umask's mode
    tmp = temporary_beside(path, ".tmp.vtu")
    try:
        meshio.Mesh(pts, [("vertex", np.arange(len(pts))[:, None])], point_data=data).write(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return {"file": str(path), "shape": [ny, nx]}


def run_fe_fit(packings, ld: dict, opts: dict, physics: dict, folder, figure: bool) -> dict:

    load = make_load(ld)
    fit = fit_moduli(
        packings,
        force=load.force,
        width=opts["width"],
        boundary=load.boundary,
        n_bootstrap=int(opts["n_bootstrap"]),
        solver=physics["solver"],
        # n_ratio: not a scene option; set only by the validation's smoke mode (a coarser K/G grid,
        # granresp.validate.scenes.hertz_scene)
        **({"n_ratio": int(opts["n_ratio"])} if "n_ratio" in opts else {}),
    )
    # fit_moduli reports the moduli in the packings' unit system (fit.units), like elastic_moduli
    out = {
        "K": float(fit.K),
        "G": float(fit.G),
        "K_phys": float(fit.K_phys),
        "G_phys": float(fit.G_phys),
        "K_ci": np.asarray(fit.K_ci, float).tolist(),
        "G_ci": np.asarray(fit.G_ci, float).tolist(),
        "unit": fit.unit,
        "ratio": float(fit.ratio),
        "residual": {k: float(v) for k, v in fit.residual.items()},
        "boundary": fit.boundary,
        "clamp_radius": float(fit.clamp_radius) if load.boundary.held else None,
        "width": float(fit.width),
        "realisations": int(fit.realisations),
        # (B, 2) bootstrap samples of (K, G) over realisations, reduced: lets ensemble claims
        # (exponents across pressures) propagate each pressure's interval
        "bootstrap": np.asarray(fit.bootstrap, float).tolist(),
    }
    files = [str(p) for p in save_fit_vtu(fit, folder)]
    if figure:
        fig = fit_comparison_figure(fit)
        files += [str(p) for p in save_figure(fig, Path(folder) / "fe_comparison")]
    out["files"] = files
    return out


def written_files(value) -> list[str]:
    """The files a file-writing stage's result names (``"file"`` and ``"files"``), as written."""
    if not isinstance(value, dict):
        return []
    return [*([value["file"]] if "file" in value else []), *value.get("files", [])]


# ------------------------------------------------------------------ evaluators and the registry
def _packing_of(ev, st):
    return ev.packing(f"{st.label}/packing")


def evaluate_packing(ev, st):
    return run_packing(st.params, progress=ev.progress, cache=ev.cache)


def evaluate_contacts(ev, st):
    return run_contacts(_packing_of(ev, st))


def evaluate_system(ev, st):
    mod = ev.P.stages.get(f"{st.label}/moduli")  # the moduli's own prestress (prestress_off), if it has one
    own = mod.params.get("prestress") if mod is not None else None
    return run_system(_packing_of(ev, st), ev.physics(st), st.params["loads"], st.params["moduli"], own)


def evaluate_moduli(ev, st):
    ev.get(f"{st.label}/system")  # the factorisation, cached on the packing for every load
    return run_moduli(_packing_of(ev, st), ev.physics(st))


def evaluate_response(ev, st):
    ev.get(f"{st.label}/system")
    return run_response(_packing_of(ev, st), st.params["load"], ev.physics(st))


def evaluate_rings(ev, st):
    return run_rings(_packing_of(ev, st), ev.get(st.deps[1]), st.params["opts"])


def evaluate_correlation(ev, st):
    return run_correlation(_packing_of(ev, st), ev.get(st.deps[1]), st.params["opts"])


def evaluate_dipoles(ev, st):
    return run_dipoles(_packing_of(ev, st), st.params["opts"], ev.physics(st))


def evaluate_density_of_states(ev, st):
    return run_density_of_states(_packing_of(ev, st), st.params["opts"], ev.physics(st))


def evaluate_compliance(ev, st):
    return run_compliance(_packing_of(ev, st), st.params["opts"], ev.physics(st), ev.P.scene.source, st.label)


def evaluate_coarse(ev, st):
    safe = st.label.replace("/", "_").replace(":", "_").replace("=", "")
    return run_coarse(
        _packing_of(ev, st),
        ev.get(st.deps[1]),
        st.params["opts"],
        ev.out / "fields" / f"{safe}_{st.sub.split(':')[1]}.vtu",
    )


def evaluate_fe_fit(ev, st):
    return run_fe_fit(
        [ev.packing(d) for d in st.deps],
        st.params["load"],
        st.params["opts"],
        ev.physics(st),
        ev.out / "fits" / st.label.replace("=", ""),
        st.params["figure"],
    )


def evaluate_plot(ev, st):
    return FIGURES[st.params["figure"]](ev, st)


# ------------------------------------------------------------------ what the planner keys
# ``(scene, needed sub-stages, physics, load name) -> (params, dependency subs)`` of each per-packing stage
# kind after ``packing``: the params are what its cache key hashes
def _contacts_params(scene, need, phys, load):
    return {}, ["packing"]


def moduli_prestress(scene) -> bool:
    """The prestress the moduli are computed with: ``[physics] prestress`` unless
    ``observables.moduli.prestress_off`` (then the unstressed network's, ``prestress = False``)."""
    return bool(scene.physics["prestress"]) and not scene.observables.get("moduli", {}).get("prestress_off", False)


def _system_params(scene, need, phys, load):
    served = [scene.load(x.split(":", 1)[1]) for x in need if x.startswith("response:")]
    # the moduli's own prestress (prestress_off) is not in this key: the system stage is not cached and
    # its key is in every response's, which does not depend on it (it reads it from the moduli stage)
    return {**phys, "moduli": "moduli" in need, "loads": served}, ["packing"]


def _moduli_params(scene, need, phys, load):
    # the moduli's own prestress (prestress_off) only where it differs from [physics], as a load's:
    # ``ev.physics`` takes it from these params, and a scene without the option keeps its keys
    p = moduli_prestress(scene)
    return {**phys, **({"prestress": p} if p != phys["prestress"] else {})}, ["packing", "system"]


def _response_params(scene, need, phys, load):
    ld = scene.load(load)
    # a load's own prestress (kept by the scene only where it differs from [physics]) is the one its
    # response is computed with: ``ev.physics`` takes it from these params
    return {"load": ld, **phys, **({"prestress": ld["prestress"]} if "prestress" in ld else {})}, ["packing", "system"]


def _rings_params(scene, need, phys, load):
    # "linear" spacing is the default and left out of the key: giving it or not shares the entries
    opts = {k: v for k, v in scene.observables["rings"].items() if not (k == "spacing" and v == "linear")}
    return {"opts": opts}, ["packing", f"response:{load}"]


def _correlation_params(scene, need, phys, load):
    # only the binning: which loads the observable names is in the stage's name, not its key
    opts = {k: scene.observables["bond_correlation"][k] for k in ("bins", "r_max", "spacing")}
    return {"opts": opts}, ["packing", f"response:{load}"]


def _dipoles_params(scene, need, phys, load):
    return {"opts": scene.observables["dipoles"], **phys}, ["packing"]


def _density_of_states_params(scene, need, phys, load):
    # not the moduli stage: it raises on an unstable packing, which this stage records (run_density_of_states)
    return {"opts": scene.observables["density_of_states"], **phys}, ["packing"]


def _compliance_params(scene, need, phys, load):
    # n_bootstrap is the per-pressure interval's (results.json), not this stage's: left out of its key
    opts = {k: v for k, v in scene.observables["compliance"].items() if k != "n_bootstrap"}
    return {"opts": opts, **phys}, ["packing"]


def _coarse_params(scene, need, phys, load):
    return {"opts": scene.observables["fields"]}, ["packing", f"response:{load}"]


# ``(plan, stage, n_of) -> (cost law name, size variables)`` of each stage kind (:mod:`.costs`):
# ``n_of(label)`` is the particle number of a packing of the plan
def _n_size(P, st, n_of):
    return st.kind, {"n": n_of(st.label)}


def _packing_size(P, st, n_of):
    if "file" in st.params:
        return "packing_file", {"n": n_of(st.label)}
    return "packing", {"n": n_of(st.label), "inv_p": 1.0 / st.params["pressure"]}


def _holds(ld: dict) -> bool:
    """Whether a scene's load holds particles (a clamped local load): then it has a system of its own."""
    return bool(make_load(ld).boundary.held) if LOADS[ld["type"]].local else False


def _system_size(P, st, n_of):
    loads = st.params["loads"]
    default = P.scene.physics["prestress"]
    held = [_holds(ld) for ld in loads]
    # one free system per prestress the moduli and the unclamped loads use (a load may set its own)
    free = {default} if st.params["moduli"] else set()
    free |= {ld.get("prestress", default) for ld, h in zip(loads, held) if not h}
    # the systems are factorised one by one and all held: copies x the law of one (not the law of
    # copies x n, whose n^1.33 and n^1.5 over-counted the lengths scene's 4 systems 1.6x and 2x)
    return "system", {"n": n_of(st.label), "copies": float(max(sum(held) + len(free), 1))}


def _coarse_size(P, st, n_of):
    return "coarse", {"n": n_of(st.label), "grid": float(st.params["opts"]["grid"])}


def _correlation_size(P, st, n_of):
    # not measured by bench_costs.py: the rings law stands in (the same work, one pass over the
    # contacts with bincount, linear in n)
    return "rings", {"n": n_of(st.label)}


def _dipoles_size(P, st, n_of):
    # a factorisation, a block of rhs solves and a pass over the bonds per dipole; with the images
    # divided out also K and G (a second factorisation) and the image sums (bench_costs_obs.py)
    opts = st.params["opts"]
    return ("dipoles:images" if opts["images"] else "dipoles"), {"n": n_of(st.label), "rhs": float(opts["n"])}


def _density_of_states_size(P, st, n_of):
    # dense eigh ~ n^3; kpm ~ moments x (vectors x n) sparse products (n_vectors auto: ~KPM_SAMPLES / 2n,
    # so the work is ~ flat in n), plus a factorisation for the inertia ~ the system's law (bench_costs_obs.py)
    opts, n = st.params["opts"], n_of(st.label)
    method = opts["method"]
    if method == "auto":
        method = "dense" if n <= AUTO_DENSE_MAX_PARTICLES else "kpm"
    if method == "dense":
        return "density_of_states:dense", {"n": n}
    vectors = opts["n_vectors"] or float(np.clip(np.ceil(KPM_SAMPLES / max(2 * n - 2, 1)), 16, 1024))
    # lanczos: the shift-invert Lanczos of its 256 lowest modes dominates at these sizes (a law over n)
    return f"density_of_states:{method}", {"n": n, "work": float(opts["moments"]) * vectors * n}


def _compliance_size(P, st, n_of):
    # the factorisation and 2 right-hand sides per wavevector and polarisation (bench_costs_obs.py)
    opts = st.params["opts"]
    return "compliance", {"n": n_of(st.label), "rhs": 4.0 * len(opts["harmonics"]) * len(opts["polarisations"])}


def _fe_fit_size(P, st, n_of):
    return "fe_fit", {"rn": sum(n_of(d.rsplit("/", 1)[0]) for d in st.deps)}


def _plot_size(P, st, n_of):
    labels = {d.rsplit("/", 1)[0] for d in st.deps}
    n = np.mean([n_of(lb) for lb in labels]) if labels else 1.0
    return st.sub, {"size": max(len(st.deps), 1) * n}


@dataclass(frozen=True)
class StageDef:
    """One stage kind of the registry.

    Attributes
    ----------
    kind : str
        Its name (the key of :data:`STAGES`, the cache folder).
    scope : {"packing", "pressure", "scene"}
        What one execution covers.
    cached : bool
        Stored in the cache (False: in memory only, e.g. the factorisation).
    does : str
        What it does, for ``granresp plan``.
    evaluate : callable
        ``(ev, stage) -> result``.
    ships, writes_files, params, sizes, per_load, revision
        What a task ships, whether it writes files, what the planner keys, what the cost model
        sizes, one per load, and a revision to bump: each documented with its attribute below.
    """

    kind: str
    scope: str  #: "packing" | "pressure" | "scene"
    cached: bool  #: False: in-memory only (e.g. the factorisation)
    does: str
    evaluate: Callable  #: ``(ev, stage) -> result``
    #: what a per-packing task ships of it: "summary" (into results.json), "arrays" (α and u⊥ per contact,
    #: for the ensemble distributions) or None (an input of other stages only)
    ships: str | None = None
    #: it writes files into the output folder (named by its result's ``"file"`` or ``"files"``): the
    #: output folder is part of its key (:func:`granresp.workflow.planner.plan`) and its entry records
    #: each file's SHA-256, so a cache hit serves only the very files it wrote (:meth:`.Cache.get`)
    writes_files: bool = False
    #: ``(scene, needed subs, physics, load name) -> (params, dependency subs)``: what the planner keys
    #: (per-packing kinds after ``packing``; None: planned by the planner itself)
    params: Callable | None = None
    #: ``(plan, stage, n_of) -> (cost law name, size variables)``: what the cost model sizes (:mod:`.costs`)
    sizes: Callable = _n_size
    #: planned once per load of the scene (``response:<load>``)
    per_load: bool = False
    #: an override, not needed for correctness (the code fingerprint is in the key): bump it to
    #: recompute this stage and its dependents when something no code shows has changed
    revision: int = 1


STAGES = {
    s.kind: s
    for s in [
        StageDef(
            "packing",
            "packing",
            True,
            "jam to the target pressure (or read the packing file)",
            evaluate_packing,
            sizes=_packing_size,
        ),
        StageDef(
            "contacts",
            "packing",
            True,
            "contacts, rattlers, z and Δz",
            evaluate_contacts,
            ships="summary",
            params=_contacts_params,
        ),
        StageDef(
            "system",
            "packing",
            False,
            "assemble and factorise the dynamical matrix once (direct or AMG); serves every load on this packing",
            evaluate_system,
            params=_system_params,
            sizes=_system_size,
        ),
        StageDef(
            "moduli",
            "packing",
            True,
            "global elastic tensor C, K, G (energy and stress-strain)",
            evaluate_moduli,
            ships="summary",
            params=_moduli_params,
        ),
        StageDef(
            "response",
            "packing",
            True,
            "linear response u, u∥, u⊥, α, δf to one load",
            evaluate_response,
            ships="arrays",
            params=_response_params,
            per_load=True,
        ),
        StageDef(
            "rings",
            "packing",
            True,
            "ring statistics of δf_r about the inflated grain",
            evaluate_rings,
            ships="summary",
            params=_rings_params,
            per_load=True,
        ),
        StageDef(
            "correlation",
            "packing",
            True,
            "bond-length-change profile C(r) and r^4 C(r) about the dipole's bond",
            evaluate_correlation,
            ships="summary",
            params=_correlation_params,
            sizes=_correlation_size,
            per_load=True,
        ),
        StageDef(
            "dipoles",
            "packing",
            True,
            "n force dipoles over the cell from one factorisation: pooled C(r), r^4 C, ℓ_c (images divided out)",
            evaluate_dipoles,
            ships="summary",
            params=_dipoles_params,
            sizes=_dipoles_size,
        ),
        StageDef(
            "density_of_states",
            "packing",
            True,
            "vibrational density of states D(omega), omega*, sound speeds and the lengths c / omega*",
            evaluate_density_of_states,
            ships="summary",
            params=_density_of_states_params,
            sizes=_density_of_states_size,
        ),
        StageDef(
            "compliance",
            "packing",
            True,
            "M(q) under sinusoidal body forces at the scene's harmonics, per polarisation, and the crossover",
            evaluate_compliance,
            ships="summary",
            params=_compliance_params,
            sizes=_compliance_size,
        ),
        StageDef(
            "coarse",
            "packing",
            True,
            "coarse-grained stress/displacement fields on a grid (VTU)",
            evaluate_coarse,
            ships="summary",
            writes_files=True,
            params=_coarse_params,
            sizes=_coarse_size,
            per_load=True,
        ),
        StageDef(
            "fe_fit",
            "pressure",
            True,
            "coarse-grain around the loaded grain, solve FE continuum (meshing), fit K and G (granresp.fit_moduli)",
            evaluate_fe_fit,
            writes_files=True,
            sizes=_fe_fit_size,
        ),
        StageDef("plot", "scene", True, "figure as PNG and PDF", evaluate_plot, writes_files=True, sizes=_plot_size),
    ]
}

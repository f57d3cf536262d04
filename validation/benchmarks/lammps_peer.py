"""The LAMMPS side of ``bench_peers.py``: O'Hern disks quenched by LAMMPS' own minimisers, on the CPU.

Runs in its own venv (``validation/benchmarks/.venv-lammps``, made from ``lammps-requirements.txt`` by
``bench_peers.py --setup``), never in the project's python: LAMMPS is no dependency of granresp. The LAMMPS
wheel's library needs ``libmpi.so.12`` from the ``mpich`` wheel in ``<venv>/lib``: this script puts that
folder on ``LD_LIBRARY_PATH`` and runs itself again if it is not there. It prints one JSON object on its
last stdout line.

Modes::

    lammps_peer.py fire --n 1024 --phi 0.93 --seeds 0 1 2           # min_style fire at a fixed phi
    lammps_peer.py cg_boxrelax --n 1024 --pressure 9.7e-3 --seeds 0 1 2   # min_style cg + fix box/relax iso

System: that of ``jaxmd_fire.py`` (``peer_system.py``: the same radii, box and starting positions for a
seed): N disks, 50:50 radii 1 and 1.4 scaled to mean diameter 1, ``V = eps/alpha (1 - r/sigma_ij)^alpha``,
``eps = 1``, ``sigma_ij = R_i + R_j``, unit masses, ``units lj`` (length <d>, energy eps), ``dimension 2``
with ``fix enforce2d``, a periodic square box, two atom types (small, large), ``atom_style atomic``.

The law (``--alpha``, ``--pair``):

* ``alpha = 2`` (harmonic), ``pair_style harmonic/cut``: LAMMPS' ``E = k (r_c - r)^2`` for ``r < r_c`` (the
  1/2 in ``k``) is ``eps/2 (1 - r/s)^2`` with ``pair_coeff i j eps/(2 s_ij^2) s_ij``: ``k = 1/(2 s^2)``,
  ``r_c = s``. Exact, and LAMMPS' own compiled kernel.
* ``alpha = 2.5`` (the default: jax-md's and granresp's law in ``bench_jaxmd.py``, so that one phi gives one
  pressure on every side), ``pair_style table spline``: E and F in a file at ``--table-points`` (default
  100 000) points evenly spaced in ``r^2`` from ``r = 1e-9`` to ``s_ij`` (the ``RSQ`` layout: LAMMPS' own
  internal grid, so the file's points are its knots), the force's end derivatives given (``FPRIME``), cubic
  splines of ``f/r`` in ``r^2`` between. It is the law for ``r >= s_ij/2`` (every contact of a packing at
  p ~ 1e-2 has ``r > 0.9 s_ij``) and a smooth repulsive continuation below (``ohern_table``: the law's
  ``f/r ~ 1/r`` has no spline there, and the random starts have disks 0.009 <d> apart). Measured: LAMMPS'
  table forces differ from the exact law's by ~1e-15 on the final packings (``exact.max_force_difference``),
  sometimes by 4e-12 .. 3e-11 (N = 1024: a contact with overlap 2e-5 s_ij, near which the law's
  ``(1 - r/s)^1.5`` is not smooth; a table 10x as fine costs 10x the setup and 2x per step);
  each run reports its final positions' force balance and pressure under the exact law (``exact``, numpy,
  ``peer_system.virial``), and ``bench_peers.py`` reads them into granresp. ``--pair lepton`` (``pair_style
  lepton``, the law as an expression) is exact but ~30x slower per step in this build (N = 256: ~1 ms
  against ~30-50 us for the table, ~20 us for ``harmonic/cut``); ``granular``'s Hertz model would be exact
  too but has no energy, which CG's line searches use. So the table is the alpha = 2.5 peer.

Modes:

* ``fire``: ``min_style fire`` at the fixed ``--phi``, with jax-md's FIRE parameters where LAMMPS has one
  (``timestep`` = dt_start 0.1, ``tmax`` = dt_max/dt_start = 8, ``alpha0`` 0.1, ``delaystep`` 5, ``dtgrow``
  1.1, ``dtshrink`` 0.5, ``alphashrink`` 0.99) and LAMMPS' defaults for the rest (integrator
  ``eulerimplicit``, ``halfstepback yes``, ``tmin`` 0.02, ``dmax`` 0.1 <d>, ``vdfmax`` 2000).
* ``cg_boxrelax``: ``min_style cg`` with ``fix box/relax iso P vmax --vmax`` (default 1e-3) from the random
  start at ``--phi``: LAMMPS minimises ``U + P (A - A_0)`` over the positions and the box side. The line
  search is ``forcezero`` (``--line``): with LAMMPS' default ``quadratic`` every N = 256 run stalled at
  2-norms of 1e-12 .. 6e-10 ("linesearch alpha is zero", again on every restart), ``backtrack`` at ~1e-3;
  ``forcezero`` reached 1e-12 at N = 256. ``fix box/relax`` documents that this is no well-defined objective
  (``A_0`` is the box at the start of each ``minimize``), that the minimiser can stall before the tolerance,
  and that the cure is to minimise again: the run repeats ``minimize`` (at most ``--max-rounds``) until one
  stops on the force tolerance or a round makes no progress. At N >= 1024 box/relax stalls with the atoms'
  max |F_i| < 1e-12 and the pressure within ~1e-12 of its target, the 2-norm held above 1e-12 by the box's
  own generalised force (see Tolerance); ``--polish`` (the default) then unfixes box/relax and minimises the
  atoms at that box to ftol ("fixed box" rounds: tens of iterations). Every round's phase and stop reason
  is reported, and all rounds are timed.

Pressure: LAMMPS' ``compute pressure NULL virial`` is ``P = (1/(d A)) sum_i r_i . f_i`` with d = 2 and A the
box's area in 2D: in ``units lj`` that is force/length = eps/<d>^2, positive when compressed, i.e. exactly
granresp's virial ``(1/2A) sum_c f_c r_c``; box/relax's target ``P`` is in the same units and uses the virial
part only (no kinetic term). Both are reported beside the numpy virial of the final positions.

Tolerance: ``minimize 0 ftol maxiter maxeval`` (``etol = 0``: no energy criterion) stops when the 2-norm of
the whole force vector is ``<= ftol`` (``min_modify norm two``, LAMMPS' default; ``--norm max`` makes it
max_i |F_i|, jax-md's criterion). ``--ftol 1e-12`` on the 2-norm implies ``max_i |F_i| <= 1e-12``. With
``fix box/relax`` the vector also holds the box's generalised force ``2 A_0 (A/A_0)^(1/2) (P - P_target)``
(``FixBoxRelax::min_energy``), so the pressure must match its target to ~``ftol / (2A)`` as well (~5e-16 at
N = 1024): a criterion that round-off in the pressure sum can deny at large N. (``min_modify norm`` is set after
``min_style``, which resets every ``min_modify`` setting.) Every run reports LAMMPS'
stop reason (``Stopping criterion`` of its minimisation stats), the final 2-norm, largest component and
largest per-atom force, iterations and force evaluations.

Timing: the LAMMPS instance, box, atoms, pair table and fixes are made once (``setup_seconds``); each seed
then sets the starting positions (and, in ``cg_boxrelax``, the box) in the same instance and times
``minimize`` alone (wall and CPU). The first seed is "first", the others "warm". ``--threads K > 1`` runs the
OPENMP package's styles on K threads (``-sf omp -pk omp K``); the default 1 is LAMMPS' plain serial build.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import sys
import tempfile
import time
from pathlib import Path

_LIB = str(Path(sys.prefix) / "lib")
if __name__ == "__main__" and _LIB not in os.environ.get("LD_LIBRARY_PATH", "").split(os.pathsep):
    # the dynamic loader reads LD_LIBRARY_PATH at process start only: run again with the venv's lib on it
    env = dict(os.environ, LD_LIBRARY_PATH=os.pathsep.join(p for p in (_LIB, os.environ.get("LD_LIBRARY_PATH")) if p))
    os.execve(sys.executable, [sys.executable, *sys.argv], env)

import numpy as np  # noqa: E402
from lammps import LMP_STYLE_GLOBAL, LMP_TYPE_SCALAR, lammps  # noqa: E402
from peer_system import box_side, initial_positions, radii, virial  # noqa: E402

R_INNER = 1e-9  # the pair table's inner cutoff (<d>): two disks closer than this would be an error
R_EXACT = 0.5  # the table is the exact law for r >= R_EXACT s_ij (see ohern_table)


def ohern_table(r, s, alpha):
    """Energy and force of the table at distances ``r`` (``r < s``): the law for ``r >= R_EXACT s``.

    LAMMPS' ``spline`` table splines ``f/r`` in ``r^2``; the law's ``f/r ~ 1/r`` as ``r -> 0`` has no usable
    spline on a grid even in ``r^2`` (the random starts of N = 1024 put disks 0.009 <d> apart: the spline's
    force there came out ~1e5 and the run lost atoms). Below ``r0 = R_EXACT s`` the table therefore continues
    the law smoothly and repulsively with ``f/r`` linear in ``r^2`` (its value and slope matched at ``r0``) and
    the energy that goes with it. Only pairs of a random start come that close: every contact of a packing at
    p ~ 1e-2 has ``r > 0.9 s``, where the table is the law (the runs' ``exact`` check measures what is left).
    """
    d = np.clip(1.0 - r / s, 0.0, None)
    e, f = d**alpha / alpha, d ** (alpha - 1.0) / s
    r0 = R_EXACT * s
    d0 = 1.0 - R_EXACT
    e0, f0, fp0 = d0**alpha / alpha, d0 ** (alpha - 1.0) / s, -(alpha - 1.0) / s**2 * d0 ** (alpha - 2.0)
    h0 = f0 / r0  # f/r at r0 and its slope in r^2
    dh0 = (fp0 / r0 - f0 / r0**2) / (2.0 * r0)
    inner = r < r0
    delta = r0 * r0 - r[inner] ** 2
    f[inner] = r[inner] * (h0 - dh0 * delta)
    e[inner] = e0 + 0.5 * (h0 * delta - 0.5 * dh0 * delta * delta)
    fp_inner = h0 - dh0 * r0 * r0  # df/dr as r -> 0: f/r at r = 0
    return e, f, fp_inner


def write_table(path, sigmas, alpha, npts):
    """The pair table (``ohern_table``) for each ``(key, s)`` in ``sigmas``, in ``path``.

    ``N npts RSQ R_INNER s``: the points are evenly spaced in r^2, as LAMMPS' ``spline`` table is inside,
    so its knots are these exact values; ``FPRIME`` gives the force's derivative at both ends.
    """
    with open(path, "w") as fh:
        fh.write(f"# O'Hern V = 1/{alpha} (1 - r/s)^{alpha} for r >= {R_EXACT} s, written by lammps_peer.py\n\n")
        for key, s in sigmas:
            r = np.sqrt(np.linspace(R_INNER**2, s * s, npts))
            r[-1] = s
            e, f, fp_lo = ohern_table(r, s, alpha)
            fh.write(f"{key}\nN {npts} RSQ {R_INNER!r} {s!r} FPRIME {float(fp_lo)!r} 0.0\n\n")
            rows = zip(r.tolist(), e.tolist(), f.tolist())
            fh.write("".join(f"{k + 1} {ri!r} {ei!r} {fi!r}\n" for k, (ri, ei, fi) in enumerate(rows)))
            fh.write("\n")


def parse_stats(log_text):
    """LAMMPS' "Minimization stats" block of one ``minimize``: stop reason, counts, norms."""

    def grab(pattern, conv=float):
        m = re.search(pattern, log_text)
        return [conv(v) for v in m.groups()] if m else None

    stop = re.search(r"Stopping criterion = (.+)", log_text)
    it = grab(r"Iterations, force evaluations = (\d+) (\d+)", int)
    fn = grab(r"Force two-norm initial, final = (\S+) (\S+)")
    fm = grab(r"Force max component initial, final = (\S+) (\S+)")
    en = grab(r"Energy initial, next-to-last, final =\s+(\S+)\s+(\S+)\s+(\S+)")
    return {
        "stop": stop.group(1).strip() if stop else None,
        "iterations": it[0] if it else None,
        "force_evaluations": it[1] if it else None,
        "fnorm_initial": fn[0] if fn else None,
        "fnorm_final": fn[1] if fn else None,
        "fmax_component_final": fm[1] if fm else None,
        "energy_final": en[2] if en else None,
    }


class LammpsQuench:
    """One LAMMPS instance for ``(n, phi, mode)``: built once (timed as setup), then run from any seed."""

    def __init__(self, a, workdir):
        t0, c0 = time.perf_counter(), time.process_time()
        self.a, self.n, self.workdir = a, a.n, Path(workdir)
        self.r, species = radii(a.n)
        self.L0 = box_side(self.r, a.phi)
        self.pair = a.pair if a.pair != "auto" else ("harmonic" if a.alpha == 2.0 else "table")
        if self.pair == "harmonic" and a.alpha != 2.0:
            raise SystemExit("pair_style harmonic/cut is the alpha = 2 law only")
        args = ["-nocite", "-log", "none", "-screen", "none"]
        if a.threads > 1:
            args += ["-sf", "omp", "-pk", "omp", str(a.threads)]
        self.lmp = lmp = lammps(cmdargs=args)
        L = self.L0
        lmp.commands_string(
            f"""
            units lj
            dimension 2
            boundary p p p
            atom_style atomic
            atom_modify map array
            region box block 0 {L!r} 0 {L!r} -0.5 0.5
            create_box 2 box
            mass * 1.0
            """
        )
        x3 = np.zeros((a.n, 3))
        x3[:, :2] = initial_positions(a.n, L, 0)
        lmp.create_atoms(a.n, list(range(1, a.n + 1)), (species + 1).tolist(), x3.ravel().tolist())
        rs, rl = float(self.r[0]), float(self.r[-1])
        sig = [("1 1", 2 * rs), ("1 2", rs + rl), ("2 2", 2 * rl)]
        if self.pair == "harmonic":
            lmp.command("pair_style harmonic/cut")
            for ij, s in sig:
                lmp.command(f"pair_coeff {ij} {1.0 / (2.0 * s * s)!r} {s!r}")
        elif self.pair == "table":
            path = self.workdir / "ohern.table"
            write_table(path, [(f"S{ij.replace(' ', '')}", s) for ij, s in sig], a.alpha, a.table_points)
            lmp.command(f"pair_style table spline {a.table_points}")
            for ij, s in sig:
                lmp.command(f"pair_coeff {ij} {path} S{ij.replace(' ', '')} {s!r}")
        elif self.pair == "lepton":
            lmp.command(f"pair_style lepton {2 * rl!r}")
            for ij, s in sig:
                lmp.command(f'pair_coeff {ij} "(1-r/{s!r})^{a.alpha!r}/{a.alpha!r}" {s!r}')
        else:
            raise SystemExit(f"unknown --pair {self.pair}")
        lmp.commands_string(
            f"""
            neighbor {a.skin!r} bin
            neigh_modify every 1 delay 0 check yes
            fix 2d all enforce2d
            compute pv all pressure NULL virial
            thermo_style custom step pe fnorm fmax c_pv
            thermo_modify norm no
            thermo 0
            """
        )
        if a.mode == "fire":
            lmp.commands_string(
                f"""
                timestep {a.dt_start!r}
                min_style fire
                min_modify tmax {a.dt_max / a.dt_start!r} alpha0 {a.alpha0!r} delaystep {a.delaystep}
                min_modify dtgrow 1.1 dtshrink 0.5 alphashrink 0.99 integrator {a.integrator}
                """
            )
            lmp.command(f"min_modify norm {a.norm}")  # after min_style, which resets every min_modify setting
        else:
            lmp.commands_string(
                f"""
                min_style cg
                min_modify line {a.line} norm {a.norm}
                """
            )
            self.relax_fix = f"fix relax all box/relax iso {a.pressure!r} vmax {a.vmax!r}"
            lmp.command(self.relax_fix)
        self.setup_seconds, self.setup_cpu_seconds = time.perf_counter() - t0, time.process_time() - c0
        self.runs_done = 0

    def _place(self, seed):
        """The starting state of ``seed``: box side ``L0``, positions ``initial_positions``, no velocities."""
        lmp, L = self.lmp, self.L0
        if self.a.mode == "cg_boxrelax":
            lmp.command(f"change_box all x final 0 {L!r} y final 0 {L!r} units box")
        x0 = initial_positions(self.n, L, seed)
        ids = lmp.numpy.extract_atom("id")[: self.n]
        x = lmp.numpy.extract_atom("x")
        x[: self.n, :2] = x0[ids - 1]
        x[: self.n, 2] = 0.0
        lmp.commands_string("set group all image 0 0 0\nvelocity all set 0.0 0.0 0.0\nreset_timestep 0")

    def _rounds(self, phase, seed, max_rounds):
        """``minimize`` again and again (at most ``max_rounds`` times) until one stops on the force tolerance
        or a round makes no progress; each round's minimisation stats, tagged with ``phase``."""
        rounds = []
        for k in range(max_rounds):
            r = self._minimize(f"seed{seed}_{phase.replace('/', '').replace(' ', '')}{k}")
            r["phase"] = phase
            rounds.append(r)
            fn = r["fnorm_final"] if r["fnorm_final"] is not None else np.inf
            stalled = k > 0 and (r["iterations"] or 0) <= 1 and fn >= (rounds[-2]["fnorm_final"] or np.inf)
            if r["stop"] == "force tolerance" or not r["iterations"] or stalled:
                break
        return rounds

    def _minimize(self, tag):
        log = self.workdir / f"{tag}.log"
        a = self.a
        self.lmp.command(f"log {log}")
        self.lmp.command(f"minimize 0.0 {a.ftol!r} {a.max_iter} {a.max_eval}")
        self.lmp.command("log none")
        return parse_stats(log.read_text())

    def state(self):
        """Positions (sorted by atom id, box origin at 0), box side and forces after the last minimisation."""
        lmp = self.lmp
        lmp.command("run 0 post no")  # forces, virial and thermo of the final positions, outside the timing
        boxlo, boxhi = lmp.extract_box()[:2]
        Lx, Ly = boxhi[0] - boxlo[0], boxhi[1] - boxlo[1]
        ids = lmp.numpy.extract_atom("id")[: self.n]
        order = np.argsort(ids)
        x = np.array(lmp.numpy.extract_atom("x")[: self.n, :2])[order] - np.array(boxlo[:2])
        f = np.array(lmp.numpy.extract_atom("f")[: self.n, :2])[order]
        p = lmp.extract_compute("pv", LMP_STYLE_GLOBAL, LMP_TYPE_SCALAR)
        return x, Lx, Ly, f, p

    def run(self, seed):
        """Minimise from the starting state of ``seed``; one result dict (timings included)."""
        a = self.a
        self._place(seed)
        load0 = os.getloadavg()
        t0, c0 = time.perf_counter(), time.process_time()
        if a.mode == "fire":
            rounds = self._rounds("fire", seed, 1)
        else:
            rounds = self._rounds("box/relax", seed, a.max_rounds)
            if a.polish and rounds[-1]["stop"] != "force tolerance":
                self.lmp.command("unfix relax")  # the box as box/relax left it; the atoms alone to ftol
                rounds += self._rounds("fixed box", seed, a.max_rounds)
                self.lmp.command(self.relax_fix)
        seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
        load1 = os.getloadavg()
        x, Lx, Ly, f, p = self.state()
        fi = np.hypot(f[:, 0], f[:, 1])
        v = virial(x, self.r, Lx, a.alpha)
        F = v.pop("F")
        last = rounds[-1]
        steps = sum(r["iterations"] or 0 for r in rounds)
        first = self.runs_done == 0
        self.runs_done += 1
        out = {
            "seed": seed,
            "first": first,
            "seconds": seconds,
            "cpu_seconds": cpu,
            "steps": steps,
            "force_evaluations": sum(r["force_evaluations"] or 0 for r in rounds),
            "rounds": len(rounds),
            "stop": last["stop"],
            "stops": [r["stop"] for r in rounds],
            "round_stats": rounds,
            "converged": last["stop"] == "force tolerance",  # LAMMPS' own criterion, on its last minimize
            "phases": [r["phase"] for r in rounds],
            "fnorm": last["fnorm_final"],  # LAMMPS' 2-norm (with fix box/relax: the box's force too)
            "fmax_component": last["fmax_component_final"],
            "max_force": float(fi.max()),  # max_i |F_i| of LAMMPS' forces (its pair style) after "run 0"
            "max_force_ok": bool(fi.max() <= a.ftol),
            "force_2norm_atoms": float(np.sqrt(np.sum(f * f))),
            "pressure": p,  # LAMMPS' virial pressure, eps/<d>^2
            "box": [Lx, Ly],
            "packing_fraction": float(np.pi * np.sum(self.r**2) / (Lx * Ly)),
            "exact": {  # the final positions under the exact law (numpy)
                "pressure": v["pressure"],
                "max_force": v["max_force"],
                "relative_residual": v["max_force"] / v["mean_contact_force"] if v["mean_contact_force"] else None,
                "n_contacts": v["n_contacts"],
                "mean_contact_force": v["mean_contact_force"],
                "energy": v["energy"],
                "max_force_difference": float(np.max(np.hypot(*(F - f).T))),  # exact law vs LAMMPS' pair style
            },
            "us_per_step": 1e6 * seconds / max(steps, 1),
            "loadavg_before": load0,
            "loadavg_after": load1,
        }
        if a.mode == "cg_boxrelax":
            out["target_pressure"] = a.pressure
            out["pressure_relative_error"] = (p - a.pressure) / a.pressure
        out["positions"] = x
        return out


def _versions(lmp):
    from importlib.metadata import version

    out = {k: version(k) for k in ("lammps", "mpich", "numpy", "scipy")}
    out["lammps_version"] = lmp.version()
    out["python"] = sys.version.split()[0]
    out["has_openmp_package"] = lmp.has_package("OPENMP")
    return out


def _settings(a, q):
    s = {
        "mode": a.mode,
        "alpha": a.alpha,
        "pair": q.pair,
        "ftol": a.ftol,
        "norm": a.norm,
        "criterion": f"minimize 0.0 {a.ftol:g} {a.max_iter} {a.max_eval}: min_modify norm {a.norm} <= ftol",
        "skin": a.skin,
        "threads": a.threads,
    }
    if q.pair == "table":
        s["table"] = (
            f"spline, {a.table_points} points evenly in r^2 from {R_INNER:g} to s_ij; the law for r >= {R_EXACT} s_ij, "
            "below: f/r linear in r^2 (value and slope matched)"
        )
    if a.mode == "fire":
        s |= {k: getattr(a, k) for k in ("dt_start", "dt_max", "alpha0", "delaystep", "integrator")}
    else:
        s |= {k: getattr(a, k) for k in ("pressure", "vmax", "line", "max_rounds", "polish")}
    return s


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["fire", "cg_boxrelax"])
    ap.add_argument("--n", type=int, default=1024)
    ap.add_argument("--phi", type=float, default=0.93, help="packing fraction (cg_boxrelax: of the start)")
    ap.add_argument("--pressure", type=float, help="cg_boxrelax: target pressure, eps/<d>^2")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--alpha", type=float, default=2.5, choices=[2.0, 2.5], help="the law's exponent")
    ap.add_argument(
        "--pair",
        default="auto",
        choices=["auto", "harmonic", "table", "lepton"],
        help="auto: harmonic/cut at 2, table at 2.5",
    )
    ap.add_argument("--table-points", type=int, default=100_000)
    ap.add_argument("--ftol", type=float, default=1e-12, help="minimize's ftol (default 1e-12)")
    ap.add_argument("--norm", default="two", choices=["two", "max", "inf"], help="min_modify norm (default two)")
    ap.add_argument("--max-iter", type=int, default=1_000_000)
    ap.add_argument("--max-eval", type=int, default=10_000_000)
    ap.add_argument("--skin", type=float, default=0.4, help="neighbour skin in <d> (jax-md's side: 0.4)")
    ap.add_argument("--threads", type=int, default=1, help="OPENMP threads (1: the plain serial styles)")
    ap.add_argument("--dt-start", type=float, default=0.1)
    ap.add_argument("--dt-max", type=float, default=0.8)
    ap.add_argument("--alpha0", type=float, default=0.1)
    ap.add_argument("--delaystep", type=int, default=5)
    ap.add_argument(
        "--integrator", default="eulerimplicit", choices=["eulerimplicit", "verlet", "leapfrog", "eulerexplicit"]
    )
    ap.add_argument("--vmax", type=float, default=1e-3, help="cg_boxrelax: fix box/relax vmax")
    ap.add_argument(
        "--line", default="forcezero", choices=["quadratic", "backtrack", "forcezero"], help="cg's line search"
    )
    ap.add_argument("--max-rounds", type=int, default=20, help="cg_boxrelax: at most this many minimize calls")
    ap.add_argument(
        "--polish",
        action=argparse.BooleanOptionalAction,
        default=True,
        help="cg_boxrelax: if box/relax stalls above ftol, unfix it and minimise the atoms at that box (default on)",
    )
    ap.add_argument("--save", help="write each run's final positions, radii and box to SAVE_seed<s>.npz")
    a = ap.parse_args(argv)
    if a.mode == "cg_boxrelax" and a.pressure is None:
        ap.error("cg_boxrelax needs --pressure")
    with tempfile.TemporaryDirectory(prefix="lammps_peer_") as tmp:
        q = LammpsQuench(a, tmp)
        runs = []
        for s in a.seeds:
            res = q.run(s)
            x = res.pop("positions")
            if a.save:
                np.savez(f"{a.save}_seed{s}.npz", positions=x, radii=q.r, box=np.array(res["box"]))
            print(
                f"LAMMPS {a.mode} N={a.n} seed={s}: {res['steps']} steps, {res['seconds']:.2f} s, "
                f"stop: {res['stops']}, p {res['pressure']:.4e}, max|F| {res['max_force']:.2e}",
                file=sys.stderr,
                flush=True,
            )
            runs.append(res)
        out = {
            "mode": a.mode,
            "N": a.n,
            "phi": a.phi,
            "box_start": q.L0,
            "setup_seconds": q.setup_seconds,
            "setup_cpu_seconds": q.setup_cpu_seconds,
            "runs": runs,
            "settings": _settings(a, q),
            "versions": _versions(q.lmp),
        }
        q.lmp.close()
    out["peak_rss_MB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps(out))


if __name__ == "__main__":
    main()

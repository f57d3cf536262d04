"""The jax-md side of ``bench_jaxmd.py``: FIRE quenches of O'Hern disks at fixed packing fraction, on the CPU.

Runs in its own venv (``validation/benchmarks/.venv-jaxmd``, see ``bench_jaxmd.py --setup``), never in
the project's python: it imports jax and jax-md, which granresp does not depend on. It prints one JSON
object on its last stdout line.

Modes::

    jaxmd_fire.py run --n 1024 --phi 0.87 --seeds 0 1        # first seed compiles, the next ones are warm
    jaxmd_fire.py calibrate --n 1024 --target 1e-2 --phi 0.87  # phi at which the quench ends at p ~ target

System (``peer_system.py``, shared with ``lammps_peer.py``; the same as ``granresp.jam(n, p, law="ohern",
alpha=2.5, polydispersity="bidisperse")``): N disks, 50:50 radii 1 and 1.4 scaled to mean diameter 1,
``V = eps/alpha (1 - r/sigma_ij)^alpha``, ``alpha = 2.5``,
``eps = 1``, ``sigma_ij = R_i + R_j`` (``jax_md.energy.soft_sphere_neighbor_list`` with two species), unit
masses, a periodic square box of side ``L = sqrt(pi sum R^2 / phi)``, float64. Particles ``0 .. N//2-1`` are
the small ones in every run (the positions are i.i.d. uniform, so which index is small does not matter, and a
fixed species array keeps the compiled function the same from seed to seed).

Minimiser: ``jax_md.minimize.fire_descent`` with its default parameters except ``dt_max = 0.8`` and a
neighbour-list skin of 0.4 <d>. Measured at p ~ 1e-2: jax-md's default ``dt_max = 0.4`` takes ~2.3x more
steps (N = 16384: 17 873 against 7 688); 1.2 takes fewer steps than 0.8 at N = 1024 but blows up at
N = 16384 (max |F| stays ~1: FIRE's global power test does not see disks that oscillate locally); 1.6 and
2.0 did not finish at N = 1024. The skin 0.4 costs ~15% less time per step than jax-md's 0.2 (N = 1024,
4096). The quench runs in a jitted ``lax.while_loop`` (no host round trip per step: the fastest way, and
what jax-md's examples do) that updates the neighbour list (``jax_md.partition``, cell list, ``--format``)
after every step, evaluates the force again on the steps where the list was rebuilt (see ``loop``), and
stops when ``max_i |F_i| <= ftol`` (absolute, in ``eps/<d>``), at ``max_steps``, or when the neighbour list
overflows (then it is reallocated on the host and the loop resumes: a new shape, so a recompile, counted
in ``reallocations``); it returns to the host every ``--chunk`` (20 000) steps for a progress line on
stderr. Warm runs reuse the first run's neighbour-list buffer (``update``, same capacity), so they run the
compiled loop as it is.

Pressure: the virial ``p = (1/2A) sum_contacts f_c r_c`` in ``eps/<d>^2`` (``<d> = 1``), computed in
numpy from the final positions over all pairs, as granresp's ``Packing.pressure`` does.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import sys
import time

import numpy as np
from peer_system import box_side, initial_positions, radii, virial  # beside this script

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)  # force balance to 1e-12 needs float64

import jax.numpy as jnp  # noqa: E402
from jax_md import energy, minimize, partition, quantity, space  # noqa: E402

ALPHA = 2.5


class Quench:
    """FIRE at one ``(n, phi)``: built once, then run from any number of random starts.

    Parameters
    ----------
    n : int
        Number of disks.
    phi : float
        Packing fraction.
    ftol : float
        Stop when ``max_i |F_i| <= ftol`` (eps/<d>).
    max_steps : int
        Step cap.
    skin : float
        Neighbour-list skin (``dr_threshold``, in <d>): the list holds pairs closer than ``sigma_max + skin``
        and is rebuilt when a particle has moved ``skin/2``.
    fmt : {"Dense", "Sparse", "OrderedSparse"}
        ``jax_md.partition`` neighbour-list format.
    dt_start, dt_max : float
        FIRE's first and largest time steps (jax-md's defaults: 0.1 and 0.4).
    chunk : int
        Steps per call of the jitted loop (between calls: a progress line, the overflow check).
    """

    def __init__(self, n, phi, *, ftol, max_steps, skin, fmt, dt_start, dt_max, chunk=20_000, capacity_multiplier=1.5):
        self.n, self.phi, self.ftol, self.max_steps = n, phi, ftol, max_steps
        self.r, species = radii(n)
        self.L = box_side(self.r, phi)
        rs, rl = self.r[0], self.r[-1]
        sigma = jnp.array([[2 * rs, rs + rl], [rs + rl, 2 * rl]])
        displacement, shift = space.periodic(self.L)
        self.neighbor_fn, energy_fn = energy.soft_sphere_neighbor_list(
            displacement,
            self.L,
            species=jnp.asarray(species),
            sigma=sigma,
            alpha=ALPHA,
            dr_threshold=skin,
            format=getattr(partition, fmt),
            capacity_multiplier=capacity_multiplier,
        )
        init_fn, apply_fn = minimize.fire_descent(energy_fn, shift, dt_start=dt_start, dt_max=dt_max)
        force_fn = quantity.force(energy_fn)
        self.energy_fn = energy_fn
        ftol2 = ftol * ftol

        def fmax2(state):
            return jnp.max(jnp.sum(state.force**2, axis=1))

        def start(x0, nbrs):
            nbrs = nbrs.update(x0)  # same buffer capacity as nbrs: same shapes, no recompile
            return init_fn(x0, neighbor=nbrs), nbrs

        def loop(state, nbrs, step, rebuilds, max_steps):
            def cond(c):
                state, nbrs, step, _ = c
                overflow = nbrs.did_buffer_overflow.astype(bool)
                return (fmax2(state) > ftol2) & (step < max_steps) & jnp.logical_not(overflow)

            def body(c):
                state, nbrs, step, rebuilds = c
                # fire's step moves the disks and evaluates the force there with the list built for the old
                # positions: where the update below finds the list stale (some disk moved skin/2 from where it
                # was built), that force may miss pairs, so it is evaluated again with the new list: the
                # convergence test and the next step see the true force (~1% more force evaluations).
                state = apply_fn(state, neighbor=nbrs)
                new = nbrs.update(state.position)
                rebuilt = jnp.any(new.reference_position != nbrs.reference_position)
                state = jax.lax.cond(
                    rebuilt, lambda s: s.set(force=force_fn(s.position, neighbor=new)), lambda s: s, state
                )
                return state, new, step + 1, rebuilds + rebuilt.astype(rebuilds.dtype)

            return jax.lax.while_loop(cond, body, (state, nbrs, step, rebuilds))

        self._start = jax.jit(start)
        self._loop = jax.jit(loop)
        self.nbrs = None
        self.max_reallocations = 10
        self.chunk = chunk

    def run(self, seed):
        """Quench from uniform random positions drawn with ``seed``; one result dict (timings included)."""
        x0 = jnp.asarray(initial_positions(self.n, self.L, seed))
        load0 = os.getloadavg()
        t0, c0 = time.perf_counter(), time.process_time()
        first = self.nbrs is None
        nbrs = self.neighbor_fn.allocate(x0) if first else self.nbrs
        state, nbrs = self._start(x0, nbrs)
        step, rebuilds, realloc = jnp.asarray(0), jnp.asarray(0), 0
        while True:
            # chunks of self.chunk steps: one host sync per chunk (negligible), a progress line on stderr
            limit = min(int(step) + self.chunk, self.max_steps)
            state, nbrs, step, rebuilds = self._loop(state, nbrs, step, rebuilds, limit)
            if bool(nbrs.did_buffer_overflow):
                if realloc >= self.max_reallocations or not bool(jnp.all(jnp.isfinite(state.position))):
                    break  # FIRE blew up (dt too large): the run is reported as not converged
                # the last step's forces are valid (computed before the update that overflowed)
                nbrs = self.neighbor_fn.allocate(state.position)
                realloc += 1
                continue
            fmax = float(jnp.sqrt(jnp.max(jnp.sum(state.force**2, axis=1))))
            if fmax <= self.ftol or int(step) >= self.max_steps or not np.isfinite(fmax):
                break
            print(
                f"N={self.n} seed={seed}: step {int(step)}, max|F| {fmax:.2e} -> {self.ftol:.0e}, "
                f"{time.perf_counter() - t0:.0f} s",
                file=sys.stderr,
                flush=True,
            )
        x = np.asarray(jax.block_until_ready(state.position))
        seconds, cpu = time.perf_counter() - t0, time.process_time() - c0
        load1 = os.getloadavg()
        self.nbrs = nbrs
        v = virial(x, self.r, self.L, ALPHA)
        fmax_jax = float(jnp.sqrt(jnp.max(jnp.sum(state.force**2, axis=1))))
        steps = int(step)
        return {
            "seed": seed,
            "compiled": first,
            "seconds": seconds,
            "cpu_seconds": cpu,
            "steps": steps,
            "converged": fmax_jax <= self.ftol,
            "max_force": fmax_jax,
            "max_force_numpy": v["max_force"],
            "relative_residual": v["max_force"] / v["mean_contact_force"] if v["mean_contact_force"] else None,
            "pressure": v["pressure"],
            "n_contacts": v["n_contacts"],
            "mean_contact_force": v["mean_contact_force"],
            "energy": v["energy"],
            "reallocations": realloc,
            "neighbor_rebuilds": int(rebuilds),
            "neighbor_capacity": int(np.prod(nbrs.idx.shape)),
            "us_per_step": 1e6 * seconds / max(steps, 1),
            "loadavg_before": load0,
            "loadavg_after": load1,
            "positions": x,
        }


def _versions():
    from importlib.metadata import version

    return {k: version(k) for k in ("jax", "jaxlib", "jax-md", "numpy")} | {
        "python": sys.version.split()[0],
        "devices": [str(d) for d in jax.devices()],
    }


def _settings(a):
    return {
        "ftol": a.ftol,
        "criterion": "max_i |F_i| <= ftol (absolute, eps/<d>)",
        "max_steps": a.max_steps,
        "skin": a.skin,
        "format": a.format,
        "dt_start": a.dt_start,
        "dt_max": a.dt_max,
        "loop": f"jitted lax.while_loop, {a.chunk} steps per call, neighbour list updated every step",
        "chunk": a.chunk,
    }


def _quench(a, phi, **kw):
    opts = dict(ftol=a.ftol, max_steps=a.max_steps, skin=a.skin, fmt=a.format, dt_start=a.dt_start, dt_max=a.dt_max)
    opts["chunk"] = a.chunk
    opts.update(kw)
    return Quench(a.n, phi, **opts)


def cmd_run(a):
    q = _quench(a, a.phi)
    runs = []
    for s in a.seeds:
        res = q.run(s)
        x = res.pop("positions")
        if a.save:
            np.savez(f"{a.save}_seed{s}.npz", positions=x, radii=q.r, box=np.array([q.L, q.L]))
        runs.append(res)
    return {"mode": "run", "N": a.n, "phi": a.phi, "box": q.L, "runs": runs}


def cmd_calibrate(a):
    """Secant on ``p^(1/(alpha-1))``, which is close to linear in ``phi - phi_J``, from ``--phi``.

    Each probe is one quench (seed 0) to the looser ``--cal-ftol``: the pressure has settled long before the
    forces are balanced to 1e-12. Stops within a factor ``--cal-factor`` of the target.
    """
    e = 1.0 / (ALPHA - 1.0)
    probes, phi = [], a.phi
    for _ in range(a.cal_runs):
        res = _quench(a, phi, ftol=a.cal_ftol).run(0)
        res.pop("positions")
        probes.append({"phi": phi, **{k: res[k] for k in ("pressure", "steps", "max_force", "seconds")}})
        print(json.dumps(probes[-1]), file=sys.stderr, flush=True)
        p = res["pressure"]
        if p > 0 and max(p / a.target, a.target / p) <= a.cal_factor:
            break
        pts = [(q["phi"], q["pressure"] ** e) for q in probes if q["pressure"] > 0]
        if len(pts) >= 2 and pts[-1][0] != pts[-2][0] and pts[-1][1] != pts[-2][1]:
            (f1, y1), (f2, y2) = pts[-2], pts[-1]
            phi = f2 + (a.target**e - y2) * (f2 - f1) / (y2 - y1)
        elif p > 0:
            # one point: p ~ (phi - phi_J)^(alpha-1) with phi_J ~ 0.842 (O'Hern 2003, bidisperse 2D)
            phi = 0.842 + (phi - 0.842) * (a.target / p) ** e
        else:
            phi += 0.01  # not jammed: compress
        phi = float(np.clip(phi, 0.80, 0.95))
    best = min(probes, key=lambda q: abs(np.log(q["pressure"] / a.target)) if q["pressure"] > 0 else np.inf)
    return {"mode": "calibrate", "N": a.n, "target": a.target, "phi": best["phi"], "probes": probes}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("mode", choices=["run", "calibrate"])
    ap.add_argument("--n", type=int, default=1024)
    ap.add_argument("--phi", type=float, default=0.87, help="packing fraction (calibrate: the first guess)")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--ftol", type=float, default=1e-12, help="max |F_i| at convergence, eps/<d> (default 1e-12)")
    ap.add_argument("--max-steps", type=int, default=200_000, help="step cap (~25x what N = 16384 takes)")
    ap.add_argument("--skin", type=float, default=0.4, help="neighbour-list skin in <d> (jax-md's default: 0.2)")
    ap.add_argument("--format", default="OrderedSparse", choices=["Dense", "Sparse", "OrderedSparse"])
    ap.add_argument("--dt-start", type=float, default=0.1)
    ap.add_argument("--dt-max", type=float, default=0.8, help="FIRE's largest step (jax-md's default: 0.4)")
    ap.add_argument("--chunk", type=int, default=20_000, help="steps per call of the jitted loop (progress lines)")
    ap.add_argument("--save", help="write each run's final positions to SAVE_seed<s>.npz")
    ap.add_argument("--target", type=float, default=1e-2, help="calibrate: target pressure, eps/<d>^2")
    ap.add_argument("--cal-ftol", type=float, default=1e-9, help="calibrate: force tolerance of the probes")
    ap.add_argument("--cal-runs", type=int, default=5, help="calibrate: at most this many probes")
    ap.add_argument("--cal-factor", type=float, default=1.15, help="calibrate: accept p within this factor")
    a = ap.parse_args(argv)
    out = cmd_run(a) if a.mode == "run" else cmd_calibrate(a)
    out["settings"] = _settings(a)
    out["versions"] = _versions()
    out["peak_rss_MB"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(json.dumps(out))


if __name__ == "__main__":
    main()

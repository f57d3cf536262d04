"""The system that the benchmark peers (``jaxmd_fire.py``, ``lammps_peer.py``) quench, in numpy and scipy only.

Each peer runs in its own venv (``.venv-jaxmd``, ``.venv-lammps``) and imports this module from beside its
script, so both build the same disks, box and starting positions, and measure the result the same way:

* N disks, 50:50 radii 1 : 1.4 scaled to mean diameter 1 (as
  ``granresp.jamming.protocol.make_radii(n, "bidisperse")``), particles ``0 .. N//2-1`` the small ones;
* a periodic square box of side ``L = sqrt(pi sum R^2 / phi)``;
* i.i.d. uniform starting positions in ``[0, L)^2`` from ``numpy.random.default_rng(seed)``;
* O'Hern's law ``V = eps/alpha (1 - r/sigma_ij)^alpha`` (``eps = 1``, ``sigma_ij = R_i + R_j``), whose
  pressure is the virial ``p = (1/2A) sum_contacts f_c r_c`` in ``eps/<d>^2`` (``<d> = 1``), as granresp's
  ``Packing.reduced_pressure`` for ``law="ohern"``.
"""

from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree


def radii(n):
    """Bidisperse radii as ``granresp.jamming.protocol.make_radii(n, "bidisperse")``, small ones first.

    Returns
    -------
    r : (n,) float
        Radii with mean 0.5 (mean diameter 1).
    species : (n,) int
        0 for small, 1 for large.
    """
    species = (np.arange(n) >= n // 2).astype(np.int32)
    r = np.where(species == 0, 1.0, 1.4)
    return r * (0.5 / r.mean()), species


def box_side(r, phi):
    """Side of the square box in which disks of radii ``r`` fill the fraction ``phi``."""
    return float(np.sqrt(np.pi * np.sum(r**2) / phi))


def initial_positions(n, L, seed):
    """The starting positions of seed ``seed``: (n, 2) i.i.d. uniform in ``[0, L)^2``."""
    return np.random.default_rng(seed).uniform(0.0, L, (n, 2))


def virial(x, r, L, alpha):
    """Pressure, contacts and net forces of a configuration, in numpy over all pairs (no neighbour list).

    Parameters
    ----------
    x : (n, 2) float
        Positions (any periodic image).
    r : (n,) float
        Radii.
    L : float
        Side of the periodic square box.
    alpha : float
        Exponent of the law, ``V = 1/alpha (1 - r/sigma)^alpha``.

    Returns
    -------
    dict
        ``pressure`` (eps/<d>^2), ``n_contacts``, ``mean_contact_force``, ``max_force`` (max_i |F_i|),
        ``energy`` (eps) and the net forces ``F`` (n, 2).
    """
    x = np.mod(x, L)
    x[x >= L] = 0.0  # mod of a tiny negative number rounds to L; cKDTree wants [0, L)
    ij = cKDTree(x, boxsize=L).query_pairs(2.0 * r.max(), output_type="ndarray")
    i, j = ij[:, 0], ij[:, 1]
    d = x[i] - x[j]
    d -= L * np.round(d / L)
    dist = np.hypot(d[:, 0], d[:, 1])
    s = r[i] + r[j]
    c = dist < s
    i, j, d, dist, s = i[c], j[c], d[c], dist[c], s[c]
    f = (1.0 / s) * (1.0 - dist / s) ** (alpha - 1.0)  # -dV/dr, repulsive
    fvec = (f / dist)[:, None] * d  # on i, away from j
    F = np.zeros((len(r), 2))
    np.add.at(F, i, fvec)
    np.add.at(F, j, -fvec)
    return {
        "pressure": float(np.sum(f * dist) / (2.0 * L * L)),
        "n_contacts": int(c.sum()),
        "mean_contact_force": float(f.mean()) if len(f) else 0.0,
        "max_force": float(np.max(np.hypot(F[:, 0], F[:, 1]))),
        "energy": float(np.sum((1.0 - dist / s) ** alpha) / alpha),
        "F": F,
    }

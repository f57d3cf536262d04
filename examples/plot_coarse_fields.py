"""
Coarse-grained stress and displacement fields
=============================================

:func:`granresp.coarse_grain` turns contact forces into continuum fields (Goldhirsch & Goldenberg
2002): each contact spreads its ``f r n⊗n`` along its branch vector through a kernel of width
``w``. Here, on a regular grid over the periodic cell, the static stress of a jammed packing and
the stress change and displacement of its response to a point force on one grain.
"""

# %%
# One packing, one point force
# ----------------------------
# N = 512 Hertz disks at p = 1e-2; a unit downward force on the central grain, balanced by a
# uniform body force on the others (periodic boundary). Gaussian kernel of one mean diameter.
import matplotlib.pyplot as plt
import numpy as np

import granresp

pk = granresp.jam(512, 1e-2, law="hertz", seed=3)
u = pk.units
load = granresp.PointForce(force=(0.0, -1.0), boundary="periodic")  # on the grain nearest the centre
r = granresp.respond(pk, load)
f = granresp.coarse_grain(pk, r, grid=(64, 64), width=1.0 * u.length)
print(f, "\nfield shape", f.stress.shape, "kernel width", f.width, u.labels["length"])

# %%
# A check: the cell integral of the coarse-grained static stress is the virial stress times the
# area (exactly for the field; here up to the grid's quadrature, since the kernel integrates to
# one and periodic images are summed).
integral = (f.stress * f.dA).sum(axis=(0, 1)) / pk.area
print("∫σ dA / A =", integral.ravel() / u.stress, u.labels["stress"])
print("virial σ  =", np.asarray(pk.stress).ravel() / u.stress, u.labels["stress"])
local_p = -0.5 * np.trace(f.stress, axis1=-2, axis2=-1) / u.stress  # local pressure, E* <R>
print(f"local pressure: mean {local_p.mean():.4f}, std {local_p.std():.4f} {u.labels['pressure']}")

# %%
# Maps
# ----
# Left: local pressure ``-tr σ / 2`` — the force chains of a jammed packing, on the scale of ``w``.
# Middle: the point load's stress change ``δσ_yy`` (compressive below the load, tensile above in
# this sign convention: stresses are negative in compression). Right: the displacement field.
x, y = f.x / u.length, f.y / u.length
dsyy = f.dstress[..., 1, 1] * u.length / np.abs(load.force).max()  # δσ <d> / |F|: dimensionless
lim = np.percentile(np.abs(dsyy), 98)
fig, ax = plt.subplots(1, 3, figsize=(15, 4.4), sharey=True)
m0 = ax[0].pcolormesh(x, y, local_p, cmap="viridis", shading="auto")
fig.colorbar(m0, ax=ax[0], label=f"-tr σ / 2  [{u.labels['pressure']}]")
m1 = ax[1].pcolormesh(x, y, dsyy, cmap="RdBu_r", vmin=-lim, vmax=lim, shading="auto")
fig.colorbar(m1, ax=ax[1], label="δσ_yy <d> / |F|")
disp = f.displacement / u.length / (np.abs(load.force).max() / u.force)  # <d> per unit force
m2 = ax[2].pcolormesh(x, y, np.hypot(disp[..., 0], disp[..., 1]), cmap="magma", shading="auto")
ax[2].quiver(x[::4, ::4], y[::4, ::4], disp[::4, ::4, 0], disp[::4, ::4, 1], color="w")
fig.colorbar(m2, ax=ax[2], label=f"|u| / |F|  [{u.labels['displacement']} per {u.labels['force']}]")
ax[0].set_ylabel(f"y  [{u.labels['length']}]")
for a, t in zip(ax, ("static local pressure", "point-force stress change", "point-force displacement")):
    a.set_xlabel(f"x  [{u.labels['length']}]")
    a.set_title(t)
    a.set_aspect("equal")
fig.tight_layout()

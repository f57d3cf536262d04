"""
Point response and its continuum twin
=====================================

A unit force pushes one grain of a periodic packing down; the rest of the packing responds,
balanced by a uniform opposite body force (:class:`granresp.PointForce` with
``boundary="periodic"``). Coarse-grained (:func:`granresp.fields_around`) and averaged over
realisations (:func:`granresp.ensemble_average`), the stress change is held against the
scikit-fem solution of the same load in a continuum with the packings' *global* moduli
(:func:`continuum.periodic_point_load`): no parameter is fitted. (Fitting K and G to the response
is :func:`granresp.fit_moduli`, in another example.)
"""

# %%
# Discrete response, coarse-grained about the loaded grain
# --------------------------------------------------------
# Ten Hertz packings of N = 256 at p = 1e-2, a Gaussian kernel of one mean diameter ``w`` and a
# square grid of offsets. Everything is computed in the packings' internal units (``<d> = 1``);
# the stress change is shown as ``δσ <d> / |F|``, dimensionless.
import matplotlib.pyplot as plt
import numpy as np

import continuum
import granresp
from granresp.response import default_particle

packings = [granresp.jam(256, 1e-2, law="hertz", seed=s) for s in range(10)]
force, w = np.array([0.0, -1.0]), 1.0
g = np.arange(-7.0, 7.01, 0.5)
offsets = np.stack(np.meshgrid(g, g), axis=-1).reshape(-1, 2)
per, moduli = [], []
for pk in packings:
    c = default_particle(pk)  # the non-rattler nearest the cell centre
    r = granresp.respond(pk, granresp.PointForce(particle=c, force=force, boundary="periodic"))
    per.append(granresp.fields_around(pk, r, c, offsets, width=w))
    moduli.append(granresp.elastic_moduli(pk))
mean, stderr = granresp.ensemble_average(per)

# %%
# The continuum twin
# ------------------
# The long-wavelength response of a prestressed packing obeys isotropic elasticity with the
# stress-strain moduli ``K_phys = K + p/2``, ``G_phys = G - p/2`` (:mod:`granresp.fit.point`).
# The twin is the periodic cell (the ensemble's mean box) with the same force, smeared by the
# kernel, and its uniform balancing body force.
u = packings[0].units
K, G = (np.mean([getattr(m, k) for m in moduli]) for k in ("K_phys", "G_phys"))
box = np.mean([np.diag(pk.cell) for pk in packings], axis=0)
fe = continuum.periodic_point_load(K * u.stress, G * u.stress, box, force, smear=w)
sigma_fe = fe.stress(offsets)
print(f"K_phys = {K:.4f}, G_phys = {G:.4f} {moduli[0].unit};  cell {box[0]:.2f} <d>")
far = np.hypot(*offsets.T) > 3 * w  # away from the load and its grain-scale neighbourhood
for name, (a, b) in {"xy": (0, 1), "yy": (1, 1)}.items():
    d, f = mean.dstress[far, a, b], sigma_fe[far, a, b]
    misfit = np.linalg.norm(d - f) / np.linalg.norm(d)
    print(f"δσ_{name} at r > 3w: correlation {np.corrcoef(d, f)[0, 1]:.3f}, relative misfit {misfit:.2f}")

# %%
# Side by side
# ------------
# Shear stress change ``δσ_xy``: the discrete ensemble, the FE twin, and the discrete map with the
# twin's contours dashed over it (the paper's Fig. 3a). (The coarse-grained ``δσ_yy`` also lacks
# the kernel-advection term ``p tr(ε)``, a few per cent here; ``δσ_xy`` has no such term.)
F = np.abs(force).max()
disc, twin = (s[:, 0, 1].reshape(len(g), len(g)) / F for s in (mean.dstress, sigma_fe))
lim = np.percentile(np.abs(twin), 98)
levels = np.linspace(-lim, lim, 17)
fig, ax = plt.subplots(1, 3, figsize=(13, 4), sharey=True)
titles = ("discrete (10 packings)", "FE twin, global moduli", "discrete + FE (dashed)")
for a, m, title in zip(ax, (disc, twin, disc), titles):
    cs = a.contourf(g, g, m, levels=levels, cmap="RdBu_r", extend="both")
    a.set_title(f"δσ_xy <d>/|F|: {title}", fontsize=9)
    a.set_xlabel(f"x - x_load  [{u.labels['length']}]")
    a.set_aspect("equal")
ax[2].contour(g, g, twin, levels=levels[::2], colors="k", linestyles="dashed", linewidths=0.7)
ax[0].set_ylabel(f"y - y_load  [{u.labels['length']}]")
fig.colorbar(cs, ax=ax.tolist(), shrink=0.85, label="δσ_xy <d> / |F|")

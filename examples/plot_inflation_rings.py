"""
Inflation of one grain: ring-averaged response
==============================================

Inflating one grain (:class:`granresp.Inflation`, a radius change ``dR`` to linear order) inside
a clamped disk pushes its neighbours out. In a continuum this is Lamé's problem: the radial stress
falls as ``1/r^2``. In the packing the radial part of each contact's force change,
``δf_r = δf (n·r̂)^2``, averaged over rings at distance ``r`` (:mod:`granresp.response.rings`),
follows ``<δf_r> = A (1/r^2 + c)``. The fluctuation ``h(r)`` about the ring mean is large: beyond a
length ``l*`` it decays no faster than the mean, so ``h r^2 / A`` rises to a plateau, higher the
nearer the packing is to jamming (paper Fig. 3b-d: ``~ Δz^-2``).
"""

# %%
# Ring statistics over realisations
# ---------------------------------
# Twelve shear-stabilised Hertz packings of N = 512 per pressure; the central grain is inflated in a
# disk clamped at ``R_c = 0.45 L``; rings one mean diameter wide.
import matplotlib.pyplot as plt
import numpy as np

import granresp
from granresp.response import default_particle
from granresp.response.boundary import default_clamp_radius
from granresp.response.rings import combine, fit_amplitude, plateau, ring_stats

fig, ax = plt.subplots(1, 2, figsize=(10, 4))
for k, p in enumerate((1e-1, 1e-2, 1e-3)):
    packings = [granresp.jam(512, p, law="hertz", seed=s, box="shear") for s in range(12)]
    rc = min(default_clamp_radius(pk) for pk in packings)  # one clamp radius, one set of rings
    edges = np.arange(0.5, rc, 1.0)
    stats = []
    for pk in packings:
        c = default_particle(pk)  # the non-rattler nearest the cell centre
        r = granresp.respond(pk, granresp.Inflation(particle=c, dR=1.0, boundary="clamped", clamp_radius=rc))
        stats.append(ring_stats(pk, r, c, edges))
    st = combine(stats)
    A, C = fit_amplitude(st, 2.0, 0.7 * rc)  # Lamé shape A/r^2 + C, fitted over 2 <d> <= r <= 0.7 R_c
    pl = plateau(st, A, 0.3 * rc, 0.7 * rc)  # median of h r^2 / A over the outer rings
    print(f"p = {p:.0e}: Δz = {st.delta_z:.3f}, R_c = {rc:.2f}, A = {A:.4g}, C/A = {C / A:.4f}, h r²/A = {pl:.2f}")
    ok = st.count > 0
    rr = np.linspace(1.5, st.r[ok].max(), 100)
    ax[0].loglog(st.r[ok], st.mean[ok] / A, "o", color=f"C{k}", ms=4, label=f"<δf_r>/A, p = {p:.0e}")
    ax[0].loglog(rr, 1 / rr**2 + C / A, "-", color=f"C{k}", lw=0.8)
    ax[1].plot(st.r[ok], st.h[ok] * st.r[ok] ** 2 / abs(A), "s-", color=f"C{k}", ms=4, label=f"p = {p:.0e}")

# %%
# The figure
# ----------
# Left: ring means with the fitted Lamé shape ``1/r^2 + C/A`` (lines; the constant is the clamped
# rim's). Right: the relative fluctuation ``h r^2 / A``, which grows with ``r`` instead of decaying
# and, nearest jamming, keeps growing farther out. At this size (``R_c`` ≈ 9 ``<d>``, twelve
# realisations) the plateau is barely reached and noisy: the paper's ``Δz^-2`` needs ~1e4 grains
# and many realisations (``granresp validate``, claims on Fig. 3d).
lab = pk.units.labels
ax[0].set_ylabel(f"<δf_r> / A  [{lab['length']}^-2]")
ax[1].set_ylabel("h r² / A  (dimensionless)")
for a in ax:
    a.set_xlabel(f"r  [{lab['length']}]")
    a.legend(fontsize=8)
fig.tight_layout()

"""
Pressure ladder: packing fraction, overlap and contact number
=============================================================

:func:`granresp.jam_series` jams one configuration of frictionless Hertzian disks and decompresses
it down a ladder of pressures, every rung force-balanced to round-off. Near the jamming point the
packing fraction approaches its critical value, the overlaps vanish and the contact number falls
to the isostatic value ``z_iso = 4`` of frictionless disks in 2D.
"""

# %%
# Jam a ladder
# ------------
# Six seeds of N = 256 disks (uniform radii), nine pressures from 1e-1 to 1e-5 in ``E* <R>``.
import matplotlib.pyplot as plt
import numpy as np

import granresp

pressures = np.geomspace(1e-1, 1e-5, 9)
rows = []
for seed in range(6):
    for pk in granresp.jam_series(256, pressures, law="hertz", seed=seed):
        overlap = pk.backbone.delta.mean() / pk.units.length  # mean overlap, in <d>
        rows.append((pk.reduced_pressure, pk.packing_fraction, overlap, pk.z))
p, phi, delta, z = np.array(rows).reshape(6, len(pressures), 4).mean(axis=0).T
lab = pk.units.labels
print(pk)

# %%
# Scaling near jamming
# --------------------
# Hertz's force grows as ``δ^{3/2}``, so the mean overlap scales as ``p^{2/3}``; the packing
# fraction (disk areas over cell area, overlaps not subtracted) rises linearly in the overlap
# above its value at jamming, ``φ_c``, which a straight line of φ against ``<δ>`` through the
# four lowest pressures extrapolates to.
slope = np.polyfit(np.log(p[-5:]), np.log(delta[-5:]), 1)[0]
_, phi_c = np.polyfit(delta[-4:], phi[-4:], 1)
print(f"<δ> ~ p^{slope:.3f} (Hertz: 2/3);  φ_c ≈ {phi_c:.4f};  z at p = {p[-1]:.0e}: {z[-1]:.3f}")
for row in zip(p, phi, delta, z):
    print("p = {:.1e}   φ = {:.4f}   <δ> = {:.2e} <d>   z = {:.3f}".format(*row))

fig, ax = plt.subplots(1, 3, figsize=(12, 3.6))
ax[0].semilogx(p, phi, "o-")
ax[0].axhline(phi_c, color="k", ls=":", label=f"φ_c ≈ {phi_c:.3f} (linear fit in <δ>)")
ax[0].set_ylabel("packing fraction φ")
ax[1].loglog(p, delta, "o", label="mean overlap")
ax[1].loglog(p, delta[-1] * (p / p[-1]) ** (2 / 3), "k--", label="p^(2/3) (Hertz)")
ax[1].set_ylabel(f"<δ>  [{lab['length']}]")
ax[2].semilogx(p, z, "o-", label="z (rattlers removed)")
ax[2].axhline(4, color="k", ls=":", label="z_iso = 4")
ax[2].set_ylabel("contact number z")
for a in ax:
    a.set_xlabel(f"p  [{lab['pressure']}]")
    a.legend(fontsize=8)
fig.tight_layout()

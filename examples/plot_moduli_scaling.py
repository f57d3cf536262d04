"""
Moduli and excess contact number against pressure
=================================================

The global bulk and shear moduli ``K``, ``G`` (:func:`granresp.elastic_moduli`: the elastic tensor
after non-affine relaxation) and the excess contact number ``Δz = z - 4`` of Hertzian packings
scale with the distance to jamming (O'Hern et al. 2003, Ellenbroek et al. 2006): for Hertz's
``f ~ δ^{3/2}`` the contact stiffness gives ``K ~ p^{1/3}``, while ``Δz ~ p^{1/3}`` and the
shear modulus, softened by the approach to isostaticity, ``G ~ K Δz ~ p^{2/3}``.
"""

# %%
# Moduli of shear-stabilised packings
# -----------------------------------
# Packings jammed in a square cell of fixed shape are often unstable to a homogeneous shear near
# jamming (``elastic_moduli`` warns, :class:`granresp.ShearUnstableWarning`); ``box="shear"``
# relaxes the cell shape too, so every packing here is stable to every strain.
import matplotlib.pyplot as plt
import numpy as np

import granresp

pressures = np.geomspace(1e-1, 1e-4, 7)
seeds = range(6)
data = np.zeros((len(seeds), len(pressures), 3))
for s in seeds:
    for k, pk in enumerate(granresp.jam_series(256, pressures, seed=s, box="shear")):
        m = granresp.elastic_moduli(pk)
        data[s, k] = m.K, m.G, pk.delta_z
mean = data.mean(axis=0)
err = data.std(axis=0, ddof=1) / np.sqrt(len(seeds))
print(f"moduli in {m.unit}; N = {pk.n}, {len(seeds)} seeds per pressure")

# %%
# Power-law fits
# --------------
# Straight lines in log-log through the ensemble means at p ≤ 1e-2 (the high-pressure rungs are
# not yet in the scaling regime). The fitted exponents are printed and drawn dashed, the
# predicted ones dotted. At this small N the fitted G exponent comes out below 2/3 (the smallest
# Δz feel the finite cell: the same script at N = 512 gives 0.65).
low = pressures <= 1.01e-2
fig, ax = plt.subplots(1, 2, figsize=(10, 4))
for j, (name, predicted) in enumerate((("K", 1 / 3), ("G", 2 / 3), ("Δz", 1 / 3))):
    a = ax[0] if j < 2 else ax[1]
    a.errorbar(pressures, mean[:, j], 2 * err[:, j], fmt="os^"[j], color=f"C{j}", label=f"{name} (±2 s.e.)")
    slope, icpt = np.polyfit(np.log(pressures[low]), np.log(mean[low, j]), 1)
    a.plot(pressures, np.exp(icpt) * pressures**slope, "--", color=f"C{j}", label=f"fit: {name} ~ p^{slope:.2f}")
    a.plot(pressures, mean[-1, j] * (pressures / pressures[-1]) ** predicted, ":", color="0.4")
    print(f"{name}: fitted exponent {slope:.3f} (predicted {predicted:.3f}); at p = 1e-4: {mean[-1, j]:.4g}")
print(f"G/K: {mean[0, 1] / mean[0, 0]:.3f} at p = 1e-1, {mean[-1, 1] / mean[-1, 0]:.3f} at p = 1e-4")
ax[0].set_ylabel(f"K, G  [{m.unit}]")
ax[1].set_ylabel("Δz = z - 4")
for a in ax:
    a.set_xscale("log")
    a.set_yscale("log")
    a.set_xlabel(f"p  [{pk.units.labels['pressure']}]")
    a.legend(fontsize=8, title="dotted: predicted exponents", title_fontsize=8)
fig.tight_layout()

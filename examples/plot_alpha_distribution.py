"""
Angle distribution P(α) of the contact displacements
====================================================

For every contact, the relative displacement of its two grains splits into a part along the bond,
``u_∥`` (negative: the grains approach), and one across it, ``u_⊥``. Their angle
``α = atan2(|u_⊥|, u_∥)`` is π for pure compression of the bond and π/2 for pure sliding, the
motion of a floppy mode. Far from jamming, a global compression compresses nearly every bond
(α near π); near jamming the response is dominated by sliding, and P(α) peaks at π/2 under shear
and just above π/2 under compression (paper Fig. 2b-c: bonds still close, but slightly) — the
non-affine, floppy-mode-like response of a nearly isostatic packing.
"""

# %%
# Responses to a compression and a simple shear
# ---------------------------------------------
# Four shear-stabilised Hertz packings of N = 512 at each pressure; strains of 1e-6
# (linear response: P(α) does not depend on the amplitude).
import matplotlib.pyplot as plt
import numpy as np

import granresp

pressures = (1e-1, 1e-2, 1e-3, 1e-4)
loads = {"compression": granresp.Compression(1e-6), "simple shear": granresp.SimpleShear(1e-6)}
alpha = {(name, p): [] for name in loads for p in pressures}
for s in range(4):
    for p, pk in zip(pressures, granresp.jam_series(512, pressures, seed=s, box="shear")):
        for name, load in loads.items():
            alpha[name, p].append(granresp.respond(pk, load).alpha)

# %%
# The distributions
# -----------------
bins = np.linspace(0, np.pi, 37)
fig, ax = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
for a, name in zip(ax, loads):
    for k, p in enumerate(pressures):
        al = np.concatenate(alpha[name, p])
        hist, _ = np.histogram(al, bins, density=True)
        a.plot(
            0.5 * (bins[1:] + bins[:-1]) / np.pi,
            hist,
            "-",
            color=f"C{k}",
            label=f"p = {p:.0e} {pk.units.labels['pressure']}",
        )
        near = np.mean(np.abs(al - np.pi / 2) < np.pi / 8)  # weight within π/8 of π/2
        print(f"{name:>13}, p = {p:.0e}: median α/π = {np.median(al) / np.pi:.3f}, P(|α - π/2| < π/8) = {near:.2f}")
    a.axvline(0.5, color="k", ls=":", lw=0.8)
    a.set_title(name)
    a.set_xlabel("α / π  (1: bond compressed, 1/2: sliding)")
    a.legend(fontsize=8)
ax[0].set_ylabel("P(α)  [1/rad]")
fig.tight_layout()

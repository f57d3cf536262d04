"""
Fitting K and G to the point response, with intervals
=====================================================

:func:`granresp.fit_moduli` measures the elastic moduli *locally*: it coarse-grains the point-force
response of each realisation about the loaded grain, averages the fields, and fits the finite-element
twin of the same load to them (the stress fixes ``K/G``, the displacement ``1/G``). A bootstrap
over realisations gives 95 % intervals. In the periodic geometry the fit is unbiased, and its ``G``
should agree with the global shear modulus of :func:`granresp.elastic_moduli`; ``K`` is poorly
determined there (near incompressibility the point-force stress depends on ``K/G`` only through
``K/(K+G)``), which its wide interval shows.
"""

# %%
# Fit eight realisations
# ----------------------
# Hertz packings of N = 256 at p = 1e-2 in a periodic square cell; Gaussian kernel of one mean
# diameter, fitting annulus ``3w <= r <= L/2 - w``, 100 bootstrap resamples; the ``K/G`` grid of
# FE solutions is coarsened to 8 points to keep the example quick.
import matplotlib.pyplot as plt
import numpy as np

import granresp

packings = [granresp.jam(256, 1e-2, law="hertz", seed=s) for s in range(8)]
fit = granresp.fit_moduli(packings, force=(0.0, -1.0), boundary="periodic", n_bootstrap=100, n_ratio=8)
print(f"{fit.realisations} realisations, {fit.boundary} cell, p = {fit.pressure:.3g} {fit.unit}")
print(
    f"annulus {fit.r_min:.1f}-{fit.r_max:.1f} <d>; misfit (noise level): stress "
    f"{fit.residual['stress']:.2f} ({fit.residual['stress_noise']:.2f}), displacement "
    f"{fit.residual['displacement']:.2f} ({fit.residual['displacement_noise']:.2f})"
)

# %%
# The global moduli of the same packings
# --------------------------------------
# Energy-convention moduli (those ``fit.K``, ``fit.G`` compare with), ensemble mean and a 95 %
# interval of the mean (Student's t for 7 degrees of freedom, 2.365, times the standard error).
glob = np.array([[m.K, m.G] for m in map(granresp.elastic_moduli, packings)])
gm = glob.mean(axis=0)
ghw = 2.365 * glob.std(axis=0, ddof=1) / np.sqrt(len(packings))
for name, v, ci, g, h in (("K", fit.K, fit.K_ci, gm[0], ghw[0]), ("G", fit.G, fit.G_ci, gm[1], ghw[1])):
    print(f"{name}: point fit {v:.4f} [{ci[0]:.4f}, {ci[1]:.4f}]  global {g:.4f} ± {h:.4f}  {fit.unit}")

# %%
# Point fit against global moduli
# -------------------------------
# Left: the two estimates with their intervals. Right: the bootstrap cloud of ``(K, G)``: narrow
# in ``G``, spread over a decade in ``K`` — the poor conditioning of ``K`` in this geometry
# (a clamped disk, ``boundary="clamped"``, pins ``K`` better but over-estimates ``G`` near jamming).
fig, ax = plt.subplots(1, 2, figsize=(10, 4))
for j, (v, ci) in enumerate(((fit.K, fit.K_ci), (fit.G, fit.G_ci))):
    labels = ("point fit, 95 % bootstrap", "global, 95 % of the mean") if j == 0 else (None, None)
    ax[0].errorbar(j - 0.1, v, [[v - ci[0]], [ci[1] - v]], fmt="s", capsize=4, color="C0", label=labels[0])
    ax[0].errorbar(j + 0.1, gm[j], ghw[j], fmt="D", capsize=4, color="k", mfc="none", label=labels[1])
ax[0].set_xticks([0, 1], ["K", "G"])
ax[0].set_xlim(-0.6, 1.6)
ax[0].set_yscale("log")
ax[0].set_ylabel(f"modulus  [{fit.unit}]")
ax[0].legend(fontsize=8)
ax[1].plot(fit.bootstrap[:, 0], fit.bootstrap[:, 1], ".", ms=3, alpha=0.5, label="bootstrap resamples")
ax[1].plot(fit.K, fit.G, "s", color="C3", label="point fit")
ax[1].plot(*gm, "D", color="k", mfc="none", label="global")
ax[1].set_xscale("log")
ax[1].set_xlabel(f"K  [{fit.unit}]")
ax[1].set_ylabel(f"G  [{fit.unit}]")
ax[1].legend(fontsize=8)
fig.tight_layout()

"""
Force networks of the point and inflation responses
===================================================

The change of every contact force when one grain is pushed (:class:`granresp.PointForce`) or
inflated (:class:`granresp.Inflation`), drawn as segments between the grain centres, width
proportional to ``|δf|``, blue where the contact is pressed harder and red where it is relieved
(:func:`granresp.plot.draw_force_network`, paper Fig. 1). Far from jamming the response is smooth
and continuum-like; near jamming it is carried by a sparse, disordered network of chains, and its
decay from the load is no longer visible in one packing.
"""

# %%
# Two pressures, two loads
# ------------------------
# One shear-stabilised Hertz packing of N = 1024 per pressure (the same seed, one ladder); loads
# in a clamped disk of radius 0.45 L about the central grain, as in the paper.
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.ticker import AutoLocator

import granresp
from granresp.plot import draw_force_network
from granresp.response import contact_midpoints, default_particle, distances_from_point

pressures = (1e-1, 1e-3)
packings = granresp.jam_series(1024, pressures, seed=0, box="shear")
loads = {"point force": granresp.PointForce(force=(0.0, -1.0)), "inflation": granresp.Inflation(dR=1.0)}
fig, ax = plt.subplots(2, 2, figsize=(9, 9))
for col, (p, pk) in enumerate(zip(pressures, packings)):
    c = default_particle(pk)
    for row, (name, load) in enumerate(loads.items()):
        r = granresp.respond(pk, load)
        a = draw_force_network(ax[row, col], pk, r, centre=c, title=f"{name}, p = {p:.0e}, Δz = {pk.delta_z:.2f}")
        # how far the response reaches: the |δf|-weighted mean distance of the contacts from the load
        dist = np.hypot(*distances_from_point(pk, pk.positions[c], contact_midpoints(pk, r.contacts)).T)
        w = np.abs(r.df) / pk.units.force  # |δf| in E* <R> <d>, for the load as given
        print(
            f"{name:>11}, p = {p:.0e}: {np.mean(r.df < 0):.0%} of contacts relieved, "
            f"|δf|-weighted distance {np.sum(w * dist) / w.sum():.2f} <d>, "
            f"max |δf| {w.max():.3g} {pk.units.labels['force']}"
        )
        a.xaxis.set_major_locator(AutoLocator())
        a.yaxis.set_major_locator(AutoLocator())
        a.set_xlabel(f"x - x_load  [{pk.units.labels['length']}]")
        a.set_ylabel(f"y - y_load  [{pk.units.labels['length']}]")
fig.tight_layout()

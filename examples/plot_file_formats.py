"""
Round trip through LAMMPS, extended XYZ and GSD
===============================================

A packing leaves granresp for other tools and comes back unchanged. :meth:`granresp.Packing.save`
and :meth:`granresp.Packing.load` pick the format by suffix: ``.data`` (LAMMPS data file,
``atom_style sphere``), ``.extxyz`` (extended XYZ, which ASE and OVITO read) and ``.gsd`` (HOOMD-blue's
schema, which freud and OVITO read). Each file carries the contact law, so it loads back without
``law=``; here every format is read by its own tool too, and the tools find the same contacts.
"""

# %%
# Save, load, and save again
# --------------------------
# A shear-stabilised Hertz packing (its cell is tilted) of N = 256 at p = 1e-2, written as a
# LAMMPS data file, read back, then written as extended XYZ and as GSD — into a temporary folder.
# Centres, radii and cell come back bit for bit from each.
import tempfile
from pathlib import Path

import ase.io
import freud
import gsd.hoomd
import matplotlib.pyplot as plt
import numpy as np
from ase.neighborlist import neighbor_list
from matplotlib.collections import PatchCollection
from matplotlib.patches import Circle

import granresp

pk = granresp.jam(256, 1e-2, law="hertz", seed=0, box="shear")
tmp = tempfile.TemporaryDirectory(prefix="granresp-io-")  # removed when the example ends
folder = Path(tmp.name)
pk.save(folder / "packing.data")
back = granresp.Packing.load(folder / "packing.data")  # the law comes from the file's header
back.save(folder / "packing.extxyz")
back.save(folder / "packing.gsd")
for name in ("packing.data", "packing.extxyz", "packing.gsd"):
    q = granresp.Packing.load(folder / name)
    same = all(np.array_equal(getattr(q, k), getattr(pk, k)) for k in ("positions", "radii", "cell"))
    print(
        f"{name:>15}: {(folder / name).stat().st_size:6d} bytes, law {q.law}, bit for bit: {same}, "
        f"p = {q.reduced_pressure:.6g} {q.units.labels['pressure']}, contacts {len(q.contacts)}"
    )

# %%
# Read by the other tools
# -----------------------
# ASE reads the extended XYZ file into ``Atoms`` (the radii in ``arrays["radius"]``, the law in
# ``info``); its neighbour list with per-atom cutoffs ``R_i`` finds the overlapping pairs. The GSD
# frame (float32, as the HOOMD schema stores it) goes to a freud box and neighbour query.
atoms = ase.io.read(folder / "packing.extxyz")
i, j = neighbor_list("ij", atoms, atoms.arrays["radius"])
print(f"ASE: {len(atoms)} atoms, law {atoms.info['law']}, cell rows {atoms.cell[:2, :2].tolist()}")
print(f"  {len(i) // 2} overlapping pairs (granresp: {len(pk.contacts)})")

with gsd.hoomd.open(folder / "packing.gsd", "r") as traj:
    frame = traj[0]
box = freud.box.Box.from_box(frame.configuration.box, dimensions=2)
points, diam = frame.particles.position, frame.particles.diameter
nl = freud.locality.AABBQuery(box, points).query(points, dict(r_max=diam.max(), exclude_ii=True)).toNeighborList()
touch = nl.distances < 0.5 * (diam[nl.query_point_indices] + diam[nl.point_indices])
z_freud = np.bincount(nl.query_point_indices[touch], minlength=len(points))
print(f"freud: box Lx = {box.Lx:.4f}, Ly = {box.Ly:.4f}, tilt xy = {box.xy:.4f}; {touch.sum() // 2} overlapping pairs")

# %%
# The packing as freud sees it
# ----------------------------
# Disks at the GSD positions (wrapped into HOOMD's origin-centred box), coloured by the number of
# overlapping neighbours freud finds; the cell's outline from freud's box matrix.
fig, ax = plt.subplots(figsize=(6, 5.5))
disks = PatchCollection(
    [Circle(x[:2], 0.5 * d) for x, d in zip(points, diam)], array=z_freud, cmap="viridis", ec="k", lw=0.3
)
ax.add_collection(disks)
a, b = box.to_matrix()[:2, 0], box.to_matrix()[:2, 1]
corner = -(a + b) / 2
outline = np.array([corner, corner + a, corner + a + b, corner + b, corner])
ax.plot(outline[:, 0], outline[:, 1], "k-", lw=1)
ax.set_aspect("equal")
ax.autoscale_view()
fig.colorbar(disks, ax=ax, label="overlapping neighbours (freud)")
ax.set_xlabel(f"x  [{pk.units.labels['length']}]")
ax.set_ylabel(f"y  [{pk.units.labels['length']}]")
tmp.cleanup()  # the temporary folder and its files

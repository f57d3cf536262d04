"""
A scene with a precision target: plan, then run
================================================

A *scene* (TOML, ``granresp/scenes/README.md``) says what to compute; the planner works out the
stages it needs and estimates their cost from fitted cost laws calibrated on this machine, and the
runner executes them through a content-addressed cache. An ``[accuracy]`` table of 95 %
half-widths makes the run add realisations in batches until every target is reached. Here: the
bulk modulus to 1 % and ``Δz`` to ±0.03 at two pressures, for small packings (N = 64).
"""

# %%
# Write the scene
# ---------------
# Into a temporary folder, with its output (and cache) there too. ``box = "shear"`` makes
# shear-stabilised packings, stable to every strain.
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import granresp.workflow as wf
from granresp.workflow.costs import estimate

tmp = tempfile.TemporaryDirectory(prefix="granresp-scene-")  # removed when the example ends
folder = Path(tmp.name)
scene_file = folder / "precision.toml"
scene_file.write_text(f"""
[scene]
name = "precision-example"
output = "{(folder / "out").as_posix()}"
[packings]
n = 64
pressures = [1e-2, 1e-3]
realisations = 4
box = "shear"
[observables]
moduli = true
delta_z = true
[accuracy]
moduli_K = 0.01          # relative 95 % half-width of the ensemble-mean K
delta_z = 0.03           # absolute 95 % half-width of the mean Δz
batch = 4
max_realisations = 32
""")

# %%
# The plan (what ``granresp plan precision.toml --workers 1`` prints)
# -------------------------------------------------------------------
scene = wf.load_scene(scene_file)
print(wf.describe(wf.plan(scene), workers=1))
sizes = np.arange(4, 33, 4)
predicted = [estimate(wf.plan(scene.with_realisations(int(R)))) for R in sizes]
predicted = np.array([E.cpu + E.startup_cpu for E in predicted])  # CPU s of the stages, one process

# %%
# Run it (what ``granresp run precision.toml --workers 1`` does)
# --------------------------------------------------------------
result = wf.run_scene(scene, workers=1, quiet=True)
acc = result.results["accuracy"]
hist = acc["history"]
print(f"targets met: {acc['met']} with {acc['realisations']} realisations per pressure")
for key, per_p in acc["reached"].items():
    rel = acc["targets"][key]["relative"]  # moduli_K: a relative half-width, delta_z: an absolute one
    for label, v in per_p.items():
        hw, t = (
            (f"{100 * v['half_width']:.2f} %", f"{100 * v['target']:g} %")
            if rel
            else (f"{v['half_width']:.3f}", f"{v['target']:g}")
        )
        print(f"  {key} at {label}: {v['value']:.4g} ± {hw} (target {t})")
print(f"CPU: measured {acc['cpu_seconds']:.2f} s in {len(hist)} batches; report: {result.report.name}")

# %%
# Predicted against measured cost, and what the realisations gave
# ---------------------------------------------------------------
# Left: the plan's estimate of the CPU time for R realisations per pressure, and the CPU the run
# spent, batch by batch (cumulative; later batches reuse the cached packings). Right: K of every
# packing, with the ensemble mean and the half-width reached.
units = result.results["units"]  # the name of each key's unit
packs = result.results["values"]["packings"]
fig, ax = plt.subplots(1, 2, figsize=(10, 4))
ax[0].plot(sizes, predicted, "k--", label="plan: estimated CPU")
ax[0].plot([h["realisations"] for h in hist], np.cumsum([h["cpu_seconds"] for h in hist]), "o-", label="run: measured")
ax[0].set_xlabel("realisations per pressure")
ax[0].set_ylabel("CPU time  [s]")
ax[0].legend(fontsize=8)
for k, (label, v) in enumerate(acc["reached"]["moduli_K"].items()):
    K = [p["moduli"]["K"] for name, p in packs.items() if name.startswith(label + "/")]
    ax[1].plot(np.full(len(K), k), K, "o", alpha=0.4, color=f"C{k}")
    ax[1].errorbar(k + 0.15, v["value"], v["half_width"] * v["value"], fmt="D", color="k", capsize=4)
ax[1].set_xticks(range(len(acc["reached"]["moduli_K"])), list(acc["reached"]["moduli_K"]))
ax[1].set_xlabel(f"pressure group  [p in {units['pressure']}]")
ax[1].set_ylabel(f"K  [{units['K']}]")
fig.tight_layout()
tmp.cleanup()  # the temporary folder and its files

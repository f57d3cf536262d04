"""The figure stages of a scene (``plot:*``): their numbers picked from the evaluated stages, saved as PNG + PDF.

:data:`FIGURES` maps a figure stage's ``figure`` parameter to its evaluator
``(ev, stage) -> {"files": [...]}`` (:func:`granresp.workflow.stages.evaluate_plot`);
``ev`` is the runner's evaluator (``ev.P`` the plan, ``ev.get(name)`` a stage's
result, ``ev.packing(name)`` a packing, ``ev.out`` the output folder). The drawing
is the plot layer's (:mod:`granresp.plot.scene_figures`, :mod:`granresp.plot.figures`);
this module imports neither the scene schema, the planner nor the stages.
"""

from __future__ import annotations

import numpy as np

from ..plot.figures import force_network_figure, save_figure
from ..plot.scene_figures import distributions_figure, moduli_figure, rings_figure
from .values import combined_rings, stress_unit

__all__ = ["FIGURES", "plot_moduli", "plot_distributions", "plot_rings", "plot_force_network"]


def _saved(fig, ev, st) -> dict:
    """Save ``fig`` as ``OUT/figures/<name>.png|pdf`` (``plot:<name>``); the stage's result."""
    return {"files": [str(p) for p in save_figure(fig, ev.out / "figures" / st.params["figure"].split(":")[1])]}


def plot_moduli(ev, st) -> dict:
    """Δz, K and G against pressure, one point per packing, those unstable to shear marked (``plot:moduli``)."""
    P = ev.P
    contacts = [ev.get(f"{u.label}/contacts") if f"{u.label}/contacts" in P.stages else None for u in P.units]
    moduli = [ev.get(f"{u.label}/moduli") if f"{u.label}/moduli" in P.stages else None for u in P.units]
    law = P.scene.packings["law"] if P.scene.packings["files"] is None else None
    K = G = stable = None
    if moduli[0] is not None:
        K, G = [m["reduced"]["K"] for m in moduli], [m["reduced"]["G"] for m in moduli]
        stable = [m["stable_to_shear"] for m in moduli]
    p, dz = [c["reduced_pressure"] for c in contacts], [c["delta_z"] for c in contacts]
    fig = moduli_figure(p, dz, K, G, unit=stress_unit(law), stable=stable)
    return _saved(fig, ev, st)


def plot_distributions(ev, st) -> dict:
    """P(α) and P(u⊥) per load and pressure group, over the group's realisations (``plot:distributions``)."""
    P = ev.P
    loads = sorted({s.sub.split(":")[1] for s in P.stages.values() if s.kind == "response"})
    samples = []
    for ld in loads:
        for g, _p, labels in P.groups():
            resp = [ev.get(f"{lb}/response:{ld}") for lb in labels]
            samples.append(
                (f"{ld} {g}", np.concatenate([r.alpha for r in resp]), np.concatenate([r.u_perp for r in resp]))
            )
    return _saved(distributions_figure(samples), ev, st)


def plot_rings(ev, st) -> dict:
    """h(r) per pressure group, combined over realisations (``plot:rings``)."""
    curves = [(g, s.r, s.h, s.delta_z) for g, s in combined_rings(ev.P, ev.get).items()]
    return _saved(rings_figure(curves), ev, st)


def plot_force_network(ev, st) -> dict:
    """Force networks of the first realisation per pressure, one panel per load (``plot:force_network``)."""
    panels = []
    for d in st.deps:
        if "/response:" in d:
            lb = d.split("/response:")[0]
            panels.append((ev.packing(f"{lb}/packing"), ev.get(d), f"{d.split(':')[-1]} {lb}"))
    return _saved(force_network_figure(panels), ev, st)


#: the scene figures by stage name: ``(ev, stage) -> {"files": [...]}``
FIGURES = {
    "plot:moduli": plot_moduli,
    "plot:distributions": plot_distributions,
    "plot:rings": plot_rings,
    "plot:force_network": plot_force_network,
}

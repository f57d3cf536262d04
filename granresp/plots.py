"""Figures: force-response networks (paper Fig. 1) and ring-fluctuation scaling (Fig. 3b-d).

Every function takes a matplotlib Axes (or makes a figure) and returns the
figure; ``save_figure`` writes PNG and PDF side by side.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

__all__ = ["draw_force_network", "force_network_figure", "ring_scaling_figure", "save_figure"]


def draw_force_network(ax, packing, response, *, width_max: float = 4.0, centre: int | None = None,
                       window: float | None = None, title: str | None = None):
    """Draw contacts as segments between centres, width ∝ |df|, blue df > 0, red df < 0.

    Particles are not drawn. Segments run from ``x_i`` to ``x_i + d`` (the
    minimum image), recentred on ``centre`` (default: the loaded particle of a
    local load) so the network around the load is whole.
    """
    from matplotlib.collections import LineCollection

    from .local import distances_from

    c = response.contacts
    if centre is None:
        centre = getattr(getattr(response, "load", None), "particle", None)
        if centre is None:
            from .local import default_particle
            centre = default_particle(packing)
    rel = distances_from(packing, centre)
    a = rel[c.i]
    b = a + c.d
    df = np.asarray(response.df)
    scale = np.abs(df).max() or 1.0
    lw = width_max * np.abs(df) / scale
    colors = np.where(df[:, None] > 0, [[0.1, 0.25, 0.85, 1.0]], [[0.85, 0.1, 0.1, 1.0]])
    keep = lw > 0.02  # invisible segments only slow the renderer down
    ax.add_collection(LineCollection(np.stack([a, b], axis=1)[keep], linewidths=lw[keep], colors=colors[keep],
                                     capstyle="round"))
    half = window if window is not None else 0.5 * float(np.min(np.abs(np.diag(packing.cell))))
    ax.set_xlim(-half, half)
    ax.set_ylim(-half, half)
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=10)
    return ax


def force_network_figure(panels, *, ncols: int | None = None, panel_size: float = 3.5, **kw):
    """One panel per ``(packing, response, title)``; returns the figure."""
    import matplotlib.pyplot as plt

    panels = list(panels)
    ncols = ncols or len(panels)
    nrows = int(np.ceil(len(panels) / ncols))
    fig, axes = plt.subplots(nrows, ncols, figsize=(panel_size * ncols, panel_size * nrows), squeeze=False)
    for ax, (packing, response, title) in zip(axes.ravel(), panels):
        draw_force_network(ax, packing, response, title=title, **kw)
    for ax in axes.ravel()[len(panels):]:
        ax.axis("off")
    fig.tight_layout()
    return fig


def ring_scaling_figure(results):
    """Fig. 3b-d from ring results.

    ``results``: list of dicts with ``stats`` (RingStats), ``amplitude``,
    ``plateau``, ``label``. Panels: h(r)/A; h/A against r Δz; plateau of
    h r^2 / A against Δz with the fitted exponent.
    """
    import matplotlib.pyplot as plt

    from .rings import scaling_exponent

    fig, ax = plt.subplots(1, 3, figsize=(12, 3.8))
    markers = "sDx+o^v"
    for k, res in enumerate(results):
        s, A = res["stats"], abs(res["amplitude"])
        ok = s.count > 0
        m = markers[k % len(markers)]
        ax[0].loglog(s.r[ok], s.h[ok] / A, m, ms=4, label=res["label"])
        ax[1].loglog(s.r[ok] * s.delta_z, s.h[ok] / A, m, ms=4, label=res["label"])
    ax[0].set_xlabel("r")
    ax[0].set_ylabel("h / A")
    ax[1].set_xlabel("r Δz")
    ax[1].set_ylabel("h / A")
    dz = np.array([r["stats"].delta_z for r in results])
    pl = np.array([r["plateau"] for r in results])
    ax[2].loglog(dz, pl, "o")
    if len(results) >= 2:
        slope, se = scaling_exponent(dz, pl)
        xx = np.geomspace(dz.min(), dz.max(), 20)
        ax[2].loglog(xx, np.exp(np.polyfit(np.log(dz), np.log(pl), 1)[1]) * xx**slope, "k--",
                     label=f"slope {slope:.2f} ± {se:.2f} (paper: −2)")
        ax[2].legend(fontsize=8)
    ax[2].set_xlabel("Δz")
    ax[2].set_ylabel("plateau of h r² / A")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def save_figure(fig, path) -> list[Path]:
    """Write ``path`` as PNG and PDF (the suffix of ``path`` is replaced)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    out = []
    for ext in (".png", ".pdf"):
        p = path.with_suffix(ext)
        fig.savefig(p, dpi=150)
        out.append(p)
    return out

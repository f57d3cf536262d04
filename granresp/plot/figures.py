"""Figures: force-response networks (paper Fig. 1) and ring-fluctuation scaling (Fig. 3b-d).

:func:`draw_force_network` draws on a given matplotlib Axes and returns it;
the ``*_figure`` functions make a figure and return it; ``save_figure``
writes PNG and PDF side by side and ``save_fit_vtu`` VTU files. Figures are
:class:`matplotlib.figure.Figure` objects made without pyplot
(:func:`subplots`): no backend is chosen or needed, nothing is registered
with pyplot's figure manager (so nothing needs closing), and Jupyter
displays them as usual.
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import meshio
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.tri import Triangulation

from ..core.files import atomic_write_bytes, temporary_beside
from ..response import default_particle, distances_from
from ..response.boundary import Clamped
from ..response.rings import scaling_exponent

__all__ = [
    "subplots",
    "draw_force_network",
    "force_network_figure",
    "ring_scaling_figure",
    "save_figure",
    "fit_comparison_figure",
    "save_fit_vtu",
]


def subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, **kw):
    """``(figure, axes)`` as :func:`matplotlib.pyplot.subplots`, without pyplot (no backend).

    Parameters
    ----------
    nrows, ncols : int
        Rows and columns of the grid of Axes.
    figsize : (float, float), optional
        Width and height of the figure in inches (default matplotlib's ``figure.figsize``).
    **kw
        Passed to :meth:`matplotlib.figure.Figure.subplots` (e.g. ``squeeze=False``, ``sharex``).

    Returns
    -------
    fig : matplotlib.figure.Figure
        The new figure, not registered with pyplot.
    axes : matplotlib.axes.Axes or numpy.ndarray of Axes
        As :meth:`matplotlib.figure.Figure.subplots` returns them: one Axes for ``1 x 1``
        (unless ``squeeze=False``), else an array of them.
    """
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kw)


def draw_force_network(
    ax,
    packing,
    response,
    *,
    width_max: float = 4.0,
    centre: int | None = None,
    window: float | None = None,
    title: str | None = None,
):
    """Draw contacts as segments between centres, width ∝ |df|, blue df > 0, red df < 0.

    Particles are not drawn. Segments run from ``x_i`` to ``x_i + d`` (the
    minimum image), recentred on ``centre`` (default: the loaded particle of a
    local load) so the network around the load is whole.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        Drawn on: the segments, equal aspect, limits ``[-window, window]`` in x and y, no ticks.
    packing : Packing
        The packing ``response`` was computed on (its centres and cell).
    response : Response
        Read for ``contacts`` (``i``, branch vector ``d``) and ``df`` (C,), the change of each
        contact's force (force); its ``load.particle``, if it has one, is the default ``centre``.
    width_max : float
        Line width (points) of the contact with the largest ``|df|``; the others in proportion
        (those thinner than 0.02 points are left out).
    centre : int, optional
        The particle at the centre of the view; default the loaded particle of the response's
        load, else :func:`granresp.response.default_particle` (the non-rattler nearest the cell
        centre).
    window : float, optional
        Half-width of the square view about ``centre`` (length, the packing's unit); default
        half the smallest diagonal entry of the cell matrix (half the shorter side of a
        rectangular cell).
    title : str, optional
        The Axes' title (none by default).

    Returns
    -------
    matplotlib.axes.Axes
        ``ax``.
    """

    c = response.contacts
    if centre is None:
        centre = getattr(getattr(response, "load", None), "particle", None)
        if centre is None:
            centre = default_particle(packing)
    rel = distances_from(packing, centre)
    a = rel[c.i]
    b = a + c.d
    df = np.asarray(response.df)
    scale = np.abs(df).max() or 1.0
    lw = width_max * np.abs(df) / scale
    colors = np.where(df[:, None] > 0, [[0.1, 0.25, 0.85, 1.0]], [[0.85, 0.1, 0.1, 1.0]])
    keep = lw > 0.02  # invisible segments only slow the renderer down
    ax.add_collection(
        LineCollection(np.stack([a, b], axis=1)[keep], linewidths=lw[keep], colors=colors[keep], capstyle="round")
    )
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
    """One panel per ``(packing, response, title)``; returns the figure.

    Parameters
    ----------
    panels : iterable of (Packing, Response, str)
        One :func:`draw_force_network` panel each: the packing, its response and the panel's
        title.
    ncols : int, optional
        Panels per row (default all in one row); unused Axes of the last row are hidden.
    panel_size : float
        Width and height of each panel (inches).
    **kw
        Passed to :func:`draw_force_network` for every panel (``width_max``, ``centre``,
        ``window``).

    Returns
    -------
    matplotlib.figure.Figure
        The figure, ``nrows x ncols`` panels, tight layout.
    """
    panels = list(panels)
    ncols = ncols or len(panels)
    nrows = int(np.ceil(len(panels) / ncols))
    fig, axes = subplots(nrows, ncols, figsize=(panel_size * ncols, panel_size * nrows), squeeze=False)
    for ax, (packing, response, title) in zip(axes.ravel(), panels):
        draw_force_network(ax, packing, response, title=title, **kw)
    for ax in axes.ravel()[len(panels) :]:
        ax.axis("off")
    fig.tight_layout()
    return fig


def ring_scaling_figure(results):
    """Fig. 3b-d from ring results.

    Panels: h(r)/A; h/A against r Δz; plateau of h r^2 / A against Δz with the fitted exponent
    (:func:`granresp.response.rings.scaling_exponent`, drawn for two results or more).

    Parameters
    ----------
    results : list of dict
        One per pressure (or series), each with ``stats`` (:class:`granresp.response.rings.RingStats`:
        ring centres ``r`` in length, ``h`` in force, ``delta_z``), ``amplitude`` (``A`` of
        :func:`granresp.response.rings.fit_amplitude`, force x length^2; its magnitude is used),
        ``plateau`` (:func:`granresp.response.rings.plateau`, dimensionless) and ``label``
        (str, the legend's).

    Returns
    -------
    matplotlib.figure.Figure
        The figure, three panels in a row.
    """

    fig, ax = subplots(1, 3, figsize=(12, 3.8))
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
        ax[2].loglog(
            xx,
            np.exp(np.polyfit(np.log(dz), np.log(pl), 1)[1]) * xx**slope,
            "k--",
            label=f"slope {slope:.2f} ± {se:.2f} (paper: −2)",
        )
        ax[2].legend(fontsize=8)
    ax[2].set_xlabel("Δz")
    ax[2].set_ylabel("plateau of h r² / A")
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    return fig


def save_figure(fig, path) -> list[Path]:
    """Write ``path`` as PNG and PDF (the suffix of ``path`` is replaced), each atomically.

    A reader, or a second run writing the same figure at the same time, sees a whole file.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (saved at 150 dpi for the PNG).
    path : str or path-like
        The files' name; its suffix, if any, is replaced by ``.png`` and ``.pdf``.

    Returns
    -------
    list of pathlib.Path
        The PNG's and the PDF's paths, in that order.
    """
    path = Path(path)
    out = []
    for ext in (".png", ".pdf"):
        p = path.with_suffix(ext)
        buf = io.BytesIO()
        fig.savefig(buf, format=ext[1:], dpi=150)
        atomic_write_bytes(p, buf.getvalue())
        out.append(p)
    return out


def _atomic_vtu(path: Path, write) -> None:
    """``write(temporary path)``, then rename it to ``path`` (meshio picks the format by the suffix)."""
    tmp = temporary_beside(path, ".tmp.vtu")  # the mode a plain open gives, not mkstemp's 0o600
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


_COMPONENTS = {"xx": (0, 0), "yy": (1, 1), "xy": (0, 1)}


def _annulus_triangulation(offsets, r_min):
    """Delaunay triangulation of the field points without the triangles that span the hole."""
    tri = Triangulation(offsets[:, 0], offsets[:, 1])
    c = offsets[tri.triangles].mean(axis=1)
    tri.set_mask(np.hypot(c[:, 0], c[:, 1]) < r_min)
    return tri


def fit_comparison_figure(fit, components=("xy", "xx", "yy")):
    """Discrete (ensemble-averaged, coarse-grained) vs FE stress of a :class:`granresp.PointFit`.

    Also takes a :class:`granresp.InflationFit`. One row per stress component:
    discrete map, FE map, discrete map with dashed FE contours over it (paper
    Fig. 3a), and the residual map; a last row has the radial profile of the
    displacement magnitude (with a band of two standard errors), the angular
    profile of ``δσ_xy`` over the annulus, and the fitted moduli, intervals and
    misfits. The moduli are printed in the fit's unit system (``fit.units``, the unit of
    ``Packing.reduced_pressure``) with its name; lengths and displacements are plotted in ``<d>``;
    the stress maps are the fields for the load as given (internal units).

    Parameters
    ----------
    fit : PointFit or InflationFit
        The fit (:func:`granresp.fit_moduli` or :func:`granresp.fit_inflation`): its
        ensemble-averaged fields ``mean``, ``stderr``, the FE fields ``fe_stress``,
        ``fe_displacement`` at its ``offsets``, the annulus ``r_min``, ``r_max`` and the moduli.
    components : sequence of str
        The stress components of the map rows, in order, each ``"xx"``, ``"yy"`` or ``"xy"``.

    Returns
    -------
    matplotlib.figure.Figure
        The figure: ``len(components) + 1`` rows of four panels.
    """
    x, y = fit.offsets[:, 0], fit.offsets[:, 1]
    units = getattr(fit, "units", None)
    ell = units.length if units is not None else 1.0
    lab = units.labels if units is not None else {"modulus": "internal units", "length": "internal length"}
    tri = _annulus_triangulation(fit.offsets, fit.r_min)
    nrow = len(components) + 1
    fig, ax = subplots(nrow, 4, figsize=(14, 3.3 * nrow), squeeze=False)
    for k, comp in enumerate(components):
        a, b = _COMPONENTS[comp]
        d = fit.mean.dstress[:, a, b]
        f = fit.fe_stress[:, a, b]
        lim = float(np.nanpercentile(np.abs(np.r_[d, f]), 98)) or 1.0
        levels = np.linspace(-lim, lim, 21)
        for j, (vals, title) in enumerate(
            ((d, "discrete"), (f, "FE"), (d, "discrete + FE (dashed)"), (d - f, "residual"))
        ):
            cs = ax[k, j].tricontourf(tri, vals, levels=levels, cmap="RdBu_r", extend="both")
            if j == 2:
                ax[k, j].tricontour(tri, f, levels=levels[::2], colors="k", linestyles="dashed", linewidths=0.7)
            ax[k, j].set_aspect("equal")
            ax[k, j].set_title(f"δσ_{comp}: {title}", fontsize=9)
        fig.colorbar(cs, ax=ax[k, :].tolist(), shrink=0.8)
    r = np.hypot(x, y)
    um = np.hypot(*fit.mean.displacement.T)
    ue = np.hypot(*fit.stderr.displacement.T) if fit.realisations > 1 else np.zeros_like(um)
    uf = np.hypot(*fit.fe_displacement.T)
    edges = np.linspace(fit.r_min, fit.r_max, 12)
    idx = np.digitize(r, edges) - 1
    rc = 0.5 * (edges[1:] + edges[:-1])
    prof = lambda v: np.array([np.mean(v[idx == i]) if np.any(idx == i) else np.nan for i in range(len(rc))])  # noqa: E731
    ax[-1, 0].fill_between(
        rc / ell, prof(um - 2 * ue) / ell, prof(um + 2 * ue) / ell, alpha=0.3, label="discrete ± 2 s.e."
    )
    ax[-1, 0].plot(rc / ell, prof(um) / ell, "o-", label="discrete")
    ax[-1, 0].plot(rc / ell, prof(uf) / ell, "k--", label="FE")
    ax[-1, 0].set_xlabel(f"r  [{lab['length']}]")
    ax[-1, 0].set_ylabel(f"|u|  [{lab['length']}]  (ring mean, load as given)")
    ax[-1, 0].legend(fontsize=8)
    th = np.arctan2(y, x)
    tb = np.linspace(-np.pi, np.pi, 17)
    ti = np.digitize(th, tb) - 1
    tc = 0.5 * (tb[1:] + tb[:-1])
    sxy_d = np.array([np.mean(fit.mean.dstress[ti == i, 0, 1]) for i in range(len(tc))])
    sxy_f = np.array([np.mean(fit.fe_stress[ti == i, 0, 1]) for i in range(len(tc))])
    ax[-1, 1].plot(tc, sxy_d, "o-", label="discrete")
    ax[-1, 1].plot(tc, sxy_f, "k--", label="FE")
    ax[-1, 1].set_xlabel("θ")
    ax[-1, 1].set_ylabel("δσ_xy (angular mean over the annulus)")
    ax[-1, 1].legend(fontsize=8)
    ax[-1, 2].axis("off")
    ax[-1, 3].axis("off")
    ax[-1, 2].text(
        0,
        0.5,
        f"K = {fit.K:.4g}  [{fit.K_ci[0]:.3g}, {fit.K_ci[1]:.3g}]  {lab['modulus']}\n"
        f"G = {fit.G:.4g}  [{fit.G_ci[0]:.3g}, {fit.G_ci[1]:.3g}]  {lab['modulus']}\n"
        f"p = {fit.pressure:.4g}  {lab['modulus']}\n"
        f"K/G (stress-strain) = {fit.ratio:.3g}\nrealisations = {fit.realisations}, "
        f"{getattr(fit, 'boundary', Clamped.name)}\n"
        f"residual: stress {fit.residual['stress']:.2f}, displacement {fit.residual['displacement']:.2f}",
        fontsize=10,
        va="center",
    )
    return fig


def single_vs_ensemble_figure(single, ensemble, component="xy"):
    """One packing's coarse-grained point response beside the ensemble average and the FE fit.

    The local response is not self-averaging (paper, Fig. 1 and 3): a single packing's
    ``δσ`` is dominated by its force network, the ensemble average is continuum-like.
    ``single`` and ``ensemble`` are :class:`granresp.PointFit` (or
    :class:`granresp.InflationFit`) on the same offsets; maps in internal stress units for the load
    as given, moduli in the fits' unit system (``fit.units``), named.
    """
    a, b = _COMPONENTS[component]
    unit = getattr(ensemble, "unit", "internal units")
    panels = (
        (
            single.mean.dstress[:, a, b],
            single.offsets,
            f"one packing\nK = {single.K:.3g}, G = {single.G:.3g} {getattr(single, 'unit', unit)}",
        ),
        (
            ensemble.mean.dstress[:, a, b],
            ensemble.offsets,
            f"{ensemble.realisations} realisations\nK = {ensemble.K:.3g}, G = {ensemble.G:.3g} {unit}",
        ),
        (ensemble.fe_stress[:, a, b], ensemble.offsets, f"FE at the ensemble fit\n(moduli in {unit})"),
    )
    lim = float(np.nanpercentile(np.abs(panels[1][0]), 98)) or 1.0
    levels = np.linspace(-lim, lim, 21)
    fig, ax = subplots(1, 3, figsize=(12, 3.8))
    for k, (vals, off, title) in enumerate(panels):
        cs = ax[k].tricontourf(
            _annulus_triangulation(off, ensemble.r_min), vals, levels=levels, cmap="RdBu_r", extend="both"
        )
        ax[k].set_aspect("equal")
        ax[k].set_title(f"δσ_{component}: {title}", fontsize=8)
    fig.colorbar(cs, ax=ax.tolist(), shrink=0.8)
    return fig


def save_fit_vtu(fit, folder) -> list[Path]:
    """FE solution and coarse-grained fields as VTU side by side (open both in ParaView).

    Parameters
    ----------
    fit : PointFit or InflationFit
        A :class:`granresp.PointFit` or :class:`granresp.InflationFit`: its FE solution ``fe``
        and its ensemble-averaged fields ``mean`` and FE stress ``fe_stress`` at ``offsets``.
    folder : str or path-like
        The folder to write to (created, with its parents, if missing); existing files of the
        same names are replaced, each atomically.

    Returns
    -------
    list of pathlib.Path
        The FE solution's file (``fe_point_load.vtu``, or ``fe_inflation.vtu`` for an
        inflation fit) and ``coarse_grained.vtu`` (vertices at the fit's ``offsets``, internal
        length; point data ``dstress_xx``, ``dstress_yy``, ``dstress_xy``, ``displacement`` and
        ``fe_dstress_xy``, internal units), in that order.
    """

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    fe_path = folder / ("fe_inflation.vtu" if hasattr(fit, "B") else "fe_point_load.vtu")
    _atomic_vtu(fe_path, fit.fe.save)
    pts = np.column_stack([fit.offsets, np.zeros(len(fit.offsets))])
    data = {
        "dstress_xx": fit.mean.dstress[:, 0, 0],
        "dstress_yy": fit.mean.dstress[:, 1, 1],
        "dstress_xy": fit.mean.dstress[:, 0, 1],
        "displacement": np.column_stack([fit.mean.displacement, np.zeros(len(pts))]),
        "fe_dstress_xy": fit.fe_stress[:, 0, 1],
    }
    cg_path = folder / "coarse_grained.vtu"
    mesh = meshio.Mesh(pts, [("vertex", np.arange(len(pts))[:, None])], point_data=data)
    _atomic_vtu(cg_path, lambda tmp: meshio.write(tmp, mesh))
    return [fe_path, cg_path]

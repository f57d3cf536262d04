"""The figures of a scene report: moduli against pressure, contact distributions, ring profiles.

Each function takes plain numbers (arrays, labels) and returns a
:class:`matplotlib.figure.Figure` made without pyplot, with a constrained layout (:func:`_subplots`);
:mod:`granresp.workflow.figures` picks the numbers out of a scene's stage results
and saves the files. The force-network figure of a scene is
:func:`granresp.plot.figures.force_network_figure`.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure
from matplotlib.legend_handler import HandlerTuple

from ..response.rings import loglog_slope

__all__ = ["moduli_figure", "distributions_figure", "rings_figure"]


def _subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, **kw):
    """:func:`granresp.plot.figures.subplots` with a constrained layout: labels and legends are laid
    out inside the figure whenever it is drawn or saved (nothing clipped). Made here, not there:
    that module is in the code fingerprint of the FE-fit stage, which a figure's layout must not re-key.
    """
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(nrows, ncols, **kw)


#: the marker, colour and name of each series of :func:`moduli_figure`
_SERIES = {"delta_z": ("Δz", "o", "C0"), "K": ("K", "s", "C1"), "G": ("G", "D", "C2")}
#: the edge colour of the open marker of a packing unstable to shear (drawn over the others)
UNSTABLE = "C3"
#: the ticks of an angle in [0, π]
_PI_TICKS = ([0.0, np.pi / 4, np.pi / 2, 3 * np.pi / 4, np.pi], ["0", "π/4", "π/2", "3π/4", "π"])


def moduli_figure(pressure, delta_z, K=None, G=None, unit: str = "", stable=None):
    """Δz (left panel, dimensionless) and K, G (right panel, in ``unit``) against pressure on log axes.

    One point per packing. Each series is fitted by a power law over the packings stable to
    shear (the least-squares slope of :func:`granresp.response.rings.loglog_slope`), drawn as a
    dashed line, and labelled with its exponent, or why it has none (never ``p^nan``); values
    <= 0 are not on a log axis and are left out (the labels count them). The figure has a
    constrained layout: nothing is clipped when it is saved.

    Parameters
    ----------
    pressure : (n,) array
        Reduced pressure of each packing, in ``unit``.
    delta_z : (n,) array
        Excess coordination ``z - 4`` of each packing (dimensionless).
    K, G : (n,) arrays, optional
        Bulk and shear moduli (energy convention) of each packing, in ``unit``; the right panel
        is left out if both are None.
    unit : str
        The stress unit of pressures and moduli (:func:`granresp.core.units.unit_labels`), for the
        axis labels.
    stable : (n,) bool array, optional
        Whether each packing is stable to shear (the moduli stage's ``stable_to_shear``); None:
        all are. A packing unstable to shear is drawn in every series with an open marker of the
        series' shape, larger and red (:data:`UNSTABLE`), drawn over the others, with a legend
        entry of its own ("G, unstable to shear (not fitted)"), and is not in the fits.

    Returns
    -------
    matplotlib.figure.Figure
        The figure: one panel (Δz) if ``K`` and ``G`` are both None, else two side by side.

    Raises
    ------
    ValueError
        If ``stable`` does not have the shape of ``pressure``.
    """
    p = np.asarray(pressure, float)
    stable = np.ones(p.shape, bool) if stable is None else np.asarray(stable, bool)
    if stable.shape != p.shape:
        raise ValueError(f"stable must have one entry per packing, shape {p.shape}; got {stable.shape}")
    moduli = [(k, y) for k, y in (("K", K), ("G", G)) if y is not None]
    fig, axes = _subplots(1, 1 + bool(moduli), figsize=(10, 4.2) if moduli else (5.2, 4.2))
    axes = np.atleast_1d(axes)
    _moduli_panel(axes[0], p, [("delta_z", delta_z)], stable)
    axes[0].set_ylabel("Δz = z − 4  (dimensionless)")
    if moduli:
        _moduli_panel(axes[1], p, moduli, stable)
        axes[1].set_ylabel(f"{', '.join(k for k, _ in moduli)}  [{unit}]  (energy convention)")
    for ax in axes:
        ax.set_xlabel(f"p  [{unit}]")
    return fig


def _moduli_panel(ax, p, series, stable):
    """Draw each ``(key, values)`` of ``series`` against ``p``, with its fit and its unstable packings; the legend."""
    handles, labels = [], []
    for key, y in series:
        name, mk, col = _SERIES[key]
        y = np.asarray(y, float)
        shown = np.where(np.isfinite(y) & (y > 0), y, np.nan)
        (pts,) = ax.loglog(p[stable], shown[stable], mk, color=col)
        label = _slope_label(name, p[stable], y[stable])
        b, c = _loglog_fit(p[stable], y[stable])
        handle = pts
        if np.isfinite(b):
            x = np.geomspace(np.min(p[stable & (y > 0)]), np.max(p[stable & (y > 0)]), 20)
            (line,) = ax.loglog(x, np.exp(c) * x**b, "--", color=col, lw=1, label=f"_{name} fit")
            line.set_gid("fit")
            handle = (pts, line)
        pts.set_label(label)
        handles.append(handle)
        labels.append(label)
        if not stable.all():
            bad = int(np.sum(~(np.isfinite(y[~stable]) & (y[~stable] > 0))))
            off = f"; {bad} value(s) <= 0 not shown" if bad else ""
            ulabel = f"{name}, unstable to shear (not fitted{off})"
            (un,) = ax.loglog(
                p[~stable], shown[~stable], mk, color=UNSTABLE, mfc="none", ms=9, mew=1.5, zorder=3, label=ulabel
            )
            un.set_gid("unstable")
            handles.append(un)
            labels.append(ulabel)
    ax.legend(handles, labels, handler_map={tuple: HandlerTuple(ndivide=None)}, fontsize=8)


def _loglog_fit(p, y) -> tuple[float, float]:
    """``(b, c)`` of the least-squares ``log y = c + b log p`` over the positive values (b as :func:`loglog_slope`)."""
    b = loglog_slope(p, y)
    if not np.isfinite(b):
        return b, float("nan")
    ok = np.isfinite(p) & np.isfinite(y) & (p > 0) & (y > 0)
    lx, ly = np.log(p[ok]), np.log(y[ok])
    return b, float(ly.mean() - b * lx.mean())


def _slope_label(name, p, y) -> str:
    """``"K ~ p^0.52 (fit)"``, or why there is no slope (never ``p^nan``); non-positive values are not on a log axis."""
    b = loglog_slope(p, y)
    bad = int(np.sum(~(np.isfinite(y) & (y > 0))))
    off = f"; {bad} value(s) <= 0 not shown" if bad else ""
    if not np.isfinite(b):
        return f"{name} (no slope: needs two pressures with {name} > 0{off})"
    return f"{name} ~ p^{b:.2f} (fit{off})"


def distributions_figure(samples, bins: int = 40):
    """Histograms of P(α) and P(u⊥ / <|u⊥|>) side by side, one curve per sample; returns the figure.

    u⊥ is shown over its mean absolute value (``<|u⊥|>``, 1 if that is 0), so the right panel is
    dimensionless. Both panels carry the legend; the figure has a constrained layout (nothing
    clipped when saved).

    Parameters
    ----------
    samples : iterable of (str, array, array)
        ``(label, alpha, u_perp)`` per curve: the legend's label, the angles
        ``α = atan2(|u⊥|, u∥)`` of its contacts in ``[0, π]`` (rad; P(α) is a density per
        radian) and their perpendicular relative displacements u⊥ (length; any unit, as only
        ``u⊥ / <|u⊥|>`` is drawn), each of shape (C,).
    bins : int
        Number of histogram bins of each curve (over ``[0, π]`` for α, over the sample's range
        for u⊥).

    Returns
    -------
    matplotlib.figure.Figure
        The figure, two panels side by side.
    """
    fig, axes = _subplots(1, 2, figsize=(11, 4.4))
    for label, alpha, u_perp in samples:
        up = np.asarray(u_perp, float)
        axes[0].hist(np.asarray(alpha, float), bins=bins, range=(0, np.pi), density=True, histtype="step", label=label)
        axes[1].hist(up / (np.abs(up).mean() or 1), bins=bins, density=True, histtype="step", label=label)
    axes[0].set_xticks(*_PI_TICKS)
    axes[0].set_xlabel("α = atan2(|u⊥|, u∥)  [rad]")
    axes[0].set_ylabel("P(α)  [1/rad]")
    axes[1].set_xlabel("u⊥ / <|u⊥|>  (dimensionless)")
    axes[1].set_ylabel("P(u⊥ / <|u⊥|>)")
    for ax in axes:
        ax.legend(fontsize=7, loc="upper left")
    return fig


def rings_figure(curves):
    """h(r) on log axes, one curve per ``(label, r, h, delta_z)``; returns the figure.

    Parameters
    ----------
    curves : iterable of (str, array, array, float)
        ``(label, r, h, delta_z)`` per curve: the legend's label; ``r`` (B,), the ring centres in
        mean diameters ``<d>``; ``h`` (B,), the RMS fluctuation of the radial contact-force
        change ``df_r`` in each ring (force; :attr:`granresp.response.rings.RingStats.h`);
        ``delta_z``, the excess coordination (dimensionless), stated in the label.

    Returns
    -------
    matplotlib.figure.Figure
        The figure, one panel.
    """
    fig, ax = _subplots(figsize=(5, 4))
    for label, r, h, delta_z in curves:
        ax.loglog(r, h, "o-", label=f"h(r) {label} (Δz={delta_z:.3f})")
    ax.set_xlabel("r  [<d>]")
    ax.set_ylabel("h(r)")
    ax.legend(fontsize=7)
    return fig

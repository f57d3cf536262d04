"""The scene report's figures from plain arrays (granresp.plot.scene_figures): no scene, plan or cache.

Tested by their content, as the validation figures are (tests/validate/test_studies.py): axis
labels and units, legend entries, the fit lines the legends announce, the marker of a packing
unstable to shear, and that nothing is clipped once the figure is drawn with its layout.
"""

import io
from types import SimpleNamespace

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.colors import same_color
from matplotlib.figure import Figure

import granresp.workflow.figures as WF
from granresp.plot import distributions_figure, moduli_figure, rings_figure
from granresp.plot.scene_figures import UNSTABLE

P4 = np.array([1e-4, 1e-3, 1e-2, 1e-1])


def _legend(fig):
    return [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]


def _legend_of(ax):
    return [t.get_text() for t in ax.get_legend().get_texts()]


def _clipped(fig, dpi=150) -> list:
    """What lies outside the figure once it is saved (as :func:`granresp.plot.save_figure` saves it).

    The figure is saved first (its layout engine runs then), then drawn on an Agg canvas to measure
    each axes' labels, title, tick labels and legend, and the tight box of everything drawn.
    """
    fig.savefig(io.BytesIO(), format="png", dpi=dpi)
    canvas = FigureCanvasAgg(fig)
    canvas.draw()
    r = canvas.get_renderer()
    W, H = fig.bbox.width, fig.bbox.height
    out = []
    inside = lambda bb: bb.x0 >= -0.5 and bb.y0 >= -0.5 and bb.x1 <= W + 0.5 and bb.y1 <= H + 0.5
    for k, ax in enumerate(fig.axes):
        parts = [("x label", ax.xaxis.label), ("y label", ax.yaxis.label), ("title", ax.title)]
        parts += [("legend", ax.get_legend())] if ax.get_legend() else []
        for xy, axis, lim in ((0, ax.xaxis, ax.get_xlim()), (1, ax.yaxis, ax.get_ylim())):
            lo, hi = min(lim), max(lim)  # the tick labels drawn: those inside the view
            ticks = axis.get_majorticklabels() + axis.get_minorticklabels()
            parts += [(f"tick {t.get_text()!r}", t) for t in ticks if t.get_text() and lo <= t.get_position()[xy] <= hi]
        for name, artist in parts:
            if artist.get_visible() and not (hasattr(artist, "get_text") and not artist.get_text()):
                if not inside(artist.get_window_extent(r)):
                    out.append(f"axes {k}: {name} outside the figure")
    tight = fig.get_tightbbox(r)  # inches
    if tight.x0 < -0.01 or tight.y0 < -0.01 or tight.x1 > fig.get_figwidth() + 0.01:
        out.append(f"the figure's content {tight} exceeds the figure")
    if tight.y1 > fig.get_figheight() + 0.01:
        out.append(f"the figure's content {tight} exceeds the figure")
    return out


def _fit_lines(ax):
    return [line for line in ax.get_lines() if line.get_gid() == "fit"]


def _unstable_lines(ax):
    return [line for line in ax.get_lines() if line.get_gid() == "unstable"]


def _slope(line):
    x, y = np.log(line.get_xdata()), np.log(line.get_ydata())
    return (y[-1] - y[0]) / (x[-1] - x[0])


def test_moduli_figure_labels_each_series_with_its_slope_or_why_not():
    p = np.array([1e-3, 1e-2, 1e-1])
    fig = moduli_figure(p, 2 * p**0.5, K=3 * p ** (1 / 3), G=np.array([-1.0, 0.0, 0.1]), unit="E* <R>")
    assert isinstance(fig, Figure)
    labels = _legend(fig)
    assert labels[0] == "Δz ~ p^0.50 (fit)" and labels[1] == "K ~ p^0.33 (fit)"
    assert labels[2] == "G (no slope: needs two pressures with G > 0; 2 value(s) <= 0 not shown)"
    assert _legend(moduli_figure(p, p)) == ["Δz ~ p^1.00 (fit)"]  # without moduli: Δz only
    assert len(moduli_figure(p, p).axes) == 1


def test_moduli_figure_puts_the_dimensionless_dz_apart_from_the_moduli_in_the_laws_unit():
    fig = moduli_figure(P4, 2 * P4**0.5, K=3 * P4 ** (1 / 3), G=P4 ** (2 / 3), unit="E* <R>")
    dz, mod = fig.axes
    assert dz.get_ylabel() == "Δz = z − 4  (dimensionless)" and "[" not in dz.get_ylabel()
    assert mod.get_ylabel() == "K, G  [E* <R>]  (energy convention)" and "Δz" not in mod.get_ylabel()
    assert dz.get_xlabel() == mod.get_xlabel() == "p  [E* <R>]"
    assert dz.get_xscale() == dz.get_yscale() == mod.get_xscale() == mod.get_yscale() == "log"
    assert _legend_of(dz) == ["Δz ~ p^0.50 (fit)"] and _legend_of(mod) == ["K ~ p^0.33 (fit)", "G ~ p^0.67 (fit)"]


def test_every_fit_in_a_legend_is_drawn_with_the_slope_it_names():
    fig = moduli_figure(P4, 2 * P4**0.5, K=3 * P4 ** (1 / 3), G=np.array([-1.0, 0.0, 0.0, 0.2]), unit="E* <R>")
    dz, mod = fig.axes
    for ax in fig.axes:
        fits = _fit_lines(ax)
        assert len(fits) == sum("(fit" in t for t in _legend_of(ax))  # one dashed line per "(fit)"
        assert all(line.get_linestyle() == "--" for line in fits)
    (line,) = _fit_lines(dz)
    assert np.isclose(_slope(line), 0.5) and same_color(line.get_color(), "C0")
    (line,) = _fit_lines(mod)  # K only: G has no slope, so no line and no "(fit)"
    assert np.isclose(_slope(line), 1 / 3) and same_color(line.get_color(), "C1")
    assert line.get_xdata().min() == P4.min() and line.get_xdata().max() == P4.max()
    assert not any("(fit" in t for t in _legend_of(mod) if t.startswith("G"))


def test_a_packing_unstable_to_shear_is_drawn_apart_with_its_own_legend_entry_and_left_out_of_the_fits():
    p = np.repeat(P4, 2)
    stable = np.ones(8, bool)
    stable[-1] = False  # one realisation at p = 1e-1
    G = P4.repeat(2) ** (2 / 3)
    G[-1] = 1e-3  # far off the law: the fit would see it
    fig = moduli_figure(p, 2 * p**0.5, K=3 * p ** (1 / 3), G=G, unit="E* <R>", stable=stable)
    dz, mod = fig.axes
    assert _legend_of(dz) == ["Δz ~ p^0.50 (fit)", "Δz, unstable to shear (not fitted)"]
    assert _legend_of(mod) == [
        "K ~ p^0.33 (fit)",
        "K, unstable to shear (not fitted)",
        "G ~ p^0.67 (fit)",  # the unstable packing's G = 1e-3 would pull this down
        "G, unstable to shear (not fitted)",
    ]
    assert np.isclose(_slope(_fit_lines(mod)[1]), 2 / 3)
    for ax, shapes in ((dz, ["o"]), (mod, ["s", "D"])):
        un = _unstable_lines(ax)
        assert [line.get_marker() for line in un] == shapes  # each series' shape ...
        for line in un:  # ... open, red and larger, over the stable ones, only at the unstable packing
            assert line.get_markerfacecolor() == "none" and same_color(line.get_markeredgecolor(), UNSTABLE)
            assert line.get_linestyle() == "None" and list(line.get_xdata()) == [1e-1]
        stable_pts = [line for line in ax.get_lines() if line.get_gid() is None]
        assert all(len(line.get_xdata()) == 7 and line.get_markerfacecolor() != "none" for line in stable_pts)
        assert min(line.get_markersize() for line in un) > max(line.get_markersize() for line in stable_pts)
    assert list(_unstable_lines(mod)[1].get_ydata()) == [1e-3]
    # all stable: no such entry
    fig = moduli_figure(p, 2 * p**0.5, K=3 * p ** (1 / 3), G=G, unit="E* <R>", stable=np.ones(8, bool))
    assert not any("unstable" in t for t in _legend(fig)) and not any(_unstable_lines(ax) for ax in fig.axes)


def test_the_scene_figure_passes_the_moduli_stages_stability_to_the_figure(tmp_path, monkeypatch):
    figs = []
    monkeypatch.setattr(WF, "save_figure", lambda fig, path: figs.append(fig) or [path])
    units = [SimpleNamespace(label=f"u{k}") for k in range(4)]
    contacts = {f"u{k}/contacts": {"reduced_pressure": P4[k], "delta_z": P4[k] ** 0.5} for k in range(4)}
    moduli = {
        f"u{k}/moduli": {"reduced": {"K": P4[k] ** 0.4, "G": P4[k] ** 0.7}, "stable_to_shear": k != 2} for k in range(4)
    }
    stages = {**contacts, **moduli}
    P = SimpleNamespace(units=units, stages=stages, scene=SimpleNamespace(packings={"law": "hertz", "files": None}))
    ev = SimpleNamespace(P=P, get=stages.__getitem__, out=tmp_path)
    WF.plot_moduli(ev, SimpleNamespace(params={"figure": "plot:moduli"}))
    (fig,) = figs
    dz, mod = fig.axes
    assert [list(line.get_xdata()) for line in _unstable_lines(mod)] == [[1e-2], [1e-2]]
    assert "K, unstable to shear (not fitted)" in _legend_of(mod) and mod.get_ylabel().startswith("K, G  [E* <R>]")


def test_distributions_figure_labels_both_panels_with_units_and_legends():
    rng = np.random.default_rng(0)
    samples = [(f"shear p={p}", rng.uniform(0, np.pi, 50), rng.normal(size=50)) for p in (1, 2)]
    fig = distributions_figure(samples)
    left, right = fig.axes
    assert left.get_ylabel().startswith("P(α)") and left.get_xlabel() == "α = atan2(|u⊥|, u∥)  [rad]"
    assert right.get_ylabel() == "P(u⊥ / <|u⊥|>)" and right.get_xlabel() == "u⊥ / <|u⊥|>  (dimensionless)"
    assert _legend_of(left) == _legend_of(right) == ["shear p=1", "shear p=2"]
    assert [t.get_text() for t in left.get_xticklabels()] == ["0", "π/4", "π/2", "3π/4", "π"]
    assert np.isclose(left.get_xticks()[-1], np.pi)


def test_rings_figure_draws_one_curve_per_sample():
    r = np.array([1.0, 2.0, 4.0])
    fig = rings_figure([("p=1e-02", r, 1 / r, 0.1234)])
    assert _legend(fig) == ["h(r) p=1e-02 (Δz=0.123)"] and fig.axes[0].get_xlabel() == "r  [<d>]"


def test_nothing_in_the_scene_figures_is_clipped():
    rng = np.random.default_rng(1)
    p = np.repeat(P4, 2)
    samples = [(f"{ld} p={q:.0e}", rng.uniform(0, np.pi, 200), rng.normal(size=200)) for ld in "ab" for q in P4]
    r = np.array([1.0, 2.0, 4.0, 8.0])
    figs = {
        "moduli": moduli_figure(p, p**0.33, K=p**0.4, G=p**0.7, unit="E* <R>", stable=np.arange(8) != 7),
        "moduli, Δz only": moduli_figure(p, p**0.33, unit="eps / <d>^2"),
        "distributions": distributions_figure(samples),
        "rings": rings_figure([("p=1e-02", r, 1 / r, 0.1), ("p=1e-03", r, 2 / r, 0.05)]),
    }
    for name, fig in figs.items():
        assert _clipped(fig) == [], name


def test_the_clipping_check_fails_on_the_old_moduli_figure():
    """The control: the demo's old moduli figure (no layout engine, 5 x 4 in) lost its x label."""
    fig = Figure(figsize=(5, 4))
    ax = fig.subplots()
    ax.loglog(P4, P4**0.33, "o", label="Δz ~ p^0.33 (fit)")
    ax.set_xlabel("p  [E* <R>]")
    ax.set_ylabel("Δz;  K, G  [E* <R>]")
    ax.legend()
    assert "axes 0: x label outside the figure" in _clipped(fig)

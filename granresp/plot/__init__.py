"""Figures: force networks, ring scaling and discrete-vs-continuum maps.

Functions take an ``ax`` or return a :class:`matplotlib.figure.Figure` made
without pyplot, so the library never chooses a backend.
"""

from .figures import (
    draw_force_network,
    fit_comparison_figure,
    force_network_figure,
    ring_scaling_figure,
    save_figure,
    save_fit_vtu,
    subplots,
)

__all__ = [
    "subplots",
    "draw_force_network",
    "force_network_figure",
    "ring_scaling_figure",
    "save_figure",
    "fit_comparison_figure",
    "save_fit_vtu",
]

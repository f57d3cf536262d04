"""Figures: force networks, ring scaling and discrete-vs-continuum maps.

Functions take an ``ax`` or return a :class:`matplotlib.figure.Figure` made
without pyplot, so the library never chooses a backend.
"""

from . import figures
from .figures import *  # noqa: F403

__all__ = [*figures.__all__]

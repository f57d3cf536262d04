"""A LAMMPS dump of a packing and its linear response, for OVITO and LAMMPS: :func:`write_lammps_dump`.

The dump is LAMMPS's documented text layout (:func:`granresp.io.lammps.format_lammps_dump`):
``ITEM: UNITS`` carrying the contact law (``granresp law=... alpha=... epsilon=...``),
``ITEM: ATOMS id type x y z radius ix iy iz xu yu`` and, with a response, ``ux uy dfx dfy`` — the
displacement ``u`` of each particle (length) and the change of the net contact force on it
(force), both in the packing's own units. :func:`granresp.io.lammps.read_lammps` reads the
packing back, law included, :func:`granresp.io.lammps.read_lammps_columns` the columns.

This module registers the format ``lammps-dump`` (suffixes ``.dump``, ``.lammpstrj``;
:mod:`granresp.core.formats`): :meth:`granresp.Packing.save` writes such a name as a dump
without a response, :meth:`granresp.Packing.load` reads it with :func:`granresp.io.lammps.read_lammps`.

The response is duck-typed: io sits below :mod:`granresp.response` in the layers and does not
import it. Any object with the attributes :func:`net_force_change` and :func:`write_lammps_dump`
read (``u``, ``df``, ``u_perp``, ``prestress``, ``contacts``) will do; a
:class:`granresp.Response` has them.
"""

from __future__ import annotations

import numpy as np

from ..core.files import atomic_write_text
from ..core.formats import register_format
from .lammps import LAMMPS_DUMP_SUFFIXES, format_lammps_dump, read_lammps

__all__ = ["write_lammps_dump", "net_force_change"]


def net_force_change(response, n: int) -> np.ndarray:
    """Change of the net contact force on each particle in a linear response, (N, 2) (force).

    Parameters
    ----------
    response : Response
        Read for its attributes only (duck-typed; module docstring): ``contacts`` (``i``, ``j``,
        unit normal ``n`` from i to j, distance ``r``, force ``f``), ``df`` and ``u_perp`` per
        contact and ``prestress`` (as :class:`granresp.response.quasistatic.Response`).
    n : int
        Number of particles N.

    Returns
    -------
    (N, 2) float
        ``sum`` over the contacts of particle ``i`` of the change of the force on ``i`` from
        ``j``, whose static value is ``-f n``: ``-(df n + f dn)`` with ``dn = (u_perp / r) t``
        (``t`` = ``n`` rotated by +90 degrees) the rotation of the normal. The rotation term is
        the prestress term of the dynamical matrix; it is dropped for a response computed with
        ``prestress=False``, so that in either case the result is ``-H u`` of the response's own
        dynamical matrix: it balances the external load on every free particle (for a periodic
        point force ``F`` on grain ``p``: ``-F + F / N_free`` on ``p``, ``F / N_free`` on the
        other non-rattlers; zero for a global strain) and, as the contact forces are pairwise,
        sums to zero over all particles.

    Notes
    -----
    Vectorised: one :func:`numpy.bincount` per component over ``i`` and ``j``.
    """
    c = response.contacts
    df = np.asarray(response.df, float)
    if len(c) and (max(c.i.max(), c.j.max()) >= n or df.shape != (len(c),)):
        raise ValueError(
            f"the response's contacts do not belong to a packing of {n} particles "
            f"(largest index {max(c.i.max(), c.j.max())}, {df.shape[0]} df for {len(c)} contacts)"
        )
    on_i = -df[:, None] * c.n  # change of the force on i from j
    if response.prestress:
        t = np.column_stack([-c.n[:, 1], c.n[:, 0]])
        on_i = on_i - (c.f * np.asarray(response.u_perp, float) / c.r)[:, None] * t
    return np.column_stack(
        [np.bincount(c.i, on_i[:, a], minlength=n) - np.bincount(c.j, on_i[:, a], minlength=n) for a in (0, 1)]
    )


def write_lammps_dump(path, packing, response=None, timestep: int = 0) -> None:
    """Write a LAMMPS text dump of ``packing`` and, optionally, its linear response, atomically.

    Parameters
    ----------
    path : str or path-like
        The file (written as given; ``.dump`` or ``.lammpstrj`` make :meth:`granresp.Packing.load`
        read it back).
    packing : Packing
        Its cell must be in LAMMPS's restricted triclinic form, first lattice vector along +x
        (:func:`granresp.io.lammps.lammps_box`); every packing of :func:`granresp.jam` is.
    response : Response, optional
        A response of ``packing`` (:func:`granresp.respond`; duck-typed: its ``u`` and the
        attributes :func:`net_force_change` reads); adds the columns ``ux uy`` (its
        ``u``, length) and ``dfx dfy`` (:func:`net_force_change`, force).
    timestep : int
        The ``ITEM: TIMESTEP`` value (>= 0).

    Raises
    ------
    ValueError
        For a cell LAMMPS cannot describe, a response of another packing (shape of ``u``), a
        non-finite response, or a bad ``timestep``.

    Notes
    -----
    The contact law and its parameters go in ``ITEM: UNITS`` (LAMMPS's ``read_dump`` skips
    it), so :meth:`granresp.Packing.load` needs no ``law=``. Columns ``id type x y z radius
    ix iy iz xu yu [ux uy dfx dfy]`` (``x y`` wrapped into the box with their image flags,
    ``xu yu`` the centres as stored), ids ``1..N`` in particle order, type 1, ``z = 0``,
    numbers with 17 significant digits (``%.17g``: the float64 values exactly); box
    ``ITEM: BOX BOUNDS pp pp pp`` for a rectangular cell, ``ITEM: BOX BOUNDS xy xz yz pp pp pp``
    with LAMMPS's bounds for a tilted one. Lengths and forces are in the packing's own units.
    The file is written to a temporary file and renamed into place
    (:func:`granresp.core.files.atomic_write_text`).
    """
    columns = None
    if response is not None:
        u = np.asarray(response.u, float)
        if u.shape != (packing.n, 2):
            raise ValueError(
                f"the response's u has shape {u.shape}, but the packing has {packing.n} particles: "
                "it is the response of another packing"
            )
        df = net_force_change(response, packing.n)
        columns = {"ux": u[:, 0], "uy": u[:, 1], "dfx": df[:, 0], "dfy": df[:, 1]}
    atomic_write_text(path, format_lammps_dump(packing, columns, timestep=timestep))


register_format(
    "lammps-dump",
    LAMMPS_DUMP_SUFFIXES,
    read_lammps,
    write_lammps_dump,
    summary="LAMMPS text dump (dump atom/custom; the last frame unless read_lammps(frame=) is called)",
)

"""A periodic sinusoidal body force of one wavevector (Baumgarten, Vågberg & Tighe, PRL 118, 098001 (2017)).

Baumgarten, Vågberg and Tighe measure the wavelength-dependent elasticity of
jammed soft spheres by forcing them sinusoidally and reading off the amplitude
of the displacement at the forcing's wavevector. This load is that forcing:
on every non-rattler ``i``

    f_i = A e cos(q . x_i - phi) - <A e cos(q . x_j - phi)>_j

(force units; rattlers get nothing), with ``A`` the amplitude, ``phi`` the
phase and the mean over the free grains subtracted so that the net force is
exactly zero (it is of order ``A sqrt(N)`` on a disordered packing; the
periodic system has no solution with one). The continuum twin is a periodic
cell under the body force density ``b(x) = A n e cos(q . x - phi)``, ``n =
N_free / area`` the number density of the non-rattlers.

Wavevector. ``q = (n, m)`` are two integers, the components of the wavevector
in the reciprocal basis of the cell: ``q = 2 pi B (n, m)`` with ``B =
inv(cell).T`` (columns ``b_1, b_2``, ``a_i . b_j = delta_ij`` for the cell's
lattice vectors ``a_1, a_2``, the columns of ``Packing.cell``), so that the
force is periodic on the cell. For a rectangular cell ``q = 2 pi (n / Lx, m /
Ly)``. ``(0, 0)`` (a uniform force, balanced to nothing) is refused.

Polarisation. ``e = q_hat`` (``"longitudinal"``: compression waves) or ``e =
z x q_hat = (-q_y, q_x) / |q|`` (``"transverse"``: shear waves).

Only the periodic cell makes sense for a wave of the cell's own periodicity:
a clamped boundary is refused. The response is linear in ``A``. The
compliance and the wavelength-dependent moduli ``M(q)`` of many wavevectors at
once (both phases, one factorisation) are :func:`granresp.response.compliance.wave_compliance`.
"""

from __future__ import annotations

import numbers
from dataclasses import InitVar, dataclass, field

import numpy as np

from ...core import checks
from ..boundary import Boundary, Periodic, as_boundary
from .base import Load, Site, local_response

__all__ = ["WaveForce", "POLARISATIONS", "wavevectors", "polarisation_vectors", "wave_pattern"]

#: the polarisations of a wave force: ``e = z x q_hat`` (transverse) or ``e = q_hat`` (longitudinal)
POLARISATIONS = ("transverse", "longitudinal")

#: a balanced forcing whose norm falls below this fraction of the unbalanced one is "uniform on the grains"
#: (q is a reciprocal-lattice vector of the grains' own lattice, e.g. of a crystal): it is refused
_UNIFORM = 1e-8


def as_wave_index(q) -> tuple[int, int]:
    """``q`` as a pair of Python ints ``(n, m)``, not both zero.

    Integral types and integral floats (``1.0``, as a TOML array of numbers gives) are accepted;
    ``1.5``, booleans and strings are refused.

    Raises
    ------
    ValueError
        Not a pair of integers, or ``(0, 0)``.
    """
    try:
        items = list(q)
    except TypeError:
        items = None
    out = []
    for v in items or ():
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, (numbers.Real, np.integer, np.floating)):
            break
        if isinstance(v, (numbers.Integral, np.integer)):
            out.append(int(v))
        elif np.isfinite(v) and float(v).is_integer():
            out.append(int(v))
        else:
            break
    if items is None or len(items) != 2 or len(out) != 2:
        raise ValueError(
            f"q must be a pair of integers (n, m): the wavevector 2 pi B (n, m) in the reciprocal basis "
            f"B = inv(cell).T of the cell, got {q!r}"
        )
    if out == [0, 0]:
        raise ValueError("q = (0, 0) is a uniform force, which the periodic cell balances to nothing: give n or m != 0")
    return out[0], out[1]


def wavevectors(packing, index) -> np.ndarray:
    """The wavevectors ``q = 2 pi B (n, m)`` (k, 2), internal inverse length, of the integer pairs ``index`` (k, 2).

    ``B = inv(cell).T``: the reciprocal basis of the cell (module docstring).
    """
    index = np.asarray(index, float).reshape(-1, 2)
    B = np.linalg.inv(np.asarray(packing.cell, float)).T
    return 2.0 * np.pi * index @ B.T


def polarisation_vectors(q, polarisation: str) -> np.ndarray:
    """The unit polarisations ``e`` (k, 2) of wavevectors ``q`` (k, 2): ``q_hat`` or ``z x q_hat``."""
    if polarisation not in POLARISATIONS:
        raise ValueError(f"polarisation must be one of {', '.join(map(repr, POLARISATIONS))}, got {polarisation!r}")
    qh = np.asarray(q, float) / np.linalg.norm(q, axis=-1, keepdims=True)
    return qh if polarisation == "longitudinal" else np.stack([-qh[..., 1], qh[..., 0]], axis=-1)


def wave_pattern(packing, free, q, phase=0.0):
    """``cos(q . x_i - phase)`` and ``sin(q . x_i - phase)`` on the free grains, each (n_free, k).

    Parameters
    ----------
    packing : Packing
    free : (N,) bool
        The grains forced (the non-rattlers).
    q : (k, 2)
        Wavevectors (internal inverse length).
    phase : float
        ``phi`` (radians).
    """
    arg = packing.positions[free] @ np.asarray(q, float).reshape(-1, 2).T - phase
    return np.cos(arg), np.sin(arg)


def balanced(f: np.ndarray) -> np.ndarray:
    """``f`` (n_free, 2, ...) less its mean over the grains (axis 0): zero net force."""
    return f - f.mean(axis=0, keepdims=True)


def check_not_uniform(balanced_norm, unbalanced_norm, index) -> None:
    """Refuse a wave whose balanced forcing vanishes: ``q`` is a reciprocal vector of the grains' lattice.

    Norms are per wavevector (k,); ``index`` (k, 2) names them.
    """
    bad = np.flatnonzero(np.asarray(balanced_norm) <= _UNIFORM * np.asarray(unbalanced_norm))
    if len(bad):
        n, m = (int(v) for v in np.asarray(index).reshape(-1, 2)[bad[0]])
        raise ValueError(
            f"q = ({n}, {m}) takes the same value of the wave on every grain (a reciprocal-lattice vector of "
            "the grains' own lattice, e.g. of a crystal): once balanced the force vanishes; give another q"
        )


#: the scene's range checks of ``q`` (a TOML array of two numbers) and ``polarisation``
Q_RANGE = (
    lambda v: all(float(x).is_integer() for x in v) and any(x != 0 for x in v),
    "two integers [n, m], not both 0 (the wavevector 2 pi B (n, m), B = inv(cell).T)",
)
POL_RANGE = (lambda v: v in POLARISATIONS, " or ".join(map(repr, POLARISATIONS)))


def _refuse_clamped(value) -> None:
    if value is not None and as_boundary(value).held:
        raise ValueError(
            f"a wave force needs the periodic cell (its wave has the cell's periodicity): "
            f"boundary={as_boundary(value).name!r} is refused; leave boundary out (or give {Periodic.name!r})"
        )


@dataclass(frozen=True)
class WaveForce(Load, kind="wave_force"):
    """A sinusoidal body force ``f_i = A e cos(q·x_i - phi)`` (balanced) on every non-rattler.

    Parameters
    ----------
    q : (int, int)
        ``(n, m)``: the wavevector ``2 pi B (n, m)`` in the reciprocal basis ``B = inv(cell).T``
        of the cell (``2 pi (n / Lx, m / Ly)`` for a rectangular cell); not ``(0, 0)``. Default ``(1, 0)``.
    polarisation : {"transverse", "longitudinal"}
        ``e = z x q_hat`` (shear wave, the default) or ``e = q_hat`` (compression wave).
    amplitude : float
        ``A`` (force units): the force's amplitude on one grain. The body-force density of the
        continuum twin is ``A N_free / area``.
    phase : float
        ``phi`` (radians): ``pi / 2`` gives the ``sin`` forcing.
    boundary : Boundary or str, optional
        Only for the refusal: a wave force always acts in the periodic cell; ``"periodic"`` /
        :class:`~granresp.response.boundary.Periodic` are accepted (and change nothing), a clamped
        boundary is refused with a ``ValueError``. Not a field (nor a scene key: a scene's wave force
        takes no ``boundary``, and ``[physics] boundary`` does not apply to it).

    Notes
    -----
    The mean of ``A e cos(q . x_i - phi)`` over the free grains is subtracted from every one of
    them (module docstring), so the net force is zero. A ``q`` that gives every grain the same
    phase (a reciprocal vector of a crystal's lattice) is refused when the load is applied.
    """

    q: tuple = field(default=(1, 0), metadata={"scene": "vec2", "range": Q_RANGE})
    polarisation: str = field(default="transverse", metadata={"choices": lambda: POLARISATIONS, "range": POL_RANGE})
    amplitude: float = 1.0
    phase: float = 0.0
    boundary: InitVar[Boundary | str | None] = None

    def __post_init__(self, boundary):
        _refuse_clamped(boundary)
        object.__setattr__(self, "q", as_wave_index(self.q))
        if not isinstance(self.polarisation, str) or self.polarisation not in POLARISATIONS:
            raise ValueError(
                f"polarisation must be one of {', '.join(map(repr, POLARISATIONS))}, got {self.polarisation!r}"
            )
        object.__setattr__(self, "amplitude", checks.real("amplitude", self.amplitude))
        object.__setattr__(self, "phase", checks.real("phase", self.phase))

    def wavevector(self, packing) -> np.ndarray:
        """``q`` (2,), internal inverse length, on ``packing``'s cell.

        Parameters
        ----------
        packing : Packing
            The packing loaded (its cell).

        Returns
        -------
        (2,) float
            The wavevector.
        """
        return wavevectors(packing, [self.q])[0]

    def direction(self, packing) -> np.ndarray:
        """The unit polarisation ``e`` (2,).

        Parameters
        ----------
        packing : Packing
            The packing loaded (its cell sets ``q``).

        Returns
        -------
        (2,) float
            ``q_hat`` (longitudinal) or ``z x q_hat`` (transverse).
        """
        return polarisation_vectors(self.wavevector(packing)[None], self.polarisation)[0]

    def forces(self, packing) -> np.ndarray:
        """The applied forces (N, 2), force units: balanced over the non-rattlers, zero on rattlers.

        Parameters
        ----------
        packing : Packing
            The packing loaded.

        Returns
        -------
        (N, 2) float
            Forces (force).

        Raises
        ------
        ValueError
            The wave takes the same value on every grain (nothing is left once balanced).
        """
        free = ~np.asarray(packing.rattlers)
        q = self.wavevector(packing)[None]
        c, _ = wave_pattern(packing, free, q, self.phase)
        unit = c[:, 0, None] * self.direction(packing)[None, :]
        f = balanced(unit)
        check_not_uniform([np.linalg.norm(f)], [np.linalg.norm(unit)], [self.q])
        out = np.zeros((packing.n, 2))
        out[free] = self.amplitude * f
        return out

    def resolve(self, packing) -> Site:
        """Nothing held (the periodic cell); the wave is checked against the packing's grains.

        Parameters
        ----------
        packing : Packing
            The packing loaded.

        Returns
        -------
        Site
            An empty site (nothing held).
        """
        checks.packing(packing)
        self.forces(packing)
        return Site()

    def right_hand_side(self, packing, system, site, prestress):
        return self.forces(packing)[system.free].ravel()

    def response(self, packing, system, site, solution, info, prestress):
        return local_response(self, packing, system, solution, info, prestress)

"""Coarse-graining of contact forces and displacements into continuum fields.

Goldhirsch & Goldenberg, Eur. Phys. J. E 9, 245 (2002) — the method of
MercuryDPM's MercuryCG. With a kernel ``phi`` of width ``w`` (see
:mod:`granresp.coarse.kernels`) and, per contact ``c = (i, j)``, the branch
vector ``d = x_j - x_i`` (minimum image, from i to j), ``r = |d|``, ``n = d/r``
and repulsive force magnitude ``f > 0``:

* static contact stress (energy convention, negative in compression, as the
  virial stress of :mod:`granresp.conventions`; force/length)::

      sigma(x) = - sum_c f r n⊗n  ∫_0^1 phi(x - x_i - s d) ds

  (``= -Σ f_ij ⊗ r_ij ∫ φ(x - x_i + s r_ij) ds`` with ``f_ij = -f n`` the force
  on i from j and ``r_ij = x_i - x_j = -d``). Because ``phi`` integrates to
  one exactly and periodic images are summed, ``∫_cell sigma = A * packing.stress``.
* response stress change to linear order in the displacements ``u``::

      dsigma(x) = - sum_c [ df r n⊗n + f (dd⊗n + n⊗dd - (n·dd) n⊗n) ] ∫_0^1 phi(...) ds

  with ``df`` the change of the force magnitude (> 0: more compressive) and
  ``dd = u_j - u_i`` the change of the branch vector (its second part is the
  rotation/stretch of ``f r n⊗n``: ``δ(f d⊗d/r)``). The *kernel-advection* term
  ``+Σ f r n⊗n ∫ ∇phi · (u_i + s dd) ds`` (the kernel's line moving with
  the grains; ``∇phi`` the gradient of ``phi`` at its argument) is **not**
  included: ``dsigma`` is the stress increment at a fixed material point of
  the reference configuration (Lagrangian), which is what the linear continuum
  ``C : eps`` it is compared with describes. In the continuum limit the
  advection term is ``-div(u ⊗ sigma_0) = -u · ∇sigma_0 - tr(eps) sigma_0``.
  Its first part is the grain-scale static stress pattern carried along by
  the displacement; it is not an elastic stress and near a point load (large
  ``u``) it would add noise of order ``|u| p / w``. Its second part is, for the
  mean prestress ``-p I``, the systematic ``p tr(eps) I`` that the fits of
  :mod:`granresp.fit` add to their continuum model (:mod:`granresp.fit.point`).
* displacement: kernel average of the non-rattlers' displacements with
  area weights ``V_i = pi R_i^2``. ``displacement="linear"`` (default) is the
  first-order (moving-least-squares) average: the value at ``x`` of the
  weighted least-squares linear fit ``a + B (x_i - x)`` to the ``u_i``, which
  reproduces any affine field ``u = E x + b`` *exactly* at every point where
  the weighting particles are not collinear (the bulk). ``"shepard"`` is the
  plain normalised average ``Σ V_i u_i phi / Σ V_i phi`` of Goldhirsch &
  Goldenberg, which reproduces translations exactly but an affine field only
  as ``E x̄(x) + b``, ``x̄`` the kernel-weighted centroid of the neighbours.
  Periodic images carry the same ``u_i`` (a periodic ``u``); an affine field
  applied to stored positions is therefore reproduced only at points farther
  than the kernel support from the cell faces. Where no particle carries
  weight the displacement is NaN.
* number density ``Σ_i phi(x - x_i)`` (1/length^2) and area fraction
  ``Σ_i pi R_i^2 phi(x - x_i)`` (all particles, rattlers included).

Line integral: composite Gauss–Legendre of order ``order`` on the part of the
segment inside the kernel's support, cut into ``nsub`` equal pieces, one number
for all contacts of a call: the chord of the longest contact (at most ``2 R``)
in pieces no longer than one width (so accuracy does not degrade for narrow
kernels). The Gaussian is
analytic on that chord; for Lucy the chord is also split at the point nearest
to ``x``, where its odd ``|x|^3`` term is not smooth. The default order 6 is
converged: raising it changes the stress negligibly for widths of 0.5-2 mean
diameters (tests/coarse/test_coarse.py::test_order_converges; measured:
validation/benchmarks/RESULTS.md,
section 'Coarse-graining: convergence in the Gauss–Legendre order'). Regular
grids find their (source, point) pairs by index arithmetic, explicit points
with a KD-tree.

Two implementations: :func:`coarse_grain` runs the numba kernels of
:mod:`granresp.coarse.compiled`, which evaluate these formulas pair by pair
without materialising the pairs; the numpy functions of this module
(``_contact_sums``, ``_particle_fields``, chosen by
``_coarse_grain(..., engine="numpy")``) are the reference, and
tests/coarse/test_coarse_compiled.py checks that the two agree to round-off.
(measured: validation/benchmarks/RESULTS.md, section 'Coarse-graining: compiled kernels')
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..core import checks
from ..core.reprs import one_line
from ..io.fields import fields_to_xarray, write_fields
from . import compiled
from .kernels import grid_pairs, make_kernel, periodic_pairs, wrap_into_cell

__all__ = ["Fields", "coarse_grain", "fields_around", "ensemble_average", "DEFAULT_ORDER"]

DEFAULT_ORDER = 6  # see the module docstring and tests/coarse/test_coarse.py::test_order_converges
_CHUNK = 1_000_000  # (contact, point) pairs evaluated at once: bounds the temporaries
#: largest number of (field point, source image) pairs accepted (~32 bytes each, held at once);
#: beyond it a kernel far wider than the cell or a huge grid would exhaust memory
MAX_PAIRS = 50_000_000


@dataclass(frozen=True, eq=False)
class Fields:
    """Coarse-grained fields at a set of points.

    Shapes: ``S = (M,)`` for explicit points, ``(ny, nx)`` for a grid.

    Attributes
    ----------
    points : S + (2,) float
        Field points (length); for :func:`fields_around`, offsets from ``origin``.
    stress : S + (2, 2) float
        Static contact stress (force/length, negative in compression).
    dstress : S + (2, 2) float or None
        Linear response stress change (same units/sign), if a response was given.
    displacement : S + (2,) float or None
        Coarse-grained displacement (length), if a response was given.
    density : S float
        Number density (1/length^2).
    area_fraction : S float
        Disk-area density (dimensionless).
    kernel, width, order : str, float, int
        Kernel name, width (length) and Gauss–Legendre order used.
    origin : (2,) float
        Added to ``points`` to get absolute positions (zeros unless aligned).
    dA : float or None
        Area per grid point (``A / (nx ny)``) for a grid, else None; then
        ``(field * dA).sum(axis=(0, 1))`` integrates over the cell.
    """

    points: np.ndarray
    stress: np.ndarray
    dstress: np.ndarray | None
    displacement: np.ndarray | None
    density: np.ndarray
    area_fraction: np.ndarray
    kernel: str
    width: float
    order: int
    origin: np.ndarray
    dA: float | None = None

    def __repr__(self) -> str:
        return one_line(
            "Fields",
            shape=tuple(self.points.shape[:-1]),
            kernel=self.kernel,
            width=float(self.width),
            response=self.dstress is not None,
        )

    @property
    def x(self) -> np.ndarray:
        return self.points[..., 0]

    @property
    def y(self) -> np.ndarray:
        return self.points[..., 1]

    @property
    def shape(self) -> tuple:
        return self.points.shape[:-1]

    def save(self, path, *, binary: bool = True):
        """Write the fields to ``path`` in the format its suffix names, atomically; returns the path.

        ``.vtk``: legacy VTK — STRUCTURED_POINTS for the grid of a rectangular cell,
        STRUCTURED_GRID (explicit points) for that of a sheared cell, an UNSTRUCTURED_GRID of
        vertices for explicit points; ``stress``/``dstress`` as 3 x 3 TENSORS, ``displacement`` as
        VECTORS (zeros in z), ``density``/``area_fraction`` as SCALARS. ``.vtu``: VTK XML
        unstructured grid (meshio). ``.nc``: netCDF of :meth:`to_xarray` (needs xarray).
        ``binary`` (default) or ASCII for the VTK formats. Points are written as absolute
        positions, ``points + origin``; values in the packing's internal units (this class's
        docstring). An existing file is replaced, as :meth:`granresp.Packing.save` does.
        Details: :mod:`granresp.io.fields`.

        Parameters
        ----------
        path : str or path-like
            The file; its suffix (``.vtk``, ``.vtu`` or ``.nc``, any case) picks the format.
        binary : bool
            Binary data (exact, compact; the default) or ASCII, for ``.vtk`` and ``.vtu``
            (netCDF is always binary).

        Returns
        -------
        pathlib.Path
            ``path`` as a :class:`~pathlib.Path`.

        Raises
        ------
        ValueError
            Another suffix (the message names the supported ones).
        """
        return write_fields(path, self, binary=binary)

    def to_xarray(self):
        """The fields as an :class:`xarray.Dataset` (xarray is optional: ``pip install 'granresp[io]'``).

        Coordinates ``x``, ``y`` (1D for the grid of a rectangular cell, dimensions ``("y", "x")``;
        2D on ``("iy", "ix")`` for a sheared cell's; on ``("point",)`` for explicit points), the
        fields as variables with ``units`` attributes, ``kernel``, ``width``, ``order`` as the
        Dataset's attributes: :func:`granresp.io.fields.fields_to_xarray`.

        Returns
        -------
        xarray.Dataset
            The fields, coordinates absolute positions ``points + origin``, values in the
            packing's internal units (this class's docstring).
        """
        return fields_to_xarray(self)


# ------------------------------------------------------------------ validation
def _check_points(points) -> np.ndarray:
    try:
        p = np.asarray(points, dtype=float)
    except (TypeError, ValueError):
        raise ValueError("points must be a numeric array of shape (M, 2)") from None
    if p.ndim != 2 or p.shape[1] != 2 or len(p) == 0:
        raise ValueError(f"points must have shape (M, 2) with M >= 1, got {p.shape}")
    if not np.all(np.isfinite(p)):
        raise ValueError("points contain NaN or inf")
    return p


def _grid_points(grid, cell):
    if np.isscalar(grid):
        grid = (grid, grid)
    try:
        nx, ny = (int(g) for g in grid)
    except (TypeError, ValueError):
        raise ValueError(f"grid must be an int or (nx, ny), got {grid!r}") from None
    if nx < 1 or ny < 1 or (nx, ny) != tuple(np.asarray(grid).ravel()):
        raise ValueError(f"grid must be positive integers (nx, ny), got {grid!r}")
    s1, s2 = np.meshgrid((np.arange(nx) + 0.5) / nx, (np.arange(ny) + 0.5) / ny)  # (ny, nx)
    pts = np.stack([s1, s2], axis=-1) @ cell.T
    return pts, (ny, nx)


def _check_response(response, packing):
    try:
        u = np.asarray(response.u, dtype=float)
        c = response.contacts
        df = np.asarray(response.df, dtype=float)
        du = np.asarray(response.du, dtype=float)
    except AttributeError as exc:
        raise ValueError(f"response must have .u, .contacts, .df and .du: {exc}") from None
    m = len(c.i)
    if u.shape != (packing.n, 2):
        raise ValueError(f"response.u must have shape ({packing.n}, 2), got {u.shape}")
    if df.shape != (m,) or du.shape != (m, 2):
        raise ValueError(f"response.df and .du must have shapes ({m},), ({m}, 2); got {df.shape}, {du.shape}")
    for name, a in (("u", u), ("df", df), ("du", du)):
        if not np.all(np.isfinite(a)):
            raise ValueError(f"response.{name} contains NaN or inf")
    return u, c, df, du


def _check_cost(kern, npts, packing, c):
    """Refuse a request whose (point, source) pairs would not fit in memory (see :data:`MAX_PAIRS`)."""
    r_src = kern.radius + (0.5 * float(c.r.max()) if len(c) else 0.0)
    est = npts * (len(c) * np.pi * r_src**2 + packing.n * np.pi * kern.radius**2) / packing.area
    if est > MAX_PAIRS:
        raise ValueError(
            f"width {kern.width:.4g} (kernel support radius {kern.radius:.4g}, cell area {packing.area:.4g}) with "
            f"{npts} field points needs ~{est:.2g} (point, source) pairs, above the limit {MAX_PAIRS:.0e} "
            f"(~{MAX_PAIRS * 32 / 1e9:.1f} GB): use a narrower kernel or fewer points (a kernel much wider "
            "than the cell only gives the cell average, packing.stress)"
        )


# ------------------------------------------------------------------ kernels on segments
def _nsub(kern, r):
    """Pieces per side of the composite rule: each no longer than one width for the longest contact."""
    return max(1, int(np.ceil(min(float(r.max()), 2.0 * kern.radius) / kern.width - 1e-9)))


def _nodes(order, nsub):
    """Composite Gauss–Legendre nodes on [0, 1] and their weights, both (nsub * order,)."""
    xi, wi = np.polynomial.legendre.leggauss(order)
    xs = ((np.arange(nsub)[:, None] + 0.5 * (xi[None, :] + 1.0)) / nsub).ravel()
    return xs, np.tile(wi, nsub) / (2.0 * nsub)


def _segment_weights(kern, delta, d, r, order, nsub=None):
    """``∫_0^1 phi(x - x_i - s d) ds`` for pairs, Gauss–Legendre on the clipped, split segment.

    ``delta`` (P, 2) is ``x - y_mid`` (``y_mid = x_i + d/2``), ``d`` (P, 2), ``r`` (P,);
    ``nsub`` pieces per side (default :func:`_nsub` of these pairs' ``r``). Returns (P,), 1/length^2.
    """
    t_half = 0.5 * r
    a = np.einsum("pa,pa->p", delta, d) / r  # along-line coordinate of x from the midpoint
    h2 = np.maximum(np.einsum("pa,pa->p", delta, delta) - a * a, 0.0)
    chord2 = kern.radius**2 - h2
    hit = chord2 > 0
    c = np.sqrt(np.where(hit, chord2, 0.0))
    t0 = np.maximum(-t_half, a - c)
    t1 = np.minimum(t_half, a + c)
    tm = np.clip(a, t0, t1)
    # composite rule: each side of the nearest point cut into nsub equal pieces no longer
    # than one width, so the error per piece is that of GL on <= 1 w of a Gaussian
    xs, ws = _nodes(order, _nsub(kern, r) if nsub is None else nsub)
    out = np.zeros(len(r))
    if kern.name == "gaussian":
        # analytic on the whole clipped chord: no split needed; exp(-rho^2/2w^2) factorises
        # into a per-pair exp(-h^2/2w^2) and per-node terms (the hot loop: few passes)
        k = -0.5 / kern.width**2
        length = np.maximum(t1 - t0, 0.0)
        v = (a - t0)[:, None] - length[:, None] * xs[None, :]  # a - t at the nodes
        v *= v
        v *= k
        np.exp(v, out=v)
        out = (kern.norm * length * np.exp(k * h2)) * (v @ ws)
        return np.where(hit, out / r, 0.0)
    for lo, hi in ((t0, tm), (tm, t1)):
        length = np.maximum(hi - lo, 0.0)
        t = lo[:, None] + length[:, None] * xs[None, :]  # (P, nsub * order)
        rho2 = h2[:, None] + (a[:, None] - t) ** 2
        # clip to the support radius: round-off at the clipped ends must not zero a node
        rho2 = np.minimum(rho2, kern.radius**2 * (1.0 - 1e-15))
        out += length * (kern.of_r2(rho2) @ ws)
    return np.where(hit, out / r, 0.0)


def _contact_sums(kern, pairs, npts, x_mid, d, r, values, order):
    """``Σ_c values_c ∫ phi`` at every point; ``values`` (C, K). Returns (Mpts, K)."""
    out = np.zeros((npts, values.shape[1]))
    if len(r) == 0:
        return out
    radius = kern.radius + 0.5 * r.max()
    nsub = _nsub(kern, r)  # one rule for all contacts: the sums do not depend on _CHUNK
    p, s, delta = pairs(x_mid, radius)
    for lo in range(0, len(p), _CHUNK):
        sl = slice(lo, lo + _CHUNK)
        ps, ss = p[sl], s[sl]
        g = _segment_weights(kern, delta[sl], d[ss], r[ss], order, nsub)
        for k in range(values.shape[1]):  # a few components, not a loop over contacts
            out[:, k] += np.bincount(ps, g * values[ss, k], npts)
    return out


def _stress_values(c):
    """Per contact ``-f r n⊗n`` flattened to (C, 4) (the integrand's weight)."""
    return -(c.f * c.r)[:, None] * np.einsum("ca,cb->cab", c.n, c.n).reshape(-1, 4)


def _dstress_values(c, df, du):
    """Per contact ``-[df r n⊗n + f (dd⊗n + n⊗dd - (n·dd) n⊗n)]`` flattened (C, 4)."""
    n = c.n
    nn = np.einsum("ca,cb->cab", n, n)
    un = np.einsum("ca,cb->cab", du, n)
    dpar = np.einsum("ca,ca->c", du, n)
    geo = c.f[:, None, None] * (un + un.transpose(0, 2, 1) - dpar[:, None, None] * nn)
    return -((df * c.r)[:, None, None] * nn + geo).reshape(-1, 4)


# ------------------------------------------------------------------ particle averages
def _particle_fields(kern, pairs, m, positions, radii, u, use, mode):
    """Density, area fraction and (if ``u``) the displacement field at the ``m`` points."""
    p, s, delta = pairs(positions, kern.radius)
    phi = kern(delta)
    vol = np.pi * radii**2
    density = np.bincount(p, phi, m)
    area = np.bincount(p, phi * vol[s], m)
    if u is None:
        return density, area, None
    keep = use[s]
    p, s, phi, dx = p[keep], s[keep], phi[keep], -delta[keep]  # dx = x_i(image) - x
    w = phi * vol[s]
    bc = lambda v: np.bincount(p, w * v, m)  # noqa: E731
    m0 = bc(1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        ubar = np.column_stack([bc(u[s, 0]), bc(u[s, 1])]) / m0[:, None]
        if mode == "shepard":
            return density, area, ubar
        xbar = np.column_stack([bc(dx[:, 0]), bc(dx[:, 1])]) / m0[:, None]
        cov = np.empty((m, 2, 2))
        cross = np.empty((m, 2, 2))
        for a in range(2):  # 2x2 components
            for b in range(2):
                cov[:, a, b] = bc(dx[:, a] * dx[:, b]) / m0 - xbar[:, a] * xbar[:, b]
                cross[:, a, b] = bc(u[s, a] * dx[:, b]) / m0 - ubar[:, a] * xbar[:, b]
    det = cov[:, 0, 0] * cov[:, 1, 1] - cov[:, 0, 1] * cov[:, 1, 0]
    tr = cov[:, 0, 0] + cov[:, 1, 1]
    ok = np.isfinite(det) & (det > 1e-12 * tr**2)
    inv = np.zeros_like(cov)
    inv[ok, 0, 0], inv[ok, 1, 1] = cov[ok, 1, 1] / det[ok], cov[ok, 0, 0] / det[ok]
    inv[ok, 0, 1], inv[ok, 1, 0] = -cov[ok, 0, 1] / det[ok], -cov[ok, 1, 0] / det[ok]
    grad = np.einsum("mab,mbc->mac", cross, inv)  # B: du/dx
    # fit a + B (x_i - x): a = ubar - B xbar; where collinear (not ok) fall back to Shepard
    disp = ubar - np.einsum("mab,mb->ma", grad, np.nan_to_num(xbar))
    return density, area, disp


# ------------------------------------------------------------------ compiled path
def _kernel_args(kern):
    """``(kind, radius, kk, norm)`` of a kernel for :mod:`.compiled`."""
    kind = compiled.GAUSSIAN if kern.name == "gaussian" else compiled.LUCY
    return kind, float(kern.radius), -0.5 / kern.width**2, float(kern.norm)


def _f64(a, dtype=np.float64):
    """``a`` as a C-contiguous, writable array of ``dtype``: the one signature the kernels are compiled for.

    (A read-only or strided array is another numba type, and another compilation of ~10 s.)
    """
    return np.require(a, dtype, ["C", "W"])


def _same_contacts(c, rc, n):
    """Rows of ``c`` that are the response's contacts ``rc`` (same pair, branch vector, length), or None.

    A response's contacts are usually ``packing.backbone``, a subset of ``packing.contacts``: then one
    pass over ``c`` evaluates each segment weight once for both the static stress and its change.
    """
    if rc is c:
        return np.arange(len(c))
    if len(c) == 0 or len(rc) == 0 or len(rc) > len(c):
        return None
    kc = np.asarray(c.i, np.int64) * n + np.asarray(c.j, np.int64)
    kr = np.asarray(rc.i, np.int64) * n + np.asarray(rc.j, np.int64)
    order = np.argsort(kc, kind="stable")
    sk = kc[order]
    if np.any(sk[1:] == sk[:-1]):  # a pair in contact through two images: keys are ambiguous
        return None
    idx = order[np.minimum(np.searchsorted(sk, kr), len(sk) - 1)]
    if not (np.array_equal(kc[idx], kr) and np.array_equal(c.d[idx], rc.d) and np.array_equal(c.r[idx], rc.r)):
        return None
    if len(np.unique(idx)) != len(idx):
        return None
    return idx


def _compiled_contact_sums(kern, where, npts, x_mid, d, r, values, order):
    """As :func:`_contact_sums`, by the kernels of :mod:`.compiled`; ``where`` is ``(cell, grid or None, pts)``."""
    if len(r) == 0:
        return np.zeros((npts, values.shape[1]))
    cell, grid, pts = where
    xs, ws = (_f64(a) for a in _nodes(order, _nsub(kern, r)))
    d, r, values = _f64(d), _f64(r), _f64(values)
    kargs = _kernel_args(kern)
    if grid is not None:
        frac = _f64(wrap_into_cell(x_mid, cell))
        return compiled.grid_contact_sums(grid[0], grid[1], _f64(cell), frac, d, r, values, *kargs, xs, ws)
    p, s, delta = periodic_pairs(pts, x_mid, cell, kern.radius + 0.5 * r.max())
    p, s, delta = _f64(p, np.int64), _f64(s, np.int64), _f64(delta)
    return compiled.pair_contact_sums(npts, p, s, delta, d, r, values, *kargs, xs, ws)


def _compiled_stress(kern, where, npts, packing, c, response_terms, order):
    """Static stress and (if ``response_terms = (rc, values)``) its change, each (npts, 4)."""
    static = _stress_values(c)
    x_mid = packing.positions[c.i] + 0.5 * c.d
    if response_terms is None:
        return _compiled_contact_sums(kern, where, npts, x_mid, c.d, c.r, static, order), None
    rc, dvals = response_terms
    idx = _same_contacts(c, rc, packing.n)
    if idx is not None and _nsub(kern, c.r) == _nsub(kern, rc.r):  # same quadrature: fuse
        both = np.zeros((len(c), 8))
        both[:, :4] = static
        both[idx, 4:] = dvals  # contacts outside the response add exact zeros
        out = _compiled_contact_sums(kern, where, npts, x_mid, c.d, c.r, both, order)
        return out[:, :4], out[:, 4:]
    xm = packing.positions[rc.i] + 0.5 * rc.d
    return (
        _compiled_contact_sums(kern, where, npts, x_mid, c.d, c.r, static, order),
        _compiled_contact_sums(kern, where, npts, xm, rc.d, rc.r, dvals, order),
    )


def _compiled_particle_fields(kern, where, m, positions, radii, u, use, mode):
    """As :func:`_particle_fields`, by the kernels of :mod:`.compiled`."""
    cell, grid, pts = where
    vol = _f64(np.pi * radii**2)
    uu = np.zeros((0, 2)) if u is None else _f64(u)
    use = _f64(use, np.bool_)
    kargs = _kernel_args(kern)
    if grid is not None:
        frac = _f64(wrap_into_cell(positions, cell))
        sums = compiled.grid_particle_sums(grid[0], grid[1], _f64(cell), frac, vol, uu, use, *kargs)
    else:
        p, s, delta = periodic_pairs(pts, positions, cell, kern.radius)
        p, s, delta = _f64(p, np.int64), _f64(s, np.int64), _f64(delta)
        sums = compiled.pair_particle_sums(m, p, s, delta, vol, uu, use, *kargs)
    disp = None if u is None else compiled.finish_displacement(sums, mode == "linear")
    return sums[:, 0].copy(), sums[:, 1].copy(), disp


# ------------------------------------------------------------------ public API
def coarse_grain(
    packing,
    response=None,
    points=None,
    grid=None,
    width=None,
    kernel="gaussian",
    *,
    order=None,
    cutoff=None,
    displacement="linear",
) -> Fields:
    """Coarse-grain a packing (and optionally its linear response) into fields.

    Parameters
    ----------
    packing : granresp.Packing
        Static stress from all its contacts (as ``packing.stress``).
    response : object with ``.u`` (N,2), ``.contacts``, ``.df`` (C,), ``.du`` (C,2), optional
        Linear response (see module docstring): gives ``dstress`` and ``displacement``.
        Rattlers (``packing.rattlers``) are left out of the displacement average.
    points : (M, 2) float, optional
        Field points (length), any periodic image.
    grid : int or (nx, ny), optional
        Regular grid over the cell at fractional coordinates ``((ix+½)/nx, (iy+½)/ny)``;
        fields have shape ``(ny, nx, ...)``. Default (neither given): spacing ≈ width/2.
    width : float, optional
        Kernel width: component standard deviation (length); default one mean diameter.
    kernel : {"gaussian", "lucy"}
    order : int, optional
        Gauss–Legendre nodes per piece of the composite line rule (module docstring; default
        :data:`DEFAULT_ORDER`).
    cutoff : float, optional
        Gaussian truncation in widths (default 3).
    displacement : {"linear", "shepard"}
        Displacement average (see module docstring).

    Returns
    -------
    Fields
    """
    return _coarse_grain(
        packing, response, points, grid, width, kernel, order=order, cutoff=cutoff, displacement=displacement
    )


def _coarse_grain(
    packing, response, points, grid, width, kernel, *, order, cutoff, displacement, engine="compiled"
) -> Fields:
    """:func:`coarse_grain`, by the compiled kernels (``engine="compiled"``) or the numpy reference (``"numpy"``)."""
    checks.packing(packing)
    if engine not in ("compiled", "numpy"):
        raise ValueError(f"engine must be 'compiled' or 'numpy', got {engine!r}")
    if points is not None and grid is not None:
        raise ValueError("give either points or grid, not both")
    if width is None:
        width = 2.0 * packing.mean_radius
    kern = make_kernel(kernel, width, cutoff)
    if order is None:
        order = DEFAULT_ORDER
    checks.integer("order", order, 1)
    if displacement not in ("linear", "shepard"):
        raise ValueError(f"displacement must be 'linear' or 'shepard', got {displacement!r}")
    cell = np.asarray(packing.cell, dtype=float)
    if points is not None:
        pts = _check_points(points)
        shape, dA = (len(pts),), None
        where = (cell, None, pts)
        pairs = lambda src, radius: periodic_pairs(pts, src, cell, radius)  # noqa: E731
    else:
        if grid is None:
            h = np.linalg.norm(cell, axis=0)
            grid = tuple(int(v) for v in np.maximum(np.ceil(2.0 * h / kern.width), 1))
        pts, shape = _grid_points(grid, cell)
        pts = pts.reshape(-1, 2)
        dA = packing.area / (shape[0] * shape[1])
        where = (cell, (shape[1], shape[0]), pts)
        pairs = lambda src, radius: grid_pairs(shape[1], shape[0], src, cell, radius)  # noqa: E731
    npts = len(pts)

    c = packing.contacts
    _check_cost(kern, npts, packing, c)
    u = terms = None
    if response is not None:
        u, rc, df, du = _check_response(response, packing)
        terms = (rc, _dstress_values(rc, df, du))
    use = ~np.asarray(packing.rattlers)
    if engine == "compiled":
        stress, dstress = _compiled_stress(kern, where, npts, packing, c, terms, order)
        dens, area, disp = _compiled_particle_fields(
            kern, where, npts, packing.positions, packing.radii, u, use, displacement
        )
    else:
        x_mid = packing.positions[c.i] + 0.5 * c.d
        stress = _contact_sums(kern, pairs, npts, x_mid, c.d, c.r, _stress_values(c), order)
        dstress = None
        if terms is not None:
            xm = packing.positions[rc.i] + 0.5 * rc.d
            dstress = _contact_sums(kern, pairs, npts, xm, rc.d, rc.r, terms[1], order)
        dens, area, disp = _particle_fields(kern, pairs, npts, packing.positions, packing.radii, u, use, displacement)
    rs = lambda a, tail: None if a is None else a.reshape(shape + tail)  # noqa: E731
    return Fields(
        points=pts.reshape(shape + (2,)),
        stress=rs(stress, (2, 2)),
        dstress=rs(dstress, (2, 2)),
        displacement=rs(disp, (2,)),
        density=rs(dens, ()),
        area_fraction=rs(area, ()),
        kernel=kern.name,
        width=kern.width,
        order=int(order),
        origin=np.zeros(2),
        dA=dA,
    )


def fields_around(packing, response, centre_particle, offsets, **kwargs) -> Fields:
    """Fields at ``x_centre + offsets``, stored relative to the centre particle.

    For ensemble averages aligned on a loaded particle: ``points`` of the
    result are the ``offsets`` and ``origin`` is the centre's position.

    Parameters
    ----------
    packing : granresp.Packing
        As for :func:`coarse_grain`.
    response : object with ``.u`` (N,2), ``.contacts``, ``.df`` (C,), ``.du`` (C,2) or None
        As for :func:`coarse_grain`: gives ``dstress`` and ``displacement`` (None: static
        fields only).
    centre_particle : int
        Index of the particle the points are placed about, in ``[0, N)``.
    offsets : (..., 2) float
        Field points relative to the centre particle's position (length, the packing's unit),
        any shape with a last axis of 2, finite.
    **kwargs
        Passed to :func:`coarse_grain`: ``width``, ``kernel``, ``order``, ``cutoff``,
        ``displacement`` (not ``points`` or ``grid``).

    Returns
    -------
    Fields
        Fields of shape ``offsets.shape[:-1]``; ``points`` a copy of ``offsets``, ``origin``
        the centre particle's stored position (length).

    Raises
    ------
    ValueError
        A ``centre_particle`` out of range, ``offsets`` of a wrong shape, empty or not finite,
        or what :func:`coarse_grain` refuses.
    """
    k = int(centre_particle)
    if not 0 <= k < packing.n:
        raise ValueError(f"centre_particle must be in [0, {packing.n}), got {centre_particle!r}")
    off = np.asarray(offsets, dtype=float)
    if off.ndim < 1 or off.shape[-1] != 2 or off.size == 0:
        raise ValueError(f"offsets must have shape (..., 2), got {off.shape}")
    if not np.all(np.isfinite(off)):
        raise ValueError("offsets contain NaN or inf")
    centre = np.asarray(packing.positions[k], dtype=float)
    f = coarse_grain(packing, response, points=off.reshape(-1, 2) + centre, **kwargs)
    shape = off.shape[:-1]
    rs = lambda a, tail: None if a is None else a.reshape(shape + tail)  # noqa: E731
    return replace(
        f,
        points=off.copy(),
        stress=rs(f.stress, (2, 2)),
        dstress=rs(f.dstress, (2, 2)),
        displacement=rs(f.displacement, (2,)),
        density=rs(f.density, ()),
        area_fraction=rs(f.area_fraction, ()),
        origin=centre.copy(),
    )


_FIELD_NAMES = ("stress", "dstress", "displacement", "density", "area_fraction")


def ensemble_average(fields) -> tuple[Fields, Fields]:
    """Mean and standard error of the mean over realisations.

    Parameters
    ----------
    fields : sequence of Fields
        Same ``points`` (e.g. offsets from :func:`fields_around`), kernel and width.

    Returns
    -------
    mean, stderr : Fields
        Per-point mean and standard error ``std(ddof=1) / sqrt(n)`` (NaN for one
        realisation) of every field present in all members (others None).
        ``origin`` is zero (the members' origins differ).
    """
    fields = list(fields)
    if not fields:
        raise ValueError("fields must be a non-empty sequence of Fields")
    f0 = fields[0]
    for f in fields[1:]:
        if f.points.shape != f0.points.shape or not np.allclose(
            f.points, f0.points, rtol=0, atol=1e-12 * (1 + np.abs(f0.points).max())
        ):
            raise ValueError("fields must share the same points (align them with fields_around)")
        # widths by default one mean diameter of each packing: equal up to its rounding
        if (f.kernel, f.order) != (f0.kernel, f0.order) or not np.isclose(f.width, f0.width, rtol=1e-12, atol=0):
            raise ValueError("fields must share kernel, width and order")
    n = len(fields)
    mean, err = {}, {}
    for name in _FIELD_NAMES:
        vals = [getattr(f, name) for f in fields]
        if any(v is None for v in vals):
            mean[name] = err[name] = None
            continue
        a = np.stack(vals)
        mean[name] = a.mean(axis=0)
        err[name] = a.std(axis=0, ddof=1) / np.sqrt(n) if n > 1 else np.full_like(mean[name], np.nan)
    return (replace(f0, origin=np.zeros(2), **mean), replace(f0, origin=np.zeros(2), **err))

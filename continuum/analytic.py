r"""Exact solutions of 2D isotropic linear elasticity.

All functions take the 2D bulk modulus ``K`` and shear modulus ``G``
(force/length); the Lamé constants are :math:`\lambda = K - G`,
:math:`\mu = G`.  Stresses are Cauchy stresses
:math:`\sigma = \lambda\,\mathrm{tr}\,\varepsilon\,I + 2\mu\,\varepsilon`,
positive in tension -- the project's "energy convention", in which the
discrete virial stress :math:`\sigma_{ab} = A^{-1}\sum V'(r)\,r\,n_a n_b`
is negative in compression.  Points are ``(M, 2)`` arrays (length),
displacements ``(M, 2)`` (length), stresses ``(M, 2, 2)`` (force/length).
Forces are per unit thickness.

Clamped disk with a point force (:func:`clamped_disk_displacement`)
    .. math::

        u = \frac{1}{4\pi\mu(\lambda+2\mu)}\Big\{
            (\lambda+3\mu)\ln\frac{R}{r}\,F
            + (\lambda+\mu)\Big(1-\frac{r^2}{R^2}\Big)
            \Big[n(n\cdot F)
                 - \frac{3\lambda+5\mu}{2(\lambda+3\mu)}F\Big]\Big\}

    It is the Kelvin solution plus the regular field
    :math:`x(x\cdot F) - c\,r^2 F` (a solution of Navier's equations only
    for :math:`c = (3\lambda+5\mu)/(2(\lambda+3\mu))`) and a constant,
    chosen so that :math:`u(R) = 0`.  The regular part carries no net force,
    so the traction on every circle balances ``F``.  The formula is checked
    numerically in ``tests/continuum_fe/test_continuum_analytic.py`` (Navier residual,
    boundary value, traction balance).

Kelvin solution (:func:`kelvin_displacement`)
    The same without the regular part; the logarithm is referenced to
    ``r0`` (the displacement of the infinite plane is fixed only up to a
    translation).

Lamé inflation (:func:`lame_displacement`)
    Annulus :math:`a \le r \le R`, :math:`u(R) = 0`, :math:`u_r(a) = U`:
    :math:`u_r = B(1/r - r/R^2)` with :math:`B = U a R^2/(R^2 - a^2)`;
    :math:`\sigma_{rr} = -2B(K/R^2 + G/r^2)`,
    :math:`\sigma_{\theta\theta} = -2B(K/R^2 - G/r^2)`.
"""

from __future__ import annotations

import numpy as np

from . import _checks

__all__ = [
    "dipole_bond_strain",
    "periodic_dipole_images",
    "clamped_disk_displacement",
    "clamped_disk_stress",
    "kelvin_displacement",
    "kelvin_stress",
    "lame_displacement",
    "lame_stress",
    "lame_coefficient",
    "stress_from_gradient",
]


def stress_from_gradient(grad: np.ndarray, K: float, G: float) -> np.ndarray:
    """Cauchy stress from displacement gradients.

    Parameters
    ----------
    grad : ndarray, shape (M, 2, 2)
        ``grad[m, i, k] = d u_i / d x_k`` (dimensionless).
    K, G : float
        2D bulk and shear moduli (force/length).

    Returns
    -------
    ndarray, shape (M, 2, 2)
        :math:`\\lambda\\,\\mathrm{tr}\\,\\varepsilon I + 2\\mu\\varepsilon`,
        tension positive.
    """
    eps = 0.5 * (grad + np.swapaxes(grad, -1, -2))
    tr = eps[..., 0, 0] + eps[..., 1, 1]
    return (K - G) * tr[..., None, None] * np.eye(2) + 2.0 * G * eps


def _prepare(K, G, points, force):
    K, G = _checks.moduli(K, G)
    x = _checks.points("points", points)
    F = _checks.vector2("force", force)
    lam, mu = K - G, G
    r2 = np.einsum("mi,mi->m", x, x)
    if np.any(r2 == 0.0):
        raise ValueError("points must not contain the load point (origin), where the solution is singular")
    return lam, mu, x, F, r2


def _kelvin_parts(lam, mu, x, F, r2):
    """Displacement and gradient of the Kelvin field without the log term's
    reference constant: C[-a ln r F + b x (x.F)/r^2]."""
    C = 1.0 / (4.0 * np.pi * mu * (lam + 2.0 * mu))
    a, b = lam + 3.0 * mu, lam + mu
    xF = x @ F
    u = C * (-0.5 * a * np.log(r2)[:, None] * F + b * x * (xF / r2)[:, None])
    eye = np.eye(2)
    # d/dx_k [x_i (x.F)/r^2]
    #     = (delta_ik x.F + x_i F_k)/r^2 - 2 x_i x_k x.F/r^4
    grad = C * (
        -a * F[None, :, None] * x[:, None, :] / r2[:, None, None]
        + b
        * (
            (eye * xF[:, None, None] + x[:, :, None] * F[None, None, :]) / r2[:, None, None]
            - 2.0 * x[:, :, None] * x[:, None, :] * (xF / r2**2)[:, None, None]
        )
    )
    return u, grad, C


def kelvin_displacement(K, G, points, force, r0=1.0) -> np.ndarray:
    """Displacement of the infinite plane under a point force at the origin.

    Parameters
    ----------
    K, G : float
        2D bulk and shear moduli (force/length), both > 0.
    points : array_like, shape (M, 2)
        Evaluation points (length), not the origin.
    force : array_like, shape (2,)
        Point force per unit thickness applied to the material at the origin.
    r0 : float
        Radius (length) at which the logarithmic term vanishes; it only adds
        a rigid translation.

    Returns
    -------
    ndarray, shape (M, 2)
    """
    lam, mu, x, F, r2 = _prepare(K, G, points, force)
    r0 = _checks.positive("r0", r0)
    u, _, C = _kelvin_parts(lam, mu, x, F, r2)
    return u + C * (lam + 3.0 * mu) * np.log(r0) * F


def kelvin_stress(K, G, points, force) -> np.ndarray:
    """Cauchy stress (tension positive) of the Kelvin solution, (M, 2, 2).

    Parameters
    ----------
    K, G : float
        2D bulk and shear moduli (force/length), both > 0.
    points : array_like, shape (M, 2)
        Evaluation points (length), not the origin.
    force : array_like, shape (2,)
        Point force per unit thickness applied to the material at the origin.

    Returns
    -------
    ndarray, shape (M, 2, 2)
        Stress (force/length).
    """
    lam, mu, x, F, r2 = _prepare(K, G, points, force)
    _, grad, _ = _kelvin_parts(lam, mu, x, F, r2)
    return stress_from_gradient(grad, K, G)


def _clamped(K, G, radius, points, force):
    lam, mu, x, F, r2 = _prepare(K, G, points, force)
    R = _checks.positive("radius", radius)
    u, grad, C = _kelvin_parts(lam, mu, x, F, r2)
    b = lam + mu
    c = (3.0 * lam + 5.0 * mu) / (2.0 * (lam + 3.0 * mu))
    xF = x @ F
    # Regular part C b [-x (x.F)/R^2 - c F + c r^2 F/R^2] plus the constant
    # C a ln R F that makes u(R) = 0.
    u = u + C * (
        (lam + 3.0 * mu) * np.log(R) * F + b * (-x * xF[:, None] / R**2 - c * F + c * (r2 / R**2)[:, None] * F)
    )
    eye = np.eye(2)
    grad = grad + C * b * (
        -(eye * xF[:, None, None] + x[:, :, None] * F[None, None, :]) / R**2
        + 2.0 * c * F[None, :, None] * x[:, None, :] / R**2
    )
    return u, grad


def clamped_disk_displacement(K, G, radius, points, force) -> np.ndarray:
    """Displacement of a clamped disk (``u = 0`` at ``r = radius``) under a
    point force at its centre.

    Parameters
    ----------
    K, G : float
        2D bulk and shear moduli (force/length), both > 0.
    radius : float
        Disk radius R (length).
    points : array_like, shape (M, 2)
        Evaluation points (length), ``0 < r``.
    force : array_like, shape (2,)
        Point force per unit thickness on the material at the origin.

    Returns
    -------
    ndarray, shape (M, 2)
        Displacement (length).
    """
    return _clamped(K, G, radius, points, force)[0]


def clamped_disk_stress(K, G, radius, points, force) -> np.ndarray:
    """Cauchy stress (tension positive) of :func:`clamped_disk_displacement`.

    Parameters
    ----------
    K, G : float
        2D bulk and shear moduli (force/length), both > 0.
    radius : float
        Disk radius R (length).
    points : array_like, shape (M, 2)
        Evaluation points (length), ``0 < r``.
    force : array_like, shape (2,)
        Point force per unit thickness on the material at the origin.

    Returns
    -------
    ndarray, shape (M, 2, 2)
        Stress (force/length).
    """
    return stress_from_gradient(_clamped(K, G, radius, points, force)[1], K, G)


def lame_coefficient(radius, inner_radius, inner_displacement) -> float:
    """``B`` of ``u_r = B (1/r - r/R^2)`` for ``u_r(inner_radius) = U``.

    Parameters
    ----------
    radius : float
        Outer radius ``R`` (length), where ``u = 0``.
    inner_radius : float
        Hole radius ``a < R`` (length).
    inner_displacement : float
        Radial displacement ``U`` of the hole boundary (length, > 0 inflates).

    Returns
    -------
    float
        ``B = U a R^2 / (R^2 - a^2)`` (length^2).
    """
    R = _checks.positive("radius", radius)
    a = _checks.positive("inner_radius", inner_radius)
    U = _checks.real("inner_displacement", inner_displacement)
    if not a < R:
        raise ValueError(f"inner_radius must be < radius, got {a} >= {R}")
    return U * a * R**2 / (R**2 - a**2)


def _lame(K, G, radius, inner_radius, points, inner_displacement):
    _checks.moduli(K, G)
    B = lame_coefficient(radius, inner_radius, inner_displacement)
    x = _checks.points("points", points)
    r2 = np.einsum("mi,mi->m", x, x)
    if np.any(r2 == 0.0):
        raise ValueError("points must not contain the origin")
    return B, float(radius), x, r2


def lame_displacement(K, G, radius, inner_radius, points, inner_displacement) -> np.ndarray:
    """Displacement of the clamped annulus with a prescribed radial
    displacement ``inner_displacement`` (length, > 0 inflates) at
    ``r = inner_radius``.  Independent of K and G.

    Parameters
    ----------
    K, G : float
        2D bulk and shear moduli (force/length), both > 0 (checked, not used).
    radius : float
        Outer radius ``R`` (length), ``u = 0`` there.
    inner_radius : float
        Hole radius (length), ``< radius``.
    points : array_like, shape (M, 2)
        Evaluation points (length), not the origin.
    inner_displacement : float
        Radial displacement of the hole boundary (length).

    Returns
    -------
    ndarray, shape (M, 2)
        Displacement (length).
    """
    B, R, x, r2 = _lame(K, G, radius, inner_radius, points, inner_displacement)
    # u = B (1/r - r/R^2) x/r = B x (1/r^2 - 1/R^2)
    return B * x * (1.0 / r2 - 1.0 / R**2)[:, None]


def lame_stress(K, G, radius, inner_radius, points, inner_displacement) -> np.ndarray:
    """Cauchy stress (tension positive) of :func:`lame_displacement`.

    Parameters
    ----------
    K, G : float
        2D bulk and shear moduli (force/length), both > 0.
    radius : float
        Outer radius ``R`` (length), ``u = 0`` there.
    inner_radius : float
        Hole radius (length), ``< radius``.
    points : array_like, shape (M, 2)
        Evaluation points (length), not the origin.
    inner_displacement : float
        Radial displacement of the hole boundary (length).

    Returns
    -------
    ndarray, shape (M, 2, 2)
        Stress (force/length).
    """
    B, R, x, r2 = _lame(K, G, radius, inner_radius, points, inner_displacement)
    nn = x[:, :, None] * x[:, None, :] / r2[:, None, None]
    eye = np.eye(2)
    srr = -2.0 * B * (K / R**2 + G / r2)
    stt = -2.0 * B * (K / R**2 - G / r2)
    return srr[:, None, None] * nn + stt[:, None, None] * (eye - nn)


# ---------------------------------------------------------------- force dipoles
_SYM = np.array([[[1.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [1.0, 0.0]]])


def _sym_coefficients(v) -> np.ndarray:
    """``(v_x^2, v_y^2, v_x v_y)``: ``v v^T`` on the basis ``_SYM``, shape (..., 3)."""
    v = np.asarray(v, float)
    return np.stack([v[..., 0] ** 2, v[..., 1] ** 2, v[..., 0] * v[..., 1]], axis=-1)


def _dipole_harmonics(K, G) -> np.ndarray:
    """``h[I, J, k]``: the angular harmonics ``k = -4 ... 4`` of the point dipole's bond strain, per basis pair.

    The bond strain along ``m`` of a unit point dipole along ``n`` is, at ``r > 0``,
    ``sum_{k != 0} h_k e^{i k phi} / (2 pi r^2)`` with ``h_k = i^|k| |k| g_k``, plus ``g_0 delta(x)``
    (``h[..., 4]`` holds ``g_0``, the weight of the delta at the dipole), and ``g_k`` the Fourier
    coefficients in the wavevector's angle of ``g = q^T N M q / mu - (q^T N q)(q^T M q) (1/mu -
    1/(lambda + 2 mu))`` (``q`` a unit vector, ``N = n n^T``, ``M = m m^T``), linear in each of ``N``, ``M``.
    """
    lam, mu = K - G, G
    th = 2.0 * np.pi * np.arange(16) / 16
    q = np.stack([np.cos(th), np.sin(th)], axis=-1)
    h = np.zeros((3, 3, 9), complex)
    ks = np.arange(-4, 5)
    for i in range(3):
        for j in range(3):
            NM = _SYM[i] @ _SYM[j]
            g = np.einsum("ta,ab,tb->t", q, NM, q) / mu - np.einsum("ta,ab,tb->t", q, _SYM[i], q) * np.einsum(
                "ta,ab,tb->t", q, _SYM[j], q
            ) * (1.0 / mu - 1.0 / (lam + 2.0 * mu))
            gk = np.fft.fft(g) / len(th)
            h[i, j] = [gk[k % 16] * (1j) ** abs(k) * abs(k) for k in ks]
            h[i, j, 4] = gk[0]  # k = 0: no field at r > 0 (a delta at the dipole), its weight kept here
    return h


def dipole_bond_strain(K, G, points, dipole, bond) -> np.ndarray:
    r"""Strain along ``bond`` of a unit point force dipole at the origin in the infinite plane.

    The dipole is the limit of the forces ``+F n`` at ``+(a/2) n`` and ``-F n`` at ``-(a/2) n``
    (``F > 0`` pushes apart) with the moment ``F a = 1`` (force × length); the strain of a bond
    of direction ``m`` at ``x`` is :math:`m \cdot \varepsilon(x)\, m`, homogeneous of degree
    :math:`-2` in ``|x|``: :math:`\sum_k h_k e^{ik\varphi}/(2\pi r^2)` with harmonics
    :math:`k = \pm 2, \pm 4` (derived in Fourier space; checked against the Kelvin solution's
    gradient in ``tests/continuum_fe/test_continuum_analytic.py``). Linear in the moment: multiply by
    ``F a`` for another.

    Parameters
    ----------
    K, G : float
        2D bulk and shear moduli (force/length), both > 0.
    points : array_like, shape (M, 2)
        Positions relative to the dipole (length), none at the origin.
    dipole : array_like, shape (2,) or (M, 2)
        Unit vector(s) ``n`` along the dipole.
    bond : array_like, shape (2,) or (M, 2)
        Unit vector(s) ``m`` along the bond.

    Returns
    -------
    ndarray, shape (M,)
        The strain (dimensionless) per unit moment: multiply by ``F a`` (force × length) for a
        dipole of that moment; with ``K, G`` in force/length it scales as ``F a / (G r^2)``.
    """
    K, G = _checks.moduli(K, G)
    x = _checks.points("points", points)
    r2 = np.einsum("mi,mi->m", x, x)
    if np.any(r2 == 0.0):
        raise ValueError("points must not contain the dipole (origin), where the solution is singular")
    phi = np.arctan2(x[:, 1], x[:, 0])
    e = np.exp(1j * np.outer(phi, np.arange(-4, 5)))  # (M, 9)
    h = _dipole_harmonics(K, G)
    h[..., 4] = 0.0  # the delta at the dipole: no strain at r > 0
    cn = np.broadcast_to(_sym_coefficients(dipole), (len(x), 3))
    cm = np.broadcast_to(_sym_coefficients(bond), (len(x), 3))
    s = np.einsum("mi,mj,ijk,mk->m", cn, cm, h, e)
    return s.real / (2.0 * np.pi * r2)


def _cell_mean_harmonics(cell, n_phi: int = 4096) -> np.ndarray:
    r"""``(1/A) PV int_cell e^{i k phi} / r^2 dA`` for ``k = -4 ... 4`` over the cell centred on the origin.

    The radial integral gives ``ln rho(phi)`` (``rho`` the distance to the cell's boundary along
    ``phi``); the principal value's ``ln epsilon`` drops for ``k != 0`` (``k = 0`` is not used).
    """
    phi = (np.arange(n_phi) + 0.5) * 2.0 * np.pi / n_phi
    d = np.stack([np.cos(phi), np.sin(phi)], axis=-1) @ np.linalg.inv(cell).T  # direction in fractions
    rho = 0.5 / np.abs(d).max(axis=1)  # to the parallelogram |s_i| = 1/2
    A = abs(np.linalg.det(cell))
    ks = np.arange(-4, 5)
    return (np.exp(1j * np.outer(phi, ks)) * np.log(rho)[:, None]).sum(axis=0) * (2.0 * np.pi / n_phi) / A


def periodic_dipole_images(K, G, cell, grid: int = 48, images: float = 8.0):
    r"""The strain of a unit point dipole's periodic images, as a function: ``images(points, dipole, bond)``.

    In a periodic cell (fixed shape, zero mean strain) the strain of a dipole at a minimum-image
    position ``x`` is that of the infinite plane (:func:`dipole_bond_strain`) plus ``Delta(x)``,
    the field of its periodic images less the uniform strain that makes the cell mean vanish.
    ``Delta`` is summed over the images ``R = cell @ (i, j) != 0`` within ``|R| <= images * L``
    (``L`` the longer cell column; a disk, whose summation adds no uniform strain: the harmonics
    ``k = ±2, ±4`` average out over its angle), the cell mean of the whole field (the images' on
    the grid, the dipole's own from :func:`_cell_mean_harmonics`, and the weight ``g_0`` of the
    delta at the dipole itself, which the field at ``r > 0`` makes up as ``-g_0 / A``) removed, tabulated on a
    ``(grid + 1)^2`` grid over the cell centred on the dipole and interpolated (bilinear). The
    truncation error is ``O((L / R_cut)^2 / 16)`` of the strain at half the cell.

    Parameters
    ----------
    K, G : float
        2D bulk and shear moduli (force/length).
    cell : array_like, shape (2, 2)
        Cell matrix, columns the periodic vectors (length).
    grid : int
        Grid intervals per cell side.
    images : float
        Cutoff radius of the image sum in cell lengths.

    Returns
    -------
    callable
        ``Delta(points (M, 2), dipole (2,) or (M, 2), bond (M, 2)) -> (M,)`` at minimum-image
        positions (points outside the centred cell are wrapped into it): add it to
        :func:`dipole_bond_strain` for the periodic cell's bond strain per unit moment.
    """
    from scipy.ndimage import map_coordinates

    K, G = _checks.moduli(K, G)
    cell = np.asarray(cell, float)
    if cell.shape != (2, 2) or not np.all(np.isfinite(cell)) or abs(np.linalg.det(cell)) == 0:
        raise ValueError(f"cell must be a finite, invertible 2x2 matrix, got {cell.tolist()}")
    grid = int(grid)
    if grid < 4:
        raise ValueError(f"grid must be >= 4 intervals per side, got {grid}")
    L = float(np.linalg.norm(cell, axis=0).max())
    h = _dipole_harmonics(K, G)
    g0 = h[..., 4].real.copy()
    h[..., 4] = 0.0
    s = np.linspace(-0.5, 0.5, grid + 1)
    x = np.stack(np.meshgrid(s, s, indexing="ij"), axis=-1).reshape(-1, 2) @ cell.T
    nmax = int(np.ceil(images * L / min(np.linalg.svd(cell, compute_uv=False)))) + 1
    ij = np.array([(i, j) for i in range(-nmax, nmax + 1) for j in range(-nmax, nmax + 1) if (i, j) != (0, 0)], float)
    R = ij @ cell.T
    R = R[np.linalg.norm(R, axis=1) <= images * L]
    ks = np.arange(-4, 5)
    field = np.zeros((3, 3, len(x)))
    for chunk in np.array_split(R, max(1, len(R) // 64)):  # blocks of images, each vectorised over the grid
        y = x[:, None, :] + chunk[None, :, :]
        e = np.exp(1j * np.arctan2(y[..., 1], y[..., 0])[..., None] * ks) / (y**2).sum(-1)[..., None]
        field += np.einsum("ijk,pck->ijp", h, e).real / (2.0 * np.pi)
    # zero mean strain over the cell: the images' mean (trapezoid weights on the closed grid) and the dipole's own
    w = np.ones(grid + 1)
    w[[0, -1]] = 0.5
    w2 = np.outer(w, w).ravel() / grid**2
    own = np.einsum("ijk,k->ij", h, _cell_mean_harmonics(cell)).real / (2.0 * np.pi)
    # the delta at the dipole carries g_0 of the mean: the field at r > 0 makes up -g_0 / A
    field -= (field @ w2)[..., None] + own[..., None] + g0[..., None] / abs(np.linalg.det(cell))
    table = field.reshape(3, 3, grid + 1, grid + 1)
    inv = np.linalg.inv(cell)

    def delta(points, dipole, bond) -> np.ndarray:
        p = _checks.points("points", points)
        f = ((p @ inv.T + 0.5) % 1.0) * grid  # grid coordinates in the centred cell
        cn = np.broadcast_to(_sym_coefficients(dipole), (len(p), 3))
        cm = np.broadcast_to(_sym_coefficients(bond), (len(p), 3))
        out = np.zeros(len(p))
        for i in range(3):
            for j in range(3):
                out += cn[:, i] * cm[:, j] * map_coordinates(table[i, j], f.T, order=1, mode="nearest")
        return out

    return delta

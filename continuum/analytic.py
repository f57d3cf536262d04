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
    numerically in ``tests/continuum/test_continuum_analytic.py`` (Navier residual,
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
    """Cauchy stress (tension positive) of the Kelvin solution, (M, 2, 2)."""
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
    """Cauchy stress (tension positive) of :func:`clamped_disk_displacement`,
    shape (M, 2, 2), force/length."""
    return stress_from_gradient(_clamped(K, G, radius, points, force)[1], K, G)


def lame_coefficient(radius, inner_radius, inner_displacement) -> float:
    """``B`` of ``u_r = B (1/r - r/R^2)`` for ``u_r(inner_radius) = U``."""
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
    ``r = inner_radius``; shape (M, 2).  Independent of K and G."""
    B, R, x, r2 = _lame(K, G, radius, inner_radius, points, inner_displacement)
    # u = B (1/r - r/R^2) x/r = B x (1/r^2 - 1/R^2)
    return B * x * (1.0 / r2 - 1.0 / R**2)[:, None]


def lame_stress(K, G, radius, inner_radius, points, inner_displacement) -> np.ndarray:
    """Cauchy stress (tension positive) of :func:`lame_displacement`,
    shape (M, 2, 2), force/length."""
    B, R, x, r2 = _lame(K, G, radius, inner_radius, points, inner_displacement)
    nn = x[:, :, None] * x[:, None, :] / r2[:, None, None]
    eye = np.eye(2)
    srr = -2.0 * B * (K / R**2 + G / r2)
    stt = -2.0 * B * (K / R**2 - G / r2)
    return srr[:, None, None] * nn + stt[:, None, None] * (eye - nn)

r"""Assembly of 2D isotropic linear elasticity with scikit-fem.

The stiffness is split by modulus so that a matrix for any (K, G) is a
linear combination of two matrices assembled once:

.. math::

    a(u, v) = \lambda \int \nabla\cdot u\,\nabla\cdot v
              + 2\mu \int \varepsilon(u) : \varepsilon(v),
    \qquad \lambda = K - G,\ \mu = G .

Degrees of freedom are interleaved (``u_x, u_y`` of one node are adjacent),
which is what the 2x2 block (BSR) AMG relies on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.sparse import csr_matrix
from skfem import (
    Basis,
    BilinearForm,
    ElementTriP1,
    ElementTriP2,
    ElementVector,
    LinearForm,
    MeshTri2,
)
from skfem.helpers import ddot, div, sym_grad

__all__ = ["vector_basis", "StiffnessParts", "assemble_parts", "gaussian_load", "uniform_load", "rigid_body_modes"]


def vector_basis(mesh, order: int) -> Basis:
    """Vector Lagrange basis of polynomial ``order`` (1 or 2) on ``mesh``.

    Quadrature degree ``max(2, 2 (order - 1) + c)``: ``c = 0`` on straight
    elements, where it is exact for the stiffness, and ``c = 2`` on
    isoparametric (``MeshTri2``) meshes, where the integrand is rational.
    """
    elem = ElementTriP1() if order == 1 else ElementTriP2()
    intorder = 2 * (order - 1) + (2 if isinstance(mesh, MeshTri2) else 0)
    return Basis(mesh, ElementVector(elem), intorder=max(intorder, 2))


@BilinearForm
def _div_div(u, v, w):
    return div(u) * div(v)


@BilinearForm
def _eps_eps(u, v, w):
    return 2.0 * ddot(sym_grad(u), sym_grad(v))


@dataclass(frozen=True, eq=False)
class StiffnessParts:
    """``A(K, G) = (K - G) * div_div + G * eps_eps`` (both CSR, N x N)."""

    div_div: csr_matrix
    eps_eps: csr_matrix

    def matrix(self, K: float, G: float) -> csr_matrix:
        """Stiffness for 2D bulk modulus K and shear modulus G."""
        return ((K - G) * self.div_div + G * self.eps_eps).tocsr()


def assemble_parts(basis: Basis) -> StiffnessParts:
    """Assemble the two modulus-free parts of the stiffness."""
    return StiffnessParts(_div_div.assemble(basis).tocsr(), _eps_eps.assemble(basis).tocsr())


def gaussian_load(basis: Basis, smear: float, norm: float = 1.0) -> np.ndarray:
    """Load vectors of a unit Gaussian body force centred at the origin.

    The density is ``exp(-r^2 / (2 smear^2)) / (2 pi smear^2 norm)``:
    ``smear`` (length) is the standard deviation of each Cartesian
    component, and ``norm`` is the fraction of the Gaussian's mass inside the
    domain (so that the total applied force is exactly one).

    Returns
    -------
    ndarray, shape (N, 2)
        Columns: unit force along x and along y.
    """
    c = 1.0 / (2.0 * np.pi * smear**2 * norm)

    def form(e):
        @LinearForm
        def f(v, w):
            r2 = w.x[0] ** 2 + w.x[1] ** 2
            return c * np.exp(-0.5 * r2 / smear**2) * v[e]

        return f.assemble(basis)

    return np.column_stack([form(0), form(1)])


@LinearForm
def _vx(v, w):
    return v[0]


@LinearForm
def _vy(v, w):
    return v[1]


def uniform_load(basis: Basis) -> np.ndarray:
    """``int v_e dx`` for e = x, y: shape (N, 2) (length^2)."""
    return np.column_stack([_vx.assemble(basis), _vy.assemble(basis)])


def rigid_body_modes(basis: Basis, rotation: bool = True) -> np.ndarray:
    """Near-nullspace for AMG: translations (and the infinitesimal rotation
    ``(-y, x)``) sampled at the dof locations; shape (N, 3) or (N, 2)."""
    x = basis.doflocs  # (2, N): location of each dof
    comp = np.zeros(basis.N, dtype=int)
    comp[basis.nodal_dofs[1]] = 1
    if basis.facet_dofs.size:
        comp[basis.facet_dofs[1]] = 1
    B = [comp == 0, comp == 1]
    if rotation:
        B.append(np.where(comp == 0, -x[1], x[0]))
    return np.column_stack(B).astype(float)

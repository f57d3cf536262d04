"""Second derivatives of the elastic energy: dynamical matrix, strain coupling, Born term.

For a contact with branch vector ``d = r n`` (from i to j), force ``f = -V'``
and stiffness ``k = V''``, the 2x2 block

    K_c = k n n^T + (V'/r) (I - n n^T) = k n n^T - (f/r) (I - n n^T)

is the Hessian of ``V(|d|)`` with respect to ``d`` (paper Eq. 1:
``k u_par^2 - (f/r) u_perp^2``). ``prestress=False`` drops the second term
(the unstressed spring network). The dynamical matrix has ``+K_c`` on the
(i,i) and (j,j) blocks and ``-K_c`` on (i,j) and (j,i).

Strains are linear and symmetric, applied to cell and positions alike,
``x -> (I + e) x``, and expanded on the basis ``E_xx = [[1,0],[0,0]]``,
``E_yy = [[0,0],[0,1]]``, ``E_xy = [[0,1],[1,0]]`` (so the third amplitude is
the engineering shear ``gamma = 2 e_xy``). The strain coupling
``Xi[:, m] = d^2 U / du de_m`` and the Born matrix ``B_mn = d^2 U/de_m de_n``
are the affine parts of the elastic tensor.

Degrees of freedom are numbered through ``dof``: an (N,) integer array that
gives each particle's block index in the linear system, or -1 for a particle
that is not in it (a rattler, or a particle held fixed by a clamp). A contact
with one end outside contributes only to the other end's diagonal block,
which is what holding that end fixed means.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..core.contacts import Contacts

__all__ = ["STRAIN_BASIS", "contact_blocks", "dynamical_matrix", "strain_coupling", "born_matrix", "dof_index"]

STRAIN_BASIS = np.array([[[1.0, 0.0], [0.0, 0.0]], [[0.0, 0.0], [0.0, 1.0]], [[0.0, 1.0], [1.0, 0.0]]])


def dof_index(free: np.ndarray) -> np.ndarray:
    """Block index of each particle in the linear system (-1 where not free).

    Parameters
    ----------
    free : (N,) bool
        Which particles are unknowns of the system.

    Returns
    -------
    (N,) int
        ``0, 1, ...`` over the free particles in order, -1 elsewhere.
    """
    free = np.asarray(free, bool)
    dof = np.full(len(free), -1, dtype=np.int64)
    dof[free] = np.arange(int(free.sum()))
    return dof


def contact_blocks(c: Contacts, prestress: bool = True) -> np.ndarray:
    """Per-contact Hessian blocks ``K_c`` of ``V(|d|)``.

    Parameters
    ----------
    c : Contacts
        The contacts.
    prestress : bool
        Keep the ``-(f/r) (I - n n)`` term (paper Eq. 1); False: the unstressed network.

    Returns
    -------
    (M, 2, 2) float
        ``k n n - (f/r) (I - n n)`` per contact (force / length).
    """
    nn = np.einsum("ca,cb->cab", c.n, c.n)
    blocks = c.k[:, None, None] * nn
    if prestress:
        blocks -= (c.f / c.r)[:, None, None] * (np.eye(2)[None] - nn)
    return blocks


def dynamical_matrix(c: Contacts, dof: np.ndarray, prestress: bool = True) -> sp.csr_matrix:
    """Sparse dynamical matrix ``H`` (2 n_dof x 2 n_dof) in the ``dof`` numbering.

    Rows ``2b, 2b+1`` hold the x and y components of block ``b``. The matrix
    is exactly symmetric (assembled from symmetric blocks).

    Parameters
    ----------
    c : Contacts
        The contacts (those with an end outside the system couple to it through the other end only).
    dof : (N,) int
        Block index per particle, -1 where held or a rattler (:func:`dof_index`).
    prestress : bool
        Keep the prestress term (paper Eq. 1).

    Returns
    -------
    scipy.sparse.csr_matrix
        ``H`` (force / length).
    """
    n_dof = int(dof.max()) + 1 if len(dof) else 0
    blocks = contact_blocks(c, prestress)
    bi, bj = dof[c.i], dof[c.j]
    rows, cols, vals = [], [], []
    ab = np.array([(a, b) for a in range(2) for b in range(2)])  # the 4 entries of a block
    for p, q, sign in ((bi, bi, 1.0), (bj, bj, 1.0), (bi, bj, -1.0), (bj, bi, -1.0)):
        ok = (p >= 0) & (q >= 0)
        pp, qq, bl = p[ok], q[ok], blocks[ok]
        rows.append((2 * pp[:, None] + ab[None, :, 0]).ravel())
        cols.append((2 * qq[:, None] + ab[None, :, 1]).ravel())
        vals.append(sign * bl[:, ab[:, 0], ab[:, 1]].ravel())
    H = sp.coo_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))), shape=(2 * n_dof, 2 * n_dof)
    ).tocsr()
    H.sum_duplicates()
    return H


def strain_coupling(c: Contacts, dof: np.ndarray, prestress: bool = True) -> np.ndarray:
    """Strain coupling ``Xi = d^2 U / du de_m``, dense (2 n_dof, 3).

    Column m is the force change (with a minus sign) on every degree of
    freedom per unit amplitude of ``STRAIN_BASIS[m]`` applied affinely.

    Parameters
    ----------
    c : Contacts
        The contacts.
    dof : (N,) int
        Block index per particle, -1 where not free (:func:`dof_index`).
    prestress : bool
        Keep the prestress term.

    Returns
    -------
    (2 n_dof, 3) float
        ``Xi`` (force).
    """
    n_dof = int(dof.max()) + 1 if len(dof) else 0
    blocks = contact_blocks(c, prestress)
    # K_c E_m d  for every contact and strain component: (M, 3, 2)
    Ed = np.einsum("mab,cb->cma", STRAIN_BASIS, c.d)
    g = np.einsum("cab,cmb->cma", blocks, Ed)
    Xi = np.zeros((2 * n_dof, 3))
    for end, sign in ((c.j, 1.0), (c.i, -1.0)):
        b = dof[end]
        ok = b >= 0
        for a in range(2):
            for m in range(3):
                Xi[:, m] += np.bincount(2 * b[ok] + a, sign * g[ok, m, a], minlength=2 * n_dof)
    return Xi


def born_matrix(c: Contacts, prestress: bool = True) -> np.ndarray:
    """Affine (Born) second derivatives ``B_mn = d^2 U / de_m de_n``.

    Parameters
    ----------
    c : Contacts
        The contacts.
    prestress : bool
        Keep the prestress term.

    Returns
    -------
    (3, 3) float
        ``B`` on :data:`STRAIN_BASIS` (energy).
    """
    blocks = contact_blocks(c, prestress)
    Ed = np.einsum("mab,cb->cma", STRAIN_BASIS, c.d)
    return np.einsum("cma,cab,cnb->mn", Ed, blocks, Ed)

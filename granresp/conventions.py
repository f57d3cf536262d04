"""The conventions every module, test and report of granresp relies on.

This module holds no code: it is the package's own statement of its signs,
units, bases and file format, so that an installed granresp documents itself.

Cell and particles
------------------
2D periodic cell: rectangular ``(Lx, Ly)`` or a general 2x2 matrix whose
columns are the lattice vectors; particle centres ``x_i`` (N, 2), radii
``R_i`` (N,). The branch vector of contact ``(i, j)`` is the minimum image
``d = x_j - x_i``, ``r = |d|``, ``n = d / r`` points from ``i`` to ``j`` and
``t`` is ``n`` rotated by +90 degrees.

Contact laws (``law``)
----------------------
One module per law in :mod:`granresp.laws` (its formulas, parameters and units); the list
below is built from that registry at import. Overlap ``delta = R_i + R_j - r``; force
``f = -V'(r)`` (> 0 in compression), stiffness ``k = V''(r)``.

{laws}

Stress, pressure and units
--------------------------
Energy convention: ``sigma_ab = (1/A) sum_contacts V'(r) r n_a n_b``, negative
in compression; pressure ``p = -tr(sigma)/2 > 0``, a 2D pressure (force per
length). One unit system per law (:mod:`granresp.core.units`,
:attr:`granresp.Packing.units`): lengths and displacements in ``<d>`` (the
mean diameter); moduli, stresses and pressures in one unit, the law's own
(listed with each law above; :attr:`granresp.Packing.pressure_unit`), so ``K/p`` is
dimensionless wherever both are printed; forces in that unit times ``<d>``. Everything
reported — ``Packing.reduced_pressure``,
:func:`granresp.elastic_moduli`, the fits, ``results.json``, reports and
figures — is in this system and names its unit. The packing's own numbers
(positions, ``Packing.pressure``, loads and ``respond``'s fields) are in
internal units (``<d> = 1`` for packings of :func:`granresp.jam`);
``ElasticModuli.absolute()`` gives moduli in them.

Rattlers and coordination
-------------------------
Particles with fewer than 3 contacts, or all contacts in a closed half-plane,
are removed iteratively; they and their contacts leave ``z`` and the linear
system. ``z = 2 N_contacts / N_nonrattlers``, ``delta_z = z - 4`` (the
finite-size ``z_iso = 4 - 4/N_nr`` is reported too).

Dynamical matrix and moduli
---------------------------
Per contact ``k u_par^2 - (f/r) u_perp^2`` (paper Eq. 1); ``prestress=False``
drops the second term (the unstressed spring network). The elastic tensor
``C_abcd = (1/A) d^2U / de_ab de_cd`` for the linear symmetric strain ``e``
applied to cell and positions (``x -> (I + e) x``), after the non-affine
relaxation ``u_na = -H^+ Xi e``; the strain basis is ``(e_xx, e_yy, 2 e_xy)``
(:data:`granresp.linalg.hessian.STRAIN_BASIS`). ``K = (C_xxxx + C_yyyy +
2 C_xxyy)/4``, ``G_pure = (C_xxxx + C_yyyy - 2 C_xxyy)/4``, ``G_simple =
C_xyxy``, ``G = (G_pure + G_simple)/2``; the stress-strain (Birch) moduli
``K_phys = -A dp/dA`` and ``G_phys`` include the O(p) prestress corrections.

Response to a load
------------------
``u`` (N, 2) in particle order, zero for rattlers and held particles;
``u_ij = u_j - u_i`` (minimum image), ``u_par = u_ij . n``,
``u_perp = u_ij . t``, ``alpha = atan2(|u_perp|, u_par)`` in ``[0, pi]``
(pi for pure compression, pi/2 for a floppy mode). ``df = k (-u_par)`` plus
any imposed overlap change (inflation). Local loads (a point force ``F`` on
one grain, an inflation ``dR`` of one grain) run *clamped* (grains farther
than ``R_c`` from the loaded one held fixed; the twin is a disk with
``u = 0`` at ``R_c``) or *periodic* (the load balanced by a uniform opposite
force on all non-rattlers; the twin is a periodic cell with a uniform body
force). Inflation observable: ``df_r = df (n . r_hat)^2`` per contact, its
mean and RMS fluctuation ``h(r)`` over rings about the inflated grain.

Wave forces and the compliance ``M(q)``
---------------------------------------
A wave force (periodic cell only) puts ``A e cos(q . x_i - phi)``, less its mean, on every
non-rattler; ``q = 2 pi B (n, m)`` with integers ``(n, m)`` and ``B = inv(cell).T`` the
reciprocal basis (``2 pi (n/Lx, m/Ly)`` for a rectangular cell); ``e = q_hat``
(longitudinal) or ``z x q_hat`` (transverse). The Fourier amplitude of the displacement is
``u_hat = (1/N_free) sum_i e . u_i exp(-i q . x_i)`` for the complex force ``A e exp(i q . x)``
(the cos and sin forcings), per unit ``A``, and ``M(q) = (N_free / area) / (q^2 Re u_hat)``, in
the stress unit. For ``q -> 0`` in an isotropic packing ``M -> G - p/2 = G_phys`` (transverse)
and ``K + G`` (longitudinal), ``G`` and ``K + G`` with ``prestress=False``
(:mod:`granresp.response.compliance`).

Coarse-graining
---------------
Goldhirsch & Goldenberg (2002): ``sigma(x) = -sum_contacts f_ij (x) r_ij
int_0^1 phi(x - x_i + s r_ij) ds`` with ``f_ij`` the force on ``i`` from
``j`` and ``r_ij = x_i - x_j`` (the sign of the virial stress above);
Gaussian (default) or Lucy kernel of width ``w`` (default one mean
diameter). The integral of the static field over the cell is ``A sigma``.

Continuum twin
--------------
Isotropic 2D elasticity (:mod:`continuum`): Lame ``lambda = K - G``,
``mu = G``, Cauchy stress, tension positive (the sign of the virial stress).

Contact law: no guessing
------------------------
A wrong law gives a plausible but wrong pressure and no error (issue 28: a Hertz packing
read from LAMMPS as ohern had residual 1.4), so granresp guesses a law nowhere it could be
wrong. ``Packing(...)`` has no default law (``law=`` is required). :func:`granresp.jam`,
:func:`granresp.jam_series`, scenes and ``granresp jam`` make packings and default to
the paper's Hertz law (:data:`granresp.laws.DEFAULT`). LAMMPS files carry the law only in the header granresp writes
(:mod:`granresp.io.lammps`); one without it needs ``law=`` (API) or ``--law`` (CLI). A law
or parameter given that contradicts a file's own is refused. The ``.npz`` format below keeps
its documented default, O'Hern's law (:data:`granresp.laws.FILE_DEFAULT`), for a file without the
``law`` key: it is a property of
the file format (jax-md's packings, the format's origin, are O'Hern's), not a guess by a
reader, and every file granresp writes has the key; ``Packing.load(path, law=...)`` sets the
law of such a file.

Packing file (``.npz``)
-----------------------
(:mod:`granresp.io.npz`; :meth:`Packing.load` and ``save`` choose a format by the file's suffix,
:mod:`granresp.core.formats`.) ``positions`` (N, 2) float64, ``radii`` (N,) float64, ``box`` (2,) for a
rectangular cell or (2, 2) whose columns are the lattice vectors, ``law``
(string; a file without it has the format's default law unless ``law=`` is given), one
scalar per parameter of the law under its name (``alpha``, ``epsilon`` of the power laws),
optional ``metadata`` (JSON string: protocol, seed, target pressure,
version). Other keys are ignored; a missing, non-finite or misshapen key,
non-positive radii or a degenerate cell is refused with a ``ValueError``
naming the key. Files of other codes (jax-md, jambashbulk) in this format
load and give their pressure and moduli (``tests/data/``). The other formats — LAMMPS data
and dump files, extended XYZ (ASE), GSD (HOOMD-blue, freud) — keep the cell's lattice vectors
as their own conventions have them (LAMMPS's and HOOMD's restricted triclinic cells, HOOMD's
tilt factor ``xy = b_x / L_y``, ASE's rows) and carry the law: :mod:`granresp.io`.
"""


def _law_section() -> str:
    from .laws import LAWS

    rows = []
    for name in sorted(LAWS):
        cls = LAWS[name]
        ps = ", ".join(f"``{p.name}`` ({p.doc}; default {p.default:g})" for p in cls.parameters)
        rows.append(f"``{name!r}``: {cls.summary}. Parameters: {ps}. Pressures in ``{cls.stress_label}``.")
    return "\n\n".join(rows)


__doc__ = __doc__.replace("{laws}", _law_section())

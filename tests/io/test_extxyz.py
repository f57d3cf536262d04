"""Extended XYZ files and ASE Atoms (issue 35, item 3): round trips checked with ASE's own reader.

A packing written as extended XYZ reads back bit for bit (granresp's reader), and ``ase.io.read``
sees the same cell (rows = granresp's lattice vectors, columns of ``Packing.cell``), positions,
radii and law, and finds the same contacts with its own neighbour list; a file ASE writes reads
back to ASE's 8 decimals. Bad files are a ``ValueError`` naming the file and the line.
"""

import numpy as np
import pytest

import granresp
from granresp.io import from_ase, read_extxyz, to_ase, write_extxyz

ase_io = pytest.importorskip("ase.io")
neighborlist = pytest.importorskip("ase.neighborlist")


@pytest.fixture(scope="module", params=["isotropic", "shear"])
def jammed(request):
    pk = granresp.jam(64, 1e-2, seed=1, box=request.param)
    assert pk.is_rectangular == (request.param == "isotropic")
    return pk


def _pairs_granresp(pk):
    c = pk.contacts
    return sorted(zip(c.i.tolist(), c.j.tolist()))


def _pairs_ase(atoms):
    """Contacts by ASE's neighbour list: pairs closer than R_i + R_j (its cutoffs are the radii)."""
    i, j, d = neighborlist.neighbor_list("ijd", atoms, list(atoms.arrays["radius"]), self_interaction=False)
    keep = (i < j) & (d < atoms.arrays["radius"][i] + atoms.arrays["radius"][j])
    return sorted(zip(i[keep].tolist(), j[keep].tolist()))


def test_round_trip_is_exact(tmp_path, jammed):
    path = tmp_path / "p.extxyz"
    jammed.save(path)
    q = granresp.Packing.load(path)
    assert np.array_equal(q.positions, jammed.positions) and np.array_equal(q.radii, jammed.radii)
    assert np.array_equal(q.box, jammed.box) and np.array_equal(q.cell, jammed.cell)
    assert (q.law, q.alpha, q.epsilon) == (jammed.law, jammed.alpha, jammed.epsilon)
    assert q.pressure == jammed.pressure
    assert q.metadata == {"source": str(path), "format": "extxyz", "frame": 0, "n_frames": 1}


def test_ase_reads_the_cell_positions_radii_law_and_contacts(tmp_path, jammed):
    path = tmp_path / "p.extxyz"
    write_extxyz(path, jammed)
    atoms = ase_io.read(path)
    cell = np.asarray(atoms.cell[:])
    assert np.array_equal(cell[:2, :2].T, jammed.cell)  # ASE's rows are granresp's columns
    assert np.array_equal(cell[2], [0.0, 0.0, 2 * jammed.radii.max()]) and list(atoms.pbc) == [True, True, False]
    assert np.array_equal(atoms.positions[:, :2], jammed.positions) and np.all(atoms.positions[:, 2] == 0)
    assert np.array_equal(atoms.arrays["radius"], jammed.radii)
    assert atoms.info["law"] == jammed.law
    assert {k: atoms.info[k] for k in jammed.contact_law.params} == dict(jammed.contact_law.params)
    assert _pairs_ase(atoms) == _pairs_granresp(jammed) and len(jammed.contacts) > 100


def test_a_file_ase_writes_is_read(tmp_path, jammed):
    path = tmp_path / "ase.extxyz"
    ase_io.write(path, to_ase(jammed))  # ASE's own writer: positions to 8 decimals
    q = granresp.Packing.load(path)
    assert np.allclose(q.positions, jammed.positions, rtol=0, atol=1e-8)
    assert np.allclose(q.cell, jammed.cell, rtol=0, atol=1e-8) and np.allclose(q.radii, jammed.radii, atol=1e-8)
    assert (q.law, q.alpha, q.epsilon) == (jammed.law, jammed.alpha, jammed.epsilon)
    assert _pairs_granresp(q) == _pairs_granresp(jammed)


def test_to_ase_and_from_ase_are_inverse(jammed):
    atoms = to_ase(jammed)
    q = from_ase(atoms)
    assert np.array_equal(q.positions, jammed.positions) and np.array_equal(q.cell, jammed.cell)
    assert np.array_equal(q.radii, jammed.radii) and q.law == jammed.law
    assert _pairs_ase(atoms) == _pairs_granresp(jammed)
    del atoms.info["law"]
    with pytest.raises(ValueError, match="carries no contact law"):
        from_ase(atoms)
    assert from_ase(atoms, "hertz").law == "hertz"
    del atoms.arrays["radius"]
    with pytest.raises(ValueError, match="no radius array"):
        from_ase(atoms, "hertz")


def _frame(n_atoms=3, comment=None, rows=None):
    comment = comment or 'Lattice="4 0 0 0 3 0 0 0 1" Properties=species:S:1:pos:R:3:radius:R:1 pbc="T T F"'
    rows = rows or ["X 0.5 0.5 0 0.4", "X 1.2 0.5 0 0.4", "X 2.5 1.5 0 0.4"][:n_atoms]
    return "\n".join([str(len(rows)), comment, *rows]) + "\n"


def test_a_hand_written_file_with_quotes_escapes_extra_columns_and_frames(tmp_path):
    first = _frame(rows=["X 0 0 0 0.4", "X 1 0 0 0.4", "X 2 2 0 0.4"])
    comment = (
        "Lattice={4.0 0.0 0.0 1.0 3.0 0.0 0.0 0.0 1.0} Properties=species:S:1:id:I:1:pos:R:3:Diameter:R:1:f:R:2 "
        'title="a \\"quoted\\" word" converged pbc="T T T" law=hertz epsilon=2.0'
    )
    second = _frame(
        comment=comment, rows=["Si 7 0.5 0.5 0.25 0.8 1 2", "Si 8 1.2 0.5 0.25 0.9 3 4", "Si 9 2 2 0.25 0.8 0 0"]
    )
    (tmp_path / "t.xyz").write_text(first + second)
    q = read_extxyz(tmp_path / "t.xyz")  # the last frame, as ase.io.read
    assert q.metadata["frame"] == 1 and q.metadata["n_frames"] == 2
    assert np.array_equal(q.cell, [[4.0, 1.0], [0.0, 3.0]]) and np.array_equal(q.radii, [0.4, 0.45, 0.4])
    assert np.array_equal(q.positions, [[0.5, 0.5], [1.2, 0.5], [2, 2]]) and (q.law, q.epsilon) == ("hertz", 2.0)
    p = read_extxyz(tmp_path / "t.xyz", "hertz", frame=0)
    assert np.array_equal(p.box, [4.0, 3.0]) and np.array_equal(p.positions, [[0, 0], [1, 0], [2, 2]])
    atoms = ase_io.read(tmp_path / "t.xyz", index=1)  # ASE agrees on the hand-written frame
    assert np.allclose(np.asarray(atoms.cell[:])[:2, :2].T, q.cell) and atoms.info["title"] == 'a "quoted" word'


@pytest.mark.parametrize(
    "text, words",
    [
        (_frame(comment="Properties=species:S:1:pos:R:3:radius:R:1 law=hertz"), "no Lattice"),
        (_frame(comment='Lattice="4 0 0 0 3 0 0 0 1" law=hertz'), "no radius column"),
        (
            _frame(comment='Lattice="4 0 0 0 3 0 0 0 1" Properties=species:S:1:pos:R:3:radius:R:1 pbc="T F F"'),
            "periodic in x and y",
        ),
        (_frame(comment='Lattice="4 0 1 0 3 0 0 0 1" Properties=species:S:1:pos:R:3:radius:R:1'), "not 2D"),
        (_frame(rows=["X 0.5 0.5 0 0.4", "X 1.2 0.5 0.1 0.4", "X 2 2 0 0.4"]), "not in one plane"),
        (_frame(rows=["X 0.5 0.5 0 0.4", "X 1.2 nan 0 0.4", "X 2 2 0 0.4"]), "NaN or infinite"),
        (_frame(rows=["X 0.5 0.5 0 0.4", "X 1.2 abc 0 0.4", "X 2 2 0 0.4"]), "line 4: column pos holds a non-number"),
        (_frame(rows=["X 0.5 0.5 0 0.4", "X 1.2 0.5 0", "X 2 2 0 0.4"]), "line 4: 4 columns, Properties names 5"),
        ("4\n" + _frame().split("\n", 1)[1], "announces 4 atoms but the file ends after 3"),
        ("two\n", "line 1: expected the number of atoms"),
        ("", "holds no frame"),
        (_frame(comment='Lattice="4 0 0 0 3 0 0 0" Properties=species:S:1:pos:R:3:radius:R:1'), "must be 9 finite"),
        (_frame(comment='Lattice="4 0 0 0 3 0 0 0 1" Properties=pos:Q:3'), "must have a type S, R, I or L"),
        (_frame(comment='Lattice="4 0 0 0 3 0 0 0 1" "open'), "cannot parse the comment line at column"),
        (_frame(comment=_frame().split("\n")[1] + " law=springs"), "law='springs' is not a contact law"),
    ],
)
def test_bad_files_are_named(tmp_path, text, words):
    (tmp_path / "bad.extxyz").write_text(text)
    with pytest.raises(ValueError, match=f"bad.extxyz.*{words}"):
        granresp.Packing.load(tmp_path / "bad.extxyz", "hertz")


def test_the_law_is_never_guessed_and_never_overridden(tmp_path, jammed):
    (tmp_path / "nolaw.extxyz").write_text(_frame())
    with pytest.raises(ValueError, match="carries no contact law: pass law="):
        granresp.Packing.load(tmp_path / "nolaw.extxyz")
    assert granresp.Packing.load(tmp_path / "nolaw.extxyz", "ohern").law == "ohern"
    jammed.save(tmp_path / "p.extxyz")
    with pytest.raises(ValueError, match="conflict"):
        granresp.Packing.load(tmp_path / "p.extxyz", epsilon=3.0)
    with pytest.raises(ValueError, match="frame 2 does not exist"):
        read_extxyz(tmp_path / "p.extxyz", frame=2)

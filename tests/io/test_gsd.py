"""GSD files (issue 35, item 3): round trips checked with gsd's own reader and freud's box and neighbours.

granresp's reader gives a packing back bit for bit (its float64 copies in ``log/granresp/``);
``gsd.hoomd`` sees HOOMD's conventions — a box centred on the origin, ``xy`` a tilt factor,
positions inside it with image flags, diameters — and freud, from the file's box and float32
positions alone, builds the same cell matrix and finds the same contacts. A file another tool
wrote (no granresp chunks) reads at float32 precision and needs the law; files that lack the
radii, are 3D, or whose granresp chunks another tool left stale are refused by name.
"""

import numpy as np
import pytest

import granresp
from granresp.io import read_gsd, write_gsd
from granresp.io.optional import require

hoomd = pytest.importorskip("gsd.hoomd")
freud = pytest.importorskip("freud")


@pytest.fixture(scope="module", params=["isotropic", "shear"])
def jammed(request):
    pk = granresp.jam(64, 1e-2, seed=1, box=request.param)
    assert pk.is_rectangular == (request.param == "isotropic")
    return pk


def _frame(path, index=0):
    with hoomd.open(path, "r") as t:
        return t[index]


def test_round_trip_is_exact(tmp_path, jammed):
    path = tmp_path / "p.gsd"
    jammed.save(path)
    q = granresp.Packing.load(path)
    assert np.array_equal(q.positions, jammed.positions) and np.array_equal(q.radii, jammed.radii)
    assert np.array_equal(q.box, jammed.box) and np.array_equal(q.cell, jammed.cell)
    assert (q.law, q.alpha, q.epsilon) == (jammed.law, jammed.alpha, jammed.epsilon)
    assert q.pressure == jammed.pressure
    assert q.metadata == {"source": str(path), "format": "gsd", "frame": 0, "n_frames": 1, "step": 0,
                          "precision": "float64"}  # fmt: skip


def test_hoomd_conventions_and_freud_contacts(tmp_path, jammed):
    path = tmp_path / "p.gsd"
    write_gsd(path, jammed)
    f = _frame(path)
    c = jammed.cell
    assert f.configuration.dimensions == 2 and f.particles.N == jammed.n
    box = np.asarray(f.configuration.box, float)
    assert np.allclose(box, [c[0, 0], c[1, 1], 0, c[0, 1] / c[1, 1], 0, 0], rtol=1e-7, atol=0)
    fbox = freud.box.Box.from_box(f.configuration.box, dimensions=2)
    assert fbox.is2D and np.allclose(fbox.to_matrix()[:2, :2], c, rtol=1e-7, atol=0)  # the same cell matrix
    pos = np.asarray(f.particles.position)
    assert pos.dtype == np.float32 and np.all(pos[:, 2] == 0)
    frac = fbox.make_fractional(pos)[:, :2]
    assert np.all((frac >= 0) & (frac <= 1))  # inside HOOMD's origin-centred box (freud's fractions in [0, 1])
    unwrapped = fbox.unwrap(pos, f.particles.image)[:, :2]
    assert np.allclose(unwrapped, jammed.positions, rtol=0, atol=4e-7 * c.max())
    assert np.allclose(f.particles.diameter, 2 * jammed.radii, rtol=1e-7)
    # contacts by freud from the file's float32 box and positions (no overlap near float32 rounding here)
    gap = jammed.contacts.delta
    assert gap.min() > 1e-3 * jammed.radii.mean()
    r = np.asarray(f.particles.diameter, float) / 2
    nl = freud.locality.AABBQuery(fbox, pos).query(pos, {"r_max": 2 * r.max(), "exclude_ii": True}).toNeighborList()
    i, j, d = nl.query_point_indices, nl.point_indices, nl.distances
    keep = (i < j) & (d < r[i] + r[j])
    assert sorted(zip(i[keep].tolist(), j[keep].tolist())) == sorted(
        zip(jammed.contacts.i.tolist(), jammed.contacts.j.tolist())
    )


def _foreign(path, pk, *, diameter=True, dimensions=2, box=None):
    """A file as HOOMD writes it: the schema's chunks only, float32, wrapped with images."""
    f = hoomd.Frame()
    cell = pk.cell
    s = np.linalg.solve(cell, pk.positions.T).T
    img = np.floor(s + 0.5)
    f.configuration.box = box or [cell[0, 0], cell[1, 1], 0, cell[0, 1] / cell[1, 1], 0, 0]
    f.configuration.dimensions = dimensions
    f.configuration.step = 7
    f.particles.N = pk.n
    f.particles.types = ["A"]
    f.particles.position = np.column_stack([pk.positions - img @ cell.T, np.zeros(pk.n)]).astype(np.float32)
    f.particles.image = np.column_stack([img, np.zeros(pk.n)]).astype(np.int32)
    if diameter:
        f.particles.diameter = (2 * pk.radii).astype(np.float32)
    with hoomd.open(path, "w") as t:
        t.append(f)
        t.append(f)


def test_a_file_hoomd_writes_is_read_at_float32_precision(tmp_path, jammed):
    path = tmp_path / "h.gsd"
    _foreign(path, jammed)
    with pytest.raises(ValueError, match="carries no contact law: pass law="):
        granresp.Packing.load(path)
    q = granresp.Packing.load(path, "hertz")
    assert q.metadata["precision"] == "float32" and q.metadata["n_frames"] == 2 and q.metadata["step"] == 7
    assert np.allclose(q.positions, jammed.positions, rtol=0, atol=4e-7 * jammed.cell.max())
    assert np.allclose(q.cell, jammed.cell, rtol=1e-7) and np.allclose(q.radii, jammed.radii, rtol=1e-7)
    assert sorted(zip(q.contacts.i.tolist(), q.contacts.j.tolist())) == sorted(
        zip(jammed.contacts.i.tolist(), jammed.contacts.j.tolist())
    )
    assert read_gsd(path, "hertz", frame=0).metadata["frame"] == 0
    with pytest.raises(ValueError, match="frame 2 does not exist"):
        read_gsd(path, "hertz", frame=2)


@pytest.mark.parametrize(
    "kw, words",
    [
        ({"diameter": False}, "no particles/diameter chunk"),
        ({"dimensions": 3}, "dimensions = 3"),
        ({"box": [5.0, 5.0, 5.0, 0.0, 0.5, 0.0]}, "z tilt"),
    ],
)
def test_bad_files_are_refused_by_name(tmp_path, jammed, kw, words):
    _foreign(tmp_path / "b.gsd", jammed, **kw)
    with pytest.raises(ValueError, match=f"b.gsd.*{words}"):
        granresp.Packing.load(tmp_path / "b.gsd", "hertz")


def test_particles_moved_by_another_tool_are_not_read_from_stale_copies(tmp_path, jammed):
    write_gsd(tmp_path / "p.gsd", jammed)
    f = _frame(tmp_path / "p.gsd")
    f.particles.position[0, 0] += 0.01 * jammed.radii[0]
    with hoomd.open(tmp_path / "moved.gsd", "w") as t:
        t.append(f)
    with pytest.raises(ValueError, match="differ from granresp's float64 copies"):
        granresp.Packing.load(tmp_path / "moved.gsd")


def test_a_cell_not_in_hoomd_form_and_a_non_gsd_file_are_refused(tmp_path, jammed):
    rotated = jammed.replace(box=np.array([[jammed.cell[0, 0], 0.0], [0.5, jammed.cell[1, 1]]]))
    with pytest.raises(ValueError, match="not in HOOMD's form"):
        rotated.save(tmp_path / "r.gsd")
    assert not list(tmp_path.iterdir())  # nothing written, no temporary left
    (tmp_path / "x.gsd").write_text("not a gsd file")
    with pytest.raises(ValueError, match="cannot read GSD file"):
        granresp.Packing.load(tmp_path / "x.gsd")


def test_a_missing_optional_library_names_the_extra():
    with pytest.raises(ImportError, match=r'needs the \'no_such_library\' package.*pip install "granresp\[io\]"'):
        require("no_such_library.sub", "reading things")

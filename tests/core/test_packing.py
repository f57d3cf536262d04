import json

import numpy as np
import pytest

import granresp
from granresp.core.lattices import triangular_crystal


def _good():
    rng = np.random.default_rng(3)
    return dict(
        positions=rng.uniform(0, 5, (10, 2)),
        radii=np.full(10, 0.4),
        box=np.array([5.0, 5.0]),
        law=np.str_("ohern"),
        alpha=np.float64(2.5),
        epsilon=np.float64(1.0),
    )


@pytest.mark.parametrize("box", [(5.0, 4.0), [[5.0, 0.7], [0.0, 4.0]]])
def test_round_trip(tmp_path, box):
    rng = np.random.default_rng(0)
    p = granresp.Packing(
        positions=rng.uniform(0, 4, (20, 2)),
        radii=rng.uniform(0.3, 0.5, 20),
        box=box,
        law="hertz",
        epsilon=2.0,
        metadata={"seed": 4},
    )
    p.save(tmp_path / "p.npz")
    q = granresp.Packing.load(tmp_path / "p.npz")
    assert np.array_equal(p.positions, q.positions) and np.array_equal(p.radii, q.radii)
    assert np.array_equal(p.box, q.box)
    assert (q.law, q.alpha, q.epsilon, q.metadata) == ("hertz", 2.5, 2.0, {"seed": 4})
    assert q.pressure == p.pressure


def test_defaults_when_optional_keys_missing(tmp_path):
    d = _good()
    del d["law"], d["alpha"], d["epsilon"]
    np.savez(tmp_path / "p.npz", **d)
    q = granresp.Packing.load(tmp_path / "p.npz")
    assert (q.law, q.alpha, q.epsilon) == ("ohern", 2.5, 1.0)


@pytest.mark.parametrize(
    "change, words",
    [
        (lambda d: d.pop("positions"), ["positions", "lacks"]),
        (lambda d: d.pop("radii"), ["radii", "lacks"]),
        (lambda d: d.pop("box"), ["box", "lacks"]),
        (lambda d: d["positions"].__setitem__((2, 1), np.nan), ["positions", "NaN"]),
        (lambda d: d["radii"].__setitem__(1, np.inf), ["radii", "inf"]),
        (lambda d: d.__setitem__("box", np.array([5.0, np.nan])), ["box", "NaN"]),
        (lambda d: d.__setitem__("positions", d["positions"][:, :1]), ["positions", "shape"]),
        (lambda d: d.__setitem__("positions", d["positions"].ravel()), ["positions", "shape"]),
        (lambda d: d.__setitem__("radii", d["radii"][:-1]), ["radii", "shape"]),
        (lambda d: d["radii"].__setitem__(0, 0.0), ["radii", "non-positive"]),
        (lambda d: d["radii"].__setitem__(0, -1.0), ["radii", "non-positive"]),
        (lambda d: d.__setitem__("box", np.array([5.0, -5.0])), ["box", "positive"]),
        (lambda d: d.__setitem__("box", np.array([[5.0, 0.0], [0.0, -5.0]])), ["box", "determinant"]),
        (lambda d: d.__setitem__("box", np.ones(3)), ["box", "shape"]),
        (lambda d: (d.__setitem__("positions", d["positions"][:2]), d.__setitem__("radii", d["radii"][:2])), ["N = 2"]),
        (lambda d: d["positions"].__setitem__(3, d["positions"][5]), ["coincident"]),
        (lambda d: d["positions"].__setitem__(3, d["positions"][5] + [5.0, -5.0]), ["coincident"]),
        (lambda d: d.__setitem__("law", np.str_("lennard-jones")), ["unknown contact law"]),
        (lambda d: d.__setitem__("alpha", np.float64(0.5)), ["alpha"]),
        (lambda d: d.__setitem__("epsilon", np.float64(-1)), ["epsilon"]),
        (lambda d: d.__setitem__("alpha", np.ones(2)), ["alpha", "scalar"]),
        (lambda d: d.__setitem__("metadata", np.str_("{not json")), ["metadata", "JSON"]),
        (lambda d: d.__setitem__("positions", np.array(["a", "b"])), ["positions"]),
    ],
)
def test_bad_files_are_refused_naming_key_and_file(tmp_path, change, words):
    d = _good()
    change(d)
    path = tmp_path / "bad.npz"
    np.savez(path, **d)
    with pytest.raises(ValueError) as exc:
        granresp.Packing.load(path)
    msg = str(exc.value)
    assert str(path) in msg
    for w in words:
        assert w in msg


def test_unreadable_file(tmp_path):
    path = tmp_path / "junk.npz"
    path.write_bytes(b"not a zip file")
    with pytest.raises(ValueError, match="cannot read"):
        granresp.Packing.load(path)


def test_constructor_validates_too():
    d = _good()
    d["radii"][0] = -1
    with pytest.raises(ValueError, match="radii"):
        granresp.Packing(positions=d["positions"], radii=d["radii"], box=d["box"], law="ohern")


def test_the_constructor_has_no_default_law():
    """Issue 28: Packing(...) defaulted to ohern, jam to hertz; a guessed law is a wrong pressure."""
    d = _good()
    from granresp.laws import law_names

    with pytest.raises(ValueError, match=f"no contact law: pass law=, one of {', '.join(law_names())}"):
        granresp.Packing(positions=d["positions"], radii=d["radii"], box=d["box"])
    assert granresp.Packing(d["positions"], d["radii"], d["box"], "hertz").law == "hertz"


def test_load_takes_a_law_for_a_file_without_one_and_refuses_a_conflict(tmp_path):
    d = _good()
    del d["law"], d["alpha"], d["epsilon"]
    np.savez(tmp_path / "p.npz", **d)
    q = granresp.Packing.load(tmp_path / "p.npz", law="hertz", epsilon=2.0)
    assert (q.law, q.alpha, q.epsilon) == ("hertz", 2.5, 2.0)
    good = _good()
    np.savez(tmp_path / "q.npz", **good)  # law "ohern" in the file
    assert granresp.Packing.load(tmp_path / "q.npz", law="ohern").law == "ohern"
    with pytest.raises(ValueError, match="conflict") as e:
        granresp.Packing.load(tmp_path / "q.npz", law="hertz")
    assert str(tmp_path / "q.npz") in str(e.value) and "law = 'ohern'" in str(e.value)


def test_repr_is_one_short_line():
    p = triangular_crystal()
    r = repr(p)
    assert "\n" not in r and len(r) < 200 and "array" not in r
    for w in (f"N={p.n}", f"law={p.law!r}", "E* <R>" if p.law == "hertz" else "", "z=", "delta_z=", "rattlers="):
        assert w in r, (w, r)


def test_arrays_are_read_only():
    p = granresp.Packing(**{k: v for k, v in _good().items()})
    with pytest.raises(ValueError):
        p.positions[0, 0] = 1.0


def test_reference_data_are_the_recorded_bytes(reference_dir):
    """tests/data/README.md records each reference file's SHA-256; the copies are those bytes."""
    import hashlib
    import re

    table = dict(re.findall(r"\| `([^`]+)` \| `([0-9a-f]{64})` \|", (reference_dir / "README.md").read_text()))
    assert len(table) == 4
    for name, digest in table.items():
        assert hashlib.sha256((reference_dir / name).read_bytes()).hexdigest() == digest, name


@pytest.mark.parametrize("name", ["jaxmd_ohern_N64_p1e-2", "jambashbulk_overlap_N64_P1e-2"])
def test_reference_packings_load_unchanged_and_give_their_pressure(reference_dir, name):
    p = granresp.Packing.load(reference_dir / f"{name}.npz")
    ref = json.loads((reference_dir / f"{name}.json").read_text())
    raw = np.load(reference_dir / f"{name}.npz")
    assert np.array_equal(p.positions, raw["positions"]) and np.array_equal(p.box, raw["box"])
    assert p.law == ref["law"] and p.alpha == ref["alpha"]
    assert p.pressure == pytest.approx(ref["pressure"], rel=1e-12)
    assert p.relative_residual < 1e-10
    if "n_contacts" in ref:
        assert len(p.backbone) == ref["n_contacts"] and p.n_rattlers == ref["n_rattlers"]


def test_three_particle_stress_by_hand():
    # harmonic overlap law, eps = 2: V' = -eps * delta.  Particles 0-1 overlap by 0.1 along x,
    # 1-2 by 0.05 along y; everything else far apart in a 10 x 8 cell.
    pos = np.array([[1.0, 1.0], [1.9, 1.0], [1.9, 1.95]])
    p = granresp.Packing(positions=pos, radii=np.full(3, 0.5), box=(10.0, 8.0), law="overlap", alpha=2.0, epsilon=2.0)
    A = 80.0
    sxx = -(2.0 * 0.1) * 0.9 / A
    syy = -(2.0 * 0.05) * 0.95 / A
    assert np.allclose(p.stress, [[sxx, 0.0], [0.0, syy]], rtol=1e-13, atol=1e-16)
    assert p.pressure == pytest.approx(-(sxx + syy) / 2, rel=1e-13)
    assert p.energy == pytest.approx(0.1**2 + 0.05**2, rel=1e-12)
    # net force: particle 0 pushed to -x by 0.2, particle 2 to +y by 0.1
    assert np.allclose(p.forces, [[-0.2, 0], [0.2, -0.1], [0, 0.1]], atol=1e-14)
    assert len(p.contacts) == 2 and p.rattlers.all()


@pytest.mark.parametrize("law, alpha", [("overlap", 2.0), ("ohern", 2.5), ("hertz", 2.5)])
@pytest.mark.parametrize("sheared", [False, True])
def test_triangular_crystal_contacts_and_pressure(law, alpha, sheared):
    a, R = 0.97, 0.5
    p = triangular_crystal(6, 4, a=a, radius=R, law=law, alpha=alpha)
    if sheared:
        # the same crystal in a cell with a tilted second lattice vector (one lattice step)
        cell = np.array([[6 * a, a], [0.0, 4 * a * np.sqrt(3) / 2]])  # a2 tilted by one spacing
        p = granresp.Packing(positions=p.positions, radii=p.radii, box=cell, law=law, alpha=alpha)
    assert len(p.contacts) == 3 * p.n and p.z == 6.0 and p.n_rattlers == 0
    f = float(p.contact_law.force(2 * R - a, R, R))
    assert p.pressure == pytest.approx(np.sqrt(3) * f / a, rel=1e-12)
    assert p.max_residual_force < 1e-13 * f
    assert np.allclose(p.stress[0, 1], 0.0, atol=1e-14 * f) and p.stress[0, 0] == pytest.approx(p.stress[1, 1])


def test_replace_and_summary():
    p = triangular_crystal()
    q = p.replace(epsilon=2.0)
    assert q.pressure == pytest.approx(2 * p.pressure)
    s = q.summary()
    json.dumps(s)
    assert s["N"] == 36 and s["z"] == 6.0


def test_result_objects_have_a_one_line_repr():
    """print() of a public result shows a few scalars, never an array (issue 28)."""
    pk = granresp.jam(32, 1e-2, seed=1)
    r = granresp.respond(pk, granresp.Compression(1e-6))
    results = [pk, r, granresp.stability(pk), granresp.coarse_grain(pk, r, grid=6), granresp.elastic_moduli(pk)]
    for obj in results:
        text = repr(obj)
        assert text.startswith(type(obj).__name__ + "(") and "\n" not in text and "array" not in text, text
        assert len(text) < 300, text

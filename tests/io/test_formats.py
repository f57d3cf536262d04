"""The format registry (granresp.core.formats): Packing.load / save dispatch by suffix to the io modules.

Every format of :mod:`granresp.io` is registered once granresp is imported; a suffix picks its
reader and writer (case-insensitively), a name without a registered suffix is saved as
``.npz`` and refused by ``load`` with the suffix and the registered formats named; a new
format is a registration, nothing else.
"""

import io
from pathlib import Path

import numpy as np
import pytest

import granresp
from granresp.core import formats
from granresp.core.formats import FORMATS, format_for, reader_for, register_format, writer_for
from granresp.io import (
    read_extxyz,
    read_gsd,
    read_lammps,
    read_npz,
    write_extxyz,
    write_gsd,
    write_lammps_data,
    write_lammps_dump,
    write_npz,
)


@pytest.fixture(scope="module")
def packing():
    rng = np.random.default_rng(5)
    return granresp.Packing(
        positions=rng.uniform(0, 4, (20, 2)),
        radii=rng.uniform(0.3, 0.5, 20),
        box=(5.0, 4.0),
        law="hertz",
        epsilon=2.0,
        metadata={"seed": 5},
    )


def _same(p, q):
    assert np.array_equal(p.positions, q.positions) and np.array_equal(p.radii, q.radii)
    assert np.array_equal(p.box, q.box) and (q.law, q.alpha, q.epsilon) == (p.law, p.alpha, p.epsilon)


def test_every_io_format_is_registered():
    assert {name: f.suffixes for name, f in FORMATS.items()} == {
        "npz": (".npz",),
        "lammps-data": (".data", ".lmp"),
        "lammps-dump": (".dump", ".lammpstrj"),
        "extxyz": (".extxyz", ".xyz"),
        "gsd": (".gsd",),
    }
    assert [f.name for f in FORMATS.values() if f.default] == ["npz"]
    assert (FORMATS["npz"].read, FORMATS["npz"].write) == (read_npz, write_npz)
    assert (FORMATS["lammps-data"].read, FORMATS["lammps-data"].write) == (read_lammps, write_lammps_data)
    assert (FORMATS["lammps-dump"].read, FORMATS["lammps-dump"].write) == (read_lammps, write_lammps_dump)
    assert (FORMATS["extxyz"].read, FORMATS["extxyz"].write) == (read_extxyz, write_extxyz)
    assert (FORMATS["gsd"].read, FORMATS["gsd"].write) == (read_gsd, write_gsd)
    assert all(f.summary for f in FORMATS.values())


@pytest.mark.parametrize(
    "name, fmt",
    [
        ("p.npz", "npz"),
        ("P.NPZ", "npz"),
        ("dir.data/p.npz", "npz"),
        ("x.data", "lammps-data"),
        ("x.LMP", "lammps-data"),
        ("x.dump", "lammps-dump"),
        ("x.lammpstrj", "lammps-dump"),
        ("x.extxyz", "extxyz"),
        ("x.XYZ", "extxyz"),
        ("x.gsd", "gsd"),
        ("x.npy", None),
        ("x", None),
        (".npz", None),
        ("x.data.gz", None),
    ],
)
def test_the_suffix_picks_the_format(name, fmt):
    found = format_for(name)
    assert (found.name if found else None) == fmt


@pytest.mark.parametrize("suffix", [".npz", ".NPZ", ".data", ".lmp", ".dump", ".lammpstrj", ".extxyz", ".xyz", ".gsd"])
def test_save_and_load_dispatch_by_suffix(tmp_path, packing, suffix):
    path = tmp_path / f"p{suffix}"
    packing.save(path)
    assert sorted(p.name for p in tmp_path.iterdir()) == [path.name]  # written as named, no temporary left
    q = granresp.Packing.load(path)  # every format carries the law: no law= needed
    _same(packing, q)
    fmt = format_for(path).name
    assert q.metadata.get("format", "npz").replace(" ", "-") == fmt
    if fmt == "npz":
        assert q.metadata == {"seed": 5}
    else:
        assert q.metadata["source"] == str(path)


@pytest.mark.parametrize("name, written", [("p", "p.npz"), ("p.v1", "p.v1.npz"), ("p.npy", "p.npy.npz")])
def test_a_name_without_a_registered_suffix_is_saved_as_npz(tmp_path, packing, name, written):
    packing.save(tmp_path / name)
    assert sorted(p.name for p in tmp_path.iterdir()) == [written]
    _same(packing, granresp.Packing.load(tmp_path / written))
    assert writer_for(tmp_path / name) == (write_npz, str(tmp_path / written))


@pytest.mark.parametrize(
    "name, words", [("p.npy", "unknown suffix '.npy'"), ("p", "the name has no suffix to tell its format")]
)
def test_load_refuses_an_unknown_suffix_naming_it_and_the_formats(tmp_path, packing, name, words):
    (tmp_path / name).write_bytes(b"whatever")
    with pytest.raises(ValueError) as e:
        granresp.Packing.load(tmp_path / name)
    msg = str(e.value)
    assert msg.startswith(f"cannot read packing file {tmp_path / name}: {words}; the registered formats are "), msg
    assert "npz (.npz)" in msg and "lammps-data (.data, .lmp)" in msg and "lammps-dump (.dump, .lammpstrj)" in msg
    with pytest.raises(ValueError, match="it is a directory"):
        reader_for(tmp_path)


def test_a_single_npy_array_named_npz_is_still_explained(tmp_path):
    buf = io.BytesIO()
    np.save(buf, np.zeros((3, 2)))
    (tmp_path / "a.npz").write_bytes(buf.getvalue())
    with pytest.raises(ValueError, match="is a single .npy array, not an .npz archive"):
        granresp.Packing.load(tmp_path / "a.npz")


def test_the_keyword_arguments_reach_the_reader(tmp_path, packing):
    np.savez(tmp_path / "q.npz", positions=packing.positions, radii=packing.radii, box=packing.box)
    q = granresp.Packing.load(tmp_path / "q.npz", "hertz", epsilon=3.0)
    assert (q.law, q.epsilon) == ("hertz", 3.0)
    packing.save(tmp_path / "q.data")
    with pytest.raises(ValueError, match="they conflict"):
        granresp.Packing.load(tmp_path / "q.data", law="ohern")


def test_a_new_format_is_one_registration(tmp_path, packing):
    """What an io module does: register a reader and a writer; load and save then use them."""
    seen = []

    def read(path, law=None, *, alpha=None, epsilon=None, **law_params):
        seen.append(("read", path, law, epsilon))
        return packing

    def write(path, pk):
        seen.append(("write", path, pk))
        open(path, "w").close()

    try:
        register_format("probe", (".Probe",), read, write, summary="a test format")
        assert format_for("x.probe").name == "probe"
        packing.save(tmp_path / "x.probe")
        assert granresp.Packing.load(tmp_path / "x.PROBE", "hertz", epsilon=2.0) is packing
        assert seen == [
            ("write", str(tmp_path / "x.probe"), packing),
            ("read", str(tmp_path / "x.PROBE"), "hertz", 2.0),
        ]
        assert "probe (.probe)" in formats.describe_formats()
        register_format("probe", (".probe",), read)  # registered again (a reloaded module): replaced, now read-only
        with pytest.raises(ValueError, match="granresp reads the format 'probe' but does not write it"):
            packing.save(tmp_path / "y.probe")
    finally:
        FORMATS.pop("probe", None)
    assert format_for("x.probe") is None


@pytest.mark.parametrize(
    "args, kw, words",
    [
        (("clash", (".dump",)), {}, "suffix '.dump' is already the format 'lammps-dump''s"),
        (("clash", ("npz",)), {}, "suffixes must be like '.npz'"),
        (("clash", ()), {}, "suffixes must be like '.npz'"),
        (("clash", (".clash",)), {"default": True}, "'npz' is already the default format"),
    ],
)
def test_a_bad_registration_is_refused(args, kw, words):
    with pytest.raises(ValueError, match=words):
        register_format(*args, read=lambda path: None, **kw)
    assert "clash" not in FORMATS


def test_a_file_packing_is_keyed_by_its_reader_and_a_jammed_one_by_no_format(tmp_path, packing):
    """The key of a packing read from a file holds its reader's code fingerprint; the packing code
    (every stage's) does not reach the formats, so editing one recomputes no jammed packing."""
    from granresp.workflow.fingerprint import function_fingerprint, module_closure
    from granresp.workflow.planner import plan
    from granresp.workflow.scene import parse_scene
    from granresp.workflow.stages import STAGES

    closure, _ = module_closure("granresp.core.packing")
    assert "granresp.core.formats" in closure and not any(m.startswith("granresp.io") for m in closure)
    # the stages' code reaches the fields' writer (the coarse stage writes fields), no packing format
    formats = {"granresp.io", *(f"granresp.io.{m}" for m in ("npz", "lammps", "lammps_dump", "extxyz", "gsd"))}
    stages_closure, _ = module_closure(STAGES["packing"].evaluate.__module__)
    assert "granresp.core.packing" in stages_closure and not formats & stages_closure
    files = {".npz": read_npz, ".data": read_lammps, ".extxyz": read_extxyz}
    for suffix in files:
        packing.save(tmp_path / f"p{suffix}")
    sc = parse_scene(
        {
            "scene": {"name": "f", "output": str(tmp_path / "out")},
            "packings": {"files": [str(tmp_path / f"p{s}") for s in files]},
            "observables": {"delta_z": True},
        },
        source="<test>",
    )
    got = {
        Path(st.params["file"]).suffix: st.params["reader"] for st in plan(sc).stages.values() if st.kind == "packing"
    }
    assert got == {s: function_fingerprint(r) for s, r in files.items()}
    assert len(set(got.values())) == len(files)  # each reader its own

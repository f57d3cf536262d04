"""The result cache: data not code, keys that follow the code, concurrent writers, ``granresp cache``."""

import json
import os
import pickle
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import granresp
from granresp.cli import main
from granresp.core.lattices import triangular_crystal
from granresp.workflow.cache import SUFFIX, TAG, Cache, read_entry
from granresp.workflow.runner import check_cluster, run_scene, worker_identity
from granresp.workflow.scene import load_scene

ROOT = Path(__file__).resolve().parents[2]

SCENE = """
[scene]
name = "cache"
output = "{out}"
[packings]
n = 32
pressures = [1e-1]
realisations = 2
seed = 3
[[loads]]
type = "simple_shear"
[observables]
moduli = true
alpha = true
"""


def _scene_file(tmp_path, out, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(SCENE.format(out=out)))
    return p


def _values(results_json: Path) -> dict:
    return json.loads(results_json.read_text())["values"]


def _same(a, b) -> bool:
    """Equal in type and value, bit for bit; numpy scalars come back as the Python scalars of their value."""
    a, b = (x.item() if isinstance(x, np.generic) else x for x in (a, b))
    if isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        return isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.dtype == b.dtype and np.array_equal(a, b)
    if isinstance(a, dict):
        return isinstance(b, dict) and a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)):
        return type(a) is type(b) and len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if hasattr(a, "__dataclass_fields__"):
        return type(a) is type(b) and all(_same(getattr(a, f), getattr(b, f)) for f in a.__dataclass_fields__)
    if isinstance(a, float) and np.isnan(a):
        return isinstance(b, float) and np.isnan(b)
    return type(a) is type(b) and a == b


def test_every_kind_of_result_round_trips_as_data(tmp_path):
    """A response (contacts, load, solver report), nested dicts with arrays, tuples, NaN and int keys."""
    pk = triangular_crystal(6, 6)
    values = [
        granresp.respond(pk, granresp.SimpleShear(1e-6)),
        granresp.respond(pk, granresp.PointForce(force=(0.0, -1.0), boundary="periodic")),
        {"reduced": {"K": 1.5, "G": np.float64(0.25)}, "C": [[1.0, 2.0]], "nan": float("nan"), "inf": -np.inf},
        {"edges": np.linspace(1, 2, 5), "count": np.arange(4), "ok": np.array([True, False]), 3: ("a", None)},
        [{"order": "P2", "h": "R/10", "default": True}],
        (1, 2.5, "x"),
    ]
    cache = Cache(tmp_path / "cache")
    for i, v in enumerate(values):
        path = cache.put("stage", f"{i:032d}", v, lineage={"stage": "abc"})
        with np.load(path, allow_pickle=False) as z:  # a plain npz, readable without pickles
            assert "__entry__" in z.files
        hit, back = cache.get("stage", f"{i:032d}")
        assert hit and _same(back, v), (v, back)


def test_anything_but_data_is_refused_on_write():
    cache = Cache("/nonexistent-never-written")
    with pytest.raises(TypeError, match="object"):
        cache.put("stage", "0" * 32, {"x": object()})
    with pytest.raises(TypeError, match="dtype object"):
        cache.put("stage", "0" * 32, np.array([{}, 1], dtype=object))


def test_a_pickle_in_the_cache_is_refused_unread_and_recomputed(tmp_path):
    """Reading an entry never runs code: a pickle whose loading would create a file is only recomputed."""
    sc = load_scene(_scene_file(tmp_path, tmp_path / "out"))
    run_scene(sc, workers=1, quiet=True)
    cache = Cache(sc.cache_dir)
    victim = sorted((cache.root / "moduli").glob("*" + SUFFIX))[0]
    marker = tmp_path / "code-ran"

    class Evil:
        def __reduce__(self):
            return (Path.touch, (marker,))

    victim.write_bytes(pickle.dumps(Evil()))
    with pytest.raises(ValueError, match="pickle"):
        read_entry(victim.read_bytes())
    again = run_scene(sc, workers=1, quiet=True)
    assert [n.rsplit("/", 1)[1] for n, _ in again.executed] == ["system", "moduli"]
    assert not marker.exists()
    for p in cache.root.rglob("*"):  # nothing in the cache needs pickle to be read (the tag is text)
        if p.is_file() and p.name != TAG:
            read_entry(p.read_bytes())


def _run_in_copy(pkg: Path, scene_file: Path) -> list:
    """Run the scene with the package copy ``pkg`` (a subprocess); returns the stage kinds executed."""
    code = (
        "import json, sys\n"
        "import granresp\n"
        "from granresp.workflow.runner import run_scene\n"
        "from granresp.workflow.scene import load_scene\n"
        "r = run_scene(load_scene(sys.argv[1]), workers=1, quiet=True)\n"
        "print(granresp.__file__)\n"
        "print(json.dumps(sorted(r.executed_kinds)))\n"
    )
    env = dict(os.environ, PYTHONPATH=str(pkg), MPLBACKEND="Agg")
    run = subprocess.run(
        [sys.executable, "-c", code, str(scene_file)],
        env=env,
        cwd=pkg,  # not the checkout: its granresp/ would come first on sys.path
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr[-3000:]
    where, kinds = run.stdout.strip().splitlines()[-2:]
    assert Path(where).is_relative_to(pkg), where  # the copy ran, not the checkout
    return json.loads(kinds)


def _append(path: Path, text: str) -> None:
    path.write_text(path.read_text() + text)


def test_a_code_change_recomputes_exactly_its_layer_and_what_depends_on_it(tmp_path):
    """On a copy of the package (never the checkout): no change, a docstring, a figure, the jamming code."""
    pkg = tmp_path / "pkg"
    for name in ("granresp", "continuum"):
        # with the compiled kernels of numba's cache (the copy keeps mtimes, so they stay valid): not compiled again
        shutil.copytree(ROOT / name, pkg / name)
    assert (pkg / "granresp" / "jamming" / "protocol.py").exists()
    f = _scene_file(tmp_path, tmp_path / "out")
    every = _run_in_copy(pkg, f)
    assert {"packing", "contacts", "moduli", "response", "plot"} <= set(every)
    assert _run_in_copy(pkg, f) == []  # nothing changed: nothing runs
    protocol = pkg / "granresp" / "jamming" / "protocol.py"
    text = protocol.read_text()
    doc = '    """The rungs :func:`jam` walks to reach ``pressure``'
    assert doc in text
    protocol.write_text(text.replace(doc, doc.replace("The rungs", "The rungs (an edited docstring)"), 1))
    assert protocol.read_text() != text
    assert _run_in_copy(pkg, f) == []  # a docstring is not code
    _append(pkg / "granresp" / "plot" / "figures.py", "\n\ndef _new_helper():\n    return 1\n")
    assert _run_in_copy(pkg, f) == ["plot"]  # only the figures (their code changed)
    _append(protocol, "\n\ndef _new_helper():\n    return 1\n")
    assert set(_run_in_copy(pkg, f)) == set(every)  # the packings and everything made from them


def test_concurrent_runs_on_one_cache_equal_a_serial_run(tmp_path):
    """Two ``granresp run`` at once on one scene and cache: every entry valid, results as a serial run's."""
    serial = run_scene(load_scene(_scene_file(tmp_path, tmp_path / "serial", "serial.toml")), workers=1, quiet=True)
    f = _scene_file(tmp_path, tmp_path / "both", "both.toml")
    env = dict(os.environ, MPLBACKEND="Agg")
    cmd = [sys.executable, "-m", "granresp.cli", "-q", "run", str(f), "--workers", "1"]
    procs = [subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True) for _ in "ab"]
    for p in procs:
        _, err = p.communicate(timeout=300)
        assert p.returncode == 0, err[-3000:]
    assert main(["cache", "verify", str(tmp_path / "both" / "cache")]) == 0
    assert _values(tmp_path / "both" / "results.json") == _values(serial.output / "results.json")
    assert not list((tmp_path / "both").rglob(".*.tmp*"))


def test_cache_command_lists_verifies_and_prunes(tmp_path, capsys):
    sc = load_scene(_scene_file(tmp_path, tmp_path / "out"))
    run_scene(sc, workers=1, quiet=True)
    root = sc.cache_dir
    n = len(list(root.rglob("*" + SUFFIX)))
    assert main(["cache", "ls", str(root)]) == 0
    out = capsys.readouterr().out
    assert f"{n} entries" in out and "packing" in out and "moduli" in out and "*" in out
    assert main(["cache", "du", str(root)]) == 0 and "total" in capsys.readouterr().out
    assert main(["cache", "verify", str(root)]) == 0
    capsys.readouterr()
    # a pickle, a truncated entry and an entry made by other code
    (root / "moduli" / ("9" * 32 + SUFFIX)).write_bytes(pickle.dumps({"K": 1.0}))
    trunc = sorted((root / "contacts").glob("*" + SUFFIX))[0]
    trunc.write_bytes(trunc.read_bytes()[:100])
    other = Cache(root).put("moduli", "8" * 32, {"K": 1.0}, lineage={"moduli": "0" * 24})
    assert main(["cache", "verify", str(root)]) == 1
    out = capsys.readouterr().out
    assert "pickle" in out and trunc.name in out and other.name not in out  # that one is a valid entry
    assert main(["cache", "prune", str(root), "--dry-run"]) == 0
    out = capsys.readouterr().out
    assert out.count("would remove") == 3 and "other moduli code" in out
    assert (root / "moduli" / ("9" * 32 + SUFFIX)).exists() and other.exists()
    assert main(["cache", "prune", str(root)]) == 0
    assert not other.exists() and not trunc.exists()
    assert main(["cache", "verify", str(root)]) == 0
    assert len(list(root.rglob("*" + SUFFIX))) == n - 1
    capsys.readouterr()
    assert main(["cache", "prune", str(root), "--older-than", "2999-01-01"]) == 0
    assert list(root.rglob("*" + SUFFIX)) == []
    capsys.readouterr()
    for args, words in (
        (["cache", "ls", str(tmp_path / "missing")], "does not exist"),
        (["cache", "prune", str(root), "--older-than", "soon"], "ISO date"),
    ):
        assert main(args) == 2
        err = capsys.readouterr().err
        assert words in err and len(err.strip().splitlines()) == 1


def test_a_mixed_dask_cluster_is_refused():
    """Workers with another BLAS kernel or other code would key and compute other results."""

    class Client:
        def __init__(self, *identities):
            self.identities = identities

        def run(self, fn):
            return {f"tcp://w{i}": ident for i, ident in enumerate(self.identities)}

    me = worker_identity()
    check_cluster(Client(me, me))  # a uniform cluster is accepted
    haswell = {**me, "platform": me["platform"] + " Haswell"}
    with pytest.raises(ValueError, match="tcp://w1 runs on"):
        check_cluster(Client(me, haswell))
    changed = {**me, "code": {**me["code"], "packing": "0" * 24}}
    with pytest.raises(ValueError, match="other code for packing"):
        check_cluster(Client(changed, me))

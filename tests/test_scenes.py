"""Scenes: validation, planner, cache, run (tiny packings)."""

import json
import textwrap

import numpy as np
import pytest

from granresp.cli import main
from granresp.planner import plan
from granresp.scene import SceneError, builtin_scenes, load_scene


def write(tmp_path, text, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(text))
    return p


BASE = """
[scene]
output = "{out}"
[packings]
n = 32
pressures = [1e-1]
realisations = 2
"""


@pytest.mark.parametrize("body, path, allowed", [
    ("[packings]\nn = 32\npressures = [1e-2]\nsize = 3\n[observables]\nmoduli = true\n", "packings.size", "allowed:"),
    ("[packings]\nn = \"many\"\npressures = [1e-2]\n[observables]\nmoduli = true\n", "packings.n", "an integer"),
    ("[packings]\nn = 32\npressures = [1e-2]\nlaw = \"lj\"\n[observables]\nmoduli = true\n", "packings.law",
     "'hertz'"),
    ("[packings]\nn = 32\npressures = [1e-2]\n[[loads]]\ntype = \"point_force\"\ndR = 1.0\n[observables]\n"
     "alpha = true\n", "loads[0].dR", "force"),
    ("[packings]\nn = 32\npressures = [1e-2]\n[[loads]]\ntype = \"twist\"\n[observables]\nalpha = true\n",
     "loads[0].type", "'inflation'"),
    ("[packings]\nn = 32\npressures = [1e-2]\n[observables]\nrings = true\n", "observables.rings", "inflation"),
    ("[packings]\nn = 32\npressures = [1e-2]\n[[loads]]\ntype = \"point_force\"\nboundary = \"periodic\"\n"
     "[observables]\npoint_fit = true\n", "observables.point_fit", "clamped"),
    ("[packings]\nn = 32\npressures = [1e-2]\nfiles = [\"a.npz\"]\n[observables]\nmoduli = true\n",
     "packings.", "cannot be combined"),
    ("[packings]\nn = 32\npressures = [1e-2]\n[observables]\nmoduli = 3\n", "observables.moduli", "true/false"),
    ("[packings]\nn = 32\npressures = [1e-2]\n[observables]\n", "observables", "at least one"),
    ("[packings]\nn = 32\npressures = [1e-2]\n[observables]\nalpha = true\n", "observables.alpha", "loads"),
    ("[packings]\nn = 32\npressures = [-1e-2]\n[observables]\nmoduli = true\n", "packings.pressures", "> 0"),
    ("[packing]\nn = 32\n", "packing", "allowed"),
])
def test_validation_errors(tmp_path, capsys, body, path, allowed):
    f = write(tmp_path, body)
    with pytest.raises(SceneError) as e:
        load_scene(f)
    msg = str(e.value)
    assert str(f) in msg and path in msg and allowed in msg, msg
    assert main(["plan", str(f)]) == 2
    err = capsys.readouterr().err
    assert path in err and str(f) in err
    assert main(["-q", "run", str(f)]) == 2


def test_builtin_scenes_validate():
    names = {p.stem for p in builtin_scenes()}
    assert {"moduli", "distributions", "point_fit", "inflation", "fields"} <= names
    for p in builtin_scenes():
        plan(load_scene(p))


def _kinds(body, tmp_path):
    return plan(load_scene(write(tmp_path, BASE.format(out=tmp_path / "o") + body))).kinds()


def test_minimal_stage_sets(tmp_path):
    assert _kinds("[observables]\nmoduli = true\n", tmp_path) == {"packing", "contacts", "system", "moduli", "plot"}
    assert _kinds("[observables]\ndelta_z = true\n", tmp_path) == {"packing", "contacts", "plot"}
    dist = _kinds("[[loads]]\ntype = \"simple_shear\"\n[[loads]]\ntype = \"compression\"\n"
                  "[observables]\nalpha = true\nu_perp = true\n", tmp_path)
    assert dist == {"packing", "contacts", "system", "response", "plot"}
    rings = _kinds("[[loads]]\ntype = \"inflation\"\n[observables]\nrings = true\n", tmp_path)
    assert rings == {"packing", "contacts", "system", "response", "rings", "plot"}
    fields = _kinds("[[loads]]\ntype = \"point_force\"\n[observables]\nfields = true\n", tmp_path)
    assert fields == {"packing", "contacts", "system", "response", "coarse"}
    fit = _kinds("[[loads]]\ntype = \"point_force\"\n[observables]\npoint_fit = true\n", tmp_path)
    assert fit == {"packing", "fe_fit"}


def test_one_system_per_packing_serves_all_loads(tmp_path):
    P = plan(load_scene(write(tmp_path, BASE.format(out=tmp_path / "o") + "[[loads]]\ntype = \"simple_shear\"\n"
                              "[[loads]]\ntype = \"compression\"\n[[loads]]\ntype = \"pure_shear\"\n"
                              "[observables]\nalpha = true\nmoduli = true\n")))
    systems = [s for s in P.stages.values() if s.kind == "system"]
    assert len(systems) == len(P.units) == 2
    for s in P.stages.values():
        if s.kind in ("response", "moduli"):
            assert f"{s.label}/system" in s.deps


def test_plan_command(tmp_path, capsys):
    f = write(tmp_path, BASE.format(out=tmp_path / "o") + "[observables]\nmoduli = true\n")
    assert main(["plan", str(f)]) == 0
    out = capsys.readouterr().out
    assert "moduli" in out and "why: observables.moduli" in out and "not planned" in out and "fe_fit" in out
    assert not (tmp_path / "o").exists()

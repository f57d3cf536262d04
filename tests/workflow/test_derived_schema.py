"""The scene schema, the planner's keys and the stage sizes are derived from the load classes.

Issue 32: a new load, or a field added to one, must reach the scene schema, its validation, the
planner (the response stage's key), the cost model and the response with no edit anywhere but
the load's own class. These tests add one — a subclass with a new field, registered the way a
new module would register it — and follow it through without touching anything else.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import ensembles as E
import numpy as np
import pytest

from granresp.response.boundary import BOUNDARIES, Clamped, Periodic
from granresp.response.loads import LOADS, PointForce, make_load
from granresp.workflow.codec import decode, encode
from granresp.workflow.costs import cost_laws, estimate, law_value, stage_sizes
from granresp.workflow.planner import plan
from granresp.workflow.scene import SceneError, parse_scene, schema_keys


def _scene(load: dict, obs=None) -> dict:
    return {
        "scene": {"name": "derived", "output": "out"},
        "packings": {"n": 32, "pressures": [1e-1]},
        "loads": [load],
        "observables": obs or {"alpha": {}},
    }


@pytest.fixture(scope="module")
def jammed_small(seed_set):
    import granresp

    return granresp.jam(64, 1e-2, seed=E.seeds([11], seed_set)[0])


@pytest.fixture
def registry():
    """The load registry, restored after the test (a class defined in a test registers itself)."""
    saved = dict(LOADS)
    yield LOADS
    LOADS.clear()
    LOADS.update(saved)


def _scaled_force():
    """A new load in one class: a point force scaled by a new field ``scale`` (default 2)."""

    @dataclass(frozen=True)
    class ScaledForce(PointForce, kind="scaled_force"):
        scale: float = 2.0

        def right_hand_side(self, packing, system, site, prestress):
            return self.scale * super().right_hand_side(packing, system, site, prestress)

    return ScaledForce


def test_a_new_load_class_reaches_the_schema_the_planner_and_the_response(registry, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    ScaledForce = _scaled_force()
    assert registry["scaled_force"] is ScaledForce
    # the schema: its own field and the inherited ones, with their types and defaults
    keys = schema_keys()
    for k in ("scale", "force", "particle", "boundary", "clamp_radius", "prestress", "name", "type"):
        assert f"loads.scaled_force.{k}" in keys
    sc = parse_scene(_scene({"type": "scaled_force", "boundary": "periodic", "scale": 3.0}))
    assert sc.loads[0]["scale"] == 3.0 and sc.loads[0]["force"] == [0.0, -1.0]
    assert parse_scene(_scene({"type": "scaled_force"})).loads[0]["scale"] == 2.0
    with pytest.raises(SceneError, match=r"loads\[0\]\.scale: must be a finite number"):
        parse_scene(_scene({"type": "scaled_force", "scale": "big"}))
    with pytest.raises(SceneError, match=r"loads\[0\]\.scales: unknown key; allowed: .*scale"):
        parse_scene(_scene({"type": "scaled_force", "scales": 1.0}))
    # the planner: the field is in the response stage's key, and a local load's boundary decides its system
    P3 = plan(sc)
    P2 = plan(parse_scene(_scene({"type": "scaled_force", "boundary": "periodic"})))
    (r3,) = [s for s in P3.stages.values() if s.kind == "response"]
    (r2,) = [s for s in P2.stages.values() if s.kind == "response"]
    assert r3.params["load"]["scale"] == 3.0 and r2.params["load"]["scale"] == 2.0
    assert r3.key != r2.key
    (sys3,) = [s for s in P3.stages.values() if s.kind == "system"]
    assert stage_sizes(P3, sys3) == ("system", {"n": 32.0, "copies": 1.0})  # periodic: the free system, shared
    Pc = plan(parse_scene(_scene({"type": "scaled_force", "boundary": "clamped"}, obs={"alpha": {}, "moduli": True})))
    (sysc,) = [s for s in Pc.stages.values() if s.kind == "system"]
    # clamped: a held system of its own, besides the free one; both factorised and held: twice one's cost
    assert stage_sizes(Pc, sysc) == ("system", {"n": 32.0, "copies": 2.0})
    law, E = cost_laws()["laws"]["system"], estimate(Pc, factor=1.0).stages[sysc.name]
    assert E.cpu == pytest.approx(2 * law_value(law, {"n": 32.0}))
    assert E.mem == pytest.approx(2 * law_value(law, {"n": 32.0}, "mem"))
    assert estimate(P3, factor=1.0).stages[r3.name].cpu > 0
    # the response: the scene's load table builds the class, and the cache stores and reads it back
    load = make_load(sc.loads[0])
    assert isinstance(load, ScaledForce) and load.scale == 3.0 and load.boundary == Periodic()
    assert decode(*encode(load)) == load


def test_a_field_added_to_an_existing_load_needs_no_other_edit(registry):
    """A field added to PointForce's dataclass (here: the class replaced by one with the field) is a scene key."""

    @dataclass(frozen=True)
    class PointForceWithLabel(PointForce):
        label: str = "none"

    registry["point_force"] = PointForceWithLabel
    assert "loads.point_force.label" in schema_keys()
    sc = parse_scene(_scene({"type": "point_force", "label": "a"}))
    assert sc.loads[0]["label"] == "a"
    (resp,) = [s for s in plan(sc).stages.values() if s.kind == "response"]
    assert resp.params["load"]["label"] == "a"
    assert make_load(sc.loads[0]).label == "a"
    with pytest.raises(SceneError, match=r"loads\[0\]\.label: must be a string"):
        parse_scene(_scene({"type": "point_force", "label": 1}))


def test_every_registered_load_is_a_scene_type_with_its_fields():
    """The registry and the schema agree, field for field (no hand-kept mirror to drift)."""
    keys = set(schema_keys())
    for kind, cls in LOADS.items():
        for f in dataclasses.fields(cls):
            assert f"loads.{kind}.{f.name}" in keys, (kind, f.name)
    assert {k.split(".")[1] for k in keys if k.startswith("loads.")} == set(LOADS)


def test_boundaries_are_objects_converted_once():
    """Strings enter at the edges and become objects; the object decides what is held."""
    ld = make_load({"type": "dipole", "boundary": "clamped", "clamp_radius": 3.0})
    assert ld.boundary == Clamped(3.0) and ld.clamp_radius == 3.0 and ld.boundary.held
    assert PointForce(boundary=Clamped(2.5)).clamp_radius == 2.5
    assert PointForce(boundary="periodic").boundary is not None and not PointForce(boundary="periodic").boundary.held
    assert set(BOUNDARIES) == {"clamped", "periodic"}
    with pytest.raises(ValueError, match="boundary must be one of"):
        PointForce(boundary="open")
    with pytest.raises(ValueError, match="clamp_radius applies to"):
        PointForce(boundary="periodic", clamp_radius=2.0)
    with pytest.raises(ValueError, match="differs from the radius"):
        PointForce(boundary=Clamped(2.0), clamp_radius=3.0)
    assert np.isfinite(PointForce(boundary=Clamped(2.0), clamp_radius=2.0).clamp_radius)


def test_one_stage_registry_keys_orders_and_sizes_every_stage(tmp_path, monkeypatch):
    """Each stage kind of the registry carries its planner keys and its cost sizes: a scene asking for
    every observable plans every kind, in registry order, each sized by a law of costs.json with
    every size variable that law reads."""
    from granresp.workflow.costs import cost_laws
    from granresp.workflow.observables import OBSERVABLES
    from granresp.workflow.stages import STAGES

    monkeypatch.chdir(tmp_path)
    loads = [
        {"type": "simple_shear"},
        {"type": "point_force", "boundary": "periodic"},
        {"type": "inflation"},
        {"type": "dipole", "boundary": "periodic"},
    ]
    d = _scene(loads[0], obs={k: True for k in OBSERVABLES})
    d["loads"] = loads
    P = plan(parse_scene(d))
    assert P.kinds() == set(STAGES)
    per_packing = [k for k, sd in STAGES.items() if sd.scope == "packing"]
    seen = [st.kind for st in P.stages.values() if st.label == P.units[0].label]
    assert sorted(set(seen), key=seen.index) == per_packing  # planned in registry order
    laws = cost_laws()["laws"]
    for st in P.stages.values():
        law, sizes = stage_sizes(P, st)
        assert law in laws, (st.name, law)
        assert set(laws[law]["vars"]) <= set(sizes), (st.name, law, sizes)


def _readme_rows(section: str) -> list[str]:
    from granresp.workflow.scene import SCENES

    text = (SCENES / "README.md").read_text()
    part = text.split(section, 1)[1].split("\n### ", 1)[0]
    return [ln for ln in part.splitlines() if ln.startswith("| `")]


def test_the_scene_readme_documents_every_load_and_observable_key():
    """The schema is derived; its documentation is checked against it (a key added to a class and not
    to ``granresp/scenes/README.md`` fails here, naming the key)."""
    from granresp.workflow.observables import OBSERVABLES, option_keys
    from granresp.workflow.scene import load_keys

    missing = []
    rows = _readme_rows("### `[[loads]]`")
    for kind in LOADS:
        row = next((r for r in rows if f"`{kind}`" in r.split("|")[1]), None)
        if row is None:
            missing.append(f"loads type {kind}")
            continue
        missing += [
            f"loads.{kind}.{k}" for k in load_keys(kind) if k not in ("type", "prestress") and f"`{k}`" not in row
        ]
    rows = _readme_rows("### `[observables]`")
    for name in OBSERVABLES:
        row = next((r for r in rows if r.split("|")[1].strip() == f"`{name}`"), None)
        if row is None:
            missing.append(f"observables.{name}")
            continue
        cell = row.split("|")[2]
        if "as `point_fit`" in cell:  # documented by reference: must have the very same options
            missing += [f"observables.{name} (options differ from point_fit's)"] * (
                option_keys(name) != option_keys("point_fit")
            )
        else:
            missing += [f"observables.{name}.{k}" for k in option_keys(name) if f"`{k}`" not in cell]
    assert missing == []


NEW_LOAD = '''"""A uniform force on every grain within ``radius`` of a grain: a body force on a sub-region."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..boundary import Boundary
from ..geometry import distances_from_point
from .base import local_response
from .local import PARTICLE_RANGE, LocalLoad, boundary_field, clamp_radius_field


@dataclass(frozen=True)
class RegionForce(LocalLoad, kind="region_force"):
    particle: int | None = field(default=None, metadata={"range": PARTICLE_RANGE})
    force: tuple = field(default=(0.0, -1.0), metadata={"scene": "vec2"})
    radius: float = 2.0
    boundary: Boundary | str = boundary_field()
    clamp_radius: float | None = clamp_radius_field()

    def right_hand_side(self, packing, system, site, prestress):
        r = np.sqrt((distances_from_point(packing, packing.positions[site.index]) ** 2).sum(axis=1))
        b = np.zeros((packing.n, 2))
        b[(r <= self.radius) & system.free] = self.force
        if not self.boundary.held:
            b[system.free] -= b[system.free].sum(axis=0) / system.n_free
        return b[system.free].ravel()

    def response(self, packing, system, site, solution, info, prestress):
        return local_response(self, packing, system, solution, info, prestress)
'''

CHECK_NEW_LOAD = """
from granresp.response.loads import LOADS, make_load
from granresp.workflow.planner import plan
from granresp.workflow.scene import parse_scene, schema_keys
assert "region_force" in LOADS and "loads.region_force.radius" in schema_keys()
d = {"packings": {"n": 32, "pressures": [1e-1]}, "observables": {"alpha": {}},
     "loads": [{"type": "region_force", "radius": 0.01, "boundary": "periodic"}]}
sc = parse_scene(d)
(st,) = [s for s in plan(sc).stages.values() if s.kind == "response"]
assert st.params["load"]["radius"] == 0.01 and make_load(sc.loads[0]).radius == 0.01
print("ok")
"""


def test_a_new_load_is_one_module(tmp_path, registry, jammed_small):
    """A copy of the package with one file added to ``granresp/response/loads/`` and no other edit: the
    new load is a scene type and planned with its field in the key (in a fresh interpreter, which
    discovers the module); and the module responds (loaded here into the real package: a region of
    one grain is the point force, to round-off)."""
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    import granresp

    src = Path(granresp.__file__).resolve().parent
    shutil.copytree(src, tmp_path / "granresp", ignore=shutil.ignore_patterns("__pycache__"))
    (tmp_path / "granresp" / "response" / "loads" / "region_force.py").write_text(NEW_LOAD)
    env = {**__import__("os").environ, "PYTHONPATH": f"{tmp_path}:{src.parent}"}
    run = subprocess.run([sys.executable, "-c", CHECK_NEW_LOAD], cwd=tmp_path, env=env, capture_output=True, text=True)
    assert run.returncode == 0 and run.stdout.strip() == "ok", run.stdout[-2000:] + run.stderr[-4000:]

    import importlib.util

    spec = importlib.util.spec_from_file_location(
        "granresp.response.loads.region_force", tmp_path / "granresp" / "response" / "loads" / "region_force.py"
    )
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    try:
        spec.loader.exec_module(module)
        ld = make_load({"type": "region_force", "radius": 0.01, "boundary": "periodic"})
        assert isinstance(ld, module.RegionForce)
        from granresp.response.loads import respond

        r = respond(jammed_small, ld)
        q = respond(jammed_small, PointForce(boundary="periodic"))
        assert np.abs(r.u - q.u).max() <= 1e-12 * np.abs(q.u).max()
        r3 = respond(jammed_small, make_load({"type": "region_force", "radius": 3.0, "boundary": "periodic"}))
        assert np.abs(r3.u - q.u).max() > 1e-3 * np.abs(q.u).max()  # a wider region is another load
    finally:
        sys.modules.pop("granresp.response.loads.region_force", None)


def test_every_load_module_is_in_the_code_fingerprint_of_the_responses():
    """The loads are discovered, not imported by name: the registry names its package as its
    registrants (``__registrants__ = ("granresp.response.loads.*",)``), so that editing any load's
    module changes the cache keys of the stages that respond to loads."""
    import pkgutil

    import granresp.response.loads as pkg
    from granresp.workflow.fingerprint import module_closure

    modules = {f"{pkg.__name__}.{m.name}" for m in pkgutil.iter_modules(pkg.__path__)}
    assert {f"{pkg.__name__}.{cls.__module__.rsplit('.', 1)[1]}" for cls in LOADS.values()} <= modules
    for stage_module in ("granresp.workflow.stages", "granresp.response.loads.base"):
        closure, _ = module_closure(stage_module)
        assert modules <= closure, sorted(modules - closure)

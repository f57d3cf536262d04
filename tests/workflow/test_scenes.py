"""Scenes: validation, planner, cache, run (tiny packings)."""

import json
import textwrap

import numpy as np
import pytest

import granresp
from granresp.cli import main
from granresp.workflow.planner import plan
from granresp.workflow.scene import SceneError, builtin_scenes, load_scene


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


@pytest.mark.parametrize(
    "body, path, allowed",
    [
        (
            "[packings]\nn = 32\npressures = [1e-2]\nsize = 3\n[observables]\nmoduli = true\n",
            "packings.size",
            "allowed:",
        ),
        ('[packings]\nn = "many"\npressures = [1e-2]\n[observables]\nmoduli = true\n', "packings.n", "an integer"),
        (
            '[packings]\nn = 32\npressures = [1e-2]\nlaw = "lj"\n[observables]\nmoduli = true\n',
            "packings.law",
            "'hertz'",
        ),
        (
            '[packings]\nn = 32\npressures = [1e-2]\n[[loads]]\ntype = "point_force"\ndR = 1.0\n[observables]\n'
            "alpha = true\n",
            "loads[0].dR",
            "force",
        ),
        (
            '[packings]\nn = 32\npressures = [1e-2]\n[[loads]]\ntype = "twist"\n[observables]\nalpha = true\n',
            "loads[0].type",
            "'inflation'",
        ),
        ("[packings]\nn = 32\npressures = [1e-2]\n[observables]\nrings = true\n", "observables.rings", "inflation"),
        (
            '[packings]\nn = 32\npressures = [1e-2]\n[[loads]]\ntype = "inflation"\n[observables]\n'
            'rings = { spacing = "cubic" }\n',
            "observables.rings.spacing",
            "'log'",
        ),
        (
            "[scene]\ncache = 3\n[packings]\nn = 32\npressures = [1e-2]\n[observables]\nmoduli = true\n",
            "scene.cache",
            "string",
        ),
        (
            '[packings]\nn = 32\npressures = [1e-2]\nfiles = ["a.npz"]\n[observables]\nmoduli = true\n',
            "packings.",
            "cannot be combined",
        ),
        ("[packings]\nn = 32\npressures = [1e-2]\n[observables]\nmoduli = 3\n", "observables.moduli", "true/false"),
        ("[packings]\nn = 32\npressures = [1e-2]\n[observables]\n", "observables", "at least one"),
        ("[packings]\nn = 32\npressures = [1e-2]\n[observables]\nalpha = true\n", "observables.alpha", "loads"),
        ("[packings]\nn = 32\npressures = [-1e-2]\n[observables]\nmoduli = true\n", "packings.pressures", "> 0"),
        ("[packing]\nn = 32\n", "packing", "allowed"),
    ],
)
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
    dist = _kinds(
        '[[loads]]\ntype = "simple_shear"\n[[loads]]\ntype = "compression"\n'
        "[observables]\nalpha = true\nu_perp = true\n",
        tmp_path,
    )
    assert dist == {"packing", "contacts", "system", "response", "plot"}
    rings = _kinds('[[loads]]\ntype = "inflation"\n[observables]\nrings = true\n', tmp_path)
    assert rings == {"packing", "contacts", "system", "response", "rings", "plot"}
    fields = _kinds('[[loads]]\ntype = "point_force"\n[observables]\nfields = true\n', tmp_path)
    assert fields == {"packing", "contacts", "system", "response", "coarse"}
    fit = _kinds('[[loads]]\ntype = "point_force"\n[observables]\npoint_fit = true\n', tmp_path)
    assert fit == {"packing", "fe_fit"}


def test_one_system_per_packing_serves_all_loads(tmp_path):
    P = plan(
        load_scene(
            write(
                tmp_path,
                BASE.format(out=tmp_path / "o") + '[[loads]]\ntype = "simple_shear"\n'
                '[[loads]]\ntype = "compression"\n[[loads]]\ntype = "pure_shear"\n'
                "[observables]\nalpha = true\nmoduli = true\n",
            )
        )
    )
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


# ------------------------------------------------------------------ running (tiny packings)
from granresp.workflow.cache import Cache  # noqa: E402
from granresp.workflow.runner import run_scene  # noqa: E402

RUN = """
[scene]
name = "tiny"
output = "{out}"
[packings]
n = 32
pressures = [1e-1, 3e-2]
realisations = {reps}
[[loads]]
type = "simple_shear"
[[loads]]
type = "inflation"
boundary = "periodic"
[observables]
{obs}
"""
OBS_ALL = (
    "moduli = true\ndelta_z = true\nalpha = true\nu_perp = true\nrings = { bins = 6 }\n"
    'fields = { grid = 6, loads = ["simple_shear"] }'
)


def _scene(tmp_path, out, obs=OBS_ALL, reps=2):
    return load_scene(write(tmp_path, RUN.format(out=out, obs=obs, reps=reps), name=f"{Path(out).name}.toml"))


from pathlib import Path  # noqa: E402


def test_moduli_only_run_executes_minimal_stages(tmp_path):
    sc = _scene(tmp_path, tmp_path / "m", obs="moduli = true", reps=1)
    r = run_scene(sc, workers=1, quiet=True)
    assert r.executed_kinds == {"packing", "contacts", "system", "moduli", "plot"}
    assert all(k not in r.executed_kinds for k in ("coarse", "fe_fit", "response"))
    vals = r.results["values"]["packings"]
    # the values are those of the API on the same packings (a sign test, K > G > 0, would
    # depend on the packing a seed gives: fixed-cell N = 32 packings can have G < 0)
    for v in vals.values():
        pk = granresp.jam(32, v["pressure_target"], seed=v["seed"])
        m, got = granresp.elastic_moduli(pk), v["moduli"]
        # the scene and the API state moduli in one unit, the pressure's (granresp.core.units)
        assert got["K"] == pytest.approx(m.K, rel=1e-9) and got["G"] == pytest.approx(m.G, rel=1e-9)
        assert got["pressure"] == pytest.approx(pk.reduced_pressure, rel=1e-9)
        assert got["K"] / got["pressure"] == pytest.approx(m.K / pk.reduced_pressure, rel=1e-9)
    assert r.report.exists() and (tmp_path / "m" / "figures" / "moduli.pdf").exists()


def test_distributions_never_touch_continuum(tmp_path):
    sc = _scene(tmp_path, tmp_path / "d", obs="alpha = true\nu_perp = true", reps=1)
    r = run_scene(sc, workers=1, quiet=True)
    assert r.executed_kinds == {"packing", "contacts", "system", "response", "plot"}
    d = r.results["values"]["distributions"]
    assert set(d) == {"simple_shear/p=1e-01", "simple_shear/p=3e-02", "inflation/p=1e-01", "inflation/p=3e-02"}
    assert np.load(tmp_path / "d" / r.results["files"]["arrays/simple_shear/p=1e-01"])["alpha"].size > 10


def _values(r):
    return json.loads(json.dumps(r.results["values"]))


def test_rerun_executes_nothing_and_resume_after_kill(tmp_path):
    full = run_scene(_scene(tmp_path, tmp_path / "full"), workers=1, quiet=True)
    assert {"rings", "coarse", "response", "moduli"} <= full.executed_kinds
    assert (tmp_path / "full" / "fields").glob("*.vtu")
    again = run_scene(_scene(tmp_path, tmp_path / "full"), workers=1, quiet=True)
    assert again.executed == []
    assert _values(again) == _values(full)
    # a run killed after 2 of 4 packings, then resumed
    sc = _scene(tmp_path, tmp_path / "killed")
    with pytest.raises(KeyboardInterrupt):
        run_scene(sc, workers=1, quiet=True, _interrupt_after=2)
    assert not (tmp_path / "killed" / "results.json").exists()
    resumed = run_scene(sc, workers=1, quiet=True)
    packings = [n for n, _ in resumed.executed if n.endswith("/packing")]
    assert len(packings) == 2  # only the two packings the killed run had not finished
    assert _values(resumed) == _values(full)
    # a truncated cache entry is detected and recomputed (and nothing else)
    cache = Cache(tmp_path / "full" / "cache")
    victim = sorted((cache.root / "moduli").glob("*.npz"))[0]
    victim.write_bytes(victim.read_bytes()[:40])
    tmpfiles = list(cache.root.rglob("*.tmp"))
    assert tmpfiles == []
    third = run_scene(_scene(tmp_path, tmp_path / "full"), workers=1, quiet=True)
    assert [n.rsplit("/", 1)[1] for n, _ in third.executed] == ["system", "moduli"]
    assert _values(third) == _values(full)


def test_local_pool_matches_serial(tmp_path):
    obs = "moduli = true\nalpha = true"
    serial = run_scene(_scene(tmp_path, tmp_path / "s", obs=obs, reps=1), workers=1, quiet=True)
    pool = run_scene(_scene(tmp_path, tmp_path / "p", obs=obs, reps=1), workers=2, quiet=True)
    assert len(pool.executed) == len(serial.executed)
    assert _values(pool) == _values(serial)


def test_dask_local_cluster_matches_local_pool(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    obs = "moduli = true\nalpha = true"
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, host="127.0.0.1", processes=True, dashboard_address=None
    ) as cluster:
        dask = run_scene(
            _scene(tmp_path, tmp_path / "dk", obs=obs, reps=1), scheduler=cluster.scheduler_address, quiet=True
        )
    pool = run_scene(_scene(tmp_path, tmp_path / "pl", obs=obs, reps=1), workers=2, quiet=True)
    assert _values(dask) == _values(pool)
    assert "dask" in dask.results["provenance"]["run"]["workers"]


def test_cli_run_twice(tmp_path, capsys):
    f = write(tmp_path, RUN.format(out=tmp_path / "c", obs="delta_z = true", reps=1))
    assert main(["-q", "run", str(f), "--workers", "1"]) == 0
    assert capsys.readouterr().out.strip().endswith("report.md")
    assert main(["-q", "run", str(f), "--workers", "1"]) == 0
    res = json.loads((tmp_path / "c" / "results.json").read_text())
    assert res["provenance"]["run"]["executed_stages"] == 0
    assert main(["plan", str(f)]) == 0
    assert "cached 2/2" in capsys.readouterr().out


def test_system_factorised_once_per_packing_for_all_loads(tmp_path):
    import granresp
    from granresp.workflow import stages

    sc = _scene(tmp_path, tmp_path / "f", obs="moduli = true\nalpha = true", reps=1)
    P = plan(sc)
    st = P.stages["p=1e-01/s0/system"]
    assert {ld["name"] for ld in st.params["loads"]} == {"simple_shear", "inflation"}
    pk = granresp.jam(32, 1e-1, seed=0)
    systems = stages.run_system(pk, sc.physics, st.params["loads"], st.params["moduli"])
    assert len(systems) == 1  # moduli, shear and periodic inflation share one factorisation
    stages.run_moduli(pk, sc.physics)
    for ld in st.params["loads"]:
        stages.run_response(pk, ld, sc.physics)
    assert len(pk.__dict__["_linear_systems"]) == 1


def test_shear_stabilised_packings_from_a_scene(tmp_path):
    import warnings

    body = RUN.format(out=tmp_path / "s", obs="moduli = true", reps=1).replace(
        "realisations = 1", 'realisations = 1\nbox = "shear"'
    )
    sc = load_scene(write(tmp_path, body, name="s.toml"))
    assert sc.packings["box"] == "shear"
    with warnings.catch_warnings():
        warnings.simplefilter("error", granresp.ShearUnstableWarning)  # every packing must be stable to shear
        r = run_scene(sc, workers=1, quiet=True)
    for v in r.results["values"]["packings"].values():
        assert v["moduli"]["G"] > 0
    # the default keeps the fixed-shape packings (and their cache keys)
    assert (
        load_scene(
            write(tmp_path, RUN.format(out=tmp_path / "i", obs="moduli = true", reps=1), name="i.toml")
        ).packings["box"]
        == "isotropic"
    )
    with pytest.raises(SceneError, match="packings.box"):
        load_scene(write(tmp_path, body.replace('box = "shear"', 'box = "free"'), name="b.toml"))
    periodic_fit = body.replace('type = "inflation"', 'type = "point_force"').replace(
        "moduli = true", "point_fit = true"
    )
    with pytest.raises(SceneError, match="rectangular"):
        load_scene(write(tmp_path, periodic_fit, name="f.toml"))


LADDER = """
[scene]
name = "ladder-{tag}"
output = "{out}"
cache = "{cache}"
[packings]
n = 48
pressures = [{p}]
realisations = 2
[observables]
moduli = true
"""


def test_shared_cache_reuses_ladder_rungs_bit_identically(tmp_path, monkeypatch):
    """jam(n, 1e-4) passes through jam(n, 1e-3): with one cache, scenes share the rungs."""
    import granresp.workflow.stages as S  # the stage looks jam_series up in its module
    from granresp.workflow.stages import packing_from_state

    cache = tmp_path / "shared"

    def scene(tag, p):
        return load_scene(
            write(tmp_path, LADDER.format(tag=tag, out=tmp_path / tag, cache=cache, p=p), name=f"{tag}.toml")
        )

    low = scene("low", "1e-4")
    assert low.cache_dir == cache
    run_scene(low, workers=1, quiet=True)
    # the 1e-3 rungs were cached on the way: a 1e-3 scene jams nothing
    r = run_scene(scene("high", "1e-3"), workers=1, quiet=True)
    assert "packing" not in r.executed_kinds and "moduli" in r.executed_kinds
    # a deeper scene continues the cached 1e-4 rung: no jam from scratch
    calls = []
    monkeypatch.setattr(S, "jam_series", lambda *a, **k: calls.append(a) or pytest.fail("jammed from scratch"))
    deep = run_scene(scene("deep", "1e-5"), workers=1, quiet=True)
    assert "packing" in deep.executed_kinds and not calls
    monkeypatch.undo()
    P = plan(scene("deep", "1e-5"))
    for st in (s for s in P.stages.values() if s.kind == "packing"):
        got = packing_from_state(Cache(cache).get("packing", st.key)[1])
        ref = granresp.jam(48, 1e-5, seed=st.params["seed"])
        assert np.array_equal(got.positions, ref.positions) and np.array_equal(got.box, ref.box)
    # without a shared cache each scene keeps its own (default <output>/cache)
    body = LADDER.format(tag="own", out=tmp_path / "own", cache="", p="1e-3").replace('cache = ""\n', "")
    assert load_scene(write(tmp_path, body, name="own.toml")).cache_dir == tmp_path / "own" / "cache"


def test_a_stage_revision_invalidates_that_stage_and_its_dependents_only(tmp_path, monkeypatch):
    import dataclasses

    import granresp.workflow.stages as S
    from granresp.workflow.cache import stage_key

    sc = _scene(tmp_path, tmp_path / "rev")
    before = {n: s.key for n, s in plan(sc).stages.items()}
    st = next(s for s in plan(sc).stages.values() if s.kind == "packing")
    assert st.key == stage_key("packing", st.params, [], S.stage_fingerprint("packing"))  # revision 1 adds nothing
    monkeypatch.setitem(S.STAGES, "response", dataclasses.replace(S.STAGES["response"], revision=7))
    after = {n: s.key for n, s in plan(sc).stages.items()}
    changed = {n.rsplit("/", 1)[-1].split(":")[0] for n in before if before[n] != after[n]}
    assert changed == {"response", "rings", "coarse", "plot"}


def test_a_changed_contact_law_source_changes_every_stage_key(tmp_path, monkeypatch):
    """A law reaches the stages as an object, which the fingerprint's name graph does not follow: a law
    edited (its formula, a constant such as the exponential law's contact floor) would have been
    served from a stale cache. The laws' source hash is in every stage's fingerprint."""
    import granresp.workflow.stages as S

    sc = _scene(tmp_path, tmp_path / "laws")
    before = {n: s.key for n, s in plan(sc).stages.items()}
    monkeypatch.setattr(S, "LAWS_SOURCE_HASH", "0" * 64)
    S.stage_fingerprint.cache_clear()  # memoised per process
    try:
        after = {n: s.key for n, s in plan(sc).stages.items()}
    finally:
        monkeypatch.undo()
        S.stage_fingerprint.cache_clear()
    assert before.keys() == after.keys() and all(before[n] != after[n] for n in before)
    assert {n: s.key for n, s in plan(sc).stages.items()} == before


# ------------------------------------------------------------------ observables.moduli.prestress_off
PRESTRESS_OFF = """
[scene]
name = "unstressed"
output = "{out}"
cache = "{cache}"
[packings]
n = 64
pressures = [1e-2]
[[loads]]
type = "simple_shear"
[observables]
moduli = {{ prestress_off = {off} }}
alpha = true
"""


def _unstressed_moduli_by_hand(pk):
    """(K, G) of the unstressed network from a dense Hessian built here (no linear_system, no solver)."""
    from granresp.linalg.hessian import born_matrix, dof_index, dynamical_matrix, strain_coupling
    from granresp.response.moduli import tensor_from_voigt

    c, dof = pk.backbone, dof_index(~np.asarray(pk.rattlers))
    H = dynamical_matrix(c, dof, prestress=False).toarray()
    Xi = strain_coupling(c, dof, prestress=False)
    X = np.linalg.lstsq(H, Xi, rcond=None)[0]  # the two translations are H's null space; Xi is orthogonal to it
    C = tensor_from_voigt((born_matrix(c, prestress=False) - Xi.T @ X) / pk.area) / pk.units.stress
    K = (C[0, 0, 0, 0] + C[1, 1, 1, 1] + 2 * C[0, 0, 1, 1]) / 4
    G = ((C[0, 0, 0, 0] + C[1, 1, 1, 1] - 2 * C[0, 0, 1, 1]) / 4 + C[0, 1, 0, 1]) / 2
    return K, G


def test_prestress_off_gives_the_unstressed_moduli_and_is_keyed(tmp_path):
    cache = tmp_path / "cache"

    def scene(off):
        body = PRESTRESS_OFF.format(out=tmp_path / off, cache=cache, off=off)
        return load_scene(write(tmp_path, body, name=f"{off}.toml"))

    on, off = scene("false"), scene("true")
    P_on, P_off = plan(on), plan(off)
    key = {n: (P_on.stages[n].key, P_off.stages[n].key) for n in P_on.stages}
    # toggling it recomputes the moduli (and what reads them), not the packing or the load's response
    assert key["p=1e-02/s0/moduli"][0] != key["p=1e-02/s0/moduli"][1]
    assert P_off.stages["p=1e-02/s0/moduli"].params["prestress"] is False
    for n in ("p=1e-02/s0/packing", "p=1e-02/s0/contacts", "p=1e-02/s0/response:simple_shear"):
        assert key[n][0] == key[n][1], n
    assert P_on.stages["p=1e-02/s0/moduli"].params == {"prestress": True, "solver": "auto"}  # the old key
    r_on = run_scene(on, workers=1, quiet=True)
    r_off = run_scene(off, workers=1, quiet=True)
    assert "moduli" in r_off.executed_kinds and "packing" not in r_off.executed_kinds  # shared cache
    m_on = r_on.results["values"]["packings"]["p=1e-02/s0"]
    m_off = r_off.results["values"]["packings"]["p=1e-02/s0"]
    assert m_on["moduli_prestress"] is True and m_off["moduli_prestress"] is False
    pk = granresp.jam(64, 1e-2, seed=0)
    K, G = _unstressed_moduli_by_hand(pk)
    assert m_off["moduli"]["K"] == pytest.approx(K, rel=1e-10, abs=1e-10 * abs(K))
    assert m_off["moduli"]["G"] == pytest.approx(G, rel=1e-10, abs=1e-10 * abs(K))
    api = granresp.elastic_moduli(pk, prestress=False)
    assert m_off["moduli"]["K"] == pytest.approx(api.K, rel=1e-10)
    assert m_off["moduli"]["G"] == pytest.approx(api.G, rel=1e-10, abs=1e-10 * abs(api.K))
    # the prestress matters at p = 1e-2: the -(f/r) u_perp^2 term is not round-off
    assert abs(m_on["moduli"]["G"] - m_off["moduli"]["G"]) > 1e-3 * abs(m_on["moduli"]["K"])
    assert m_on["moduli"]["G"] == pytest.approx(granresp.elastic_moduli(pk).G, rel=1e-9)
    # the load keeps [physics] prestress: its response is the prestressed one in both scenes
    assert "response" not in r_off.executed_kinds
    assert "unstressed network" in r_off.report.read_text() and "unstressed network" not in r_on.report.read_text()


# ------------------------------------------------------------------ no NaN in a scene's outputs (issue 28)
def _strict_json(path):
    def refuse(c):
        raise AssertionError(f"{c} in {path}")

    return json.loads(path.read_text(), parse_constant=refuse)


def test_the_fields_scene_report_has_no_nan(tmp_path):
    import re

    from granresp.workflow.scene import SCENES

    sc = load_scene(SCENES / "fields.toml", override={"packings": {"n": 32}, "scene": {"output": str(tmp_path / "f")}})
    r = run_scene(sc, workers=1, quiet=True)
    text = r.report.read_text()
    assert not re.search(r"\bnan\b", text, re.I), text
    (row,) = [ln for ln in text.splitlines() if ln.startswith("| p=1e-02/s0 |")]
    assert row.endswith("| —¹ | —¹ | —¹ |")  # K, G and the shear stability: not computed by this scene
    assert "¹ not computed by this scene" in text
    _strict_json(tmp_path / "f" / "results.json")


def test_undefined_values_are_null_with_a_reason_in_results_json(tmp_path):
    from granresp.workflow.report import _accuracy_json, _fit_values, _packing_table

    fit = _fit_values({"K": 1.0, "K_ci": [np.nan, np.nan], "residual": {"stress_noise": np.nan}, "files": []})
    assert fit["K_ci"] == [None, None] and fit["residual"]["stress_noise"] is None and fit["null_reason"]
    block = {
        "reached": {"moduli_K": {"p=1e-01": {"value": 0.0, "half_width": np.inf, "target": 0.1, "met": False}}},
        "finite_size": {"p=1e-01": {"delta_z": -0.1, "L": 5.0, "l_star_over_L": np.inf, "warn": True}},
    }
    b = _accuracy_json(block)
    r = b["reached"]["moduli_K"]["p=1e-01"]
    assert r["half_width"] is None and r["half_width_reason"] and block["reached"]["moduli_K"]["p=1e-01"]["half_width"]
    assert (
        b["finite_size"]["p=1e-01"]["l_star_over_L"] is None
        and "Δz" in b["finite_size"]["p=1e-01"]["l_star_over_L_reason"]
    )
    json.loads(granresp.core.jsonio.dumps(b))  # strict: would raise on a NaN left
    # a contacts row with no finite G: "—" and a footnote
    sc = _scene(tmp_path, tmp_path / "t", obs="moduli = true", reps=1)
    values = {"packings": {"a": {"reduced_pressure": 0.1, "z": 4.2, "delta_z": 0.2, "n_rattlers": 0,
                                 "moduli": {"K": 1.0, "G": float("nan")}, "stable_to_shear": True}}}  # fmt: skip
    text = "\n".join(_packing_table(sc, values, "u"))
    assert "nan" not in text and "| 1 | —³ | yes |" in text and "³ undefined" in text


def test_a_point_fit_target_without_a_bootstrap_is_refused(tmp_path):
    # with n_bootstrap = 0 the fit has no interval (NaN before issue 28, null now): no half-width to reach
    body = (
        BASE.format(out=tmp_path / "o")
        + '[[loads]]\ntype = "point_force"\nboundary = "periodic"\n'
        + "[observables]\npoint_fit = { n_bootstrap = 0 }\n[accuracy]\npoint_fit_K = 0.1\n"
    )
    with pytest.raises(SceneError, match=r"accuracy.point_fit_K: .*n_bootstrap >= 1"):
        load_scene(write(tmp_path, body))


def test_a_scene_report_states_the_law_with_every_parameter_it_jammed_with(tmp_path):
    f = write(
        tmp_path,
        f"""[scene]
output = "{tmp_path / "o"}"
[packings]
n = 64
pressures = [0.1]
realisations = 1
law = "exponential"
beta = 3.0
delta_ref = 0.08
[observables]
delta_z = true
""",
    )
    run_scene(load_scene(f), workers=1, quiet=True)
    report = (tmp_path / "o" / "report.md").read_text()
    assert "contact law exponential (beta = 3, epsilon = 1, delta_ref = 0.08);" in report
    (row,) = json.loads((tmp_path / "o" / "results.json").read_text())["values"]["packings"].values()
    assert row["law_params"] == {"beta": 3.0, "epsilon": 1.0, "delta_ref": 0.08}

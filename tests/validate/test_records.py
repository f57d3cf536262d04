import numpy as np
import pytest

from granresp.validate.records import merge_records
from granresp.validate.scale_analysis import PEAK_WINDOW


def _one(n, dz, clamp, half):
    return {
        "n": n,
        "delta_z": [dz],
        "x": np.array([dz, 2 * dz]),
        "correlation": {"dipole": [dz]},
        "clamp_radius": clamp,
        "half_side": half,
        "peak_window": {"dipole": 0.0, "dipole_clamped": 0.0},
        "cost": {"packing": 1.0},
    }


def test_merge_records_concatenates_realisations_and_takes_the_smallest_windows():
    d = merge_records([_one(300, 0.1, 7.0, 9.0), _one(300, 0.2, 6.0, 10.0)])
    assert d["delta_z"] == [0.1, 0.2] and d["correlation"]["dipole"] == [0.1, 0.2]
    np.testing.assert_array_equal(d["x"], [0.1, 0.2, 0.2, 0.4])
    assert (d["clamp_radius"], d["half_side"]) == (6.0, 9.0)
    assert d["peak_window"] == {"dipole": PEAK_WINDOW * 9.0, "dipole_clamped": PEAK_WINDOW * 6.0}
    assert "cost" not in d and d["costs"] == [{"packing": 1.0}] * 2


def test_merge_records_refuses_nothing_and_mixed_sizes():
    with pytest.raises(ValueError, match="at least one"):
        merge_records([])
    with pytest.raises(ValueError, match="different N"):
        merge_records([_one(300, 0.1, 7.0, 9.0), _one(600, 0.1, 7.0, 9.0)])


def test_bulk_records_stack_the_compliance_and_average_its_wavelengths():
    def one(lam, ratio, res, half):
        return {
            "n": 512,
            "delta_z": np.array([0.3]),
            "compliance": {"T": {"wavelength": np.array(lam), "ratio": np.array([ratio])}},
            "compliance_residual": res,
            "half_side": half,
            "peak_window": 0.0,
        }

    d = merge_records([one([10.0, 5.0], [1.0, 0.9], 1e-9, 11.0), one([12.0, 6.0], [1.0, 0.8], 1e-8, 12.0)])
    np.testing.assert_array_equal(d["compliance"]["T"]["wavelength"], [11.0, 5.5])
    np.testing.assert_array_equal(d["compliance"]["T"]["ratio"], [[1.0, 0.9], [1.0, 0.8]])
    assert d["compliance_residual"] == 1e-8 and d["peak_window"] == PEAK_WINDOW * 11.0
    with pytest.raises(ValueError, match="different kinds"):
        merge_records([one([10.0], [1.0], 0.0, 1.0), _one(512, 0.1, 7.0, 9.0)])


def test_cache_prune_keeps_the_records_current_code_reads(tmp_path, capsys):
    from granresp.cli import main
    from granresp.validate.records import BULK_KIND, KIND, record_versions
    from granresp.workflow.cache import Cache

    v = record_versions()
    keep = Cache(tmp_path).put(KIND, "1" * 32, _one(300, 0.1, 7.0, 9.0), lineage={KIND: v[KIND]})
    keep_b = Cache(tmp_path).put(BULK_KIND, "2" * 32, {"n": 300}, lineage={BULK_KIND: v[BULK_KIND]})
    old = Cache(tmp_path).put(KIND, "3" * 32, _one(300, 0.1, 7.0, 9.0), lineage={KIND: "0" * 24})
    assert main(["cache", "prune", str(tmp_path)]) == 0
    assert "other lengths_record code" in capsys.readouterr().out
    assert keep.exists() and keep_b.exists() and not old.exists()


def test_a_record_is_read_for_its_own_plan_only_and_the_others_are_listed_stale(tmp_path):
    from granresp.validate.records import KIND, get_record, put_record, record_key, seed_scene, stale_records
    from granresp.validate.scale import lengths_scene
    from granresp.workflow.cache import Cache
    from granresp.workflow.planner import plan

    sc = lengths_scene(tmp_path / "out", tmp_path / "cache", 300, 1e-2, 1, 8, False)
    P0, P1 = plan(seed_scene(sc, 0)), plan(seed_scene(sc, 1))
    assert record_key(P0) != record_key(P1)  # another seed, another packing: another record
    store = tmp_path / "records"
    put_record(store, P0, _one(300, 0.1, 7.0, 9.0))
    assert get_record(store, P0)["delta_z"] == [0.1] and get_record(store, P1) is None
    other = Cache(store).put(KIND, "4" * 32, _one(300, 0.2, 7.0, 9.0), lineage={KIND: "0" * 24})
    assert stale_records(store, [P0]) == [other]


def test_the_records_rebuild_a_packing_as_the_stages_do_without_importing_them():
    from granresp.core.lattices import triangular_crystal
    from granresp.validate.data import _packing
    from granresp.workflow import fingerprint
    from granresp.workflow.stages import packing_from_state, packing_to_state

    state = packing_to_state(triangular_crystal(6, 4, jitter=0.01, seed=1, metadata={"source": "test"}))
    a, b = _packing(state), packing_from_state(state)
    assert type(a) is type(b)
    for name in ("positions", "radii", "box"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    for name in ("law", "alpha", "epsilon", "law_params", "metadata"):
        assert getattr(a, name) == getattr(b, name), name
    # so the records' code version does not cover the stage registry: a cost law's edit keeps them
    assert "granresp.workflow.stages" not in fingerprint.module_closure("granresp.validate.data")[0]


def test_the_cpu_table_leaves_out_a_realisation_an_earlier_sitting_partly_computed():
    from granresp.validate.records_report import _cpu

    costs = [
        {"packing": 10.0, "system": 2.0},
        {"plot": 1.0},
        {"system": 3.0},
        {"packing": 5.0, "system": 1.0, "plot": 3.0},
    ]
    assert _cpu({(1000, 1e-2): {"costs": costs}}, {}) == ["| lengths | 1000 | 1e-02 | 2 | 9 (6–12) |"]

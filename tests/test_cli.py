import json

import numpy as np

import granresp
from granresp.cli import main
from granresp.workflow.demo import run_demo


def test_jam_and_info(tmp_path, capsys):
    out = tmp_path / "p.npz"
    assert main(["-q", "jam", "32", "1e-2", str(out), "--seed", "3"]) == 0
    pk = granresp.Packing.load(out)
    assert abs(pk.reduced_pressure / 1e-2 - 1) < 1e-6
    assert main(["info", str(out), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["N"] == 32 and s["pressure"] == pk.pressure


def test_info_bad_file_exit_code(tmp_path, capsys):
    bad = tmp_path / "bad.npz"
    np.savez(bad, positions=np.zeros((3, 2)))
    assert main(["info", str(bad)]) == 2
    assert "lacks the required key 'radii'" in capsys.readouterr().err


def test_demo_writes_report_and_second_run_is_cached(tmp_path):
    out = tmp_path / "demo"
    report = run_demo(out=out, n=48, pressures=(1e-1, 1e-2), seeds=(0,), quiet=True, workers=1)
    assert report.exists() and (out / "figures" / "moduli.png").stat().st_size > 1000
    res = json.loads((out / "results.json").read_text())
    rows = list(res["values"]["packings"].values())
    assert len(rows) == 2 and all(r["moduli"]["K"] > r["moduli"]["G"] > 0 for r in rows)
    assert "Fitted exponents" in report.read_text()
    run_demo(out=out, n=48, pressures=(1e-1, 1e-2), seeds=(0,), quiet=True, workers=1)
    assert "executed 0 stage(s)" in report.read_text()
    # the demo's cache: every entry valid, and nothing for prune to remove
    assert main(["cache", "verify", str(out / "cache")]) == 0
    assert main(["cache", "prune", str(out / "cache")]) == 0
    run_demo(out=out, n=48, pressures=(1e-1, 1e-2), seeds=(0,), quiet=True, workers=1)
    assert "executed 0 stage(s)" in report.read_text()


def test_jam_shear_stabilised_box(tmp_path):
    import numpy as np

    import granresp

    out = tmp_path / "s.npz"
    assert main(["-q", "jam", "32", "1e-2", str(out), "--box", "shear"]) == 0
    pk = granresp.Packing.load(out)
    s = np.asarray(pk.stress)
    # the cell shape relaxes until the shear stress and the normal-stress difference vanish
    assert abs(s[0, 1]) <= 1e-12 * pk.pressure and abs(s[0, 0] - s[1, 1]) <= 1e-12 * pk.pressure
    assert granresp.elastic_moduli(pk).stable_to_shear

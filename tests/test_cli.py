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


def test_info_reads_the_law_of_a_lammps_file(tmp_path, capsys):
    """Issue 28: a Hertz packing written as LAMMPS data read back as ohern (residual 1.40)."""
    from granresp.core.lammps import write_lammps_data

    pk = granresp.jam(32, 1e-3, seed=1).replace(epsilon=2.0)
    path = tmp_path / "good.data"
    write_lammps_data(path, pk)
    assert main(["info", str(path), "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert (s["law"], s["alpha"], s["epsilon"]) == ("hertz", 2.5, 2.0)
    assert s["relative_residual"] < 1e-10 and s["reduced_pressure"] == pk.reduced_pressure
    assert s["units"]["reduced_pressure"] == s["reduced_pressure_unit"] == "E* <R>"
    # a file without the header: refused naming --law, read with it
    path.write_text(path.read_text().replace("# granresp law=hertz alpha=2.5 epsilon=2.0\n", ""))
    assert main(["info", str(path)]) == 2
    err = capsys.readouterr().err
    assert "carries no contact law" in err and "--law" in err and err.count("\n") == 1
    assert main(["info", str(path), "--law", "hertz", "--epsilon", "2", "--json"]) == 0
    s = json.loads(capsys.readouterr().out)
    assert s["law"] == "hertz" and s["relative_residual"] < 1e-10
    # a law that contradicts the file's: refused
    write_lammps_data(path, pk)
    assert main(["info", str(path), "--law", "ohern"]) == 2
    assert "conflict" in capsys.readouterr().err


def test_info_names_units_and_puts_reduced_quantities_first(tmp_path, capsys):
    out = tmp_path / "p.npz"
    granresp.jam(32, 1e-2, seed=3).save(out)
    assert main(["info", str(out)]) == 0
    lines = capsys.readouterr().out.splitlines()
    keys = [s.split()[0] for s in lines if not s.startswith("#")]
    assert keys.index("reduced_pressure") < keys.index("pressure") < keys.index("pressure_unit")
    row = {s.split()[0]: s for s in lines if not s.startswith("#")}
    assert row["reduced_pressure"].endswith("(E* <R>)")
    assert "internal" in row["pressure"] and "per E* <R>" in row["pressure_unit"]
    assert any(s.startswith("# z_iso_finite") for s in lines)  # the legend

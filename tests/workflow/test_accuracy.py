"""Scenes with an [accuracy] table: validation, and a run that stops at its target."""

import json
import textwrap

import pytest

from granresp.cli import main
from granresp.workflow import precision
from granresp.workflow.runner import run_scene
from granresp.workflow.scene import SceneError, load_scene

HEAD = """
[scene]
name = "acc"
output = "{out}"
[packings]
n = 32
pressures = [1e-1]
realisations = {reps}
[observables]
moduli = true
delta_z = true
"""


def write(tmp_path, body, reps=3, name="s.toml"):
    p = tmp_path / name
    p.write_text(textwrap.dedent(HEAD.format(out=tmp_path / name.replace(".toml", ""), reps=reps)) + body)
    return p


@pytest.mark.parametrize(
    "body, reps, path, says",
    [
        ("[accuracy]\nmoduli_K = 0.0\n", 3, "accuracy.moduli_K", "> 0"),
        ("[accuracy]\nmoduli_K = nan\n", 3, "accuracy.moduli_K", "finite"),
        ("[accuracy]\nmoduli_K = 1.5\n", 3, "accuracy.moduli_K", "< 1"),
        ("[accuracy]\npoint_fit_K = 0.05\n", 3, "accuracy.point_fit_K", "observables.point_fit"),
        ("[accuracy]\nK_exponent = 0.1\n", 3, "accuracy.K_exponent", "pressures"),
        ("[accuracy]\nstrength = 0.1\n", 3, "accuracy.strength", "allowed"),
        ("[accuracy]\nmoduli_K = 0.1\nmax_realisations = 2\n", 3, "accuracy.max_realisations", ">= packings"),
        ("[accuracy]\nmoduli_K = 0.1\n", 1, "packings.realisations", ">= 2"),
        ("[accuracy]\nmax_realisations = 8\n", 3, "accuracy", "no target"),
    ],
)
def test_impossible_targets_are_scene_errors(tmp_path, capsys, body, reps, path, says):
    f = write(tmp_path, body, reps)
    with pytest.raises(SceneError) as e:
        load_scene(f)
    assert path in str(e.value) and says in str(e.value), str(e.value)
    assert main(["plan", str(f)]) == 2


def test_target_needing_more_than_the_cap_is_an_error(tmp_path):
    sc = load_scene(write(tmp_path, "[accuracy]\nmoduli_G = 0.0001\nmax_realisations = 4\n"))
    with pytest.raises(SceneError, match=r"accuracy.moduli_G.*max_realisations = 4"):
        run_scene(sc, workers=1, quiet=True)


def test_a_scene_with_a_target_stops_at_it(tmp_path):
    # the half-width three realisations reach; a target of 0.6 of it needs about (1/0.6)^2 x 3 = 8.3
    pilot = run_scene(load_scene(write(tmp_path, "[accuracy]\nmoduli_K = 0.9\n", name="pilot.toml")), 1, quiet=True)
    acc = pilot.results["accuracy"]
    assert acc["met"] and [h["realisations"] for h in acc["history"]] == [3]
    h3 = acc["reached"]["moduli_K"]["p=1e-01"]["half_width"]
    target = 0.6 * h3
    f = write(tmp_path, f"[accuracy]\nmoduli_K = {target!r}\nmax_realisations = 30\n", name="goal.toml")
    r = run_scene(load_scene(f), workers=1, quiet=True)
    acc = r.results["accuracy"]
    hist = acc["history"]
    assert acc["met"] and hist[-1]["met"] and not any(h["met"] for h in hist[:-1])  # stopped at the first batch met
    Rs = [h["realisations"] for h in hist]
    assert Rs[0] == 3 and all(b > a and (b - a) % 3 == 0 for a, b in zip(Rs, Rs[1:]))
    got = acc["reached"]["moduli_K"]["p=1e-01"]
    assert got["half_width"] <= target
    assert len(r.results["values"]["packings"]) == Rs[-1]  # the report is of the final ensemble
    # the half-width is that of the final ensemble, recomputed from its packings
    again = precision.reached(r.results["values"], {"moduli_K": target})["moduli_K"]["p=1e-01"]
    assert again["half_width"] == pytest.approx(got["half_width"], rel=1e-12)
    saved = json.loads((r.output / "results.json").read_text())["accuracy"]
    assert saved["cpu_seconds"] == pytest.approx(sum(h["cpu_seconds"] for h in hist)) and saved["cpu_seconds"] > 0
    text = r.report.read_text()
    assert "## Precision" in text and "l*/L" in text and "CPU s" in text


def test_realisations_needed_scales_as_one_over_root_r():
    got = {"moduli_K": {"g": {"half_width": 0.2, "target": 0.1}}}
    assert precision.realisations_needed(got, 4) == (16, "moduli_K")
    assert precision.next_realisations(16, 4, 4) == 16 and precision.next_realisations(5, 4, 4) == 8

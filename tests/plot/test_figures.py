"""Figures are made without pyplot: no backend is chosen, none is needed."""

import os
import subprocess
import sys

SCRIPT = """
import sys
import numpy as np
import granresp
from granresp.plot import force_network_figure, save_figure
from granresp.core.lattices import triangular_crystal

pk = triangular_crystal(8, 8, a=0.98, law="overlap", alpha=2.0)
r = granresp.respond(pk, granresp.PointForce(force=(0.0, -1.0), boundary="periodic"))
fig = force_network_figure([(pk, r, "point force")])
files = save_figure(fig, sys.argv[1])
assert [f.suffix for f in files] == [".png", ".pdf"] and all(f.stat().st_size > 1000 for f in files), files
assert "matplotlib.pyplot" not in sys.modules
print("ok")
"""


def _run(code, *args):
    env = dict(os.environ, MPLBACKEND="module://no_such_backend")  # a backend that cannot load: pyplot fails
    return subprocess.run([sys.executable, "-c", code, *args], env=env, capture_output=True, text=True, timeout=300)


def test_figures_need_no_backend(tmp_path):
    run = _run(SCRIPT, str(tmp_path / "network"))
    assert run.returncode == 0 and run.stdout.strip() == "ok", run.stderr[-2000:]


def test_pyplot_would_fail_in_that_environment():
    """The control: the environment above does break a figure made through pyplot."""
    run = _run("import matplotlib.pyplot as plt; plt.figure()")
    assert run.returncode != 0

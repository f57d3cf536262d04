"""The sphinx-gallery in ``examples/``: its format, its use of the public API only, and one example run.

Cheap checks on every ``examples/plot_*.py``: it compiles, its module docstring opens with an RST
title (a line underlined by ``=``), it has ``# %%`` cells, it labels its axes, and it touches no
``_private`` name of granresp or continuum (an import of one, or any ``obj._attr``). One short
example runs end to end in a subprocess (``MPLBACKEND=Agg``, warnings from numpy and granresp
as errors, in a temporary folder) and must leave figures whose axes all carry labels (a
panel sharing its y axis with a labelled one may leave its own out).
"""

import ast
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"
SCRIPTS = sorted(EXAMPLES.glob("plot_*.py"))
#: the example run end to end: a few seconds (one packing of 512, one response, a 64 x 64 grid)
RUN = "plot_coarse_fields.py"


def rst_title(doc: str | None) -> str | None:
    """The title of an RST docstring (its first non-empty line, underlined by ``=``), or None."""
    lines = [ln.rstrip() for ln in (doc or "").strip().splitlines()]
    if len(lines) < 2 or not lines[0] or set(lines[1]) != {"="} or len(lines[1]) < len(lines[0]):
        return None
    return lines[0]


def private_uses(source: str) -> list[str]:
    """``_private`` names an example reaches: imports from granresp/continuum, and any ``x._attr``."""
    bad = []
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            mods = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            mods = [node.module or ""] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Attribute) and node.attr.startswith("_") and not node.attr.startswith("__"):
            bad.append(f"line {node.lineno}: .{node.attr}")
            continue
        else:
            continue
        for m in mods:
            parts = m.split(".")
            if parts[0] in ("granresp", "continuum") and any(p.startswith("_") and p != "__version__" for p in parts):
                bad.append(f"line {node.lineno}: {m}")
    return bad


def test_the_gallery_has_its_header_and_at_least_eight_examples():
    header = (EXAMPLES / "README.txt").read_text(encoding="utf-8")
    assert rst_title(header), "examples/README.txt must open with a title underlined by ==="
    assert len(SCRIPTS) >= 8, [p.name for p in SCRIPTS]


@pytest.mark.parametrize("path", SCRIPTS, ids=lambda p: p.name)
def test_example_format_and_public_api(path):
    source = path.read_text(encoding="utf-8")
    compile(source, str(path), "exec")
    tree = ast.parse(source)
    assert rst_title(ast.get_docstring(tree, clean=False)), f"{path.name}: no RST title (=== underline)"
    assert "\n# %%\n" in source, f"{path.name}: no '# %%' cell"
    assert "set_xlabel" in source and "set_ylabel" in source, f"{path.name}: unlabelled axes"
    assert private_uses(source) == [], f"{path.name} uses private names"


def test_the_checks_can_fail():
    assert rst_title('"""\nTitle\n---\n"""') is None
    assert rst_title("Title\n=====\n\nText.") == "Title"
    src = "import granresp.fit._x\nfrom granresp.fit.point import _RatioModel\nfit._bootstrap\nimport granresp\n"
    assert len(private_uses(src)) == 3


def test_one_example_runs_end_to_end(tmp_path):
    # run from a temporary folder: an example writes nothing into the current folder
    driver = textwrap.dedent(
        f"""
        import runpy, matplotlib.pyplot as plt
        runpy.run_path({str(EXAMPLES / RUN)!r}, run_name="__main__")
        figs = [plt.figure(k) for k in plt.get_fignums()]
        assert figs, "no figure"
        for fig in figs:
            for ax in fig.axes:
                if ax.get_label() == "<colorbar>":
                    continue
                # a panel sharing its y axis with a labelled one needs no label of its own
                ylabel = any(a.get_ylabel() for a in ax.get_shared_y_axes().get_siblings(ax))
                assert ax.get_xlabel() and ylabel, f"unlabelled axes {{ax.get_title()!r}}"
        print("FIGURES", len(figs))
        """
    )
    env = {
        **os.environ,
        "MPLBACKEND": "Agg",
        "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
    }
    res = subprocess.run(
        [sys.executable, "-W", "error::RuntimeWarning", "-W", "error::UserWarning", "-c", driver],
        cwd=tmp_path,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert "FIGURES" in res.stdout
    assert list(tmp_path.iterdir()) == [], "the example wrote into the current folder"

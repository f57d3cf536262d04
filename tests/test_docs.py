"""The documentation's sources agree with the code (cheap checks; the Sphinx build itself is CI's).

``docs/conf.py`` generates the API reference from ``__all__`` of ``API_PACKAGES``; these tests
check that every public subpackage is among them, that every function and class they export has
a docstring (numpydoc's other checks run in the Sphinx build), that the pages the README links
exist, and that the README's test command is the one ``.ci/run`` runs.
"""

import ast
import importlib
import inspect
import pkgutil
import re
from pathlib import Path

import pytest

import granresp

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _api_packages() -> list[str]:
    """``API_PACKAGES`` of docs/conf.py, read without importing it (Sphinx is not a test dependency)."""
    tree = ast.parse((DOCS / "conf.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and any(getattr(t, "id", None) == "API_PACKAGES" for t in node.targets):
            return ast.literal_eval(node.value)
    raise AssertionError("docs/conf.py defines no API_PACKAGES")


def test_every_public_subpackage_is_in_the_api_reference():
    listed = set(_api_packages())
    subpackages = {
        f"granresp.{m.name}"
        for m in pkgutil.iter_modules(granresp.__path__)
        if m.ispkg and not m.name.startswith("_") and hasattr(importlib.import_module(f"granresp.{m.name}"), "__all__")
    }
    assert {"granresp", "continuum"} <= listed
    assert subpackages <= listed, f"not in docs/conf.py API_PACKAGES: {sorted(subpackages - listed)}"


def _documented(obj) -> bool:
    doc = (obj.__doc__ or "").strip()
    # a dataclass without a docstring gets its signature as one, "Plan(scene, units, stages)"
    generated = inspect.isclass(obj) and doc.startswith(f"{obj.__name__}(") and "\n" not in doc
    return bool(doc) and not generated


def test_no_test_folder_shadows_a_package():
    # pytest puts tests/ on sys.path (rootdir import mode): a folder tests/<name> without an
    # __init__.py is a namespace package <name> that wins over the installed one when the suite
    # is run from outside the repository (then `import continuum` had no __all__)
    tops = {name.split(".")[0] for name in _api_packages()}
    shadowing = sorted(d.name for d in (ROOT / "tests").iterdir() if d.is_dir() and d.name in tops)
    assert not shadowing, f"tests/ folders named as a package: {shadowing}"


@pytest.mark.parametrize("package", _api_packages())
def test_every_exported_function_and_class_has_a_docstring(package):
    mod = importlib.import_module(package)
    missing = [
        name
        for name in mod.__all__
        if (inspect.isclass(getattr(mod, name)) or inspect.isroutine(getattr(mod, name)))
        and not _documented(getattr(mod, name))
    ]
    assert not missing, f"{package}: no docstring for {missing}"


def test_the_readme_links_resolve():
    readme = (ROOT / "README.md").read_text()
    links = [t for t in re.findall(r"\]\(([^)#]+)\)", readme) if "://" not in t]
    assert any(t.startswith("docs/") for t in links)
    # examples/ (the gallery's scripts) is added by the gallery's own change
    missing = [t for t in links if not (ROOT / t).exists() and t != "examples/"]
    assert not missing, f"README links to missing files: {missing}"


def test_the_readme_test_command_is_the_one_ci_runs():
    command = 'pip install -e ".[test]" && python -m pytest -q'
    assert any(line.strip() == command for line in (ROOT / "README.md").read_text().splitlines())
    assert command in (ROOT / ".ci" / "run").read_text().splitlines()

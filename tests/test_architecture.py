"""The package's architecture, checked: layers, one-way imports, private names, no backend choice.

The layer order (``[tool.importlinter]`` in ``pyproject.toml``) is checked by
import-linter; what it cannot see is checked here on the syntax trees: a
``_private`` name is used only inside its own subpackage, the library never
chooses a matplotlib backend, and ``continuum`` never imports ``granresp``.
"""

import ast
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("granresp", "continuum")


def _modules():
    for pkg in PACKAGES:
        for path in sorted((ROOT / pkg).rglob("*.py")):
            parts = path.relative_to(ROOT).with_suffix("").parts
            yield path, ".".join(parts[:-1] if parts[-1] == "__init__" else parts), parts[-1] == "__init__"


def _absolute(module: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = module.split(".")
    base = base if is_package else base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _subpackage(module: str) -> str:
    """The subpackage a module belongs to: ``granresp.fit.point`` -> ``granresp.fit``.

    Top-level modules (``granresp.cli``) belong to ``granresp``, continuum's to ``continuum``.
    """
    parts = module.split(".")
    if parts[0] == "continuum":
        return "continuum"
    sub = ".".join(parts[:2])
    return sub if (ROOT / Path(*parts[:2])).is_dir() else parts[0]


def _private(name: str) -> bool:
    return name.startswith("_") and not (name.startswith("__") and name.endswith("__"))


def _violations():
    out = []
    for path, module, is_package in _modules():
        tree = ast.parse(path.read_text(), filename=str(path))
        here = _subpackage(module if not is_package else module + ".__init__")
        aliases = {}  # local name -> module imported from another subpackage
        for node in ast.walk(tree):
            where = f"{path.relative_to(ROOT)}:{getattr(node, 'lineno', 0)}"
            if isinstance(node, ast.ImportFrom):
                src = _absolute(module, is_package, node)
                if src.split(".")[0] not in PACKAGES:
                    continue
                for a in node.names:
                    target = f"{src}.{a.name}"
                    owner = _subpackage(
                        target
                        if (ROOT / Path(*target.split("."))).is_dir()
                        or (ROOT / Path(*target.split("."))).with_suffix(".py").exists()
                        else src
                    )
                    if owner != here and (_private(a.name) or any(map(_private, src.split(".")))):
                        out.append(f"{where}: {module} imports {target}, private to {owner}")
                    if owner != here:
                        aliases[a.asname or a.name] = owner
            elif isinstance(node, ast.Import):
                for a in node.names:
                    if a.name.split(".")[0] in PACKAGES and _subpackage(a.name) != here:
                        if any(map(_private, a.name.split("."))):
                            out.append(f"{where}: {module} imports {a.name}, private to {_subpackage(a.name)}")
                        aliases[a.asname or a.name.split(".")[0]] = _subpackage(a.name)
        for node in ast.walk(tree):
            if (
                isinstance(node, ast.Attribute)
                and isinstance(node.value, ast.Name)
                and node.value.id in aliases
                and _private(node.attr)
            ):
                out.append(
                    f"{path.relative_to(ROOT)}:{node.lineno}: {module} uses {node.value.id}.{node.attr}, "
                    f"private to {aliases[node.value.id]}"
                )
    return out


def test_no_private_name_is_used_outside_its_subpackage():
    assert _violations() == []


def test_the_private_name_check_sees_a_violation():
    """The check itself can fail: a module importing another subpackage's private helper is caught."""
    bad = ROOT / "granresp" / "plot" / "_architecture_probe.py"
    bad.write_text("from ..fit.point import _probe\nfrom ..core import checks\nchecks._probe\n")
    try:
        found = _violations()
    finally:
        bad.unlink()
    assert any("_architecture_probe.py:1" in v and "granresp.fit.point._probe" in v for v in found), found
    assert any("_architecture_probe.py:3" in v and "checks._probe" in v for v in found), found


def test_the_library_never_chooses_a_matplotlib_backend():
    calls = []
    for path, _module, _ in _modules():
        for node in ast.walk(ast.parse(path.read_text())):
            if (
                isinstance(node, ast.Call)
                and isinstance(node.func, ast.Attribute)
                and node.func.attr in ("use", "switch_backend")
                and isinstance(node.func.value, ast.Name)
                and node.func.value.id in ("matplotlib", "plt", "mpl")
            ):
                calls.append(f"{path.relative_to(ROOT)}:{node.lineno}")
    assert calls == []


def test_continuum_never_imports_granresp():
    found = []
    for path, module, is_package in _modules():
        if not module.startswith("continuum"):
            continue
        for node in ast.walk(ast.parse(path.read_text())):
            names = (
                [a.name for a in node.names]
                if isinstance(node, ast.Import)
                else [_absolute(module, is_package, node)]
                if isinstance(node, ast.ImportFrom)
                else []
            )
            found += [f"{path.relative_to(ROOT)}:{node.lineno}" for n in names if n.split(".")[0] == "granresp"]
    assert found == []


def test_layers_import_one_way():
    """import-linter's contracts (``[tool.importlinter]``: the layer order, continuum independent)."""
    exe = shutil.which("lint-imports", path=f"{Path(sys.executable).parent}:{os.environ.get('PATH', '')}")
    assert exe, "import-linter is a test dependency: pip install -e '.[test]'"
    run = subprocess.run([exe, str(ROOT / "pyproject.toml")], cwd=ROOT, capture_output=True, text=True)
    assert run.returncode == 0, run.stdout[-4000:] + run.stderr[-2000:]


def _cited_sections(text: str) -> set:
    flat = re.sub(r"\s+", " ", re.sub(r"\n\s*#:?", " ", text))
    # a closing quote is one not followed by a letter: "a user's first" stays inside the citation
    return set(re.findall(r"RESULTS\.md,? (?:section )?'(.+?)'(?![A-Za-z])", flat))


def test_every_results_section_the_code_cites_exists():
    """Docstrings cite measurements by their RESULTS.md heading: each cited heading is there."""
    results = (ROOT / "validation" / "benchmarks" / "RESULTS.md").read_text()
    headings = [h.strip() for h in re.findall(r"^#+ (.+)$", results, flags=re.M)]
    cited = set()
    for path, _module, _ in _modules():
        cited |= {(str(path.relative_to(ROOT)), c) for c in _cited_sections(path.read_text())}
    assert len(cited) > 10  # the check sees the citations
    missing = sorted((p, c) for p, c in cited if not any(h == c or h.startswith(c + " (") for h in headings))
    assert missing == []


def _law_name_literals(source: str, names) -> list:
    """Lines where a string constant (not a docstring) equals a law name."""
    tree = ast.parse(source)
    docs = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body:
            if isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                docs.add(id(body[0].value))
    return [
        node.lineno
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant)
        and isinstance(node.value, str)
        and node.value in names
        and id(node) not in docs
    ]


def test_law_names_are_listed_only_by_the_laws():
    """A law is one module: the other layers read the registry and name no law.

    Outside :mod:`granresp.laws`, the only code that names a law is the validation report,
    whose studies *choose* one (the paper's Hertz packings and its harmonic control).
    """
    from granresp.laws import LAWS

    bad = []
    for path, module, _ in _modules():
        if module.startswith(("granresp.laws", "granresp.validate")) or not module.startswith("granresp"):
            continue
        bad += [f"{path.relative_to(ROOT)}:{n}" for n in _law_name_literals(path.read_text(), set(LAWS))]
    assert not bad, f"law names outside granresp.laws (read the registry instead): {bad}"


def test_the_law_name_check_sees_a_violation():
    assert _law_name_literals('"""hertz"""\nLAWS = ("hertz", "ohern")\n', {"hertz", "ohern"}) == [2, 2]

"""Sphinx configuration of the granresp documentation.

Build (from the repository root; warnings are errors)::

    python -m sphinx -W --keep-going -b html docs docs/_build/html

``-D plot_gallery=0`` builds without running the gallery's examples. The API reference is
generated from ``__all__`` of the packages in ``API_PACKAGES`` (pages written into
``docs/api/generated/`` at every build, not committed) and from the docstrings; no page of it is
written by hand.
"""

import importlib
import inspect
import os
import pkgutil
import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
# document the checkout that holds this conf.py, not whatever granresp is installed
sys.path.insert(0, str(ROOT))

import granresp  # noqa: E402

project = "granresp"
author = "the granresp authors"
copyright = "the granresp authors, MIT licence"
release = granresp.__version__
version = ".".join(release.split(".")[:2])

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
]

templates_path = ["_templates"]
exclude_patterns = ["_build", "_generated", "Thumbs.db", ".DS_Store", "**/*.ipynb", "**/*.zip"]
root_doc = "index"
# single backquotes (`jam`) link to the named object where there is one, else read as code
default_role = "py:obj"
nitpicky = False  # the docstrings name types in prose (``(N, 2) float``), not as resolvable targets

# --- the theme -------------------------------------------------------------------------------------
html_theme = "pydata_sphinx_theme"
html_title = f"granresp {release}"
html_theme_options = {
    "navigation_depth": 2,
    "collapse_navigation": True,
    "show_toc_level": 2,
    "secondary_sidebar_items": ["page-toc"],
    "footer_start": ["copyright"],
    "footer_end": ["sphinx-version"],
}
html_show_sourcelink = False
html_context = {"default_mode": "light"}

# --- intersphinx: off ------------------------------------------------------------------------------
# The build must work without network (CI and the reference machine have none), and
# intersphinx fetches its inventories over the network at every build. Set
# GRANRESP_DOCS_INTERSPHINX=1 to link numpy/scipy/matplotlib/python names when a network is
# there (a fetch that fails is then a warning, i.e. an error under -W).
if os.environ.get("GRANRESP_DOCS_INTERSPHINX") == "1":
    extensions.append("sphinx.ext.intersphinx")
    intersphinx_mapping = {
        "python": ("https://docs.python.org/3", None),
        "numpy": ("https://numpy.org/doc/stable", None),
        "scipy": ("https://docs.scipy.org/doc/scipy", None),
        "matplotlib": ("https://matplotlib.org/stable", None),
    }

# --- autodoc / autosummary -------------------------------------------------------------------------
autosummary_generate = True
autosummary_generate_overwrite = True
autodoc_member_order = "bysource"
autodoc_default_options = {"members": True, "show-inheritance": True}
autodoc_typehints = "none"  # the numpydoc sections state types, shapes and units
autodoc_preserve_defaults = True  # show ``law="hertz"``, not a repr of a sentinel object
# an override without a docstring of its own (PointForce.response) is documented on its base
# class (Load.response), once; inheriting the text would show it again on every subclass
autodoc_inherit_docstrings = False

# --- numpydoc --------------------------------------------------------------------------------------
numpydoc_show_class_members = False  # members are documented by autodoc (:members:), once
numpydoc_class_members_toctree = False
numpydoc_attributes_as_param_list = True
numpydoc_xref_param_type = False
# Validation of every docstring the API reference renders (numpydoc.validate codes):
#   PR01  every parameter of the signature is documented
#   PR02  no documented parameter is missing from the signature
#   PR03  parameters are documented in the signature's order
#   PR10  ``name : type`` has a space on both sides of the colon
#   RT01  a function that returns a value has a Returns section
#   YD01  a generator has a Yields section
#   GL06, GL07  no unknown section, and the sections in numpydoc's order
# i.e. "Parameters and Returns consistent with the signature", which the docstrings meet.
# Not chosen: GL08 (no docstring): autodoc renders only members that have one, and for
# attributes documented by a ``#:`` comment (dataclass fields) numpydoc sees none and flags
# them; tests/test_docs.py checks instead that every function and class in an ``__all__``
# has a docstring. The summary-line checks (SS0x: many summaries are a sentence fragment on
# purpose, "A jammed packing at a target reduced pressure"), ES01/EX01/SA01 (extended summary,
# examples and See Also are not required of every name), PR04/PR07/PR09 and RT02/RT03 (a type
# and a description for every entry: the docstrings group related parameters, e.g.
# ``r_min, r_edge : float``, and leave self-explanatory flags without prose).
numpydoc_validation_checks = {"GL06", "GL07", "PR01", "PR02", "PR03", "PR10", "RT01", "YD01"}
# A record (a frozen dataclass of results, e.g. ElasticModuli or Response) documents its
# fields under "Attributes": it is returned by granresp, not built by users, so its
# constructor's parameters (the fields again) are not listed a second time under
# "Parameters". The override skips PR01 for docstrings that have an Attributes section.
numpydoc_validation_overrides = {"PR01": [r"(?m)^\s*Attributes\n\s*-{3,}\s*$"]}
# Excluded: private names (``_x``; never rendered). Every public docstring the reference
# renders passes these checks, granresp/io, granresp/plot, granresp/coarse/fields.py and
# granresp/workflow/demo.py included; a new exclusion needs a reason here.
numpydoc_validation_exclude = {
    r"\._[^.]",
}


def _patch_numpydoc_def_line():
    """numpydoc 1.11 crashes (StopIteration) on ``x = property(lambda self: ..., doc=...)``.

    ``Validator.source_file_def_line`` looks for a ``def``/``class`` line in the source of the
    property's getter and finds none in a lambda (granresp.StabilityReport.lambda_min). The
    line only places inline ``# numpydoc ignore`` comments, so return ``None`` there, as
    numpydoc itself does for objects without source.
    """
    from numpydoc.validate import Validator

    original = Validator.source_file_def_line.fget

    def source_file_def_line(self):
        try:
            return original(self)
        except StopIteration:
            return None

    Validator.source_file_def_line = property(source_file_def_line)


_patch_numpydoc_def_line()


# --- sphinx-gallery --------------------------------------------------------------------------------
# The examples live in the top-level examples/ folder; every examples/plot_*.py runs at build
# time (its figures are the gallery's). ``-D plot_gallery=0`` skips running them.
EXAMPLES = ROOT / "examples"
sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"[\\/]plot_[^\\/]*\.py$",
    "ignore_pattern": r"[\\/]_",
    "plot_gallery": "True",
    "within_subsection_order": "FileNameSortKey",
    "download_all_examples": False,
    "remove_config_comments": True,
    "reset_modules": ("matplotlib",),
    "image_scrapers": ("matplotlib",),
    "matplotlib_animations": False,
    "min_reported_time": 1,
    "show_memory": False,
}
if not (EXAMPLES / "README.txt").is_file() and not (EXAMPLES / "README.rst").is_file():
    # A checkout without the gallery's sources (its folder is added by the gallery's own
    # change): build the rest, with a page that says so, rather than fail.
    sphinx_gallery_conf["examples_dirs"] = []
    sphinx_gallery_conf["gallery_dirs"] = []
    stub = DOCS / "auto_examples" / "index.rst"
    stub.parent.mkdir(exist_ok=True)
    stub.write_text(
        "Gallery\n=======\n\nThis checkout has no ``examples/`` folder (``examples/README.txt`` and its\n"
        "``plot_*.py`` scripts), so the gallery is empty.\n"
    )

# --- the API reference: one page per package, generated from its __all__ --------------------------
API_PACKAGES = [
    "granresp",
    "granresp.core",
    "granresp.laws",
    "granresp.io",
    "granresp.io.fields",
    "granresp.linalg",
    "granresp.jamming",
    "granresp.response",
    "granresp.coarse",
    "granresp.fit",
    "granresp.plot",
    "granresp.workflow",
    "granresp.validate",
    "continuum",
    "continuum.analytic",
    "continuum.io",
]
API_OUT = DOCS / "api" / "generated"


def _value_text(obj) -> tuple[str, str]:
    """``(type, value)`` shown for a data name of the API (a short, machine-independent rst text)."""
    if isinstance(obj, dict):
        return "dict", "Keys: " + ", ".join(f"``{k!r}``" for k in obj) + "."
    if isinstance(obj, Path):
        try:
            rel = obj.relative_to(Path(granresp.__file__).parent).as_posix()
            return "Path", f"Value: the folder ``{rel}`` of the installed package."
        except ValueError:
            return "Path", f"Value: ``{obj.name}``."
    if type(obj).__module__ == "numpy" and hasattr(obj, "shape"):
        return "numpy.ndarray", f"Shape {obj.shape}, dtype {obj.dtype}."
    if isinstance(obj, (str, int, float, tuple, frozenset)):
        text = repr(obj)
        return type(obj).__name__, f"Value: ``{text if len(text) <= 100 else text[:97] + '...'}``."
    return type(obj).__name__, f"Value: ``{obj!r}``."


def _attr_doc(pkg: str, name: str) -> str:
    """The ``#:`` comment of a module-level name, from the package or the submodule that defines it."""
    from sphinx.pycode import ModuleAnalyzer

    mods = [pkg] + [f"{pkg}.{m.name}" for m in pkgutil.iter_modules(importlib.import_module(pkg).__path__)]
    for mod in mods:
        try:
            docs = ModuleAnalyzer.for_module(mod).find_attr_docs()
        except Exception:  # noqa: BLE001 (a module without source: no comment)
            continue
        if ("", name) in docs:
            return " ".join(line.strip() for line in docs[("", name)] if line.strip())
    return ""


def _kind(obj) -> str | None:
    if inspect.isclass(obj):
        return "exceptions" if issubclass(obj, BaseException) else "classes"
    if inspect.isroutine(obj):
        return "functions"
    if inspect.ismodule(obj):
        return "modules"
    return "data"


def _underline(text: str, char: str) -> str:
    return f"{text}\n{char * len(text)}\n"


def write_api_pages() -> list[str]:
    """Write ``api/generated/<package>.rst`` for each of ``API_PACKAGES`` from its ``__all__``.

    A function or class is documented once, under the first package (in ``API_PACKAGES``
    order) that exports it; the later ones link to it. Returns the page names written.
    """
    API_OUT.mkdir(parents=True, exist_ok=True)
    home: dict[int, str] = {}
    pages = []
    for pkg in API_PACKAGES:
        mod = importlib.import_module(pkg)
        groups: dict[str, list[str]] = {k: [] for k in ("functions", "classes", "exceptions", "data", "modules")}
        elsewhere = []
        for name in mod.__all__:
            obj = getattr(mod, name)
            kind = _kind(obj)
            if kind in ("functions", "classes", "exceptions"):
                if id(obj) in home:
                    elsewhere.append((name, home[id(obj)]))
                    continue
                home[id(obj)] = f"{pkg}.{name}"
            groups[kind].append(name)
        lines = [_underline(f"``{pkg}``", "="), f".. automodule:: {pkg}", "   :no-members:", ""]
        lines += [f".. currentmodule:: {pkg}", ""]
        titles = {"functions": "Functions", "classes": "Classes", "exceptions": "Exceptions"}
        for kind, title in titles.items():
            if groups[kind]:
                lines += [".. rubric:: " + title, "", ".. autosummary::", "   :toctree: .", "   :nosignatures:", ""]
                lines += [f"   {name}" for name in groups[kind]] + [""]
        if groups["modules"]:
            lines += [".. rubric:: Modules", ""]
            lines += [f"* :mod:`{pkg}.{name}`" for name in groups["modules"]] + [""]
        if groups["data"]:
            lines += [".. rubric:: Constants", ""]
            for name in groups["data"]:
                typ, value = _value_text(getattr(mod, name))
                doc = _attr_doc(pkg, name) if hasattr(mod, "__path__") else ""
                lines += [f".. py:data:: {name}", f"   :type: {typ}", "", f"   {doc}", "", f"   {value}", ""]
        if elsewhere:
            lines += [".. rubric:: Also exported here", ""]
            lines += [f"* ``{name}``: :obj:`{target}`" for name, target in elsewhere] + [""]
        text = "\n".join(lines)
        page = API_OUT / f"{pkg}.rst"
        if not page.exists() or page.read_text() != text:  # unchanged pages keep their timestamp
            page.write_text(text)
        pages.append(f"generated/{pkg}")
    return pages


API_PAGES = write_api_pages()


# --- the validation report's claims table, converted from its claims.json ----------------------
REPORT = ROOT / "validation" / "report"


def _number(x) -> str:
    return "—" if x is None else f"{x:.3g}"


def write_claims_table() -> None:
    """Write ``_generated/claims.rst``: the committed report's claims as a table (``validation.rst``).

    Read from ``validation/report/claims.json`` (what ``granresp validate --full`` wrote), so the
    page always shows the committed numbers; no number of it is typed by hand.
    """
    import json

    out = DOCS / "_generated" / "claims.rst"
    out.parent.mkdir(exist_ok=True)
    rows = json.loads((REPORT / "claims.json").read_text()) if (REPORT / "claims.json").is_file() else []
    esc = lambda t: str(t).replace("|", "\\|").replace("*", "\\*").replace("`", "\\`")  # noqa: E731
    lines = [".. list-table::", "   :header-rows: 1", "   :widths: 4 30 22 8 16 12", ""]
    lines += [
        f"   * - {h}" if i == 0 else f"     - {h}"
        for i, h in enumerate(("#", "claim", "paper", "ours", "95% CI", "verdict"))
    ]
    for i, c in enumerate(rows, 1):
        ci = c.get("ci")
        cells = (
            str(i),
            esc(c.get("what", "")),
            esc(c.get("paper", "")),
            _number(c.get("value")),
            "—" if not ci or None in ci else f"[{_number(ci[0])}, {_number(ci[1])}]",
            f"**{c['verdict']}**" if c.get("verdict") == "reproduced" else esc(c.get("verdict", "")),
        )
        lines += [f"   * - {cells[0]}"] + [f"     - {x}" for x in cells[1:]]
    counts = {v: sum(c.get("verdict") == v for c in rows) for v in ("reproduced", "not reproduced", "undecided")}
    head = (
        f"Of the {len(rows)} rows, {counts['reproduced']} reproduce the paper, {counts['not reproduced']} do "
        f"not, and {counts['undecided']} are undecided.\n\n"
    )
    text = head + "\n".join(lines) + "\n" if rows else "(no ``validation/report/claims.json`` in this checkout)\n"
    if not out.exists() or out.read_text() != text:
        out.write_text(text)


write_claims_table()


# --- module docstrings: their underlined headings become rubrics -----------------------------------
_HEADING = re.compile(r"^[-=~^]{3,}\s*$")


def module_headings_to_rubrics(app, what, name, obj, options, lines):
    """Keep the sections of module docstrings (``granresp.conventions``: "Cell and particles").

    numpydoc parses a module docstring like a function's and drops every section it does not
    know; run before it (priority 400 < numpydoc's 500), this turns each underlined heading of a
    module docstring into a ``.. rubric::`` (a section title may not appear inside a directive).
    """
    if what != "module":
        return
    out: list[str] = []
    i = 0
    while i < len(lines):
        line = lines[i]
        nxt = lines[i + 1] if i + 1 < len(lines) else ""
        if line.strip() and _HEADING.match(nxt) and len(nxt.strip()) >= len(line.strip()):
            out += [f".. rubric:: {line.strip()}", ""]
            i += 2
            continue
        out.append(line)
        i += 1
    lines[:] = out


# --- absolute values in docstrings: ``|df|`` written bare is a substitution reference to rst ------
_SPANS = re.compile(r"(``.*?``|`[^`]*`)")
_BARS = re.compile(r"(?<![\w\\|])\|(?=\S)([^|`]*?\S)\|(?![\w|])")


def escape_absolute_values(app, what, name, obj, options, lines):
    """Escape ``|x|`` written bare in prose (``width ∝ |df|``, ``P(|u⊥|)``) so that it reads as bars.

    reStructuredText reads ``|x|`` as a reference to a substitution, which no docstring defines
    (an error under -W). Left alone: inline literals and roles (``:math:`|x|```, a double-backquoted ``|x|``),
    literal blocks and directive bodies (after a line ending in ``::`` or a ``.. directive::``),
    and table or line-block rows (lines starting with ``|`` or ``+``).
    """
    out, block, base = [], False, 0
    for line in lines:
        text = line.strip()
        indent = len(line) - len(line.lstrip())
        if block and text and indent <= base:
            block = False
        if block or not text or text[0] in "|+":
            out.append(line)
        else:
            parts = _SPANS.split(line)
            out.append("".join(p if k % 2 else _BARS.sub(r"\\|\1\\|", p) for k, p in enumerate(parts)))
        if text.endswith("::") or (text.startswith(".. ") and "::" in text):
            block, base = True, indent
    lines[:] = out


def setup(app):
    app.connect("autodoc-process-docstring", module_headings_to_rubrics, priority=400)
    app.connect("autodoc-process-docstring", escape_absolute_values, priority=410)

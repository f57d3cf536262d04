"""Code fingerprints: a hash of everything a cached result depends on but its inputs.

The fingerprint of a function hashes

* the syntax tree, without docstrings (comments are not in it), of the
  function, of the module-level functions, classes and constants of its
  module that it names (transitively), and of every granresp and continuum
  module those import, transitively (:func:`module_closure`; a subpackage's
  ``__init__`` counts only where a name is taken from it), and the modules a
  registry names in its ``__registrants__`` (those whose import fills it, which
  it cannot import itself; ``"pkg.*"`` names every module of a package, as
  :mod:`granresp.response.loads.base` does for the loads its package discovers).
  The file formats are not followed so: a packing read from a file is keyed by
  the file's content and its reader's fingerprint (:func:`granresp.workflow.planner.plan`),
  and nothing computed from a jammed packing depends on them;
* the versions of the third-party distributions those modules import
  (numpy, scipy, pyamg, scikit-fem, ..., numba once it is used) — not the optional
  libraries of file formats (gsd, ase), which :func:`granresp.io.optional.require` imports by
  name: they move a file's bytes, a packing read from a file is keyed by the file's content, and
  the keys of every cached packing must not depend on whether they are installed;
* the platform: the machine and the BLAS library, its version and the kernel
  it chose (:func:`platform_tag`), because a packing depends on the BLAS
  kernel (the same seed gives other packings with another kernel).

So a change to the jamming code changes the fingerprint of the packing stage
(and, through the keys of their inputs, of everything computed from
packings), a change to a figure's code only that of the figure stages, and
an edited docstring or comment none. The storage modules themselves (the
cache, its codec and this module) are left out: the entry format carries its
own version.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import importlib.metadata
import importlib.util
import pkgutil
import platform
import sys

import numpy.linalg  # noqa: F401 - loads numpy's BLAS before threadpool_info looks
import scipy.linalg  # noqa: F401 - and scipy's
from threadpoolctl import threadpool_info

__all__ = ["function_fingerprint", "module_closure", "platform_tag"]

PACKAGES = ("granresp", "continuum")
#: storage, not computation: a change here does not change a result
EXCLUDED = ("granresp.workflow.cache", "granresp.workflow.codec", "granresp.workflow.fingerprint")


@functools.cache
def _origin(modname: str) -> str | None:
    spec = importlib.util.find_spec(modname)
    return spec.origin if spec is not None and spec.has_location and spec.origin else None


def _is_package(modname: str) -> bool:
    o = _origin(modname)
    return o is not None and o.endswith("__init__.py")


def _module_exists(modname: str) -> bool:
    try:
        return _origin(modname) is not None
    except (ImportError, ValueError):
        return False


@functools.cache
def _tree(modname: str) -> ast.Module:
    """The module's syntax tree without docstrings (shared: never modified after this)."""
    with open(_origin(modname), encoding="utf-8") as f:
        return _strip(ast.parse(f.read()))


def _strip(node):
    """``node`` without the docstrings of its modules, classes and functions (in place)."""
    for n in ast.walk(node):
        body = getattr(n, "body", None)
        if isinstance(n, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body:
            if isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant):
                if isinstance(body[0].value.value, str):
                    n.body = body[1:] or [ast.Pass()]
    return node


def _dump(node) -> str:
    return ast.dump(node, include_attributes=False)


def _resolve(modname: str, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = modname.split(".") if _is_package(modname) else modname.split(".")[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(modname: str, node) -> tuple[dict, dict]:
    """``({bound name: internal module}, {bound name: external top-level name})`` of the imports in ``node``."""
    names, external = {}, {}
    for n in ast.walk(node):
        if isinstance(n, ast.ImportFrom):
            src = _resolve(modname, n)
            for a in n.names:
                target = f"{src}.{a.name}"
                mod = target if src.split(".")[0] in PACKAGES and _module_exists(target) else src
                if mod.split(".")[0] in PACKAGES:
                    names[a.asname or a.name] = mod
                elif mod:
                    external[a.asname or a.name] = mod.split(".")[0]
        elif isinstance(n, ast.Import):
            for a in n.names:
                top = a.name.split(".")[0]
                if top in PACKAGES:
                    names[a.asname or top] = a.name
                else:
                    external[a.asname or top] = top
    return names, external


def _registrants(tree: ast.Module) -> list:
    """The modules a registry's module-level ``__registrants__ = ("pkg.mod", ...)`` names."""
    out = []
    for n in tree.body:
        if isinstance(n, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__registrants__" for t in n.targets):
            out += [e.value for e in getattr(n.value, "elts", []) if isinstance(e, ast.Constant)]
    out = [m for m in out if isinstance(m, str) and m.split(".")[0] in PACKAGES]
    return [x for m in out for x in (_package_modules(m[:-2]) if m.endswith(".*") else [m])]


def _package_modules(package: str) -> list:
    """Every module of ``package`` (``"pkg.*"`` in ``__registrants__``: a registry its modules fill by discovery)."""
    spec = importlib.util.find_spec(package)
    paths = list(spec.submodule_search_locations or []) if spec is not None else []
    return [package, *(f"{package}.{m.name}" for m in pkgutil.iter_modules(paths))]


@functools.cache
def _module_imports(modname: str) -> tuple[dict, dict]:
    # a module without source (compiled only) is hashed by its bytes; its imports are not seen
    if not _origin(modname).endswith(".py"):
        return {}, {}
    names, external = _imports(modname, _tree(modname))
    for k, m in enumerate(_registrants(_tree(modname))):  # a registry depends on what fills it
        names[f"__registrant_{k}__"] = m
    return names, external


@functools.cache
def module_closure(modname: str) -> tuple[frozenset, frozenset]:
    """``(internal modules, external top-level names)`` that ``modname`` imports, transitively, itself included."""
    seen, external, todo = set(), set(), [modname]
    while todo:
        m = todo.pop()
        if m in seen or m in EXCLUDED or not _module_exists(m):
            continue
        seen.add(m)
        names, ext = _module_imports(m)
        external |= set(ext.values())
        todo += list(names.values())
    return frozenset(seen), frozenset(external)


@functools.cache
def _module_digest(modname: str) -> str:
    if not _origin(modname).endswith(".py"):
        with open(_origin(modname), "rb") as f:
            return hashlib.sha256(f.read()).hexdigest()
    return hashlib.sha256(_dump(_tree(modname)).encode()).hexdigest()


def _top_level(modname: str) -> dict:
    """Module-level definitions of ``modname``: name -> AST node."""
    out = {}
    for n in _tree(modname).body:
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out[n.name] = n
        elif isinstance(n, (ast.Assign, ast.AnnAssign)):
            for t in n.targets if isinstance(n, ast.Assign) else [n.target]:
                for x in ast.walk(t):
                    if isinstance(x, ast.Name):
                        out[x.id] = n
    return out


@functools.cache
def _distributions() -> dict:
    return importlib.metadata.packages_distributions()


@functools.cache
def _versions(external: frozenset) -> tuple:
    dists = _distributions()
    out = set()
    for name in external:
        if name in sys.stdlib_module_names or name == "__future__":
            continue
        for dist in dists.get(name, [name]):
            try:
                out.add((dist, importlib.metadata.version(dist)))
            except importlib.metadata.PackageNotFoundError:
                out.add((dist, "absent"))
    return tuple(sorted(out))


@functools.cache
def platform_tag() -> str:
    """The machine and its BLAS: ``"x86_64 openblas 0.3.27 SkylakeX ..."`` (what a packing's bits depend on).

    The BLAS libraries of numpy and scipy, both loaded by this module's imports,
    so that the tag does not depend on what the process happened to import before.
    """
    blas = sorted(
        f"{i.get('internal_api')} {i.get('version')} {i.get('architecture')}"
        for i in threadpool_info()
        if i.get("user_api") == "blas"
    )
    return " ".join([platform.machine(), *blas]) or "unknown"


@functools.cache
def function_fingerprint(fn, exclude: frozenset = frozenset()) -> str:
    """Fingerprint (hex) of the code ``fn`` runs (module docstring); ``exclude``: module-level names not to follow."""
    modname = fn.__module__
    defs = _top_level(modname)
    names, ext_names = _module_imports(modname)
    parts, modules, external, seen = [], set(), set(), set()
    todo = [fn.__name__]
    while todo:
        name = todo.pop()
        if name in seen or name in exclude:
            continue
        seen.add(name)
        if name in defs:
            node = defs[name]
            parts.append(_dump(node))
            local, ext = _imports(modname, node)  # imports inside the function
            external |= set(ext.values())
            for m in local.values():
                modules.add(m)
            todo += [x.id for x in ast.walk(node) if isinstance(x, ast.Name)]
        elif name in names:
            modules.add(names[name])
        elif name in ext_names:
            external.add(ext_names[name])
    closure = set()
    for m in modules:
        mods, ext = module_closure(m)
        closure |= mods
        external |= ext
    h = hashlib.sha256()
    for p in sorted(parts):
        h.update(p.encode())
    for m in sorted(closure):
        h.update(f"{m}:{_module_digest(m)}".encode())
    h.update(repr(_versions(frozenset(external))).encode())
    h.update(platform_tag().encode())
    h.update(modname.encode())
    return h.hexdigest()[:24]

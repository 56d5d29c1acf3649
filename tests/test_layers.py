"""The layer contract of docs/architecture.md: every module imports only from its own layer
or below.

The imports are read from the source with :mod:`ast` (nothing is imported): module-level and
function-level, absolute and relative. The one allowed upward import is listed in
``EXCEPTIONS``; upward imports that are being removed are listed in ``PENDING`` (empty it
when they are gone: ``test_pending_imports_are_gone`` then passes).
"""

from __future__ import annotations

import ast
import re
from pathlib import Path
from typing import NamedTuple

import pytest

from granarch import jit as jit_module

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "src" / "granarch"

# bottom to top; a module of layer k may import layers 0..k
LAYERS = ("jit", "supports", "engine", "protocol", "analysis", "io", "plots", "imaging",
          "experiments", "cli")

# modules outside the layers that any layer may import: the curated namespaces' lazy
# loader, which imports nothing of granarch (checked below)
HELPERS = ("_lazy",)
# the facade: the package itself and its command-line entry (``python -m granarch``)
FACADE = ("", "__main__")

# (importing module, enclosing function, imported layer): the convenience methods that draw a
# Simulation import the drawing layer lazily, inside the method
EXCEPTIONS = {
    ("granarch.engine.simulation", "Simulation.plot", "plots"),
    ("granarch.engine.simulation", "Simulation._repr_png_", "plots"),
}

# (importing module, imported module): known upward imports being moved away; empty when they
# are gone (the last one, plots/data.py calling granarch.experiments, went with the figure
# data's move to granarch.experiments.figdata)
PENDING: set[tuple[str, str]] = set()


class Import(NamedTuple):
    module: str  # the importing module, dotted
    scope: str  # enclosing function/class qualname, "" at module level
    line: int
    target: str  # the imported module (or module.name for ``from pkg import name``)


def _module_name(path: Path, pkg: Path = PKG) -> str:
    parts = list(path.relative_to(pkg.parent).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _package_of(path: Path, pkg: Path) -> list[str]:
    """The package a relative import in ``path`` is resolved against."""
    parts = _module_name(path, pkg).split(".")
    return parts if path.name == "__init__.py" else parts[:-1]


class _Collector(ast.NodeVisitor):
    def __init__(self, path: Path, pkg: Path):
        self.path = path
        self.pkg = pkg
        self.module = _module_name(path, pkg)
        self.scope: list[str] = []
        self.found: list[Import] = []

    def _scoped(self, node):
        self.scope.append(node.name)
        self.generic_visit(node)
        self.scope.pop()

    visit_FunctionDef = visit_AsyncFunctionDef = visit_ClassDef = _scoped

    def _add(self, node, target: str) -> None:
        self.found.append(Import(self.module, ".".join(self.scope), node.lineno, target))

    def visit_Import(self, node: ast.Import) -> None:
        for alias in node.names:
            self._add(node, alias.name)

    def visit_ImportFrom(self, node: ast.ImportFrom) -> None:
        if node.level:
            base = _package_of(self.path, self.pkg)
            if node.level - 1 > len(base) - 1:
                raise AssertionError(f"{self.path}:{node.lineno}: relative import beyond "
                                     "the package")
            base = base[: len(base) - (node.level - 1)]
            mod = ".".join(base + ([node.module] if node.module else []))
        else:
            mod = node.module or ""
        for alias in node.names:
            # ``from granarch import plots`` imports the subpackage: name it
            self._add(node, f"{mod}.{alias.name}")


def package_imports(pkg: Path = PKG) -> list[Import]:
    """Every import statement of every module of the package, with its scope."""
    out = []
    for path in sorted(pkg.rglob("*.py")):
        c = _Collector(path, pkg)
        c.visit(ast.parse(path.read_text(encoding="utf-8"), filename=str(path)))
        out += c.found
    return out


def layer_of(module: str) -> str | None:
    """The layer of a dotted module inside granarch; None outside it, "" for the top package."""
    parts = module.split(".")
    if parts[0] != "granarch":
        return None
    return parts[1] if len(parts) > 1 else ""


def _imported_layer(target: str) -> str | None:
    if target == "granarch.__version__":  # a constant of the package, not a layer
        return None
    lay = layer_of(target)
    if lay in HELPERS:
        return None
    # ``from granarch import x``: x is the subpackage, or a public name of the facade
    if lay is not None and lay not in LAYERS and target.count(".") == 1:
        return ""
    return lay


def upward_imports(pkg: Path = PKG) -> list[tuple[Import, str, str]]:
    """Imports of a higher layer (with the two layers), exceptions not removed."""
    bad = []
    for imp in package_imports(pkg):
        own = layer_of(imp.module)
        if own in FACADE:  # the package facade re-exports every layer
            continue
        to = _imported_layer(imp.target)
        if to is None:
            continue
        if to == "":
            # the facade imports every layer: importing it from inside is an upward import
            bad.append((imp, own, "granarch (the facade)"))
        elif LAYERS.index(to) > LAYERS.index(own):
            bad.append((imp, own, to))
    return bad


def _allowed(imp: Import, to: str) -> bool:
    return (imp.module, imp.scope, to) in EXCEPTIONS


def _pending(imp: Import) -> bool:
    return any(imp.module == m and (imp.target == t or imp.target.startswith(t + "."))
               for m, t in PENDING)


def test_every_module_is_in_a_layer():
    files = sorted(PKG.rglob("*.py"))
    assert files, "no package sources found"
    unknown = {_module_name(f) for f in files
               if layer_of(_module_name(f)) not in (*FACADE, *LAYERS, *HELPERS)}
    assert not unknown, f"modules outside the layers of docs/architecture.md: {sorted(unknown)}"


def test_no_upward_imports():
    bad = [f"{imp.module}:{imp.line} ({imp.scope or 'module level'}) imports {imp.target} "
           f"({own} -> {to})"
           for imp, own, to in upward_imports() if not _allowed(imp, to) and not _pending(imp)]
    assert not bad, "upward imports (see docs/architecture.md):\n" + "\n".join(bad)


@pytest.mark.xfail(bool(PENDING), strict=False,
                   reason="upward imports listed in PENDING are still being removed")
def test_pending_imports_are_gone():
    still = [imp for imp, _, _ in upward_imports() if _pending(imp)]
    assert not still, f"pending upward imports still present: {still}"


def test_the_checker_sees_every_kind_of_import(tmp_path):
    """A planted upward import is found at module level, inside a function, relative and
    absolute (so a contract that passes is not a checker that sees nothing)."""
    fake = tmp_path / "granarch"
    (fake / "supports").mkdir(parents=True)
    (fake / "__init__.py").write_text("")
    (fake / "supports" / "__init__.py").write_text("")
    (fake / "supports" / "bad.py").write_text(
        "from ..engine import kernel\n"
        "import granarch.analysis.arches\n"
        "def f():\n"
        "    from ..io.config import RunConfig\n"
        "class C:\n"
        "    def m(self):\n"
        "        from granarch import plots\n"
        "from . import geometry\n"
    )
    found = {(imp.scope, to) for imp, _, to in upward_imports(fake)}
    assert found == {("", "engine"), ("", "analysis"), ("f", "io"), ("C.m", "plots")}


def test_exceptions_are_documented():
    text = " ".join((ROOT / "docs" / "architecture.md").read_text(encoding="utf-8").split())
    order = " < ".join(f"`granarch.{lay}`" for lay in LAYERS)
    assert order in text, "docs/architecture.md must state the layer order of this test"
    for _, scope, _ in EXCEPTIONS:
        assert scope in text, f"the exception {scope} is not documented"


def _uses_jit(path: Path) -> bool:
    """Has a function decorated with ``jit``/``jit(...)`` (read independently of
    :func:`granarch.jit.compiled_modules`, which looks for the import)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.FunctionDef):
            for dec in node.decorator_list:
                d = dec.func if isinstance(dec, ast.Call) else dec
                if isinstance(d, ast.Name) and d.id == "jit":
                    return True
    return False


def test_cache_key_covers_every_compiled_module():
    compiled = {p for p in PKG.rglob("*.py") if _uses_jit(p)}
    assert compiled, "no compiled modules found"
    covered = set(jit_module.compiled_modules())
    assert compiled <= covered, f"not in the cache key: {sorted(map(str, compiled - covered))}"
    # and the cache folder is named by a hash that includes them
    assert re.fullmatch(r"numba-[0-9a-f]{16}", jit_module._cache_dir().name)


def test_the_helpers_import_nothing_of_granarch():
    for name in HELPERS:
        mine = [imp for imp in package_imports() if imp.module == f"granarch.{name}"]
        assert not [imp for imp in mine if imp.target.startswith("granarch")], name

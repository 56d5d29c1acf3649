"""The curated API: every name the README, the docs and the notebook import is public (in
the ``__all__`` of the module it is imported from, or of ``granarch``), and every public
name resolves."""

from __future__ import annotations

import ast
import importlib
import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CODE_BLOCK = re.compile(r"```python\n(.*?)```", re.S)


def _sources() -> list[tuple[str, str]]:
    """(where, Python code) of every code block of the README and docs, and every code cell
    of the notebooks."""
    out = []
    for md in [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]:
        out += [(md.name, b) for b in CODE_BLOCK.findall(md.read_text(encoding="utf-8"))]
    for nb in sorted((ROOT / "examples").glob("*.ipynb")):
        cells = json.loads(nb.read_text(encoding="utf-8"))["cells"]
        out += [(nb.name, "".join(c["source"])) for c in cells if c["cell_type"] == "code"]
    return out


def _imports() -> list[tuple[str, str, str]]:
    """(where, module, name) of every ``from granarch... import name`` and of every
    ``ga.name`` after ``import granarch as ga``."""
    out = []
    for where, code in _sources():
        code = "\n".join(line for line in code.splitlines() if not line.startswith(("%", "!")))
        tree = ast.parse(code)
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("granarch"):
                out += [(where, node.module, a.name) for a in node.names]
            elif (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                  and node.value.id == "ga"):
                out.append((where, "granarch", node.attr))
    return out


IMPORTS = _imports()


def test_the_docs_import_something():
    assert len(IMPORTS) > 20  # the parser is not blind


@pytest.mark.parametrize("where, module, name", sorted(set(IMPORTS)))
def test_every_name_the_docs_use_is_public(where, module, name):
    mod = importlib.import_module(module)
    public = set(getattr(mod, "__all__", ()))
    if name in public or (module == "granarch" and name == "__version__"):
        return
    sub = importlib.util.find_spec(f"{module}.{name}") if hasattr(mod, "__path__") else None
    assert sub is not None, (f"{where}: `from {module} import {name}`: {name} is not in "
                             f"{module}.__all__")


@pytest.mark.parametrize("module", ["granarch", "granarch.io", "granarch.experiments"])
def test_every_public_name_resolves_and_is_listed_once(module):
    mod = importlib.import_module(module)
    assert len(set(mod.__all__)) == len(mod.__all__)
    for name in mod.__all__:
        assert getattr(mod, name) is not None, name
    with pytest.raises(AttributeError, match="has no attribute 'nope'"):
        mod.nope  # noqa: B018


@pytest.mark.parametrize("module", ["granarch", "granarch.io", "granarch.experiments"])
def test_no_public_name_is_shadowed_by_a_submodule(module):
    """Importing every submodule binds each as an attribute of its package: none may take
    the place of a public name (a function and a module of one name)."""
    import pkgutil
    import types

    mod = importlib.import_module(module)
    for info in pkgutil.walk_packages(mod.__path__, prefix=f"{module}."):
        if not info.name.endswith(".__main__"):  # that one runs the command line
            importlib.import_module(info.name)
    for name in mod.__all__:
        value = getattr(mod, name)
        assert not isinstance(value, types.ModuleType) or name in ("io", "experiments"), (
            f"{module}.{name} is the module {value.__name__}")


def test_a_private_name_in_a_doc_would_be_caught():
    tree = ast.parse("from granarch.io.archive import _Arc")
    (node,) = tree.body
    mod = importlib.import_module(node.module)
    assert node.names[0].name not in mod.__all__

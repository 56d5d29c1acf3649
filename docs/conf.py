"""Sphinx configuration: the Markdown pages of ``docs/`` (MyST) and an API reference of the
curated namespaces (``granarch``, ``granarch.io``, ``granarch.experiments``) from their
numpydoc docstrings.

Build: ``python -m sphinx -b html docs docs/_build/html``; ``tests/test_docs_build.py``
builds it with ``-W --keep-going -n``. The build reaches no network (no intersphinx).
"""

from __future__ import annotations

import importlib
import os
import sys
from pathlib import Path

from sphinx import addnodes
from sphinx.transforms import SphinxTransform

ROOT = Path(__file__).resolve().parents[1]
# the package of this checkout, also when it is not installed
sys.path.insert(0, str(ROOT / "src"))

import granarch  # noqa: E402

project = "granarch"
author = "the granarch developers"
copyright = "the granarch developers, MIT licence"
version = release = granarch.__version__

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
]

source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
root_doc = "index"
exclude_patterns = ["_build"]

# ------------------------------------------------------------------ MyST (the .md pages)
# GitHub-style anchors for the headings, so that `performance.md#the-numbers` works in
# Sphinx as it does on GitHub
myst_heading_anchors = 4
myst_enable_extensions = ["dollarmath"]

# ------------------------------------------------------------------ autodoc, numpydoc
autosummary_generate = False  # one hand-kept page per namespace (docs/api/), no stubs
autodoc_default_options = {"members": True, "member-order": "bysource"}
# the numpydoc sections carry the types (with units); annotations in the signatures would
# repeat them and name private modules
autodoc_typehints = "none"
numpydoc_show_class_members = False  # autodoc's :members: documents them
numpydoc_xref_param_type = False
# numpydoc's checks of the sections, as build warnings: an unknown section (GL06, which
# numpydoc itself only reports as a Python warning), sections out of order (GL07), a
# documented parameter the signature does not have (PR02)
numpydoc_validation_checks = {"GL06", "GL07", "PR02"}

nitpicky = True
# names of other packages and of the standard library: without intersphinx (no network at
# build time) they have no target here
nitpick_ignore_regex = [
    (r"py:.*", r"(numpy|pandas|h5py|dask|json|pathlib)\..*"),
]

# ------------------------------------------------------------------ HTML
html_theme = "alabaster"
html_title = f"granarch {release}"
html_theme_options = {"description": "tapped 2D granular packings and their arches"}


# ------------------------------------------------------------------ other names of an object
def _homes() -> dict[int, tuple[object, str]]:
    """The documented name of each public class and function, by the object's id: each has
    one entry, on the page of ``granarch`` if it is in ``granarch.__all__``, else on its
    subpackage's (a constant is left out: its value may be shared)."""
    out: dict[int, tuple[object, str]] = {}
    for package in ("granarch", "granarch.io", "granarch.experiments"):
        mod = importlib.import_module(package)
        for name in mod.__all__:
            obj = getattr(mod, name)
            if callable(obj):
                out.setdefault(id(obj), (obj, f"{package}.{name}"))
    return out


HOMES = _homes()


def _documented_name(dotted: str) -> str | None:
    """The documented name of the object (or of a member of an object) that ``dotted``
    names by another path: ``granarch.engine.params.Box`` -> ``granarch.Box``,
    ``granarch.io.load_config`` -> ``granarch.load_config``,
    ``granarch.engine.state.State.copy`` -> ``granarch.State.copy``."""
    parts = dotted.split(".")
    for i in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:i]))
        except ImportError:
            continue
        for j in range(i, len(parts)):
            obj = getattr(obj, parts[j], None)
            if obj is None:
                return None
            if id(obj) in HOMES:
                return ".".join([HOMES[id(obj)][1], *parts[j + 1:]])
        return None
    return None


def _resolve_other_names(app, env, node, contnode):
    """Resolve a Python reference that names a documented object by another path: the
    docstrings name the modules they live beside (``granarch.io.archive.read_taps``), and
    a name documented on the page of ``granarch`` is also its subpackage's."""
    if node.get("refdomain") != "py":
        return None
    target = node["reftarget"]
    module = node.get("py:module")
    candidates = [target] + ([f"{module}.{target}"] if module else [])
    for dotted in candidates:
        if dotted.split(".")[0] == "granarch" and (name := _documented_name(dotted)):
            return env.get_domain("py").resolve_xref(
                env, node["refdoc"], app.builder, node["reftype"], name, node, contnode)
    return None


class _OutsideLinksAsDownloads(SphinxTransform):
    """A Markdown link from a page to a repository file outside ``docs/``
    (``../benchmarks/results/history.md``), which GitHub follows, becomes a download of
    that file here: MyST would take a ``.md`` file for a page of the site."""

    default_priority = 100

    def apply(self, **kwargs) -> None:
        srcdir = Path(self.env.srcdir)
        for node in list(self.document.findall(addnodes.pending_xref)):
            if node.get("reftype") != "myst" or node.get("refdomain") != "doc":
                continue
            path = Path(node["reftarget"])
            if not path.is_absolute() or path.is_relative_to(srcdir):
                continue  # a page of the site: MyST checks that it exists
            for suffix in self.config.source_suffix:
                file = path.with_suffix(suffix)
                if file.is_file():
                    here = Path(self.env.doc2path(node["refdoc"])).parent
                    node.replace_self(addnodes.download_reference(
                        "", "", *node.children, refdoc=node["refdoc"], refexplicit=True,
                        reftarget=os.path.relpath(file, here)))
                    break


def setup(app):
    app.connect("missing-reference", _resolve_other_names)
    app.add_transform(_OutsideLinksAsDownloads)

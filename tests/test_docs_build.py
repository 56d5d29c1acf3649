"""The documentation site builds with Sphinx, warnings as errors and nitpicky
(``python -m sphinx -W --keep-going -n -b html docs OUT``): every page is in a toctree, every
link between pages and every cross-reference resolves, and every docstring of the curated
API parses as numpydoc. The API pages (``docs/api/``) list exactly the curated names.

That the build can fail is shown on a small site built with the same ``docs/conf.py``: as
written it builds, and with a link to a missing page, a dangling reference, two broken
docstrings and a page in no toctree it fails, naming each.
"""

from __future__ import annotations

import importlib
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
#: the page of each namespace, which documents the names of its ``__all__`` that are not
#: also in ``granarch.__all__`` (those are documented once, on the page of granarch)
PAGES = {"granarch": "granarch", "granarch.io": "io", "granarch.experiments": "experiments"}


def sphinx_build(src: Path, out: Path, *pythonpath: Path) -> subprocess.CompletedProcess:
    """Build ``src`` into ``out`` as the docs' test does, with this checkout's package."""
    paths = [str(ROOT / "src"), *map(str, pythonpath), os.environ.get("PYTHONPATH", "")]
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in paths if p))
    return subprocess.run(
        [sys.executable, "-m", "sphinx", "-W", "--keep-going", "-n", "-b", "html", str(src),
         str(out)], capture_output=True, text=True, env=env, check=False)


# ---------------------------------------------------------------- the API pages


def page_entries(page: Path) -> tuple[list[str], list[str]]:
    """The names of a page's autosummary tables, in order, and of its ``auto*``
    directives."""
    text = page.read_text(encoding="utf-8")
    table: list[str] = []
    for block in re.findall(r"^\.\. autosummary::\n\n((?:   \S+\n)+)", text, re.M):
        table += block.split()
    entries = re.findall(r"^\.\. auto(?:class|exception|function|data)::\s+(\S+)", text, re.M)
    return table, entries


@pytest.mark.parametrize("package", sorted(PAGES))
def test_each_api_page_lists_its_namespace(package):
    names = importlib.import_module(package).__all__
    top = set(importlib.import_module("granarch").__all__)
    table, entries = page_entries(DOCS / "api" / f"{PAGES[package]}.rst")
    if package == "granarch":
        # in the order of __all__, so in its groups
        assert table == names
        assert entries == names
        return
    # a name granarch exports too links to its entry there
    expected = [f"~granarch.{n}" if n in top else n for n in names]
    assert sorted(table) == sorted(expected)
    assert len(table) == len(set(table))
    assert sorted(entries) == sorted(n for n in names if n not in top)


def test_the_page_parser_reads_tables_and_entries(tmp_path):
    page = tmp_path / "x.rst"
    page.write_text("T\n=\n\n.. autosummary::\n\n   a\n   ~granarch.b\n\n.. autofunction:: a\n\n"
                    ".. autosummary::\n\n   C\n\n.. autoclass:: C\n\n.. automodule:: m\n")
    assert page_entries(page) == (["a", "~granarch.b", "C"], ["a", "C"])


# ---------------------------------------------------------------- the site


@pytest.mark.slow
def test_the_site_builds_with_warnings_as_errors(tmp_path):
    out = tmp_path / "html"
    result = sphinx_build(DOCS, out)
    assert result.returncode == 0, result.stderr
    # every curated name has its entry, on the page of its namespace
    top = importlib.import_module("granarch").__all__
    for package, page in PAGES.items():
        html = (out / "api" / f"{page}.html").read_text(encoding="utf-8")
        for name in importlib.import_module(package).__all__:
            home = "granarch" if name in top else package
            if home == package:
                assert f'id="{package}.{name}"' in html, (page, name)
            else:
                assert f'href="granarch.html#granarch.{name}"' in html, (page, name)
    # links between pages, to a heading, and to a repository file outside docs/
    silo = (out / "silo.html").read_text(encoding="utf-8")
    assert 'href="performance.html"' in silo
    figures = (out / "figures.html").read_text(encoding="utf-8")
    assert 'href="silo.html#figures"' in figures
    performance = (out / "performance.html").read_text(encoding="utf-8")
    assert re.search(r'href="_downloads/\w+/history\.md"', performance)


# ---------------------------------------------------------------- the build can fail

INDEX = "# A small site\n\n```{toctree}\npage\n```\n"
PAGE = """# A page

Back to [the index](index.md) and to [this heading](#a-page); a file outside the site
that GitHub shows: [outside.md](../outside.md).

{func}`granarch.analysis.randomwalk.span_mean` names it where it is defined.

```{eval-rst}
.. autofunction:: granarch.span_mean

.. autofunction:: docmod.twice
```
"""
DOCMOD = '''
def twice(x):
    """Twice ``x``.

    Parameters
    ----------
    x : float
        A length [d].

    Returns
    -------
    float
        ``2 x`` [d].
    """
    return 2 * x
'''
BROKEN_PAGE = """
A page that is not there: [nowhere](nowhere.md). A function that is not there:
{func}`granarch.no_such_function`.

```{eval-rst}
.. autofunction:: docmod.unknown_section

.. autofunction:: docmod.bad_indent
```
"""
BROKEN_DOCMOD = '''

def unknown_section(x):
    """Twice ``x``.

    Parametres
    ----------
    x : float
        A length [d].
    """
    return 2 * x


def bad_indent(x):
    """Twice ``x``.

    A paragraph of two lines,
    then a line indented
        for no reason.
    """
    return 2 * x
'''


def small_site(tmp_path: Path, broken: bool) -> tuple[Path, Path]:
    """A site of two pages with ``docs/conf.py``, and the folder of its module ``docmod``."""
    src, code = tmp_path / "site", tmp_path / "code"
    src.mkdir()
    code.mkdir()
    shutil.copy(DOCS / "conf.py", src / "conf.py")
    (src / "index.md").write_text(INDEX, encoding="utf-8")
    (src / "page.md").write_text(PAGE + (BROKEN_PAGE if broken else ""), encoding="utf-8")
    (tmp_path / "outside.md").write_text("# Outside\n", encoding="utf-8")
    (code / "docmod.py").write_text(DOCMOD + (BROKEN_DOCMOD if broken else ""),
                                    encoding="utf-8")
    if broken:
        (src / "lost.md").write_text("# In no toctree\n", encoding="utf-8")
    return src, code


@pytest.mark.slow
def test_a_small_site_with_the_same_conf_builds(tmp_path):
    src, code = small_site(tmp_path, broken=False)
    result = sphinx_build(src, tmp_path / "html", code)
    assert result.returncode == 0, result.stderr
    page = (tmp_path / "html" / "page.html").read_text(encoding="utf-8")
    assert 'href="#granarch.span_mean"' in page
    assert re.search(r'href="_downloads/\w+/outside\.md"', page)


@pytest.mark.slow
def test_the_build_fails_on_a_broken_link_reference_docstring_or_toctree(tmp_path):
    src, code = small_site(tmp_path, broken=True)
    result = sphinx_build(src, tmp_path / "html", code)
    assert result.returncode != 0
    lines = result.stderr.splitlines()
    for expected in [("page.md", "'myst' cross-reference target not found: 'nowhere.md'"),
                     ("page.md", "py:func reference target not found: granarch.no_such_function"),
                     ("WARNING", "docmod.unknown_section"),
                     ("GL06", 'Found unknown section "Parametres"'),
                     ("docstring of docmod.bad_indent", "ERROR: Unexpected indentation"),
                     ("lost.md", "document isn't included in any toctree")]:
        assert any(all(part in line for part in expected) for line in lines), (
            expected, result.stderr)

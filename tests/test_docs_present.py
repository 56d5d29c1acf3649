"""The docs describe the present: docs/architecture.md names every module of the package and
nothing that does not exist, and no page, docstring or comment cites an issue number
(history lives in git).

Scanned for issue numbers: every text file under ``docs/``, ``README.md``, and the docstrings
and comments (not other strings) of every ``.py`` file under ``src/granarch/`` and
``benchmarks/``. ``ALLOWED`` lists the files that still cite one and are being changed;
``test_allowed_files_still_need_it`` fails once such a file is clean, so that its entry is
removed rather than left to hide a new citation.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PKG = ROOT / "src" / "granarch"
ARCH = ROOT / "docs" / "architecture.md"

#: an issue cited by number: "issue 15", "Issues #3", "(#12)"
ISSUE = re.compile(r"\bissues?\s*#?\d+|\(#\d+\)", re.IGNORECASE)

#: files (relative to the repository) whose docstrings or comments still cite an issue,
#: with what is to change; empty when none is left
ALLOWED: dict[str, str] = {}

# ---------------------------------------------------------------- modules in the map

#: the package's subpackages, the first component of a path such as ``engine/kernel.py``
SUBPACKAGES = sorted(p.name for p in PKG.iterdir() if (p / "__init__.py").is_file())
#: a module path: ``src/granarch/x.py``, ``granarch/x/y.py`` or ``x/y.py`` with ``x`` a
#: subpackage (``tests/...`` or ``benchmarks/...`` are not the package's)
_PATH = re.compile(
    r"(?<![\w/.-])(?:src/granarch/|granarch/|(?=(?:" + "|".join(SUBPACKAGES) + r")/))"
    r"((?:\w+/)*\w+\.py)\b")
#: a dotted name inside the package: ``granarch.engine.kernel.exact_every_step``
_DOTTED = re.compile(r"(?<![\w.])granarch(?:\.\w+)+")


def module_paths(text: str) -> set[str]:
    """The package module paths (relative to ``src/granarch``) that ``text`` names."""
    return {m.group(1) for m in _PATH.finditer(text)}


def _top_level_names(path: Path) -> set[str]:
    """Names a module defines or imports at module level, and the strings of its
    ``__all__`` and of a lazy namespace's name table."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    names: set[str] = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            targets = node.targets if isinstance(node, ast.Assign) else [node.target]
            for t in targets:
                for n in ast.walk(t):
                    if isinstance(n, ast.Name):
                        names.add(n.id)
            if node.value is not None:  # __all__ = [...], _NAMES = {...}
                names |= {c.value for c in ast.walk(node.value)
                          if isinstance(c, ast.Constant) and isinstance(c.value, str)}
        elif isinstance(node, (ast.Import, ast.ImportFrom)):
            names |= {(a.asname or a.name).split(".")[0] for a in node.names}
    return names


def missing_dotted(name: str, pkg: Path = PKG) -> str | None:
    """Why the dotted ``granarch...`` name does not exist, or None: its longest prefix
    that is a module or package must define the next part."""
    parts = name.split(".")[1:]
    here = pkg
    for i, part in enumerate(parts):
        if (here / part / "__init__.py").is_file():
            here = here / part
            continue
        if (here / f"{part}.py").is_file() and here.is_dir():
            here = here / f"{part}.py"
            continue
        module = here / "__init__.py" if here.is_dir() else here
        if part in _top_level_names(module):
            return None
        return f"{'.'.join(['granarch', *parts[:i]])} has no {part!r}"
    return None


def architecture_problems(text: str, pkg: Path = PKG) -> list[str]:
    """What docs/architecture.md (as ``text``) names that does not exist, and what module
    of ``pkg`` it does not name."""
    problems = []
    for rel in sorted(module_paths(text)):
        if not (pkg / rel).is_file():
            problems.append(f"names {rel}, which does not exist")
    for name in sorted(set(_DOTTED.findall(text))):
        why = missing_dotted(name, pkg)
        if why:
            problems.append(f"names {name}: {why}")
    named = module_paths(text)
    for path in sorted(pkg.rglob("*.py")):
        rel = path.relative_to(pkg).as_posix()
        if rel not in named:
            problems.append(f"does not name {rel}")
    return problems


def test_the_map_names_every_module_and_nothing_else():
    problems = architecture_problems(ARCH.read_text(encoding="utf-8"))
    assert not problems, "docs/architecture.md:\n" + "\n".join(problems)


def test_the_map_check_can_fail(tmp_path):
    pkg = tmp_path / "granarch"
    (pkg / "engine").mkdir(parents=True)
    (pkg / "__init__.py").write_text("__all__ = ['deposit']\n")
    (pkg / "engine" / "__init__.py").write_text("")
    (pkg / "engine" / "kernel.py").write_text("def run_steps():\n    pass\n")
    (pkg / "engine" / "state.py").write_text("")
    text = ("`granarch/__init__.py`, `engine/__init__.py`, `src/granarch/engine/kernel.py`, "
            "`engine/ghost.py`, `granarch.engine.kernel.run_steps`, "
            "`granarch.engine.kernel.flying`, `granarch.deposit`, `granarch.nothing.here`, "
            "`tests/test_engine.py`, `benchmarks/bench_engine.py`")
    assert module_paths(text) == {"__init__.py", "engine/__init__.py", "engine/kernel.py",
                                  "engine/ghost.py"}
    assert architecture_problems(text, pkg) == [
        "names engine/ghost.py, which does not exist",
        "names granarch.engine.kernel.flying: granarch.engine.kernel has no 'flying'",
        "names granarch.nothing.here: granarch has no 'nothing'",
        "does not name engine/state.py",
    ]


# ---------------------------------------------------------------- no issue numbers


def docstrings_and_comments(source: str) -> list[tuple[int, str]]:
    """``(line, text)`` of every comment and every module, class and function docstring."""
    out = []
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type == tokenize.COMMENT:
            out.append((tok.start[0], tok.string))
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef,
                             ast.AsyncFunctionDef)):
            body = node.body
            if (body and isinstance(body[0], ast.Expr) and isinstance(body[0].value,
                                                                      ast.Constant)
                    and isinstance(body[0].value.value, str)):
                out.append((body[0].lineno, body[0].value.value))
    return out


def issue_mentions(path: Path) -> list[str]:
    """``"line: match"`` of every issue number a doc page, or a source file's docstrings and
    comments, cite."""
    text = path.read_text(encoding="utf-8")
    if path.suffix == ".py":
        pieces = docstrings_and_comments(text)
    else:
        pieces = [(i + 1, line) for i, line in enumerate(text.splitlines())]
    return [f"{line}: {m.group(0)}" for line, piece in pieces for m in ISSUE.finditer(piece)]


def _scanned() -> list[Path]:
    files = [ROOT / "README.md"]
    for p in sorted((ROOT / "docs").rglob("*")):
        if p.is_file():
            try:
                p.read_text(encoding="utf-8")
            except UnicodeDecodeError:  # a figure
                continue
            files.append(p)
    files += sorted(PKG.rglob("*.py")) + sorted((ROOT / "benchmarks").rglob("*.py"))
    return files


def test_no_issue_numbers_in_docs_docstrings_or_comments():
    found = [f"{p.relative_to(ROOT).as_posix()}:{hit}" for p in _scanned()
             if p.relative_to(ROOT).as_posix() not in ALLOWED for hit in issue_mentions(p)]
    assert not found, "issue numbers (history lives in git):\n" + "\n".join(found)


def test_allowed_files_still_need_it():
    clean = [rel for rel in ALLOWED if not issue_mentions(ROOT / rel)]
    assert not clean, f"no issue number left in {clean}: remove them from ALLOWED"


@pytest.mark.parametrize("text, hits", [
    ("see issue 15", ["issue 15"]),
    ("fixed (issue 30) today", ["issue 30"]),
    ("Issues #7 and #8", ["Issues #7"]),
    ("as in (#12)", ["(#12)"]),
    ("a tissue 3 d wide, colour #00bfff, issue tracker, #12 alone", []),
])
def test_the_issue_pattern(text, hits):
    assert [m.group(0) for m in ISSUE.finditer(text)] == hits


def test_the_scan_reads_docstrings_and_comments_only(tmp_path):
    src = tmp_path / "mod.py"
    src.write_text('"""Module (issue 1)."""\n\n'
                   "x = 'issue 2'  # from issue 3\n\n\n"
                   "def f():\n"
                   '    """Returns 1 (#4)."""\n'
                   '    return "(#5)"\n')
    assert issue_mentions(src) == ["3: issue 3", "1: issue 1", "7: (#4)"]
    page = tmp_path / "page.md"
    page.write_text("# Title\n\nA change (issue 9).\n")
    assert issue_mentions(page) == ["3: issue 9"]

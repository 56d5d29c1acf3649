"""Every ```python block of README.md and docs/*.md runs as pasted.

The blocks of one page run in order, in one namespace (as pasted into one Python session),
in a temporary folder holding a copy of ``examples/``, so that a block may read a file an
earlier block of the same page wrote and the paths the pages give from the repository's
root work. A block that cannot run here (a batch system, hours of computing) has the line
``<!-- skip-test: REASON -->`` just before it. ``docs/reproduction/`` holds the committed
report, not examples, and is left out. ``docs/tutorial.md`` is the notebook's code, run on a
small bed (``GRANARCH_TUTORIAL_SMALL=1``) as the notebook's own test does.
"""

from __future__ import annotations

import re
import shutil
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md"] + sorted((ROOT / "docs").glob("*.md"))
#: pages whose blocks take more than a few seconds (the paper's bed, a silo, the notebook)
SLOW = {"README.md", "silo.md", "tutorial.md"}

FENCE = re.compile(r"^```python[ \t]*\n(.*?)^```[ \t]*$", re.S | re.M)
SKIP = re.compile(r"<!--\s*skip-test\s*(?::\s*(?P<why>.*?))?\s*-->")


def blocks(page: Path) -> list[tuple[int, str, str | None]]:
    """``(line, code, why skipped or None)`` of each python block of ``page``."""
    text = page.read_text(encoding="utf-8")
    out = []
    for m in FENCE.finditer(text):
        line = text.count("\n", 0, m.start()) + 1
        before = [x for x in text[:m.start()].splitlines() if x.strip()]
        skip = SKIP.fullmatch(before[-1].strip()) if before else None
        out.append((line, m.group(1), (skip.group("why") or "") if skip else None))
    return out


def _params():
    for page in PAGES:
        if all(why is not None for _, _, why in blocks(page)):
            continue  # no block, or none that can run here
        marks = [pytest.mark.slow] if page.name in SLOW else []
        yield pytest.param(page, marks=marks, id=page.name)


def test_pages_have_blocks_and_each_skip_says_why():
    assert blocks(ROOT / "README.md"), "the README lost its Python example"
    for page in PAGES:
        for line, _, why in blocks(page):
            assert why is None or why.strip(), (
                f"{page.name}:{line}: a skip-test marker must give its reason")
    # the few blocks that cannot run here, and no more
    skipped = [(p.name, line) for p in PAGES for line, _, why in blocks(p) if why is not None]
    assert len(skipped) <= 6, skipped


def test_the_extractor_reads_markers_and_fences(tmp_path):
    page = tmp_path / "page.md"
    page.write_text("text\n\n```python\nx = 1\n```\n\n<!-- skip-test: needs a cluster -->\n"
                    "```python\nimport nothing_here\n```\n```bash\nls\n```\n")
    assert blocks(page) == [(3, "x = 1\n", None), (8, "import nothing_here\n",
                                                    "needs a cluster")]


@pytest.mark.parametrize("page", list(_params()))
def test_page_blocks_run(page, tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("GRANARCH_TUTORIAL_SMALL", "1")
    monkeypatch.setattr(plt, "show", lambda *a, **k: plt.close("all"))
    namespace: dict = {"__name__": "__doc_block__"}
    ran = 0
    for line, code, why in blocks(page):
        if why is not None:
            continue
        try:
            exec(compile(code, f"{page.name}:{line}", "exec"), namespace)
        except Exception as exc:
            raise AssertionError(f"{page.name}:{line}: the block fails as pasted: "
                                 f"{type(exc).__name__}: {exc}") from exc
        finally:
            plt.close("all")
        ran += 1
    assert ran

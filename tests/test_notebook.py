"""The tutorial notebook runs from top to bottom (on a small bed) and its docs page mirrors it.

``python tests/test_notebook.py`` writes ``docs/tutorial.md`` from the notebook.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest

nbformat = pytest.importorskip("nbformat")

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOK = ROOT / "examples" / "tutorial.ipynb"
PAGE = ROOT / "docs" / "tutorial.md"


HEADER = """<!-- Generated from examples/tutorial.ipynb by `python tests/test_notebook.py`;
edit the notebook, then regenerate. -->

The notebook [`examples/tutorial.ipynb`](../examples/tutorial.ipynb), cell by cell, without
its outputs: open it in Jupyter (`pip install jupyterlab`, then `jupyter lab
examples/tutorial.ipynb`) to see the pictures.

"""


def _notebook():
    return nbformat.read(NOTEBOOK, as_version=4)


def render(path: Path) -> str:
    """The notebook as Markdown: its Markdown cells as they are, its code cells fenced."""
    nb = nbformat.read(path, as_version=4)
    parts = []
    for cell in nb.cells:
        if cell.cell_type == "markdown":
            parts.append(cell.source.strip() + "\n")
        elif cell.cell_type == "code":
            parts.append("```python\n" + cell.source.strip() + "\n```\n")
    return HEADER + "\n".join(parts)


def test_notebook_is_stored_without_outputs():
    nb = _notebook()
    nbformat.validate(nb)
    for cell in nb.cells:
        if cell.cell_type == "code":
            assert not cell.outputs and cell.execution_count is None


def test_the_user_sees_the_papers_bed():
    """Without the test switch the parameter cell sets up 512 disks in 13.91 d."""
    (cell,) = [c for c in _notebook().cells if "parameters" in c.metadata.get("tags", [])]
    env = {}
    saved = os.environ.pop("GRANARCH_TUTORIAL_SMALL", None)
    try:
        exec(cell.source, env)
    finally:
        if saved is not None:
            os.environ["GRANARCH_TUTORIAL_SMALL"] = saved
    assert (env["N"], env["WIDTH"]) == (512, 13.91)


def test_docs_page_mirrors_the_notebook():
    """docs/tutorial.md is the notebook converted to Markdown (see its header)."""
    assert PAGE.read_text(encoding="utf-8") == render(NOTEBOOK), (
        "docs/tutorial.md is out of date: run python tests/test_notebook.py")


@pytest.mark.slow
def test_notebook_executes_on_a_small_bed(tmp_path, monkeypatch):
    nbclient = pytest.importorskip("nbclient")
    monkeypatch.setenv("GRANARCH_TUTORIAL_SMALL", "1")
    monkeypatch.delenv("MPLBACKEND", raising=False)  # the inline backend shows the figures
    # the kernel's temporary folders go here, to see that the notebook removes its own
    temp = tmp_path / "temp"
    temp.mkdir()
    monkeypatch.setenv("TMPDIR", str(temp))
    work = tmp_path / "work"
    work.mkdir()
    nb = _notebook()
    client = nbclient.NotebookClient(nb, timeout=900, kernel_name="python3",
                                     resources={"metadata": {"path": str(work)}})
    client.execute()
    outputs = [o for c in nb.cells if c.cell_type == "code" for o in c.outputs]
    assert not [o for o in outputs if o.output_type == "error"]
    assert not list(temp.rglob("*.h5")) and not list(work.rglob("*.h5"))
    # the progress bars are widgets: no warning that ipywidgets is missing
    streams = "".join(o.get("text", "") for o in outputs if o.output_type == "stream")
    assert "IProgress not found" not in streams and "TqdmWarning" not in streams
    # the Simulation drew itself, and so did the plots
    pngs = [o for o in outputs if "image/png" in o.get("data", {})]
    assert len(pngs) >= 6
    # the arch table and the tap table came out as DataFrames (HTML tables)
    html = [o["data"]["text/html"] for o in outputs if "text/html" in o.get("data", {})]
    assert any("span" in h for h in html) and any("phi_bulk" in h for h in html)


if __name__ == "__main__":
    PAGE.write_text(render(NOTEBOOK), encoding="utf-8")
    print(f"wrote {PAGE}")

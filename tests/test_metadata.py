"""The project's licence and citation files say what they must."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


def test_license_is_mit_with_the_copyright_line():
    text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert text.startswith("MIT License")
    assert "Copyright (c) 2026 the granarch developers" in text
    assert 'THE SOFTWARE IS PROVIDED "AS IS"' in text


def test_the_package_declares_its_licence_as_an_spdx_expression():
    """``license = "MIT"`` with the file named, the form the build backend takes without a
    deprecation notice in the middle of a new user's install."""
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT" and project["license-files"] == ["LICENSE"]
    from importlib.metadata import metadata

    assert metadata("granarch")["License-Expression"] == "MIT"


def test_citation_cites_the_software_and_the_paper():
    yaml = pytest.importorskip("yaml")
    cff = yaml.safe_load((ROOT / "CITATION.cff").read_text(encoding="utf-8"))
    version = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    assert cff["cff-version"] == "1.2.0" and cff["type"] == "software"
    assert str(cff["version"]) == version and cff["license"] == "MIT"
    for paper in (cff["preferred-citation"], cff["references"][0]):
        assert paper["doi"] == "10.1103/PhysRevE.74.021303"
        assert (paper["journal"], paper["volume"], paper["start"], paper["year"]) == (
            "Physical Review E", 74, "021303", 2006)
        assert [a["family-names"] for a in paper["authors"]] == ["Arévalo", "Maza", "Pugnaloni"]


def test_the_notebook_bars_have_their_widgets():
    extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
        "optional-dependencies"]["test"]
    assert any(e.startswith("ipywidgets") for e in extras)

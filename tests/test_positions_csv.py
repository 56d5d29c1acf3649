"""Reading positions files: shifts, radii, and errors that name the line and the problem."""

from __future__ import annotations

import numpy as np
import pytest

from granarch.io.positions_csv import PositionsFileError, read_positions_csv


def _write(tmp_path, text, name="bed.csv"):
    p = tmp_path / name
    p.write_text(text)
    return p


def test_reads_and_shifts_into_the_box_frame(tmp_path):
    p = _write(tmp_path, "# measured bed\n x , Y ,id\n10.5,2.5,a\n\n11.6,2.6,b\n")
    pos, rad, box = read_positions_csv(p, left_x=10.0, right_x=14.0, base_y=2.0)
    assert pos == pytest.approx(np.array([[0.5, 0.5], [1.6, 0.6]]))
    assert rad.tolist() == [0.5, 0.5]
    assert box.width == pytest.approx(4.0) and box.base_y == 0.0
    assert box.has_base and box.has_left and box.has_right


@pytest.mark.parametrize("col", ["radius", "r", "Radius"])
def test_radius_column(tmp_path, col):
    p = _write(tmp_path, f"x,y,{col}\n0.6,0.6,0.55\n1.8,0.6,0.6\n")
    _, rad, _ = read_positions_csv(p, width=5.0)
    assert rad.tolist() == [0.55, 0.6]


def test_width_or_right_x_is_required(tmp_path):
    p = _write(tmp_path, "x,y\n1,1\n")
    with pytest.raises(ValueError, match="right_x"):
        read_positions_csv(p)
    with pytest.raises(ValueError, match="exactly one"):
        read_positions_csv(p, right_x=3.0, width=3.0)


@pytest.mark.parametrize(
    "text, line, problem",
    [
        ("1.0,1.0\n2.0,1.0\n", 1, "no column 'x'"),
        ("x,z\n1.0,1.0\n", 1, "no column 'y'"),
        ("", None, "empty file"),
        ("# only a comment\n", None, "empty file"),
        ("x,y\n", 1, "no disks"),
        ("x,y,radius,r\n1,1,0.5,0.5\n", 1, "both 'radius' and 'r'"),
        ("x,y\n1.0,1.0\n2.0,abc\n", 3, "'abc' is not a number"),
        ("x,y\n1.0,1.0\n\n# c\n3.0,nan\n", 5, "not finite"),
        ("x,y\n1.0,inf\n", 2, "not finite"),
        ("x,y\n1.0,1.0\n2.0\n", 3, "expected at least 2 fields"),
        ("x,y,radius\n1.0,1.0,0.5\n3.0,1.0,0\n", 3, "radius must be > 0"),
        ("x,y,radius\n1.0,1.0,-0.5\n", 2, "radius must be > 0"),
        ("x,y\n1.0,1.0\n3.0,1.0\n1.5,1.5\n", 2, "disks on lines 2 and 4 overlap"),
        ("x,y\n1.0,1.0\n0.3,2.0\n", 3, "left wall"),
        ("x,y\n1.0,1.0\n4.8,2.0\n", 3, "right wall"),
        ("x,y\n1.0,0.3\n", 2, "below the base"),
    ],
)
def test_malformed_files_name_line_and_problem(tmp_path, text, line, problem):
    p = _write(tmp_path, text)
    with pytest.raises(PositionsFileError) as err:
        read_positions_csv(p, width=5.0)
    msg = str(err.value)
    assert str(p) in msg
    assert problem in msg
    assert err.value.line == line
    if line is not None:
        assert f"{p}:{line}:" in msg
    assert isinstance(err.value, ValueError)


def test_overlap_tolerance_is_respected(tmp_path):
    # centre distance 0.96: overlap 0.04 < 0.05 accepted, refused with overlap_tol = 0.03
    p = _write(tmp_path, "x,y\n1.0,0.5\n1.96,0.5\n")
    pos, _, _ = read_positions_csv(p, width=5.0)
    assert pos.shape == (2, 2)
    with pytest.raises(PositionsFileError, match="lines 2 and 3 overlap"):
        read_positions_csv(p, width=5.0, overlap_tol=0.03)

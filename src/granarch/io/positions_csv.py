"""Read disk positions from a CSV file (measured or exported packings).

Format
------
- Blank lines and lines starting with ``#`` are skipped (they still count for line numbers).
- The first other line is the header. It must name columns ``x`` and ``y``, and may name
  ``radius`` (or ``r``); names are case-insensitive, surrounding spaces ignored; other
  columns are ignored.
- One disk per following line, values in units of the disk diameter d, written as CSV
  numbers: an optional sign, decimal digits with an optional point, an optional exponent
  (``1.5``, ``-2``, ``3e-2``); Python's other float spellings (``1_0``, ``0x1p3``) are errors.
- UTF-8 text; a byte-order mark at the start (as spreadsheets write it) is allowed.

Positions are shifted into the box frame: ``x -> x - left_x`` (left wall at x = 0) and
``y -> y - base_y`` (base at y = 0). The box width is ``right_x - left_x`` or ``width``.

Every problem raises :class:`PositionsFileError` (a ``ValueError``) whose message starts
with ``path:line:``.
"""

from __future__ import annotations

import csv
import io
import math
import os
import re
from pathlib import Path

import numpy as np

from ..engine.geometry import coincident_centres, overlapping_pairs, wall_contacts
from ..engine.params import Box

__all__ = ["PositionsFileError", "read_positions_csv"]


class PositionsFileError(ValueError):
    """A malformed positions file; ``path`` and ``line`` (1-based, or None) name the place."""

    def __init__(self, path, line: int | None, problem: str):
        self.path = str(path)
        self.line = line
        self.problem = problem
        where = f"{self.path}:{line}" if line is not None else self.path
        super().__init__(f"{where}: {problem}")


def read_positions_csv(
    path: str | os.PathLike,
    radius: float = 0.5,
    left_x: float = 0.0,
    right_x: float | None = None,
    base_y: float = 0.0,
    overlap_tol: float = 0.05,
    *,
    width: float | None = None,
    outlet_width: float = 0.0,
    outlet_x: float | None = None,
) -> tuple[np.ndarray, np.ndarray, Box]:
    """Read disk centres (and radii) from a CSV file.

    Parameters
    ----------
    path : path-like
        The CSV file.
    radius : float
        [d] Radius of every disk when the file has no ``radius``/``r`` column.
    left_x : float
        [d] x of the left wall in the file's frame.
    right_x : float, optional
        [d] x of the right wall in the file's frame. Give this or ``width``.
    base_y : float
        [d] y of the base in the file's frame.
    overlap_tol : float
        [d] Largest overlap accepted between two disks, or of a disk past a wall or the base.
    width : float, optional
        [d] Box width, instead of ``right_x``.
    outlet_width : float
        [d] Width of an outlet in the base (a silo's; 0: none). A disk of a clog may hang
        into it.
    outlet_x : float, optional
        [d] Centre of the outlet, box frame (default: the middle of the base).

    Returns
    -------
    positions : ndarray, shape (N, 2)
        Centres [d] in the box frame.
    radii : ndarray, shape (N,)
        [d]
    box : granarch.Box
        Walls and base present, ``base_y = 0``, the outlet if one is given.

    Raises
    ------
    PositionsFileError
        A file that is not UTF-8, missing header or columns, non-numeric, NaN or infinite
        values, non-positive radius, two disks with the same centre or overlapping by more
        than ``overlap_tol`` (both lines named), a disk outside the box, or no disk at all.
    ValueError
        Neither or both of ``right_x`` and ``width``, a non-positive width, or an outlet
        that does not fit the base (its parameter named).
    """
    path = Path(path)
    if (right_x is None) == (width is None):
        raise ValueError("give exactly one of right_x and width (the box width is needed)")
    W = float(width) if width is not None else float(right_x) - float(left_x)
    if not (math.isfinite(W) and W > 0):
        raise ValueError(f"box width must be finite and > 0, got {W!r}")
    # the box is checked before the file is read (Box names a bad outlet parameter)
    box = Box(width=W, walls=True, base=True, base_y=0.0, outlet_width=outlet_width,
              outlet_x=outlet_x)

    header: list[str] | None = None
    header_line = None
    rows: list[tuple[int, list[str]]] = []
    for lineno, fields in _numbered_rows(io.StringIO(_read_text(path), newline="")):
        if not fields or all(not f.strip() for f in fields):
            continue
        if fields[0].lstrip().startswith("#"):
            continue
        if header is None:
            header = [f.strip().lower() for f in fields]
            header_line = lineno
            continue
        rows.append((lineno, fields))
    if header is None:
        raise PositionsFileError(path, None, "empty file: no header line naming columns x, y")
    for name in ("x", "y"):
        if name not in header:
            raise PositionsFileError(
                path, header_line,
                f"header has no column {name!r} (found {header}); a header naming x, y and "
                "optionally radius is required",
            )
    rcols = [c for c in ("radius", "r") if c in header]
    if len(rcols) == 2:
        raise PositionsFileError(path, header_line, "header names both 'radius' and 'r'")
    ix, iy = header.index("x"), header.index("y")
    ir = header.index(rcols[0]) if rcols else None
    if not rows:
        raise PositionsFileError(path, header_line, "no disks after the header")

    n = len(rows)
    pos = np.empty((n, 2))
    rad = np.empty(n)
    lines = np.empty(n, dtype=np.int64)
    for k, (lineno, fields) in enumerate(rows):
        lines[k] = lineno
        need = max(ix, iy, ir if ir is not None else 0) + 1
        if len(fields) < need:
            raise PositionsFileError(
                path, lineno, f"expected at least {need} fields, found {len(fields)}"
            )
        cols = [("x", ix), ("y", iy)] + ([(header[ir], ir)] if ir is not None else [])
        vals = []
        for name, c in cols:
            text = fields[c].strip()
            if text.lower().lstrip("+-") in _NON_FINITE:
                raise PositionsFileError(path, lineno, f"column {name!r}: {text!r} is not finite")
            if not _NUMBER.fullmatch(text):
                raise PositionsFileError(
                    path, lineno, f"column {name!r}: {text!r} is not a number (decimal digits, "
                    "an optional sign, point and exponent, as 1.5, -2, 3e-2)")
            v = float(text)
            if not math.isfinite(v):  # an exponent too large
                raise PositionsFileError(path, lineno, f"column {name!r}: {text!r} is not finite")
            vals.append(v)
        pos[k] = vals[0] - left_x, vals[1] - base_y
        rad[k] = vals[2] if ir is not None else radius
        if not rad[k] > 0:
            raise PositionsFileError(path, lineno, f"radius must be > 0, got {rad[k]!r}")

    try:
        coincident_centres(pos)
    except ValueError:
        order = np.lexsort((pos[:, 1], pos[:, 0]))
        k = np.flatnonzero((pos[order[1:]] == pos[order[:-1]]).all(axis=1))[0]
        a, c = sorted((int(lines[order[k]]), int(lines[order[k + 1]])))
        raise PositionsFileError(path, a, f"disks on lines {a} and {c} have the same centre "
                                 f"({pos[order[k], 0]:g}, {pos[order[k], 1]:g}) (box frame)"
                                 ) from None
    tol = float(overlap_tol)
    # the engine's geometry (engine/geometry.py): crossing a wall or overlapping by > tol
    base, lw, rw = wall_contacts(pos, rad, box, tol)
    out = np.flatnonzero(base | lw | rw)
    if out.size:
        k = int(out[0])  # the first such line of the file
        if lw[k]:
            problem = f"disk at x = {pos[k, 0]:g} (box frame) crosses the left wall at x = 0"
        elif rw[k]:
            problem = (f"disk at x = {pos[k, 0]:g} (box frame) crosses the right wall at "
                       f"x = {W:g}")
        else:
            problem = f"disk at y = {pos[k, 1]:g} (box frame) is below the base at y = 0"
        raise PositionsFileError(path, int(lines[k]), problem + " (outside the box)")
    pairs, ov = overlapping_pairs(pos, rad, tol)
    if len(pairs):
        i, j = pairs[:, 0], pairs[:, 1]
        b = int(np.argmin(np.minimum(lines[i], lines[j])))
        a, c = sorted((int(lines[i[b]]), int(lines[j[b]])))
        raise PositionsFileError(
            path, a,
            f"disks on lines {a} and {c} overlap by {ov[b]:.4g} d (> overlap_tol = {tol:g})",
        )
    return pos, rad, box


#: a number as a CSV file writes it (ASCII digits: no ``_`` separators, spaces or hex)
_NUMBER = re.compile(r"[+-]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][+-]?[0-9]+)?")
_NON_FINITE = ("nan", "inf", "infinity")


def _read_text(path: Path) -> str:
    """The file as UTF-8 text, a byte-order mark (as spreadsheets write it) dropped.

    Raises
    ------
    PositionsFileError
        Bytes that are not UTF-8, naming the line and the byte.
    """
    raw = path.read_bytes()
    try:
        return raw.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = raw[:exc.start].count(b"\n") + 1
        raise PositionsFileError(
            path, line, f"not UTF-8 text: byte 0x{raw[exc.start]:02x} at offset {exc.start} "
            "(save the file as UTF-8)") from None


def _numbered_rows(fh):
    """Yield (physical line number, fields) for every record of a CSV stream."""
    reader = csv.reader(fh)
    prev_end = 0
    for fields in reader:
        start = prev_end + 1
        prev_end = reader.line_num
        yield start, fields

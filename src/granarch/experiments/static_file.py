"""Arches of a packing given only as a positions file (paper Sec. V applied to data).

``analyze_positions_file`` reads a CSV of disk centres, assigns supports with a static
criterion, labels and tabulates arches and writes three files into ``outdir``:

- ``arches.csv``: the arch table (:func:`granarch.analysis.arches.arch_table`), one row per
  arch; ``disks`` is a space-separated list of disk indices from the left end to the right end.
- ``disks.csv``: ``disk, x, y, radius, left, right, arch``; positions in the box frame (left
  wall at x = 0, base at y = 0), ``arch`` = 0 for a disk in no arch.
- ``structure.json``: the statistics of :func:`granarch.analysis.structure.structure` (the
  per-disk labels and the arch table left out; they are in the CSV files) plus the inputs.

The ``granarch static`` CLI subcommand is a thin wrapper over this function.
"""

from __future__ import annotations

import math
import numbers
import os
from pathlib import Path

import numpy as np
import pandas as pd

from ..analysis.structure import static_arches
from ..io.positions_csv import read_positions_csv
from ..io.tables import to_jsonable, write_csv, write_json

__all__ = ["OUTPUT_FILES", "analyze_positions_file", "to_jsonable"]

#: the files written into ``outdir``
OUTPUT_FILES = ("arches.csv", "disks.csv", "structure.json")


def _number(name: str, value, *, lo: float | None = None, positive: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number, got {value!r}")
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"{name} must be finite, got {value!r}")
    if positive and not v > 0:
        raise ValueError(f"{name} must be > 0, got {value!r}")
    if lo is not None and v < lo:
        raise ValueError(f"{name} must be >= {lo:g}, got {value!r}")
    return v


def analyze_positions_file(
    csv_path: str | os.PathLike,
    width: float,
    outdir: str | os.PathLike,
    criterion: str = "random",
    contact_tol: float = 0.02,
    seed: int = 0,
    radius: float = 0.5,
    left_x: float = 0.0,
    base_y: float = 0.0,
    overwrite: bool = True,
    tie_tol: float = 0.0,
    outlet_width: float = 0.0,
    outlet_x: float | None = None,
) -> dict:
    """Static-criterion arch analysis of a positions file.

    Parameters
    ----------
    csv_path : path-like
        Positions file (see :mod:`!granarch.io.positions_csv`).
    width : float
        [d] Box width (distance between the side walls).
    outdir : path-like
        Output folder, created if missing.
    criterion : {"random", "lowest"}
        Static criterion (:func:`granarch.analysis.static.static_supports`).
    contact_tol : float
        [d] Gap accepted as a contact in measured positions.
    seed : int
        Seed of the random criterion.
    radius : float
        [d] Disk radius when the file has no radius column.
    left_x, base_y : float
        [d] Left wall and base in the file's frame.
    overwrite : bool
        Replace output files that exist; without it an existing ``arches.csv``,
        ``disks.csv`` or ``structure.json`` in ``outdir`` is an error.
    tie_tol : float
        [d] Tie tolerance of the side and chord tests
        (:func:`granarch.analysis.static.static_supports`); 0, the default, is the plain
        criterion. ``granarch image`` uses its contact tolerance: pass the same value to
        find the same arches from its positions file.
    outlet_width : float
        [d] Width of an outlet in the base (a silo's; 0, the default: none).
    outlet_x : float, optional
        [d] Centre of the outlet, box frame (default: the middle of the base).

    Returns
    -------
    dict
        ``n_disks``, ``n_arches``, ``arches_per_disk``, ``n_s`` (list),
        ``n_without_two_supports``, ``z_support_eq1``, ``z_support_direct``, ``z_mean``,
        ``phi_bulk``, ``phi_bed``, and the paths of the three files written
        (``arches_csv``, ``disks_csv``, ``structure_json``).

    Raises
    ------
    ValueError
        A bad argument (named in the message), e.g. ``contact_tol`` negative or NaN.
    FileExistsError
        An output file exists and ``overwrite`` is false.
    """
    width = _number("width", width, positive=True)
    contact_tol = _number("contact_tol", contact_tol, lo=0.0)
    tie_tol = _number("tie_tol", tie_tol, lo=0.0)
    radius = _number("radius", radius, positive=True)
    left_x, base_y = _number("left_x", left_x), _number("base_y", base_y)
    outlet_width = _number("outlet_width", outlet_width, lo=0.0)
    if outlet_x is not None:
        outlet_x = _number("outlet_x", outlet_x)
    if criterion not in ("random", "lowest"):
        raise ValueError(f"criterion must be 'random' or 'lowest', got {criterion!r}")
    if isinstance(seed, bool) or not isinstance(seed, numbers.Integral) or seed < 0:
        raise ValueError(f"seed must be an integer >= 0, got {seed!r}")
    outdir = Path(outdir)
    if outdir.exists() and not outdir.is_dir():
        raise NotADirectoryError(f"output {outdir} exists and is not a folder")
    there = [f for f in OUTPUT_FILES if (outdir / f).exists()]
    if there and not overwrite:
        raise FileExistsError(f"{outdir} already holds {', '.join(there)} (pass --overwrite "
                              "to replace them)")
    # the file is read and checked before the folder is made: a bad file leaves nothing
    pos, rad, box = read_positions_csv(
        csv_path, radius=radius, left_x=left_x, base_y=base_y, width=width,
        outlet_width=outlet_width, outlet_x=outlet_x)
    outdir.mkdir(parents=True, exist_ok=True)
    left, right, labels, table, st = static_arches(pos, rad, box, criterion=criterion,
                                                   seed=seed, contact_tol=contact_tol,
                                                   tie_tol=tie_tol)

    ints = ["label", "size", "left_end", "right_end", "left_base", "right_base"]
    arches = pd.DataFrame({c: np.asarray(table[c], np.int64) for c in ints})
    arches["span"] = np.asarray(table["span"], np.float64)
    arches["height"] = np.asarray(table["height"], np.float64)
    arches["disks"] = [" ".join(str(int(d)) for d in ds) for ds in list(table["disks"])]
    arches_csv = write_csv(outdir / "arches.csv", arches)

    disks_csv = write_csv(outdir / "disks.csv", {
        "disk": np.arange(pos.shape[0]), "x": pos[:, 0], "y": pos[:, 1], "radius": rad,
        "left": np.asarray(left, np.int64), "right": np.asarray(right, np.int64),
        "arch": np.asarray(labels, np.int64)})

    stats = {k: v for k, v in st.items() if k not in ("labels", "table")}
    meta = {
        "input": str(csv_path),
        "criterion": criterion,
        "seed": seed,
        "contact_tol": contact_tol,
        "tie_tol": tie_tol,
        "width": float(box.width),
        "radius_default": radius,
        "left_x": left_x,
        "base_y": base_y,
    }
    structure_json = write_json(outdir / "structure.json", {"inputs": meta, "structure": stats})

    return {
        "n_disks": int(pos.shape[0]),
        "n_arches": st["n_arches"],
        "arches_per_disk": st["arches_per_disk"],
        "n_s": st["n_s"].tolist(),
        "n_without_two_supports": st["n_without_two_supports"],
        "z_support_eq1": st["z_support_eq1"],
        "z_support_direct": st["z_support_direct"],
        "z_mean": st["z_mean"],
        "phi_bulk": st["phi_bulk"],
        "phi_bed": st["phi_bed"],
        "arches_csv": str(arches_csv),
        "disks_csv": str(disks_csv),
        "structure_json": str(structure_json),
    }

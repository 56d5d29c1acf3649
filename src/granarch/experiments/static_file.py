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

import csv
import json
import os
from pathlib import Path

import numpy as np

from ..analysis.arches import arch_labels, arch_table
from ..analysis.static import static_supports
from ..analysis.structure import find_contacts, structure
from ..io.positions_csv import read_positions_csv

__all__ = ["analyze_positions_file", "to_jsonable"]


def to_jsonable(obj):
    """Convert numpy scalars/arrays and dicts with int keys into JSON-ready objects
    (non-finite floats become None)."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, np.integer | np.bool_):
        return obj.item()
    if isinstance(obj, float | np.floating):
        v = float(obj)
        return v if np.isfinite(v) else None
    return obj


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
) -> dict:
    """Static-criterion arch analysis of a positions file.

    Parameters
    ----------
    csv_path : path-like
        Positions file (see :mod:`granarch.io.positions_csv`).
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

    Returns
    -------
    dict
        ``n_disks``, ``n_arches``, ``arches_per_disk``, ``n_s`` (list),
        ``n_without_two_supports``, ``z_support_eq1``, ``z_support_direct``, ``z_mean``,
        ``phi_bulk``, ``phi_bed``, and the paths of the three files written
        (``arches_csv``, ``disks_csv``, ``structure_json``).
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    pos, rad, box = read_positions_csv(
        csv_path, radius=radius, left_x=left_x, base_y=base_y, width=width
    )
    left, right = static_supports(pos, rad, box, criterion=criterion, seed=seed,
                                  contact_tol=contact_tol)
    labels = arch_labels(left, right)
    table = arch_table(labels, pos, left, right)
    contacts = find_contacts(pos, rad, box, contact_tol)
    st = structure(positions=pos, radii=rad, left=left, right=right, box=box,
                   contact_tol=contact_tol, contacts=contacts)

    arches_csv = outdir / "arches.csv"
    cols = ["label", "size", "left_end", "right_end", "left_base", "right_base", "span",
            "height", "disks"]
    with open(arches_csv, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for k in range(table["label"].size):
            row = [int(table[c][k]) for c in cols[:6]]
            row += [repr(float(table["span"][k])), repr(float(table["height"][k]))]
            row.append(" ".join(str(int(d)) for d in table["disks"][k]))
            w.writerow(row)

    disks_csv = outdir / "disks.csv"
    with open(disks_csv, "w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(["disk", "x", "y", "radius", "left", "right", "arch"])
        for i in range(pos.shape[0]):
            w.writerow([i, repr(float(pos[i, 0])), repr(float(pos[i, 1])), repr(float(rad[i])),
                        int(left[i]), int(right[i]), int(labels[i])])

    stats = {k: v for k, v in st.items() if k not in ("labels", "table")}
    meta = {
        "input": str(csv_path),
        "criterion": criterion,
        "seed": seed,
        "contact_tol": contact_tol,
        "width": float(box.width),
        "radius_default": radius,
        "left_x": left_x,
        "base_y": base_y,
    }
    structure_json = outdir / "structure.json"
    with open(structure_json, "w") as fh:
        json.dump(to_jsonable({"inputs": meta, "structure": stats}), fh, indent=2)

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

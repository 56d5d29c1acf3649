"""Arches of a series of photographs (``granarch image``).

For each photograph ``STEM.png`` (or .tif, .jpg) :func:`analyze_images` writes into the
output folder:

- ``STEM_positions.csv``: the detected disks in the positions format of
  :mod:`granarch.io.positions_csv` (``x``, ``y``, ``radius`` [d], box frame), read back by
  ``granarch static STEM_positions.csv --width W`` (``W`` is on the file's first line, a
  comment, with ``--outlet-width`` and ``--outlet-x`` when the line names an outlet); the
  detection's other columns follow (ignored by the reader);
- ``STEM_arches.csv``: the arch table, the columns of ``granarch static``'s ``arches.csv``
  (and each arch's ``confidence`` when asked for);
- ``STEM_overlay.png``: the photograph with the disks outlined and each arch's chain drawn;

and ``summary.csv``: one row per photograph, ``status`` ``ok`` or ``failed`` with the error,
the statistics of the packing and of the detection. A photograph that cannot be analysed
(an :class:`~granarch.imaging.errors.ImageError`) is reported and the others still
processed.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
import pandas as pd

from ..imaging.arches import SUMMARY_KEYS, image_arches
from ..imaging.detect import read_image
from ..imaging.errors import ImageError
from ..imaging.overlay import draw_overlay
from ..io.tables import write_csv

__all__ = ["SERIES_SUFFIXES", "analyze_images", "analyze_one", "arches_frame",
           "write_positions"]

#: the files written per photograph, after its stem
SERIES_SUFFIXES = ("_positions.csv", "_arches.csv", "_overlay.png")


def arches_frame(table: pd.DataFrame) -> pd.DataFrame:
    """The arch table as ``granarch static`` writes it (``disks`` space-separated)."""
    ints = ["label", "size", "left_end", "right_end", "left_base", "right_base"]
    out = pd.DataFrame({c: np.asarray(table[c], np.int64) for c in ints})
    out["span"] = np.asarray(table["span"], np.float64)
    out["height"] = np.asarray(table["height"], np.float64)
    out["disks"] = [" ".join(str(int(d)) for d in ds) for ds in list(table["disks"])]
    return out


def write_positions(path: str | os.PathLike, disks: pd.DataFrame) -> Path:
    """Write detected disks as a positions CSV (``x``, ``y``, ``radius`` first, [d]); its
    first line is a comment with the box width [d], the outlet's width and centre [d] if
    the photograph shows one, and the scale [px]."""
    path = Path(path)
    a = disks.attrs
    cols = ["x", "y", "radius"] + [c for c in disks.columns if c not in ("x", "y", "radius")]
    outlet = a.get("outlet")
    hole = ("" if outlet is None else
            f"outlet_width = {outlet[0]:.6f} d, outlet_x = {outlet[1]:.6f} d, ")
    with open(path, "w", newline="") as fh:
        fh.write(f"# granarch image: width = {a['width']:.6f} d, {hole}px_per_d = "
                 f"{a['px_per_d']:.4f} px, box_px = {tuple(round(v, 3) for v in a['box_px'])}"
                 f", lighting = {a['lighting']}, source = {Path(str(a['source'])).name}\n")
        disks[cols].to_csv(fh, index=False)
    return path


def analyze_one(path, outdir, options: dict, samples: int = 0) -> dict:
    """One photograph of :func:`analyze_images`: its three files written, its summary row
    returned (``status`` ``failed`` with the reason for an :class:`ImageError`); with
    ``samples``, the arches' confidence from that many redraws."""
    p, outdir = Path(path), Path(outdir)
    row = {"image": str(p), "status": "ok", "error": ""}
    try:
        grey, name = read_image(p)
        res = image_arches(grey, path=name, **options)
    except ImageError as exc:
        row.update(status="failed", error=exc.problem)
        return row
    res.disks.attrs["source"] = str(p)
    write_positions(outdir / f"{p.stem}_positions.csv", res.disks)
    arches = arches_frame(res.table)
    conf = res.confidence(samples) if samples else None
    if conf is not None:
        arches["confidence"] = conf
    write_csv(outdir / f"{p.stem}_arches.csv", arches)
    draw_overlay(grey, res, outdir / f"{p.stem}_overlay.png", confidence=conf)
    s = res.summary()
    s.pop("source")
    s["n_s"] = " ".join(str(int(v)) for v in s["n_s"])
    row.update(s)
    return row


def analyze_images(
    images: Sequence[str | os.PathLike],
    outdir: str | os.PathLike,
    *,
    px_per_d: float | None = None,
    lighting: str = "auto",
    box=None,
    radius_classes="auto",
    contact_tol: float | None = None,
    criterion: str = "random",
    seed: int = 0,
    tie_tol: float | None = None,
    overwrite: bool = False,
    progress: Callable | None = None,
    scheduler: str | None = None,
    n_workers: int | None = None,
    confidence: int = 0,
) -> tuple[pd.DataFrame, list[tuple[str, str]]]:
    """Detect, find the arches of and draw every photograph; write the summary.

    Parameters
    ----------
    images : sequence of path-like
        The photographs; their stems must differ.
    outdir : path-like
        Output folder, created if missing.
    px_per_d, lighting, box, radius_classes, contact_tol, criterion, seed, tie_tol
        As in :func:`granarch.imaging.arches.image_arches` (``px_per_d`` and ``box`` [px],
        ``contact_tol`` and ``tie_tol`` [d]).
    overwrite : bool
        Replace output files that exist; without it any of them existing is an error
        raised before anything is written.
    progress : callable, optional
        Wraps the sequence of photographs (e.g. ``tqdm.tqdm``); on Dask, any value shows
        a bar of the finished photographs.
    scheduler : str, optional
        Address ``tcp://host:port`` of a running Dask scheduler: the photographs are
        analysed there (:func:`!granarch.experiments.ensemble.apply`).
    n_workers : int, optional
        Analyse the photographs on a Dask ``LocalCluster`` of this many worker processes
        (>= 1). Without it or ``scheduler``, in this process. Either way the files are the
        same.
    confidence : int
        Redraws of the centres for each arch's confidence
        (:func:`!granarch.imaging.arches.arch_confidence`, seed 0): a ``confidence`` column
        of ``STEM_arches.csv``, and the arches under 0.95 dashed on the overlay; 0, the
        default, for none.

    Returns
    -------
    summary : pandas.DataFrame
        One row per photograph (also written as ``summary.csv``).
    failed : list of (str, str)
        The photographs that could not be analysed, with the reason.

    Raises
    ------
    FileExistsError
        An output file exists and ``overwrite`` is false.
    ValueError
        No photograph, two with the same stem, or a bad option (named).
    """
    paths = [Path(p) for p in images]
    if not paths:
        raise ValueError("images: no photograph given")
    stems = [p.stem for p in paths]
    dup = sorted({s for s in stems if stems.count(s) > 1})
    if dup:
        raise ValueError(f"images: two photographs share the name {dup[0]!r}; their outputs "
                         "would collide")
    outdir = Path(outdir)
    if outdir.exists() and not outdir.is_dir():
        raise NotADirectoryError(f"output {outdir} exists and is not a folder")
    targets = [outdir / f"{s}{suf}" for s in stems for suf in SERIES_SUFFIXES]
    targets.append(outdir / "summary.csv")
    there = [t.name for t in targets if t.exists()]
    if there and not overwrite:
        more = f" and {len(there) - 3} more" if len(there) > 3 else ""
        raise FileExistsError(f"{outdir} already holds {', '.join(there[:3])}{more} (pass "
                              "--overwrite to replace them)")
    if isinstance(confidence, bool) or not isinstance(confidence, int) or confidence < 0:
        raise ValueError(f"confidence must be an integer >= 0 (redraws), got {confidence!r}")
    if n_workers is not None and (isinstance(n_workers, bool)
                                  or not isinstance(n_workers, int) or n_workers < 1):
        raise ValueError(f"n_workers must be an integer >= 1, got {n_workers!r}")
    outdir.mkdir(parents=True, exist_ok=True)
    options = {"px_per_d": px_per_d, "lighting": lighting, "box": box,
               "radius_classes": radius_classes, "contact_tol": contact_tol,
               "criterion": criterion, "seed": seed, "tie_tol": tie_tol}
    if scheduler is None and n_workers is None:
        it = progress(paths) if progress is not None else paths
        rows = [analyze_one(p, outdir, options, confidence) for p in it]
    else:
        from .ensemble import apply

        rows = apply(analyze_one, [(p, outdir, options, confidence) for p in paths],
                     scheduler=scheduler, n_workers=n_workers, progress=progress is not None,
                     desc="photographs")
    failed = [(r["image"], r["error"]) for r in rows if r["status"] == "failed"]
    cols = ["image", "status", "error", *SUMMARY_KEYS, "px_per_d", "width", "outlet_width",
            "blocking_arch_size", "sigma_pos", "contact_tol", "tie_tol", "lighting",
            "criterion", "seed"]
    summary = pd.DataFrame(rows).reindex(columns=cols)
    for c in ("n_disks", "n_arches", "n_without_two_supports", "blocking_arch_size", "seed"):
        summary[c] = summary[c].astype("Int64")  # a failed photograph's row stays empty
    write_csv(outdir / "summary.csv", summary)
    return summary, failed

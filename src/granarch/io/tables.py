"""Tables and JSON files written by the command line and the experiments (every CSV and JSON
file granarch writes goes through here).

CSV through pandas (``DataFrame.to_csv``): floats are written with Python's shortest
round-trip repr, so reading a file back gives the same numbers bit for bit, unless a
``float_format`` rounds them for reading (the reproduction's tables). JSON through
:func:`to_jsonable` (numpy scalars and arrays to plain Python, non-finite floats to
``null``, dict keys to strings).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pandas as pd

from .store import check_target

__all__ = ["to_jsonable", "write_csv", "write_json", "write_tables"]


def to_jsonable(obj):
    """Convert numpy scalars/arrays, DataFrames and dicts with int keys into JSON-ready
    objects (non-finite floats become None)."""
    if isinstance(obj, pd.DataFrame):
        return to_jsonable(obj.to_dict(orient="list"))
    if isinstance(obj, pd.Series):
        return to_jsonable(obj.tolist())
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
    if isinstance(obj, os.PathLike):
        return str(obj)
    return obj


def write_csv(path: str | os.PathLike, table, *, float_format: str | None = None) -> Path:
    """Write a table as CSV with a header row, creating the folder.

    Parameters
    ----------
    path : path-like
    table : pandas.DataFrame or dict of equal-length columns
        Written without the index.
    float_format : str, optional
        ``%``-format of floats (e.g. ``"%.6g"``); by default the shortest round-trip repr.

    Returns
    -------
    pathlib.Path
    """
    path = Path(path)
    df = table if isinstance(table, pd.DataFrame) else pd.DataFrame(dict(table))
    path.parent.mkdir(parents=True, exist_ok=True)
    check_target(path, "file")  # never through a symbolic link
    df.to_csv(path, index=False, float_format=float_format)
    return path


def write_json(path: str | os.PathLike, obj, *, indent: int = 2,
               ensure_ascii: bool = True) -> Path:
    """Write ``to_jsonable(obj)`` as JSON, creating the folder; ``ensure_ascii=False`` keeps
    Γ, ⟨z⟩ and the like readable (as :func:`json.dumps`)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    check_target(path, "file")  # never through a symbolic link
    path.write_text(json.dumps(to_jsonable(obj), indent=indent, ensure_ascii=ensure_ascii))
    return path


def write_tables(outdir: str | os.PathLike, tables: dict) -> list[Path]:
    """Write each ``{file name: table}`` in ``outdir``, in order: a name ending in ``.json``
    with :func:`write_json`, any other with :func:`write_csv`.

    Returns
    -------
    list of pathlib.Path
        The files written, in the order of ``tables``.
    """
    out = Path(outdir)
    return [(write_json if name.endswith(".json") else write_csv)(out / name, table)
            for name, table in tables.items()]

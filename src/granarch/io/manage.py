"""Whole archives of either kind (run or silo): what one is, and copying, moving,
verifying, truncating and packing it (``granarch archive``, ``docs/archive.md``)."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from . import archive as run_archive
from . import silo_archive, store
from .store import ArchiveError

__all__ = ["archive_info", "copy", "kind_of", "move", "pack", "truncate", "verify"]


def kind_of(path: str | Path) -> str:
    """``"silo"`` for a silo archive, ``"run"`` otherwise (checked when it is opened)."""
    return "silo" if silo_archive.is_silo_archive(path) else "run"


def _ops(path):
    if kind_of(path) == "silo":
        S = silo_archive
        return (S.LAYOUT, S.READABLE_VERSIONS, S.copy_silo_archive, S.move_silo_archive,
                S.verify_silo_archive, S.truncate_silo_archive, S.pack_silo_archive)
    A = run_archive
    return (A.LAYOUT, A.READABLE_VERSIONS, A.copy_archive, A.move_archive, A.verify_archive,
            A.truncate_archive, A.pack_archive)


def archive_info(path: str | Path) -> pd.DataFrame:
    """One row describing the archive at ``path``: ``path``, ``kind`` (run, silo),
    ``schema_version``, ``form`` (``head``: a head file and its data folder, being
    written; ``packed``: one self-contained HDF5 file), ``records`` (taps or clogs),
    ``planned``, ``checksums`` (False for archives written before they had them),
    ``archive_id`` and ``data`` (the data folder, or the file itself when packed)."""
    path = Path(path)
    layout, versions, *_ = _ops(path)
    if kind_of(path) == "run" and run_archive.schema_version(path) == 1:
        return pd.DataFrame([{"path": str(path), "kind": "run", "schema_version": 1,
                              "form": "single file (version 1)",
                              "records": run_archive.n_taps(path), "planned": None,
                              "checksums": False, "archive_id": "", "data": str(path)}])
    with store.Reader(path, layout, versions=versions) as r:
        r.bind()
        planned = r.f.attrs.get("n_planned")
        return pd.DataFrame([{
            "path": str(path), "kind": kind_of(path), "schema_version": r.version,
            "form": r.form, "records": r.n,
            "planned": None if planned is None else int(planned),
            "checksums": r.indexed, "archive_id": r.archive_id,
            "data": str(path if r.form == "packed" else r.dir)}])


def copy(src, dst, *, overwrite: bool = False) -> Path:
    """Copy an archive to ``dst`` (an independent archive with its own id)."""
    return _ops(src)[2](src, dst, overwrite=overwrite)


def move(src, dst, *, overwrite: bool = False) -> Path:
    """Move an archive (head and data together) to ``dst``."""
    return _ops(src)[3](src, dst, overwrite=overwrite)


def verify(path) -> int | None:
    """The first record whose stored bytes fail their checksums, or None when every one
    passes (a bad head or checkpoint raises :class:`ArchiveError`)."""
    return _ops(path)[4](path)


def truncate(path, keep: int) -> None:
    """Keep the first ``keep`` records (the rest are dropped; the archive can no longer be
    resumed, unless ``keep`` is all of them)."""
    if not isinstance(keep, int) or isinstance(keep, bool) or keep < 0:
        raise ValueError(f"keep must be a whole number >= 0, got {keep!r}")
    _ops(path)[5](path, keep)


def pack(path) -> bool:
    """Make an archive one ordinary HDF5 file; False if it was packed already."""
    return _ops(path)[6](path)


__all__ += ["ArchiveError"]

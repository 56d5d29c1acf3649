"""The writer of schema version 1 of the run archive, kept only to make version-1 archives
for the tests (granarch writes version 3).

Version 1 is one self-contained HDF5 file; every change is made to a copy ``<name>.tmp``
that is then moved over the archive (``os.replace``), so one append copies the whole file.
:mod:`granarch.io.archive` reads these files (and upgrades one to version 2 on its first
append); ``docs/archive.md`` describes both layouts.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable, Mapping
from datetime import UTC, datetime
from pathlib import Path

import h5py
import numpy as np

from granarch.engine.state import DICT_FIELDS, State
from granarch.io.archive import (
    FORMAT,
    SCALAR_COLUMNS,
    ArchiveError,
    config_diff,
    read_config,
)
from granarch.io.config import RunConfig

_STR = h5py.string_dtype("utf-8")


def _dtype(d):
    return _STR if d == "str" else np.dtype(d)


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_dir(path: Path) -> None:
    _fsync_file(path if str(path) else Path("."))


def _write_checkpoint(c: h5py.Group, state) -> None:
    d = state.to_dict() if isinstance(state, State) else state
    for k, v in d.items():
        if k in DICT_FIELDS:
            c.attrs[k] = json.dumps(v)
        else:
            c.create_dataset(k, data=np.asarray(v))


__all__ = ["SCHEMA_VERSION", "append_tap", "atomic_update", "create_archive"]

SCHEMA_VERSION = 1


def _tmp_path(path: Path) -> Path:
    return path.with_name(path.name + ".tmp")


def atomic_update(path: str | Path, change: Callable[[h5py.File], None], *,
                  create: bool = False) -> None:
    """Apply ``change`` to the archive at ``path`` atomically (copy, change, fsync, replace).

    With ``create=True`` a new file is written (replacing any file at ``path`` only at the
    very end).
    """
    path = Path(path)
    tmp = _tmp_path(path)
    if create:
        if tmp.exists():
            tmp.unlink()
        mode = "w"
    else:
        shutil.copyfile(path, tmp)
        mode = "r+"
    kw = {"fs_strategy": "fsm", "fs_persist": True, "libver": ("v110", "latest")} if create else {}
    with h5py.File(tmp, mode, **kw) as f:
        change(f)
    _fsync_file(tmp)
    os.replace(tmp, path)
    _fsync_dir(path.parent)


def create_archive(path: str | Path, cfg: RunConfig, schedule: list[tuple[float, str, int]],
                   radii: np.ndarray, initial: dict, state: State | Mapping, *,
                   version: str) -> None:
    """Write a new archive with no finished tap and the start state as checkpoint."""
    radii = np.asarray(radii, np.float64)
    n = radii.shape[0]

    def change(f: h5py.File) -> None:
        f.attrs["format"] = FORMAT
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["granarch_version"] = version
        f.attrs["config"] = cfg.to_toml()
        f.attrs["seed"] = cfg.seed
        f.attrs["created"] = datetime.now(UTC).isoformat(timespec="seconds")
        f.attrs["n_planned"] = len(schedule)
        s = f.create_group("schedule")
        s["gamma"] = np.array([g for g, _, _ in schedule], np.float64)
        s.create_dataset("branch", data=[b for _, b, _ in schedule], dtype=_STR)
        s["cycle"] = np.array([c for _, _, c in schedule], np.int64)
        f.create_group("bed")["radii"] = radii
        ini = f.create_group("initial")
        for k, v in initial.items():
            ini[k] = v
        t = f.create_group("taps")
        for k, d in SCALAR_COLUMNS.items():
            t.create_dataset(k, shape=(0,), maxshape=(None,), dtype=_dtype(d), chunks=(256,))
        t.create_dataset("positions", shape=(0, n, 2), maxshape=(None, n, 2), dtype=np.float64,
                         chunks=(1, n, 2))
        for k, d in (("omega", np.float64), ("left", np.int64), ("right", np.int64)):
            t.create_dataset(k, shape=(0, n), maxshape=(None, n), dtype=d, chunks=(1, n))
        for k in ("n_s_offsets", "arch_offsets"):
            t.create_dataset(k, data=np.zeros(1, np.int64), maxshape=(None,), chunks=(256,))
        for k, d in (("n_s", np.int64), ("arch_size", np.int64), ("arch_span", np.float64)):
            t.create_dataset(k, shape=(0,), maxshape=(None,), dtype=d, chunks=(4096,))
        _replace_checkpoint(f, state, next_tap=0)

    atomic_update(path, change, create=True)


def _replace_checkpoint(f: h5py.File, state: State | Mapping, next_tap: int) -> None:
    if "checkpoint" in f:
        del f["checkpoint"]
    c = f.create_group("checkpoint")
    _write_checkpoint(c, state)
    c.attrs["next_tap"] = int(next_tap)


def _append(ds: h5py.Dataset, values) -> None:
    values = np.asarray(values) if ds.dtype != _STR else values
    m = len(values)
    k = ds.shape[0]
    ds.resize(k + m, axis=0)
    ds[k:k + m] = values


def append_tap(path: str | Path, cfg: RunConfig, row: dict, arrays: dict,
               state: State | Mapping) -> None:
    """Append one finished tap and the checkpoint after it, atomically.

    Parameters
    ----------
    row : dict
        One value per :data:`SCALAR_COLUMNS`.
    arrays : dict
        ``positions (N,2), omega (N,), left (N,), right (N,), n_s (S,), arch_size (A,),
        arch_span (A,)``.
    state : State or dict
        :meth:`granarch.Simulation.state` after the tap (or its dict form, stored as it
        is).

    Raises
    ------
    ArchiveError
        The file is not an archive of schema :data:`SCHEMA_VERSION`, was written for a
        different config, or ``row['tap']`` is not the next tap.
    """
    path = Path(path)
    stored = read_config(path)
    with h5py.File(path, "r") as f:
        if int(f.attrs["schema_version"]) != SCHEMA_VERSION:
            raise ArchiveError(f"{path}: not a version-1 archive")
        have = f["taps"]["tap"].shape[0]
    if stored != cfg:
        raise ArchiveError(f"{path}: the archive holds a run of a different config "
                           f"({', '.join(config_diff(stored, cfg))}); refusing to append")
    if int(row["tap"]) != have:
        raise ArchiveError(f"{path}: archive has {have} taps, cannot append tap {row['tap']}")

    def change(f: h5py.File) -> None:
        t = f["taps"]
        for k in SCALAR_COLUMNS:
            _append(t[k], [row[k]])
        for k in ("positions", "omega", "left", "right"):
            _append(t[k], np.asarray(arrays[k])[None])
        for flat, off in (("n_s", "n_s_offsets"), ("arch_size", "arch_offsets")):
            _append(t[flat], arrays[flat])
            _append(t[off], [t[flat].shape[0]])
        _append(t["arch_span"], arrays["arch_span"])
        _replace_checkpoint(f, state, next_tap=have + 1)

    atomic_update(path, change)

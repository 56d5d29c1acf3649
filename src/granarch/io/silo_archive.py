"""The silo archive: one HDF5 head file per silo run and a folder of clog data beside it
(``docs/archive.md``), written like the run archive (:mod:`granarch.io.archive`).

Layout (format ``granarch-silo``, schema version 1)::

    silo.h5                HDF5, small; replaced as a whole (atomically) after every clog
        /                  attrs: format="granarch-silo", schema_version=1,
                                  granarch_version, config (TOML text), seed, created
                                  (ISO 8601, UTC), n_planned, n_clogs, clogs_dir
        /bed/radii         (N,) [d] at the opening of the outlet
        /initial/          positions, left, right when the outlet was opened
        /checkpoint/       the simulation's State after the last record (as in the run
                           archive), attrs rng (the re-insertion generator's state, JSON),
                           exits, next_clog (= n_clogs)
        /clogs/            HDF5 external datasets whose bytes live in silo.h5.clogs/:
            table (C,)     compound row of CLOG_COLUMNS, one per avalanche
            arch (flat) + arch_end (C,)            the clogging arch, chain order
            angles (flat) + angles_end (C,)        its vertex angles [deg]
            exit_times (flat) + exits_end (C,)     one time per disk that left
            positions (flat, 2), radii, left, right (flat) + disks_end (C,)
                                                   the configuration at the clog
    silo.h5.clogs/         one raw little-endian file per /clogs dataset, append-only

A record is appended in two steps, as a tap is: the bytes go to the end of the raw files
(cut back first to the length the head records) and are ``fsync``-ed; then a new head is
written beside the old one and moved over it, the commit. So a ``kill -9`` at any instant
leaves the archive of the last finished record, and the cost of an append does not grow
with the records stored.
"""

from __future__ import annotations

import json
import os
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pandas as pd

from ..engine.interrupt import deferred_sigint
from ..engine.params import Box
from .archive import (
    ArchiveError,
    _append_raw,
    _check_writable_dir,
    _checked,
    _fsync_dir,
    _fsync_file,
    _Head,
    _read_checkpoint,
    _text,
    _truncate_raw,
    _write_checkpoint,
    config_diff,
)
from .config import RunConfig

__all__ = [
    "CLOG_COLUMNS",
    "FORMAT",
    "append_clog",
    "create_silo_archive",
    "is_silo_archive",
    "load_clog",
    "load_silo_checkpoint",
    "n_clogs",
    "read_angles",
    "read_clogs",
    "read_exit_times",
    "read_silo_config",
]

FORMAT = "granarch-silo"
SCHEMA_VERSION = 1

#: the scalar columns of one record and their dtypes (``restart`` is a short string)
CLOG_COLUMNS: dict[str, Any] = {
    "clog": "<i8", "size": "<i8", "start": "<f8", "last_exit": "<f8", "end": "<f8",
    "duration": "<f8", "clogged": "?", "n_disks": "<i8", "exits_total": "<i8",
    "arch_size": "<i8", "arch_span": "<f8", "arch_height": "<f8", "aspect_ratio": "<f8",
    "max_angle": "<f8", "n_defects": "<i8", "rules_arch_size": "<i8",
    "arch_unsupported": "<i8", "restart": "S8", "broken": "?",
    "break_time": "<f8", "break_gamma": "<f8", "removed_disk": "<i8", "step_count": "<i8",
    "sim_time": "<f8",
}
TABLE_DTYPE = np.dtype(list(CLOG_COLUMNS.items()))
# flat datasets: dtype, trailing shape, and the end-offset dataset that indexes them
_FLAT = {"arch": ("<i8", (), "arch_end"), "angles": ("<f8", (), "angles_end"),
         "exit_times": ("<f8", (), "exits_end"), "positions": ("<f8", (2,), "disks_end"),
         "radii": ("<f8", (), "disks_end"), "left": ("<i8", (), "disks_end"),
         "right": ("<i8", (), "disks_end")}
_ENDS = {"arch_end": "arch", "angles_end": "angles", "exits_end": "exit_times",
         "disks_end": "positions"}
_NAMES = ("table", *_FLAT, *_ENDS)


def _dtype_of(name: str) -> tuple[np.dtype, tuple]:
    if name == "table":
        return TABLE_DTYPE, ()
    if name in _ENDS:
        return np.dtype("<i8"), ()
    dt, tail, _ = _FLAT[name]
    return np.dtype(dt), tail


def _clogs_dir(path: Path, name: str | None = None) -> Path:
    return path.with_name(name if name is not None else path.name + ".clogs")


def _write_head(path: Path, head: dict, ext: dict[str, int]) -> None:
    """Write the head with the extents ``ext`` to ``<path>.tmp``, fsync, move it over
    ``path`` (the commit)."""
    tmp = path.with_name(path.name + ".tmp")
    with h5py.File(tmp, "w", libver=("v110", "latest")) as f:
        for k, v in head["attrs"].items():
            f.attrs[k] = v
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["n_clogs"] = int(ext["table"])
        f.attrs["clogs_dir"] = head["clogs_dir"]
        f.create_group("bed")["radii"] = np.asarray(head["radii"], np.float64)
        ini = f.create_group("initial")
        for k, v in head["initial"].items():
            ini[k] = v
        c = f.create_group("checkpoint")
        _write_checkpoint(c, head["state"]["sim"])
        c.attrs["rng"] = json.dumps(head["state"]["rng"])
        c.attrs["exits"] = int(head["state"]["exits"])
        c.attrs["next_clog"] = int(ext["table"])
        g = f.create_group("clogs")
        for name in _NAMES:
            dt, tail = _dtype_of(name)
            g.create_dataset(name, shape=(int(ext[name]),) + tail, dtype=dt,
                             external=[(f"{head['clogs_dir']}/{name}.raw", 0,
                                        h5py.h5f.UNLIMITED)])
    _fsync_file(tmp)
    os.replace(tmp, path)
    _fsync_dir(path.parent if str(path.parent) else Path("."))


class _Silo(_Head):
    """An open, checked silo archive (a context manager)."""

    what = "silo archive"

    def _check(self) -> None:
        f, path = self.f, self.path
        fmt = _text(f.attrs.get("format", ""))
        if fmt != FORMAT:
            raise ArchiveError(f"{path}: not a granarch silo archive (format = {fmt!r}, "
                               f"expected {FORMAT!r})")
        ver = int(f.attrs.get("schema_version", -1))
        if ver != SCHEMA_VERSION:
            raise ArchiveError(f"{path}: silo archive schema version {ver}, this granarch "
                               f"reads version {SCHEMA_VERSION}")
        for g in ("clogs", "checkpoint", "bed", "initial"):
            if g not in f:
                raise ArchiveError(f"{path}: silo archive is missing /{g} (truncated?)")
        missing = [k for k in _NAMES if k not in f["clogs"]]
        if missing:
            raise ArchiveError(f"{path}: silo archive is missing the datasets {missing}")
        self.C = int(f["clogs"]["table"].shape[0])
        if int(f.attrs.get("n_clogs", -1)) != self.C:
            raise ArchiveError(f"{path}: the head records {f.attrs.get('n_clogs')} clogs but "
                               f"its table has {self.C}")
        self.dir = _clogs_dir(path, _text(f.attrs.get("clogs_dir", path.name + ".clogs")))
        self._external(f["clogs"], _NAMES, self.dir, f"{self.C} records")

    def offsets(self, flat: str) -> np.ndarray:
        return np.concatenate([[0], self.read(_FLAT[flat][2])]).astype(np.int64)

    def index(self, k: int) -> int:
        kk = int(k) + (self.C if int(k) < 0 else 0)
        if not 0 <= kk < self.C:
            raise IndexError(f"{self.path}: clog {k} out of range, the archive holds "
                             f"{self.C} records")
        return kk


def is_silo_archive(path: str | Path) -> bool:
    """``path`` is an HDF5 file written by :func:`create_silo_archive`."""
    path = Path(path)
    if not path.is_file() or not h5py.is_hdf5(path):
        return False
    try:
        with h5py.File(path, "r") as f:
            return _text(f.attrs.get("format", "")) == FORMAT
    except OSError:
        return False


# ---------------------------------------------------------------------- writing
def create_silo_archive(path: str | Path, cfg: RunConfig, radii, initial: Mapping,
                        state: Mapping, *, version: str) -> None:
    """Write a new silo archive with no record and ``state`` as its checkpoint, replacing
    any at ``path`` (its clog data too).

    Parameters
    ----------
    path : path-like
        The head file; the records go to the folder ``<path>.clogs``.
    cfg : RunConfig
        A config with ``protocol.kind = "silo"``.
    radii : (N,) array
        [d] at the opening.
    initial : dict
        ``positions (N, 2)``, ``left``, ``right`` at the opening.
    state : dict
        :meth:`granarch.Silo.state` at the opening.
    version : str
        granarch version written into the head.
    """
    path = Path(path)
    _check_writable_dir(path)
    if not isinstance(cfg, RunConfig) or cfg.protocol.kind != "silo":
        raise TypeError("cfg must be a RunConfig with protocol.kind = 'silo'")
    head = {"attrs": {"format": FORMAT, "granarch_version": version, "config": cfg.to_toml(),
                      "seed": cfg.seed,
                      "created": datetime.now(UTC).isoformat(timespec="seconds"),
                      "n_planned": cfg.silo.clogs},
            "radii": np.asarray(radii, np.float64), "initial": dict(initial),
            "state": state, "clogs_dir": path.name + ".clogs"}
    with deferred_sigint(commit=True):
        # commit the empty head first: from then on the old bytes are past its extents
        _write_head(path, head, dict.fromkeys(_NAMES, 0))
        _truncate_raw(_clogs_dir(path))


def _row_bytes(row: Mapping) -> bytes:
    missing = [k for k in CLOG_COLUMNS if k not in row]
    if missing:
        raise ValueError(f"row lacks the columns {missing}")
    rec = np.zeros(1, TABLE_DTYPE)
    for k, d in CLOG_COLUMNS.items():
        rec[k] = str(row[k]).encode() if d == "S8" else row[k]
    return rec.tobytes()


def append_clog(path: str | Path, cfg: RunConfig, row: Mapping, arrays: Mapping,
                state: Mapping) -> None:
    """Append one record (an avalanche, its clog and how it was broken) and the
    checkpoint after it, crash-safely (see the module docstring).

    Parameters
    ----------
    row : dict
        One value per :data:`CLOG_COLUMNS`; ``row['clog']`` must be the next record.
    arrays : dict
        ``arch (s,)`` disk indices, ``angles (s-2,)`` [deg], ``exit_times (K,)``
        [sqrt(d/g)], and the configuration at the clog: ``positions (N, 2)`` [d],
        ``radii (N,)`` [d], ``left``, ``right (N,)``.
    state : dict
        :meth:`granarch.Silo.state` after the record.

    Raises
    ------
    ArchiveError
        Not a silo archive, another config, or not the next record.
    ValueError
        ``arrays`` of inconsistent shapes.
    """
    path = Path(path)
    with _Silo(path) as a:
        stored, have = a.config(), a.C
        ext = {k: int(a.f["clogs"][k].shape[0]) for k in _NAMES}
        head = {"attrs": {k: a.f.attrs[k] for k in ("format", "granarch_version", "config",
                                                      "seed", "created", "n_planned")},
                "radii": a.f["bed"]["radii"][()],
                "initial": {k: v[()] for k, v in a.f["initial"].items()},
                "clogs_dir": a.dir.name}
    if stored != cfg:
        raise ArchiveError(f"{path}: the archive holds a silo of a different config "
                           f"({', '.join(config_diff(stored, cfg))}); refusing to append")
    if int(row["clog"]) != have:
        raise ArchiveError(f"{path}: archive has {have} records, cannot append record "
                           f"{row['clog']}")
    n = len(np.asarray(arrays["radii"]))
    data: dict[str, bytes] = {"table": _row_bytes(row)}
    for k, (dt, tail, _) in _FLAT.items():
        v = np.ascontiguousarray(arrays[k], dtype=dt)
        if v.ndim != 1 + len(tail) or v.shape[1:] != tail:
            raise ValueError(f"arrays[{k!r}] must have shape (K,{' 2' if tail else ''}), "
                             f"got {v.shape}")
        if _FLAT[k][2] == "disks_end" and len(v) != n:
            raise ValueError(f"arrays[{k!r}] must have one row per disk ({n}), got {len(v)}")
        data[k] = v.tobytes()
    new = dict(ext)
    for k in data:
        dt, tail = _dtype_of(k)
        new[k] = ext[k] + len(data[k]) // (dt.itemsize * int(np.prod(tail, dtype=np.int64)))
    for k, flat in _ENDS.items():
        data[k] = np.array([new[flat]], "<i8").tobytes()
        new[k] = ext[k] + 1
    head["state"] = state
    cdir = _clogs_dir(path, head["clogs_dir"])
    with deferred_sigint(commit=True):  # a stop signal waits for the commit: the record is kept
        cdir.mkdir(exist_ok=True)
        for k, b in data.items():
            dt, tail = _dtype_of(k)
            size = dt.itemsize * int(np.prod(tail, dtype=np.int64))
            _append_raw(cdir / f"{k}.raw", ext[k] * size, b)
        _fsync_dir(cdir)
        _write_head(path, head, new)


# ---------------------------------------------------------------------- reading
def read_silo_config(path: str | Path) -> RunConfig:
    """The :class:`RunConfig` stored in a silo archive."""
    with _Silo(path) as a:
        return a.config()


def n_clogs(path: str | Path) -> int:
    """Records stored (finished avalanches)."""
    with _Silo(path) as a:
        return a.C


def read_clogs(path: str | Path) -> pd.DataFrame:
    """One row per avalanche and the clog that ended it.

    Returns
    -------
    pandas.DataFrame
        Columns: ``clog`` (record index); ``size`` (disks that left); ``start``,
        ``last_exit``, ``end``, ``duration`` [sqrt(d/g)]; ``clogged`` (False: the flow
        went on for ``silo.max_flow_time`` and the record is a stretch of flow);
        ``n_disks``; ``exits_total`` (since the outlet opened); the clogging arch:
        ``arch_size`` (0: no arch spans the outlet), ``arch_span``, ``arch_height`` [d],
        ``aspect_ratio`` [1], ``max_angle`` [deg], ``n_defects`` (vertex angles above
        180°), ``rules_arch_size`` (the arch over the outlet by the support rules,
        :func:`granarch.analysis.clog.clogging_arch`; 0: none), ``arch_unsupported``
        (disks of the clogging arch without two supports by the rules); the restart:
        ``restart`` (remove, vibrate, ramp, or ``none`` after an unclogged record),
        ``broken``, ``break_time`` [sqrt(d/g)], ``break_gamma`` [g], ``removed_disk``;
        ``step_count`` [steps], ``sim_time`` [sqrt(d/g)] after the record; and
        ``outlet_width`` [d] from the config.
    """
    with _Silo(path) as a:
        rows = a.read("table")
        cfg = a.config()
    df = pd.DataFrame({k: (np.char.decode(rows[k]).astype(str) if d == "S8" else rows[k])
                       for k, d in CLOG_COLUMNS.items()})
    df["outlet_width"] = cfg.silo.outlet_width
    return df


def _ragged(path, flat: str, col: str) -> pd.DataFrame:
    with _Silo(path) as a:
        off, v = a.offsets(flat), a.read(flat)
    clog = np.repeat(np.arange(len(off) - 1), np.diff(off))
    return pd.DataFrame({"clog": clog, col: v})


def read_angles(path: str | Path) -> pd.DataFrame:
    """The vertex angles of every clogging arch: columns ``clog``, ``position`` (1 ..
    s - 2 along the arch from its left end) and ``angle`` [deg] (> 180: a defect)."""
    df = _ragged(path, "angles", "angle")
    df.insert(1, "position", df.groupby("clog").cumcount() + 1)
    return df


def read_exit_times(path: str | Path) -> pd.DataFrame:
    """One row per disk that left: ``clog`` (its avalanche) and ``time`` [sqrt(d/g)], the
    end of the chunk in which it left (the discharge curve)."""
    return _ragged(path, "exit_times", "time")


def load_clog(path: str | Path, k: int) -> dict:
    """The configuration at the clog of record ``k`` (negative counts from the end).

    Returns
    -------
    dict
        ``clog`` (index), ``positions (N, 2)`` [d], ``radii (N,)`` [d], ``left``,
        ``right`` (N,), ``arch`` (the clogging arch's disks,
        :func:`granarch.analysis.clog.blocking_arch`, left end first; empty when none),
        ``angles`` [deg], ``time`` [sqrt(d/g)] of the clog, ``clogged``, and ``box``
        (:class:`granarch.Box` with the outlet).
    """
    with _Silo(path) as a:
        kk = a.index(k)
        cfg = a.config()
        row = a.read("table", kk)
        out = {"clog": kk, "time": float(row["end"]), "clogged": bool(row["clogged"])}
        for flat in _FLAT:
            off = a.offsets(flat)
            out[flat] = a.read(flat, np.s_[off[kk]:off[kk + 1]])
    out.pop("exit_times")
    out["box"] = Box(width=cfg.bed.width, outlet_width=cfg.silo.outlet_width,
                     outlet_x=cfg.outlet_x())
    return out


def load_silo_checkpoint(path: str | Path) -> tuple[dict, int]:
    """The silo's state after the last record (:meth:`granarch.Silo.state` form) and the
    index of the next record."""
    path = Path(path)
    with _Silo(path) as a:
        c = a.f["checkpoint"]
        sim = _read_checkpoint(c, path)
        state = {"sim": _checked(sim, f"{path}: checkpoint"),
                 "rng": json.loads(_text(c.attrs["rng"])), "exits": int(c.attrs["exits"])}
        nxt = int(c.attrs["next_clog"])
        if nxt != a.C:
            raise ArchiveError(f"{path}: checkpoint is for record {nxt} but the archive "
                               f"holds {a.C}")
    return state, nxt

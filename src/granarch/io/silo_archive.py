"""The silo archive: the schema of a silo run on the append store
(:mod:`granarch.io.store`, ``docs/archive.md``).

Layout (format ``granarch-silo``, schema version 2)::

    silo.h5                HDF5 head, small; replaced as a whole (atomically) after every
                           record
        /                  attrs: format="granarch-silo", schema_version=2,
                                  granarch_version, config (TOML text), seed, created
                                  (ISO 8601, UTC), n_planned, n_clogs, clogs_dir,
                                  archive_id, form, and the store's CRCs
        /bed/radii         (N,) [d] at the opening of the outlet
        /initial/          positions, left, right when the outlet was opened
        /checkpoint/       the simulation's State after the last record (as in the run
                           archive), attrs rng (the re-insertion generator's state, JSON),
                           exits, next_clog (= n_clogs)
        /clogs/            one dataset per appended quantity, its bytes in silo.h5.clogs/
                           (or, packed, in the file itself):
            table (C,)     compound row of CLOG_COLUMNS, one per avalanche
            arch (flat) + arch_end (C,)            the clogging arch, chain order
            angles (flat) + angles_end (C,)        its vertex angles [deg]
            exit_times (flat) + exits_end (C,)     one time per disk that left
            positions (flat, 2), radii, left, right (flat) + disks_end (C,)
                                                   the configuration at the clog
            _index (C,)    per record: the end row and the CRC-32 of each dataset
    silo.h5.clogs/         one raw little-endian file per /clogs dataset, append-only;
                           ARCHIVE, LOCK

Crash safety, checksums, binding, the lock and the packed form are the store's. Version-1
archives (the same layout without index, id and CRCs) are read as they are and become
version 2 on their next append.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pandas as pd

from ..engine.params import Box
from ..engine.state import DICT_FIELDS, State
from . import store
from .archive import check_next, stored_config
from .config import RunConfig
from .statefile import checked_state
from .store import ArchiveError

__all__ = [
    "CLOG_COLUMNS",
    "FORMAT",
    "LAYOUT",
    "append_clog",
    "copy_silo_archive",
    "create_silo_archive",
    "is_silo_archive",
    "load_clog",
    "load_silo_checkpoint",
    "move_silo_archive",
    "n_clogs",
    "pack_silo_archive",
    "read_angles",
    "read_clogs",
    "read_exit_times",
    "read_silo_config",
    "truncate_silo_archive",
    "verify_silo_archive",
    "writing",
]

FORMAT = "granarch-silo"
SCHEMA_VERSION = 2
READABLE_VERSIONS = (1, 2)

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

#: the silo archive's schema on the store
LAYOUT = store.Layout(
    format=FORMAT, version=SCHEMA_VERSION, what="silo archive", group="clogs",
    suffix=".clogs", dir_attr="clogs_dir", count_attr="n_clogs",
    datasets={"table": (TABLE_DTYPE, (), 1),
              **{k: (np.dtype(dt), tail, ends) for k, (dt, tail, ends) in _FLAT.items()},
              **{k: (np.dtype("<i8"), (), 1) for k in _ENDS}},
    state_attrs=tuple(DICT_FIELDS), head_groups=("bed", "initial"))


class _Silo:
    """An open, checked silo archive (a context manager)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.r = _bound(self.path)
        self.f = self.r.f
        self.C = self.r.n
        self.dir = self.r.dir

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.r.close()

    def config(self) -> RunConfig:
        return stored_config(self.r)

    def read(self, name: str, records=None) -> np.ndarray:
        return self.r.read(name, records)

    def index(self, k: int) -> int:
        kk = int(k) + (self.C if int(k) < 0 else 0)
        if not 0 <= kk < self.C:
            raise IndexError(f"{self.path}: clog {k} out of range, the archive holds "
                             f"{self.C} records")
        return kk


def _bound(path) -> store.Reader:
    return store.bound(Path(path), LAYOUT, versions=READABLE_VERSIONS)


def is_silo_archive(path: str | Path) -> bool:
    """``path`` is an HDF5 file written by :func:`!create_silo_archive`."""
    path = Path(path)
    if not path.is_file() or not h5py.is_hdf5(path):
        return False
    try:
        with h5py.File(path, "r") as f:
            return store.text(f.attrs.get("format", "")) == FORMAT
    except (OSError, KeyError, RuntimeError):  # a corrupt head: its reader names the damage
        return False


def writing(path: str | Path, *, new: bool = False):
    """Hold the one-writer lock of the silo archive ``path`` for the block; with ``new``
    first claim ``path`` atomically as a new archive (:func:`granarch.io.store.writing`)."""
    return store.writing(path, LAYOUT, new=new)


def copy_silo_archive(src: str | Path, dst: str | Path, *, overwrite: bool = False) -> Path:
    """Copy a silo archive to ``dst`` as an independent archive (its own id and folder
    ``<dst>.clogs``). Refuses ``dst`` equal to ``src``. Returns ``dst``."""
    return store.copy(_bound(src), dst, overwrite=overwrite)


def move_silo_archive(src: str | Path, dst: str | Path, *, overwrite: bool = False) -> Path:
    """Move a silo archive (head and folder) to ``dst``. Returns ``dst``."""
    return store.move(_bound(src), dst, overwrite=overwrite)


def verify_silo_archive(path: str | Path) -> int | None:
    """The first record whose data do not match their checksums, or None (the head and
    checkpoint are checked too: a mismatch there raises :class:`ArchiveError`)."""
    with _Silo(path) as a:
        bad = a.r.verify()
        a.r.checkpoint()
        return bad


def truncate_silo_archive(path: str | Path, keep: int) -> None:
    """Keep the first ``keep`` records (readable, no longer resumable)."""
    store.truncate(_bound(path), int(keep))


def pack_silo_archive(path: str | Path) -> bool:
    """Make a silo archive one self-contained HDF5 file; False if packed already."""
    return store.pack(_bound(path))


# ---------------------------------------------------------------------- writing
def create_silo_archive(path: str | Path, cfg: RunConfig, radii, initial: Mapping,
                        state: Mapping, *, version: str, exclusive: bool = False) -> None:
    """Write a new silo archive with no record and ``state`` as its checkpoint, replacing
    any at ``path`` (its clog data too) unless ``exclusive``.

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
    exclusive : bool
        Refuse (atomically) when ``path`` or its folder exists.
    """
    path = store.check_target(path)
    if not isinstance(cfg, RunConfig) or cfg.protocol.kind != "silo":
        raise TypeError("cfg must be a RunConfig with protocol.kind = 'silo'")
    head = store.Head(
        attrs={"format": FORMAT, "granarch_version": version, "config": cfg.to_toml(),
               "seed": cfg.seed, "created": datetime.now(UTC).isoformat(timespec="seconds"),
               "n_planned": cfg.silo.clogs},
        groups={"bed": {"radii": np.asarray(radii, np.float64)}, "initial": dict(initial)},
        checkpoint=_state_dict(state["sim"]),
        checkpoint_attrs={"rng": json.dumps(state["rng"]), "exits": int(state["exits"]),
                          "next_clog": 0})
    store.create(path, LAYOUT, head, exclusive=exclusive)


def _state_dict(sim) -> dict:
    return sim.to_dict() if isinstance(sim, State) else dict(sim)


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
    checkpoint after it, crash-safely (:mod:`granarch.io.store`).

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
        Not a silo archive, another config, not the next record, data that fail their
        checksums, or another process writing it.
    ValueError
        ``arrays`` of inconsistent shapes.
    """
    def encode(r: store.Reader) -> dict[str, bytes]:
        check_next(r, cfg, row["clog"], "a silo", "records")
        n = len(np.asarray(arrays["radii"]))
        data: dict[str, bytes] = {"table": _row_bytes(row)}
        for k, (dt, tail, _) in _FLAT.items():
            v = np.ascontiguousarray(arrays[k], dtype=dt)
            if v.ndim != 1 + len(tail) or v.shape[1:] != tail:
                raise ValueError(f"arrays[{k!r}] must have shape (K,{' 2' if tail else ''}), "
                                 f"got {v.shape}")
            if _FLAT[k][2] == "disks_end" and len(v) != n:
                raise ValueError(f"arrays[{k!r}] must have one row per disk ({n}), got "
                                 f"{len(v)}")
            data[k] = v.tobytes()
        for k, flat in _ENDS.items():
            data[k] = np.array([r.ends(flat)[-1] + len(np.asarray(arrays[flat]))],
                               "<i8").tobytes()
        return data

    attrs = {"rng": json.dumps(state["rng"]), "exits": int(state["exits"]),
             "next_clog": int(row["clog"]) + 1}
    store.append_next(_bound(path), encode, _state_dict(state["sim"]), attrs)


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
        :func:`!granarch.analysis.clog.clogging_arch`; 0: none), ``arch_unsupported``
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
        off, v = a.r.ends(flat), a.read(flat)
        a.read(_FLAT[flat][2])  # the stored end offsets, checked against their CRCs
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
        row = a.read("table", kk)[0]
        out = {"clog": kk, "time": float(row["end"]), "clogged": bool(row["clogged"])}
        for flat in _FLAT:
            out[flat] = a.read(flat, kk)
    out.pop("exit_times")
    out["box"] = Box(width=cfg.bed.width, outlet_width=cfg.silo.outlet_width,
                     outlet_x=cfg.outlet_x())
    return out


def load_silo_checkpoint(path: str | Path) -> tuple[dict, int]:
    """The silo's state after the last record (:meth:`granarch.Silo.state` form) and the
    index of the next record."""
    path = Path(path)
    with _Silo(path) as a:
        sim, own = a.r.checkpoint()
        state = {"sim": checked_state(sim, f"{path}: checkpoint"),
                 "rng": json.loads(store.text(own["rng"])), "exits": int(own["exits"])}
        nxt = int(own["next_clog"])
        if nxt != a.C:
            raise ArchiveError(f"{path}: checkpoint is for record {nxt} but the archive "
                               f"holds {a.C} (truncated?): it can be read but not resumed")
    return state, nxt

"""The run archive: one HDF5 head file per run and a folder of tap data beside it,
versioned schema (``docs/archive.md``).

Layout (schema version 2)::

    run.h5                 HDF5, small; replaced as a whole (atomically) after every tap
        /                  attrs: format="granarch-run", schema_version=2, granarch_version,
                                  config (TOML text), seed, created (ISO 8601, UTC),
                                  n_planned, n_taps (finished taps), taps_dir
        /schedule/         gamma, branch, cycle: the planned taps, one row each
        /bed/radii         (N,) [d]
        /initial/          the start state: positions, velocities, omega, left, right
        /checkpoint/       the State after the last finished tap (State.to_dict(): arrays
                           as datasets; attrs settings/box/params as JSON), attr
                           next_tap (= n_taps)
        /taps/             HDF5 *external* datasets whose bytes live in run.h5.taps/:
            table (T,)     compound row of the scalar columns (SCALAR_COLUMNS)
            positions (T,N,2), omega (T,N), left (T,N), right (T,N)
            n_s (flat) + n_s_end (T,)              ragged n(s), index 0 = s 1
            arch_size, arch_span (flat) + arch_end (T,)   one row per arch
    run.h5.taps/           one raw little-endian file per /taps dataset, append-only

Crash safety
------------
A tap is appended in two steps: (1) its bytes are written at the end of the raw files,
after cutting each file back to the length the head records (a torn tail of an earlier
crash goes), and ``fsync``-ed; (2) a new head with the larger extents and the new
checkpoint is written to ``run.h5.tmp``, ``fsync``-ed and moved over ``run.h5`` with
:func:`os.replace` (atomic on POSIX): that rename is the commit. Readers trust only the
extents of the head, so a ``kill -9`` at any instant leaves the archive of the last commit:
bytes past its extents are ignored, a stale ``.tmp`` is overwritten. No HDF5 file is ever
modified in place (a write torn inside HDF5's metadata can leave a file that no longer
opens). One append writes one tap plus the head (checkpoint, schedule, initial state),
whatever the number of taps stored. Version-1 archives (one self-contained HDF5 file,
copied at every append) are read as they are and upgraded to version 2 on their first
append.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Iterable, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pandas as pd

from ..engine.interrupt import deferred_sigint
from ..engine.state import DICT_FIELDS, State
from .config import ConfigError, RunConfig

__all__ = [
    "FORMAT",
    "SCHEMA_VERSION",
    "SCALAR_COLUMNS",
    "ArchiveError",
    "append_tap",
    "archive_paths",
    "config_diff",
    "copy_archive",
    "create_archive",
    "load_checkpoint",
    "load_tap",
    "n_taps",
    "read_config",
    "read_schedule",
    "read_size_distribution",
    "read_spans",
    "read_state",
    "read_taps",
    "upgrade_archive",
    "write_state",
]

FORMAT = "granarch-run"
SCHEMA_VERSION = 2
READABLE_VERSIONS = (1, 2)

#: scalar per-tap columns and their dtypes (``branch`` is a UTF-8 string)
SCALAR_COLUMNS: dict[str, Any] = {
    "tap": np.int64, "gamma": np.float64, "branch": "str", "cycle": np.int64,
    "lift_steps": np.int64, "settle_steps": np.int64, "settle_time": np.float64,
    "step_count": np.int64, "sim_time": np.float64,
    "z_mean": np.float64, "z_mean_disk_disk": np.float64, "z_support_direct": np.float64,
    "z_support_eq1": np.float64, "phi_bulk": np.float64, "phi_bed": np.float64,
    "bed_top": np.float64, "arches_per_disk": np.float64, "n_arches": np.int64,
    "n_without_two_supports": np.int64,
}
_STR = h5py.string_dtype("utf-8")
_BRANCH_BYTES = 16  # "irreversible" is the longest branch name (12)
#: one row of /taps/table in version 2 (little-endian, fixed size)
TABLE_DTYPE = np.dtype([(k, f"S{_BRANCH_BYTES}" if d == "str" else np.dtype(d).newbyteorder("<"))
                        for k, d in SCALAR_COLUMNS.items()])
_PER_DISK = {"positions": (np.dtype("<f8"), (2,)), "omega": (np.dtype("<f8"), ()),
             "left": (np.dtype("<i8"), ()), "right": (np.dtype("<i8"), ())}
_RAGGED = {"n_s": np.dtype("<i8"), "arch_size": np.dtype("<i8"), "arch_span": np.dtype("<f8")}
_ENDS = {"n_s_end": "n_s", "arch_end": "arch_size"}  # end offsets, one per tap


class ArchiveError(ValueError):
    """A file that is not a usable granarch run archive; the message names the file."""


def _dtype(d):
    return _STR if d == "str" else np.dtype(d)


def _text(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


# ---------------------------------------------------------------------- files
def archive_paths(path: str | Path) -> list[Path]:
    """The files of an archive that exist: the head ``path`` and, for version 2, its tap
    folder ``<path>.taps`` (copy or move them together)."""
    path = Path(path)
    return [p for p in (path, _taps_dir(path)) if p.exists()]


def copy_archive(src: str | Path, dst: str | Path) -> Path:
    """Copy an archive (head file and tap folder) to ``dst``; the copy's tap folder is
    ``<dst>.taps``. Returns ``dst``."""
    src, dst = Path(src), Path(dst)
    with _Arc(src) as a:
        version, tdir = a.version, a.taps_dir
    if version == 1:
        shutil.copyfile(src, dst)
        return dst
    new_dir = _taps_dir(dst)
    if new_dir.exists():
        shutil.rmtree(new_dir)
    if tdir.exists():
        shutil.copytree(tdir, new_dir)
    with h5py.File(src, "r") as f:
        head = _read_head(f, dst)  # the copy's head names its own folder
    _write_head(dst, head, _extents_of(src))
    return dst


def _taps_dir(path: Path, name: str | None = None) -> Path:
    return path.with_name(name if name is not None else path.name + ".taps")


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


def _fsync_file(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _check_writable_dir(path: Path) -> None:
    parent = path.parent if str(path.parent) else Path(".")
    if not parent.is_dir():
        raise ArchiveError(f"{path}: the folder {parent} does not exist")
    if not os.access(parent, os.W_OK):
        raise ArchiveError(f"{path}: the folder {parent} is not writable")


# ---------------------------------------------------------------------- the checkpoint
# Writers store what they are given (a State as its to_dict(), a dict as it is); the
# readers of a state for a Simulation (load_checkpoint, read_state) check it as a State.
def _write_checkpoint(c: h5py.Group, state: State | Mapping) -> None:
    """Store ``state`` in the new group ``c`` (either schema version): arrays as datasets,
    the dicts (:data:`~granarch.engine.state.DICT_FIELDS`) as JSON attributes."""
    d = state.to_dict() if isinstance(state, State) else state
    for k, v in d.items():
        if k in DICT_FIELDS:
            c.attrs[k] = json.dumps(v)
        else:
            c.create_dataset(k, data=np.asarray(v))


def _read_checkpoint(c: h5py.Group, path: Path) -> dict[str, Any]:
    """The dict stored by :func:`_write_checkpoint` in the group ``c`` of ``path``."""
    d: dict[str, Any] = {k: v[()] for k, v in c.items()}
    for k in DICT_FIELDS:
        if k not in c.attrs:
            raise ArchiveError(f"{path}: checkpoint lacks {k!r} (truncated?)")
        d[k] = json.loads(_text(c.attrs[k]))
    return d


def _checked(d: Mapping, what: str) -> dict[str, Any]:
    """``d`` checked as a State (:meth:`~granarch.engine.state.State.from_dict`), in its
    dict form; ``what`` names the file in the error."""
    try:
        return State.from_dict(d).to_dict()
    except ValueError as exc:
        raise ArchiveError(f"{what}: not a valid granarch state: {exc}") from exc


# ---------------------------------------------------------------------- the head
def _read_head(f: h5py.File, path: Path) -> dict:
    """Everything of a head except the tap extents, in memory (to write the next head)."""
    s = f["schedule"]
    return {
        "attrs": {k: f.attrs[k] for k in ("format", "granarch_version", "config", "seed",
                                          "created", "n_planned")},
        "schedule": {"gamma": s["gamma"][()], "branch": list(s["branch"].asstr()[()]),
                     "cycle": s["cycle"][()]},
        "radii": f["bed"]["radii"][()],
        "initial": {k: v[()] for k, v in f["initial"].items()},
        "state": _read_checkpoint(f["checkpoint"], path),
        "taps_dir": path.name + ".taps",
    }


def _write_head(path: Path, head: dict, ext: dict[str, int]) -> None:
    """Write the head of ``ext['table']`` taps to ``<path>.tmp``, fsync, and move it over
    ``path`` (the commit)."""
    tmp = path.with_name(path.name + ".tmp")
    n = len(head["radii"])
    with h5py.File(tmp, "w", libver=("v110", "latest")) as f:
        for k, v in head["attrs"].items():
            f.attrs[k] = v
        f.attrs["schema_version"] = SCHEMA_VERSION
        f.attrs["n_taps"] = int(ext["table"])
        f.attrs["taps_dir"] = head["taps_dir"]
        s = f.create_group("schedule")
        sch = head["schedule"]
        s["gamma"] = np.asarray(sch["gamma"], np.float64)
        s.create_dataset("branch", data=list(sch["branch"]), dtype=_STR)
        s["cycle"] = np.asarray(sch["cycle"], np.int64)
        f.create_group("bed")["radii"] = np.asarray(head["radii"], np.float64)
        ini = f.create_group("initial")
        for k, v in head["initial"].items():
            ini[k] = v
        c = f.create_group("checkpoint")
        _write_checkpoint(c, head["state"])
        c.attrs["next_tap"] = int(ext["table"])
        t = f.create_group("taps")
        specs = {"table": (TABLE_DTYPE, ())}
        specs.update({k: (d, (n,) + shape) for k, (d, shape) in _PER_DISK.items()})
        specs.update({k: (d, ()) for k, d in _RAGGED.items()})
        specs.update({k: (np.dtype("<i8"), ()) for k in _ENDS})
        for name, (dt, tail) in specs.items():
            t.create_dataset(name, shape=(int(ext[name]),) + tail, dtype=dt,
                             external=[(f"{head['taps_dir']}/{name}.raw", 0,
                                        h5py.h5f.UNLIMITED)])
    _fsync_file(tmp)
    os.replace(tmp, path)
    _fsync_dir(path.parent if str(path.parent) else Path("."))


def _extents_of(path: Path) -> dict[str, int]:
    with h5py.File(path, "r") as f:
        return {k: int(v.shape[0]) for k, v in f["taps"].items()}


# ---------------------------------------------------------------------- opening
class _Head:
    """An open HDF5 head whose datasets may live in raw files of a folder beside it (a
    context manager): the opening and the checks that the run and silo archives share.
    Subclasses set ``what`` and check their layout in ``_check``."""

    what = "archive"

    def __init__(self, path: str | Path):
        path = Path(path)
        self.path = path
        if not path.exists():
            raise ArchiveError(f"{path}: no such {self.what}")
        if path.is_dir():
            raise ArchiveError(f"{path}: is a folder, not a {self.what}")
        if not h5py.is_hdf5(path):
            raise ArchiveError(f"{path}: not an HDF5 file (not a granarch {self.what})")
        try:
            self.f = h5py.File(path, "r")
        except OSError as exc:
            raise ArchiveError(f"{path}: corrupt or truncated HDF5 file ({exc})") from exc
        try:
            self._check()
        except BaseException:
            self.f.close()
            raise

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.f.close()

    def _check(self) -> None:
        raise NotImplementedError

    def _external(self, group: h5py.Group, names, folder: Path, what: str) -> None:
        """Open the raw files of ``group``'s external datasets ``names`` in ``folder``
        (relative to the head), and check that each holds the bytes the head records;
        ``what`` says what is missing in the error."""
        self._group = group
        self._dapl = h5py.h5p.create(h5py.h5p.DATASET_ACCESS)
        self._dapl.set_efile_prefix(str(self.path.parent.resolve()).encode())
        for k in names:
            ds = group[k]
            need = int(np.prod(ds.shape, dtype=np.int64)) * ds.dtype.itemsize
            raw = folder / f"{k}.raw"
            have = raw.stat().st_size if raw.exists() else 0
            if have < need:
                raise ArchiveError(
                    f"{self.path}: the data {raw} is missing or shorter than the {what} "
                    f"the archive records; an archive is the file and its folder "
                    f"{folder.name}/ (copy both, e.g. with "
                    "granarch.io.archive.copy_archive)")

    def external(self, name: str) -> h5py.Dataset:
        """The external dataset ``name`` of the group given to :meth:`_external`."""
        return h5py.Dataset(h5py.h5d.open(self._group.id, name.encode(), self._dapl))

    def read(self, name: str, sel=()):
        ds = self.ds(name)
        if ds.shape[0] == 0:
            return np.zeros((0,) + ds.shape[1:], ds.dtype)
        return ds[sel]

    def ds(self, name: str) -> h5py.Dataset:
        return self.external(name)

    def config(self) -> RunConfig:
        try:
            return RunConfig.from_toml(_text(self.f.attrs["config"]))
        except (KeyError, ConfigError) as exc:
            raise ArchiveError(f"{self.path}: the stored config is missing or invalid "
                               f"({exc})") from exc


class _Arc(_Head):
    """An open, checked run archive of either version (a context manager)."""

    what = "run archive"

    def _check(self) -> None:
        f, path = self.f, self.path
        fmt = f.attrs.get("format")
        if isinstance(fmt, bytes):
            fmt = fmt.decode()
        if fmt != FORMAT:
            raise ArchiveError(f"{path}: HDF5 file without the granarch run attributes "
                               f"(format = {fmt!r}, expected {FORMAT!r})")
        ver = f.attrs.get("schema_version")
        if ver is None:
            raise ArchiveError(f"{path}: archive has no schema_version attribute")
        self.version = int(ver)
        if self.version not in READABLE_VERSIONS:
            raise ArchiveError(f"{path}: archive schema version {self.version}, this granarch "
                               f"reads versions {', '.join(map(str, READABLE_VERSIONS))}")
        for g in ("taps", "checkpoint", "bed", "schedule"):
            if g not in f:
                raise ArchiveError(f"{path}: archive is missing the group /{g} (truncated?)")
        t = f["taps"]
        if self.version == 1:
            self.taps_dir = path
            lens = {k: t[k].shape[0] for k in SCALAR_COLUMNS if k in t}
            if len(lens) != len(SCALAR_COLUMNS) or len(set(lens.values())) != 1:
                missing = sorted(set(SCALAR_COLUMNS) - set(lens))
                raise ArchiveError(f"{path}: inconsistent tap table (missing {missing}, "
                                   f"lengths {sorted(set(lens.values()))})")
            self.T = int(t["tap"].shape[0])
            return
        self.taps_dir = _taps_dir(path, _text(f.attrs.get("taps_dir", path.name + ".taps")))
        names = ["table", *_PER_DISK, *_RAGGED, *_ENDS]
        missing = [k for k in names if k not in t]
        if missing:
            raise ArchiveError(f"{path}: archive is missing the tap datasets {missing}")
        self.T = int(t["table"].shape[0])
        if int(f.attrs.get("n_taps", -1)) != self.T:
            raise ArchiveError(f"{path}: the head records {f.attrs.get('n_taps')} taps but "
                               f"its tap table has {self.T}")
        self._external(t, names, self.taps_dir, f"{self.T} taps")

    # -- version-independent access
    def ds(self, name: str) -> h5py.Dataset:
        """A tap dataset (``positions``, ``omega``, ``left``, ``right``, ``n_s``,
        ``arch_size``, ``arch_span``)."""
        if self.version == 1:
            return self.f["taps"][name]
        return self.external(name)

    def scalars(self) -> dict[str, np.ndarray]:
        if self.version == 1:
            t = self.f["taps"]
            return {k: (np.array(t[k].asstr()[()], dtype=object).astype(str) if d == "str"
                        else t[k][()]) for k, d in SCALAR_COLUMNS.items()}
        rows = self.read("table")
        out = {}
        for k, d in SCALAR_COLUMNS.items():
            col = rows[k]
            out[k] = (np.char.decode(col, "utf-8").astype(str) if d == "str"
                      else col.astype(np.dtype(d)))
        return out

    def scalar(self, name: str, k: int):
        if self.version == 1:
            ds = self.f["taps"][name]
            return ds.asstr()[k] if SCALAR_COLUMNS[name] == "str" else ds[k]
        v = self.ds("table")[k][name]
        return v.decode() if SCALAR_COLUMNS[name] == "str" else v

    def offsets(self, flat: str) -> np.ndarray:
        """(T+1,) start offsets of each tap's rows in the flat dataset ``flat``."""
        if self.version == 1:
            key = "n_s_offsets" if flat == "n_s" else "arch_offsets"
            return self.f["taps"][key][()]
        key = "n_s_end" if flat == "n_s" else "arch_end"
        return np.concatenate([[0], self.read(key)]).astype(np.int64)

    def tap_index(self, k: int) -> int:
        kk = int(k)
        if kk < 0:
            kk += self.T
        if not 0 <= kk < self.T:
            raise IndexError(f"{self.path}: tap {k} out of range, the archive has {self.T} "
                             "finished taps")
        return kk

    def select(self, taps: Iterable[int] | None) -> list[int]:
        if taps is None:
            return list(range(self.T))
        return [self.tap_index(k) for k in taps]



def _open(path: str | Path) -> _Arc:
    return _Arc(path)


# ---------------------------------------------------------------------- writing
def create_archive(path: str | Path, cfg: RunConfig, schedule: list[tuple[float, str, int]],
                   radii: np.ndarray, initial: dict, state: dict, *, version: str) -> None:
    """Write a new archive (schema version 2) with no finished tap and the start state as
    its checkpoint, replacing any archive at ``path`` (its tap data too).

    Parameters
    ----------
    path : path-like
        The head file; the taps go to the folder ``<path>.taps`` (created at the first
        append).
    cfg : RunConfig
    schedule : list of (gamma [g], branch, cycle)
        The planned taps (empty for a deposit).
    radii : (N,) array
        [d]
    initial : dict
        Start arrays.
    state : State or dict
        The start: :meth:`granarch.Simulation.state` (or its dict form, stored as it is).
    version : str
        granarch version written into the head.
    """
    path = Path(path)
    _check_writable_dir(path)
    if not isinstance(cfg, RunConfig):
        raise TypeError(f"cfg must be a RunConfig, got {type(cfg).__name__}")
    head = {
        "attrs": {"format": FORMAT, "granarch_version": version, "config": cfg.to_toml(),
                  "seed": cfg.seed,
                  "created": datetime.now(UTC).isoformat(timespec="seconds"),
                  "n_planned": len(schedule)},
        "schedule": {"gamma": [g for g, _, _ in schedule], "branch": [b for _, b, _ in schedule],
                     "cycle": [c for _, _, c in schedule]},
        "radii": np.asarray(radii, np.float64), "initial": dict(initial), "state": state,
        "taps_dir": path.name + ".taps",
    }
    if len(head["schedule"]["branch"]) and max(map(len, head["schedule"]["branch"])) > 16:
        raise ValueError("branch names must be at most 16 characters")
    with deferred_sigint(commit=True):
        # commit the empty head first: from then on the old tap bytes are past its extents
        _write_head(path, head, {k: 0 for k in ("table", *_PER_DISK, *_RAGGED, *_ENDS)})
        _truncate_raw(_taps_dir(path))


def _truncate_raw(folder: Path) -> None:
    """Empty the raw files of an archive's data folder (after an empty head has been
    committed: their old bytes are past its extents already)."""
    if folder.is_dir():
        for raw in folder.glob("*.raw"):
            os.truncate(raw, 0)


def _row_bytes(row: dict) -> bytes:
    missing = [k for k in SCALAR_COLUMNS if k not in row]
    if missing:
        raise ValueError(f"row lacks the columns {missing}")
    rec = np.zeros(1, TABLE_DTYPE)
    for k, d in SCALAR_COLUMNS.items():
        if d == "str":
            b = str(row[k]).encode("utf-8")
            if len(b) > _BRANCH_BYTES:
                raise ValueError(f"row[{k!r}] is longer than {_BRANCH_BYTES} bytes: {row[k]!r}")
            rec[k] = b
        else:
            rec[k] = row[k]
    return rec.tobytes()


def _append_raw(raw: Path, committed: int, data: bytes) -> None:
    """Cut ``raw`` back to ``committed`` bytes (a torn tail goes) and append ``data``."""
    fd = os.open(raw, os.O_RDWR | os.O_CREAT, 0o644)
    try:
        os.ftruncate(fd, committed)
        view = memoryview(data)
        off = committed
        while view:
            k = os.pwrite(fd, view, off)
            view, off = view[k:], off + k
        os.fsync(fd)
    finally:
        os.close(fd)


def append_tap(path: str | Path, cfg: RunConfig, row: dict, arrays: dict,
               state: State | Mapping) -> None:
    """Append one finished tap and the checkpoint after it, crash-safely (see the module
    docstring); a version-1 archive is upgraded to version 2 first.

    Parameters
    ----------
    row : dict
        One value per :data:`SCALAR_COLUMNS`.
    arrays : dict
        ``positions (N,2)`` [d], ``omega (N,)`` [sqrt(g/d)], ``left, right (N,)``,
        ``n_s (S,)``, ``arch_size (A,)``, ``arch_span (A,)`` [d].
    state : State or dict
        :meth:`granarch.Simulation.state` after the tap (or its dict form, stored as it
        is).

    Raises
    ------
    ArchiveError
        The file is not a readable archive, was written for a different config, or
        ``row['tap']`` is not the next tap.
    ValueError
        ``arrays`` do not fit the bed.
    """
    path = Path(path)
    with _Arc(path) as a:
        stored, have, version = a.config(), a.T, a.version
    if stored != cfg:
        raise ArchiveError(f"{path}: the archive holds a run of a different config "
                           f"({', '.join(config_diff(stored, cfg))}); refusing to append")
    if int(row["tap"]) != have:
        raise ArchiveError(f"{path}: archive has {have} taps, cannot append tap {row['tap']}")
    if version == 1:
        upgrade_archive(path)
    with h5py.File(path, "r") as f:
        head = _read_head(f, path)
        ext = {k: int(v.shape[0]) for k, v in f["taps"].items()}
        itemsize = {k: v.dtype.itemsize * int(np.prod(v.shape[1:], dtype=np.int64))
                    for k, v in f["taps"].items()}
    n = len(head["radii"])
    data: dict[str, bytes] = {"table": _row_bytes(row)}
    for k, (dt, shape) in _PER_DISK.items():
        v = np.ascontiguousarray(arrays[k], dtype=dt)
        if v.shape != (n,) + shape:
            raise ValueError(f"arrays[{k!r}] must have shape {(n,) + shape}, got {v.shape}")
        data[k] = v.tobytes()
    for k, dt in _RAGGED.items():
        v = np.ascontiguousarray(arrays[k], dtype=dt)
        if v.ndim != 1:
            raise ValueError(f"arrays[{k!r}] must be 1-D, got shape {v.shape}")
        data[k] = v.tobytes()
    if len(arrays["arch_size"]) != len(arrays["arch_span"]):
        raise ValueError("arrays['arch_size'] and arrays['arch_span'] differ in length")
    new = dict(ext)
    for k in data:
        new[k] = ext[k] + len(data[k]) // itemsize[k]
    for k, flat in _ENDS.items():
        data[k] = np.array([new[flat]], "<i8").tobytes()
        new[k] = ext[k] + 1
    head["state"] = state
    tdir = _taps_dir(path, head["taps_dir"])
    with deferred_sigint(commit=True):  # a stop signal waits for the commit: the tap is kept
        tdir.mkdir(exist_ok=True)
        for k, b in data.items():
            _append_raw(tdir / f"{k}.raw", ext[k] * itemsize[k], b)
        _fsync_dir(tdir)
        _write_head(path, head, new)


def upgrade_archive(path: str | Path) -> bool:
    """Rewrite a version-1 archive as version 2 in place (crash-safe: the file stays a
    version-1 archive until the new head is committed). Returns False when ``path`` is
    already version 2."""
    path = Path(path)
    with _Arc(path) as a:
        if a.version != 1:
            return False
        f = a.f
        head = _read_head(f, path)
        if int(f["checkpoint"].attrs["next_tap"]) != a.T:
            raise ArchiveError(f"{path}: checkpoint is for tap "
                               f"{int(f['checkpoint'].attrs['next_tap'])} but the archive "
                               f"holds {a.T} taps")
        tdir = _taps_dir(path)
        tdir.mkdir(exist_ok=True)
        t = f["taps"]
        cols = a.scalars()
        rows = np.zeros(a.T, TABLE_DTYPE)
        for k, d in SCALAR_COLUMNS.items():
            rows[k] = np.char.encode(cols[k].astype(str), "utf-8") if d == "str" else cols[k]
        ext = {"table": a.T, **{k: a.T for k in _PER_DISK}}
        with deferred_sigint(commit=True):
            for k in ("table", *_PER_DISK):
                with open(tdir / f"{k}.raw", "wb") as fh:
                    for lo in range(0, a.T, 256):  # in blocks: big beds do not fit in memory
                        hi = min(a.T, lo + 256)
                        block = rows[lo:hi] if k == "table" else t[k][lo:hi].astype(
                            _PER_DISK[k][0])
                        fh.write(np.ascontiguousarray(block).tobytes())
                    fh.flush()
                    os.fsync(fh.fileno())
            for k, dt in _RAGGED.items():
                v = t[k][()].astype(dt)
                ext[k] = len(v)
                _write_whole(tdir / f"{k}.raw", v.tobytes())
            for k, flat in _ENDS.items():
                ends = a.offsets(flat)[1:].astype("<i8")
                ext[k] = len(ends)
                _write_whole(tdir / f"{k}.raw", ends.tobytes())
            _fsync_dir(tdir)
    with deferred_sigint(commit=True):
        _write_head(path, head, ext)
    return True


def _write_whole(path: Path, data: bytes) -> None:
    with open(path, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())


def config_diff(a: RunConfig, b: RunConfig) -> list[str]:
    """Dotted keys where two configs differ, as ``key: a != b``."""
    da, db = a.to_dict(), b.to_dict()
    out = []
    for sec, va in da.items():
        if isinstance(va, dict):
            out += [f"{sec}.{k}: {va[k]!r} != {db[sec][k]!r}" for k in va if va[k] != db[sec][k]]
        elif va != db[sec]:
            out.append(f"{sec}: {va!r} != {db[sec]!r}")
    return out


# ---------------------------------------------------------------------- state files (.npz)
def write_state(path: str | Path, state: State | Mapping) -> Path:
    """Save a :class:`~granarch.engine.state.State` (or its dict form,
    :meth:`granarch.Simulation.state_dict`) as a NumPy ``.npz`` file (arrays as they are,
    ``settings``/``box``/``params`` as JSON text): a full restartable state,
    ``Simulation.from_state(read_state(path))``."""
    path = Path(path)
    d = state.to_dict() if isinstance(state, State) else state
    arrays = {k: (np.array(json.dumps(v)) if k in DICT_FIELDS else np.asarray(v))
              for k, v in d.items()}
    arrays["format"] = np.array("granarch-state")
    np.savez(path, **arrays)
    return path


def read_state(path: str | Path) -> dict:
    """The state saved by :func:`write_state`, as a dict (:meth:`State.to_dict
    <granarch.engine.state.State.to_dict>`, for :meth:`granarch.Simulation.from_state`).

    Raises
    ------
    ArchiveError
        Missing file, or a ``.npz`` that is not a valid granarch state.
    """
    path = Path(path)
    if not path.is_file():
        raise ArchiveError(f"{path}: no such state file")
    try:
        with np.load(path, allow_pickle=False) as z:
            if "format" not in z.files or str(z["format"]) != "granarch-state":
                raise ArchiveError(f"{path}: not a granarch state file (.npz written by "
                                   "write_state / granarch deposit)")
            out: dict[str, Any] = {}
            for k in z.files:
                if k == "format":
                    continue
                out[k] = json.loads(str(z[k])) if k in DICT_FIELDS else z[k]
    except (OSError, ValueError) as exc:
        if isinstance(exc, ArchiveError):
            raise
        raise ArchiveError(f"{path}: not a readable .npz file ({exc})") from exc
    return _checked(out, str(path))


# ---------------------------------------------------------------------- reading
def read_config(path: str | Path) -> RunConfig:
    """The :class:`RunConfig` stored in the archive."""
    with _Arc(path) as a:
        return a.config()


def n_taps(path: str | Path) -> int:
    """Number of finished taps stored."""
    with _Arc(path) as a:
        return a.T


def schema_version(path: str | Path) -> int:
    """Schema version of the archive at ``path`` (1 or 2)."""
    with _Arc(path) as a:
        return a.version


def read_schedule(path: str | Path) -> dict[str, np.ndarray]:
    """The planned taps: ``gamma`` [g], ``branch`` (str), ``cycle``."""
    with _Arc(path) as a:
        s = a.f["schedule"]
        return {"gamma": s["gamma"][()], "branch": s["branch"].asstr()[()],
                "cycle": s["cycle"][()]}


def read_taps(path: str | Path) -> pd.DataFrame:
    """The per-tap table, one row per finished tap, in tap order (index 0..T-1).

    Returns
    -------
    pandas.DataFrame
        Columns (:data:`SCALAR_COLUMNS`) and their units:

        - ``tap`` (int): 0-based tap index;
        - ``gamma`` [g]: peak acceleration of the tap;
        - ``branch`` (str): ``irreversible``, ``reversible`` or ``fixed``;
        - ``cycle`` (int): ramp cycle;
        - ``lift_steps``, ``settle_steps`` [steps]: the half-sine lift and the settling;
        - ``settle_time`` [sqrt(d/g)]: settling time;
        - ``step_count`` [steps], ``sim_time`` [sqrt(d/g)]: totals since the start state;
        - ``z_mean``, ``z_mean_disk_disk`` [1]: coordination numbers;
        - ``z_support_direct``, ``z_support_eq1`` [1]: support number counted and by Eq. (1);
        - ``phi_bulk``, ``phi_bed`` [1]: packing fractions (``phi_bulk`` NaN when the bulk
          slab is too thin to measure);
        - ``bed_top`` [d]: top of the highest disk;
        - ``arches_per_disk`` [1], ``n_arches``, ``n_without_two_supports`` (int).
    """
    with _Arc(path) as a:
        cols = a.scalars()
    df = pd.DataFrame({k: cols[k] for k in SCALAR_COLUMNS})
    return df


def load_tap(path: str | Path, k: int) -> dict:
    """The configuration after tap ``k`` (negative counts from the end).

    Returns
    -------
    dict
        ``positions (N,2)`` [d], ``radii (N,)`` [d], ``omega (N,)`` [sqrt(g/d)], ``left``,
        ``right`` (N,) (disk index, -1 wall or base, -2 undefined), ``gamma`` [g],
        ``branch``, ``cycle``, ``tap``, ``box`` (:class:`granarch.Box`).
    """
    with _Arc(path) as a:
        cfg = a.config()
        kk = a.tap_index(k)
        return {
            "tap": kk, "positions": a.ds("positions")[kk],
            "radii": a.f["bed"]["radii"][()], "omega": a.ds("omega")[kk],
            "left": a.ds("left")[kk], "right": a.ds("right")[kk],
            "gamma": float(a.scalar("gamma", kk)), "branch": str(a.scalar("branch", kk)),
            "cycle": int(a.scalar("cycle", kk)), "box": cfg.box(),
        }


def load_checkpoint(path: str | Path) -> tuple[dict, int]:
    """The full simulation state after the last finished tap and the index of the next tap.

    Returns
    -------
    state : dict
        :meth:`State.to_dict <granarch.engine.state.State.to_dict>` of the stored state,
        for :meth:`granarch.Simulation.from_state`.
    next_tap : int
    """
    path = Path(path)
    with _Arc(path) as a:
        c = a.f["checkpoint"]
        state = _read_checkpoint(c, path)
        nxt = int(c.attrs["next_tap"])
        have = a.T
    if nxt != have:
        raise ArchiveError(f"{path}: checkpoint is for tap {nxt} but the archive holds "
                           f"{have} taps")
    return _checked(state, f"{path}: checkpoint"), nxt


def read_spans(path: str | Path, taps: Iterable[int] | None = None) -> dict[int, np.ndarray]:
    """Horizontal spans [d] of the arches, by arch size ``s``, pooled over ``taps``
    (all finished taps by default)."""
    with _Arc(path) as a:
        off = a.offsets("arch_size")
        size, span = a.read("arch_size"), a.read("arch_span")
        sel = a.select(taps)
    if not sel:
        return {}
    idx = np.concatenate([np.arange(off[k], off[k + 1]) for k in sel])
    s, w = size[idx], span[idx]
    return {int(v): w[s == v] for v in np.unique(s)}


def read_size_distribution(path: str | Path, taps: Iterable[int] | None = None) -> np.ndarray:
    """n(s) summed over ``taps`` (all by default); index 0 is s = 1."""
    with _Arc(path) as a:
        off = a.offsets("n_s")
        flat = a.read("n_s")
        sel = a.select(taps)
    parts = [flat[off[k]:off[k + 1]] for k in sel]
    out = np.zeros(max((len(p) for p in parts), default=0), np.int64)
    for p in parts:
        out[:len(p)] += p
    return out

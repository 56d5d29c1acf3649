"""The run archive: one HDF5 file per run, versioned schema (``docs/archive.md``).

Layout (schema version 1)::

    /                      attrs: format="granarch-run", schema_version, granarch_version,
                                  config (TOML text), seed, created (ISO 8601, UTC),
                                  n_planned (taps the run will do)
    /schedule/             gamma, branch, cycle: the planned taps, one row each
    /bed/radii             (N,) [d], written once
    /initial/              the start state (after deposition): positions, omega, left, right
    /taps/                 one row per finished tap, resizable along axis 0:
        scalar columns     tap, gamma, branch (str), cycle, lift_steps, settle_steps,
                           settle_time, step_count, sim_time, z_mean, z_mean_disk_disk,
                           z_support_direct, z_support_eq1, phi_bulk, phi_bed, bed_top,
                           arches_per_disk, n_arches, n_without_two_supports
        positions (T,N,2), omega (T,N), left (T,N), right (T,N)
        n_s_offsets (T+1,) + n_s (flat)            ragged n(s), index 0 = s 1
        arch_offsets (T+1,) + arch_size, arch_span (flat)   one row per arch
    /checkpoint/           the full Simulation.state_dict() after the last finished tap;
                           attrs: next_tap, settings/box/params (JSON)

Crash safety
------------
HDF5 files modified in place are not crash-safe: a process killed in the middle of a write
can leave metadata that no longer opens. Every change to an archive is therefore made to a
copy, ``<name>.tmp``, which is closed, flushed to disk (``fsync``) and then moved over the
archive with :func:`os.replace` (atomic on POSIX). After a ``kill -9`` at any moment the
archive is either the one before the tap or the one after it, never a half tap; a stale
``.tmp`` is simply overwritten next time. The cost is one copy of the file per tap: the
paper's 512-disk bed stores about 25 kB per tap (a 1000-tap archive is ~25 MB), and one
append takes some 40-60 ms, against seconds for the tap itself. Files are created with a
persistent free-space manager (``fs_strategy="fsm", fs_persist=True``) so that the space of
the checkpoint replaced at every tap is reused instead of growing the file.
"""

from __future__ import annotations

import json
import os
import shutil
from collections.abc import Callable, Iterable
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import numpy as np

from .config import ConfigError, RunConfig

__all__ = [
    "FORMAT",
    "SCHEMA_VERSION",
    "SCALAR_COLUMNS",
    "ArchiveError",
    "check_archive",
    "load_checkpoint",
    "load_tap",
    "n_taps",
    "read_config",
    "read_schedule",
    "read_size_distribution",
    "read_spans",
    "read_taps",
]

FORMAT = "granarch-run"
SCHEMA_VERSION = 1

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


class ArchiveError(ValueError):
    """A file that is not a usable granarch run archive; the message names the file."""


def _dtype(d):
    return _STR if d == "str" else np.dtype(d)


# ---------------------------------------------------------------------- low-level helpers
def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path.parent, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return
    try:
        os.fsync(fd)
    except OSError:  # pragma: no cover
        pass
    finally:
        os.close(fd)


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
    fd = os.open(tmp, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
    os.replace(tmp, path)
    _fsync_dir(path)


def _open(path: str | Path) -> h5py.File:
    path = Path(path)
    if not path.exists():
        raise ArchiveError(f"{path}: no such archive")
    if not h5py.is_hdf5(path):
        raise ArchiveError(f"{path}: not an HDF5 file (not a granarch run archive)")
    try:
        f = h5py.File(path, "r")
    except OSError as exc:
        raise ArchiveError(f"{path}: corrupt or truncated HDF5 file ({exc})") from exc
    try:
        _check_header(f, path)
    except BaseException:
        f.close()
        raise
    return f


def _check_header(f: h5py.File, path: Path) -> None:
    fmt = f.attrs.get("format")
    if isinstance(fmt, bytes):
        fmt = fmt.decode()
    if fmt != FORMAT:
        raise ArchiveError(f"{path}: HDF5 file without the granarch run attributes "
                           f"(format = {fmt!r}, expected {FORMAT!r})")
    ver = f.attrs.get("schema_version")
    if ver is None:
        raise ArchiveError(f"{path}: archive has no schema_version attribute")
    if int(ver) != SCHEMA_VERSION:
        raise ArchiveError(f"{path}: archive schema version {int(ver)}, this granarch reads "
                           f"version {SCHEMA_VERSION}")
    for g in ("taps", "checkpoint", "bed", "schedule"):
        if g not in f:
            raise ArchiveError(f"{path}: archive is missing the group /{g} (truncated?)")
    t = f["taps"]
    lens = {k: t[k].shape[0] for k in SCALAR_COLUMNS if k in t}
    if len(lens) != len(SCALAR_COLUMNS) or len(set(lens.values())) != 1:
        missing = sorted(set(SCALAR_COLUMNS) - set(lens))
        raise ArchiveError(f"{path}: inconsistent tap table (missing {missing}, lengths "
                           f"{sorted(set(lens.values()))})")


def _text(v) -> str:
    return v.decode() if isinstance(v, bytes) else str(v)


def _config_of(f: h5py.File, path: Path) -> RunConfig:
    try:
        return RunConfig.from_toml(_text(f.attrs["config"]))
    except (KeyError, ConfigError) as exc:
        raise ArchiveError(f"{path}: the stored config is missing or invalid ({exc})") from exc


# ---------------------------------------------------------------------- writing
def create_archive(path: str | Path, cfg: RunConfig, schedule: list[tuple[float, str, int]],
                   radii: np.ndarray, initial: dict, state: dict, *, version: str) -> None:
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
        _write_checkpoint(f, state, next_tap=0)

    atomic_update(path, change, create=True)


def _write_checkpoint(f: h5py.File, state: dict, next_tap: int) -> None:
    if "checkpoint" in f:
        del f["checkpoint"]
    c = f.create_group("checkpoint")
    for k, v in state.items():
        if isinstance(v, dict):
            c.attrs[k] = json.dumps(v)
        else:
            c.create_dataset(k, data=np.asarray(v))
    c.attrs["next_tap"] = int(next_tap)


def _append(ds: h5py.Dataset, values) -> None:
    values = np.asarray(values) if ds.dtype != _STR else values
    m = len(values)
    k = ds.shape[0]
    ds.resize(k + m, axis=0)
    ds[k:k + m] = values


def append_tap(path: str | Path, cfg: RunConfig, row: dict, arrays: dict, state: dict) -> None:
    """Append one finished tap and the checkpoint after it, atomically.

    Parameters
    ----------
    row : dict
        One value per :data:`SCALAR_COLUMNS`.
    arrays : dict
        ``positions (N,2), omega (N,), left (N,), right (N,), n_s (S,), arch_size (A,),
        arch_span (A,)``.
    state : dict
        :meth:`granarch.Simulation.state_dict` after the tap.

    Raises
    ------
    ArchiveError
        The file is not an archive of schema :data:`SCHEMA_VERSION`, was written for a
        different config, or ``row['tap']`` is not the next tap.
    """
    path = Path(path)
    with _open(path) as f:
        stored = _config_of(f, path)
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
        _write_checkpoint(f, state, next_tap=have + 1)

    atomic_update(path, change)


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


# ---------------------------------------------------------------------- reading
def check_archive(path: str | Path) -> None:
    """Open ``path`` and check that it is a run archive of this schema.

    Raises
    ------
    ArchiveError
        Not HDF5, HDF5 without our attributes, another schema version, or truncated.
    """
    with _open(path) as f:
        _config_of(f, Path(path))


def read_config(path: str | Path) -> RunConfig:
    """The :class:`RunConfig` stored in the archive."""
    with _open(path) as f:
        return _config_of(f, Path(path))


def n_taps(path: str | Path) -> int:
    """Number of finished taps stored."""
    with _open(path) as f:
        return int(f["taps"]["tap"].shape[0])


def read_schedule(path: str | Path) -> dict[str, np.ndarray]:
    """The planned taps: ``gamma`` [g], ``branch`` (str), ``cycle``."""
    with _open(path) as f:
        s = f["schedule"]
        return {"gamma": s["gamma"][()], "branch": s["branch"].asstr()[()],
                "cycle": s["cycle"][()]}


def read_taps(path: str | Path) -> dict[str, np.ndarray]:
    """The per-tap table, one row per finished tap (1-D columns, see
    :data:`SCALAR_COLUMNS`; ``branch`` is an array of ``str``)."""
    with _open(path) as f:
        t = f["taps"]
        out = {}
        for k, d in SCALAR_COLUMNS.items():
            out[k] = (np.array(t[k].asstr()[()], dtype=object).astype(str) if d == "str"
                      else t[k][()])
        return out


def _tap_index(path: Path, f: h5py.File, k: int) -> int:
    T = f["taps"]["tap"].shape[0]
    kk = int(k)
    if kk < 0:
        kk += T
    if not 0 <= kk < T:
        raise IndexError(f"{path}: tap {k} out of range, the archive has {T} finished taps")
    return kk


def load_tap(path: str | Path, k: int) -> dict:
    """The configuration after tap ``k`` (negative counts from the end).

    Returns
    -------
    dict
        ``positions (N,2)`` [d], ``radii (N,)`` [d], ``omega (N,)`` [sqrt(g/d)], ``left``,
        ``right`` (N,), ``gamma`` [g], ``branch``, ``cycle``, ``tap``, ``box``
        (:class:`granarch.Box`).
    """
    path = Path(path)
    with _open(path) as f:
        cfg = _config_of(f, path)
        kk = _tap_index(path, f, k)
        t = f["taps"]
        return {
            "tap": kk, "positions": t["positions"][kk], "radii": f["bed"]["radii"][()],
            "omega": t["omega"][kk], "left": t["left"][kk], "right": t["right"][kk],
            "gamma": float(t["gamma"][kk]), "branch": t["branch"].asstr()[kk],
            "cycle": int(t["cycle"][kk]), "box": cfg.box(),
        }


def load_initial(path: str | Path) -> dict:
    """The start state of the run (after deposition): positions, omega, left, right, radii,
    box."""
    path = Path(path)
    with _open(path) as f:
        cfg = _config_of(f, path)
        out = {k: v[()] for k, v in f["initial"].items()}
        out["radii"] = f["bed"]["radii"][()]
        out["box"] = cfg.box()
        return out


def load_checkpoint(path: str | Path) -> tuple[dict, int]:
    """The full simulation state after the last finished tap and the index of the next tap.

    Returns
    -------
    state : dict
        For :meth:`granarch.Simulation.from_state`.
    next_tap : int
    """
    path = Path(path)
    with _open(path) as f:
        c = f["checkpoint"]
        state: dict[str, Any] = {k: v[()] for k, v in c.items()}
        for k in ("settings", "box", "params"):
            if k not in c.attrs:
                raise ArchiveError(f"{path}: checkpoint lacks {k!r} (truncated?)")
            state[k] = json.loads(_text(c.attrs[k]))
        nxt = int(c.attrs["next_tap"])
        have = int(f["taps"]["tap"].shape[0])
    if nxt != have:
        raise ArchiveError(f"{path}: checkpoint is for tap {nxt} but the archive holds "
                           f"{have} taps")
    return state, nxt


def _select(path: Path, f: h5py.File, taps: Iterable[int] | None) -> list[int]:
    T = f["taps"]["tap"].shape[0]
    if taps is None:
        return list(range(T))
    return [_tap_index(path, f, k) for k in taps]


def read_spans(path: str | Path, taps: Iterable[int] | None = None) -> dict[int, np.ndarray]:
    """Horizontal spans [d] of the arches, by arch size ``s``, pooled over ``taps``
    (all finished taps by default)."""
    path = Path(path)
    with _open(path) as f:
        t = f["taps"]
        off = t["arch_offsets"][()]
        size, span = t["arch_size"][()], t["arch_span"][()]
        sel = _select(path, f, taps)
    if not sel:
        return {}
    idx = np.concatenate([np.arange(off[k], off[k + 1]) for k in sel])
    s, w = size[idx], span[idx]
    return {int(v): w[s == v] for v in np.unique(s)}


def read_size_distribution(path: str | Path, taps: Iterable[int] | None = None) -> np.ndarray:
    """n(s) summed over ``taps`` (all by default); index 0 is s = 1."""
    path = Path(path)
    with _open(path) as f:
        t = f["taps"]
        off = t["n_s_offsets"][()]
        flat = t["n_s"][()]
        sel = _select(path, f, taps)
    parts = [flat[off[k]:off[k + 1]] for k in sel]
    out = np.zeros(max((len(p) for p in parts), default=0), np.int64)
    for p in parts:
        out[:len(p)] += p
    return out

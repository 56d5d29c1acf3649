"""The run archive: the schema of a tapping run on the append store
(:mod:`granarch.io.store`, ``docs/archive.md``).

Layout (schema version 3)::

    run.h5                 HDF5 head, small; replaced as a whole (atomically) after every tap
        /                  attrs: format="granarch-run", schema_version=3, granarch_version,
                                  config (TOML text), seed, created (ISO 8601, UTC),
                                  n_planned, n_taps (finished taps), taps_dir, archive_id,
                                  form ("head" or "packed"), index_crc32, content_crc32,
                                  checkpoint_crc32
        /schedule/         gamma, branch, cycle: the planned taps, one row each
        /bed/radii         (N,) [d]
        /initial/          the start state: positions, velocities, omega, left, right
        /checkpoint/       the State after the last finished tap (State.to_dict(): arrays
                           as datasets; attrs settings/box/params as JSON), attr
                           next_tap (= n_taps)
        /taps/             one dataset per appended quantity, its bytes in run.h5.taps/
                           (HDF5 external datasets) or, packed, in the file itself:
            table (T,)     compound row of the scalar columns (SCALAR_COLUMNS)
            positions (T,N,2), omega (T,N), left (T,N), right (T,N)
            n_s (flat) + n_s_end (T,)              ragged n(s), index 0 = s 1
            arch_size, arch_span (flat) + arch_end (T,)   one row per arch
            _index (T,)    per tap: the end row and the CRC-32 of each dataset
    run.h5.taps/           one raw little-endian file per /taps dataset, append-only;
                           ARCHIVE (the archive id and the head's name), LOCK

Crash safety, checksums, the binding of head and folder, the one-writer lock and the
packed form are the store's (:mod:`granarch.io.store`). Version-2 archives (the same
layout without the index, id and CRCs) and version-1 archives (one self-contained HDF5
file) are read as they are; an append turns either into version 3.
"""

from __future__ import annotations

import contextlib
import json
from collections.abc import Iterable, Mapping
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import h5py
import numpy as np
import pandas as pd

from ..engine.state import DICT_FIELDS, State
from . import store
from .config import ConfigError, RunConfig, config_diff
from .statefile import checked_state, read_state, write_state
from .store import ArchiveError

__all__ = [
    "FORMAT",
    "LAYOUT",
    "SCHEMA_VERSION",
    "SCALAR_COLUMNS",
    "ArchiveError",
    "append_tap",
    "archive_paths",
    "check_next",
    "config_diff",
    "copy_archive",
    "create_archive",
    "load_checkpoint",
    "load_tap",
    "move_archive",
    "n_taps",
    "pack_archive",
    "read_config",
    "read_schedule",
    "read_size_distribution",
    "read_spans",
    "read_state",
    "read_taps",
    "stored_config",
    "truncate_archive",
    "upgrade_archive",
    "verify_archive",
    "write_state",
    "writing",
]

FORMAT = "granarch-run"
SCHEMA_VERSION = 3
READABLE_VERSIONS = (1, 2, 3)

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
_BRANCH_BYTES = 16  # "irreversible" is the longest branch name (12)
#: one row of /taps/table (little-endian, fixed size)
TABLE_DTYPE = np.dtype([(k, f"S{_BRANCH_BYTES}" if d == "str" else np.dtype(d).newbyteorder("<"))
                        for k, d in SCALAR_COLUMNS.items()])
_PER_DISK = {"positions": (np.dtype("<f8"), ("N", 2)), "omega": (np.dtype("<f8"), ("N",)),
             "left": (np.dtype("<i8"), ("N",)), "right": (np.dtype("<i8"), ("N",))}
_RAGGED = {"n_s": (np.dtype("<i8"), "n_s_end"), "arch_size": (np.dtype("<i8"), "arch_end"),
           "arch_span": (np.dtype("<f8"), "arch_end")}
_ENDS = {"n_s_end": "n_s", "arch_end": "arch_size"}  # end offsets, one per tap

#: the run archive's schema on the store
LAYOUT = store.Layout(
    format=FORMAT, version=SCHEMA_VERSION, what="run archive", group="taps",
    suffix=".taps", dir_attr="taps_dir", count_attr="n_taps",
    datasets={"table": (TABLE_DTYPE, (), 1),
              **{k: (dt, tail, 1) for k, (dt, tail) in _PER_DISK.items()},
              **{k: (dt, (), ends) for k, (dt, ends) in _RAGGED.items()},
              **{k: (np.dtype("<i8"), (), 1) for k in _ENDS}},
    state_attrs=tuple(DICT_FIELDS), head_groups=("schedule", "bed", "initial"))


# ---------------------------------------------------------------------- opening
class _Arc:
    """An open, checked run archive of any readable version (a context manager)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.r = store.Reader(self.path, LAYOUT, versions=READABLE_VERSIONS)
        self.f = self.r.f
        self.version = self.r.version
        try:
            if self.version == 1:
                self._open_v1()
            else:
                self.r.bind()
                self.T = self.r.n
                self.taps_dir = self.r.dir
        except BaseException:
            self.r.close()
            raise

    def _open_v1(self) -> None:
        for g in ("taps", "checkpoint", "bed", "schedule"):
            if g not in self.f:
                raise ArchiveError(f"{self.path}: archive is missing the group /{g} "
                                   "(truncated?)")
        t = self.f["taps"]
        self.taps_dir = self.path
        lens = {k: t[k].shape[0] for k in SCALAR_COLUMNS if k in t}
        if len(lens) != len(SCALAR_COLUMNS) or len(set(lens.values())) != 1:
            missing = sorted(set(SCALAR_COLUMNS) - set(lens))
            raise ArchiveError(f"{self.path}: inconsistent tap table (missing {missing}, "
                               f"lengths {sorted(set(lens.values()))})")
        self.T = int(t["tap"].shape[0])

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.r.close()

    def config(self) -> RunConfig:
        return stored_config(self.r)

    # -- version-independent access
    def tap_array(self, name: str, k: int) -> np.ndarray:
        """The per-disk array ``name`` of tap ``k``."""
        if self.version == 1:
            return self.f["taps"][name][k]
        return self.r.read(name, k)[0]

    def read(self, name: str) -> np.ndarray:
        """A whole flat dataset (``n_s``, ``arch_size``, ``arch_span``)."""
        if self.version == 1:
            return self.f["taps"][name][()]
        return self.r.read(name)

    def scalars(self) -> dict[str, np.ndarray]:
        if self.version == 1:
            t = self.f["taps"]
            return {k: (np.array(t[k].asstr()[()], dtype=object).astype(str) if d == "str"
                        else t[k][()]) for k, d in SCALAR_COLUMNS.items()}
        return _columns(self.r.read("table"))

    def row(self, k: int) -> dict:
        """The scalar columns of tap ``k``."""
        if self.version == 1:
            t = self.f["taps"]
            return {n: (t[n].asstr()[k] if d == "str" else t[n][k])
                    for n, d in SCALAR_COLUMNS.items()}
        return {n: v[0] for n, v in _columns(self.r.read("table", k)).items()}

    def offsets(self, flat: str) -> np.ndarray:
        """(T+1,) start offsets of each tap's rows in the flat dataset ``flat``."""
        if self.version == 1:
            key = "n_s_offsets" if flat == "n_s" else "arch_offsets"
            return self.f["taps"][key][()]
        ends = self.r.ends(flat)
        # the stored end offsets (what plain HDF5 readers use) are checked too
        stored = self.r.read(_RAGGED[flat][1])
        if self.r.indexed and not np.array_equal(stored, ends[1:]):
            raise ArchiveError(f"{self.path}: /taps/{_RAGGED[flat][1]} disagrees with the "
                               "index (corrupt); run `granarch archive verify`")
        return ends

    def checkpoint(self) -> tuple[dict, int]:
        if self.version == 1:
            c = self.f["checkpoint"]
            state: dict[str, Any] = {k: v[()] for k, v in c.items()}
            for k in DICT_FIELDS:
                if k not in c.attrs:
                    raise ArchiveError(f"{self.path}: checkpoint lacks {k!r} (truncated?)")
                state[k] = json.loads(store.text(c.attrs[k]))
            return state, int(c.attrs["next_tap"])
        state, own = self.r.checkpoint()
        missing = [k for k in DICT_FIELDS if k not in state]
        if missing:
            raise ArchiveError(f"{self.path}: checkpoint lacks {missing} (truncated?)")
        return state, int(own["next_tap"])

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


def _columns(rows: np.ndarray) -> dict[str, np.ndarray]:
    return {k: (np.char.decode(rows[k], "utf-8").astype(str) if d == "str"
                else rows[k].astype(np.dtype(d))) for k, d in SCALAR_COLUMNS.items()}


def stored_config(r: store.Reader) -> RunConfig:
    """The :class:`RunConfig` stored in the head of the open archive ``r`` (either kind)."""
    try:
        return RunConfig.from_toml(store.text(r.f.attrs["config"]))
    except (KeyError, ConfigError) as exc:
        raise ArchiveError(f"{r.path}: the stored config is missing or invalid "
                           f"({exc})") from exc


def check_next(r: store.Reader, cfg: RunConfig, index, what: str, unit: str) -> None:
    """Refuse to append record ``index`` of ``cfg`` to the open archive ``r`` (either kind)
    unless ``cfg`` is its config and ``index`` its next record."""
    stored = stored_config(r)
    if stored != cfg:
        raise ArchiveError(f"{r.path}: the archive holds {what} of a different config "
                           f"({', '.join(config_diff(stored, cfg))}); refusing to append")
    if int(index) != r.n:
        raise ArchiveError(f"{r.path}: archive has {r.n} {unit}, cannot append "
                           f"{unit.rstrip('s')} {index}")


# ---------------------------------------------------------------------- files
def archive_paths(path: str | Path) -> list[Path]:
    """The files of an archive that exist: the head ``path`` and its tap folder, the one
    the head names (``<path>.taps`` unless moved by hand)."""
    path = Path(path)
    folder = path.with_name(path.name + LAYOUT.suffix)
    if path.is_file():
        with contextlib.suppress(OSError, KeyError), h5py.File(path, "r") as f:
            folder = path.with_name(store.text(f.attrs.get("taps_dir", folder.name)))
    return [p for p in (path, folder) if p.exists()]


def writing(path: str | Path, *, new: bool = False):
    """Hold the one-writer lock of the run archive ``path`` for the block (a whole run);
    with ``new``, first claim ``path`` atomically as a new archive
    (:func:`granarch.io.store.writing`)."""
    return store.writing(path, LAYOUT, new=new)


def _upgraded(path: Path) -> None:
    """Turn a version-1 archive into version 3 (crash-safe: the old file stays the
    archive until the new head is committed over it)."""
    with _Arc(path) as a:
        if a.version != 1:
            return
        state, nxt = a.checkpoint()
        if nxt != a.T:
            raise ArchiveError(f"{path}: checkpoint is for tap {nxt} but the archive holds "
                               f"{a.T} taps")
        f = a.f
        head = store.Head(
            attrs={k: f.attrs[k] for k in ("format", "granarch_version", "config", "seed",
                                           "created", "n_planned")},
            groups={"schedule": {"gamma": f["schedule"]["gamma"][()],
                                 "branch": list(f["schedule"]["branch"].asstr()[()]),
                                 "cycle": f["schedule"]["cycle"][()]},
                    "bed": {"radii": f["bed"]["radii"][()]},
                    "initial": {k: v[()] for k, v in f["initial"].items()}},
            checkpoint=state, checkpoint_attrs={"next_tap": a.T})
        cols = a.scalars()
        table = np.zeros(a.T, TABLE_DTYPE)
        for k, d in SCALAR_COLUMNS.items():
            table[k] = np.char.encode(cols[k].astype(str), "utf-8") if d == "str" else cols[k]
        t = f["taps"]
        rows = {"table": table, **{k: t[k][()].astype(dt) for k, (dt, _) in _PER_DISK.items()},
                **{k: t[k][()].astype(dt) for k, (dt, _) in _RAGGED.items()}}
        ends = {k: np.arange(a.T + 1) for k in ("table", *_PER_DISK, *_ENDS)}
        for k, flat in _ENDS.items():
            rows[k] = a.offsets(flat)[1:].astype("<i8")
            ends[flat] = a.offsets(flat)
        ends["arch_span"] = ends["arch_size"]
        n = len(head.groups["bed"]["radii"])
    store.write_all(path, LAYOUT.sized(n), head, rows, ends)


def upgrade_archive(path: str | Path) -> bool:
    """Rewrite a version-1 archive as version 3 in place (crash-safe). Returns False when
    ``path`` is not version 1 (a version-2 archive gets its index on its next append)."""
    path = Path(path)
    with _Arc(path) as a:
        if a.version != 1:
            return False
    _upgraded(path)
    return True


def _bound(path: Path) -> store.Reader:
    """The store's reader of a version-2 or -3 archive (a version-1 one is upgraded)."""
    r = store.Reader(path, LAYOUT, versions=READABLE_VERSIONS)
    if r.version == 1:
        r.close()
        _upgraded(path)
        r = store.Reader(path, LAYOUT, versions=READABLE_VERSIONS)
    return r.bind()


def copy_archive(src: str | Path, dst: str | Path, *, overwrite: bool = False) -> Path:
    """Copy a run archive to ``dst`` as an independent archive (its own id and tap folder
    ``<dst>.taps``; a packed archive stays one file). Refuses ``dst`` equal to ``src`` and
    an existing ``dst`` without ``overwrite``. Returns ``dst``."""
    src = Path(src)
    if schema_version(src) == 1:
        raise ArchiveError(f"{src}: a version-1 archive (one file): copy the file, or "
                           "append to it first")
    return store.copy(_bound(src), dst, overwrite=overwrite)


def move_archive(src: str | Path, dst: str | Path, *, overwrite: bool = False) -> Path:
    """Move a run archive (head and tap folder) to ``dst``. Returns ``dst``."""
    return store.move(_bound(Path(src)), dst, overwrite=overwrite)


def verify_archive(path: str | Path) -> int | None:
    """Check every stored byte of a run archive: the first tap whose data do not match
    their checksums, or None when all do (the head and its checkpoint are checked on
    opening: a mismatch there raises :class:`ArchiveError`)."""
    with _Arc(path) as a:
        if a.version == 1:
            return None
        bad = a.r.verify()
        a.checkpoint()
        return bad


def truncate_archive(path: str | Path, keep: int) -> None:
    """Keep the first ``keep`` taps of a run archive (after :func:`verify_archive` found a
    bad one). The checkpoint is the state after the last tap: a truncated archive is read
    as any other but cannot be resumed."""
    store.truncate(_bound(Path(path)), int(keep))


def pack_archive(path: str | Path) -> bool:
    """Make a run archive one self-contained HDF5 file (``docs/archive.md``); False if it
    was packed already. It still resumes: the next append unpacks it."""
    return store.pack(_bound(Path(path)))


# ---------------------------------------------------------------------- writing
def create_archive(path: str | Path, cfg: RunConfig, schedule: list[tuple[float, str, int]],
                   radii: np.ndarray, initial: dict, state: dict, *, version: str,
                   exclusive: bool = False) -> None:
    """Write a new archive (schema version 3) with no finished tap and the start state as
    its checkpoint, replacing any archive at ``path`` (its tap data too) unless
    ``exclusive``.

    Parameters
    ----------
    path : path-like
        The head file; the taps go to the folder ``<path>.taps``.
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
    exclusive : bool
        Refuse (atomically) when ``path`` or its folder exists.
    """
    path = store.check_target(path)
    if not isinstance(cfg, RunConfig):
        raise TypeError(f"cfg must be a RunConfig, got {type(cfg).__name__}")
    branches = [b for _, b, _ in schedule]
    if branches and max(map(len, branches)) > _BRANCH_BYTES:
        raise ValueError(f"branch names must be at most {_BRANCH_BYTES} characters")
    radii = np.asarray(radii, np.float64)
    head = store.Head(
        attrs={"format": FORMAT, "granarch_version": version, "config": cfg.to_toml(),
               "seed": cfg.seed, "created": datetime.now(UTC).isoformat(timespec="seconds"),
               "n_planned": len(schedule)},
        groups={"schedule": {"gamma": np.array([g for g, _, _ in schedule], np.float64),
                             "branch": branches,
                             "cycle": np.array([c for _, _, c in schedule], np.int64)},
                "bed": {"radii": radii}, "initial": dict(initial)},
        checkpoint=state.to_dict() if isinstance(state, State) else dict(state),
        checkpoint_attrs={"next_tap": 0})
    store.create(path, LAYOUT.sized(len(radii)), head, exclusive=exclusive)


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


def append_tap(path: str | Path, cfg: RunConfig, row: dict, arrays: dict,
               state: State | Mapping) -> None:
    """Append one finished tap and the checkpoint after it, crash-safely
    (:mod:`!granarch.io.store`); an archive of an older version or a packed one is turned
    back into a version-3 head and folder first.

    Parameters
    ----------
    row : dict
        One value per :data:`!SCALAR_COLUMNS`.
    arrays : dict
        ``positions (N,2)`` [d], ``omega (N,)`` [sqrt(g/d)], ``left, right (N,)``,
        ``n_s (S,)``, ``arch_size (A,)``, ``arch_span (A,)`` [d].
    state : State or dict
        :meth:`granarch.Simulation.state` after the tap (or its dict form, stored as it
        is).

    Raises
    ------
    ArchiveError
        The file is not a readable archive, was written for a different config,
        ``row['tap']`` is not the next tap, its data fail their checksums, or another
        process is writing it.
    ValueError
        ``arrays`` do not fit the bed.
    """
    def encode(r: store.Reader) -> dict[str, bytes]:
        check_next(r, cfg, row["tap"], "a run", "taps")
        n = len(r.f["bed"]["radii"])
        data: dict[str, bytes] = {"table": _row_bytes(row)}
        for k, (dt, shape) in _PER_DISK.items():
            v = np.ascontiguousarray(arrays[k], dtype=dt)
            want = (n,) + tuple(shape[1:])
            if v.shape != want:
                raise ValueError(f"arrays[{k!r}] must have shape {want}, got {v.shape}")
            data[k] = v.tobytes()
        for k, (dt, _) in _RAGGED.items():
            v = np.ascontiguousarray(arrays[k], dtype=dt)
            if v.ndim != 1:
                raise ValueError(f"arrays[{k!r}] must be 1-D, got shape {v.shape}")
            data[k] = v.tobytes()
        if len(arrays["arch_size"]) != len(arrays["arch_span"]):
            raise ValueError("arrays['arch_size'] and arrays['arch_span'] differ in length")
        ends = r.ends("n_s")[-1], r.ends("arch_size")[-1]
        data["n_s_end"] = np.array([ends[0] + len(arrays["n_s"])], "<i8").tobytes()
        data["arch_end"] = np.array([ends[1] + len(arrays["arch_size"])], "<i8").tobytes()
        return data

    checkpoint = state.to_dict() if isinstance(state, State) else dict(state)
    store.append_next(_bound(Path(path)), encode, checkpoint,
                      {"next_tap": int(row["tap"]) + 1})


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
        Columns (:data:`!SCALAR_COLUMNS`) and their units:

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
        row = a.row(kk)
        return {
            "tap": kk, "positions": a.tap_array("positions", kk),
            "radii": a.f["bed"]["radii"][()], "omega": a.tap_array("omega", kk),
            "left": a.tap_array("left", kk), "right": a.tap_array("right", kk),
            "gamma": float(row["gamma"]), "branch": str(row["branch"]),
            "cycle": int(row["cycle"]), "box": cfg.box(),
        }


def load_checkpoint(path: str | Path) -> tuple[dict, int]:
    """The full simulation state after the last finished tap and the index of the next tap.

    Returns
    -------
    state : dict
        :meth:`State.to_dict <granarch.engine.state.State.to_dict>` of the stored state,
        for :meth:`granarch.Simulation.from_state`.
    next_tap : int

    Raises
    ------
    ArchiveError
        The checkpoint fails its checksum, or it is not the state after the last tap (an
        archive cut by :func:`~granarch.io.truncate_archive`).
    """
    path = Path(path)
    with _Arc(path) as a:
        state, nxt = a.checkpoint()
        have = a.T
    if nxt != have:
        raise ArchiveError(f"{path}: checkpoint is for tap {nxt} but the archive holds "
                           f"{have} taps (truncated?): it can be read but not resumed")
    return checked_state(state, f"{path}: checkpoint"), nxt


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
